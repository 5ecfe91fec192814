// SPDX-License-Identifier: GPL-3.0-or-later
// Benchmark of the tracker (not a test): the nominal FAST case, 5000 particles, 2 threads, wall time of simulate() to
// gun_exit and to cc2_exit (auto-phasing included, and separately the tracking alone), the median of several runs,
// and the cost per particle-step. Without space charge by default (docs/perf/tracker.md); --space-charge on with 1 nC
// for the whole-track targets (docs/perf/spacecharge.md).
//
//   bench_track [--particles N] [--threads T] [--runs R] [--table NAME] [--group G] [--space-charge on|off]
//               [--laser SPEC] [--charge C]
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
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
  std::string table, laser = TrackSettings{}.laser;
  bool space_charge = false;
  double charge_C = 1e-9;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--particles")
      particles = std::strtoul(argv[i + 1], nullptr, 10);
    else if (a == "--threads")
      threads = std::atoi(argv[i + 1]);
    else if (a == "--runs")
      runs = std::atoi(argv[i + 1]);
    else if (a == "--table")
      table = argv[i + 1];
    else if (a == "--group")
      group = std::atoi(argv[i + 1]);
    else if (a == "--space-charge")
      space_charge = std::strcmp(argv[i + 1], "on") == 0;
    else if (a == "--laser")
      laser = argv[i + 1];
    else if (a == "--charge")
      charge_C = std::atof(argv[i + 1]);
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
  std::printf(
      "bench_track: FAST nominal, %zu particles, laser %s, space charge %s (%g C), %d threads, %d runs; %s, "
      "rtol %g, group %d\n",
      particles, laser.c_str(), space_charge ? "on" : "off", charge_C, threads, runs, cfg.erk_table_name().c_str(),
      cfg.rtol, cfg.group_size);
  for (const std::string screen : {"gun_exit", "cc2_exit"}) {
    std::vector<double> total, tracking, per_step, cpu, cpu_step;
    SolverStats last;
    for (int r = 0; r < runs; ++r) {
      TrackSettings s;
      s.space_charge = space_charge;
      s.charge_C = charge_C;
      s.laser = laser;
      s.particles = particles;
      s.screens = {screen};
      const auto t0 = std::chrono::steady_clock::now();
      const std::clock_t c0 = std::clock();
      DetailedTrackResult d = simulate_detailed(b, s);
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      cpu.push_back(static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);  // all threads of the process
      total.push_back(wall);
      tracking.push_back(d.track.stats.wall_s);
      const double particle_steps = static_cast<double>(d.track.stats.particle_steps);
      per_step.push_back(1e9 * d.track.stats.wall_s * threads / particle_steps);
      cpu_step.push_back(1e9 * cpu.back() / particle_steps);
      last = d.track.stats;
      if (r == 0)
        std::printf(
            "  %s: %.0f transmitted, energy %.4f MeV, emit_nx %.4e m, emit_ny %.4e m, %lld space-charge solves\n",
            screen.c_str(), d.result.screens[0].n_particles, d.result.screens[0].energy_MeV,
            d.result.screens[0].emit_nx_m, d.result.screens[0].emit_ny_m,
            static_cast<long long>(d.track.stats.sc_solves));
    }
    std::printf(
        "  to %-8s: simulate() CPU time (all threads) median %.3f s, %.0f ns CPU per particle-step "
        "(auto-phasing included), %lld particle-steps\n",
        screen.c_str(), median(cpu), median(cpu_step), static_cast<long long>(last.particle_steps));
    std::printf(
        "  to %-8s: simulate() median %.3f s (min %.3f, max %.3f); tracking alone median %.3f s; "
        "%.0f ns CPU per particle-step (wall x threads); %.1f steps per group, %.2f RHS per step\n",
        screen.c_str(), median(total), *std::min_element(total.begin(), total.end()),
        *std::max_element(total.begin(), total.end()), median(tracking), median(per_step),
        static_cast<double>(last.steps) / static_cast<double>(std::max<std::int64_t>(1, last.groups)),
        static_cast<double>(last.rhs_evals) / static_cast<double>(last.steps));
  }
  return 0;
}
