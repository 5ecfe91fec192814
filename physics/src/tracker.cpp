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
#include <sstream>

#include "particle_integrator.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"
#include "photoinj/physics/spacecharge.hpp"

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
  const std::size_t ns = out.screens.size(), n = initial.size();
  std::vector<std::size_t> next(n, ns);
  // Groups: alive particles in order of start time (then index), so that a group's members follow nearly the same
  // orbit in RF phase; chunks of group_size. Fixed by the particles alone: the same for any thread count.
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < n; ++i) {
    Particle& p = out.final[i];
    if (!p.alive()) continue;
    bool on_plane = false;
    next[i] = first_screen(screen_z, p.z, on_plane);
    if (on_plane) out.at_screen[next[i]++][i] = p;
    if (next[i] < ns) order.push_back(i);
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return out.final[a].t < out.final[b].t; });
  const std::size_t G = static_cast<std::size_t>(config_.group_size);
  const std::size_t n_groups = (order.size() + G - 1) / G;
  ExceptionSlot error;
  const std::size_t nthreads = static_cast<std::size_t>(omp_get_max_threads());
  std::vector<std::vector<Failure>> thread_failures(nthreads);
  std::vector<SolverStats> thread_stats(nthreads);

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
        std::vector<detail::Member> members;
        double earliest = std::numeric_limits<double>::infinity();
        for (std::size_t j = g * G; j < std::min(order.size(), (g + 1) * G); ++j) {
          const std::size_t i = order[j];
          detail::Member m;
          m.p = &out.final[i];
          m.offset_s = m.p->t;  // each member's clock starts at its own emission (start) time
          m.next_screen = &next[i];
          m.index = i;
          members.push_back(m);
          earliest = std::min(earliest, m.p->t);
        }
        double h = 0.0;
        std::int64_t steps = 0;
        auto on_cross = [&](std::size_t i, std::size_t k, const Particle& s) { out.at_screen[k][i] = s; };
        integ->advance(members, 0.0, config_.max_time_s - earliest, screen_z, ns - 1, true, on_cross, h, steps);
        for (auto& m : members) {
          Particle& p = *m.p;
          if (!m.finished && p.alive()) {
            p.status = Status::TimeLimit;
            p.lost_z_m = p.z;
            p.lost_t_s = p.t;
          }
          if (p.status == Status::IntegratorFailed) thread_failures[tid].push_back({m.index, m.failure});
        }
      } catch (...) {
        error.capture();
      }
    }
    if (integ) thread_stats[tid] = integ->stats();
  }
  error.rethrow();
  for (std::size_t tid = 0; tid < nthreads; ++tid) {
    out.stats.add(thread_stats[tid]);
    for (auto& f : thread_failures[tid]) out.failures.push_back(std::move(f));
  }
  std::sort(out.failures.begin(), out.failures.end(),
            [](const Failure& a, const Failure& b) { return a.index < b.index; });
  // Screens a particle never reached hold its final (lost) state.
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t k = next[i]; k < ns; ++k) out.at_screen[k][i] = out.final[i];
  return out;
}

Bunch Tracker::track_one(const Particle& particle, const std::vector<Plane>& planes_in, double max_time_s,
                         SolverStats* stats) const {
  require(!planes_in.empty(), "tracker", "at least one plane is needed");
  const std::vector<Plane> planes = sorted_screens(planes_in);
  std::vector<double> plane_z(planes.size());
  for (std::size_t k = 0; k < planes.size(); ++k) plane_z[k] = planes[k].z_m;
  detail::GroupIntegrator integ(*beamline_, config_, 1);
  Particle p = particle;
  Bunch at(planes.size(), p);
  std::size_t next = planes.size();
  if (p.alive()) {
    bool on_plane = false;
    next = first_screen(plane_z, p.z, on_plane);
    if (on_plane) at[next++] = p;
    if (next < planes.size()) {
      double h = 0.0;
      std::int64_t steps = 0;
      auto on_cross = [&](std::size_t, std::size_t k, const Particle& s) { at[k] = s; };
      const double t_max = max_time_s > 0 ? max_time_s : config_.max_time_s;
      std::vector<detail::Member> members(1);
      members[0].p = &p;
      members[0].offset_s = p.t;
      members[0].next_screen = &next;
      integ.advance(members, 0.0, t_max - p.t, plane_z, planes.size() - 1, true, on_cross, h, steps);
      if (!members[0].finished && p.alive()) {
        p.status = Status::TimeLimit;
        p.lost_z_m = p.z;
        p.lost_t_s = p.t;
      }
    }
  }
  for (std::size_t k = next; k < planes.size(); ++k) at[k] = p;
  // Back to the caller's plane order.
  Bunch result(planes_in.size());
  for (std::size_t j = 0; j < planes_in.size(); ++j)
    for (std::size_t k = 0; k < planes.size(); ++k)
      if (planes[k].name == planes_in[j].name && planes[k].z_m == planes_in[j].z_m) result[j] = at[k];
  if (stats) stats->add(integ.stats());
  return result;
}

