// SPDX-License-Identifier: GPL-3.0-or-later
// Cost of one field evaluation: Beamline::field of the built-in FAST beamline at one point, one thread.
// Points are drawn once (seeded) uniformly over regions of the beamline at r <= 5 mm and over one RF period, and
// evaluated in sequence, as a tracker stepping many particles does; the figure is ns per point. Regions: the whole
// beamline 0..8 m (most points see no element), the gun (gun + solenoid overlap, the most expensive region), CC1,
// and the drift after CC2 (no element). Figures are recorded in docs/perf/fieldmaps.md.
//
//   bench_field --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "photoinj/fieldmaps/beamline.hpp"

namespace {

using photoinj::fieldmaps::Beamline;

struct Points {
  std::vector<double> x, y, z, t;
  Points(double z0, double z1, std::size_t n = 4096) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (std::size_t i = 0; i < n; ++i) {
      const double r = 5e-3 * std::sqrt(u(rng)), a = 2 * M_PI * u(rng);
      x.push_back(r * std::cos(a));
      y.push_back(r * std::sin(a));
      z.push_back(z0 + (z1 - z0) * u(rng));
      t.push_back(u(rng) / 1.3e9);
    }
  }
};

void run(benchmark::State& state, double z0, double z1) {
  const Beamline b = photoinj::fieldmaps::make_fast_beamline();
  const Points p(z0, z1);
  const std::size_t n = p.x.size();
  for (auto _ : state) {
    for (std::size_t i = 0; i < n; ++i) {
      auto f = b.field(p.x[i], p.y[i], p.z[i], p.t[i]);
      benchmark::DoNotOptimize(f);
    }
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * n));
  // Seconds per point, printed with an SI prefix ("25n" = 25 ns).
  state.counters["time_per_point"] = benchmark::Counter(static_cast<double>(state.iterations() * n),
                                                        benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_FastField_Whole(benchmark::State& s) { run(s, 0.0, 8.0); }
void BM_FastField_Gun(benchmark::State& s) { run(s, 0.0, 0.265); }
void BM_FastField_CC1(benchmark::State& s) { run(s, 2.08, 3.52); }
void BM_FastField_Drift(benchmark::State& s) { run(s, 6.3, 8.0); }

BENCHMARK(BM_FastField_Whole);
BENCHMARK(BM_FastField_Gun);
BENCHMARK(BM_FastField_CC1);
BENCHMARK(BM_FastField_Drift);

}  // namespace

BENCHMARK_MAIN();
