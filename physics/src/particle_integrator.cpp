// SPDX-License-Identifier: GPL-3.0-or-later
// Groups of particles with SUNDIALS: the Lorentz right-hand side, the ERKStep and CVODE-Adams steppers (with the
// per-particle max-WRMS error norm), and the per-step bookkeeping (screen crossings, cathode and aperture losses on
// the dense output). docs/tracker.md.
#include "particle_integrator.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "photoinj/common/units.hpp"
#include "photoinj/physics/detail/linear_combination.hpp"
#include "sundials_wrap.hpp"

namespace photoinj::physics::detail {

namespace {
constexpr double c = constants::c_m_per_s;
/// q / (m c^2) for an electron, 1/V.
constexpr double q_over_mc2 = -1.0 / constants::m_e_c2_eV;
constexpr std::size_t S = 6;  // state components per particle

/// The error norm of a group: max over particles of the WRMS norm of that particle's 6 components, so that each
/// particle meets the tolerances as if integrated alone (the plain WRMS norm over the whole vector would dilute one
/// particle's error by the group size). A max is independent of summation order: deterministic.
sunrealtype group_wrms_norm(N_Vector x, N_Vector w) {
  const sunindextype n = N_VGetLength(x);
  const double* xd = N_VGetArrayPointer(x);
  const double* wd = N_VGetArrayPointer(w);
  double worst = 0.0;
  for (sunindextype b = 0; b + static_cast<sunindextype>(S) <= n; b += S) {
    double s = 0.0;
    for (std::size_t j = 0; j < S; ++j) {
      const double v = xd[b + j] * wd[b + j];
      s += v * v;
    }
    worst = std::max(worst, s);
  }
  return std::sqrt(worst / static_cast<double>(S));
}

/// SUNDIALS error handler: keep the message for the failure report instead of printing it.
void store_message(int /*code*/, const char* module, const char* function, char* msg, void* user) {
  auto* s = static_cast<Stepper*>(user);
  s->last_message = std::string(module ? module : "") + "::" + (function ? function : "") + ": " + (msg ? msg : "");
}

/// N_VLinearCombination with the library's arithmetic but optimized (detail/linear_combination.hpp). Fewer than
/// three vectors (the library's scale and linear-sum special cases), more than kMaxVectors, or an X[i] (i >= 1)
/// that is z: the library's own function.
int fast_linear_combination(int nvec, sunrealtype* c, N_Vector* X, N_Vector z) {
  constexpr int kMaxVectors = 32;  // ERK tables have at most 13 stages (+1 for the solution)
  if (nvec < 3 || nvec > kMaxVectors) return N_VLinearCombination_Serial(nvec, c, X, z);
  std::array<const double*, kMaxVectors> x{};
  double* zd = N_VGetArrayPointer_Serial(z);
  for (int i = 0; i < nvec; ++i) {
    if (i > 0 && X[i] == z) return N_VLinearCombination_Serial(nvec, c, X, z);
    x[static_cast<std::size_t>(i)] = N_VGetArrayPointer_Serial(X[i]);
  }
  linear_combination(nvec, c, x.data(), zd, static_cast<std::size_t>(N_VGetLength_Serial(z)));
  return 0;
}

/// State vector with fused operations, the optimized linear combination and the group norm; SUNDIALS' clones
/// inherit all three.
void prepare_state_vector(sundials::Vector& v) {
  for (sunindextype i = 0; i < N_VGetLength(v.get()); ++i) v[static_cast<std::size_t>(i)] = 0.0;
  v.get()->ops->nvwrmsnorm = &group_wrms_norm;
  v.get()->ops->nvlinearcombination = &fast_linear_combination;
}

void fill_atol(sundials::Vector& atol, const TrackingConfig& cfg) {
  const auto n = static_cast<std::size_t>(N_VGetLength(atol.get()));
  for (std::size_t i = 0; i < n; ++i) atol[i] = (i % S) < 3 ? cfg.atol_position_m : cfg.atol_momentum;
}

class ErkStepper final : public Stepper {
 public:
  ErkStepper(const TrackingConfig& cfg, GroupRhs& rhs, std::size_t members)
      : n_(static_cast<sunindextype>(S * members)),
        y_(n_, ctx_),
        atol_(n_, ctx_),
        work_(n_, ctx_),
        mem_(create(y_, ctx_)) {
    using sundials::check;
    fill_atol(atol_, cfg);
    check(ERKStepSVtolerances(mem_.get(), cfg.rtol, atol_.get()), "ERKStepSVtolerances");
    check(ERKStepSetUserData(mem_.get(), &rhs), "ERKStepSetUserData");
    const std::string table = cfg.erk_table_name();
    check(ERKStepSetTableName(mem_.get(), table.c_str()), "ERKStepSetTableName");
    check(ERKStepSetMaxStep(mem_.get(), cfg.max_step_m), "ERKStepSetMaxStep");
    check(ERKStepSetMaxNumSteps(mem_.get(), -1), "ERKStepSetMaxNumSteps");  // steps are counted by the caller
    check(ERKStepSetErrHandlerFn(mem_.get(), &store_message, this), "ERKStepSetErrHandlerFn");
    initial_step_ = cfg.initial_step_m;
  }
  void reinit(double tau0, const double* y0, double h0, double tau_stop) override {
    using sundials::check;
    std::copy(y0, y0 + n_, y_.data());
    check(ERKStepReInit(mem_.get(), &sundials::rhs_trampoline<GroupRhs>, tau0, y_.get()), "ERKStepReInit");
    check(ERKStepSetInitStep(mem_.get(), h0 > 0 ? h0 : initial_step_), "ERKStepSetInitStep");
    check(ERKStepSetStopTime(mem_.get(), tau_stop), "ERKStepSetStopTime");
    tau_stop_ = tau_stop;
  }
  void reset(double tau, const double* y) override {
    std::copy(y, y + n_, y_.data());
    sundials::check(ERKStepReset(mem_.get(), tau, y_.get()), "ERKStepReset");
    // ERKStepReset clears the stop time (arkInit's reset leaves tstopset false): without setting it again the
    // integrator steps past the interval's end, and the state stored as the end's is one of a later time.
    sundials::check(ERKStepSetStopTime(mem_.get(), tau_stop_), "ERKStepSetStopTime");
  }
  int step(double* y, double& tau) override {
    const int flag = ERKStepEvolve(mem_.get(), tau_stop_, y_.get(), &tau, ARK_ONE_STEP);
    std::copy(y_.data(), y_.data() + n_, y);
    return flag;
  }
  int dky(double tau, double* y) override {
    const int flag = ERKStepGetDky(mem_.get(), tau, 0, work_.get());
    std::copy(work_.data(), work_.data() + n_, y);
    return flag;
  }
  double last_step() override {
    double h = 0;
    ERKStepGetLastStep(mem_.get(), &h);
    return h;
  }
  double next_step() override {
    double h = 0;
    ERKStepGetCurrentStep(mem_.get(), &h);
    return h;
  }
  void add_stats(SolverStats& s) override {
    long nst = 0, natt = 0, nfe = 0, netf = 0;
    ERKStepGetNumSteps(mem_.get(), &nst);
    ERKStepGetNumStepAttempts(mem_.get(), &natt);
    ERKStepGetNumRhsEvals(mem_.get(), &nfe);
    ERKStepGetNumErrTestFails(mem_.get(), &netf);
    s.steps += nst;
    s.step_attempts += natt;
    s.rhs_evals += nfe;
    s.error_test_failures += netf;
  }
  std::string flag_name(int flag) override {
    char* n = ERKStepGetReturnFlagName(flag);
    std::string out = n ? n : std::to_string(flag);
    free(n);  // NOLINT: allocated by SUNDIALS with malloc
    return out;
  }

