// SPDX-License-Identifier: GPL-3.0-or-later
// The surrogate against the tracker on the points of a scan (compare.hpp).
#include "photoinj/workflows/compare.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>

#include "photoinj/common/dataset_layout.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"
#include "photoinj/common/output.hpp"
#include "photoinj/common/version.hpp"
#include "photoinj/scans/config.hpp"
#include "photoinj/surrogate/evaluate.hpp"
#include "photoinj/surrogate/model.hpp"

namespace photoinj::workflows {

namespace {
namespace fs = std::filesystem;
namespace sg = photoinj::surrogate;
namespace L = photoinj::dataset_layout;
}  // namespace

bool compare(const CompareRequest& a, scans::Communicator& comm, CompareReport& report) {
  const sg::Model model = sg::Model::load(a.model);
  const std::string screen = model.record.screen;
  const photoinj::scans::ScanConfig config = photoinj::scans::parse_scan_file(a.scan);
  // Before any work: neither output names an input (the model, its training data, the scan and what it reads) or
  // the other output.
  std::vector<photoinj::NamedPath> inputs{{"--model", a.model}, {"the model's training data", model.record.data_file}};
  for (const auto& p : photoinj::scans::scan_inputs(config)) inputs.push_back(p);
  photoinj::refuse_overwriting_inputs({"--out", a.out}, inputs);
  photoinj::refuse_overwriting_inputs({"--data-out", a.data_out}, inputs);
  if (!a.out.empty() && photoinj::same_file(a.out, a.data_out))
    throw InputError("--out " + a.out + ": is also --data-out; give two files");

  // The scan must describe what the model sees: its screen, its image size and field of view.
  bool has_screen = false;
  for (std::size_t i = 0; i < config.screens.size(); ++i) has_screen |= config.screen_name(i) == screen;
  if (!has_screen)
    throw InputError(config.where("screens") + ": the model " + a.model + " predicts screen '" + screen +
                     "', which the scan does not record");
  if (config.image.size_px != model.image_height() || config.image.size_px != model.image_width())
    throw InputError(config.where("image.size_px") + ": " + std::to_string(config.image.size_px) +
                     " px, but the model " + a.model + " takes " + std::to_string(model.image_height()) + "x" +
                     std::to_string(model.image_width()) + " images");
  model.check_energy_window(config.energy_window, a.model, config.where("energy_window"));
  if (model.fov_m > 0 && std::abs(config.image.fov_m - model.fov_m) > 1e-9 * model.fov_m)
    throw InputError(config.where("image.fov_m") + ": " + std::to_string(config.image.fov_m) + " m, but the model " +
                     a.model + " was trained on images of " + std::to_string(model.fov_m) + " m");

  // 1. The tracker, on every point of the scan.
  fs::path data_path = a.data_out.empty()
                           ? fs::temp_directory_path() / ("photoinj_compare_" + std::to_string(::getpid()) + ".h5")
                           : fs::path(a.data_out);
  photoinj::scans::ScanOptions options;
  options.out = data_path.string();
  options.resume = a.resume;
  options.jobs = a.jobs;
  options.progress = a.progress;
  const auto summary = photoinj::scans::run_scan(config, options, comm);
  if (comm.rank() != 0) return false;

  // 2. The surrogate, one point at a time (the control-room use), on the points that pass the training filter.
  const std::vector<std::string>& keys = model.output_keys();
  const std::size_t K = keys.size();
  const sg::Dataset data = sg::Dataset::read(data_path.string(), screen, keys);
  const sg::FilterResult kept = sg::filter_points(data, model.record.transmission_min);
  if (kept.kept.empty())
    throw InputError(a.scan + ": no point of the scan passes the training filter (" + kept.summary() + ")");
  const std::set<std::string> seen_lasers(model.record.lasers.begin(), model.record.lasers.end());
  std::set<std::string> held_out;
  for (auto l : model.record.test_lasers)
    if (l >= 0 && static_cast<std::size_t>(l) < model.record.lasers.size()) held_out.insert(model.record.lasers[l]);

  const std::size_t n = kept.kept.size();
  std::vector<std::vector<double>> predicted(n), spread(n), uncertainty(n);
  const auto t0 = std::chrono::steady_clock::now();
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t p = kept.kept[k];
    const sg::Prediction pr =
        model.predict_with_spread({data.image(data.laser_index[p])}, {data.phase_deg[p]}, {data.solenoid[p]})[0];
    predicted[k] = pr.mean;
    spread[k] = pr.spread;
    uncertainty[k] = pr.uncertainty;
  }
  const bool calibrated = model.calibrated();
  const bool ensemble = model.n_members() > 1;
  const double surrogate_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / static_cast<double>(n);

  // Tracker time per point: the mean single-point wall time the dataset records (one point on one core), and
  // the scan's throughput on all cores.
  std::vector<hsize_t> dims;
  auto file = photoinj::h5::open_file(data_path.string());
  const auto wall = photoinj::h5::read<double>(file, L::kPointWall, &dims);
  double tracker_s = 0;
  std::size_t timed = 0;
  for (std::size_t p : kept.kept)
    if (std::isfinite(wall[p])) {
      tracker_s += wall[p];
      ++timed;
    }
  tracker_s = timed ? tracker_s / static_cast<double>(timed) : std::nan("");

