// SPDX-License-Identifier: GPL-3.0-or-later
// The tracker: independent per-particle integration (no collective field) or, with space charge, intervals over
// which each particle's equations of motion hold the field of the solve at the interval's start. docs/tracker.md.
#include "photoinj/physics/tracker.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <numeric>
#include <span>
#include <sstream>

#include "particle_integrator.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"
#include "photoinj/physics/spacecharge.hpp"
#include "photoinj/physics/spacecharge_role.hpp"

namespace photoinj::physics {

namespace {

constexpr double c = constants::c_m_per_s;

/// Screens sorted by z (stable, so equal-z screens keep their order).
std::vector<Plane> sorted_screens(const std::vector<Plane>& screens) {
  std::vector<Plane> s = screens;
  std::stable_sort(s.begin(), s.end(), [](const Plane& a, const Plane& b) { return a.z_m < b.z_m; });
  return s;
}

/// The output both tracking modes start from: the screens sorted by z, every screen's record and the final bunch
/// set to the initial bunch (particles that never reach a screen keep their start there), and the screens' z (m).
TrackOutput start_output(const Bunch& initial, const std::vector<Plane>& screens, std::vector<double>& screen_z) {
  TrackOutput out;
  out.screens = sorted_screens(screens);
  screen_z.resize(out.screens.size());
  for (std::size_t k = 0; k < out.screens.size(); ++k) screen_z[k] = out.screens[k].z_m;
  out.at_screen.assign(out.screens.size(), initial);
  out.final = initial;
  return out;
}

/// Index of the first screen a particle starting at z can still cross, and whether it sits on that screen already
/// (a beam file written at a screen starts exactly on its plane).
std::size_t first_screen(const std::vector<double>& screen_z, double z, bool& on_plane) {
  on_plane = false;
  std::size_t k = 0;
  const double tol = 1e-12 * std::max(1.0, std::abs(z));
  while (k < screen_z.size() && screen_z[k] < z - tol) ++k;
  if (k < screen_z.size() && std::abs(screen_z[k] - z) <= tol) on_plane = true;
  return k;
}

/// Collects the first exception thrown inside an OpenMP region, to rethrow after it.
struct ExceptionSlot {
  std::exception_ptr e;
  void capture() {
#pragma omp critical(photoinj_tracker_exception)
    if (!e) e = std::current_exception();
  }
  void rethrow() const {
    if (e) std::rethrow_exception(e);
  }
};

/// A particle still short of the last screen when the time limit is reached: lost where it is.
void mark_time_limit(Particle& p) {
  p.status = Status::TimeLimit;
  p.lost_z_m = p.z;
  p.lost_t_s = p.t;
}

/// Per particle of `out.final`, the index of the next screen it will cross (the screen count for a lost one); a
/// particle that starts on a screen's plane is recorded there and goes on to the next.
std::vector<std::size_t> enter_screens(TrackOutput& out, const std::vector<double>& screen_z) {
  const std::size_t ns = screen_z.size(), n = out.final.size();
  std::vector<std::size_t> next(n, ns);
  for (std::size_t i = 0; i < n; ++i) {
    Particle& p = out.final[i];
    if (!p.alive()) continue;
    bool on_plane = false;
    next[i] = first_screen(screen_z, p.z, on_plane);
    if (on_plane) out.at_screen[next[i]++][i] = p;
  }
  return next;
}

/// Integrator work and failures of the threads of a parallel region, one entry per thread.
struct ThreadResults {
  explicit ThreadResults(std::size_t nthreads) : stats(nthreads), failures(nthreads) {}
  std::vector<SolverStats> stats;
  std::vector<std::vector<Failure>> failures;
};

/// The end both tracking modes share: the threads' work summed and their failures in particle order, and each
/// screen a particle never reached given its final state (where it was lost).
void collect(TrackOutput& out, ThreadResults& threads, const std::vector<std::size_t>& next) {
  for (std::size_t tid = 0; tid < threads.stats.size(); ++tid) {
    out.stats.add(threads.stats[tid]);
    for (auto& f : threads.failures[tid]) out.failures.push_back(std::move(f));
  }
  std::sort(out.failures.begin(), out.failures.end(),
            [](const Failure& a, const Failure& b) { return a.index < b.index; });
  const std::size_t ns = out.screens.size();
  for (std::size_t i = 0; i < next.size(); ++i)
    for (std::size_t k = next[i]; k < ns; ++k) out.at_screen[k][i] = out.final[i];
}

/// One group without a collective field: the particles `group` of `out.final`, each from its own emission (start)
/// time, until it has crossed the last screen or is lost; those still short of it at t_max_s (lab time) reach the
/// time limit. Integrator failures are appended to `failures`.
void track_group(detail::GroupIntegrator& integ, std::span<const std::size_t> group, TrackOutput& out,
                 std::vector<std::size_t>& next, const std::vector<double>& screen_z, double t_max_s,
                 std::vector<Failure>& failures) {
  std::vector<detail::Member> members;
  double earliest = std::numeric_limits<double>::infinity();
  for (const std::size_t i : group) {
    detail::Member m;
    m.p = &out.final[i];
    m.offset_s = m.p->t;  // each member's clock starts at its own emission (start) time
    m.next_screen = &next[i];
    m.index = i;
    members.push_back(m);
    earliest = std::min(earliest, m.p->t);
  }
  detail::StepState state;
  auto on_cross = [&](std::size_t i, std::size_t k, const Particle& s) { out.at_screen[k][i] = s; };
  const detail::AdvanceRequest request{0.0, t_max_s - earliest, screen_z, detail::FinishPolicy::Freeze};
  integ.advance(members, request, on_cross, state);
  for (auto& m : members) {
    Particle& p = *m.p;
    if (!m.finished && p.alive()) mark_time_limit(p);
    if (p.status == Status::IntegratorFailed) failures.push_back({m.index, m.failure});
  }
}

/// The alive particles that still have a screen to cross, in order of start time (then index), so that a group's
/// members follow nearly the same orbit in RF phase. Fixed by the particles alone: the same for any thread count.
std::vector<std::size_t> emission_order(const Bunch& bunch, const std::vector<std::size_t>& next, std::size_t ns) {
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < bunch.size(); ++i)
    if (bunch[i].alive() && next[i] < ns) order.push_back(i);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return bunch[a].t < bunch[b].t; });
  return order;
}

}  // namespace

