#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Whole-dataset operations: joining shard files (`photoinj merge`), joining scans of one physics (`photoinj
// combine`) and the paper's Table 1 (`photoinj describe`).

#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "photoinj/scans/dataset.hpp"

namespace photoinj::scans {

/// Joins the shard files (or any partial datasets) of one scan: every input must come from the same resolved
/// config and carry the same images; each point is taken from the input that ran it (two inputs with different
/// results for a point are an error). An input with a journal beside it is unfinished and refused.
/// `not_run` receives the number of points no input had run.
Dataset merge_datasets(const std::vector<std::string>& paths, std::size_t* not_run = nullptr);

/// What combine_datasets took from one input.
struct CombineSource {
  std::string path;
  std::size_t points = 0;      ///< points in the input's layout
  std::size_t taken = 0;       ///< run points (done or failed) copied into the combined dataset
  std::size_t duplicates = 0;  ///< run points at a setting an earlier input already holds (left out)
  std::size_t not_run = 0;     ///< status-0 points (left out)
  bool unfinished = false;     ///< a journal was beside it: its latest snapshot was read
};

/// Joins datasets of *different* scans of one physics into one set of points, e.g. two grids of the same
/// distributions made with different seeds, to grow a training set. Every input must agree on everything that
/// decides a point's result other than its setting and its random stream: beamline, screens, lasers (and their
/// rendered images, bit for bit), particles, charge, space charge, transmission filter, energy window and image
/// settings; the seed, the grid and the description may differ (each point keeps its own seed in /points/seed).
/// Only points an input has run are taken, in input order; a setting (laser, phase to 1e-6 deg, solenoid to 1e-9)
/// already held by an earlier input is left out, so that no setting appears twice with two noise draws (which would
/// let a random validation split see its own twin in training). The result's `config` is the shared physics (not
/// a scan file: it has no seed and no grid, so `scan --resume` refuses it), `grid` is the union of the inputs' axes
/// and `combined_from` records every input with its own config. An input with a journal beside it (a scan still
/// running or interrupted) is refused unless `allow_unfinished`, which reads its latest snapshot.
Dataset combine_datasets(const std::vector<std::string>& paths, bool allow_unfinished,
                         std::vector<CombineSource>* report = nullptr);

/// Max and min of one parameter over the points passing the filter (NaN when none passes).
struct ParameterRange {
  double max = 0.0, min = 0.0;
};
struct ScreenTable {
  std::string screen;
  std::size_t passed = 0;  ///< points passing the filter at this screen
  std::map<std::string, ParameterRange> ranges;
};
/// The paper's Table 1 ("Max and Min Values for Predicted Parameters") for a dataset.
struct Table1 {
  std::string file;
  std::size_t points = 0, done = 0, failed = 0, not_run = 0;
  std::int64_t particles = 0;
  double min_transmission = 0.2;
  std::vector<std::string> keys;
  std::vector<ScreenTable> screens;
};

/// Table 1 over `keys` (default: physics::surrogate_keys(), the table's eight parameters).
Table1 table1(const Dataset& ds, const std::string& file, std::vector<std::string> keys = {});
/// Plain-text table: one row per parameter, a max and a min column per screen, then the passed count.
std::string format_table1(const Table1& t);
/// {"file", "points", "done", "failed", "not_run", "particles", "min_transmission",
///  "screens": {"<screen>": {"passed": n, "<key>": {"max": .., "min": ..}, ...}}}
nlohmann::json table1_json(const Table1& t);

}  // namespace photoinj::scans
