// SPDX-License-Identifier: GPL-3.0-or-later
// Maxwell residuals of every element type by central finite differences at r <= 5 mm.
//
// Physics: the fields are the paraxial (m = 0) expansion of the on-axis profile to third order in r
// (docs/physics.md). For an RF cavity with Ez(0, z, t) = E0 e(z) cos(w t + phi) the kept terms make
//   div E = 0, div B = 0, the radial and axial Ampere-Maxwell equations and the axial Faraday equation
// hold identically, and leave in the azimuthal Faraday equation exactly the first omitted term
//   (curl E + dB/dt)_theta = E0 cos(w t + phi) r^3/16 (e'''' + 2 k^2 e'' + k^4 e),   k = w/c.
// For a solenoid, div B = 0 holds identically and (curl B)_theta = B0 r^3/16 b'''' is the omitted term.
// Reference: the expansion in e.g. the ASTRA manual (K. Floettmann), "Cavities" and "Solenoids"; derivation in
// docs/physics.md.
// Tolerances: identities are checked to the finite-difference error bound, h^2/6 |d^3F/ds^3| (truncation) plus
// eps |F| / h (rounding), evaluated from the profile's own derivatives with a factor 4 of margin; the truncated
// equations against (r^3/16) x (max over z of the omitted bracket) x 1.05 plus the same FD bound, and their r^3
// scaling is checked (residual(5 mm) / residual(2.5 mm) = 8 within 5%), which shows that nothing of lower order
// is missing.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "field_test_support.hpp"
#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/fieldmaps/fast_models.hpp"

using namespace photoinj;
using namespace photoinj::fieldmaps;

