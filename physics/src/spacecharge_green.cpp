// SPDX-License-Identifier: GPL-3.0-or-later
// The integrated Green's function (IGF) of the open-boundary Poisson problem.
//
// With the charge of node j spread uniformly over its cell (Qiang et al., PRST-AB 9, 044204 (2006)), the potential
// at node i is phi_i = 1/(4 pi eps0) sum_j q_j Gbar(r_i - r_j), where Gbar(R) is the average of 1/|R - r'| over a cell
// centred at the origin. The triple antiderivative of 1/r (Qiang 2006, eq. 4)
//   F(x,y,z) = yz ln(x + r) + xz ln(y + r) + xy ln(z + r)
//              - x^2/2 atan(yz/(x r)) - y^2/2 atan(xz/(y r)) - z^2/2 atan(xy/(z r)),
// evaluated with alternating signs at the 8 corners of the cell, gives the integral exactly. This stays accurate for
// cells of any aspect ratio (the rest-frame cells of a relativistic bunch are long), where sampling 1/r at the cell
// centre is not. Far from the origin the 8-corner difference cancels (F ~ R^2 ln R, the integral ~ h^3/R) and would
// lose digits, so beyond kNearCells * max(h) the midpoint rule with its second-order correction is used instead:
//   Gbar = 1/R + sum_i h_i^2 (3 X_i^2 - R^2) / (24 R^5) + O(h^4/R^5),
// whose relative error at R = 8 h is below 1e-5 (tests/spacecharge check both forms against each other).

#include <algorithm>
#include <cmath>
#include <vector>

#include "spacecharge_detail.hpp"

namespace photoinj::physics::sc_detail {

namespace {

/// c * ... ln(c + r) written without cancellation for c < 0: ln(c + r) = ln((a^2 + b^2) / (r - c)).
inline double log_term(double ab, double c, double a2b2, double r) {
  if (ab == 0.0) return 0.0;
  return ab * (c >= 0.0 ? std::log(c + r) : std::log(a2b2 / (r - c)));
}
/// c^2/2 atan(ab / (c r)); the factor c^2 makes the term vanish (continuously) at c = 0.
inline double atan_term(double c, double ab, double r) {
  if (c == 0.0) return 0.0;
  return 0.5 * c * c * std::atan(ab / (c * r));
}

/// The antiderivative F of 1/r above.
inline double antiderivative(double x, double y, double z) {
  const double x2 = x * x, y2 = y * y, z2 = z * z;
  const double r = std::sqrt(x2 + y2 + z2);
  if (r == 0.0) return 0.0;
  return log_term(y * z, x, y2 + z2, r) + log_term(x * z, y, x2 + z2, r) + log_term(x * y, z, x2 + y2, r) -
         atan_term(x, y * z, r) - atan_term(y, x * z, r) - atan_term(z, x * y, r);
}

}  // namespace

double cell_average_inverse_r(double X, double Y, double Z, double hx, double hy, double hz) {
  const double x[2] = {X - 0.5 * hx, X + 0.5 * hx};
  const double y[2] = {Y - 0.5 * hy, Y + 0.5 * hy};
  const double z[2] = {Z - 0.5 * hz, Z + 0.5 * hz};
  double s = 0.0;
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b)
      for (int c = 0; c < 2; ++c) {
        const double sign = ((a + b + c) % 2 == 1) ? 1.0 : -1.0;  // + at the (2,2,2) corner
        s += sign * antiderivative(x[a], y[b], z[c]);
      }
  return s / (hx * hy * hz);
}

double cell_average_inverse_r_far(double X, double Y, double Z, double hx, double hy, double hz) {
  const double R2 = X * X + Y * Y + Z * Z;
  const double R = std::sqrt(R2);
  const double corr = hx * hx * (3.0 * X * X - R2) + hy * hy * (3.0 * Y * Y - R2) + hz * hz * (3.0 * Z * Z - R2);
  return 1.0 / R + corr / (24.0 * R2 * R2 * R);
}

