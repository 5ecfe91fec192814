#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Cathode emission: macroparticles with Gaussian emission times, transverse positions from the laser density and
// isotropic initial momenta into the half space z > 0 (docs/tracker.md, "Emission").

#include <cstdint>

#include "photoinj/physics/laser.hpp"
#include "photoinj/physics/particles.hpp"
#include "photoinj/physics/tracking_config.hpp"

namespace photoinj::physics {

/// n macroparticles of equal weight charge_C / n, at z = 0, each with t = its emission time (mean 0: the bunch
/// centre leaves the cathode at t = 0). Quiet sampling (config.sampling, the default): particle i is point i of a
/// five-dimensional Owen-scrambled Sobol' sequence whose scramble is seeded by `seed`. Random sampling: three
/// independent std::mt19937_64 streams derived from `seed` draw the positions, the times and the momentum
/// directions. Either way the result depends on the seed alone, never on the thread count, and changing the laser
/// does not change the times or the momenta.
Bunch emit_from_cathode(const LaserDensity& laser, std::size_t n, double charge_C, const EmissionConfig& config,
                        std::uint64_t seed);

/// The reference particle: on axis, emitted at the bunch centre (t = 0) along +z with the emission kinetic energy,
/// zero transverse momentum.
Particle reference_particle(const EmissionConfig& config);

}  // namespace photoinj::physics