  // "% of range" uses the parameter's range over the model's training dataset (as `evaluate` and the paper's
  // Tables 2 and 3 do), so that the figures compare; the compared points' own range when that file is gone.
  std::vector<double> lo(K, INFINITY), hi(K, -INFINITY);
  std::string range_source = "compared points";
  if (!model.record.data_file.empty() && fs::exists(model.record.data_file)) {
    const sg::Dataset train_data = sg::Dataset::read(model.record.data_file, screen, keys);
    for (std::size_t p : sg::filter_points(train_data, model.record.transmission_min).kept)
      for (std::size_t j = 0; j < K; ++j) {
        lo[j] = std::min(lo[j], train_data.outputs[p][j]);
        hi[j] = std::max(hi[j], train_data.outputs[p][j]);
      }
    range_source = "training dataset " + model.record.data_file;
  } else {
    for (std::size_t p : kept.kept)
      for (std::size_t j = 0; j < K; ++j) {
        lo[j] = std::min(lo[j], data.outputs[p][j]);
        hi[j] = std::max(hi[j], data.outputs[p][j]);
      }
  }
  std::vector<ParameterError> err(K);
  std::size_t unseen_distribution = 0;
  for (std::size_t j = 0; j < K; ++j) {
    for (std::size_t k = 0; k < n; ++k) {
      const double e = std::abs(predicted[k][j] - data.outputs[kept.kept[k]][j]);
      err[j].mae += e / static_cast<double>(n);
      err[j].max_abs = std::max(err[j].max_abs, e);
    }
    if (ensemble) {
      std::vector<double> mean(n), sd(n), truth(n);
      for (std::size_t k = 0; k < n; ++k) {
        mean[k] = predicted[k][j];
        sd[k] = spread[k][j];
        truth[k] = data.outputs[kept.kept[k]][j];
      }
      const sg::SpreadCoverage c = sg::spread_coverage(mean, sd, truth);
      err[j].spread_mean = c.spread_mean;
      err[j].within_2_spread = c.within_2_spread;
      if (calibrated) {
        for (std::size_t k = 0; k < n; ++k) sd[k] = uncertainty[k][j];
        const sg::SpreadCoverage u = sg::spread_coverage(mean, sd, truth);
        err[j].uncertainty_mean = u.spread_mean;
        err[j].within_2_uncertainty = u.within_2_spread;
      }
    }
    err[j].range = hi[j] - lo[j];
    err[j].mae_pct_of_range = err[j].range > 0 ? 100.0 * err[j].mae / err[j].range : std::nan("");
  }
  for (std::size_t p : kept.kept) {
    const std::string& spec = data.lasers[data.laser_index[p]];
    if (!seen_lasers.count(spec) || held_out.count(spec)) ++unseen_distribution;
  }

  // 3. The comparison file (for the figure of the surrogate against the tracker).
  if (!a.out.empty())
    photoinj::write_atomically(
        a.out,
        [&](const std::string& tmp) {
          auto f = photoinj::h5::create_file(tmp);
          photoinj::h5::set_attr(f, "photoinj_version", std::string(photoinj::version()));
          photoinj::h5::set_attr(f, "screen", screen);
          photoinj::h5::set_attr(f, "model", a.model);
          photoinj::h5::set_attr(f, "scan_config", config.resolved_toml());
          photoinj::h5::write_strings(f, L::kLasers, data.lasers);
          std::vector<std::int32_t> li;
          std::vector<double> ph, so;
          for (std::size_t p : kept.kept) {
            li.push_back(data.laser_index[p]);
            ph.push_back(data.phase_deg[p]);
            so.push_back(data.solenoid[p]);
          }
          photoinj::h5::write(f, L::kPointLaserIndex, li);
          photoinj::h5::write(f, L::kPointPhase, ph);
          photoinj::h5::write(f, L::kPointSolenoid, so);
          for (std::size_t j = 0; j < K; ++j) {
            std::vector<double> t(n), s(n);
            for (std::size_t k = 0; k < n; ++k) {
              t[k] = data.outputs[kept.kept[k]][j];
              s[k] = predicted[k][j];
            }
            photoinj::h5::write(f, "/tracker/" + keys[j], t);
            photoinj::h5::write(f, "/surrogate/" + keys[j], s);
            if (ensemble) {
              for (std::size_t k = 0; k < n; ++k) s[k] = spread[k][j];
              photoinj::h5::write(f, "/spread/" + keys[j], s);
            }
            if (calibrated) {
              for (std::size_t k = 0; k < n; ++k) s[k] = uncertainty[k][j];
              photoinj::h5::write(f, "/uncertainty/" + keys[j], s);
            }
          }
          f.close(tmp);  // checked
        },
        "--out");
  if (a.data_out.empty()) fs::remove(data_path), fs::remove(data_path.string() + ".journal");

