// SPDX-License-Identifier: GPL-3.0-or-later
// Solenoids: paraxial off-axis fields from an on-axis Bz, the thick-coil closed form, the bucked pair.
// Formulas and sources: docs/physics.md, "Field models".
#include "photoinj/fieldmaps/solenoid.hpp"

#include <cmath>
#include <sstream>

#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"

namespace photoinj::fieldmaps {

namespace {

/// Paraxial magnetostatic field from on-axis Bz = B0 b(z) (b, b', b'', b''' in `d`), to third order in r:
///   Bz = B0 (b - r^2/4 b''),   Br = B0 (-r/2 b' + r^3/16 b''')
/// (the m = 0 expansion of a magnetic scalar potential solving Laplace's equation, as in e.g. M. Reiser, "Theory and
/// Design of Charged Particle Beams", and the ASTRA manual's solenoid fields). div B = 0 holds exactly and the
/// azimuthal curl is (r^3/16) b'''' B0, the order not kept.
inline FieldEB paraxial_b(double x, double y, double B0, const AxisDerivs& d) {
  FieldEB out;
  const double r2 = x * x + y * y;
  const double br_over_r = B0 * (-0.5 * d.d1 + 0.0625 * r2 * d.d3);
  out.B.x() = br_over_r * x;
  out.B.y() = br_over_r * y;
  out.B.z() = B0 * (d.f - 0.25 * r2 * d.d2);
  return out;
}

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(9);
  os << v;
  return os.str();
}

/// G(u) = u ln((a2 + s2)/(a1 + s1)) with s = sqrt(a^2 + u^2), and its first three derivatives: the radial
/// integral of the current-sheet formula (docs/physics.md). Each term is written so that it is regular at u = 0.
struct GTerms {
  double g0, g1, g2, g3;
};
GTerms coil_G(double u, double a1, double a2) {
  const double s1 = std::sqrt(a1 * a1 + u * u), s2 = std::sqrt(a2 * a2 + u * u);
  GTerms g;
  const double lg = std::log((a2 + s2) / (a1 + s1));
  g.g0 = u * lg;
  g.g1 = lg + a1 / s1 - a2 / s2;
  auto h2 = [u](double a, double s) { return u / (s * (a + s)) + a * u / (s * s * s); };
  auto h3 = [u](double a, double s) {
    const double q = a * s + s * s;
    return (a * s + a * a - u * u - a * u * u / s) / (q * q) + a / (s * s * s) - 3.0 * a * u * u / (s * s * s * s * s);
  };
  g.g2 = h2(a2, s2) - h2(a1, s1);
  g.g3 = h3(a2, s2) - h3(a1, s1);
  return g;
}

}  // namespace

FieldEB Solenoid::field(double x, double y, double z, double /*t*/) const {
  const double zl = z - z_origin_m;
  if (zl < profile.z_min() || zl > profile.z_max()) return {};
  return paraxial_b(x, y, scale * peak_T, profile.eval(zl));
}

void ThickCoil::validate(const std::string& what) const {
  auto finite = [](double v) { return std::isfinite(v); };
  require(finite(r_inner_m) && r_inner_m > 0.0, what, "inner radius " + fmt(r_inner_m) + " m must be > 0");
  require(finite(r_outer_m) && r_outer_m > r_inner_m, what,
          "outer radius " + fmt(r_outer_m) + " m must exceed the inner radius " + fmt(r_inner_m) + " m");
  require(finite(length_m) && length_m > 0.0, what, "length " + fmt(length_m) + " m must be > 0");
  require(finite(z_center_m), what, "z_center must be finite");
  require(finite(turns) && turns > 0.0, what, "turns " + fmt(turns) + " must be > 0");
  require(finite(current_A), what, "current must be finite");
}

AxisDerivs ThickCoil::on_axis(double z) const {
  // Uniform current density J = N I / ((r_outer - r_inner) L) over the winding cross-section. Integrating the
  // current-loop field mu0 I a^2 / (2 (a^2 + d^2)^{3/2}) over z' and a gives
  //   Bz(z) = (mu0 J / 2) [G(z2 - z) - G(z1 - z)],   z1,2 = z_center -/+ L/2   (docs/physics.md).
  const double J = turns * current_A / ((r_outer_m - r_inner_m) * length_m);
  const double k = 0.5 * constants::mu0_H_per_m * J;
  const double z1 = z_center_m - 0.5 * length_m, z2 = z_center_m + 0.5 * length_m;
  const GTerms a = coil_G(z2 - z, r_inner_m, r_outer_m), b = coil_G(z1 - z, r_inner_m, r_outer_m);
  AxisDerivs d;
  d.f = k * (a.g0 - b.g0);
  d.d1 = -k * (a.g1 - b.g1);  // d/dz G(zi - z) = -G'(zi - z)
  d.d2 = k * (a.g2 - b.g2);
  d.d3 = -k * (a.g3 - b.g3);
  return d;
}

