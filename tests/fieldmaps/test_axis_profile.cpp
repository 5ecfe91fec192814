// SPDX-License-Identifier: GPL-3.0-or-later
// The quintic B-spline representation of on-axis profiles.
//
// Reference: spline theory (de Boor, "A Practical Guide to Splines", 2001): a complete quintic interpolating
// spline reproduces polynomials of degree <= 5 exactly, and a uniform quintic B-spline is C4 continuous.
// Tolerances: rounding of the banded solve and of the Horner sums, ~1e-12 of the values involved.
#include <gtest/gtest.h>

#include <cmath>

#include "photoinj/common/error.hpp"
#include "photoinj/fieldmaps/axis_profile.hpp"

using namespace photoinj;
using namespace photoinj::fieldmaps;

TEST(AxisProfile, CompleteSplineReproducesQuintics) {
  auto poly = [](double z) {
    // p(z) = 1 + 2z - 3z^2 + 4z^3 - 5z^4 + 6z^5 on [-0.5, 0.7]
    AxisDerivs d;
    d.f = 1 + z * (2 + z * (-3 + z * (4 + z * (-5 + 6 * z))));
    d.d1 = 2 + z * (-6 + z * (12 + z * (-20 + 30 * z)));
    d.d2 = -6 + z * (24 + z * (-60 + 120 * z));
    d.d3 = 24 + z * (-120 + 360 * z);
    return d;
  };
  const AxisProfile p = AxisProfile::from_function(poly, -0.5, 0.7, 0.01, false);
  for (int i = 0; i <= 997; ++i) {
    const double z = -0.5 + 1.2 * i / 997.0;
    const AxisDerivs a = p.eval(z), b = poly(z);
    EXPECT_NEAR(a.f, b.f, 1e-11) << z;
    EXPECT_NEAR(a.d1, b.d1, 1e-9) << z;
    EXPECT_NEAR(a.d2, b.d2, 1e-7) << z;
    EXPECT_NEAR(a.d3, b.d3, 1e-5) << z;
  }
}

TEST(AxisProfile, LeastSquaresReproducesQuadraticsAndIsC4) {
  // A quadratic has zero third differences of its B-spline coefficients, so the P-spline penalty does not bias
  // it: the fit is exact. Continuity: f .. f''' agree across a knot to rounding (C4: even f'''' is continuous).
  std::vector<double> z, f;
  for (int i = 0; i <= 300; ++i) {
    z.push_back(0.3 * i / 300.0);
    f.push_back(2.0 - 5.0 * z.back() + 40.0 * z.back() * z.back());
  }
  const AxisProfile p = AxisProfile::from_samples(z, f, "quadratic");
  const double s = p.scale();
  for (int i = 0; i <= 311; ++i) {
    const double zz = 0.3 * i / 311.0;
    EXPECT_NEAR(p.eval(zz).f * s, 2.0 - 5.0 * zz + 40.0 * zz * zz, 1e-9) << zz;
    EXPECT_NEAR(p.eval(zz).d2 * s, 80.0, 1e-5) << zz;
  }
  // continuity across knots of a generic (sine) profile
  std::vector<double> f2;
  for (double zz : z) f2.push_back(std::sin(40 * zz));
  const AxisProfile q = AxisProfile::from_samples(z, f2, "sine");
  const double h = q.knot_spacing();
  // Across a knot at +-e the exact change is <= 2 e max|next derivative| (40^(n+1) for sin(40 z)); rounding of the
  // Horner sums adds ~1e-16 / h^n.
  for (int j = 1; j < 20; ++j) {
    const double zk = q.z_min() + j * h, e = 1e-11;
    const AxisDerivs a = q.eval(zk - e), b = q.eval(zk + e);
    EXPECT_NEAR(a.f, b.f, 2 * e * 40 + 1e-12);
    EXPECT_NEAR(a.d1, b.d1, 2 * e * 1600 + 1e-9);
    EXPECT_NEAR(a.d2, b.d2, 2 * e * 64000 + 1e-6);
    EXPECT_NEAR(a.d3, b.d3, 2 * e * 2.56e6 + 1e-3);
  }
}

TEST(AxisProfile, BadSamples) {
  std::vector<double> z{0, 1, 2, 3, 4, 5, 6, 7}, f{1, 2, 3, 4, 5, 6, 7, 8};
  EXPECT_NO_THROW(AxisProfile::from_samples(z, f, "ok"));
  auto bad = z;
  bad[4] = 3;
  EXPECT_THROW(AxisProfile::from_samples(bad, f, "nonmono"), InputError);
  auto nan = f;
  nan[2] = std::nan("");
  EXPECT_THROW(AxisProfile::from_samples(z, nan, "nan"), InputError);
  EXPECT_THROW(AxisProfile::from_samples({0, 1, 2}, {1, 2, 3}, "few"), InputError);
  EXPECT_THROW(AxisProfile::from_samples(z, std::vector<double>(8, 0.0), "zero"), InputError);
  EXPECT_THROW(AxisProfile::from_samples(z, f, "negative knots", -1.0), InputError);
  try {
    AxisProfile::from_samples(bad, f, "myfile.dat");
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("myfile.dat"), std::string::npos);
  }
}
