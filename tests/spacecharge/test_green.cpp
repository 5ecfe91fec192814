// SPDX-License-Identifier: GPL-3.0-or-later
// The integrated Green's function: the closed-form cell average of 1/r against independent quadratures, and the far
// formula against the closed form where the solver switches between them.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdint>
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
// uniformly charged cube, 3 ln(2 + sqrt 3) - pi/2 = 2.3800772... (elementary closed form of that integral).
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
  const Case cases[] = {{0, 0, 1.0, 0.1, 0.1, 1.0}, {0.1, 0.2, 2.0, 0.1, 0.1, 1.0},
                        {1.0, 0, 0, 1.0, 0.1, 0.1}, {3.0, 2.0, 1.0, 1.0, 1.0, 1.0},
                        {0.3, 0, 0, 0.3, 0.3, 3.0}, {0, 0.05, 0.2, 0.2, 0.05, 0.02}};
  for (const auto& c : cases) {
    const double closed = cell_average_inverse_r(c.X, c.Y, c.Z, c.hx, c.hy, c.hz);
    const double quad = quadrature_average(c.X, c.Y, c.Z, c.hx, c.hy, c.hz, 48);
    EXPECT_NEAR(closed / quad, 1.0, 1e-9)
        << "cell at (" << c.X << "," << c.Y << "," << c.Z << ") size (" << c.hx << "," << c.hy << "," << c.hz << ")";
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

// Physics: the table on Hockney's doubled grid holds G at offset (ax hx, ay hy, d hz) with d = m (m <= n) or m - 2n
// (the function is even in x and y, so only ax, ay <= n are stored); with a z shift it holds G(.., d hz + shift).
// Reference: direct evaluation of the cell average by the closed form. Tolerance 1e-5 relative (the far form's
// error, used beyond kNearCells cells).
TEST(IntegratedGreen, DoubledGridLayout) {
  const int n = 8;
  const double hx = 1e-4, hy = 2e-4, hz = 5e-4, shift = 3e-3;
  std::vector<double> g((n + 1) * (n + 1) * 2 * n), gs(g.size());
  integrated_green(n, n, n, hx, hy, hz, 0.0, g.data());
  integrated_green(n, n, n, hx, hy, hz, shift, gs.data());
  auto idx = [&](int i, int j, int m) { return (static_cast<std::size_t>(i) * (n + 1) + j) * 2 * n + m; };
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j)
      for (int m = 0; m < 2 * n; ++m) {
        if (m == n) continue;  // never used by the convolution
        const int d = m <= n ? m : m - 2 * n;
        const double X = i * hx, Y = j * hy, Z = d * hz;
        EXPECT_NEAR(g[idx(i, j, m)] / cell_average_inverse_r(X, Y, Z, hx, hy, hz), 1.0, 1e-5);
        EXPECT_NEAR(gs[idx(i, j, m)] / cell_average_inverse_r(X, Y, Z + shift, hx, hy, hz), 1.0, 1e-5);
      }
}

// Physics: the forward transform of a function even in x and y by DCT-I equals the plain 3-D DFT of the function
// laid out on the full doubled grid. Reference: a direct O(N^2) DFT of a small random even grid. Tolerance 1e-12 of
// the largest coefficient (FFT rounding).
TEST(DoubledFftTest, EvenTransformEqualsFullDft) {
  const int nx = 4, ny = 3, nz = 5, mx = 8, my = 6, mz = 10;
  photoinj::physics::sc_detail::DoubledFft fft(nx, ny, nz);
  std::vector<double> corner((nx + 1) * (ny + 1) * mz);
  std::uint64_t state = 7;
  for (auto& v : corner) {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    v = static_cast<double>(state >> 11) / 9007199254740992.0 - 0.5;
  }
  auto full = [&](int i, int j, int m) {
    const int a = std::min(i, mx - i), b = std::min(j, my - j);
    return corner[(static_cast<std::size_t>(a) * (ny + 1) + b) * mz + m];
  };
  auto* red = fft.alloc_spectrum();
  fft.forward_even_xy(corner.data(), red);
  double worst = 0, peak = 0;
  for (int p = 0; p < mx; ++p)
    for (int q = 0; q < my; ++q)
      for (int r = 0; r <= nz; ++r) {
        std::complex<double> X = 0;
        for (int i = 0; i < mx; ++i)
          for (int j = 0; j < my; ++j)
            for (int m = 0; m < mz; ++m)
              X += full(i, j, m) *
                   std::polar(1.0, -2 * M_PI *
                                       (static_cast<double>(p) * i / mx + static_cast<double>(q) * j / my +
                                        static_cast<double>(r) * m / mz));
        const auto got =
            red[(static_cast<std::size_t>(std::min(p, mx - p)) * (ny + 1) + std::min(q, my - q)) * fft.kzp() + r];
        worst = std::max(worst, std::abs(got - X));
        peak = std::max(peak, std::abs(X));
      }
  photoinj::physics::sc_detail::DoubledFft::free_spectrum(red);
  EXPECT_LT(worst / peak, 1e-12);
}

// Physics: the pruned forward transform of a compact grid and the inverse give back the grid (the doubled grid's
// zero padding is implicit). Reference: the input. Tolerance 1e-13 relative (FFT rounding).
TEST(DoubledFftTest, CompactRoundTrip) {
  const int nx = 6, ny = 5, nz = 7;
  photoinj::physics::sc_detail::DoubledFft fft(nx, ny, nz);
  std::vector<double> in(nx * ny * nz), out(in.size());
  for (std::size_t i = 0; i < in.size(); ++i) in[i] = std::sin(1.3 * static_cast<double>(i)) + 0.1;
  auto* spec = fft.alloc_spectrum();
  fft.forward_compact(in.data(), spec);
  fft.inverse_compact(spec, out.data());
  photoinj::physics::sc_detail::DoubledFft::free_spectrum(spec);
  const double norm = 1.0 / (8.0 * nx * ny * nz);
  for (std::size_t i = 0; i < in.size(); ++i) EXPECT_NEAR(out[i] * norm, in[i], 1e-13);
}

}  // namespace
