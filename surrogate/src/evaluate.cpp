// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/surrogate/evaluate.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "photoinj/common/error.hpp"

namespace photoinj::surrogate {

SpreadCoverage spread_coverage(const std::vector<double>& predicted, const std::vector<double>& spread,
                               const std::vector<double>& truth) {
  double sum = 0, within = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    sum += spread[i];
    within += std::abs(predicted[i] - truth[i]) <= 2.0 * spread[i];
  }
  const double n = double(truth.size());
  return {sum / n, within / n};
}

double calibrated_within_2_spread(std::size_t members) {
  if (members < 2) return std::numeric_limits<double>::quiet_NaN();
  const double nu = double(members - 1);
  const double a = 2.0 / std::sqrt(1.0 + 1.0 / double(members));
  // Student's t density, integrated over [0, a] by Simpson's rule (2000 intervals: error ~1e-12 for nu >= 1).
  const double c = std::exp(std::lgamma((nu + 1) / 2) - std::lgamma(nu / 2)) / std::sqrt(nu * M_PI);
  auto density = [&](double x) { return c * std::pow(1 + x * x / nu, -(nu + 1) / 2); };
  const int n = 2000;
  const double h = a / n;
  double sum = density(0) + density(a);
  for (int i = 1; i < n; ++i) sum += (i % 2 ? 4 : 2) * density(i * h);
  return 2 * sum * h / 3;
}

namespace {
// On the training data, exactly the training filter (its particle count); elsewhere the dataset's own count.
FilterResult model_filter(const Model& model, const Dataset& data, const std::string& sha256) {
  FilterResult f =
      filter_points(data, model.record.transmission_min,
                    model.trained_on(sha256) ? static_cast<std::int64_t>(std::llround(model.record.particles_ref)) : 0);
  if (f.kept.empty())
    throw InputError(data.path + ": no point of screen '" + data.screen + "' passes the filter: " + f.summary());
  return f;
}
}  // namespace