namespace {

constexpr double kH = 2e-5;    // spatial FD step, m
constexpr double kHt = 2e-13;  // time FD step, s (w ht = 1.6e-3 at 1.3 GHz)
constexpr double kEps = 2.2e-16;

struct ProfileStats {
  double m1 = 0, m2 = 0, m3 = 0, m4 = 0, m5 = 0;  // max |e^(n)| over the profile
  double z_m4 = 0;                                // where the omitted bracket is largest
  double bracket = 0;                             // max |e'''' + 2 k^2 e'' + k^4 e|
};

/// Maximum derivatives of a profile, e'''' and e''''' by differences of the spline's exact e''' (step 1 um: the
/// spline's e''' is a piecewise quadratic, so the difference is accurate to far better than the margins used).
ProfileStats stats(const AxisProfile& p, double k2) {
  ProfileStats s;
  const double d = 1e-6;
  const int n = 20000;
  for (int i = 1; i < n; ++i) {
    const double z = p.z_min() + (p.z_max() - p.z_min()) * i / n;
    if (z - 2 * d < p.z_min() || z + 2 * d > p.z_max()) continue;
    const AxisDerivs a = p.eval(z), ap = p.eval(z + d), am = p.eval(z - d);
    const double e4 = (ap.d3 - am.d3) / (2 * d);
    const double e5 = (ap.d3 - 2 * a.d3 + am.d3) / (d * d);
    s.m1 = std::max(s.m1, std::abs(a.d1));
    s.m2 = std::max(s.m2, std::abs(a.d2));
    s.m3 = std::max(s.m3, std::abs(a.d3));
    s.m4 = std::max(s.m4, std::abs(e4));
    s.m5 = std::max(s.m5, std::abs(e5));
    const double br = std::abs(e4 + 2 * k2 * a.d2 + k2 * k2 * a.f);
    if (br > s.bracket) s.bracket = br, s.z_m4 = z;
  }
  return s;
}

struct Worst {
  double divE = 0, divB = 0, far = 0, amp = 0;
};

template <class F>
Worst scan(const F& el, double zlo, double zhi, double r, double t0, double period) {
  Worst w;
  for (int iz = 0; iz < 37; ++iz) {
    const double z = zlo + (zhi - zlo) * (iz + 0.5) / 37.0;
    for (int ia = 0; ia < 3; ++ia) {
      const double a = 0.4 + 2.1 * ia;
      const double t = t0 + period * (0.13 + 0.29 * ia + 0.07 * iz);
      const auto res = photoinj::testing::maxwell_residual(el, r * std::cos(a), r * std::sin(a), z, t, kH, kHt);
      w.divE = std::max(w.divE, std::abs(res.div_E));
      w.divB = std::max(w.divB, std::abs(res.div_B));
      w.far = std::max(w.far, res.faraday.norm());
      w.amp = std::max(w.amp, res.ampere.norm());
    }
  }
  return w;
}

void check_rf(const char* label, const RFCavity& cav) {
  const double w = 2 * constants::pi * cav.frequency_Hz;
  const double c = constants::c_m_per_s, k2 = w * w / (c * c);
  const ProfileStats s = stats(cav.profile, k2);
  const double E0 = cav.peak_field_V_per_m;
  const double zlo = cav.z_min() + 3 * kH, zhi = cav.z_max() - 3 * kH;
  for (double r : {1e-3, 3e-3, 5e-3}) {
    const Worst wst = scan(cav, zlo, zhi, r, 0.0, 1.0 / cav.frequency_Hz);
    // FD bounds: a central difference of step h errs by h^2/6 |F'''| (truncation) + eps |F| / h (rounding).
    // div E: dEz/dz has F''' = E0 (e''' + r^2/4 (e''''' + k^2 e''')); dEx/dx and dEy/dy have 3/8 E0 (e''' + k^2 e')
    // each (Ex = x E0 (-e'/2 + ...)); three differences of fields of size <= E0 round.
    const double fdE = 4 * (kH * kH / 6 * E0 * (s.m3 + r * r / 4 * (s.m5 + k2 * s.m3) + 0.75 * (s.m3 + k2 * s.m1)) +
                            3 * kEps * E0 / kH);
    // B = B_theta is Bs (r/2 e - ...) sin, Bs = w E0 / c^2: curl B has F''' = Bs r/2 e''' along z and
    // 3/8 Bs (e'' + k^2 e) across; dE/dt / c^2 errs by (w ht)^2/6 Bs (the time difference) plus its rounding.
    const double Bs = w / (c * c) * E0;  // T/m
    const double fdB = 4 * (kH * kH / 6 * Bs * (r / 2 * s.m3 + 0.75 * (s.m2 + k2)) + 3 * kEps * Bs * r / kH +
                            (w * kHt) * (w * kHt) / 6 * Bs + kEps * E0 / (kHt * c * c));
    // Faraday: the omitted O(r^3) term, plus FD: dEr/dz has F''' = E0 r/2 e'''', dEz/dr is exact (quadratic in
    // x, y), dB/dt errs by (w ht)^2/6 w Bs r/2.
    const double far_bound =
        1.05 * r * r * r / 16 * E0 * s.bracket + 4 * (kH * kH / 6 * E0 * r / 2 * s.m4 + 2 * kEps * E0 / kH +
                                                      (w * kHt) * (w * kHt) / 6 * w * Bs * r / 2 + kEps * Bs * r / kHt);
    std::printf(
        "[%s] r = %.0f mm: |div E| %.3g V/m^2 (bound %.3g, %.2g of E0 max|e'|), |div B| %.3g T/m, "
        "|Faraday| %.3g T/s (O(r^3) bound %.3g), |Ampere| %.3g T/m (bound %.3g)\n",
        label, r * 1e3, wst.divE, fdE, wst.divE / (E0 * s.m1), wst.divB, wst.far, far_bound, wst.amp, fdB);
    EXPECT_LE(wst.divE, fdE) << label << " r=" << r;
    EXPECT_LE(wst.divB, fdB) << label << " r=" << r;
    EXPECT_LE(wst.amp, fdB) << label << " r=" << r;
    EXPECT_LE(wst.far, far_bound) << label << " r=" << r;
  }
  // r^3 scaling of the azimuthal Faraday residual where the omitted bracket is largest, at the phase where
  // cos(w t + phi) = 1 (t chosen so).
  const double t = -cav.phase_rad / w;
  auto far_at = [&](double r) {
    return photoinj::testing::maxwell_residual(cav, r, 0.0, cav.z_origin_m + s.z_m4, t, kH, kHt).faraday.norm();
  };
  const double ratio = far_at(5e-3) / far_at(2.5e-3);
  std::printf("[%s] Faraday residual r^3 scaling: R(5 mm)/R(2.5 mm) = %.4f (8 expected)\n", label, ratio);
  EXPECT_NEAR(ratio, 8.0, 0.4) << label;
}

void check_magnet(const char* label, const auto& el, double B0, const AxisProfile& shape, double zlo, double zhi) {
  const ProfileStats s = stats(shape, 0.0);
  for (double r : {1e-3, 3e-3, 5e-3}) {
    const Worst wst = scan(el, zlo, zhi, r, 0.0, 1e-9);
    // div B: dBz/dz has F''' = B0 (b''' + r^2/4 b'''''), dBx/dx and dBy/dy 3/8 B0 b''' each; three roundings.
    const double fdB = 4 * (kH * kH / 6 * B0 * (1.75 * s.m3 + r * r / 4 * s.m5) + 3 * kEps * B0 / kH);
    // curl B: the omitted term B0 r^3/16 b'''' plus FD: dBr/dz has F''' = B0 r/2 b'''', dBz/dr is exact.
    const double amp_bound =
        1.05 * r * r * r / 16 * B0 * s.m4 + 4 * (kH * kH / 6 * B0 * r / 2 * s.m4 + 2 * kEps * B0 / kH);
    std::printf(
        "[%s] r = %.0f mm: |div B| %.3g T/m (bound %.3g, %.2g of B0 max|b'|), |curl B| %.3g T/m "
        "(O(r^3) bound %.3g), |div E| %.3g, |Faraday| %.3g\n",
        label, r * 1e3, wst.divB, fdB, wst.divB / (B0 * s.m1), wst.amp, amp_bound, wst.divE, wst.far);
    EXPECT_LE(wst.divB, fdB) << label << " r=" << r;
    EXPECT_LE(wst.amp, amp_bound) << label << " r=" << r;
    EXPECT_EQ(wst.divE, 0.0) << label;  // static magnet: E = 0, dB/dt = 0 exactly
    EXPECT_EQ(wst.far, 0.0) << label;
  }
  double zb = 0, best = 0;
  for (int i = 0; i < 4000; ++i) {
    const double z = zlo + (zhi - zlo) * i / 4000.0;
    const AxisDerivs a = shape.eval(z + 1e-6), b = shape.eval(z - 1e-6);
    const double e4 = std::abs(a.d3 - b.d3);
    if (e4 > best) best = e4, zb = z;
  }
  const double ratio = photoinj::testing::maxwell_residual(el, 5e-3, 0, zb, 0, kH, kHt).ampere.norm() /
                       photoinj::testing::maxwell_residual(el, 2.5e-3, 0, zb, 0, kH, kHt).ampere.norm();
  std::printf("[%s] curl B residual r^3 scaling: R(5 mm)/R(2.5 mm) = %.4f (8 expected)\n", label, ratio);
  EXPECT_NEAR(ratio, 8.0, 0.4) << label;
}

}  // namespace

