#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// The surrogate against the tracker on the points of a scan (new settings and new distributions the model never
// saw): the tracker runs the scan (through the same engine as `photoinj scan`), the surrogate predicts every point
// that passes the model's training filter, one point at a time (the control-room use), and the errors per
// parameter and the time per point of each are measured. `photoinj compare` parses its options, calls compare()
// and prints the report; a test or a binding calls the same function.

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "photoinj/scans/communicator.hpp"
#include "photoinj/scans/scan.hpp"
#include "photoinj/surrogate/dataset.hpp"

namespace photoinj::workflows {

/// What to compare and where the results go.
struct CompareRequest {
  std::string model;     ///< model file (photoinj train --out)
  std::string scan;      ///< scan file (TOML) of the points to compare on
  std::string data_out;  ///< keep the tracker's dataset here ("" = a temporary file, removed at the end)
  std::string out;       ///< comparison file (HDF5, per point; "" = none). Layout: docs/formats.md
  bool resume = false;   ///< continue an interrupted data_out scan
  int jobs = 0;          ///< points run at once (0: all cores)
  scans::Progress::Mode progress = scans::Progress::Mode::Auto;
};

/// Per-parameter absolute errors of the surrogate over the compared points (units of the parameter).
struct ParameterError {
  double mae = 0, max_abs = 0, range = 0, mae_pct_of_range = 0;
  double spread_mean = 0, within_2_spread = 0;  ///< ensembles: mean members' sd, share of |err| <= 2 sd
  /// Calibrated ensembles (Model::calibrated()): mean calibrated uncertainty u, share of |err| <= 2u.
  double uncertainty_mean = 0, within_2_uncertainty = 0;
};

/// The comparison's figures. "% of range" uses the parameter's range over the model's training dataset (as
/// `evaluate` and the paper's Tables 2 and 3 do), or the compared points' own range when that file is gone.
struct CompareReport {
  std::string model, scan, screen;
  std::size_t points = 0;                      ///< compared (passing the training filter)
  std::size_t points_in_scan = 0;              ///< in the whole scan
  std::size_t points_unseen_distribution = 0;  ///< from distributions the model was not trained on
  std::string range_source;                    ///< "training dataset FILE" or "compared points"
  std::vector<std::string> output_keys;        ///< the model's outputs, the order of `errors`
  std::vector<ParameterError> errors;
  std::size_t ensemble_members = 1;
  bool calibrated = false;
  std::size_t calibration_points = 0;
  std::string calibration_split;
  double calibration_coverage = 0;   ///< share within 2u on the calibration points
  double tracker_s_per_point = 0;    ///< mean single-point wall time the dataset records (one point on one core), s
  double tracker_scan_wall_s = 0;    ///< the whole scan on all cores, s
  double surrogate_s_per_point = 0;  ///< one prediction, s
};

/// Runs the comparison. On an MPI run every rank takes part in the scan; only rank 0 predicts and returns a
/// report (the others return false). Throws InputError naming the file and key when the scan does not describe what
/// the model sees (screen, image size, field of view, energy window) or when an output would overwrite an input.
bool compare(const CompareRequest& request, scans::Communicator& comm, CompareReport& report);

/// The report as the JSON object `photoinj compare --json` prints (keys: docs/formats.md).
nlohmann::json to_json(const CompareReport& report);

/// The report as the table `photoinj compare` prints.
std::string format_report(const CompareReport& report);

}  // namespace photoinj::workflows
