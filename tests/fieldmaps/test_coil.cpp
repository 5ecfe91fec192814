// SPDX-License-Identifier: GPL-3.0-or-later
// Thick-coil closed form and the bucked solenoid.
//
// Physics: a thick coil of uniform current density has on-axis Bz = (mu0 J / 2) [G(z2 - z) - G(z1 - z)],
// G(u) = u ln((a2 + sqrt(a2^2 + u^2)) / (a1 + sqrt(a1^2 + u^2))) (e.g. Montgomery, "Solenoid Magnet Design",
// 1969, ch. 1; docs/physics.md). Reference: an independent code path, the Biot-Savart field of single current
// loops, Bz = mu0 I a^2 / (2 (a^2 + d^2)^{3/2}), summed over the winding cross-section with Gauss-Legendre
// quadrature (composite 16-point Gauss-Legendre; the integrand is analytic on the axis, error below 1e-12).
// Tolerance: 1e-6 relative, the acceptance figure (the two agree to ~3e-10, the rounding of the log differences in G).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"
#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/fieldmaps/fast_models.hpp"

using namespace photoinj;
using namespace photoinj::fieldmaps;

namespace {

/// Gauss-Legendre nodes and weights on [-1, 1] (Newton on P_n; Numerical Recipes 3rd ed., section 4.6).
void gauss_legendre(int n, std::vector<double>& x, std::vector<double>& w) {
  x.assign(n, 0.0);
  w.assign(n, 0.0);
  for (int i = 0; i < n; ++i) {
    double z = std::cos(constants::pi * (i + 0.75) / (n + 0.5)), pp = 0.0;
    for (int it = 0; it < 100; ++it) {
      double p1 = 1.0, p2 = 0.0;
      for (int j = 0; j < n; ++j) {
        const double p3 = p2;
        p2 = p1;
        p1 = ((2.0 * j + 1.0) * z * p2 - j * p3) / (j + 1);
      }
      pp = n * (z * p1 - p2) / (z * z - 1.0);
      const double dz = p1 / pp;
      z -= dz;
      if (std::abs(dz) < 1e-16) break;
    }
    x[i] = z;
    w[i] = 2.0 / ((1.0 - z * z) * pp * pp);
  }
}

/// On-axis Bz of a thick coil by summing current loops (Biot-Savart), T: composite 16-point Gauss-Legendre over
/// the winding cross-section with panels no wider than a1/2 in r and z' (a1 the inner radius). The loop integrand
/// a^2 / (a^2 + d^2)^{3/2} is analytic with its nearest complex singularity a >= a1 away, so each panel converges
/// like (a1 / (a1/4))^-32: far below 1e-12.
double biot_savart_loops(const ThickCoil& c, double z) {
  static std::vector<double> gx, gw;
  if (gx.empty()) gauss_legendre(16, gx, gw);
  const double J = c.turns * c.current_A / ((c.r_outer_m - c.r_inner_m) * c.length_m);  // A/m^2
  const double width = 0.5 * c.r_inner_m;
  const int nr = static_cast<int>(std::ceil((c.r_outer_m - c.r_inner_m) / width));
  const int nz = static_cast<int>(std::ceil(c.length_m / width));
  const double hr = (c.r_outer_m - c.r_inner_m) / nr, hz = c.length_m / nz;
  const double z1 = c.z_center_m - 0.5 * c.length_m;
  double sum = 0.0;
  for (int pr = 0; pr < nr; ++pr)
    for (int pz = 0; pz < nz; ++pz)
      for (std::size_t i = 0; i < gx.size(); ++i) {
        const double a = c.r_inner_m + hr * (pr + 0.5 + 0.5 * gx[i]);
        for (std::size_t j = 0; j < gx.size(); ++j) {
          const double zp = z1 + hz * (pz + 0.5 + 0.5 * gx[j]);
          const double d = z - zp;
          const double dI = J * 0.25 * hr * hz * gw[i] * gw[j];  // current of this loop, A
          sum += constants::mu0_H_per_m * dI * a * a / (2.0 * std::pow(a * a + d * d, 1.5));
        }
      }
  return sum;
}

}  // namespace

TEST(Coil, ClosedFormMatchesBiotSavartLoops) {
  const ThickCoil coils[] = {
      {0.143, 0.2522, 0.0624, 0.1757, 303.2, 100.0},  // the FAST main winding of astasolasblt.am
      {0.0526, 0.1732, 0.1227, -0.0709, 303.2, -30.0},
      {0.01, 0.011, 0.5, 0.0, 1000, 2.0},  // long thin solenoid
  };
  double worst = 0.0;
  for (const ThickCoil& c : coils) {
    for (int i = 0; i <= 60; ++i) {
      const double z = c.z_center_m - 0.6 + 1.2 * i / 60.0;
      const double cf = c.on_axis(z).f, bs = biot_savart_loops(c, z);
      const double rel = std::abs(cf - bs) / std::abs(bs);
      worst = std::max(worst, rel);
      EXPECT_LT(rel, 1e-6) << "z=" << z << " closed " << cf << " loops " << bs;
    }
  }
  std::printf("closed form vs Biot-Savart loops: worst relative difference %.3g\n", worst);
}

