#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Guardrails of a surrogate: the domain of its training inputs, and predictions that cannot be a beam.
//
// A network answers anywhere, and far from its training data it answers wrongly without a sign of it (more
// particles transmitted than launched, a negative beta). The model therefore records the ranges of what it was
// trained on (the settings and the statistics of the training points' images) and `predict` says when a query lies
// outside them; and a prediction that no beam can have is flagged, never passed on as if it were one.

#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "photoinj/surrogate/dataset.hpp"

namespace photoinj::surrogate {

/// [min, max] of one input over the training points; NaN bounds when unknown (a model saved before ranges were
/// recorded).
struct InputRange {
  double min = std::numeric_limits<double>::quiet_NaN();
  double max = std::numeric_limits<double>::quiet_NaN();
  bool known() const { return std::isfinite(min) && std::isfinite(max); }
};

/// The inputs the domain covers, in this order: the two settings, then the image's centroid and rms widths (px,
/// from the image centre; image_centroid_px, image_rms_widths_px).
inline constexpr std::size_t kDomainInputs = 6;
const std::array<std::string, kDomainInputs>& domain_keys();  ///< "phase_deg", "solenoid", "image_centroid_x_px", ...

struct TrainingDomain {
  std::array<InputRange, kDomainInputs> range{};
  bool known() const { return range[0].known(); }
};

/// The domain of the given points of a dataset (the training split).
TrainingDomain training_domain(const Dataset& data, const std::vector<std::size_t>& points);

/// One input outside the training domain.
struct OutOfDomain {
  std::string key;              ///< domain_keys() name
  double value = 0.0;           ///< the query's value, in the key's unit
  InputRange range;             ///< the training range
  std::string message() const;  ///< "phase_deg = -60 is outside the training range [-40, 70]"
};

/// The query's inputs outside the domain (by more than `slack` of each range's width, 1e-9 by default: a grid
/// point of the training scan is inside). Empty when the domain is unknown.
std::vector<OutOfDomain> outside_domain(const TrainingDomain& d, const float* image, int height, int width,
                                        double phase_deg, double solenoid, double slack = 1e-9);

/// The outputs of a prediction (`values` of the beam parameters `keys`, in order) that no beam can have, by name
/// with the reason: a non-finite value, n_particles < 0 or above the particles launched (`particles_launched`,
/// skipped when <= 0), an emittance, beta, rms size, duration or energy <= 0, a charge < 0.
std::vector<std::pair<std::string, std::string>> impossible_outputs(const std::vector<std::string>& keys,
                                                                    const std::vector<double>& values,
                                                                    double particles_launched);

}  // namespace photoinj::surrogate
