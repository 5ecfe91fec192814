#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Model performance as the paper's Tables 2 and 3: per beam parameter, the mean absolute error (MAE) and the
// standard deviation of the absolute error (STD) on the training, validation and test points, in physical units
// and as % of the parameter's range (max - min over the dataset's points that pass the filter, as Table 1; or
// over another dataset's, RangeSource).

#include <array>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "photoinj/surrogate/dataset.hpp"
#include "photoinj/surrogate/model.hpp"

namespace photoinj::surrogate {

struct ParamStats {
  double mae = 0, std = 0;      ///< mean and population standard deviation of |predicted - true|
  double range = 0;             ///< max - min of the parameter over the filtered points
  double mae_pct_of_range = 0;  ///< 100 * mae / range (NaN if the range is 0)
  /// Ensembles only (NaN otherwise): the mean of the members' spread (Prediction::spread) over the split's points,
  /// and the fraction of points whose |error| is within 2 spreads (0.95 if errors were normal with that sd).
  double spread_mean = std::numeric_limits<double>::quiet_NaN();
  double within_2_spread = std::numeric_limits<double>::quiet_NaN();
  /// Calibrated ensembles only (Model::calibrated(); NaN otherwise): the mean calibrated uncertainty
  /// (Prediction::uncertainty) and the share of points with |error| <= 2 uncertainty (the calibration's target,
  /// 0.9545, on the points it was fitted on; the test split is the out-of-sample check).
  double uncertainty_mean = std::numeric_limits<double>::quiet_NaN();
  double within_2_uncertainty = std::numeric_limits<double>::quiet_NaN();
};

struct SplitStats {
  std::string name;  ///< "train", "validation", "test"
  std::vector<std::size_t> points;
  std::vector<ParamStats> params;       ///< per model output (Evaluation::output_keys)
  std::vector<Prediction> predictions;  ///< one per entry of `points`: the model's mean (and ensemble spread)
};

struct Evaluation {
  std::string screen, model_path, data_path;
  std::vector<std::string> output_keys;  ///< the model's outputs, the order of SplitStats::params
  bool same_data = true;                 ///< the dataset is the one the model was trained on (same SHA-256)
  std::size_t filtered = 0;              ///< points that pass the filter
  double particles_ref = 0;              ///< the particle count the filter's transmission is a fraction of
  std::size_t members = 1;               ///< networks in the model (ensemble)
  SpreadCalibration calibration;         ///< the model's (fitted() only for a calibrated ensemble)
  std::vector<SplitStats> splits;
  std::string note;              ///< e.g. why every point is in "test"
  std::string range_path;        ///< dataset whose filtered points give the ranges; "" = the evaluated one
  std::size_t range_points = 0;  ///< points of that dataset that pass the filter
};

/// Where the range of "% of range" is taken. By default (data null) over the evaluated dataset's filtered points.
/// A test set of new distributions (e.g. examples/scans/gun_heldout.toml) spans a narrower range than the training
/// data: its % would not be comparable with the validation %, so the range is then taken over the training dataset.
struct RangeSource {
  const Dataset* data = nullptr;
  std::string sha256;  ///< of that dataset's file: on the model's training data its training filter is used
};

/// An ensemble's uncertainty against the truth for one parameter over some points: the mean spread and the share
/// of points with |predicted - truth| <= 2 spread. The three vectors have one entry per point (not empty).
struct SpreadCoverage {
  double spread_mean = 0, within_2_spread = 0;
};
SpreadCoverage spread_coverage(const std::vector<double>& predicted, const std::vector<double>& spread,
                               const std::vector<double>& truth);

/// The share of |error| <= 2 spreads expected of a calibrated ensemble of K members: one whose truth behaves like
/// one more member (the K members and the truth independent draws of one normal distribution). Then
/// (truth - mean) / (spread sqrt(1 + 1/K)) follows Student's t with K - 1 degrees of freedom, so the share is
/// P(|t_{K-1}| <= 2 / sqrt(1 + 1/K)): 0.64 for K = 2, 0.86 for K = 5, 0.95 only as K grows without bound.
double calibrated_within_2_spread(std::size_t members);

/// Evaluates `model` on `data` (which must hold the model's screen). On the training dataset the stored splits are
/// used; on another dataset every filtered point is reported under "test" and train/validation are empty.
/// Ranges come from `range_of` (default: `data` itself).
Evaluation evaluate(const Model& model, const Dataset& data, const std::string& data_sha256,
                    const RangeSource& range_of = {});

/// The JSON of `photoinj evaluate --json` (docs/formats.md), keys in the order of the model's outputs.
nlohmann::ordered_json to_json(const Evaluation& e);
/// The text tables of `photoinj evaluate`.
std::string format_tables(const Evaluation& e);

/// Every evaluated point as CSV (`photoinj evaluate --points-out`), one row per point of each split, for residual
/// analysis (tools/analysis/error_breakdown.py): split, point index, laser, phase_deg, solenoid, transmission
/// (n_particles over the filter's particle count), then per output key K the columns K (the label), K_pred and
/// K_spread (the ensemble members' spread; empty for one network), K_uncertainty (the calibrated uncertainty;
/// empty unless the model is calibrated). Numbers with 17 significant digits.
std::string format_points_csv(const Evaluation& e, const Dataset& data);

}  // namespace photoinj::surrogate