Evaluation evaluate(const Model& model, const Dataset& data, const std::string& data_sha256,
                    const RangeSource& range_of) {
  Evaluation e;
  e.screen = data.screen;
  e.data_path = data.path;
  e.output_keys = model.output_keys();
  model.check_image_size(data);
  model.check_outputs(data);
  if (range_of.data && range_of.data->screen != data.screen)
    throw InputError(range_of.data->path + ": holds screen '" + range_of.data->screen + "', the evaluated " +
                     data.path + " holds '" + data.screen + "': ranges must be of the same parameters");
  e.members = model.n_members();
  if (model.calibrated()) e.calibration = model.calibration;
  e.same_data = model.trained_on(data_sha256);
  const FilterResult filtered = model_filter(model, data, data_sha256);
  e.filtered = filtered.kept.size();
  e.particles_ref = filtered.particles_ref;

  auto as_points = [&](const std::vector<std::int64_t>& v, const char* name) {
    std::vector<std::size_t> out;
    for (std::int64_t i : v) {
      if (i < 0 || static_cast<std::size_t>(i) >= data.n_points())
        throw InputError(data.path + ": the model's " + std::string(name) + " split names point " + std::to_string(i) +
                         ", beyond the dataset's " + std::to_string(data.n_points()));
      out.push_back(static_cast<std::size_t>(i));
    }
    return out;
  };
  if (e.same_data) {
    e.splits.push_back({"train", as_points(model.record.train, "train"), {}, {}});
    e.splits.push_back({"validation", as_points(model.record.validation, "validation"), {}, {}});
    if (!model.record.test.empty()) e.splits.push_back({"test", as_points(model.record.test, "test"), {}, {}});
  } else {
    e.note = data.path + " is not the dataset the model was trained on (" + model.record.data_file +
             "): every point that passes the filter is reported as test";
    e.splits.push_back({"train", {}, {}, {}});
    e.splits.push_back({"validation", {}, {}, {}});
    e.splits.push_back({"test", filtered.kept, {}, {}});
  }

  const Dataset& range_data = range_of.data ? *range_of.data : data;
  const FilterResult range_filtered = range_of.data ? model_filter(model, range_data, range_of.sha256) : filtered;
  e.range_path = range_of.data ? range_data.path : "";
  e.range_points = range_filtered.kept.size();
  if (range_of.data) model.check_outputs(*range_of.data);
  const std::size_t K = model.n_outputs();
  std::vector<double> lo(K, std::numeric_limits<double>::infinity()), hi(K, -std::numeric_limits<double>::infinity());
  for (std::size_t i : range_filtered.kept)
    for (std::size_t k = 0; k < K; ++k) {
      lo[k] = std::min(lo[k], range_data.outputs[i][k]);
      hi[k] = std::max(hi[k], range_data.outputs[i][k]);
    }

  for (SplitStats& s : e.splits) {
    std::vector<const float*> images;
    std::vector<double> ph, so;
    for (std::size_t i : s.points) {
      images.push_back(data.image(static_cast<std::size_t>(data.laser_index[i])));
      ph.push_back(data.phase_deg[i]);
      so.push_back(data.solenoid[i]);
    }
    s.predictions = s.points.empty() ? std::vector<Prediction>{} : model.predict_with_spread(images, ph, so);
    const std::vector<Prediction>& pred = s.predictions;
    s.params.assign(K, ParamStats{});
    for (std::size_t k = 0; k < K; ++k) {
      ParamStats& p = s.params[k];
      p.range = hi[k] - lo[k];
      const double n = double(s.points.size());
      if (s.points.empty()) {
        p.mae = p.std = p.mae_pct_of_range = std::numeric_limits<double>::quiet_NaN();
        continue;
      }
      double sum = 0;
      for (std::size_t j = 0; j < s.points.size(); ++j) sum += std::abs(pred[j].mean[k] - data.outputs[s.points[j]][k]);
      p.mae = sum / n;
      double var = 0;
      for (std::size_t j = 0; j < s.points.size(); ++j) {
        const double d = std::abs(pred[j].mean[k] - data.outputs[s.points[j]][k]) - p.mae;
        var += d * d;
      }
      p.std = std::sqrt(var / n);
      if (e.members > 1) {
        std::vector<double> mean, spread, truth;
        for (std::size_t j = 0; j < s.points.size(); ++j) {
          mean.push_back(pred[j].mean[k]);
          spread.push_back(pred[j].spread[k]);
          truth.push_back(data.outputs[s.points[j]][k]);
        }
        const SpreadCoverage c = spread_coverage(mean, spread, truth);
        p.spread_mean = c.spread_mean;
        p.within_2_spread = c.within_2_spread;
        if (model.calibrated()) {
          std::vector<double> u;
          for (std::size_t j = 0; j < s.points.size(); ++j) u.push_back(pred[j].uncertainty[k]);
          const SpreadCoverage cu = spread_coverage(mean, u, truth);
          p.uncertainty_mean = cu.spread_mean;
          p.within_2_uncertainty = cu.within_2_spread;
        }
      }
      p.mae_pct_of_range = p.range > 0 ? 100.0 * p.mae / p.range : std::numeric_limits<double>::quiet_NaN();
    }
  }
  return e;
}

nlohmann::ordered_json to_json(const Evaluation& e) {
  using J = nlohmann::ordered_json;
  auto num = [](double v) { return std::isfinite(v) ? J(v) : J(nullptr); };
  nlohmann::ordered_json splits = nlohmann::ordered_json::object();
  for (const SplitStats& s : e.splits) {
    nlohmann::ordered_json j;
    j["count"] = s.points.size();
    if (!s.points.empty())
      for (std::size_t k = 0; k < e.output_keys.size(); ++k) {
        const ParamStats& p = s.params[k];
        j[e.output_keys[k]] = {{"mae", num(p.mae)},
                               {"std", num(p.std)},
                               {"range", num(p.range)},
                               {"mae_pct_of_range", num(p.mae_pct_of_range)}};
        if (e.members > 1) {
          j[e.output_keys[k]]["spread_mean"] = num(p.spread_mean);
          j[e.output_keys[k]]["within_2_spread"] = num(p.within_2_spread);
        }
        if (e.calibration.fitted()) {
          j[e.output_keys[k]]["uncertainty_mean"] = num(p.uncertainty_mean);
          j[e.output_keys[k]]["within_2_uncertainty"] = num(p.within_2_uncertainty);
        }
      }
    splits[s.name] = j;
  }
  nlohmann::ordered_json out{{"screen", e.screen}, {"splits", splits}};
  if (!e.note.empty()) out["note"] = e.note;
  if (!e.range_path.empty()) out["range_of"] = {{"data", e.range_path}, {"points", e.range_points}};
  if (e.members > 1) {
    out["ensemble_members"] = e.members;
    out["within_2_spread_calibrated"] = calibrated_within_2_spread(e.members);
  }
  if (e.calibration.fitted()) {
    nlohmann::ordered_json scale = nlohmann::ordered_json::object();
    for (std::size_t k = 0; k < e.output_keys.size(); ++k) scale[e.output_keys[k]] = e.calibration.scale[k];
    out["calibration"] = {{"split", e.calibration.split},
                          {"points", e.calibration.points},
                          {"coverage", e.calibration.coverage},
                          {"spread_scale", scale}};
  }
  return out;
}

