#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Subcommand registry: each tools/cmd_<name>.cpp registers a function that adds its CLI11 subcommand, so that main
// stays thin and each command lives in its own file.

#include <utility>
#include <vector>

#include <CLI/CLI.hpp>

namespace photoinj::cli {

using Setup = void (*)(CLI::App& root);

/// Registered setups, sorted by `order` (the order of `photoinj --help`).
std::vector<std::pair<int, Setup>>& registry();

struct Registration {
  Registration(int order, Setup setup) { registry().emplace_back(order, setup); }
};

/// Global options set by main before any subcommand runs.
struct GlobalOptions {
  bool verbose = false;  ///< --verbose: solver statistics, timings
  int threads = 0;       ///< --threads: OpenMP threads (0: OMP_NUM_THREADS or all cores)
};
GlobalOptions& global();

}  // namespace photoinj::cli
