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
  bool any_held = false;  ///< some member has a held field (else held_eb is all zero and skipped)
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
};

class GroupIntegrator {
 public:
  GroupIntegrator(const fieldmaps::Beamline& beamline, const TrackingConfig& config, std::size_t capacity);
  ~GroupIntegrator();
  GroupIntegrator(const GroupIntegrator&) = delete;
  GroupIntegrator& operator=(const GroupIntegrator&) = delete;

  using CrossFn = std::function<void(std::size_t index, std::size_t screen, const Particle& state)>;

  /// Advances the alive members (at most capacity) from sigma0_s towards sigma_stop_s. A member that crosses screen
  /// `last_screen` is finished; with freeze_on_finish it stops there (no collective field), otherwise it goes on.
  /// Lost members get their status, lost_z_m, lost_t_s and the state where they were lost. Members still moving at
  /// sigma_stop_s get their state there (time sigma_stop + offset). `h_hint` carries the step size (c sigma, m) in and
  /// out; `steps` accumulates the group's accepted steps for the step limit.
  void advance(std::vector<Member>& members, double sigma0_s, double sigma_stop_s, const std::vector<double>& screen_z,
               std::size_t last_screen, bool freeze_on_finish, const CrossFn& on_cross, double& h_hint,
               std::int64_t& steps);

  std::size_t capacity() const { return capacity_; }
  SolverStats& stats() { return stats_; }

 private:
  /// r^2 - R(z)^2 of member block y (> 0: outside the beam pipe).
  double aperture_excess(const double* y) const;
  template <class G>
  double find_crossing(double ta, double fa, double tb, double fb, std::size_t member, G g, double* ywork,
                       double plane_z = std::numeric_limits<double>::quiet_NaN());
  void advance_singly(std::vector<Member>& members, const std::vector<std::size_t>& which, double sigma0_s,
                      double sigma_stop_s, const std::vector<double>& screen_z, std::size_t last_screen,
                      bool freeze_on_finish, const CrossFn& on_cross, double& h_hint, std::int64_t& steps);

  const fieldmaps::Beamline& beamline_;
  const TrackingConfig& config_;
  std::size_t capacity_;
  GroupRhs rhs_;
  std::unique_ptr<Stepper> stepper_;
  std::unique_ptr<GroupIntegrator> single_;  ///< fallback when a group fails: its members one by one
  std::vector<double> iris_z_;               ///< aperture nodes that are local minima of the radius, m
  std::vector<double> y_, yprev_, ywork_;
  double tau_prev_ = 0.0, tau_now_ = 0.0;  ///< the last step
  std::vector<unsigned char> done_;        ///< finished members no longer watched (freeze_on_finish)
  SolverStats stats_;
};

/// Makes the SUNDIALS stepper for a configuration (ERKStep or CVODE Adams) over n_members particles.
std::unique_ptr<Stepper> make_stepper(const TrackingConfig& config, GroupRhs& rhs, std::size_t n_members);

}  // namespace photoinj::physics::detail
