#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// A standing-wave RF cavity (the 1.5-cell gun, the TESLA 9-cell cavities) from its on-axis Ez profile.
// On axis: Ez(0, 0, z, t) = peak_field_V_per_m * f(z - z_origin_m) * cos(omega t + phase_rad), omega = 2 pi frequency.
// Off axis: the paraxial expansion to third order in r (docs/physics.md).

#include <string>

#include "photoinj/fieldmaps/axis_profile.hpp"
#include "photoinj/fieldmaps/field.hpp"

namespace photoinj::fieldmaps {

struct RFCavity {
  std::string name;
  AxisProfile profile;              ///< normalized on-axis Ez shape, max |f| = 1, local z in m
  double z_origin_m = 0.0;          ///< lab z of the profile's local z = 0, m (ASTRA C_pos)
  double frequency_Hz = 1.3e9;      ///< RF frequency, Hz
  double peak_field_V_per_m = 0.0;  ///< peak |Ez| on axis, V/m (ASTRA MaxE)
  double phase_rad = 0.0;           ///< phase in cos(omega t + phase); set by the tracker's auto-phasing, rad
  double crest_offset_rad = 0.0;    ///< offset from crest requested by the beamline file, rad
  bool autophase = true;            ///< the tracker finds the crest of this cavity

  double z_min() const { return z_origin_m + profile.z_min(); }
  double z_max() const { return z_origin_m + profile.z_max(); }
  FieldEB field(double x, double y, double z, double t) const;
  /// The same field with the time factors given: cos_phase, sin_phase = cos, sin of (omega t + phase_rad). A tracker
  /// that integrates many particles at related times computes them once per time (angle addition) instead of once
  /// per particle.
  FieldEB field_phased(double x, double y, double z, double cos_phase, double sin_phase) const;
  double omega_rad_per_s() const;  ///< 2 pi frequency_Hz, rad/s
};

}  // namespace photoinj::fieldmaps
