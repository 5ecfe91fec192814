#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Macroparticles of the tracker: lab-frame state (position, u = gamma beta, time), macro-charge, and a status that
// says whether the particle is transmitted or where and why it was lost.

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "photoinj/common/units.hpp"

namespace photoinj::physics {

/// Particle status. The values are the openPMD-beamphysics `particleStatus` codes written to particle files:
/// 1 is a live (transmitted) particle, as ParticleGroup expects; every other value is a loss.
enum class Status : std::int32_t {
  Alive = 1,             ///< transmitted (or still being tracked)
  LostCathode = 2,       ///< pushed back into the cathode (z < 0 after having been at z >= 0)
  LostAperture = 3,      ///< outside the beam-pipe radius (Beamline::aperture) at lost_z_m
  IntegratorFailed = 4,  ///< the ODE integrator failed on this particle (see TrackOutput::failures)
  StepLimit = 5,         ///< exceeded TrackingConfig::max_steps before reaching the last screen
  TimeLimit = 6,         ///< still short of the last screen at TrackingConfig::max_time_s
};
/// "alive", "cathode", "aperture", "integrator", "step-limit", "time-limit".
const char* status_name(Status s);

/// One macroparticle. An electron: charge -e per real particle; weight_C is the macro-charge magnitude in C.
struct Particle {
  double x = 0.0, y = 0.0, z = 0.0;     ///< position, m
  double ux = 0.0, uy = 0.0, uz = 0.0;  ///< u = gamma beta = p / (m c), dimensionless
  double t = 0.0;                       ///< time at which this state holds, s (emission time before tracking)
  double weight_C = 0.0;                ///< macro-charge magnitude, C
  Status status = Status::Alive;
  double lost_z_m = std::numeric_limits<double>::quiet_NaN();  ///< where it was lost, m (NaN while alive)
  double lost_t_s = std::numeric_limits<double>::quiet_NaN();  ///< when it was lost, s
  /// Cathode loss applies once the particle has been at z >= 0 (always, for emitted particles).
  bool cathode_armed = true;

  double gamma() const { return std::sqrt(1.0 + ux * ux + uy * uy + uz * uz); }
  /// Kinetic energy, eV.
  double kinetic_eV() const {
    const double u2 = ux * ux + uy * uy + uz * uz;
    return constants::m_e_c2_eV * u2 / (1.0 + std::sqrt(1.0 + u2));  // (gamma - 1) m c^2 without cancellation
  }
  bool alive() const { return status == Status::Alive; }
};

using Bunch = std::vector<Particle>;

}  // namespace photoinj::physics
