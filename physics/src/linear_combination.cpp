// SPDX-License-Identifier: GPL-3.0-or-later
// See photoinj/physics/detail/linear_combination.hpp. physics/CMakeLists.txt compiles this file with
// -ffp-contract=off.
#include "photoinj/physics/detail/linear_combination.hpp"

namespace photoinj::physics::detail {

void linear_combination(int nvec, const double* c, const double* const* X, double* z, std::size_t n) {
  if (X[0] == z) {
    if (c[0] != 1.0)
      for (std::size_t j = 0; j < n; ++j) z[j] *= c[0];
  } else {
    const double* x0 = X[0];
    for (std::size_t j = 0; j < n; ++j) z[j] = c[0] * x0[j];
  }
  for (int i = 1; i < nvec; ++i) {
    const double* xi = X[i];
    const double ci = c[i];
    for (std::size_t j = 0; j < n; ++j) z[j] += ci * xi[j];
  }
}

}  // namespace photoinj::physics::detail
