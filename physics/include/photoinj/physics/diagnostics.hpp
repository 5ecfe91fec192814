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
///
/// `energy_window` (dimensionless, >= 0; 0 = off, the whole transmitted beam): when positive, only transmitted
/// particles whose kinetic energy is within energy_window x E_med of the median kinetic energy E_med of the
/// transmitted particles count, in every parameter including n_particles and charge_C: the beam inside a relative
/// energy acceptance of +-energy_window. The median (of the macroparticles, unweighted) is used because it does not
/// move with the tail being cut. Why: it is the beam a downstream line accepts, and a few particles far off the
/// median energy (a low-energy tail after the capture cavities) can dominate the second moments of the whole beam
/// (docs/results.md, "Label noise at CC2").
BeamParameters beam_parameters(const Bunch& particles, const std::string& name, double z_m, double energy_window = 0.0);

}  // namespace photoinj::physics
