#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Solenoids: from an on-axis Bz profile, or from the geometry of thick rectangular coils (the FAST main solenoid and
// its bucking coil). Off axis: the paraxial expansion to third order in r (docs/physics.md).

#include <string>

#include "photoinj/fieldmaps/axis_profile.hpp"
#include "photoinj/fieldmaps/field.hpp"

namespace photoinj::fieldmaps {

/// Solenoid from a sampled on-axis profile: Bz(0, 0, z) = scale * peak_T * f(z - z_origin_m).
struct Solenoid {
  std::string name;
  AxisProfile profile;      ///< normalized on-axis Bz shape, max |f| = 1
  double z_origin_m = 0.0;  ///< lab z of the profile's local z = 0, m
  double peak_T = 0.0;      ///< nominal peak |Bz| on axis, T (ASTRA MaxB)
  double scale = 1.0;       ///< relative strength, 1 = nominal

  double z_min() const { return z_origin_m + profile.z_min(); }
  double z_max() const { return z_origin_m + profile.z_max(); }
  FieldEB field(double x, double y, double z, double t) const;
};

/// A thick coil of rectangular cross-section: uniform current density between r_inner and r_outer over `length`.
struct ThickCoil {
  double r_inner_m = 0.0;   ///< inner winding radius, m
  double r_outer_m = 0.0;   ///< outer winding radius, m
  double length_m = 0.0;    ///< winding length along z, m
  double z_center_m = 0.0;  ///< lab z of the winding centre, m
  double turns = 0.0;       ///< number of turns
  double current_A = 0.0;   ///< current per turn, A (sign gives the field direction)

  /// On-axis Bz and its first three z-derivatives from the closed form (docs/physics.md), T, T/m, ...
  AxisDerivs on_axis(double z) const;
  /// Throws InputError naming `what` unless 0 < r_inner < r_outer, length > 0, all finite.
  void validate(const std::string& what) const;
};

/// The FAST main solenoid with its bucking coil. The bucking current is solved so that Bz(z = 0) = 0 exactly for
/// every main-coil strength; the main current is set so that the pair's peak on-axis |Bz| is scale * peak_T.
struct BuckedSolenoid {
  std::string name;
  ThickCoil main;            ///< geometry of the main coil (its current is derived)
  ThickCoil bucking;         ///< geometry of the bucking coil (its current is derived)
  double peak_T = 0.18;      ///< nominal peak |Bz| on axis, T (FAST: 1.8 kG)
  double scale = 1.0;        ///< relative strength, 1 = nominal
  double z_cathode_m = 0.0;  ///< where Bz is bucked to zero, m
  double z_begin_m = -0.5;   ///< field taken as zero outside [z_begin, z_end], m (FAST: the reference map's
  double z_end_m = 1.5;      ///< range; the truncated tails are below 2e-3 of the peak, see docs/physics.md)
  /// Knot spacing of the cached on-axis spline, m (the closed form is exact; the spline makes field() cheap).
  double cache_spacing_m = 1e-3;

  /// Filled by update_currents(): the pair's on-axis shape normalized to peak |Bz| = 1, as a quintic spline
  /// interpolating the closed form at nodes that include z_cathode_m (so Bz there is zero to rounding).
  /// field() multiplies it by scale * peak_T; while empty, field() evaluates the closed form (slow, exact).
  AxisProfile shape;
  /// Bucking current per unit main current (solved by update_currents()), and z of the peak |Bz|, m.
  double bucking_ratio = 0.0;
  double z_peak_m = 0.0;

  /// Solves the currents for the present `peak_T` and `scale`, and rebuilds `shape`; call after changing the
  /// geometry, `peak_T` or `scale`. (field() reads scale and peak_T directly, so only on_axis() and the currents
  /// go stale if a geometry change is not followed by this call.) Throws InputError for a non-physical geometry.
  void update_currents();
  double z_min() const { return z_begin_m; }
  double z_max() const { return z_end_m; }
  AxisDerivs on_axis(double z) const;  ///< sum of both coils, T
  FieldEB field(double x, double y, double z, double t) const;
};

}  // namespace photoinj::fieldmaps