void SolverStats::add(const SolverStats& o) {
  particles += o.particles;
  groups += o.groups;
  steps += o.steps;
  particle_steps += o.particle_steps;
  step_attempts += o.step_attempts;
  rhs_evals += o.rhs_evals;
  error_test_failures += o.error_test_failures;
  interpolations += o.interpolations;
  failures += o.failures;
  sc_solves += o.sc_solves;
}

std::string SolverStats::summary(const TrackingConfig& cfg) const {
  std::ostringstream os;
  const double ng = std::max<double>(1.0, static_cast<double>(groups));
  os << "tracker: "
     << (cfg.method == TrackingConfig::Method::ERK ? "ARKODE ERKStep " + cfg.erk_table_name() : "CVODE Adams")
     << ", rtol " << cfg.rtol << ", atol " << cfg.atol_position_m << " m / " << cfg.atol_momentum << ", max step "
     << cfg.max_step_m << " m (c t), groups of up to " << cfg.group_size << "\n"
     << "tracker: " << particles << " particle integrations in " << groups << " groups; " << steps << " steps ("
     << steps / ng << " per group), " << step_attempts << " attempts, " << error_test_failures
     << " error-test failures; " << rhs_evals << " RHS evaluations ("
     << (steps > 0 ? static_cast<double>(rhs_evals) / steps : 0.0) << " per step); " << particle_steps
     << " particle-steps; " << interpolations << " dense-output evaluations\n"
     << "tracker: " << failures << " integrator failures, " << sc_solves << " space-charge solves, wall " << wall_s
     << " s";
  if (particle_steps > 0)
    os << " (" << 1e9 * wall_s / static_cast<double>(particle_steps) << " ns wall per particle-step)";
  return os.str();
}

