// SPDX-License-Identifier: GPL-3.0-or-later
// `photoinj compare --model MODEL.h5 --scan SCAN.toml [--json]`: the surrogate against the tracker on the points of
// a scan (new settings and new distributions the model never saw). The tracker runs the scan (all cores, through
// the same engine as `photoinj scan`), the surrogate predicts every point that passes the training filter, and the
// errors per parameter and the time per point of each are reported.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <set>

#include <unistd.h>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"
#include "photoinj/common/output.hpp"
#include "photoinj/common/version.hpp"
#include "photoinj/scans/communicator.hpp"
#include "photoinj/scans/config.hpp"
#include "photoinj/scans/scan.hpp"
#include "photoinj/surrogate/dataset.hpp"
#include "photoinj/surrogate/evaluate.hpp"
#include "photoinj/surrogate/model.hpp"

namespace {

namespace fs = std::filesystem;
using photoinj::InputError;
namespace sg = photoinj::surrogate;

struct CompareArgs {
  std::string model, scan, data_out, out, progress = "auto";
  bool json = false, resume = false;
  int jobs = 0;
};

/// Per-parameter absolute errors of the surrogate over the compared points.
struct ParamError {
  double mae = 0, max_abs = 0, range = 0, mae_pct_of_range = 0;
  double spread_mean = 0, within_2_spread = 0;  ///< ensembles: mean members' sd, share of |err| <= 2 sd
  /// Calibrated ensembles (Model::calibrated()): mean calibrated uncertainty u, share of |err| <= 2u.
  double uncertainty_mean = 0, within_2_uncertainty = 0;
};

void run(const CompareArgs& a) {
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
  auto comm = photoinj::scans::make_communicator();
  photoinj::scans::ScanOptions options;
  options.out = data_path.string();
  options.resume = a.resume;
  options.jobs = a.jobs;
  options.progress = a.progress == "off" ? photoinj::scans::Progress::Mode::Off
                     : a.json            ? photoinj::scans::Progress::Mode::Lines
                                         : photoinj::scans::Progress::Mode::Auto;
  const auto summary = photoinj::scans::run_scan(config, options, *comm);
  if (comm->rank() != 0) return;

  // 2. The surrogate, one point at a time (the control-room use), on the points that pass the training filter.
  const sg::Dataset data = sg::Dataset::read(data_path.string(), screen);
  const sg::FilterResult kept = sg::filter_points(data, model.record.transmission_min);
  if (kept.kept.empty())
    throw InputError(a.scan + ": no point of the scan passes the training filter (" + kept.summary() + ")");
  const std::set<std::string> seen_lasers(model.record.lasers.begin(), model.record.lasers.end());
  std::set<std::string> held_out;
  for (auto l : model.record.test_lasers)
    if (l >= 0 && static_cast<std::size_t>(l) < model.record.lasers.size()) held_out.insert(model.record.lasers[l]);

  const std::size_t n = kept.kept.size();
  std::vector<std::array<double, sg::kOutputs>> predicted(n), spread(n), uncertainty(n);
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
  const auto wall = photoinj::h5::read<double>(file, "/points/wall_s", &dims);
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
  std::array<double, sg::kOutputs> lo, hi;
  lo.fill(INFINITY);
  hi.fill(-INFINITY);
  std::string range_source = "compared points";
  if (!model.record.data_file.empty() && fs::exists(model.record.data_file)) {
    const sg::Dataset train_data = sg::Dataset::read(model.record.data_file, screen);
    for (std::size_t p : sg::filter_points(train_data, model.record.transmission_min).kept)
      for (std::size_t j = 0; j < sg::kOutputs; ++j) {
        lo[j] = std::min(lo[j], train_data.outputs[p][j]);
        hi[j] = std::max(hi[j], train_data.outputs[p][j]);
      }
    range_source = "training dataset " + model.record.data_file;
  } else {
    for (std::size_t p : kept.kept)
      for (std::size_t j = 0; j < sg::kOutputs; ++j) {
        lo[j] = std::min(lo[j], data.outputs[p][j]);
        hi[j] = std::max(hi[j], data.outputs[p][j]);
      }
  }
  std::array<ParamError, sg::kOutputs> err{};
  std::size_t unseen_distribution = 0;
  for (std::size_t j = 0; j < sg::kOutputs; ++j) {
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
  if (!a.out.empty()) photoinj::write_atomically(a.out, [&](const std::string& tmp) {
    auto f = photoinj::h5::create_file(tmp);
    photoinj::h5::set_attr(f, "photoinj_version", std::string(photoinj::version()));
    photoinj::h5::set_attr(f, "screen", screen);
    photoinj::h5::set_attr(f, "model", a.model);
    photoinj::h5::set_attr(f, "scan_config", config.resolved_toml());
    photoinj::h5::write_strings(f, "/lasers", data.lasers);
    std::vector<std::int32_t> li;
    std::vector<double> ph, so;
    for (std::size_t p : kept.kept) {
      li.push_back(data.laser_index[p]);
      ph.push_back(data.phase_deg[p]);
      so.push_back(data.solenoid[p]);
    }
    photoinj::h5::write(f, "/points/laser_index", li);
    photoinj::h5::write(f, "/points/phase_deg", ph);
    photoinj::h5::write(f, "/points/solenoid", so);
    for (std::size_t j = 0; j < sg::kOutputs; ++j) {
      std::vector<double> t(n), s(n);
      for (std::size_t k = 0; k < n; ++k) {
        t[k] = data.outputs[kept.kept[k]][j];
        s[k] = predicted[k][j];
      }
      photoinj::h5::write(f, "/tracker/" + sg::output_keys()[j], t);
      photoinj::h5::write(f, "/surrogate/" + sg::output_keys()[j], s);
      if (ensemble) {
        for (std::size_t k = 0; k < n; ++k) s[k] = spread[k][j];
        photoinj::h5::write(f, "/spread/" + sg::output_keys()[j], s);
      }
      if (calibrated) {
        for (std::size_t k = 0; k < n; ++k) s[k] = uncertainty[k][j];
        photoinj::h5::write(f, "/uncertainty/" + sg::output_keys()[j], s);
      }
    }
    f.close(tmp);  // checked
  }, "--out");
  if (a.data_out.empty()) fs::remove(data_path), fs::remove(data_path.string() + ".journal");

  if (a.json) {
    nlohmann::json j;
    j["points"] = n;
    j["screen"] = screen;
    j["points_in_scan"] = summary.points;
    j["points_unseen_distribution"] = unseen_distribution;
    j["range_source"] = range_source;
    for (std::size_t k = 0; k < sg::kOutputs; ++k)
      j[sg::output_keys()[k]] = {{"mae", err[k].mae},
                                 {"max_abs", err[k].max_abs},
                                 {"range", err[k].range},
                                 {"mae_pct_of_range", err[k].mae_pct_of_range}};
    if (ensemble) {
      j["ensemble_members"] = model.n_members();
      j["within_2_spread_calibrated"] = sg::calibrated_within_2_spread(model.n_members());
      for (std::size_t k = 0; k < sg::kOutputs; ++k) {
        j[sg::output_keys()[k]]["spread_mean"] = err[k].spread_mean;
        j[sg::output_keys()[k]]["within_2_spread"] = err[k].within_2_spread;
        if (calibrated) {
          j[sg::output_keys()[k]]["uncertainty_mean"] = err[k].uncertainty_mean;
          j[sg::output_keys()[k]]["within_2_uncertainty"] = err[k].within_2_uncertainty;
        }
      }
      if (calibrated) j["calibration_coverage"] = model.calibration.coverage;
    }
    j["tracker_s_per_point"] = tracker_s;
    j["tracker_scan_wall_s"] = summary.wall_s;
    j["surrogate_s_per_point"] = surrogate_s;
    j["speedup"] = tracker_s / surrogate_s;
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::printf("Surrogate %s against the tracker at %s on %zu points of %s (%zu from distributions not trained on)\n",
              a.model.c_str(), screen.c_str(), n, a.scan.c_str(), unseen_distribution);
  std::printf("(%% of range: over the %s)\n", range_source.c_str());
  std::printf("%-12s %14s %14s %14s %10s%s%s\n", "parameter", "MAE", "max |err|", "range", "MAE % rng",
              ensemble ? "  spread % rng  |err|<=2spread" : "", calibrated ? "   u % rng  |err|<=2u" : "");
  for (std::size_t k = 0; k < sg::kOutputs; ++k) {
    std::printf("%-12s %14.4g %14.4g %14.4g %10.2f", sg::output_keys()[k].c_str(), err[k].mae, err[k].max_abs,
                err[k].range, err[k].mae_pct_of_range);
    if (ensemble)
      std::printf(" %13.2f %14.0f%%", err[k].range > 0 ? 100.0 * err[k].spread_mean / err[k].range : std::nan(""),
                  100.0 * err[k].within_2_spread);
    if (calibrated)
      std::printf(" %9.2f %9.0f%%", err[k].range > 0 ? 100.0 * err[k].uncertainty_mean / err[k].range : std::nan(""),
                  100.0 * err[k].within_2_uncertainty);
    std::printf("\n");
  }
  if (ensemble)
    std::printf("(ensemble of %zu: a calibrated one has %.0f%% of |err| within 2 spreads)\n", model.n_members(),
                100.0 * sg::calibrated_within_2_spread(model.n_members()));
  if (calibrated)
    std::printf("(u: the calibrated uncertainty, fitted on %zu %s points for %.1f%% within 2u)\n",
                model.calibration.points, model.calibration.split.c_str(), 100.0 * model.calibration.coverage);
  std::printf("time per point: tracker %.3g s, surrogate %.3g s (speed-up %.3g)\n", tracker_s, surrogate_s,
              tracker_s / surrogate_s);
}

void setup(CLI::App& root) {
  auto a = std::make_shared<CompareArgs>();
  CLI::App* cmd = root.add_subcommand(
      "compare",
      "Surrogate against tracker: run the points of a scan file with the tracker, predict them with the model, and "
      "report the error per parameter (MAE, max, % of range) and the time per point of each. Use a scan whose "
      "settings and distributions the model never saw.");
  cmd->add_option("--model", a->model, "Model file (photoinj train --out)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--scan", a->scan, "Scan file (TOML) of the points to compare on")->required();
  cmd->add_flag("--json", a->json, "Print one JSON object (docs/formats.md)");
  cmd->add_option("--data-out", a->data_out,
                  "Keep the tracker's dataset of the scan in this file (never an input, nor --out)");
  cmd->add_flag("--resume", a->resume, "Continue an interrupted --data-out scan");
  cmd->add_option("--out", a->out,
                  "Write predictions and tracker values per point to this HDF5 file (figures; written beside and "
                  "renamed, never an input)");
  cmd->add_option("--jobs", a->jobs, "Points run at once (default: all cores)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--progress", a->progress, "auto, lines or off")->check(CLI::IsMember({"auto", "lines", "off"}));
  cmd->callback([a] { run(*a); });
}

static photoinj::cli::Registration reg(90, &setup);

}  // namespace
