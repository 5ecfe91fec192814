// SPDX-License-Identifier: GPL-3.0-or-later
// Charge deposit (conservation, moments), determinism over thread counts, the Green's function cache and the
// [space_charge] configuration table.

#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstring>
#include <numeric>
#include <string>

#include "photoinj/common/config.hpp"
#include "photoinj/common/error.hpp"
#include "sc_support.hpp"

namespace {

using namespace photoinj;
using namespace photoinj::sctest;
using physics::SpaceChargeConfig;
using physics::SpaceChargeSolver;

/// A lopsided pseudo-random cloud with unequal charges (deterministic LCG).
Ensemble cloud(int n, double uz, double z0 = 0.05) {
  Ensemble e;
  std::uint64_t state = 987654321;
  auto next = [&]() {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) / 9007199254740992.0;
  };
  for (int p = 0; p < n; ++p) {
    const double u = next(), v = next(), w = next(), r = next();
    e.add(1e-3 * (u - 0.5) * (1 + w), 0.8e-3 * (v - 0.5), z0 + 2e-3 * w * w, -1e-9 / n * (0.5 + r), uz * (1 + 0.01 * r),
          1e-3 * (u - 0.5), 0.0);
  }
  return e;
}

// Physics: charge conservation. The deposit works in integer quanta (the bin's total |q| is 2^52 quanta) and splits
// each particle's rounded charge into eight CIC parts that sum to it exactly, so the grid holds exactly the
// particles' quanta. Reference: the sum over particles. Tolerance: exact in quanta; 1e-14 relative in coulombs (the
// rounding of each particle's charge to a quantum, 2e-16 of the total, and of the double sums).
TEST(SpaceChargeDeposit, ConservesChargeExactly) {
  const Ensemble e = cloud(10000, 2.0);
  SpaceChargeSolver solver(SpaceChargeConfig{});
  const auto d = solver.deposit(e.input());
  const std::int64_t grid_quanta = std::accumulate(d.quanta.begin(), d.quanta.end(), std::int64_t{0});
  EXPECT_EQ(grid_quanta, d.particle_quanta);
  const double q_particles = std::accumulate(e.q.begin(), e.q.end(), 0.0);
  const double q_grid = std::accumulate(d.charge_C.begin(), d.charge_C.end(), 0.0);
  EXPECT_NEAR(q_grid / q_particles, 1.0, 1e-14);
  // No charge on the outermost node planes (the grid's one-cell margin).
  for (int i = 0; i < d.grid.nx; ++i)
    for (int j = 0; j < d.grid.ny; ++j)
      for (int k = 0; k < d.grid.nz; ++k) {
        if (i == 0 || j == 0 || k == 0 || i == d.grid.nx - 1 || j == d.grid.ny - 1 || k == d.grid.nz - 1) {
          ASSERT_EQ(d.quanta[(static_cast<std::size_t>(i) * d.grid.ny + j) * d.grid.nz + k], 0);
        }
      }
}