Tracker::Tracker(const fieldmaps::Beamline& beamline, TrackingConfig config)
    : beamline_(&beamline), config_(std::move(config)) {
  config_.validate();
}

TrackOutput Tracker::track(const Bunch& initial, const std::vector<Plane>& screens,
                           SpaceChargeSolver* space_charge) const {
  require(!screens.empty(), "tracker", "at least one screen is needed (tracking stops at the last screen)");
  const auto t0 = std::chrono::steady_clock::now();
  TrackOutput out =
      space_charge ? track_collective(initial, screens, *space_charge) : track_independent(initial, screens);
  out.stats.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

TrackOutput Tracker::track_independent(const Bunch& initial, const std::vector<Plane>& screens_in) const {
  std::vector<double> screen_z;
  TrackOutput out = start_output(initial, screens_in, screen_z);
  std::vector<std::size_t> next = enter_screens(out, screen_z);
  // Groups: chunks of group_size in emission order.
  const std::vector<std::size_t> order = emission_order(out.final, next, screen_z.size());
  const std::size_t G = static_cast<std::size_t>(config_.group_size);
  const std::size_t n_groups = (order.size() + G - 1) / G;
  ExceptionSlot error;
  ThreadResults threads(static_cast<std::size_t>(omp_get_max_threads()));

#pragma omp parallel
  {
    const std::size_t tid = static_cast<std::size_t>(omp_get_thread_num());
    std::unique_ptr<detail::GroupIntegrator> integ;
    try {
      integ = std::make_unique<detail::GroupIntegrator>(*beamline_, config_, G);
    } catch (...) {
      error.capture();
    }
    // Dynamic schedule: groups cost different amounts (lost early or tracked to the end); a group's integration does
    // not depend on which thread runs it, so neither does the result.
#pragma omp for schedule(dynamic, 1)
    for (std::size_t g = 0; g < n_groups; ++g) {
      if (!integ) continue;
      try {
        const std::size_t first = g * G, last = std::min(order.size(), (g + 1) * G);
        track_group(*integ, std::span<const std::size_t>(order).subspan(first, last - first), out, next, screen_z,
                    config_.max_time_s, threads.failures[tid]);
      } catch (...) {
        error.capture();
      }
    }
    if (integ) threads.stats[tid] = integ->stats();
  }
  error.rethrow();
  collect(out, threads, next);
  return out;
}

Bunch Tracker::track_one(const Particle& particle, const std::vector<Plane>& planes_in, double max_time_s,
                         SolverStats* stats) const {
  require(!planes_in.empty(), "tracker", "at least one plane is needed");
  std::vector<double> plane_z;
  TrackOutput out = start_output(Bunch{particle}, planes_in, plane_z);
  std::vector<std::size_t> next = enter_screens(out, plane_z);
  detail::GroupIntegrator integ(*beamline_, config_, 1);
  ThreadResults threads(1);
  const std::vector<std::size_t> one = emission_order(out.final, next, plane_z.size());
  if (!one.empty())
    track_group(integ, one, out, next, plane_z, max_time_s > 0 ? max_time_s : config_.max_time_s,
                threads.failures[0]);  // the particle's status records a failure
  threads.stats[0] = integ.stats();
  collect(out, threads, next);
  // Back to the caller's plane order.
  Bunch result(planes_in.size());
  for (std::size_t j = 0; j < planes_in.size(); ++j)
    for (std::size_t k = 0; k < out.screens.size(); ++k)
      if (out.screens[k].name == planes_in[j].name && out.screens[k].z_m == planes_in[j].z_m)
        result[j] = out.at_screen[k][0];
  if (stats) stats->add(out.stats);
  return result;
}

namespace {

/// The particles' state of the collective tracking that lasts from one solve interval to the next.
struct CollectiveState {
  explicit CollectiveState(std::size_t n)
      : step(n),
        finished(n, 0),
        role(n, SpaceChargeRole::None),
        held(6 * n, 0.0),
        previous(6 * n, 0.0),
        slope(6 * n, 0.0),
        had_field(n, 0) {}
  std::vector<detail::StepState> step;   ///< each particle's step size and step count, carried over
  std::vector<unsigned char> finished;   ///< it has crossed the last screen (it goes on as a source)
  std::vector<SpaceChargeRole> role;     ///< its part in the solve at the interval's start
  std::vector<double> held;              ///< per particle: E (V/m), B (T) of the last solve
  std::vector<double> previous;          ///< per particle: the same of the solve before (linear coupling)
  std::vector<double> slope;             ///< per particle: the field's rate of change, V/(m s) and T/s
  std::vector<unsigned char> had_field;  ///< it was a source or probe of the last solve
  double t_solve_s = -std::numeric_limits<double>::infinity();  ///< time of the last solve, s
  double dt_last_s = 0.0;                                       ///< the last interval, s (0 before the first)
};

/// The sources at time t, and what the schedule needs of them.
struct Sources {
  std::size_t count = 0;    ///< emitted (their state holds at t) and not lost
  double gamma_mean = 1.0;  ///< fixed-order mean Lorentz factor of the sources (1 without any)
  bool emitting = false;    ///< a particle is still to leave the cathode after t
};

/// Sources at t: the particles emitted (their state holds at t) and not lost; every other particle has no role.
Sources assign_sources(const Bunch& bunch, double t, std::vector<SpaceChargeRole>& role) {
  Sources s;
  double gamma_sum = 0.0;
  for (std::size_t i = 0; i < bunch.size(); ++i) {
    const Particle& p = bunch[i];
    role[i] = (p.alive() && p.t <= t) ? SpaceChargeRole::Source : SpaceChargeRole::None;
    if (role[i] == SpaceChargeRole::Source) {
      ++s.count;
      gamma_sum += p.gamma();
    } else if (p.alive()) {
      s.emitting = true;
    }
  }
  s.gamma_mean = s.count ? gamma_sum / static_cast<double>(s.count) : 1.0;
  return s;
}

/// The solve interval from t, s: sc_interval_s <gamma>^2 (the space-charge force in the lab falls as 1/gamma^2),
/// at most sc_interval_max_s. While the laser is on, at most sc_emission_interval_s: a particle emitted inside the
/// interval feels the field solved at its start, and the field at the cathode changes fastest then
/// (docs/spacecharge.md, "The space-charge limit at the cathode"). The solver's own fixed interval, when set, wins.
/// With the linear coupling an interval is at most twice the one before: the extrapolation reaches as far ahead as the
/// interval is long, so a sudden long interval (the end of emission) would stretch the last difference of two solves
/// (the step-ratio limit of variable-step multistep methods, Hairer, Norsett & Wanner I, sec. III.5).
/// Near the limit (the net field at the cathode after the solve at t, over the particles to leave within the
/// emission cap, below sc_emission_limit_ratio of the applied one) the cap is sc_emission_limit_interval_s: there
/// each interval's new charge moves the cathode field by a large part of what is left of it, and the returned charge
/// and the emittance converge only at the finer cap.
double solve_interval(const TrackingConfig& config, const SpaceChargeConfig& sc, const Sources& sources,
                      double dt_last_s, double cathode_field_ratio) {
  double dt = std::min(config.sc_interval_max_s, config.sc_interval_s * sources.gamma_mean * sources.gamma_mean);
  if (sources.emitting)
    dt = std::min(dt, cathode_field_ratio < config.sc_emission_limit_ratio ? config.sc_emission_limit_interval_s
                                                                           : config.sc_emission_interval_s);
  if (config.sc_coupling == ScCoupling::Linear && dt_last_s > 0) dt = std::min(dt, 2.0 * dt_last_s);
  if (sc.interval_s > 0) dt = sc.interval_s;
  return dt;
}

/// Probes: every particle still to be emitted. They carry no charge; those emitted inside the interval feel, from
/// their emission on, the field at their emission point (docs/tracker.md, "Space-charge coupling"). The others are
/// probes too so that the grid, which spans its sources and probes, covers the whole laser spot from the first
/// solve: fitted to the first source alone (or a few), it shrank to a nanometre floor, where the own-field terms of
/// a charge next to the face are ~1e18 V/m and what their subtraction left kicked the macroparticle by ~1e11 V/m,
/// millimetres ahead of the bunch, stretching every later grid over it (docs/spacecharge.md, "A runaway
/// macroparticle").
void mark_probes(const Bunch& bunch, std::vector<SpaceChargeRole>& role) {
  for (std::size_t i = 0; i < bunch.size(); ++i)
    if (role[i] == SpaceChargeRole::None && bunch[i].alive()) role[i] = SpaceChargeRole::Probe;
}

/// The snapshot of the ensemble the solver reads and the fields it writes (structure of arrays).
struct Snapshot {
  explicit Snapshot(std::size_t n)
      : x(n), y(n), z(n), ux(n), uy(n), uz(n), q(n), ex(n), ey(n), ez(n), bx(n), by(n), bz(n) {}
  std::vector<double> x, y, z, ux, uy, uz, q;  ///< m, gamma beta, C
  std::vector<double> ex, ey, ez, bx, by, bz;  ///< V/m, T
};

/// The field of the solve at the bunch's present state, for every source and probe, into `held` (6 per particle).
void solve_field(const Bunch& bunch, const std::vector<SpaceChargeRole>& role, SpaceChargeSolver& sc, Snapshot& s,
                 std::vector<double>& held) {
  const std::size_t n = bunch.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Particle& p = bunch[i];
    s.x[i] = p.x;
    s.y[i] = p.y;
    s.z[i] = p.z;
    s.ux[i] = p.ux;
    s.uy[i] = p.uy;
    s.uz[i] = p.uz;
    s.q[i] = -p.weight_C;  // electrons
  }
  SpaceChargeInput in{
      s.x.data(), s.y.data(), s.z.data(), s.ux.data(), s.uy.data(), s.uz.data(), s.q.data(), active_codes(role.data()),
      n};
  SpaceChargeOutput out{s.ex.data(), s.ey.data(), s.ez.data(), s.bx.data(), s.by.data(), s.bz.data()};
  sc.solve(in, out);
  for (std::size_t i = 0; i < n; ++i) {
    double* h = &held[6 * i];
    h[0] = s.ex[i];
    h[1] = s.ey[i];
    h[2] = s.ez[i];
    h[3] = s.bx[i];
    h[4] = s.by[i];
    h[5] = s.bz[i];
  }
}

/// The linear coupling's rates of change after the solve at t (its fields in st.held, the solve before's in
/// st.previous): the difference quotient along each particle's path, for the particles with a field in both solves;
/// zero for the others (the first solve: fields held constant over that interval). A particle still to be emitted
/// is a probe of every solve, so one emitted inside an interval has the rate of change of the field at its emission
/// point from the two solves before its emission.
void update_slopes(CollectiveState& st, double t) {
  const std::size_t n = st.role.size();
  const double span = t - st.t_solve_s;
  const bool have_previous = std::isfinite(span) && span > 0;
  for (std::size_t i = 0; i < n; ++i) {
    const bool has = st.role[i] != SpaceChargeRole::None;
    double* g = &st.slope[6 * i];
    if (has && have_previous && st.had_field[i]) {
      const double* now = &st.held[6 * i];
      const double* before = &st.previous[6 * i];
      for (std::size_t j = 0; j < 6; ++j) g[j] = (now[j] - before[j]) / span;
    } else {
      for (std::size_t j = 0; j < 6; ++j) g[j] = 0.0;
    }
    st.had_field[i] = has ? 1 : 0;
  }
}

/// Net over applied accelerating field at the cathode after the solve at t: over the emission points (z = 0) of the
/// particles to be emitted in (t, t_until) where the applied field accelerates them (E_z < 0 for electrons), the
/// applied E_z at their emission times summed, and the same plus the solve's E_z there (the probes' face field of
/// the charge in front and its image: Gauss's law, sigma / eps0 in the 1-D limit), the second over the first. 1
/// without such particles (nothing about to leave: the emission is not at the limit) or for a beam file's particles
/// off the cathode.
double cathode_field_ratio(const fieldmaps::Beamline& beamline, const Bunch& bunch,
                           const std::vector<SpaceChargeRole>& role, const std::vector<double>& held, double t,
                           double t_until) {
  double applied = 0.0, net = 0.0;
  for (std::size_t i = 0; i < bunch.size(); ++i) {
    const Particle& p = bunch[i];
    if (role[i] != SpaceChargeRole::Probe || !(p.t > t) || !(p.t < t_until) || p.z != 0.0) continue;
    const double ez = beamline.field(p.x, p.y, p.z, p.t).E.z();
    if (!(ez < 0.0)) continue;
    applied += ez;
    net += ez + held[6 * i + 2];
  }
  return applied < 0.0 ? net / applied : 1.0;
}

/// Particles integrated together over part of a solve interval, from sigma0 (lab time, s).
struct Job {
  std::vector<std::size_t> idx;
  double sigma0 = 0.0;
};

/// Work for [t, t_next]: groups of up to G synchronized particles (index order), and the particles emitted inside
/// the interval one by one (each from its own emission time).
std::vector<Job> interval_jobs(const Bunch& bunch, double t, double t_next, std::size_t G) {
  std::vector<Job> work;
  Job group{{}, t};
  for (std::size_t i = 0; i < bunch.size(); ++i) {
    const Particle& p = bunch[i];
    if (!p.alive() || !(p.t < t_next)) continue;
    if (p.t <= t) {
      group.idx.push_back(i);
      if (group.idx.size() == G) {
        work.push_back(group);
        group.idx.clear();
      }
    } else {
      work.push_back(Job{{i}, p.t});
    }
  }
  if (!group.idx.empty()) work.push_back(group);
  return work;
}

/// The integrators of one thread: groups, and single particles (those emitted inside an interval).
struct ThreadIntegrators {
  std::unique_ptr<detail::GroupIntegrator> group, single;
};

/// One job to t_next, every member holding its field of the last solve; its members share the smallest step size
/// and the largest step count they carry, and all carry the group's out.
void run_job(const Job& job, double t_next, detail::GroupIntegrator& integrator, TrackOutput& out,
             std::vector<std::size_t>& next, CollectiveState& st, const std::vector<double>& screen_z,
             std::vector<Failure>& failures, bool linear) {
  std::vector<detail::Member> members;
  detail::StepState state{std::numeric_limits<double>::infinity(), 0};
  for (std::size_t i : job.idx) {
    detail::Member m;
    m.p = &out.final[i];
    m.offset_s = 0.0;
    m.next_screen = &next[i];
    m.finished = st.finished[i] != 0;
    m.index = i;
    m.held_eb = &st.held[6 * i];
    if (linear) {
      m.held_slope = &st.slope[6 * i];
      m.held_t0_s = st.t_solve_s;
    }
    members.push_back(m);
    state.h_m = std::min(state.h_m, st.step[i].h_m > 0 ? st.step[i].h_m : 0.0);
    state.steps = std::max(state.steps, st.step[i].steps);
  }
  if (!std::isfinite(state.h_m)) state.h_m = 0.0;
  auto on_cross = [&](std::size_t i, std::size_t k, const Particle& s) { out.at_screen[k][i] = s; };
  const detail::AdvanceRequest request{job.sigma0, t_next, screen_z, detail::FinishPolicy::Continue};
  integrator.advance(members, request, on_cross, state);
  for (auto& m : members) {
    const std::size_t i = m.index;
    if (m.finished) st.finished[i] = 1;
    st.step[i] = state;
    if (m.p->status == Status::IntegratorFailed) failures.push_back({i, m.failure});
  }
}

}  // namespace