TEST(Coil, LongSolenoidCentreField) {
  // Physics: the centre field of a long thin solenoid tends to mu0 N I / L (Ampere's law); for L/a = 50 the
  // finite-length correction is 1 - 2 (a/L)^2 = 0.9992; tolerance 1e-4 relative covers the thickness (a2/a1 = 1.1).
  const ThickCoil c{0.01, 0.011, 1.0, 0.0, 1000, 1.0};
  const double Bc = c.on_axis(0.0).f, ideal = constants::mu0_H_per_m * 1000 / 1.0;
  const double a = 0.0105, L = 1.0;
  EXPECT_NEAR(Bc / ideal, (L / 2) / std::sqrt(a * a + L * L / 4), 1e-4);
}

TEST(Coil, DerivativesMatchDifferences) {
  // The closed-form z-derivatives (used by the paraxial expansion) against central differences of the lower
  // derivative, step 1e-5 m: truncation h^2/6 |f'''...| ~ 1e-10 relative for the 6 cm coil, rounding ~1e-11;
  // tolerance 1e-7 of the derivative's scale (max over z).
  const ThickCoil c{0.0978, 0.1078, 0.1178, 0.1748, 303.2, 114.0};
  const double h = 1e-5;
  double s1 = 0, s2 = 0, s3 = 0;
  for (int i = 0; i <= 400; ++i) {
    const AxisDerivs d = c.on_axis(-0.3 + 0.9 * i / 400.0);
    s1 = std::max(s1, std::abs(d.d1));
    s2 = std::max(s2, std::abs(d.d2));
    s3 = std::max(s3, std::abs(d.d3));
  }
  for (int i = 0; i <= 400; ++i) {
    const double z = -0.3 + 0.9 * i / 400.0;
    const AxisDerivs d = c.on_axis(z), p = c.on_axis(z + h), m = c.on_axis(z - h);
    EXPECT_NEAR(d.d1, (p.f - m.f) / (2 * h), 1e-7 * s1) << z;
    EXPECT_NEAR(d.d2, (p.d1 - m.d1) / (2 * h), 1e-7 * s2) << z;
    EXPECT_NEAR(d.d3, (p.d2 - m.d2) / (2 * h), 1e-7 * s3) << z;
  }
}

TEST(BuckedSolenoid, CathodeFieldIsZeroAtEveryStrength) {
  // Physics: the bucking current is solved from Bz(cathode) = 0, linear in the currents, so the cancellation is
  // exact at every strength. Tolerance 1e-9 T (the acceptance figure), against a 0.27 T peak at strength 1.5; rounding
  // leaves ~1e-17 T. The peak must be strength x 0.18 T (to 1e-12 T, the Newton solve of Bz' = 0).
  Beamline b = make_fast_beamline();
  for (double s : {0.5, 1.0, 1.5}) {
    b.set_solenoid_scale(s);
    const BuckedSolenoid* sol = b.all<BuckedSolenoid>().front();
    EXPECT_NEAR(sol->on_axis(0.0).f, 0.0, 1e-9) << "closed form, strength " << s;
    EXPECT_NEAR(b.field(0, 0, 0, 0).B.z(), 0.0, 1e-9) << "beamline field, strength " << s;
    EXPECT_NEAR(sol->field(0, 0, 0, 0).B.z(), 0.0, 1e-9) << "element field, strength " << s;
    EXPECT_NEAR(sol->on_axis(sol->z_peak_m).f, 0.18 * s, 1e-12);
    EXPECT_NEAR(sol->on_axis(sol->z_peak_m).d1, 0.0, 1e-9);
    EXPECT_NEAR(sol->z_peak_m, 0.176, 0.002);  // the POISSON map fastbothsol_main100A.dat peaks at z = 0.176 m
    // The cached spline and the closed form agree (quintic interpolation at 1 mm nodes: ~1e-9 relative).
    for (double z : {0.05, 0.1, 0.176, 0.3, 0.8}) EXPECT_NEAR(sol->field(0, 0, z, 0).B.z(), sol->on_axis(z).f, 1e-8);
    std::printf("strength %.1f: main %.4f A, bucking %.4f A, Bz(0) = %.3g T, peak %.6f T at z = %.5f m\n", s,
                sol->main.current_A, sol->bucking.current_A, b.field(0, 0, 0, 0).B.z(), sol->on_axis(sol->z_peak_m).f,
                sol->z_peak_m);
  }
}

TEST(BuckedSolenoid, BadGeometryIsAnInputError) {
  BuckedSolenoid s = fast_bucked_solenoid();
  s.main.r_inner_m = -0.1;
  EXPECT_THROW(s.update_currents(), InputError);
  s = fast_bucked_solenoid();
  s.bucking.r_outer_m = s.bucking.r_inner_m * 0.5;
  EXPECT_THROW(s.update_currents(), InputError);
}