void integrated_green(int nx, int ny, int nz, double hx, double hy, double hz, double z_shift, double* g) {
  const bool symmetric = (z_shift == 0.0);
  // Offsets in z: d in [0, nz] (even function) or d in [-(nz - 1), nz] (shifted), Z_l = (dmin + l) hz + z_shift.
  const int dmin = symmetric ? 0 : -(nz - 1);
  const int L = nz - dmin + 1;
  const int tx = nx + 1, ty = ny + 1;  // transverse offsets 0..n (the function is even in x and y)
  std::vector<double> table(static_cast<std::size_t>(tx) * ty * L);
  auto T = [&](int ax, int ay, int l) -> double& {
    return table[(static_cast<std::size_t>(ax) * ty + ay) * L + l];
  };
  const double hmax = std::max({hx, hy, hz});
  const double r_near = kNearCells * hmax;

  // Far cells first (everything), then overwrite the near ones from a lattice of corner values.
#pragma omp parallel for schedule(static)
  for (int ax = 0; ax < tx; ++ax)
    for (int ay = 0; ay < ty; ++ay)
      for (int l = 0; l < L; ++l) {
        const double X = ax * hx, Y = ay * hy, Z = (dmin + l) * hz + z_shift;
        const double R = std::sqrt(X * X + Y * Y + Z * Z);
        T(ax, ay, l) = (R >= r_near) ? cell_average_inverse_r_far(X, Y, Z, hx, hy, hz) : 0.0;
      }

  const int Ax = std::min(nx, static_cast<int>(std::ceil(r_near / hx)));
  const int Ay = std::min(ny, static_cast<int>(std::ceil(r_near / hy)));
  int l_lo = L, l_hi = -1;
  for (int l = 0; l < L; ++l)
    if (std::abs((dmin + l) * hz + z_shift) < r_near) {
      l_lo = std::min(l_lo, l);
      l_hi = std::max(l_hi, l);
    }
  if (l_hi >= l_lo) {
    // Corner lattice: x corners (i - 1/2) hx for i = 0..Ax+1, y likewise, z corners Z_l - hz/2 for l = l_lo..l_hi+1.
    const int cx = Ax + 2, cy = Ay + 2, cz = l_hi - l_lo + 2;
    std::vector<double> F(static_cast<std::size_t>(cx) * cy * cz);
    auto Fi = [&](int i, int j, int k) -> double& { return F[(static_cast<std::size_t>(i) * cy + j) * cz + k]; };
#pragma omp parallel for schedule(static)
    for (int i = 0; i < cx; ++i)
      for (int j = 0; j < cy; ++j)
        for (int k = 0; k < cz; ++k)
          Fi(i, j, k) = antiderivative((i - 0.5) * hx, (j - 0.5) * hy, (dmin + l_lo + k - 0.5) * hz + z_shift);
    const double inv_v = 1.0 / (hx * hy * hz);
#pragma omp parallel for schedule(static)
    for (int ax = 0; ax <= Ax; ++ax)
      for (int ay = 0; ay <= Ay; ++ay)
        for (int l = l_lo; l <= l_hi; ++l) {
          const double X = ax * hx, Y = ay * hy, Z = (dmin + l) * hz + z_shift;
          if (std::sqrt(X * X + Y * Y + Z * Z) >= r_near) continue;
          const int k = l - l_lo;
          const double s = Fi(ax + 1, ay + 1, k + 1) - Fi(ax, ay + 1, k + 1) - Fi(ax + 1, ay, k + 1) +
                           Fi(ax, ay, k + 1) - Fi(ax + 1, ay + 1, k) + Fi(ax, ay + 1, k) + Fi(ax + 1, ay, k) -
                           Fi(ax, ay, k);
          T(ax, ay, l) = s * inv_v;
        }
  }

  // Scatter onto the doubled grid.
  const int mx = 2 * nx, my = 2 * ny, mz = 2 * nz;
#pragma omp parallel for schedule(static)
  for (int ix = 0; ix < mx; ++ix) {
    const int ax = ix <= nx ? ix : mx - ix;
    for (int iy = 0; iy < my; ++iy) {
      const int ay = iy <= ny ? iy : my - iy;
      double* line = g + (static_cast<std::size_t>(ix) * my + iy) * mz;
      for (int m = 0; m < mz; ++m) {
        const int d = m <= nz ? m : m - mz;
        const int l = symmetric ? std::abs(d) : d - dmin;
        line[m] = T(ax, ay, l);
      }
    }
  }
}

}  // namespace photoinj::physics::sc_detail
