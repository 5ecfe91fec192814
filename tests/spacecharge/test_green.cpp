// SPDX-License-Identifier: GPL-3.0-or-later
// The integrated Green's function: the closed-form cell average of 1/r against independent quadratures, and the far
// formula against the closed form where the solver switches between them.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "spacecharge_detail.hpp"

namespace {

using photoinj::physics::sc_detail::cell_average_inverse_r;
using photoinj::physics::sc_detail::cell_average_inverse_r_far;
using photoinj::physics::sc_detail::integrated_green;
using photoinj::physics::sc_detail::kNearCells;

/// Average of 1/r over the box centred at (X, Y, Z) by a composite Gauss-Legendre product rule (p panels a side,
/// 4 points each): accurate when the box stays away from the origin.
double quadrature_average(double X, double Y, double Z, double hx, double hy, double hz, int p) {
  const double xg[4] = {-0.8611363115940526, -0.3399810435848563, 0.3399810435848563, 0.8611363115940526};
  const double wg[4] = {0.3478548451374538, 0.6521451548625461, 0.6521451548625461, 0.3478548451374538};
  const double c[3] = {X, Y, Z}, h[3] = {hx, hy, hz};
  std::vector<double> pts[3], wts[3];
  for (int a = 0; a < 3; ++a)
    for (int k = 0; k < p; ++k) {
      const double lo = c[a] - 0.5 * h[a] + h[a] * k / p, w = h[a] / p;
      for (int g = 0; g < 4; ++g) {
        pts[a].push_back(lo + 0.5 * w * (1 + xg[g]));
        wts[a].push_back(0.5 * w * wg[g] / h[a]);
      }
    }
  double s = 0;
  for (std::size_t i = 0; i < pts[0].size(); ++i)
    for (std::size_t j = 0; j < pts[1].size(); ++j)
      for (std::size_t k = 0; k < pts[2].size(); ++k)
        s += wts[0][i] * wts[1][j] * wts[2][k] /
             std::sqrt(pts[0][i] * pts[0][i] + pts[1][j] * pts[1][j] + pts[2][k] * pts[2][k]);
  return s;
}

// Physics: the average of 1/r over a unit cube centred on the singularity is the potential at the centre of a
// uniformly charged cube, 3 ln(2 + sqrt 3) - pi/2 = 2.3800772... (e.g. Hummer, J. Electrostatics 36 (1996) 285).
// Reference: that closed form. Tolerance 1e-12: only rounding of the 8-corner sum.
TEST(IntegratedGreen, UnitCubeAtTheSingularity) {
  const double exact = 3.0 * std::log(2.0 + std::sqrt(3.0)) - M_PI / 2.0;
  EXPECT_NEAR(cell_average_inverse_r(0, 0, 0, 1, 1, 1), exact, 1e-12);
  // Scaling: the average over a cube of side h is exact / h.
  EXPECT_NEAR(cell_average_inverse_r(0, 0, 0, 1e-4, 1e-4, 1e-4) * 1e-4, exact, 1e-11);
}

// Physics: cells of the rest-frame grid are long (aspect ratio gamma); the closed form must hold for any aspect
// ratio and offset. Reference: composite Gauss-Legendre quadrature of 1/r over the cell (cells not containing the
// origin, where the integrand is smooth). Tolerance 1e-9 relative: the quadrature converges to ~1e-12 with 48^3
// panels here, the closed form loses a few digits to cancellation.
TEST(IntegratedGreen, ClosedFormMatchesQuadratureForLongAndFlatCells) {
  struct Case {
    double X, Y, Z, hx, hy, hz;
  };
  const Case cases[] = {{0, 0, 1.0, 0.1, 0.1, 1.0},   {0.1, 0.2, 2.0, 0.1, 0.1, 1.0}, {1.0, 0, 0, 1.0, 0.1, 0.1},
                        {3.0, 2.0, 1.0, 1.0, 1.0, 1.0}, {0.3, 0, 0, 0.3, 0.3, 3.0},   {0, 0.05, 0.2, 0.2, 0.05, 0.02}};
  for (const auto& c : cases) {
    const double closed = cell_average_inverse_r(c.X, c.Y, c.Z, c.hx, c.hy, c.hz);
    const double quad = quadrature_average(c.X, c.Y, c.Z, c.hx, c.hy, c.hz, 48);
    EXPECT_NEAR(closed / quad, 1.0, 1e-9) << "cell at (" << c.X << "," << c.Y << "," << c.Z << ") size (" << c.hx
                                          << "," << c.hy << "," << c.hz << ")";
  }
}

// Physics: far from the origin the cell average is 1/R plus the second-order term of its Taylor expansion; the solver
// switches to that form at R = kNearCells * max(h). Reference: the closed form (exact). Tolerance 1e-5 relative at
// the switch (the neglected fourth-order term is ~ (h/R)^4 / 20) and 1e-7 at four times that distance.
TEST(IntegratedGreen, FarFormulaAgreesWithClosedFormAtTheSwitch) {
  const double shapes[][3] = {{1, 1, 1}, {1, 1, 10}, {1, 3, 0.2}, {0.05, 0.05, 1}};
  for (const auto& h : shapes) {
    const double hmax = std::max({h[0], h[1], h[2]});
    for (double dist : {kNearCells * hmax, 4 * kNearCells * hmax}) {
      for (const auto& dir : {std::array<double, 3>{1, 0, 0}, {0, 0, 1}, {0.6, 0.0, 0.8}, {0.577, 0.577, 0.578}}) {
        const double X = dist * dir[0], Y = dist * dir[1], Z = dist * dir[2];
        const double exact = cell_average_inverse_r(X, Y, Z, h[0], h[1], h[2]);
        const double far = cell_average_inverse_r_far(X, Y, Z, h[0], h[1], h[2]);
        EXPECT_NEAR(far / exact, 1.0, dist > 2 * kNearCells * hmax ? 1e-7 : 1e-5)
            << "cell (" << h[0] << "," << h[1] << "," << h[2] << ") at distance " << dist;
      }
    }
  }
}

// Physics: the table on Hockney's doubled grid holds G at offset d = index (index <= n) or index - 2n, even in x
// and y; with a z shift it holds G(d hz + shift). Reference: direct evaluation of the cell average (closed form or
// far form, whichever applies, checked against each other above). Tolerance 1e-5 relative (the far form's error).
TEST(IntegratedGreen, DoubledGridLayout) {
  const int n = 8;
  const double hx = 1e-4, hy = 2e-4, hz = 5e-4, shift = 3e-3;
  std::vector<double> g(8 * n * n * n), gs(8 * n * n * n);
  integrated_green(n, n, n, hx, hy, hz, 0.0, g.data());
  integrated_green(n, n, n, hx, hy, hz, shift, gs.data());
  auto idx = [&](int i, int j, int m) { return (static_cast<std::size_t>(i) * 2 * n + j) * 2 * n + m; };
  auto off = [&](int i) { return i <= n ? i : i - 2 * n; };
  for (int i = 0; i < 2 * n; ++i)
    for (int j = 0; j < 2 * n; ++j)
      for (int m = 0; m < 2 * n; ++m) {
        if (m == n) continue;  // never used by the convolution
        const double X = off(i) * hx, Y = off(j) * hy, Z = off(m) * hz;
        EXPECT_NEAR(g[idx(i, j, m)] / cell_average_inverse_r(X, Y, Z, hx, hy, hz), 1.0, 1e-5);
        EXPECT_NEAR(gs[idx(i, j, m)] / cell_average_inverse_r(X, Y, Z + shift, hx, hy, hz), 1.0, 1e-5);
      }
}

}  // namespace