std::string format_tables(const Evaluation& e) {
  std::ostringstream os;
  char buf[256];
  os << "Model performance at " << e.screen << " (" << e.data_path << ", " << e.filtered << " points pass the filter";
  for (const SplitStats& s : e.splits) os << "; " << s.name << " " << s.points.size();
  os << ")\n";
  if (!e.note.empty()) os << "note: " << e.note << "\n";
  if (!e.range_path.empty())
    os << "ranges: over the " << e.range_points << " points of " << e.range_path << " that pass the filter\n";
  auto cell = [&](double v) {
    if (!std::isfinite(v)) return std::string("       -");
    std::snprintf(buf, sizeof buf, "%8.3g", v);
    return std::string(buf);
  };
  auto pct = [&](double v, int decimals = 2) {
    if (!std::isfinite(v)) return std::string("     -");
    std::snprintf(buf, sizeof buf, "%5.*f%%", decimals, v);
    return std::string(buf);
  };
  auto centred = [](const std::string& t, std::size_t width) {
    if (t.size() >= width) return t.substr(0, width);
    const std::size_t left = (width - t.size()) / 2;
    return std::string(left, ' ') + t + std::string(width - t.size() - left, ' ');
  };
  // Table 2/3 layout: MAE and STD per split, physical units.
  os << "\n" << std::string(12, ' ');
  for (const SplitStats& s : e.splits) os << " | " << centred(s.name, 17);
  os << " |\nparam       ";
  for (std::size_t i = 0; i < e.splits.size(); ++i) os << " |      MAE      STD";
  os << " |    range\n";
  for (std::size_t k = 0; k < e.output_keys.size(); ++k) {
    std::snprintf(buf, sizeof buf, "%-12s", e.output_keys[k].c_str());
    os << buf;
    for (const SplitStats& s : e.splits) os << " | " << cell(s.params[k].mae) << " " << cell(s.params[k].std);
    os << " | " << cell(e.splits.front().params[k].range) << "\n";
  }
  // Tables of two % columns per split, a row per parameter: `cells(split, k)` gives a row's cells of one split.
  auto percent_table = [&](const std::string& title, const char* columns, auto cells) {
    os << title;
    for (const SplitStats& s : e.splits) os << " | " << centred(s.name, 13);
    os << "\n" << std::string(13, ' ');
    for (std::size_t i = 0; i < e.splits.size(); ++i) os << columns;
    os << "\n";
    for (std::size_t k = 0; k < e.output_keys.size(); ++k) {
      std::snprintf(buf, sizeof buf, "%-13s", e.output_keys[k].c_str());
      os << buf;
      for (const SplitStats& s : e.splits) os << " | " << cells(s, k);
      os << "\n";
    }
  };
  auto of_range = [](double v, double range) {
    return range > 0 ? 100.0 * v / range : std::numeric_limits<double>::quiet_NaN();
  };
  // The same as % of each parameter's range.
  percent_table("\nas % of range", " |    MAE    STD", [&](const SplitStats& s, std::size_t k) {
    return pct(s.params[k].mae_pct_of_range) + " " + pct(of_range(s.params[k].std, s.params[k].range));
  });
  if (e.members > 1) {
    // Calibration of the ensemble's uncertainty: its mean spread against the MAE, and how often the error is
    // within two spreads, against what a calibrated ensemble of this size gives (calibrated_within_2_spread).
    std::snprintf(buf, sizeof buf, "%.0f%%", 100.0 * calibrated_within_2_spread(e.members));
    const std::string title =
        "\nensemble of " + std::to_string(e.members) +
        ": spread (members' sd) as % of range, and share of |error| <= 2 spread (calibrated: " + buf + ")\n" +
        std::string(13, ' ');
    percent_table(title, " | spread  <=2sd", [&](const SplitStats& s, std::size_t k) {
      const double w = s.params[k].within_2_spread;
      return pct(of_range(s.params[k].spread_mean, s.params[k].range)) + " " + pct(100.0 * w, 0);
    });
  }
  if (e.calibration.fitted()) {
    // The calibrated uncertainty u = c * spread (calibration.hpp): on the split it was fitted on, the share within
    // 2u is the target by construction; elsewhere (test: unseen laser distributions) it is the check.
    std::snprintf(buf, sizeof buf, "%.1f%%", 100.0 * e.calibration.coverage);
    const std::string title = "\ncalibrated uncertainty u = c * spread (split conformal on the " +
                              std::to_string(e.calibration.points) + " " + e.calibration.split + " points, target " +
                              buf + " within 2u): u as % of range, share of |error| <= 2u\n" + std::string(13, ' ');
    percent_table(title, " |      u  <=2u ", [&](const SplitStats& s, std::size_t k) {
      const double w = s.params[k].within_2_uncertainty;
      return pct(of_range(s.params[k].uncertainty_mean, s.params[k].range)) + " " + pct(100.0 * w, 0);
    });
    os << "c:";
    for (std::size_t k = 0; k < e.output_keys.size(); ++k) {
      std::snprintf(buf, sizeof buf, " %s %.3g", e.output_keys[k].c_str(), e.calibration.scale[k]);
      os << buf;
    }
    os << "\n";
    // Below (1 + coverage) / (1 - coverage) points (43 at 0.9545) the finite-sample quantile's rank
    // ceil((n + 1) coverage) is n itself: each factor is then the largest |error|/spread of the calibration set,
    // which one outlier sets.
    const auto n = static_cast<double>(e.calibration.points);
    if (std::ceil((n + 1.0) * e.calibration.coverage) >= n)
      os << "(with only " << e.calibration.points
         << " calibration points each c is their largest |error| / (2 spread), set by one point: a conservative "
            "u; more calibration points make it tighter, photoinj calibrate)\n";
  }
  return os.str();
}