// Physics: CIC assignment conserves the first moment (dipole): sum_nodes q_node x_node = sum_p q_p x_p, in x, y
// and the rest-frame s = gamma z. Reference: the particle sums. Tolerance 1e-9 of the bunch size (the rounding of
// the parts to quanta, 2e-16 each).
TEST(SpaceChargeDeposit, ConservesTheDipoleMoment) {
  const Ensemble e = cloud(5000, 5.0);
  SpaceChargeSolver solver(SpaceChargeConfig{});
  const auto d = solver.deposit(e.input());
  const auto& g = d.grid;
  double mq[3] = {0, 0, 0}, mp[3] = {0, 0, 0}, Q = 0;
  for (int i = 0; i < g.nx; ++i)
    for (int j = 0; j < g.ny; ++j)
      for (int k = 0; k < g.nz; ++k) {
        const double q = d.charge_C[(static_cast<std::size_t>(i) * g.ny + j) * g.nz + k];
        mq[0] += q * (g.x0_m + i * g.hx_m);
        mq[1] += q * (g.y0_m + j * g.hy_m);
        mq[2] += q * (g.s0_m + k * g.hs_m);
      }
  for (std::size_t p = 0; p < e.size(); ++p) {
    mp[0] += e.q[p] * e.x[p];
    mp[1] += e.q[p] * e.y[p];
    mp[2] += e.q[p] * g.gamma_frame * e.z[p];
    Q += e.q[p];
  }
  EXPECT_NEAR(mq[0] / Q, mp[0] / Q, 1e-12);
  EXPECT_NEAR(mq[1] / Q, mp[1] / Q, 1e-12);
  EXPECT_NEAR(mq[2] / Q, mp[2] / Q, 1e-12 * g.gamma_frame * 1e2);
  // The frame: gamma of beta_z = sum(|q| uz) / sum(|q| gamma).
  double su = 0, sg = 0;
  for (std::size_t p = 0; p < e.size(); ++p) {
    su += std::abs(e.q[p]) * e.uz[p];
    sg += std::abs(e.q[p]) * std::sqrt(1 + e.ux[p] * e.ux[p] + e.uy[p] * e.uy[p] + e.uz[p] * e.uz[p]);
  }
  EXPECT_NEAR(g.beta_z, su / sg, 1e-14);
}

// Determinism: the deposit (integer sums) and the whole solve (line-by-line FFTs, per-particle interpolation) give
// bitwise identical results with 1 and 2 threads. Reference: the 1-thread run. Tolerance: bitwise.
TEST(SpaceChargeDeterminism, OneAndTwoThreadsBitwise) {
  const Ensemble e = cloud(7000, 0.5, 1e-3);
  const int saved = omp_get_max_threads();
  SpaceChargeConfig cfg;
  cfg.energy_bins = 3;
  cfg.max_bin_spread = 0.0005;
  cfg.image_charge = true;
  std::vector<std::int64_t> quanta[2];
  std::vector<double> fields[2];
  for (int t = 0; t < 2; ++t) {
    omp_set_num_threads(t + 1);
    SpaceChargeSolver solver(cfg);
    quanta[t] = solver.deposit(e.input()).quanta;
    Ensemble run = e;
    run.solve(solver);
    run.solve(solver);  // second solve: cached Green's function path
    EXPECT_EQ(solver.stats().bins_used, 3);
    EXPECT_EQ(solver.stats().image_solves, 2u);
    for (const auto* v : {&run.Ex, &run.Ey, &run.Ez, &run.Bx, &run.By, &run.Bz})
      fields[t].insert(fields[t].end(), v->begin(), v->end());
  }
  omp_set_num_threads(saved);
  ASSERT_EQ(quanta[0].size(), quanta[1].size());
  EXPECT_TRUE(quanta[0] == quanta[1]);
  ASSERT_EQ(fields[0].size(), fields[1].size());
  std::size_t differ = 0;
  for (std::size_t i = 0; i < fields[0].size(); ++i)
    if (std::memcmp(&fields[0][i], &fields[1][i], sizeof(double)) != 0) ++differ;
  EXPECT_EQ(differ, 0u);
}

// The Green's function FFT is reused while the spacing is kept: the same bunch again, or grown by less than the
// slack, reuses it; a bunch grown beyond the slack gets a new spacing. Reference: the cache counter.
TEST(SpaceChargeGrid, GreenFunctionCacheFollowsTheSlackRule) {
  SpaceChargeConfig cfg;
  cfg.grid_slack = 0.05;
  cfg.image_charge = false;
  SpaceChargeSolver solver(cfg);
  Ensemble e = cloud(2000, 1.0);
  e.solve(solver);
  EXPECT_EQ(solver.stats().green_computed, 1u);
  e.solve(solver);
  EXPECT_EQ(solver.stats().green_computed, 1u);
  for (auto& x : e.x) x *= 1.03;  // inside the 5% slack
  e.solve(solver);
  EXPECT_EQ(solver.stats().green_computed, 1u);
  for (auto& x : e.x) x *= 1.05;  // now 8% larger than the fit: new spacing
  e.solve(solver);
  EXPECT_EQ(solver.stats().green_computed, 2u);
  for (auto& x : e.x) x *= 0.7;  // much smaller: the grid would be too coarse, new spacing
  e.solve(solver);
  EXPECT_EQ(solver.stats().green_computed, 3u);
  EXPECT_EQ(solver.solves(), 5u);
}

