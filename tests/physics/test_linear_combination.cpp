// SPDX-License-Identifier: GPL-3.0-or-later
// The tracker's optimized linear combination (photoinj/physics/detail/linear_combination.hpp) against SUNDIALS'
// own N_VLinearCombination_Serial, the reference it replaces: the same bits for every branch the library has for
// three or more vectors, any vector length, and coefficients like a Butcher table's (fractions with long binary
// expansions, negative, zero and one). Bitwise, not within a tolerance: a tracker run must give the library's steps,
// so that datasets made before and after the change hold the same numbers.
#include <gtest/gtest.h>

#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "photoinj/physics/detail/linear_combination.hpp"

namespace {

struct Vectors {
  SUNContext ctx = nullptr;
  std::vector<N_Vector> v;
  Vectors(int count, sunindextype n) {
    SUNContext_Create(nullptr, &ctx);
    for (int i = 0; i < count; ++i) v.push_back(N_VNew_Serial(n, ctx));
  }
  ~Vectors() {
    for (N_Vector x : v) N_VDestroy(x);
    SUNContext_Free(&ctx);
  }
};

std::uint64_t bits(double x) { return std::bit_cast<std::uint64_t>(x); }

}  // namespace

TEST(LinearCombination, SameBitsAsSundialsForEveryBranchAndLength) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-30, 30);
  std::size_t compared = 0, differing = 0;
  for (sunindextype n : {1, 6, 96, 97, 1000}) {
    for (int nvec = 3; nvec <= 14; ++nvec) {
      // Branches of N_VLinearCombination_Serial: z is X[0] with c[0] == 1 (in-place accumulation, the ERK stage
      // update), z is X[0] with another c[0], z apart from the X.
      for (int branch = 0; branch < 3; ++branch) {
        Vectors ref(nvec + 1, n), ours(nvec + 1, n);
        for (int i = 0; i <= nvec; ++i)
          for (sunindextype j = 0; j < n; ++j) {
            const double x = std::ldexp(u(rng), exponent(rng));
            NV_Ith_S(ref.v[i], j) = x;
            NV_Ith_S(ours.v[i], j) = x;
          }
        std::vector<double> c(static_cast<std::size_t>(nvec));
        for (int i = 0; i < nvec; ++i) c[i] = (i % 4 == 3) ? 0.0 : u(rng) * 44.0 / 45.0;
        c[0] = branch == 0 ? 1.0 : c[0];
        std::vector<N_Vector> xr(ref.v.begin(), ref.v.begin() + nvec), xo(ours.v.begin(), ours.v.begin() + nvec);
        N_Vector zr = branch == 2 ? ref.v[nvec] : ref.v[0];
        N_Vector zo = branch == 2 ? ours.v[nvec] : ours.v[0];
        ASSERT_EQ(N_VLinearCombination_Serial(nvec, c.data(), xr.data(), zr), 0);
        std::vector<const double*> px;
        for (N_Vector x : xo) px.push_back(N_VGetArrayPointer(x));
        photoinj::physics::detail::linear_combination(nvec, c.data(), px.data(), N_VGetArrayPointer(zo),
                                                      static_cast<std::size_t>(n));
        for (sunindextype j = 0; j < n; ++j) {
          ++compared;
          differing += bits(NV_Ith_S(zr, j)) != bits(NV_Ith_S(zo, j));
        }
      }
    }
  }
  EXPECT_GT(compared, 40000u);
  EXPECT_EQ(differing, 0u);
}
