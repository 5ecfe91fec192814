#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Embedded models of the FAST injector's fields (no external file): fitted to the public SUPERFISH/POISSON maps
// of the NIUaard/FAST set (see fieldmaps/src/fast_models.cpp and docs/physics.md for where each number comes from).

#include <string>

#include "photoinj/fieldmaps/axis_profile.hpp"
#include "photoinj/fieldmaps/solenoid.hpp"

namespace photoinj::fieldmaps {

/// Gun on-axis Ez shape, z from the cathode in m, defined on [0, 0.265] (zero outside); e(0) = -1 = peak.
AxisDerivs fast_gun_model(double z_m);
/// TESLA 9-cell on-axis Ez shape, z from the cavity centre in m, on [-0.71778, 0.71778]; max |e| = 1.
AxisDerivs tesla_9cell_model(double z_m);

/// The two models as quintic-spline profiles (built once, then shared).
const AxisProfile& fast_gun_profile();
const AxisProfile& tesla_9cell_profile();
/// The FAST bucked solenoid pair at nominal 0.18 T peak, scale 1, currents solved.
BuckedSolenoid fast_bucked_solenoid();

/// An embedded on-axis model by name: "fast_gun", "tesla_9cell" (normalized Ez shapes) or
/// "fast_bucked_solenoid_axis" (the bucked pair's normalized Bz shape, for a profile-based Solenoid).
/// Throws InputError for another name.
AxisProfile embedded_profile(const std::string& model);

}  // namespace photoinj::fieldmaps
