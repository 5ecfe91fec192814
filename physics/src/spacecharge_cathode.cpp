// SPDX-License-Identifier: GPL-3.0-or-later
// The cathode's face on a cathode-anchored space-charge grid: the exact face field of the cell-uniform charge next to
// it, and the potentials behind the self-field of a macroparticle near it (spacecharge_detail.hpp says why).
#include <cmath>
#include <cstdlib>

#include "photoinj/common/units.hpp"
#include "spacecharge_detail.hpp"

namespace photoinj::physics::sc_detail {

namespace {
constexpr double kCoulomb = 1.0 / (4.0 * constants::pi * constants::epsilon0_F_per_m);  // V m / C
constexpr int kTableXY = CathodeFace::kReach + 2;
constexpr int kTableZ = 2 * CathodeFace::kDepth;
}  // namespace

CathodeFace::CathodeFace(double hx, double hy, double hs) : hx_(hx), hy_(hy), hs_(hs) {
  table_.resize(static_cast<std::size_t>(kTableXY + 1) * (kTableXY + 1) * (kTableZ + 1));
  for (int i = 0; i <= kTableXY; ++i)
    for (int j = 0; j <= kTableXY; ++j)
      for (int k = 0; k <= kTableZ; ++k)
        table_[(static_cast<std::size_t>(i) * (kTableXY + 1) + j) * (kTableZ + 1) + k] =
            kCoulomb * cell_average_inverse_r(i * hx, j * hy, k * hs, hx, hy, hs);
  // The face kernel. A unit charge uniform in the cell of node (di, dj, k) (s in [(k - 1) hs, k hs]) and its image
  // (-1 in the mirror cell): potential on the axis below it phi(s) = kC [A(zc - s) - A(-zc - s)], zc = (k - 1/2) hs,
  // A the cell average of 1/r. Exact face field -phi'(0) by a symmetric difference over +-delta (the potential of a
  // uniform cell is C^1 across its faces, so the error is O(delta) with delta = 1e-6 hs: ~1e-6 relative, far below
  // the grid's own error); the grid's estimate -(phi(hs/2) - phi(-hs/2)) / hs from the same kernel at the nodes.
  const int w = 2 * kReach + 1;
  face_.resize(static_cast<std::size_t>(w) * w * kLayers);
  for (int di = -kReach; di <= kReach; ++di)
    for (int dj = -kReach; dj <= kReach; ++dj)
      for (int k = 1; k <= kLayers; ++k) {
        const double X = di * hx, Y = dj * hy, zc = (k - 0.5) * hs;
        auto phi = [&](double s) {
          return kCoulomb *
                 (cell_average_inverse_r(X, Y, zc - s, hx, hy, hs) - cell_average_inverse_r(X, Y, -zc - s, hx, hy, hs));
        };
        const double delta = 1e-6 * hs;
        const double exact = -(phi(delta) - phi(-delta)) / (2.0 * delta);
        const double grid = -(phi(0.5 * hs) - phi(-0.5 * hs)) / hs;
        face_[(static_cast<std::size_t>(di + kReach) * w + (dj + kReach)) * kLayers + (k - 1)] = exact - grid;
      }
}

double CathodeFace::green(int di, int dj, int dk) const {
  return table_[(static_cast<std::size_t>(std::abs(di)) * (kTableXY + 1) + std::abs(dj)) * (kTableZ + 1) +
                std::abs(dk)];
}

double CathodeFace::face_kernel(int di, int dj, int k) const {
  const int w = 2 * kReach + 1;
  return face_[(static_cast<std::size_t>(di + kReach) * w + (dj + kReach)) * kLayers + (k - 1)];
}

double CathodeFace::bunch_potential(int di, int dj, int dk) const { return green(di, dj, dk); }

double CathodeFace::image_potential(int di, int dj, int ka_plus_kb) const { return -green(di, dj, ka_plus_kb - 1); }

}  // namespace photoinj::physics::sc_detail
