#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// A group of particles integrated as one ODE system with SUNDIALS (one integrator per thread, re-initialized per
// group), with screen crossings, cathode and aperture losses found per particle on the dense output.
// Private to physics/; docs/tracker.md, "Numerics", explains the grouping.
//
// Independent variable: tau = c sigma (m), where particle i's lab time is t_i = sigma + offset_i. Without space charge
// offset_i is the particle's emission (start) time, so every member of a group starts at sigma = 0 and they share
// steps while each sees the fields at its own time; with space charge offsets are 0 and sigma is the lab time.
// The step controller's error norm is the largest per-particle WRMS norm of the group (not the RMS over the whole
// vector), so each particle meets the tolerances as if it were integrated alone.

#include <exception>
#include <functional>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/physics/particles.hpp"
#include "photoinj/physics/tracker.hpp"
#include "photoinj/physics/tracking_config.hpp"

namespace photoinj::physics::detail {

/// Lorentz force for a group, in tau = c sigma (m):
///   dx_i/dtau = u_i / gamma_i,   du_i/dtau = (q / (m c^2)) (E + c (u_i/gamma_i) x B)(x_i, tau/c + offset_i),
///   q/(m c^2) = -1 / (511 kV) for electrons. Frozen members (lost, finished, padding) have zero derivative.
struct GroupRhs {
  const fieldmaps::Beamline* beamline = nullptr;
  std::size_t n = 0;             ///< members in use (<= capacity)
  std::vector<double> offset_s;  ///< per member, s
  std::vector<unsigned char> frozen;
  /// Per member, an extra lab-frame field held constant over the advance (the space-charge field of the last solve):
  /// E_x, E_y, E_z in V/m then B_x, B_y, B_z in T. Zero without space charge.
  std::vector<double> held_eb;
  /// Per member, the held field's rate of change (the same 6 components per s) and the time it refers to (s): the
  /// member sees held_eb + (t - held_t0_s) held_slope at its lab time t. Zero for a field held constant.
  std::vector<double> held_slope;
  std::vector<double> held_t0_s;
  bool any_held = false;   ///< some member has a held field (else held_eb is all zero and skipped)
  bool any_slope = false;  ///< some member's held field varies (else held_slope is all zero and skipped)
  /// The RF cavities' time factors by angle addition: cos(omega (sigma + offset) + phase) = cos(omega sigma)
  /// cos(omega offset + phase) - sin(omega sigma) sin(omega offset + phase), and the like for the sine. The member
  /// factors are set per advance (set_rf_member), the time factors once per evaluation: one cosine and sine per
  /// cavity and evaluation instead of one per cavity, evaluation and particle.
  std::vector<double> rf_omega;      ///< per beamline element: omega, rad/s (0: not an RF cavity)
  std::vector<double> rf_member_cs;  ///< per member and element: cos, sin of (omega offset + phase)
  std::vector<double> rf_now;        ///< per element: cos, sin of omega sigma (scratch of eval)
  std::vector<double> rf_phased;     ///< per element: cos, sin of omega t + phase of one member (scratch of eval)
  /// Sizes the RF tables for the beamline's elements and `capacity` members.
  void init_rf(const fieldmaps::Beamline& beamline, std::size_t capacity);
  /// Member i's factors for its time offset (s).
  void set_rf_member(std::size_t i, double offset);
  std::exception_ptr error;
  int eval(double tau, const double* y, double* ydot);
  void fail(std::exception_ptr e) { error = std::move(e); }
};

/// Abstract one-step integrator over the 6 * capacity state vector in tau.
class Stepper {
 public:
  virtual ~Stepper() = default;
  /// Restart from (tau0, y0) with a first-step guess h0 (0: the integrator's estimate), never stepping past tau_stop.
  virtual void reinit(double tau0, const double* y0, double h0, double tau_stop) = 0;
  /// The right-hand side changed at the current point (a member froze): drop cached derivatives, keep step history.
  virtual void reset(double tau, const double* y) = 0;
  /// One internal step; y and tau receive the new state. Returns the SUNDIALS flag (< 0: failure).
  virtual int step(double* y, double& tau) = 0;
  /// Dense output: the whole state at tau inside the last step.
  virtual int dky(double tau, double* y) = 0;
  virtual double last_step() = 0;
  /// The step the controller proposes next (cut to the stop time when it would pass it).
  virtual double next_step() = 0;
  /// Adds the counters since the last reinit().
  virtual void add_stats(SolverStats& s) = 0;
  virtual std::string flag_name(int flag) = 0;
  std::string last_message;  ///< the last message of SUNDIALS' error handler
};

/// One particle of a group.
struct Member {
  Particle* p = nullptr;               ///< state in/out (p->t is ignored on input: offset + sigma0 is its time)
  double offset_s = 0.0;               ///< lab time = sigma + offset
  std::size_t* next_screen = nullptr;  ///< index of the next screen it will cross (advanced on crossings)
  bool finished = false;               ///< out: it crossed the last screen
  std::string failure;                 ///< out: integrator failure message
  std::size_t index = 0;               ///< particle index (for callbacks)
  /// Extra field held over the advance: E (V/m) then B (T), 6 values; null = none.
  const double* held_eb = nullptr;
  /// Its rate of change, the same 6 components per s (null: constant), about the time held_t0_s (s): at lab time t
  /// the member sees held_eb + (t - held_t0_s) held_slope.
  const double* held_slope = nullptr;
  double held_t0_s = 0.0;
};

/// What a member does once it has crossed the last screen.
enum class FinishPolicy {
  Freeze,    ///< it stops there: its state stays the one on the last screen's plane (no collective field)
  Continue,  ///< it goes on to the end of the advance (it is still a space-charge source)
};

/// One advance of a group: from sigma_start_s towards sigma_stop_s (s), watching the screen planes.
struct AdvanceRequest {
  double sigma_start_s = 0.0;          ///< s
  double sigma_stop_s = 0.0;           ///< s
  std::span<const double> screen_z_m;  ///< screen planes sorted by z, m; crossing the last one finishes a member
  FinishPolicy finish = FinishPolicy::Freeze;
};

/// The integrator's state that carries over from one advance of a group (or particle) to the next.
struct StepState {
  double h_m = 0.0;        ///< step size in c sigma, m: the first-step guess in (0: the integrator's), the last out
  std::int64_t steps = 0;  ///< accepted steps so far, for TrackingConfig::max_steps
};

class GroupIntegrator {
 public:
  GroupIntegrator(const fieldmaps::Beamline& beamline, const TrackingConfig& config, std::size_t capacity);
  ~GroupIntegrator();
  GroupIntegrator(const GroupIntegrator&) = delete;
  GroupIntegrator& operator=(const GroupIntegrator&) = delete;

