#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Post-hoc calibration of a deep ensemble's uncertainty.
//
// An ensemble's spread (its members' standard deviation, Prediction::spread) measures where the members disagree,
// not how far the mean is from the truth: members trained on the same points share their errors, and the spread
// under-covers (docs/results.md measured 65-83% of CC2 validation errors within two spreads where a calibrated
// ensemble of 5 would have 86%). The calibrated uncertainty of beam parameter k is u_k = c_k * spread_k, one
// factor c_k per parameter, fitted by split conformal prediction with the spread as the normalizing scale
// (Papadopoulos, Proedrou, Vovk and Gammerman 2002, "Inductive confidence machines for regression"; Lei, G'Sell,
// Rinaldo, Tibshirani and Wasserman 2018, JASA 113:1094, sec. 5.2, "locally weighted" conformal intervals):
//
//   scores r_i = |prediction_i - truth_i| / spread_i over the n calibration points,
//   q = the ceil((n + 1) * coverage)-th smallest score,   c = q / 2,
//
// so that the interval mean +- 2u holds the truth with probability >= coverage for a new point exchangeable with
// the calibration points (ibid., Theorem 2.2 with the normalized score). coverage = 0.9545 is the share of a normal
// distribution within two standard deviations, so u is scaled like a standard deviation at the 2-sigma level only:
// mean +- 2u is the 95% interval. It is not a standard deviation at other levels. The errors have heavier tails
// than a normal distribution, and mean +- 1u holds more than 68% (docs/results.md).
//
// What the guarantee is and is not:
// - It is marginal: an average over draws of the calibration set. For one fitted c the coverage of new points
//   is itself random, Beta(rank, n + 1 - rank): 96.1% +- 1.7% at n = 126, and below 90% with probability 0.11 at
//   n = 21.
// - It holds for each beam parameter on its own, not jointly for all eight.
// - It needs the new point to be exchangeable with the calibration points. The points train fits on are the
//   validation split, which also chose each member's best epoch (early stopping), and which comes from the
//   training distributions. Its errors are smaller than those at a new laser distribution, so the held-out
//   distributions (the test split) are the check that counts, and `photoinj calibrate --data` on a scan of new
//   distributions is the better fit.
// - The truth here is the label: the tracker's value with its own macroparticle noise, not the noiseless beam
//   parameter.

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "photoinj/surrogate/dataset.hpp"

namespace photoinj::surrogate {

/// The share of a normal distribution within two standard deviations, erf(2 / sqrt 2): the coverage photoinj
/// calibrates mean +- 2u to.
inline constexpr double kTwoSigmaCoverage = 0.9544997361036416;

/// Per-parameter factors from the ensemble spread to a calibrated uncertainty (see the file comment).
struct SpreadCalibration {
  std::vector<double> scale;            ///< c_k (dimensionless) per model output: u_k = c_k * spread_k
  double coverage = kTwoSigmaCoverage;  ///< target share of |error| <= 2u on the calibration points
  std::string split;                    ///< the points it was fitted on: "validation", or a dataset's path
  std::string data_sha256;              ///< SHA-256 of the dataset file those points are from ("" if not known)
  std::size_t points = 0;               ///< how many; 0 = not calibrated
  bool fitted() const { return points > 0; }
  bool operator==(const SpreadCalibration&) const = default;
};

/// The smallest number of calibration points for which the conformal quantile at `coverage` is finite:
/// ceil((n + 1) * coverage) <= n, i.e. n >= coverage / (1 - coverage) (21 at kTwoSigmaCoverage).
std::size_t min_calibration_points(double coverage = kTwoSigmaCoverage);

/// c = q / 2 for one parameter (see the file comment): `abs_error` and `spread` have one entry per calibration
/// point (same units). A point of zero spread scores 0 if its error is 0, else +infinity. Throws InputError when the
/// vectors differ in length, a value is negative or not finite, there are fewer than min_calibration_points(coverage)
/// points, or the quantile is a point of zero spread (then no finite factor covers it), naming `what`.
double conformal_spread_scale(const std::vector<double>& abs_error, const std::vector<double>& spread, double coverage,
                              const std::string& what);

}  // namespace photoinj::surrogate
