// SPDX-License-Identifier: GPL-3.0-or-later
// Pillbox check of the RF expansion.
//
// Physics: a constant on-axis profile e(z) = 1 is the TM010 mode of a pillbox, whose exact fields are
//   Ez = E0 J0(k r) cos(w t + phi),   B_theta = -(E0/c) J1(k r) sin(w t + phi),   Er = 0,   k = w/c
// (Jackson, Classical Electrodynamics, 3rd ed., section 8.7). The paraxial expansion to third order keeps
// J0(x) = 1 - x^2/4 + O(x^4) in Ez and J1(x) = x/2 - x^3/16 + O(x^5) in B_theta, so the model must differ from the
// exact fields by exactly the first omitted Bessel terms: E0 (kr)^4/64 in Ez and (E0/c)(kr)^5/384 in B_theta.
// Tolerance: the next terms again, (kr)^6/2304 and (kr)^7/18432 (relative to E0, E0/c), with a factor 1.1, plus
// 1e-12 relative for rounding; a constant is reproduced by the spline exactly (partition of unity), so no spline
// error enters. Checked at r up to 20 mm (kr = 0.54) where the O(r^4) difference is ~1e-3 of E0, far above
// rounding, so the test resolves the order of the expansion.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "photoinj/common/units.hpp"
#include "photoinj/fieldmaps/rf_cavity.hpp"

using namespace photoinj;
using namespace photoinj::fieldmaps;

TEST(Pillbox, ConstantProfileGivesTM010ToOrderR4) {
  std::vector<double> z, f;
  for (int i = 0; i <= 200; ++i) {
    z.push_back(-0.5 + 0.005 * i);
    f.push_back(1.0);
  }
  RFCavity cav;
  cav.name = "pillbox";
  cav.profile = AxisProfile::from_samples(z, f, "pillbox");
  cav.frequency_Hz = 1.3e9;
  cav.peak_field_V_per_m = 25e6;
  cav.phase_rad = 0.3;
  const double w = 2 * constants::pi * cav.frequency_Hz, c = constants::c_m_per_s, k = w / c;
  const double E0 = cav.peak_field_V_per_m;
  for (double r : {1e-3, 5e-3, 10e-3, 20e-3}) {
    for (double t : {0.0, 0.17e-9, 0.41e-9}) {
      for (double zz : {-0.3, 0.0, 0.2}) {
        const double a = 0.77;
        const FieldEB fe = cav.field(r * std::cos(a), r * std::sin(a), zz, t);
        const double ph = w * t + cav.phase_rad, x = k * r;
        const double Ez_exact = E0 * std::cyl_bessel_j(0.0, x) * std::cos(ph);
        const double Bt_exact = -(E0 / c) * std::cyl_bessel_j(1.0, x) * std::sin(ph);
        const double Bt = -fe.B.x() * std::sin(a) + fe.B.y() * std::cos(a);
        const double Er = fe.E.x() * std::cos(a) + fe.E.y() * std::sin(a);
        // model - exact = -(first omitted term): Ez keeps 1 - x^2/4, J0 = 1 - x^2/4 + x^4/64 - x^6/2304 ...
        const double dEz = fe.E.z() - Ez_exact, omitted_Ez = -E0 * std::pow(x, 4) / 64 * std::cos(ph);
        const double tolE = 1.1 * E0 * std::pow(x, 6) / 2304 + 1e-12 * E0;
        EXPECT_NEAR(dEz, omitted_Ez, tolE) << "r=" << r << " t=" << t;
        // J1 = x/2 - x^3/16 + x^5/384 - x^7/18432 ...; B_theta = -(E0/c) J1 sin
        const double dBt = Bt - Bt_exact, omitted_Bt = (E0 / c) * std::pow(x, 5) / 384 * std::sin(ph);
        const double tolB = 1.1 * (E0 / c) * std::pow(x, 7) / 18432 + 1e-12 * E0 / c;
        EXPECT_NEAR(dBt, omitted_Bt, tolB) << "r=" << r << " t=" << t;
        EXPECT_NEAR(Er, 0.0, 1e-9 * E0) << "r=" << r;  // e' = e''' = 0 for a constant
        EXPECT_NEAR(fe.B.z(), 0.0, 1e-30);
      }
    }
  }
  // The difference is fourth order: halving r divides it by 16.
  const double t = 0.0, ph = cav.phase_rad;
  auto diff = [&](double r) { return cav.field(r, 0, 0, t).E.z() - E0 * std::cyl_bessel_j(0.0, k * r) * std::cos(ph); };
  EXPECT_NEAR(diff(20e-3) / diff(10e-3), 16.0, 0.1);
}
