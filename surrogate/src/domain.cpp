// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/surrogate/domain.hpp"

#include <algorithm>
#include <cstdio>

#include "photoinj/common/error.hpp"

namespace photoinj::surrogate {

const std::array<std::string, kDomainInputs>& domain_keys() {
  static const std::array<std::string, kDomainInputs> keys{
      "phase_deg", "solenoid", "image_centroid_x_px", "image_centroid_y_px", "image_rms_x_px", "image_rms_y_px"};
  return keys;
}

namespace {

std::array<double, kDomainInputs> inputs_of(const float* image, int h, int w, double phase_deg, double solenoid) {
  const auto c = image_centroid_px(image, h, w);
  const auto r = image_rms_widths_px(image, h, w);
  return {phase_deg, solenoid, c[0], c[1], r[0], r[1]};
}

std::string fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

}  // namespace

TrainingDomain training_domain(const Dataset& data, const std::vector<std::size_t>& points) {
  TrainingDomain d;
  std::vector<std::array<double, 4>> image_stats(data.n_lasers());
  std::vector<bool> have(data.n_lasers(), false);
  for (std::size_t i : points) {
    const auto l = static_cast<std::size_t>(data.laser_index[i]);
    if (!have[l]) {
      const auto v = inputs_of(data.image(l), data.height, data.width, 0.0, 0.0);
      image_stats[l] = {v[2], v[3], v[4], v[5]};
      have[l] = true;
    }
    const std::array<double, kDomainInputs> v{data.phase_deg[i], data.solenoid[i],  image_stats[l][0],
                                              image_stats[l][1], image_stats[l][2], image_stats[l][3]};
    for (std::size_t k = 0; k < kDomainInputs; ++k) {
      InputRange& r = d.range[k];
      r.min = r.known() ? std::min(r.min, v[k]) : v[k];
      r.max = r.known() ? std::max(r.max, v[k]) : v[k];
    }
  }
  return d;
}

std::string OutOfDomain::message() const {
  return key + " = " + fmt(value) + " is outside the training range [" + fmt(range.min) + ", " + fmt(range.max) + "]";
}

std::vector<OutOfDomain> outside_domain(const TrainingDomain& d, const float* image, int height, int width,
                                        double phase_deg, double solenoid, double slack) {
  std::vector<OutOfDomain> out;
  if (!d.known()) return out;
  const auto v = inputs_of(image, height, width, phase_deg, solenoid);
  for (std::size_t k = 0; k < kDomainInputs; ++k) {
    const InputRange& r = d.range[k];
    if (!r.known()) continue;
    // The image statistics of a grid of lasers are a few discrete values: a width of 0 (one laser) still allows
    // a tenth of a pixel, the rendering's own resolution.
    const double width_k = r.max - r.min,
                 tol = k >= 2 ? std::max(slack * width_k, 0.1) : slack * std::max(width_k, 1e-12);
    if (v[k] < r.min - tol || v[k] > r.max + tol) out.push_back({domain_keys()[k], v[k], r});
  }
  return out;
}

std::vector<std::pair<std::string, std::string>> impossible_outputs(const std::vector<std::string>& keys,
                                                                    const std::vector<double>& values,
                                                                    double particles_launched) {
  if (keys.size() != values.size())
    throw Error("impossible_outputs: " + std::to_string(values.size()) + " values for " + std::to_string(keys.size()) +
                " keys");
  std::vector<std::pair<std::string, std::string>> out;
  for (std::size_t k = 0; k < keys.size(); ++k) {
    const double v = values[k];
    const std::string& key = keys[k];
    if (!std::isfinite(v)) {
      out.emplace_back(key, "not a finite number");
    } else if (key == "n_particles") {
      if (v < 0) out.emplace_back(key, fmt(v) + " < 0 particles transmitted");
      if (particles_launched > 0 && v > particles_launched * (1 + 1e-9))
        out.emplace_back(key, fmt(v) + " transmitted of " + fmt(particles_launched) + " launched");
    } else if (key == "emit_nx_m" || key == "emit_ny_m" || key == "beta_x_m" || key == "beta_y_m" ||
               key == "energy_MeV" || key == "sigma_x_m" || key == "sigma_y_m" || key == "sigma_t_s") {
      if (v <= 0) out.emplace_back(key, fmt(v) + " <= 0 (a positive quantity)");
    } else if (key == "charge_C") {
      if (v < 0) out.emplace_back(key, fmt(v) + " < 0 (charge of the transmitted electrons, as a magnitude)");
    }
  }
  return out;
}

}  // namespace photoinj::surrogate
