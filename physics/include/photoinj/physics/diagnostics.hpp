#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Beam parameters of the particles at a screen, with openPMD-beamphysics' definitions (docs/tracker.md,
// "Diagnostics"). Only transmitted (status Alive) particles count; every moment is weighted by the macro-charge and
// summed in particle order (fixed-order reductions: the same bits for any thread count).

#include <string>

#include "photoinj/physics/particles.hpp"
#include "photoinj/physics/simulation.hpp"

namespace photoinj::physics {

/// Beam parameters of `particles` (each on the plane z = z_m) named `name`. With no transmitted particle every
/// parameter except n_particles and charge_C (both 0) is NaN; with one, the spreads are 0 and Twiss NaN.
BeamParameters beam_parameters(const Bunch& particles, const std::string& name, double z_m);

}  // namespace photoinj::physics