TrackOutput Tracker::track_collective(const Bunch& initial, const std::vector<Plane>& screens_in,
                                      SpaceChargeSolver& sc) const {
  std::vector<double> screen_z;
  TrackOutput out = start_output(initial, screens_in, screen_z);
  const std::size_t ns = out.screens.size(), n = initial.size();
  Bunch& cur = out.final;

  std::vector<std::size_t> next(n, ns);
  std::vector<double> h_hint(n, 0.0);
  std::vector<std::int64_t> steps(n, 0);
  std::vector<unsigned char> finished(n, 0);
  double t = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    Particle& p = cur[i];
    if (!p.alive()) continue;
    bool on_plane = false;
    next[i] = first_screen(screen_z, p.z, on_plane);
    if (on_plane) out.at_screen[next[i]++][i] = p;
    if (next[i] >= ns) finished[i] = 1;
    t = std::min(t, p.t);
  }

  // Snapshot buffers for the solver (structure of arrays).
  std::vector<double> sx(n), sy(n), sz(n), sux(n), suy(n), suz(n), sq(n);
  std::vector<double> ex(n), ey(n), ez(n), bx(n), by(n), bz(n);
  std::vector<unsigned char> active(n);
  std::vector<double> held(6 * n, 0.0);  // per particle: E (V/m), B (T) of the last solve

  const std::size_t G = static_cast<std::size_t>(config_.group_size);
  const std::size_t nthreads = static_cast<std::size_t>(omp_get_max_threads());
  std::vector<std::unique_ptr<detail::GroupIntegrator>> integ(nthreads), single(nthreads);
  for (std::size_t k = 0; k < nthreads; ++k) {
    integ[k] = std::make_unique<detail::GroupIntegrator>(*beamline_, config_, G);
    single[k] = std::make_unique<detail::GroupIntegrator>(*beamline_, config_, 1);
  }
  std::vector<std::vector<Failure>> thread_failures(nthreads);
  ExceptionSlot error;

  auto any_pending = [&] {
    for (std::size_t i = 0; i < n; ++i)
      if (cur[i].alive() && !finished[i]) return true;
    return false;
  };

  while (std::isfinite(t) && any_pending()) {
    if (t >= config_.max_time_s) {
      for (std::size_t i = 0; i < n; ++i)
        if (cur[i].alive() && !finished[i]) {
          cur[i].status = Status::TimeLimit;
          cur[i].lost_z_m = cur[i].z;
          cur[i].lost_t_s = cur[i].t;
        }
      break;
    }
    // Sources at t: emitted (its state holds at t) and not lost. Fixed-order mean of gamma for the schedule.
    std::size_t n_active = 0;
    double gamma_sum = 0.0;
    bool emitting = false;  // a particle is still to leave the cathode after t
    for (std::size_t i = 0; i < n; ++i) {
      const Particle& p = cur[i];
      active[i] = (p.alive() && p.t <= t) ? 1 : 0;
      if (active[i]) {
        ++n_active;
        gamma_sum += p.gamma();
      } else if (p.alive()) {
        emitting = true;
      }
    }
    const double gamma_mean = n_active ? gamma_sum / static_cast<double>(n_active) : 1.0;
    // While the laser is on, at most sc_emission_interval_s: a particle emitted inside the interval feels the field
    // solved at its start, and the field at the cathode changes fastest then (docs/spacecharge.md, "The
    // space-charge limit at the cathode").
    double dt = std::min(config_.sc_interval_max_s, config_.sc_interval_s * gamma_mean * gamma_mean);
    if (emitting) dt = std::min(dt, config_.sc_emission_interval_s);
    if (sc.config().interval_s > 0) dt = sc.config().interval_s;
    // Probes: particles emitted inside [t, t + dt]. They carry no charge yet but feel, from their emission on, the
    // field at their emission point (docs/tracker.md, "Space-charge coupling").
    for (std::size_t i = 0; i < n; ++i)
      if (!active[i] && cur[i].alive() && cur[i].t < t + dt) active[i] = 2;
    // The field of the solve at t, held over [t, t + dt] in every particle's equations of motion.
    if (n_active > 0) {
      for (std::size_t i = 0; i < n; ++i) {
        const Particle& p = cur[i];
        sx[i] = p.x;
        sy[i] = p.y;
        sz[i] = p.z;
        sux[i] = p.ux;
        suy[i] = p.uy;
        suz[i] = p.uz;
        sq[i] = -p.weight_C;  // electrons
      }
      SpaceChargeInput in{sx.data(),  sy.data(), sz.data(),     sux.data(), suy.data(),
                          suz.data(), sq.data(), active.data(), n};
      SpaceChargeOutput so{ex.data(), ey.data(), ez.data(), bx.data(), by.data(), bz.data()};
      sc.solve(in, so);
      ++out.stats.sc_solves;
      for (std::size_t i = 0; i < n; ++i) {
        double* h = &held[6 * i];
        h[0] = ex[i];
        h[1] = ey[i];
        h[2] = ez[i];
        h[3] = bx[i];
        h[4] = by[i];
        h[5] = bz[i];
      }
    } else {
      std::fill(held.begin(), held.end(), 0.0);
    }
    const double t_next = t + dt;
    // Work for [t, t_next]: groups of the synchronized particles (index order), and the particles emitted inside the
    // interval one by one (each from its own emission time).
    struct Work {
      std::vector<std::size_t> idx;
      double sigma0;
    };
    std::vector<Work> work;
    Work cur_group{{}, t};
    for (std::size_t i = 0; i < n; ++i) {
      const Particle& p = cur[i];
      if (!p.alive() || !(p.t < t_next)) continue;
      if (p.t <= t) {
        cur_group.idx.push_back(i);
        if (cur_group.idx.size() == G) {
          work.push_back(cur_group);
          cur_group.idx.clear();
        }
      } else {
        work.push_back(Work{{i}, p.t});
      }
    }
    if (!cur_group.idx.empty()) work.push_back(cur_group);
#pragma omp parallel for schedule(dynamic, 1)
    for (std::size_t w = 0; w < work.size(); ++w) {
      try {
        const std::size_t tid = static_cast<std::size_t>(omp_get_thread_num());
        const Work& job = work[w];
        auto& integrator = job.idx.size() == 1 ? *single[tid] : *integ[tid];
        std::vector<detail::Member> members;
        double h = std::numeric_limits<double>::infinity();
        std::int64_t st = 0;
        for (std::size_t i : job.idx) {
          detail::Member m;
          m.p = &cur[i];
          m.offset_s = 0.0;
          m.next_screen = &next[i];
          m.finished = finished[i] != 0;
          m.index = i;
          m.held_eb = &held[6 * i];
          members.push_back(m);
          h = std::min(h, h_hint[i] > 0 ? h_hint[i] : 0.0);
          st = std::max(st, steps[i]);
        }
        if (!std::isfinite(h)) h = 0.0;
        auto on_cross = [&](std::size_t i, std::size_t k, const Particle& s) { out.at_screen[k][i] = s; };
        integrator.advance(members, job.sigma0, t_next, screen_z, ns - 1, false, on_cross, h, st);
        for (auto& m : members) {
          const std::size_t i = m.index;
          if (m.finished) finished[i] = 1;
          h_hint[i] = h;
          steps[i] = st;
          if (m.p->status == Status::IntegratorFailed) thread_failures[tid].push_back({i, m.failure});
        }
      } catch (...) {
        error.capture();
      }
    }
    error.rethrow();
    t = t_next;
  }
  for (std::size_t tid = 0; tid < nthreads; ++tid) {
    out.stats.add(integ[tid]->stats());
    out.stats.add(single[tid]->stats());
    for (auto& f : thread_failures[tid]) out.failures.push_back(std::move(f));
  }
  std::sort(out.failures.begin(), out.failures.end(),
            [](const Failure& a, const Failure& b) { return a.index < b.index; });
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t k = next[i]; k < ns; ++k) out.at_screen[k][i] = cur[i];
  return out;
}

}  // namespace photoinj::physics