  report.model = a.model;
  report.scan = a.scan;
  report.screen = screen;
  report.points = n;
  report.points_in_scan = summary.points;
  report.points_unseen_distribution = unseen_distribution;
  report.range_source = range_source;
  report.output_keys = keys;
  report.errors = err;
  report.ensemble_members = model.n_members();
  report.calibrated = calibrated;
  report.calibration_points = model.calibration.points;
  report.calibration_split = model.calibration.split;
  report.calibration_coverage = model.calibration.coverage;
  report.tracker_s_per_point = tracker_s;
  report.tracker_scan_wall_s = summary.wall_s;
  report.surrogate_s_per_point = surrogate_s;
  return true;
}

nlohmann::json to_json(const CompareReport& r) {
  const bool ensemble = r.ensemble_members > 1;
  nlohmann::json j;
  j["points"] = r.points;
  j["screen"] = r.screen;
  j["points_in_scan"] = r.points_in_scan;
  j["points_unseen_distribution"] = r.points_unseen_distribution;
  j["range_source"] = r.range_source;
  for (std::size_t k = 0; k < r.output_keys.size(); ++k)
    j[r.output_keys[k]] = {{"mae", r.errors[k].mae},
                           {"max_abs", r.errors[k].max_abs},
                           {"range", r.errors[k].range},
                           {"mae_pct_of_range", r.errors[k].mae_pct_of_range}};
  if (ensemble) {
    j["ensemble_members"] = r.ensemble_members;
    j["within_2_spread_calibrated"] = sg::calibrated_within_2_spread(r.ensemble_members);
    for (std::size_t k = 0; k < r.output_keys.size(); ++k) {
      j[r.output_keys[k]]["spread_mean"] = r.errors[k].spread_mean;
      j[r.output_keys[k]]["within_2_spread"] = r.errors[k].within_2_spread;
      if (r.calibrated) {
        j[r.output_keys[k]]["uncertainty_mean"] = r.errors[k].uncertainty_mean;
        j[r.output_keys[k]]["within_2_uncertainty"] = r.errors[k].within_2_uncertainty;
      }
    }
    if (r.calibrated) j["calibration_coverage"] = r.calibration_coverage;
  }
  j["tracker_s_per_point"] = r.tracker_s_per_point;
  j["tracker_scan_wall_s"] = r.tracker_scan_wall_s;
  j["surrogate_s_per_point"] = r.surrogate_s_per_point;
  j["speedup"] = r.tracker_s_per_point / r.surrogate_s_per_point;
  return j;
}

std::string format_report(const CompareReport& r) {
  const bool ensemble = r.ensemble_members > 1;
  std::string s;
  char line[512];
  auto add = [&](int n) {
    if (n > 0) s.append(line, std::min<std::size_t>(static_cast<std::size_t>(n), sizeof line - 1));
  };
  add(std::snprintf(line, sizeof line,
                    "Surrogate %s against the tracker at %s on %zu points of %s (%zu from distributions not trained "
                    "on)\n",
                    r.model.c_str(), r.screen.c_str(), r.points, r.scan.c_str(), r.points_unseen_distribution));
  add(std::snprintf(line, sizeof line, "(%% of range: over the %s)\n", r.range_source.c_str()));
  add(std::snprintf(line, sizeof line, "%-12s %14s %14s %14s %10s%s%s\n", "parameter", "MAE", "max |err|", "range",
                    "MAE % rng", ensemble ? "  spread % rng  |err|<=2spread" : "",
                    r.calibrated ? "   u % rng  |err|<=2u" : ""));
  for (std::size_t k = 0; k < r.output_keys.size(); ++k) {
    const ParameterError& e = r.errors[k];
    add(std::snprintf(line, sizeof line, "%-12s %14.4g %14.4g %14.4g %10.2f", r.output_keys[k].c_str(), e.mae,
                      e.max_abs, e.range, e.mae_pct_of_range));
    if (ensemble)
      add(std::snprintf(line, sizeof line, " %13.2f %14.0f%%",
                        e.range > 0 ? 100.0 * e.spread_mean / e.range : std::nan(""), 100.0 * e.within_2_spread));
    if (r.calibrated)
      add(std::snprintf(line, sizeof line, " %9.2f %9.0f%%",
                        e.range > 0 ? 100.0 * e.uncertainty_mean / e.range : std::nan(""),
                        100.0 * e.within_2_uncertainty));
    s += "\n";
  }
  if (ensemble)
    add(std::snprintf(line, sizeof line, "(ensemble of %zu: a calibrated one has %.0f%% of |err| within 2 spreads)\n",
                      r.ensemble_members, 100.0 * sg::calibrated_within_2_spread(r.ensemble_members)));
  if (r.calibrated)
    add(std::snprintf(line, sizeof line,
                      "(u: the calibrated uncertainty, fitted on %zu %s points for %.1f%% within 2u)\n",
                      r.calibration_points, r.calibration_split.c_str(), 100.0 * r.calibration_coverage));
  add(std::snprintf(line, sizeof line, "time per point: tracker %.3g s, surrogate %.3g s (speed-up %.3g)\n",
                    r.tracker_s_per_point, r.surrogate_s_per_point, r.tracker_s_per_point / r.surrogate_s_per_point));
  return s;
}

}  // namespace photoinj::workflows