 private:
  static void* create(sundials::Vector& y, SUNContext ctx) {
    prepare_state_vector(y);
    return ERKStepCreate(&sundials::rhs_trampoline<GroupRhs>, 0.0, y.get(), ctx);
  }
  sundials::Context ctx_;
  sunindextype n_;
  sundials::Vector y_, atol_, work_;
  sundials::ErkMemory mem_;
  double initial_step_ = 0.0;
  double tau_stop_ = 0.0;
};

class CvodeAdamsStepper final : public Stepper {
 public:
  CvodeAdamsStepper(const TrackingConfig& cfg, GroupRhs& rhs, std::size_t members)
      : n_(static_cast<sunindextype>(S * members)),
        y_(n_, ctx_),
        atol_(n_, ctx_),
        work_(n_, ctx_),
        mem_(CVodeCreate(CV_ADAMS, ctx_)),
        nls_(create_nls(y_, ctx_)) {
    using sundials::check;
    check(CVodeInit(mem_.get(), &sundials::rhs_trampoline<GroupRhs>, 0.0, y_.get()), "CVodeInit");
    fill_atol(atol_, cfg);
    check(CVodeSVtolerances(mem_.get(), cfg.rtol, atol_.get()), "CVodeSVtolerances");
    check(CVodeSetUserData(mem_.get(), &rhs), "CVodeSetUserData");
    check(CVodeSetNonlinearSolver(mem_.get(), nls_.get()), "CVodeSetNonlinearSolver");
    check(CVodeSetMaxOrd(mem_.get(), cfg.adams_max_order), "CVodeSetMaxOrd");
    check(CVodeSetMaxStep(mem_.get(), cfg.max_step_m), "CVodeSetMaxStep");
    check(CVodeSetMaxNumSteps(mem_.get(), -1), "CVodeSetMaxNumSteps");
    check(CVodeSetMaxHnilWarns(mem_.get(), -1), "CVodeSetMaxHnilWarns");
    check(CVodeSetErrHandlerFn(mem_.get(), &store_message, this), "CVodeSetErrHandlerFn");
    initial_step_ = cfg.initial_step_m;
  }
  void reinit(double tau0, const double* y0, double h0, double tau_stop) override {
    using sundials::check;
    std::copy(y0, y0 + n_, y_.data());
    check(CVodeReInit(mem_.get(), tau0, y_.get()), "CVodeReInit");
    check(CVodeSetInitStep(mem_.get(), h0 > 0 ? h0 : initial_step_), "CVodeSetInitStep");
    check(CVodeSetStopTime(mem_.get(), tau_stop), "CVodeSetStopTime");
    tau_stop_ = tau_stop;
  }
  void reset(double tau, const double* y) override {
    // A multistep method's history is invalid once the right-hand side changes: restart from here.
    double h = std::abs(last_step());
    reinit(tau, y, h, tau_stop_);
  }
  int step(double* y, double& tau) override {
    const int flag = CVode(mem_.get(), tau_stop_, y_.get(), &tau, CV_ONE_STEP);
    std::copy(y_.data(), y_.data() + n_, y);
    return flag;
  }
  int dky(double tau, double* y) override {
    const int flag = CVodeGetDky(mem_.get(), tau, 0, work_.get());
    std::copy(work_.data(), work_.data() + n_, y);
    return flag;
  }
  double last_step() override {
    double h = 0;
    CVodeGetLastStep(mem_.get(), &h);
    return h;
  }
  double next_step() override {
    double h = 0;
    CVodeGetCurrentStep(mem_.get(), &h);
    return h;
  }
  void add_stats(SolverStats& s) override {
    long nst = 0, nfe = 0, netf = 0;
    CVodeGetNumSteps(mem_.get(), &nst);
    CVodeGetNumRhsEvals(mem_.get(), &nfe);
    CVodeGetNumErrTestFails(mem_.get(), &netf);
    s.steps += nst;
    s.step_attempts += nst + netf;
    s.rhs_evals += nfe;
    s.error_test_failures += netf;
  }
  std::string flag_name(int flag) override {
    char* n = CVodeGetReturnFlagName(flag);
    std::string out = n ? n : std::to_string(flag);
    free(n);  // NOLINT: allocated by SUNDIALS with malloc
    return out;
  }