// Configuration: every key of [space_charge] is read with its unit-bearing name; unknown keys and bad values are
// InputErrors that name the key.
TEST(SpaceChargeConfigTable, ParsesAndRejects) {
  {
    auto t = parse_toml_string(
        "nx = 16\nny = 24\nnz = 64\nimage_charge = false\nimage_charge_until_z_m = 0.05\nenergy_bins = 4\n"
        "interval_s = 2e-12\ngrid_slack = 0.1\nmax_bin_spread = 0.03\nfilter = \"lowpass\"\nfilter_passes = 2\n"
        "filter_cutoff = 0.4\nfilter_axes = \"z\"\nnz_cathode = 96\n",
        "sc.toml");
    ConfigTable table(t, "sc.toml");
    const auto c = SpaceChargeConfig::parse(table);
    EXPECT_EQ(c.nx, 16);
    EXPECT_EQ(c.ny, 24);
    EXPECT_EQ(c.nz, 64);
    EXPECT_EQ(c.anchored_nz(), 96);
    EXPECT_FALSE(c.image_charge);
    EXPECT_DOUBLE_EQ(c.image_charge_until_z_m, 0.05);
    EXPECT_EQ(c.energy_bins, 4);
    EXPECT_DOUBLE_EQ(c.interval_s, 2e-12);
    EXPECT_DOUBLE_EQ(c.grid_slack, 0.1);
    EXPECT_DOUBLE_EQ(c.max_bin_spread, 0.03);
    EXPECT_EQ(c.filter, physics::ChargeFilter::lowpass);
    EXPECT_EQ(c.filter_passes, 2);
    EXPECT_DOUBLE_EQ(c.filter_cutoff, 0.4);
    EXPECT_FALSE(c.filter_transverse);
    EXPECT_TRUE(c.filter_longitudinal);
  }
  {
    auto t = parse_toml_string("", "sc.toml");
    ConfigTable table(t, "sc.toml");
    const auto c = SpaceChargeConfig::parse(table);
    EXPECT_EQ(c.nx, 32);
    EXPECT_EQ(c.anchored_nz(), 64);  // twice nz by default
    EXPECT_TRUE(c.image_charge);
    EXPECT_EQ(c.filter, physics::ChargeFilter::none);
  }
  const std::pair<const char*, const char*> bad[] = {{"nx = 4\n", "nx"},
                                                     {"nz = 10000\n", "nz"},
                                                     {"nz_cathode = 4\n", "nz_cathode"},
                                                     {"energy_bins = 0\n", "energy_bins"},
                                                     {"image_charge_until_z_m = -1.0\n", "image_charge_until_z_m"},
                                                     {"interval_s = -1e-12\n", "interval_s"},
                                                     {"grid_slack = 2.0\n", "grid_slack"},
                                                     {"max_bin_spread = 0.0\n", "max_bin_spread"},
                                                     {"nx = 32.5\n", "nx"},
                                                     {"filter = \"tsc\"\n", "filter"},
                                                     {"filter_passes = 0\n", "filter_passes"},
                                                     {"filter_cutoff = 1.5\n", "filter_cutoff"},
                                                     {"filter_axes = \"x\"\n", "filter_axes"},
                                                     {"gridsize = 32\n", "gridsize"}};
  for (const auto& [text, key] : bad) {
    auto t = parse_toml_string(text, "sc.toml");
    ConfigTable table(t, "sc.toml");
    try {
      SpaceChargeConfig::parse(table);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const InputError& err) {
      EXPECT_NE(std::string(err.what()).find(key), std::string::npos) << err.what();
      EXPECT_NE(std::string(err.what()).find("sc.toml"), std::string::npos) << err.what();
    }
  }
}

}  // namespace
