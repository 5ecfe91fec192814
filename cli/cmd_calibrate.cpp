// SPDX-License-Identifier: GPL-3.0-or-later
// `photoinj calibrate --model MODEL.h5 --data DATA.h5 --out CALIBRATED.h5 [--json]`: (re)fits the calibration of a
// deep ensemble's uncertainty (surrogate/include/photoinj/surrogate/calibration.hpp) and writes the model with it.
// On the model's training dataset the points are its validation split (what `train` fits on its own); on any other
// dataset (a separate calibration set: new distributions or settings tracked apart) every point that passes the
// filter.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/output.hpp"
#include "photoinj/surrogate/model.hpp"
#include "photoinj/surrogate/onnx.hpp"

namespace {

struct CalibrateArgs {
  std::string model, data, out;
  std::string onnx;  ///< also write the calibrated model as ONNX (with its params_uncertainty output); "" = no
  bool json = false;
};

void run(const CalibrateArgs& a) {
  using namespace photoinj::surrogate;
  // Before any work: --out may be --model itself (replaced whole, atomically), never --data; --onnx is none of them.
  photoinj::refuse_overwriting_inputs({"--out", a.out}, {{"--data", a.data}});
  if (!a.onnx.empty())
    photoinj::refuse_overwriting_inputs({"--onnx", a.onnx},
                                        {{"--model", a.model}, {"--data", a.data}, {"--out", a.out}});
  Model model = Model::load(a.model);
  if (model.n_members() < 2)
    throw photoinj::InputError(a.model + ": a single network has no spread to calibrate (train with --ensemble K)");
  const Dataset data = Dataset::read(a.data, model.record.screen, model.output_keys());
  model.check_energy_window(data.energy_window, a.model, a.data);
  const std::string data_sha256 = sha256_file(a.data);
  const bool training_data = model.trained_on(data_sha256);
  std::vector<std::size_t> points;
  std::string split;
  if (training_data) {
    for (std::int64_t i : model.record.validation) points.push_back(static_cast<std::size_t>(i));
    split = "validation";
  } else {
    points = filter_points(data, model.record.transmission_min).kept;
    split = a.data + " (every point that passes the filter)";
  }
  model.calibration = fit_spread_calibration(model, data, points, split);
  model.calibration.data_sha256 = data_sha256;
  // Written beside the target (through any symbolic link) and renamed over it, also in place (--out = --model):
  // a failed or killed write leaves the original whole and no temporary behind.
  model.save(a.out);
  if (!a.onnx.empty()) write_onnx(model, a.onnx);
  if (a.json) {
    nlohmann::ordered_json scale = nlohmann::ordered_json::object();
    for (std::size_t k = 0; k < model.n_outputs(); ++k) scale[model.output_keys()[k]] = model.calibration.scale[k];
    nlohmann::ordered_json j{{"model", a.out},
                             {"split", model.calibration.split},
                             {"points", model.calibration.points},
                             {"coverage", model.calibration.coverage},
                             {"spread_scale", scale}};
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::printf("calibrated %s on %zu points (%s): u = c * spread, mean +- 2u covering %.2f%% of them\n", a.out.c_str(),
              model.calibration.points, model.calibration.split.c_str(), 100.0 * model.calibration.coverage);
  for (std::size_t k = 0; k < model.n_outputs(); ++k)
    std::printf("%-12s c = %.4g\n", model.output_keys()[k].c_str(), model.calibration.scale[k]);
}

void setup(CLI::App& root) {
  auto a = std::make_shared<CalibrateArgs>();
  CLI::App* cmd = root.add_subcommand(
      "calibrate",
      "Calibrate a deep ensemble's uncertainty by split conformal prediction: one factor per beam parameter from "
      "the members' spread to an uncertainty u with mean +- 2u covering 95.45% of the calibration points. On the "
      "model's training data they are its validation split (as train does); on another dataset, every point that "
      "passes the filter.");
  cmd->add_option("--model", a->model, "Model file of an ensemble (photoinj train --ensemble K)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--data", a->data, "Dataset of the calibration points")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", a->out,
                  "Model file to write, with the calibration (may be --model itself: replaced whole, atomically; "
                  "never --data)")
      ->required();
  cmd->add_option("--onnx", a->onnx,
                  "Also write the calibrated model as ONNX, with its third output params_uncertainty");
  cmd->add_flag("--json", a->json, "The factors as one JSON object on stdout");
  cmd->callback([a] { run(*a); });
}

static photoinj::cli::Registration reg(83, &setup);

}  // namespace
