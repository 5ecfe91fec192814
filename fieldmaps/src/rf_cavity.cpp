// SPDX-License-Identifier: GPL-3.0-or-later
// Standing-wave RF cavity: the TM0n0-like monopole field expanded off axis to third order in r.
// Formulas and sources: docs/physics.md, "Field models".
#include "photoinj/fieldmaps/rf_cavity.hpp"

#include <cmath>

#include "photoinj/common/units.hpp"

namespace photoinj::fieldmaps {

double RFCavity::omega_rad_per_s() const { return 2.0 * constants::pi * frequency_Hz; }

FieldEB RFCavity::field(double x, double y, double z, double t) const {
  const double zl = z - z_origin_m;
  if (zl < profile.z_min() || zl > profile.z_max()) return {};
  const double ph = omega_rad_per_s() * t + phase_rad;
  return field_phased(x, y, z, std::cos(ph), std::sin(ph));
}

FieldEB RFCavity::field_phased(double x, double y, double z, double c, double s) const {
  const double zl = z - z_origin_m;
  if (zl < profile.z_min() || zl > profile.z_max()) return {};
  // On axis Ez = E0 e(z) cos(w t + phi). Solving the wave equation for the m = 0 mode in powers of r (the expansion
  // ASTRA uses for cavity fields, K. Floettmann, ASTRA manual; derivation in docs/physics.md), to O(r^3):
  //   Ez     = E0 [e - r^2/4 (e'' + k^2 e)]           cos(w t + phi)
  //   Er     = E0 [-r/2 e' + r^3/16 (e''' + k^2 e')]  cos(w t + phi)
  //   Btheta = -(w/c^2) E0 [r/2 e - r^3/16 (e'' + k^2 e)] sin(w t + phi),   k = w/c.
  // div E = 0 and the radial Ampere-Maxwell equation hold exactly; Faraday and the axial Ampere-Maxwell equation
  // hold up to the O(r^3) / O(r^4) terms not kept.
  const AxisDerivs d = profile.eval(zl);
  const double w = omega_rad_per_s();
  const double k2 = w * w / (constants::c_m_per_s * constants::c_m_per_s);
  const double r2 = x * x + y * y;
  const double E0 = peak_field_V_per_m;
  const double lap = d.d2 + k2 * d.f;  // e'' + k^2 e
  FieldEB out;
  const double er_over_r = E0 * c * (-0.5 * d.d1 + 0.0625 * r2 * (d.d3 + k2 * d.d1));
  out.E.x() = er_over_r * x;
  out.E.y() = er_over_r * y;
  out.E.z() = E0 * c * (d.f - 0.25 * r2 * lap);
  const double bt_over_r =
      -(w / (constants::c_m_per_s * constants::c_m_per_s)) * E0 * s * (0.5 * d.f - 0.0625 * r2 * lap);
  out.B.x() = -bt_over_r * y;
  out.B.y() = bt_over_r * x;
  return out;
}

}  // namespace photoinj::fieldmaps