std::string format_points_csv(const Evaluation& e, const Dataset& data) {
  std::ostringstream os;
  // Laser specs hold commas (gaussian:sx=..,sy=..): every text field is quoted (RFC 4180; no quotes inside specs).
  os << "split,point,laser,phase_deg,solenoid,transmission";
  for (const std::string& k : e.output_keys)
    os << "," << k << "," << k << "_pred," << k << "_spread," << k << "_uncertainty";
  os << "\n";
  char buf[64];
  auto num = [&](double v) {
    if (!std::isfinite(v)) return std::string();
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return std::string(buf);
  };
  for (const SplitStats& s : e.splits)
    for (std::size_t j = 0; j < s.points.size(); ++j) {
      const std::size_t i = s.points[j];
      const auto& y = data.outputs[i];
      os << s.name << "," << i << ",\"" << data.lasers[static_cast<std::size_t>(data.laser_index[i])] << "\","
         << num(data.phase_deg[i]) << "," << num(data.solenoid[i]) << ","
         << num(e.particles_ref > 0 ? data.n_particles[i] / e.particles_ref : std::nan(""));
      for (std::size_t k = 0; k < e.output_keys.size(); ++k)
        os << "," << num(y[k]) << "," << num(s.predictions[j].mean[k]) << ","
           << (e.members > 1 ? num(s.predictions[j].spread[k]) : std::string()) << ","
           << num(s.predictions[j].uncertainty[k]);
      os << "\n";
    }
  return os.str();
}

}  // namespace photoinj::surrogate