TEST(Maxwell, GunCavity) {
  RFCavity gun;
  gun.name = "gun";
  gun.profile = fast_gun_profile();
  gun.peak_field_V_per_m = 40e6;
  gun.frequency_Hz = 1.3e9;
  gun.phase_rad = 0.7;
  check_rf("gun", gun);
}

TEST(Maxwell, TeslaCavity) {
  RFCavity cc;
  cc.name = "cc1";
  cc.profile = tesla_9cell_profile();
  cc.z_origin_m = 2.7976;
  cc.peak_field_V_per_m = 34.29e6;
  cc.frequency_Hz = 1.3e9;
  cc.phase_rad = -1.1;
  check_rf("tesla", cc);
}

TEST(Maxwell, ProfileSolenoid) {
  Solenoid s;
  s.name = "sol";
  s.profile = embedded_profile("fast_bucked_solenoid_axis");
  s.peak_T = 0.18;
  s.scale = 1.3;
  check_magnet("solenoid(profile)", s, 0.18 * 1.3, s.profile, -0.4, 1.4);
}

TEST(Maxwell, BuckedSolenoidFromCoils) {
  BuckedSolenoid s = fast_bucked_solenoid();
  s.scale = 0.7;
  s.update_currents();
  check_magnet("bucked solenoid", s, 0.18 * 0.7, s.shape, -0.4, 1.4);
}

TEST(Maxwell, UniformField) {
  // A static uniform field satisfies every equation exactly: all differences vanish.
  UniformField u;
  u.E_V_per_m = {1e5, -2e5, 3e6};
  u.B_T = {0.01, 0.02, -0.3};
  u.z_begin_m = -1;
  u.z_end_m = 1;
  const auto w = scan(u, -0.5, 0.5, 5e-3, 0, 1e-9);
  EXPECT_EQ(w.divE, 0.0);
  EXPECT_EQ(w.divB, 0.0);
  EXPECT_EQ(w.far, 0.0);
  EXPECT_EQ(w.amp, 0.0);
}