 private:
  static SUNNonlinearSolver create_nls(sundials::Vector& y, SUNContext ctx) {
    prepare_state_vector(y);
    return SUNNonlinSol_FixedPoint(y.get(), 0, ctx);
  }
  sundials::Context ctx_;
  sunindextype n_;
  sundials::Vector y_, atol_, work_;
  sundials::CvodeMemory mem_;
  sundials::NonlinearSolver nls_;
  double initial_step_ = 0.0;
  double tau_stop_ = 0.0;
};

void to_block(const Particle& p, double* y) {
  y[0] = p.x;
  y[1] = p.y;
  y[2] = p.z;
  y[3] = p.ux;
  y[4] = p.uy;
  y[5] = p.uz;
}
void from_block(const double* y, double t_s, Particle& p) {
  p.x = y[0];
  p.y = y[1];
  p.z = y[2];
  p.ux = y[3];
  p.uy = y[4];
  p.uz = y[5];
  p.t = t_s;
}

/// Marks a member lost, why, with the state ys at tau (c sigma, m).
void lose(Member& m, Status why, const double* ys, double tau_m) {
  from_block(ys, tau_m / c + m.offset_s, *m.p);
  m.p->status = why;
  m.p->lost_z_m = ys[2];
  m.p->lost_t_s = tau_m / c + m.offset_s;
}

}  // namespace

void GroupRhs::init_rf(const fieldmaps::Beamline& bl, std::size_t capacity) {
  const std::size_t ne = bl.elements.size();
  rf_omega.assign(ne, 0.0);
  for (std::size_t k = 0; k < ne; ++k)
    if (const auto* cav = std::get_if<fieldmaps::RFCavity>(&bl.elements[k])) rf_omega[k] = cav->omega_rad_per_s();
  rf_member_cs.assign(2 * ne * capacity, 0.0);
  rf_now.assign(2 * ne, 0.0);
  rf_phased.assign(2 * ne, 0.0);
}

void GroupRhs::set_rf_member(std::size_t i, double offset) {
  const std::size_t ne = rf_omega.size();
  double* m = &rf_member_cs[2 * ne * i];
  for (std::size_t k = 0; k < ne; ++k) {
    if (rf_omega[k] == 0.0) continue;
    const double ph = rf_omega[k] * offset + std::get<fieldmaps::RFCavity>(beamline->elements[k]).phase_rad;
    m[2 * k] = std::cos(ph);
    m[2 * k + 1] = std::sin(ph);
  }
}

int GroupRhs::eval(double tau, const double* y, double* ydot) {
  const double sigma = tau / c;
  const std::size_t ne = rf_omega.size();
  for (std::size_t k = 0; k < ne; ++k)
    if (rf_omega[k] != 0.0) {
      rf_now[2 * k] = std::cos(rf_omega[k] * sigma);
      rf_now[2 * k + 1] = std::sin(rf_omega[k] * sigma);
    }
  for (std::size_t i = 0; i < frozen.size(); ++i) {
    const double* s = y + S * i;
    double* d = ydot + S * i;
    if (i >= n || frozen[i]) {
      for (std::size_t j = 0; j < S; ++j) d[j] = 0.0;
      continue;
    }
    const double ux = s[3], uy = s[4], uz = s[5];
    const double gamma = std::sqrt(1.0 + ux * ux + uy * uy + uz * uz);
    if (!std::isfinite(gamma) || !std::isfinite(s[0]) || !std::isfinite(s[1]) || !std::isfinite(s[2]))
      return 1;  // recoverable: the integrator retries with a smaller step
    const double bx = ux / gamma, by = uy / gamma, bz = uz / gamma;
    const double* m = &rf_member_cs[2 * ne * i];
    for (std::size_t k = 0; k < ne; ++k)
      if (rf_omega[k] != 0.0) {
        const double cn = rf_now[2 * k], sn = rf_now[2 * k + 1], cm = m[2 * k], sm = m[2 * k + 1];
        rf_phased[2 * k] = cn * cm - sn * sm;
        rf_phased[2 * k + 1] = sn * cm + cn * sm;
      }
    fieldmaps::FieldEB f = beamline->field(s[0], s[1], s[2], sigma + offset_s[i], rf_phased.data());
    if (any_held) {
      const double* h = &held_eb[6 * i];
      f.E[0] += h[0];
      f.E[1] += h[1];
      f.E[2] += h[2];
      f.B[0] += h[3];
      f.B[1] += h[4];
      f.B[2] += h[5];
      if (any_slope) {
        const double* g = &held_slope[6 * i];
        const double dt = sigma + offset_s[i] - held_t0_s[i];
        f.E[0] += dt * g[0];
        f.E[1] += dt * g[1];
        f.E[2] += dt * g[2];
        f.B[0] += dt * g[3];
        f.B[1] += dt * g[4];
        f.B[2] += dt * g[5];
      }
    }
    d[0] = bx;
    d[1] = by;
    d[2] = bz;
    // du/dtau = q/(m c^2) (E + c beta x B)
    d[3] = q_over_mc2 * (f.E[0] + c * (by * f.B[2] - bz * f.B[1]));
    d[4] = q_over_mc2 * (f.E[1] + c * (bz * f.B[0] - bx * f.B[2]));
    d[5] = q_over_mc2 * (f.E[2] + c * (bx * f.B[1] - by * f.B[0]));
  }
  return 0;
}

std::unique_ptr<Stepper> make_stepper(const TrackingConfig& config, GroupRhs& rhs, std::size_t n_members) {
  if (config.method == TrackingConfig::Method::CVODEAdams)
    return std::make_unique<CvodeAdamsStepper>(config, rhs, n_members);
  return std::make_unique<ErkStepper>(config, rhs, n_members);
}

GroupIntegrator::GroupIntegrator(const fieldmaps::Beamline& beamline, const TrackingConfig& config,
                                 std::size_t capacity)
    : beamline_(beamline), config_(config), capacity_(std::max<std::size_t>(1, capacity)) {
  rhs_.beamline = &beamline_;
  rhs_.offset_s.assign(capacity_, 0.0);
  rhs_.frozen.assign(capacity_, 1);
  rhs_.held_eb.assign(6 * capacity_, 0.0);
  rhs_.init_rf(beamline_, capacity_);
  rhs_.held_slope.assign(6 * capacity_, 0.0);
  rhs_.held_t0_s.assign(capacity_, 0.0);
  stepper_ = make_stepper(config_, rhs_, capacity_);
  y_.assign(S * capacity_, 0.0);
  yprev_ = ywork_ = y_;
  done_.assign(capacity_, 0);
  // Irises: nodes where the piecewise-linear radius has a local minimum. A particle between two step ends could
  // pass one outside the bore although both ends are inside; those planes are checked on the dense output.
  const auto& a = beamline_.aperture;
  for (std::size_t k = 0; k < a.z_m.size(); ++k) {
    const bool lower_left = (k == 0) || a.radius_m[k] <= a.radius_m[k - 1];
    const bool lower_right = (k + 1 == a.z_m.size()) || a.radius_m[k] <= a.radius_m[k + 1];
    if (lower_left && lower_right) iris_z_.push_back(a.z_m[k]);
  }
}

GroupIntegrator::~GroupIntegrator() = default;

double GroupIntegrator::aperture_excess(const double* y) const {
  const double R = beamline_.aperture.radius_at(y[2]);
  if (!std::isfinite(R)) return -std::numeric_limits<double>::infinity();
  return y[0] * y[0] + y[1] * y[1] - R * R;
}

/// Root of g(position of member `member` at tau) on [ta, tb] within the last step [tau_prev, tau_now], with
/// g(ta) = fa and g(tb) = fb of opposite signs (or fa = 0). The search runs on the cubic Hermite interpolant of the
/// member's position (end points and velocities u/gamma of the step: no integrator call), with the Illinois variant
/// of regula falsi (Dowell & Jarratt, BIT 11 (1971) 168), superlinear and bracketing. Then one call of the
/// integrator's own dense output (ARKODE: Hermite of degree 5) gives the whole state at the root, in ywork.
template <class G>
double GroupIntegrator::find_crossing(double ta, double fa, double tb, double fb, std::size_t member, G g,
                                      double* ywork, double plane_z) {
  const double* y0 = &yprev_[S * member];
  const double* y1 = &y_[S * member];
  const double t0 = tau_prev_, h = tau_now_ - tau_prev_;
  const double g0 = std::sqrt(1.0 + y0[3] * y0[3] + y0[4] * y0[4] + y0[5] * y0[5]);
  const double g1 = std::sqrt(1.0 + y1[3] * y1[3] + y1[4] * y1[4] + y1[5] * y1[5]);
  auto position = [&](double tau, double* pos) {
    const double s = (tau - t0) / h, s2 = s * s, s3 = s2 * s;
    const double h00 = 2 * s3 - 3 * s2 + 1, h10 = s3 - 2 * s2 + s, h01 = -2 * s3 + 3 * s2, h11 = s3 - s2;
    for (int j = 0; j < 3; ++j)
      pos[j] = h00 * y0[j] + h10 * h * y0[3 + j] / g0 + h01 * y1[j] + h11 * h * y1[3 + j] / g1;
  };
  const double tol = 4.0 * std::numeric_limits<double>::epsilon() * std::max(1.0, std::abs(tb));
  double tc = tb;
  if (fa == 0.0) {
    tc = ta;
  } else {
    for (int it = 0; it < 100 && std::abs(tb - ta) > tol; ++it) {
      tc = (ta * fb - tb * fa) / (fb - fa);
      if (!(tc > std::min(ta, tb) && tc < std::max(ta, tb))) tc = 0.5 * (ta + tb);
      double pos[3];
      position(tc, pos);
      const double fc = g(pos);
      if (fc == 0.0) break;
      if ((fc > 0) == (fb > 0)) {
        fa *= 0.5;  // Illinois: the retained end point's value is halved
      } else {
        ta = tb;
        fa = fb;
      }
      tb = tc;
      fb = fc;
    }
  }
  stepper_->dky(tc, ywork);
  ++stats_.interpolations;
  if (std::isfinite(plane_z)) {
    // A plane z = plane_z: polish the root on the integrator's own (more accurate) dense output with Newton steps,
    // dz/dtau = u_z/gamma. In a drift the cubic is exact and nothing is done.
    for (int it = 0; it < 3; ++it) {
      const double* s = ywork + S * member;
      const double gz = s[2] - plane_z;
      if (std::abs(gz) <= 1e-14 * std::max(1.0, std::abs(plane_z))) break;
      const double vz = s[5] / std::sqrt(1.0 + s[3] * s[3] + s[4] * s[4] + s[5] * s[5]);
      if (!(std::abs(vz) > 0)) break;
      const double tn = std::clamp(tc - gz / vz, std::min(t0, t0 + h), std::max(t0, t0 + h));
      if (tn == tc) break;
      tc = tn;
      stepper_->dky(tc, ywork);
      ++stats_.interpolations;
    }
  }
  return tc;
}

std::size_t GroupIntegrator::load(std::vector<Member>& members, const AdvanceRequest& request) {
  const std::size_t n = members.size();
  const double tau0 = c * request.sigma_start_s;
  rhs_.n = n;
  std::fill(rhs_.frozen.begin(), rhs_.frozen.end(), 1);
  std::fill(done_.begin(), done_.end(), 0);
  std::fill(y_.begin(), y_.end(), 0.0);
  std::size_t moving = 0;
  rhs_.any_held = false;
  rhs_.any_slope = false;
  for (std::size_t i = 0; i < n; ++i) {
    Member& m = members[i];
    rhs_.offset_s[i] = m.offset_s;
    rhs_.any_held = rhs_.any_held || m.held_eb != nullptr;
    rhs_.any_slope = rhs_.any_slope || (m.held_eb != nullptr && m.held_slope != nullptr);
    for (std::size_t j = 0; j < 6; ++j) {
      rhs_.held_eb[6 * i + j] = m.held_eb ? m.held_eb[j] : 0.0;
      rhs_.held_slope[6 * i + j] = (m.held_eb && m.held_slope) ? m.held_slope[j] : 0.0;
    }
    rhs_.held_t0_s[i] = m.held_t0_s;
    rhs_.set_rf_member(i, m.offset_s);
    to_block(*m.p, &y_[S * i]);
    if (!m.p->alive()) continue;
    if (aperture_excess(&y_[S * i]) > 0.0) {  // already outside the aperture where it starts
      lose(m, Status::LostAperture, &y_[S * i], tau0);
      continue;
    }
    if (request.finish == FinishPolicy::Freeze && m.finished) continue;
    rhs_.frozen[i] = 0;
    ++moving;
  }
  return moving;
}

void GroupIntegrator::recover_from_failure(std::vector<Member>& members, const AdvanceRequest& request,
                                           const CrossFn& on_cross, StepState& state, int flag, double tau_prev) {
  const std::size_t n = members.size();
  if (n > 1) {
    // One member may be the culprit: go on with each remaining member alone from the last good state.
    std::vector<std::size_t> rest;
    for (std::size_t i = 0; i < n; ++i)
      if (!rhs_.frozen[i] && !done_[i]) {
        from_block(&yprev_[S * i], tau_prev / c + members[i].offset_s, *members[i].p);
        rest.push_back(i);
      }
    stepper_->add_stats(stats_);
    AdvanceRequest rest_request = request;
    rest_request.sigma_start_s = tau_prev / c;
    advance_singly(members, rest, rest_request, on_cross, state);
    return;
  }
  std::string msg = stepper_->flag_name(flag);
  if (rhs_.error) {
    try {
      std::rethrow_exception(rhs_.error);
    } catch (const std::exception& e) {
      msg += std::string(" (field evaluation: ") + e.what() + ")";
    } catch (...) {
      msg += " (field evaluation failed)";
    }
  } else if (!stepper_->last_message.empty()) {
    msg += " (" + stepper_->last_message + ")";
  }
  members[0].failure = msg;
  ++stats_.failures;
  lose(members[0], Status::IntegratorFailed, &yprev_[0], tau_prev);
}

GroupIntegrator::StepLoss GroupIntegrator::find_loss(const Member& m, std::size_t i) {
  const double tau_prev = tau_prev_, tau = tau_now_;
  const double* yi = &y_[S * i];
  const double* yp = &yprev_[S * i];
  StepLoss loss;
  if (m.p->cathode_armed && yi[2] < 0.0) {
    loss.tau_m = find_crossing(
        tau_prev, -yp[2], tau, -yi[2], i, [](const double* s) { return -s[2]; }, ywork_.data(), 0.0);
    std::copy(&ywork_[S * i], &ywork_[S * i] + S, loss.y);
    loss.y[2] = 0.0;
    loss.why = Status::LostCathode;
  }
  auto aperture_loss = [&](double ta, double fa, double tb, double fb) {
    const double t_ap = find_crossing(
        ta, fa, tb, fb, i, [this](const double* s) { return aperture_excess(s); }, ywork_.data());
    if (t_ap < loss.tau_m) {
      loss.tau_m = t_ap;
      std::copy(&ywork_[S * i], &ywork_[S * i] + S, loss.y);
      loss.why = Status::LostAperture;
    }
  };
  const double ex_prev = aperture_excess(yp), ex_now = aperture_excess(yi);
  if (ex_now > 0.0) {
    aperture_loss(tau_prev, ex_prev, tau, ex_now);
  } else if (!iris_z_.empty()) {
    // Irises passed inside the step: check the radius on their planes when the particle is near the wall.
    const double zlo = std::min(yp[2], yi[2]), zhi = std::max(yp[2], yi[2]);
    const double r2 = std::max(yp[0] * yp[0] + yp[1] * yp[1], yi[0] * yi[0] + yi[1] * yi[1]);
    auto it = std::upper_bound(iris_z_.begin(), iris_z_.end(), zlo);
    for (; it != iris_z_.end() && *it < zhi; ++it) {
      const double R = beamline_.aperture.radius_at(*it);
      if (r2 < 0.64 * R * R) continue;  // far from the wall (the radius changes little within a step)
      const double zi = *it;
      const double t_i = find_crossing(
          tau_prev, yp[2] - zi, tau, yi[2] - zi, i, [zi](const double* s) { return s[2] - zi; }, ywork_.data(), zi);
      double ymid[S];
      std::copy(&ywork_[S * i], &ywork_[S * i] + S, ymid);
      const double ex_mid = aperture_excess(ymid);
      if (ex_mid > 0.0) {
        aperture_loss(tau_prev, ex_prev, t_i, ex_mid);
        break;
      }
    }
  }
  return loss;
}

void GroupIntegrator::cross_screens(Member& m, std::size_t i, double tau_loss, const AdvanceRequest& request,
                                    const CrossFn& on_cross) {
  const double tau_prev = tau_prev_, tau = tau_now_;
  const double* yi = &y_[S * i];
  const double* yp = &yprev_[S * i];
  const std::span<const double> screen_z = request.screen_z_m;
  std::size_t& next = *m.next_screen;
  while (next < screen_z.size() && yp[2] < screen_z[next] && yi[2] >= screen_z[next]) {
    const double zs = screen_z[next];
    const double t_s = find_crossing(
        tau_prev, yp[2] - zs, tau, yi[2] - zs, i, [zs](const double* s) { return s[2] - zs; }, ywork_.data(), zs);
    if (t_s > tau_loss) break;
    Particle at = *m.p;
    from_block(&ywork_[S * i], t_s / c + m.offset_s, at);
    at.z = zs;
    on_cross(m.index, next, at);
    if (next + 1 == screen_z.size()) m.finished = true;
    ++next;
  }
}

bool GroupIntegrator::watch(Member& m, std::size_t i, const AdvanceRequest& request, const CrossFn& on_cross,
                            bool& froze) {
  const double* yi = &y_[S * i];
  const StepLoss loss = find_loss(m, i);
  cross_screens(m, i, loss.tau_m, request, on_cross);
  if (loss.why != Status::Alive) {  // (after any screens it crossed first)
    lose(m, loss.why, loss.y, loss.tau_m);
    rhs_.frozen[i] = 1;
    froze = true;
    return false;
  }
  if (!m.p->cathode_armed && yi[2] >= 0.0) m.p->cathode_armed = true;
  if (m.finished && request.finish == FinishPolicy::Freeze) {
    // Done: its state stays as it was on the last screen's plane. It keeps moving in the ODE (no reset of the
    // integrator: its members are alike and finish within a few steps of each other) but is no longer watched.
    if (!done_[i]) {
      done_[i] = 1;
      from_block(yi, tau_now_ / c + m.offset_s, *m.p);
    }
    return false;
  }
  return true;
}

void GroupIntegrator::stop_at_step_limit(std::vector<Member>& members) {
  for (std::size_t i = 0; i < members.size(); ++i)
    if (!rhs_.frozen[i] && !done_[i]) {
      lose(members[i], Status::StepLimit, &y_[S * i], tau_now_);
      rhs_.frozen[i] = 1;
    }
}

void GroupIntegrator::store_moving(std::vector<Member>& members, const AdvanceRequest& request, double tau) {
  const double tau_stop = c * request.sigma_stop_s;
  for (std::size_t i = 0; i < members.size(); ++i)
    if (!rhs_.frozen[i] && !done_[i])
      from_block(&y_[S * i], (tau >= tau_stop ? request.sigma_stop_s : tau / c) + members[i].offset_s, *members[i].p);
}

void GroupIntegrator::advance(std::vector<Member>& members, const AdvanceRequest& request, const CrossFn& on_cross,
                              StepState& state) {
  const std::size_t n = members.size();
  if (n == 0) return;
  if (n > capacity_) throw Error("GroupIntegrator: group larger than its capacity");
  const double tau0 = c * request.sigma_start_s, tau_stop = c * request.sigma_stop_s;
  if (!(tau0 < tau_stop)) return;
  const std::size_t moving = load(members, request);
  if (moving == 0) return;
  rhs_.error = nullptr;
  stepper_->last_message.clear();
  stepper_->reinit(tau0, y_.data(), state.h_m, tau_stop);
  stats_.particles += static_cast<std::int64_t>(moving);
  ++stats_.groups;
  double tau = tau0;
  std::size_t watched = moving;  // members advanced by the next step
  // The step carried to the next advance: the controller's last proposal that the stop time did not cut; when there
  // is none (the interval ends before the step the fields allow, as in a drift), twice the largest step taken, so
  // that the next advance probes a longer step (a too long one fails the error test once and the controller
  // shortens it). Carrying the last, cut, step instead would start every following interval with a sliver and one
  // step more; carrying the first step would never let it grow.
  double h_proposed = 0.0, h_largest = 0.0;
  while (true) {
    yprev_ = y_;
    const double tau_prev = tau;
    const int flag = stepper_->step(y_.data(), tau);
    tau_prev_ = tau_prev;
    tau_now_ = tau;
    // The members' states are stored as the interval end's (store_moving): a step past it would give them a later
    // time's state under the end's time, a slip of up to a step (0.1 m of c t in a drift) in each particle's clock.
    if (flag >= 0 && tau > tau_stop)
      throw Error("GroupIntegrator: the integrator stepped past the interval's end (c t = " + std::to_string(tau) +
                  " m > " + std::to_string(tau_stop) + " m)");
    if (flag < 0) {
      recover_from_failure(members, request, on_cross, state, flag, tau_prev);
      if (n > 1) return;  // the members went on one by one
      break;
    }
    ++state.steps;
    stats_.particle_steps += static_cast<std::int64_t>(watched);
    h_largest = std::max(h_largest, std::abs(stepper_->last_step()));
    if (tau < tau_stop) {
      const double p = std::abs(stepper_->next_step());
      if (p < 0.999 * (tau_stop - tau)) h_proposed = p;  // (else it is the remainder: cut to the stop time)
    }
    bool froze = false;
    std::size_t still = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (rhs_.frozen[i] || done_[i]) continue;
      if (watch(members[i], i, request, on_cross, froze)) ++still;
    }
    watched = still;
    if (still == 0) break;
    if (tau >= tau_stop) break;
    if (state.steps >= config_.max_steps) {
      stop_at_step_limit(members);
      break;
    }
    if (froze) stepper_->reset(tau, y_.data());
  }
  store_moving(members, request, tau);
  state.h_m = h_proposed > 0.0 ? h_proposed : 2.0 * h_largest;
  stepper_->add_stats(stats_);
}

void GroupIntegrator::advance_singly(std::vector<Member>& members, const std::vector<std::size_t>& which,
                                     const AdvanceRequest& request, const CrossFn& on_cross, StepState& state) {
  if (!single_) single_ = std::make_unique<GroupIntegrator>(beamline_, config_, 1);
  const std::int64_t steps0 = state.steps;
  std::int64_t most = steps0;
  for (std::size_t i : which) {
    std::vector<Member> one{members[i]};
    StepState s{state.h_m, steps0};
    single_->advance(one, request, on_cross, s);
    members[i].finished = one[0].finished;
    members[i].failure = one[0].failure;
    most = std::max(most, s.steps);
  }
  state.steps = most;
  stats_.add(single_->stats());
  single_->stats() = SolverStats{};
}

}  // namespace photoinj::physics::detail
