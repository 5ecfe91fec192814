// SPDX-License-Identifier: GPL-3.0-or-later
// The integrated Green's function (IGF) of the open-boundary Poisson problem.
//
// With the charge of node j spread uniformly over its cell (Qiang et al., PRST-AB 9, 044204 (2006)), the potential
// at node i is phi_i = 1/(4 pi eps0) sum_j q_j Gbar(r_i - r_j), where Gbar(R) is the average of 1/|R - r'| over a cell
// centred at the origin. The triple antiderivative of 1/r (as in Qiang et al. 2006)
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
  // g: (nx + 1) * (ny + 1) * 2nz values, see spacecharge_detail.hpp.
  const bool symmetric = (z_shift == 0.0);
  const int tx = nx + 1, ty = ny + 1, mz = 2 * nz;
  const double hmax = std::max({hx, hy, hz});
  const double r_near = kNearCells * hmax;
  const double hx2 = hx * hx, hy2 = hy * hy, hz2 = hz * hz, h2sum = hx2 + hy2 + hz2;

  // z offsets of the near cells: the contiguous range d = d_lo .. d_hi of centres within r_near in z.
  const int d_min = symmetric ? 0 : -(nz - 1), d_max = nz;
  int d_lo = d_max + 1, d_hi = d_min - 1;
  for (int d = d_min; d <= d_max; ++d)
    if (std::abs(d * hz + z_shift) < r_near) {
      d_lo = std::min(d_lo, d);
      d_hi = std::max(d_hi, d);
    }
  const bool any_near = d_hi >= d_lo;
  const int Ax = std::min(nx, static_cast<int>(std::ceil(r_near / hx)));
  const int Ay = std::min(ny, static_cast<int>(std::ceil(r_near / hy)));
  // Corners (i - 1/2) hx for i = 0..Ax+1, likewise y, and (d - 1/2) hz + z_shift for d = d_lo..d_hi+1.
  const int cx = Ax + 2, cy = Ay + 2, cz = any_near ? d_hi - d_lo + 2 : 0;
  std::vector<double> F(static_cast<std::size_t>(cx) * cy * cz);
  auto Fi = [&](int i, int j, int k) -> double& { return F[(static_cast<std::size_t>(i) * cy + j) * cz + k]; };
  const double inv_v = 1.0 / (hx * hy * hz);
  // Offsets: d = m for m <= nz, m - 2nz above; for the even function only m <= nz is computed and mirrored.
  const int m_end = symmetric ? nz + 1 : mz;
  const long lines = static_cast<long>(tx) * ty;

#pragma omp parallel
  {
    // Far form everywhere (one vectorizable loop per line); near cells are overwritten below.
#pragma omp for schedule(static) nowait
    for (long L = 0; L < lines; ++L) {
      const int ax = static_cast<int>(L / ty), ay = static_cast<int>(L % ty);
      double* line = g + static_cast<std::size_t>(L) * mz;
      const double X = ax * hx, Y = ay * hy, XY2 = X * X + Y * Y, cxy = 3.0 * (hx2 * X * X + hy2 * Y * Y);
#pragma omp simd
      for (int m = 0; m < m_end; ++m) {
        const double Z = (m <= nz ? m : m - mz) * hz + z_shift;
        const double R2 = XY2 + Z * Z;
        const double inv = 1.0 / std::sqrt(R2 > 0.0 ? R2 : 1.0);  // R = 0 is a near cell, overwritten below
        const double inv2 = inv * inv;
        line[m] = inv + (cxy + 3.0 * hz2 * Z * Z - h2sum * R2) * inv2 * inv2 * inv / 24.0;
      }
    }
    // The antiderivative on the corner lattice of the near region (shared by neighbouring cells).
    if (any_near) {
#pragma omp for schedule(static)
      for (int i = 0; i < cx; ++i)
        for (int j = 0; j < cy; ++j)
          for (int k = 0; k < cz; ++k)
            Fi(i, j, k) = antiderivative((i - 0.5) * hx, (j - 0.5) * hy, (d_lo + k - 0.5) * hz + z_shift);
    }
#pragma omp barrier
    // Per line: the near cells by the exact corner formula, then (even function) the mirror half in z.
#pragma omp for schedule(static)
    for (long L = 0; L < lines; ++L) {
      const int ax = static_cast<int>(L / ty), ay = static_cast<int>(L % ty);
      double* line = g + static_cast<std::size_t>(L) * mz;
      if (any_near && ax <= Ax && ay <= Ay) {
        for (int d = d_lo; d <= d_hi; ++d) {
          const double X = ax * hx, Y = ay * hy, Z = d * hz + z_shift;
          if (std::sqrt(X * X + Y * Y + Z * Z) >= r_near) continue;
          const int k = d - d_lo;
          const double sum = Fi(ax + 1, ay + 1, k + 1) - Fi(ax, ay + 1, k + 1) - Fi(ax + 1, ay, k + 1) +
                             Fi(ax, ay, k + 1) - Fi(ax + 1, ay + 1, k) + Fi(ax, ay + 1, k) + Fi(ax + 1, ay, k) -
                             Fi(ax, ay, k);
          line[d >= 0 ? d : d + mz] = sum * inv_v;
        }
      }
      if (symmetric)
        for (int m = nz + 1; m < mz; ++m) line[m] = line[mz - m];
    }
  }
}

}  // namespace photoinj::physics::sc_detail