TrackOutput Tracker::track_collective(const Bunch& initial, const std::vector<Plane>& screens_in,
                                      SpaceChargeSolver& sc) const {
  std::vector<double> screen_z;
  TrackOutput out = start_output(initial, screens_in, screen_z);
  const std::size_t ns = out.screens.size(), n = initial.size();
  Bunch& cur = out.final;
  std::vector<std::size_t> next = enter_screens(out, screen_z);
  CollectiveState st(n);
  double t = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    if (!cur[i].alive()) continue;
    if (next[i] >= ns) st.finished[i] = 1;
    t = std::min(t, cur[i].t);
  }
  Snapshot snapshot(n);
  const bool linear = config_.sc_coupling == ScCoupling::Linear;

  const std::size_t G = static_cast<std::size_t>(config_.group_size);
  const std::size_t nthreads = static_cast<std::size_t>(omp_get_max_threads());
  std::vector<ThreadIntegrators> integ(nthreads);
  for (auto& k : integ) {
    k.group = std::make_unique<detail::GroupIntegrator>(*beamline_, config_, G);
    k.single = std::make_unique<detail::GroupIntegrator>(*beamline_, config_, 1);
  }
  ThreadResults threads(nthreads);
  ExceptionSlot error;

  auto pending = [&](std::size_t i) { return cur[i].alive() && !st.finished[i]; };
  auto any_pending = [&] {
    for (std::size_t i = 0; i < n; ++i)
      if (pending(i)) return true;
    return false;
  };

  while (std::isfinite(t) && any_pending()) {
    if (t >= config_.max_time_s) {
      for (std::size_t i = 0; i < n; ++i)
        if (pending(i)) mark_time_limit(cur[i]);
      break;
    }
    // Roles: the sources at t, and every particle still to be emitted a probe. The field of the solve at t is held
    // over [t, t_next] in every particle's equations of motion (with the linear coupling, plus its rate of change
    // from the solve before); the interval follows from the solve (how near the cathode is to the limit).
    const Sources sources = assign_sources(cur, t, st.role);
    mark_probes(cur, st.role);
    double field_ratio = 1.0;
    if (sources.count > 0) {
      if (linear) st.previous.swap(st.held);
      solve_field(cur, st.role, sc, snapshot, st.held);
      ++out.stats.sc_solves;
      field_ratio = cathode_field_ratio(*beamline_, cur, st.role, st.held, t, t + config_.sc_emission_interval_s);
      if (linear) update_slopes(st, t);
    } else {
      std::fill(st.held.begin(), st.held.end(), 0.0);
      std::fill(st.slope.begin(), st.slope.end(), 0.0);
      std::fill(st.had_field.begin(), st.had_field.end(), 0);
    }
    const double dt = solve_interval(config_, sc.config(), sources, st.dt_last_s, field_ratio);
    const double t_next = t + dt;
    st.dt_last_s = dt;
    st.t_solve_s = t;
    const std::vector<Job> work = interval_jobs(cur, t, t_next, G);
#pragma omp parallel for schedule(dynamic, 1)
    for (std::size_t w = 0; w < work.size(); ++w) {
      try {
        const std::size_t tid = static_cast<std::size_t>(omp_get_thread_num());
        auto& integrator = work[w].idx.size() == 1 ? *integ[tid].single : *integ[tid].group;
        run_job(work[w], t_next, integrator, out, next, st, screen_z, threads.failures[tid], linear);
      } catch (...) {
        error.capture();
      }
    }
    error.rethrow();
    t = t_next;
  }
  for (std::size_t tid = 0; tid < nthreads; ++tid) {
    threads.stats[tid].add(integ[tid].group->stats());
    threads.stats[tid].add(integ[tid].single->stats());
  }
  collect(out, threads, next);
  return out;
}

}  // namespace photoinj::physics