AxisDerivs BuckedSolenoid::on_axis(double z) const {
  AxisDerivs a = main.on_axis(z), b = bucking.on_axis(z);
  return {a.f + b.f, a.d1 + b.d1, a.d2 + b.d2, a.d3 + b.d3};
}

void BuckedSolenoid::update_currents() {
  const std::string what = "bucked solenoid '" + name + "'";
  main.validate(what + " main coil");
  bucking.validate(what + " bucking coil");
  require(std::isfinite(peak_T) && peak_T >= 0.0, what, "peak field " + fmt(peak_T) + " T must be >= 0");
  require(std::isfinite(scale), what, "strength " + fmt(scale) + " must be finite");
  require(std::isfinite(z_begin_m) && std::isfinite(z_end_m) && z_end_m > z_begin_m, what,
          "field range [z_begin, z_end] must be finite and non-empty");
  require(z_cathode_m >= z_begin_m && z_cathode_m <= z_end_m, what,
          "z_cathode " + fmt(z_cathode_m) + " m must lie inside [z_begin, z_end]");
  require(std::isfinite(cache_spacing_m) && cache_spacing_m > 0.0, what, "cache spacing must be > 0");

  // Per unit current (A) in each coil; Bz(z_cathode) = 0 fixes the bucking ratio exactly (the field is linear in
  // the currents, so the ratio does not depend on the strength).
  ThickCoil m1 = main, b1 = bucking;
  m1.current_A = 1.0;
  b1.current_A = 1.0;
  const double bm0 = m1.on_axis(z_cathode_m).f, bb0 = b1.on_axis(z_cathode_m).f;
  require(bb0 != 0.0, what, "the bucking coil gives no field on the cathode");
  bucking_ratio = -bm0 / bb0;
  auto unit = [&](double z) {
    AxisDerivs a = m1.on_axis(z), b = b1.on_axis(z);
    return AxisDerivs{a.f + bucking_ratio * b.f, a.d1 + bucking_ratio * b.d1, a.d2 + bucking_ratio * b.d2,
                      a.d3 + bucking_ratio * b.d3};
  };
  // Peak |Bz| per unit main current: coarse scan, then Newton on Bz' = 0.
  const int n_scan = 2000;
  double best = 0.0, zb = z_begin_m;
  for (int i = 0; i <= n_scan; ++i) {
    const double z = z_begin_m + (z_end_m - z_begin_m) * i / n_scan;
    const double v = std::abs(unit(z).f);
    if (v > best) best = v, zb = z;
  }
  for (int it = 0; it < 50; ++it) {
    const AxisDerivs d = unit(zb);
    if (d.d2 == 0.0) break;
    const double step = d.d1 / d.d2;
    const double zn = std::min(z_end_m, std::max(z_begin_m, zb - step));
    if (std::abs(zn - zb) < 1e-15) break;
    zb = zn;
  }
  const double peak_unit = unit(zb).f;
  require(peak_unit != 0.0, what, "the coils give no field");
  z_peak_m = zb;
  // Main current so that the pair's peak is scale * peak_T with the sign of scale (positive: +z at the peak).
  main.current_A = scale * peak_T / peak_unit;
  bucking.current_A = bucking_ratio * main.current_A;

  // Cached shape, normalized to the peak; its nodes include z_cathode exactly (node index n_lo).
  const double h = cache_spacing_m;
  const double n_lo = std::ceil((z_cathode_m - z_begin_m) / h - 1e-9);
  const double n_hi = std::ceil((z_end_m - z_cathode_m) / h - 1e-9);
  const double lo = z_cathode_m - n_lo * h, hi = z_cathode_m + n_hi * h;
  const double inv_peak = 1.0 / peak_unit;  // signed: shape(z_peak) = +1, consistent with the currents
  shape = AxisProfile::from_function(
      [&](double z) {
        AxisDerivs d = unit(z);
        return AxisDerivs{d.f * inv_peak, d.d1 * inv_peak, d.d2 * inv_peak, d.d3 * inv_peak};
      },
      lo, hi, h * (1.0 + 1e-12), false);
}

FieldEB BuckedSolenoid::field(double x, double y, double z, double /*t*/) const {
  if (z < z_begin_m || z > z_end_m) return {};
  if (shape.empty()) return paraxial_b(x, y, 1.0, on_axis(z));
  return paraxial_b(x, y, scale * peak_T, shape.eval(z));
}

}  // namespace photoinj::fieldmaps
