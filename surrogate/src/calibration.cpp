// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/surrogate/calibration.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "photoinj/common/error.hpp"
#include "photoinj/surrogate/model.hpp"

namespace photoinj::surrogate {

std::size_t min_calibration_points(double coverage) {
  if (!(coverage > 0.0 && coverage < 1.0))
    throw InputError("calibration coverage " + std::to_string(coverage) + " is not in (0, 1)");
  // The least n with ceil((n + 1) coverage) <= n, i.e. n >= coverage / (1 - coverage): from the closed form, then
  // stepped to the rounding conformal_spread_scale applies (at most a step or two either way).
  auto fits = [&](std::size_t n) { return static_cast<std::size_t>(std::ceil(double(n + 1) * coverage)) <= n; };
  std::size_t n = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(coverage / (1.0 - coverage))));
  while (n > 1 && fits(n - 1)) --n;
  while (!fits(n)) ++n;
  return n;
}

double conformal_spread_scale(const std::vector<double>& abs_error, const std::vector<double>& spread, double coverage,
                              const std::string& what) {
  const std::size_t need = min_calibration_points(coverage);
  if (abs_error.size() != spread.size())
    throw InputError(what + ": " + std::to_string(abs_error.size()) + " errors but " + std::to_string(spread.size()) +
                     " spreads");
  const std::size_t n = abs_error.size();
  if (n < need)
    throw InputError(what + ": " + std::to_string(n) + " calibration points; a conformal interval at coverage " +
                     std::to_string(coverage) + " needs at least " + std::to_string(need));
  std::vector<double> score(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double e = abs_error[i], s = spread[i];
    if (!(std::isfinite(e) && e >= 0.0 && std::isfinite(s) && s >= 0.0))
      throw InputError(what + ": calibration point " + std::to_string(i) + " has |error| " + std::to_string(e) +
                       " and spread " + std::to_string(s) + " (both must be finite and >= 0)");
    score[i] = s > 0.0 ? e / s : (e == 0.0 ? 0.0 : std::numeric_limits<double>::infinity());
  }
  // The ceil((n + 1) coverage)-th smallest score (1-based), the finite-sample conformal quantile.
  const std::size_t rank = static_cast<std::size_t>(std::ceil(double(n + 1) * coverage));
  std::nth_element(score.begin(), score.begin() + static_cast<std::ptrdiff_t>(rank - 1), score.end());
  // Rounded up by a few ulp: |e| <= 2 (q / 2) s must hold in floating point for the quantile point itself, where
  // (e / s) * s can come out 1 ulp below e.
  const double q = score[rank - 1] * (1.0 + 8.0 * std::numeric_limits<double>::epsilon());
  if (!std::isfinite(q))
    throw InputError(what +
                     ": the conformal quantile falls on a point whose members agree exactly (spread 0) "
                     "but whose error is not 0; no factor of the spread covers it");
  return q / 2.0;
}

SpreadCalibration fit_spread_calibration(const Model& model, const Dataset& data,
                                         const std::vector<std::size_t>& points, const std::string& split,
                                         double coverage) {
  if (model.n_members() < 2)
    throw InputError(data.path + ": a single network has no spread to calibrate (train an ensemble: ensemble = K)");
  model.check_image_size(data);
  model.check_outputs(data);
  std::vector<const float*> images;
  std::vector<double> phase, solenoid;
  for (std::size_t i : points) {
    if (i >= data.n_points())
      throw InputError(data.path + ": calibration point " + std::to_string(i) + " is beyond its " +
                       std::to_string(data.n_points()) + " points");
    images.push_back(data.image(static_cast<std::size_t>(data.laser_index[i])));
    phase.push_back(data.phase_deg[i]);
    solenoid.push_back(data.solenoid[i]);
  }
  const std::vector<Prediction> pred =
      points.empty() ? std::vector<Prediction>{} : model.predict_with_spread(images, phase, solenoid);
  SpreadCalibration c;
  c.coverage = coverage;
  c.split = split;
  c.scale.assign(model.n_outputs(), 0.0);
  for (std::size_t k = 0; k < model.n_outputs(); ++k) {
    std::vector<double> err(points.size()), spread(points.size());
    for (std::size_t j = 0; j < points.size(); ++j) {
      err[j] = std::abs(pred[j].mean[k] - data.outputs[points[j]][k]);
      spread[j] = pred[j].spread[k];
    }
    c.scale[k] = conformal_spread_scale(err, spread, coverage,
                                        data.path + " (" + split + " split, " + model.output_keys()[k] + ")");
  }
  c.points = points.size();
  return c;
}

}  // namespace photoinj::surrogate
