// SPDX-License-Identifier: GPL-3.0-or-later
// `photoinj predict --model MODEL.h5 (--laser SPEC --phase DEG --solenoid S | --data DATA.h5 --point I) [--json]`:
// the surrogate's eight beam parameters for one setting.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/physics/simulation_detail.hpp"
#include "photoinj/surrogate/domain.hpp"
#include "photoinj/surrogate/model.hpp"
#include "photoinj/workflows/optimize.hpp"

namespace {

struct PredictArgs {
  std::string model, laser, data;
  double phase = 0, solenoid = 0;
  long long point = -1;
  bool json = false;
  bool strict = false;  ///< refuse a query outside the training domain or an impossible prediction
};

void run(const PredictArgs& a, const CLI::App& cmd) {
  using namespace photoinj;
  using namespace photoinj::surrogate;
  const bool by_setting = cmd.count("--laser") || cmd.count("--phase") || cmd.count("--solenoid");
  const bool by_point = cmd.count("--data") || cmd.count("--point");
  if (by_setting == by_point)
    throw InputError("predict: give either --laser SPEC --phase DEG --solenoid S, or --data DATA.h5 --point I");
  if (by_setting && !(cmd.count("--laser") && cmd.count("--phase") && cmd.count("--solenoid")))
    throw InputError("predict: --laser, --phase and --solenoid go together (all three are needed)");
  if (by_point && !(cmd.count("--data") && cmd.count("--point")))
    throw InputError("predict: --data and --point go together (both are needed)");

  if (by_setting) {
    // The one check of a setting that `track` and the scans use (physics::validate_settings): a phase in
    // [-180, 180] deg, a solenoid > 0, both finite.
    physics::TrackSettings settings;
    settings.phase_deg = a.phase;
    settings.solenoid = a.solenoid;
    settings.laser = a.laser;
    physics::validate_settings(settings);
  }
  const Model model = Model::load(a.model);
  std::vector<float> image;
  double phase = a.phase, solenoid = a.solenoid;
  std::vector<double> truth(model.n_outputs(), std::nan(""));
  std::string source;
  if (by_setting) {
    // The rendering a scan does, at the model's image size and field of view (shared with `optimize`).
    image = workflows::render_for_model(model, a.model, a.laser);
    source = a.laser;
  } else {
    const bool has_screen = [&] {
      const Dataset probe = Dataset::read(a.data, "");
      for (const auto& s : probe.screens)
        if (s == model.record.screen) return true;
      return false;
    }();
    const Dataset d = Dataset::read(a.data, has_screen ? model.record.screen : "", model.output_keys());
    if (a.point < 0 || static_cast<std::size_t>(a.point) >= d.n_points())
      throw InputError("--point " + std::to_string(a.point) + ": " + a.data + " has points 0.." +
                       std::to_string(static_cast<long long>(d.n_points()) - 1));
    model.check_image_size(d);
    const std::size_t i = static_cast<std::size_t>(a.point);
    const std::size_t l = static_cast<std::size_t>(d.laser_index[i]);
    image.assign(d.image(l), d.image(l) + d.image_size());
    phase = d.phase_deg[i];
    solenoid = d.solenoid[i];
    // The dataset's values are shown beside only when they are the quantity the model predicts: a dataset made
    // with another energy window (docs/tracker.md) has other labels, though its images and settings serve.
    const bool same_labels = model.same_energy_window(d.energy_window);
    if (d.status[i] == 1 && has_screen && same_labels) truth = d.outputs[i];
    if (!same_labels)
      std::fprintf(stderr, "predict: note: %s has energy_window %g, the model %g; its values are not shown\n",
                   a.data.c_str(), d.energy_window, model.energy_window);
    source = d.lasers[l];
  }
  // Guardrails (domain.hpp): where the query lies outside what the model was trained on, the network extrapolates;
  // a value no beam can have is flagged. Said on stderr; --strict refuses instead.
  const std::vector<OutOfDomain> outside =
      outside_domain(model.record.domain, image.data(), model.image_height(), model.image_width(), phase, solenoid);
  const Prediction pred = model.predict_with_spread({image.data()}, {phase}, {solenoid})[0];
  const auto impossible = impossible_outputs(model.output_keys(), pred.mean, model.record.particles_ref);
  if (!model.record.domain.known())
    std::fprintf(stderr,
                 "predict: note: %s records no training ranges (saved before photoinj recorded them); the "
                 "query is not checked against them\n",
                 a.model.c_str());
  for (const auto& o : outside)
    std::fprintf(stderr, "predict: warning: %s: the surrogate extrapolates\n", o.message().c_str());
  for (const auto& [key, why] : impossible)
    std::fprintf(stderr, "predict: warning: %s = %s is impossible for a beam\n", key.c_str(), why.c_str());
  if (a.strict && (!outside.empty() || !impossible.empty()))
    throw InputError("predict --strict: " +
                     (outside.empty() ? "the prediction " + impossible.front().first + " " + impossible.front().second +
                                            " is impossible"
                                      : outside.front().message()) +
                     " (refused; without --strict the prediction is printed with a warning)");
  const auto& p = pred.mean;
  const bool ensemble = model.n_members() > 1;
  if (a.json) {
    nlohmann::ordered_json j = nlohmann::ordered_json::object();
    for (std::size_t k = 0; k < model.n_outputs(); ++k) j[model.output_keys()[k]] = p[k];
    // The guardrails: every input outside the training ranges, and every impossible output with the reason.
    nlohmann::ordered_json out = nlohmann::ordered_json::array();
    for (const auto& o : outside)
      out.push_back({{"key", o.key}, {"value", o.value}, {"min", o.range.min}, {"max", o.range.max}});
    j["outside_training_range"] = out;
    nlohmann::ordered_json imp = nlohmann::ordered_json::object();
    for (const auto& [key, why] : impossible) imp[key] = why;
    j["impossible"] = imp;
    if (ensemble) {  // the members' standard deviation, same units as the values
      nlohmann::ordered_json spread = nlohmann::ordered_json::object();
      for (std::size_t k = 0; k < model.n_outputs(); ++k) spread[model.output_keys()[k]] = pred.spread[k];
      j["spread"] = spread;
      j["ensemble_members"] = model.n_members();
      if (model.calibrated()) {  // calibrated 1-sigma-equivalent uncertainty: mean +- 2u is the ~95% interval
        nlohmann::ordered_json u = nlohmann::ordered_json::object();
        for (std::size_t k = 0; k < model.n_outputs(); ++k) u[model.output_keys()[k]] = pred.uncertainty[k];
        j["uncertainty"] = u;
      }
    }
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::printf("surrogate at %s: laser %s, phase %g deg, solenoid %g\n", model.record.screen.c_str(), source.c_str(),
              phase, solenoid);
  const bool calibrated = model.calibrated();
  if (ensemble)
    std::printf("ensemble of %zu networks: mean, and the members' standard deviation as 'spread'%s\n",
                model.n_members(),
                calibrated ? "; 'uncertainty' is the calibrated one (mean +- 2 uncertainty: the ~95% interval)" : "");
  const bool with_truth = std::isfinite(truth[0]);
  std::printf("%-12s %14s%s%s%s\n", "param", "surrogate", ensemble ? "         spread" : "",
              calibrated ? "    uncertainty" : "", with_truth ? "        dataset" : "");
  for (std::size_t k = 0; k < model.n_outputs(); ++k) {
    std::printf("%-12s %14.6g", model.output_keys()[k].c_str(), p[k]);
    if (ensemble) std::printf(" %14.3g", pred.spread[k]);
    if (calibrated) std::printf(" %14.3g", pred.uncertainty[k]);
    if (with_truth) std::printf(" %14.6g", truth[k]);
    for (const auto& [key, why] : impossible)
      if (key == model.output_keys()[k]) std::printf("   IMPOSSIBLE: %s", why.c_str());
    std::printf("\n");
  }
  if (!outside.empty())
    std::printf("outside the training range (the surrogate extrapolates): %zu input%s, see the warnings\n",
                outside.size(), outside.size() == 1 ? "" : "s");
}

void setup(CLI::App& root) {
  auto a = std::make_shared<PredictArgs>();
  CLI::App* cmd = root.add_subcommand(
      "predict",
      "Predict the eight beam parameters with a surrogate, either for a laser spec and setting (the image rendered "
      "exactly as a scan renders it, at the model's image size and field of view) or for a point of a dataset.");
  cmd->add_option("--model", a->model, "Model file (photoinj train --out)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--laser", a->laser, "Laser spec, e.g. tophat:r=0.6mm or gaussian:sx=0.6mm,sy=1.2mm");
  cmd->add_option("--phase", a->phase, "Gun phase from crest, deg, in [-180, 180] (as track checks it)");
  cmd->add_option("--solenoid", a->solenoid, "Relative solenoid strength, > 0 (1 = nominal)");
  cmd->add_option("--data", a->data, "Dataset file")->check(CLI::ExistingFile);
  cmd->add_option("--point", a->point, "Point index into the dataset's /points");
  cmd->add_flag("--json", a->json,
                "One JSON object {\"<key>\": value, ...} on stdout (an ensemble adds "
                "\"spread\": {\"<key>\": std over its members}, and a calibrated one "
                "\"uncertainty\": {\"<key>\": u}, mean +- 2u the ~95% interval)");
  cmd->add_flag("--strict", a->strict,
                "Refuse (exit 1) a query outside the ranges the model was trained on (settings, image centroid and "
                "rms widths) or a prediction no beam can have (more particles than launched, an emittance, beta or "
                "energy <= 0), instead of printing it with a warning");
  cmd->callback([a, cmd] { run(*a, *cmd); });
}

static photoinj::cli::Registration reg(82, &setup);

}  // namespace
