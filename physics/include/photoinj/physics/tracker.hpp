#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// The particle tracker: relativistic Lorentz-force motion of electrons in the summed fields of a beamline, time as the
// independent variable, integrated with SUNDIALS (ARKODE ERKStep by default, CVODE Adams as an option).
//
//   dx/dt = u c / gamma,   du/dt = q/(m c) (E + v x B),   u = gamma beta = p/(m c),   q = -e
//
// Without space charge every particle is integrated independently with its own adaptive steps, from its own start
// time (a particle not yet emitted does not move), until it crosses the last screen or is lost. With space charge the
// ensemble is synchronized on a schedule of solve intervals: the collective field solved at an interval's start is
// held, per particle, in its equations of motion over the interval (particles emitted inside it feel the field at
// their emission point). Screens record each particle's state where it crosses the plane z = z_screen,
// found on the integrator's dense output. docs/tracker.md gives the equations, the numerics and their sources.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/physics/particles.hpp"
#include "photoinj/physics/tracking_config.hpp"

namespace photoinj::physics {

class SpaceChargeSolver;

/// A screen plane for the tracker.
struct Plane {
  std::string name;
  double z_m = 0.0;  ///< m
};

/// Integrator work, summed over particles (and SUNDIALS re-initializations).
struct SolverStats {
  std::int64_t particles = 0;       ///< particle integrations (a particle once per solve interval with space charge)
  std::int64_t groups = 0;          ///< integrator runs (groups of particles integrated together)
  std::int64_t steps = 0;           ///< accepted steps of the groups
  std::int64_t particle_steps = 0;  ///< steps times the particles they advanced
  std::int64_t step_attempts = 0;   ///< attempted steps
  std::int64_t rhs_evals = 0;       ///< right-hand-side (field) evaluations
  std::int64_t error_test_failures = 0;  ///< rejected steps
  std::int64_t interpolations = 0;       ///< dense-output evaluations (screen and loss crossings)
  std::int64_t failures = 0;             ///< particles lost because the integrator failed
  std::int64_t sc_solves = 0;            ///< space-charge solves
  double wall_s = 0.0;                   ///< wall time of track(), s
  void add(const SolverStats& o);
  /// Multi-line human-readable summary (printed with --verbose).
  std::string summary(const TrackingConfig& config) const;
};

struct Failure {
  std::size_t index = 0;  ///< particle index
  std::string message;    ///< what SUNDIALS (or the field) reported
};

struct TrackOutput {
  std::vector<Plane> screens;  ///< the screens, sorted by z
  /// at_screen[k][i]: particle i at screen k: its state where it crossed the plane (status Alive), or, when it
  /// never got there, its state where it was lost (status says why, lost_z_m where).
  std::vector<Bunch> at_screen;
  Bunch final;  ///< each particle's last state (at the last screen, or where it was lost)
  SolverStats stats;
  std::vector<Failure> failures;  ///< integrator failures (the particles are marked IntegratorFailed)
};

class Tracker {
 public:
  /// The beamline is referenced, not copied: field changes (phases, solenoid scale) made between calls are seen.
  Tracker(const fieldmaps::Beamline& beamline, TrackingConfig config);

  /// Tracks every particle from its own state (each starts moving at its own t) until it has crossed the last
  /// screen or is lost. Screens need not be sorted. Uses the caller's OpenMP threads; the result does not depend on
  /// their number. With `space_charge`, its collective field acts on the ensemble on the schedule of docs/tracker.md.
  TrackOutput track(const Bunch& initial, const std::vector<Plane>& screens,
                    SpaceChargeSolver* space_charge = nullptr) const;

  /// One particle, on the calling thread: its state at each plane (status Alive) or where it was lost.
  /// `max_time_s` (> 0) overrides TrackingConfig::max_time_s for this particle.
  Bunch track_one(const Particle& particle, const std::vector<Plane>& planes, double max_time_s = 0.0,
                  SolverStats* stats = nullptr) const;

  const TrackingConfig& config() const { return config_; }
  const fieldmaps::Beamline& beamline() const { return *beamline_; }

 private:
  TrackOutput track_independent(const Bunch& initial, const std::vector<Plane>& screens) const;
  TrackOutput track_collective(const Bunch& initial, const std::vector<Plane>& screens,
                               SpaceChargeSolver& space_charge) const;

  const fieldmaps::Beamline* beamline_;
  TrackingConfig config_;
};

}  // namespace photoinj::physics
