// SPDX-License-Identifier: GPL-3.0-or-later
// Cost of one space-charge solve: 32^3 grid, a FAST-like bunch at the gun exit (uniform disc r = 0.6 mm,
// Gaussian sigma_z = 0.9 mm, 4.3 MeV, 1 nC), 5000 and 10000 particles, 1 and 2 OpenMP threads. Counters give the
// time per solve of each phase (ms): deposit, Green's function (computing its FFT when the spacing changes), FFT
// convolution, field (centred differences + interpolation + lab transform). Figures are recorded in
// docs/perf/spacecharge.md.
//
//   bench_spacecharge --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>
#include <omp.h>

#include <cmath>
#include <random>
#include <vector>

#include "photoinj/physics/spacecharge.hpp"

namespace {

using photoinj::physics::SpaceChargeConfig;
using photoinj::physics::SpaceChargeSolver;

struct Bunch {
  std::vector<double> x, y, z, ux, uy, uz, q, E[6];
  std::vector<unsigned char> active;
  photoinj::physics::SpaceChargeInput in;
  photoinj::physics::SpaceChargeOutput out;

  Bunch(std::size_t n, double z_centre) {
    std::mt19937_64 rng(42);
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    std::normal_distribution<double> gauss(0.0, 1.0);
    const double r0 = 0.6e-3, sz = 0.9e-3, u0 = 9.35;  // 4.3 MeV
    for (std::size_t p = 0; p < n; ++p) {
      const double r = r0 * std::sqrt(uni(rng)), th = 2 * M_PI * uni(rng);
      x.push_back(r * std::cos(th));
      y.push_back(r * std::sin(th));
      z.push_back(z_centre + sz * gauss(rng));
      ux.push_back(1e-3 * gauss(rng));
      uy.push_back(1e-3 * gauss(rng));
      uz.push_back(u0 * (1 + 1e-3 * gauss(rng)));
      q.push_back(-1e-9 / static_cast<double>(n));
      active.push_back(1);
    }
    for (auto& e : E) e.assign(n, 0.0);
    in = {x.data(), y.data(), z.data(), ux.data(), uy.data(), uz.data(), q.data(), active.data(), n};
    out = {E[0].data(), E[1].data(), E[2].data(), E[3].data(), E[4].data(), E[5].data()};
  }
};

void report(benchmark::State& state, const SpaceChargeSolver& s) {
  const auto& st = s.stats();
  const double n = static_cast<double>(st.solves);
  state.counters["deposit_ms"] = 1e3 * st.deposit_s / n;
  state.counters["green_ms"] = 1e3 * st.green_s / n;
  state.counters["fft_ms"] = 1e3 * st.fft_s / n;
  state.counters["field_ms"] = 1e3 * st.interpolate_s / n;
}

/// Steady state: the spacing is kept (Green's function FFT from the cache), no image. Args: particles, threads.
void BM_Solve(benchmark::State& state) {
  omp_set_num_threads(static_cast<int>(state.range(1)));
  Bunch b(static_cast<std::size_t>(state.range(0)), 0.5);
  SpaceChargeConfig cfg;
  cfg.image_charge = false;
  SpaceChargeSolver timed(cfg);
  timed.solve(b.in, b.out);  // warm-up: plans, Green's function
  const auto warm = timed.stats();
  for (auto _ : state) {
    timed.solve(b.in, b.out);
    benchmark::DoNotOptimize(b.E[0].data());
  }
  // Per-solve phase times without the warm-up solve.
  auto st = timed.stats();
  const double n = static_cast<double>(st.solves - warm.solves);
  state.counters["deposit_ms"] = 1e3 * (st.deposit_s - warm.deposit_s) / n;
  state.counters["fft_ms"] = 1e3 * (st.fft_s - warm.fft_s) / n;
  state.counters["field_ms"] = 1e3 * (st.interpolate_s - warm.interpolate_s) / n;
}

/// Worst case: the spacing changes every solve (grid_slack = 0 and a bunch that grows), so the Green's function and
/// its FFT are recomputed each time.
void BM_SolveNewGreen(benchmark::State& state) {
  omp_set_num_threads(static_cast<int>(state.range(1)));
  Bunch b(static_cast<std::size_t>(state.range(0)), 0.5);
  SpaceChargeConfig cfg;
  cfg.image_charge = false;
  cfg.grid_slack = 0.0;
  SpaceChargeSolver s(cfg);
  for (auto _ : state) {
    for (auto& x : b.x) x *= 1.0001;
    s.solve(b.in, b.out);
    benchmark::DoNotOptimize(b.E[0].data());
  }
  report(state, s);
}

/// Near the cathode: the image charge (shifted Green's function computed every solve, a second inverse FFT).
void BM_SolveImage(benchmark::State& state) {
  omp_set_num_threads(static_cast<int>(state.range(1)));
  Bunch b(static_cast<std::size_t>(state.range(0)), 0.01);
  SpaceChargeConfig cfg;
  cfg.image_charge = true;
  SpaceChargeSolver s(cfg);
  for (auto _ : state) {
    s.solve(b.in, b.out);
    benchmark::DoNotOptimize(b.E[0].data());
  }
  report(state, s);
}

}  // namespace

BENCHMARK(BM_Solve)
    ->Args({5000, 1})
    ->Args({5000, 2})
    ->Args({10000, 1})
    ->Args({10000, 2})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SolveNewGreen)->Args({5000, 1})->Args({5000, 2})->Args({10000, 2})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SolveImage)->Args({5000, 1})->Args({5000, 2})->Args({10000, 2})->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
