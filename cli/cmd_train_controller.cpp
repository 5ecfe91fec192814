// SPDX-License-Identifier: GPL-3.0-or-later
// `photoinj train-controller --model M.h5 --family SCAN.toml --objective min:KEY [--constraint KEY>=V]... --out C.h5`:
// the neural controller (docs/optimize.md, "The neural controller"): the surrogate's optimum for each member of a
// laser family as the label, a small CNN fitted to give it from the image alone.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "command.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/output.hpp"
#include "photoinj/surrogate/controller.hpp"
#include "photoinj/surrogate/model.hpp"
#include "photoinj/surrogate/optimize.hpp"
#include "photoinj/workflows/controller.hpp"

namespace {

namespace sg = photoinj::surrogate;
using photoinj::InputError;

struct TrainControllerArgs {
  std::string model, family, objective, out, onnx;
  std::vector<std::string> constraints;
  double constraint_sigmas = 0.0;
  std::size_t images = 0;  ///< 0: the family's count
  std::uint64_t family_seed = 0, seed = 1;
  int grid = 51, epochs = 300;
  std::size_t batch = 16;
  double learning_rate = 1e-3, validation = 0.2;
  bool quiet = false;
};

void run(const TrainControllerArgs& a, const CLI::App& cmd) {
  using namespace photoinj;
  std::vector<NamedPath> inputs{{"--model", a.model}, {"--family", a.family}};
  refuse_overwriting_inputs({"--out", a.out}, inputs);
  if (!a.onnx.empty()) {
    inputs.push_back({"--out", a.out});
    refuse_overwriting_inputs({"--onnx", a.onnx}, inputs);
  }
  const auto t0 = std::chrono::steady_clock::now();
  const sg::Model model = sg::Model::load(a.model);

  // The search that labels each image: the request of `optimize`, over the model's training domain.
  sg::RequestText text;
  text.objective = a.objective;
  text.constraints = a.constraints;
  sg::OptimizeRequest req = sg::model_request(model, a.model, text);
  const sg::TrainingDomain& dom = model.record.domain;
  if (!dom.known())
    throw InputError("--model " + a.model + ": records no training ranges, so the controller has no bounds");
  req.phase_range_deg = {dom.range[0].min, dom.range[0].max};
  req.solenoid_range = {dom.range[1].min, dom.range[1].max};
  req.grid = a.grid;
  req.constraint_sigmas = a.constraint_sigmas;

  const std::optional<std::uint64_t> fseed =
      cmd.count("--family-seed") ? std::optional<std::uint64_t>(a.family_seed) : std::nullopt;
  const workflows::FamilyMembers fam = workflows::family_members(a.family, a.images, fseed);
  if (a.images > 0 && fam.specs.size() < a.images)
    throw InputError("--images " + std::to_string(a.images) + ": " + a.family + " draws only " +
                     std::to_string(fam.specs.size()) + " members");
  if (fam.specs.size() < 2)
    throw InputError("--family " + a.family + ": " + std::to_string(fam.specs.size()) +
                     " member(s); a controller needs at least 2 images");
  if (!a.quiet)
    std::fprintf(stderr, "train-controller: %zu members of %s (family seed %llu), rendering...\n", fam.specs.size(),
                 a.family.c_str(), static_cast<unsigned long long>(fam.seed));
  const std::vector<std::vector<float>> images = workflows::render_all_for_model(model, a.model, fam.specs);

  const auto tl = std::chrono::steady_clock::now();
  const std::vector<sg::ControllerLabel> labels = sg::label_images(
      images, fam.specs, req, [&model](const std::vector<float>& img) { return sg::model_evaluator(model, img); });
  const double label_wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - tl).count();
  std::size_t feasible = 0;
  for (const auto& l : labels) feasible += l.feasible ? 1 : 0;
  if (!a.quiet)
    std::fprintf(stderr, "train-controller: labelled %zu images (%d x %d sweep + refinement) in %.1f s; %zu feasible\n",
                 labels.size(), req.grid, req.grid, label_wall_s, feasible);

