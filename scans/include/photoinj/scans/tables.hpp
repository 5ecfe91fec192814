#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Whole-dataset operations: joining shard files (`photoinj merge`) and the paper's Table 1 (`photoinj describe`).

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
