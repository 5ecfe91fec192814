// SPDX-License-Identifier: GPL-3.0-or-later
// Benchmark of the tracker (not a test): the nominal FAST case, 5000 particles, no space charge, 2 threads, wall time
// of simulate() to gun_exit and to cc2_exit (auto-phasing included, and separately the tracking alone), the median of
// several runs, and the cost per particle-step. Figures go to docs/perf/tracker.md.
//
//   bench_track [--particles N] [--threads T] [--runs R] [--table NAME] [--group G]
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/physics/simulation_detail.hpp"

using namespace photoinj;
using namespace photoinj::physics;

namespace {
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}
}  // namespace

int main(int argc, char** argv) {
  std::size_t particles = 5000;
  int threads = 2, runs = 5, group = 0;
  std::string table;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--particles") particles = std::strtoul(argv[i + 1], nullptr, 10);
    else if (a == "--threads") threads = std::atoi(argv[i + 1]);
    else if (a == "--runs") runs = std::atoi(argv[i + 1]);
    else if (a == "--table") table = argv[i + 1];
    else if (a == "--group") group = std::atoi(argv[i + 1]);
    else {
      std::fprintf(stderr, "unknown option %s\n", argv[i]);
      return 2;
    }
  }
  omp_set_num_threads(threads);
  fieldmaps::Beamline b = fieldmaps::make_fast_beamline();
  if (!table.empty() || group > 0) {
    toml::table t;
    if (!table.empty()) t.insert("erk_table", table);
    if (group > 0) t.insert("group_size", group);
    b.physics_tables.insert_or_assign("tracking", t);
  }
  const TrackingConfig cfg = TrackingConfig::from_beamline(b);
  std::printf("bench_track: FAST nominal, %zu particles, no space charge, %d threads, %d runs; %s, rtol %g, group %d\n",
              particles, threads, runs, cfg.erk_table_name().c_str(), cfg.rtol, cfg.group_size);
  for (const std::string screen : {"gun_exit", "cc2_exit"}) {
    std::vector<double> total, tracking, per_step;
    SolverStats last;
    for (int r = 0; r < runs; ++r) {
      TrackSettings s;
      s.space_charge = false;
      s.particles = particles;
      s.screens = {screen};
      const auto t0 = std::chrono::steady_clock::now();
      DetailedTrackResult d = simulate_detailed(b, s);
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      total.push_back(wall);
      tracking.push_back(d.track.stats.wall_s);
      // Particle-steps: a step of a group advances each of its members; groups are full but the last.
      const double n = static_cast<double>(d.track.stats.particles);
      const double groups = std::ceil(n / cfg.group_size);
      const double particle_steps = static_cast<double>(d.track.stats.steps) * n / groups;
      per_step.push_back(1e9 * d.track.stats.wall_s * threads / particle_steps);
      last = d.track.stats;
      if (r == 0)
        std::printf("  %s: %.0f transmitted, energy %.4f MeV, emit_nx %.4e m\n", screen.c_str(),
                    d.result.screens[0].n_particles, d.result.screens[0].energy_MeV, d.result.screens[0].emit_nx_m);
    }
    std::printf("  to %-8s: simulate() median %.3f s (min %.3f, max %.3f); tracking alone median %.3f s; "
                "%.0f ns CPU per particle-step (wall x threads); %.1f steps per group, %.2f RHS per step\n",
                screen.c_str(), median(total), *std::min_element(total.begin(), total.end()),
                *std::max_element(total.begin(), total.end()), median(tracking), median(per_step),
                static_cast<double>(last.steps) / std::ceil(static_cast<double>(last.particles) / cfg.group_size),
                static_cast<double>(last.rhs_evals) / static_cast<double>(last.steps));
  }
  return 0;
}