  sg::ControllerTrainConfig cfg;
  cfg.seed = a.seed;
  cfg.epochs = a.epochs;
  cfg.batch = a.batch;
  cfg.learning_rate = a.learning_rate;
  cfg.validation = a.validation;
  const int every = std::max(1, a.epochs / 10);
  if (!a.quiet)
    cfg.on_epoch = [every, &a](const sg::EpochRecord& e, bool best) {
      if (e.epoch % every == 0 || e.epoch == 1 || e.epoch == a.epochs)
        std::fprintf(stderr, "epoch %5d/%d  train %.4e  validation %.4e%s  %.1f s\n", e.epoch, a.epochs, e.train_loss,
                     e.validation_loss, best ? " *" : "", e.wall_s);
    };
  sg::Controller c = sg::fit_controller(images, labels, req, model.image_height(), model.image_width(), cfg);
  c.fov_m = model.fov_m;
  sg::ControllerRecord& r = c.record;
  r.model_file = a.model;
  r.model_sha256 = sg::sha256_file(a.model);
  r.family_file = a.family;
  r.family_sha256 = fam.sha256;
  r.family_seed = fam.seed;
  r.label_wall_s = label_wall_s;
  c.save(a.out);
  if (!a.onnx.empty()) sg::write_controller_onnx(c, a.onnx);

  // How well it fits its own labels: the mean |difference| over the validation images, in each knob's units.
  double dp = 0, ds = 0;
  for (std::int64_t i : r.validation) {
    const sg::Setting s = c.predict(images[static_cast<std::size_t>(i)].data());
    dp += std::abs(s.phase_deg - labels[static_cast<std::size_t>(i)].setting.phase_deg);
    ds += std::abs(s.solenoid - labels[static_cast<std::size_t>(i)].setting.solenoid);
  }
  const double nv = std::max<double>(1.0, double(r.validation.size()));
  std::printf(
      "photoinj train-controller: wrote %s%s%s: %zu images (%zu infeasible, skipped), %zu train, %zu validation; "
      "best validation loss %.4e at epoch %d of %d; validation mean |error| %.3g deg, %.3g solenoid; labels %.1f s, "
      "fit %.1f s, total %.1f s\n",
      a.out.c_str(), a.onnx.empty() ? "" : " and ", a.onnx.c_str(), r.images, r.skipped, r.train.size(),
      r.validation.size(), r.best_validation_loss, r.best_epoch, r.epochs, dp / nv, ds / nv, r.label_wall_s,
      r.fit_wall_s, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
}

void setup(CLI::App& root) {
  auto a = std::make_shared<TrainControllerArgs>();
  CLI::App* cmd = root.add_subcommand(
      "train-controller",
      "Train the neural controller: for each member of a scan file's [laser_family], the surrogate's optimum of "
      "the objective under the constraints (the search of `optimize`, bounds the model's training domain) is the "
      "label, and a small CNN is fitted to give it from the laser image alone (docs/optimize.md, \"The neural "
      "controller\"). Deterministic for a seed, for any thread count.");
  cmd->add_option("--model", a->model, "Surrogate model file (photoinj train --out)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--family", a->family, "Scan file with a [laser_family] table: its members are the images")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--objective", a->objective, "min:KEY or max:KEY[@SCREEN], as optimize takes it")->required();
  cmd->add_option("--constraint", a->constraints, "KEY>=V or KEY<=V (repeatable), as optimize takes it");
  cmd->add_option("--constraint-sigmas", a->constraint_sigmas,
                  "Test constraints on mean -/+ K x the calibrated uncertainty (default 0)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--images", a->images,
                  "Family members to use: the first N (default: the file's count; more extends a grid scan's "
                  "family, each member depending only on its seed and index)")
      ->check(CLI::Range(2, 100000));
  cmd->add_option("--family-seed", a->family_seed, "Draw the family with this seed instead of the file's")
      ->check(photoinj::cli::unsigned_integer(std::numeric_limits<std::int64_t>::max()));
  cmd->add_option("--grid", a->grid, "Sweep points per axis of each image's search (default 51)")
      ->check(CLI::Range(2, 2001));
  cmd->add_option("--epochs", a->epochs, "Epochs of Adam (default 300; the best validation epoch is kept)")
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--batch", a->batch, "Images per mini-batch (default 16)")->check(CLI::Range(1, 100000));
  cmd->add_option("--learning-rate", a->learning_rate, "Adam's step size (default 1e-3)")->check(CLI::PositiveNumber);
  cmd->add_option("--validation", a->validation, "Share of the labelled images held out for validation (default 0.2)")
      ->check(CLI::Range(0.0, 0.9));
  cmd->add_option("--seed", a->seed, "Seed of the weights, the validation split and the shuffling (default 1)")
      ->check(photoinj::cli::unsigned_integer(std::numeric_limits<std::int64_t>::max()));
  cmd->add_option("--out", a->out, "Controller file to write (HDF5, written beside and renamed)")->required();
  cmd->add_option("--onnx", a->onnx, "Also write the controller's network as ONNX (input image, output settings)");
  cmd->add_flag("-q,--quiet", a->quiet, "No progress on stderr");
  cmd->callback([a, cmd] { run(*a, *cmd); });
}

static photoinj::cli::Registration reg(85, &setup);

}  // namespace