  using CrossFn = std::function<void(std::size_t index, std::size_t screen, const Particle& state)>;

  /// Advances the alive members (at most capacity) over the request's interval. A member that crosses the last
  /// screen is finished, and then stops or goes on as the request's finish policy says. Lost members get their
  /// status, lost_z_m, lost_t_s and the state where they were lost. Members still moving at sigma_stop_s get their
  /// state there (time sigma_stop + offset). `state` carries the step size and the step count in and out.
  void advance(std::vector<Member>& members, const AdvanceRequest& request, const CrossFn& on_cross, StepState& state);

  std::size_t capacity() const { return capacity_; }
  SolverStats& stats() { return stats_; }

 private:
  /// A loss found inside a step: when (tau, m), why, and the state there.
  struct StepLoss {
    double tau_m = std::numeric_limits<double>::infinity();
    Status why = Status::Alive;
    double y[6] = {0, 0, 0, 0, 0, 0};
  };

  /// r^2 - R(z)^2 of member block y (> 0: outside the beam pipe).
  double aperture_excess(const double* y) const;
  template <class G>
  double find_crossing(double ta, double fa, double tb, double fb, std::size_t member, G g, double* ywork,
                       double plane_z = std::numeric_limits<double>::quiet_NaN());
  /// Loads the members into the state vector and the right-hand side; returns how many of them move.
  std::size_t load(std::vector<Member>& members, const AdvanceRequest& request);
  /// After a failed step from tau_prev: the members one by one from there (a group), or the failure recorded.
  void recover_from_failure(std::vector<Member>& members, const AdvanceRequest& request, const CrossFn& on_cross,
                            StepState& state, int flag, double tau_prev);
  /// The earliest loss of member i inside the last step: the cathode (z back below 0) or the aperture.
  StepLoss find_loss(const Member& m, std::size_t i);
  /// Screens member i crossed (forward) in the last step before a loss at tau_loss, in z order.
  void cross_screens(Member& m, std::size_t i, double tau_loss, const AdvanceRequest& request, const CrossFn& on_cross);
  /// Bookkeeping of member i after an accepted step; returns whether it is still watched.
  bool watch(Member& m, std::size_t i, const AdvanceRequest& request, const CrossFn& on_cross, bool& froze);
  /// Members still moving after the step limit: lost there.
  void stop_at_step_limit(std::vector<Member>& members);
  /// Members still moving at the end: their state there (exactly sigma_stop when the stop time was reached).
  void store_moving(std::vector<Member>& members, const AdvanceRequest& request, double tau);
  void advance_singly(std::vector<Member>& members, const std::vector<std::size_t>& which,
                      const AdvanceRequest& request, const CrossFn& on_cross, StepState& state);

  const fieldmaps::Beamline& beamline_;
  const TrackingConfig& config_;
  std::size_t capacity_;
  GroupRhs rhs_;
  std::unique_ptr<Stepper> stepper_;
  std::unique_ptr<GroupIntegrator> single_;  ///< fallback when a group fails: its members one by one
  std::vector<double> iris_z_;               ///< aperture nodes that are local minima of the radius, m
  std::vector<double> y_, yprev_, ywork_;
  double tau_prev_ = 0.0, tau_now_ = 0.0;  ///< the last step
  std::vector<unsigned char> done_;        ///< finished members no longer watched (FinishPolicy::Freeze)
  SolverStats stats_;
};

/// Makes the SUNDIALS stepper for a configuration (ERKStep or CVODE Adams) over n_members particles.
std::unique_ptr<Stepper> make_stepper(const TrackingConfig& config, GroupRhs& rhs, std::size_t n_members);

}  // namespace photoinj::physics::detail
