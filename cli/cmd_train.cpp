// SPDX-License-Identifier: GPL-3.0-or-later
// `photoinj train --data DATA.h5 --screen NAME --out MODEL.h5 [--epochs N] [--init-from MODEL.h5]
//                 [--onnx FILE.onnx] [--seed K] [--ensemble K] [--config TRAIN.toml] [--resume]`: trains the CNN
// surrogate (docs/surrogate.md). An ensemble keeps its finished members in OUT.partial.h5 while it trains.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>

#include "command.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/output.hpp"
#include "photoinj/surrogate/onnx.hpp"
#include "photoinj/surrogate/trainer.hpp"

namespace {

struct TrainArgs {
  std::string data, screen, out, init_from, onnx, config;
  int epochs = 0, ensemble = 0;
  std::int64_t seed = 0;
  bool quiet = false;
  bool resume = false;
};

/// Where an ensemble's finished members are kept while the others train (removed once OUT is written).
std::string checkpoint_path(const std::string& out) { return out + ".partial.h5"; }

void run(const TrainArgs& a, const CLI::App& cmd) {
  using namespace photoinj::surrogate;
  // Before any work: no output names an input or another output (after resolving links), and each is a regular
  // file or absent in an existing folder.
  const std::vector<photoinj::NamedPath> inputs{
      {"--data", a.data}, {"--init-from", a.init_from}, {"--config", a.config}};
  photoinj::refuse_overwriting_inputs({"--out", a.out}, inputs);
  photoinj::refuse_overwriting_inputs({"the checkpoint of --out", checkpoint_path(a.out)}, inputs);
  if (!a.onnx.empty()) {
    std::vector<photoinj::NamedPath> taken = inputs;
    taken.push_back({"--out", a.out});
    taken.push_back({"the checkpoint of --out", checkpoint_path(a.out)});
    photoinj::refuse_overwriting_inputs({"--onnx", a.onnx}, taken);
  }
  TrainInputs in;
  in.config = a.config.empty() ? TrainConfig{} : TrainConfig::parse_file(a.config);
  if (cmd.count("--epochs")) in.config.epochs = a.epochs;
  if (cmd.count("--seed")) in.config.seed = static_cast<std::uint64_t>(a.seed);
  if (cmd.count("--ensemble")) in.config.ensemble = a.ensemble;
  const Dataset data = Dataset::read(a.data, a.screen, in.config.targets.outputs);
  in.data = &data;
  in.data_sha256 = sha256_file(a.data);
  std::optional<Model> init;
  if (!a.init_from.empty()) {
    init = Model::load(a.init_from);
    in.init = &*init;
    in.init_path = a.init_from;
    in.init_sha256 = sha256_file(a.init_from);
  }
  const bool verbose = photoinj::cli::global().verbose;
  const int every = in.config.log_every;
  if (!a.quiet) {
    in.on_info = [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); };
    in.on_member = [](int k, int K, std::uint64_t seed) {
      std::fprintf(stderr, "ensemble member %d/%d (seed %llu)\n", k + 1, K, static_cast<unsigned long long>(seed));
    };
    in.on_epoch = [every, verbose, total = in.config.epochs](const EpochRecord& e, bool best) {
      if (!verbose && (every == 0 || e.epoch % every != 0) && e.epoch != 1) return;
      std::fprintf(stderr, "epoch %5d/%d  %-8s lr %.2e  train %.4e  validation %.4e%s  %.1f s\n", e.epoch, total,
                   e.optimizer.c_str(), e.learning_rate, e.train_loss, e.validation_loss, best ? " *" : "  ", e.wall_s);
    };
  }
  // An ensemble of K trains for K times one network's time: each finished member is saved (written beside and
  // renamed, so that an interruption leaves the previous checkpoint whole), and --resume takes them back.
  const std::string checkpoint = checkpoint_path(a.out);
  // The temporaries a killed run left of its checkpoint (those of --out go when --out is written).
  photoinj::remove_stale_temporaries(checkpoint);
  std::optional<Model> resume_from;
  if (a.resume && std::filesystem::exists(checkpoint)) {
    resume_from = Model::load(checkpoint);
    in.resume = &*resume_from;
    in.resume_path = checkpoint;
    if (!a.quiet)
      std::fprintf(stderr, "resume: %zu finished member(s) in %s\n", resume_from->n_members(), checkpoint.c_str());
  } else if (a.resume && !a.quiet) {
    std::fprintf(stderr, "resume: no %s, training every member\n", checkpoint.c_str());
  }
  if (in.config.ensemble > 1)
    in.on_member_done = [&checkpoint](const Model& finished) { finished.save(checkpoint); };  // atomic
  const Model model = train(in);
  model.save(a.out);
  std::error_code ec;
  std::filesystem::remove(checkpoint, ec);
  if (!a.onnx.empty()) write_onnx(model, a.onnx);
  const auto& r = model.record;
  std::string members;
  if (!r.members.empty()) {
    members = "; " + std::to_string(r.members.size() + 1) + " members, best epochs " + std::to_string(r.best_epoch);
    for (const auto& m : r.members) members += " " + std::to_string(m.best_epoch);
  }
  std::printf(
      "photoinj train: wrote %s%s%s: %zu epochs in %.1f s, best %s loss %.4e at epoch %d%s; %zu train, %zu "
      "validation, %zu test points\n",
      a.out.c_str(), a.onnx.empty() ? "" : " and ", a.onnx.c_str(), r.log.size(), r.total_wall_s(),
      r.validation.empty() ? "training" : "validation", r.best_validation_loss, r.best_epoch, members.c_str(),
      r.train.size(), r.validation.size(), r.test.size());
}

void setup(CLI::App& root) {
  auto a = std::make_shared<TrainArgs>();
  CLI::App* cmd = root.add_subcommand(
      "train",
      "Train the CNN surrogate (the paper's network: conv 16@5x5, 16@3x3, 10@3x3, dense 150, 70, 8) on one screen "
      "of a scan dataset: points filtered by transmission, whole laser distributions held out for test, a random "
      "validation split, ADADELTA then Adam with early stopping. Deterministic for a seed, for any thread count. "
      "Settings: --config (docs/surrogate.md).");
  cmd->add_option("--data", a->data, "Dataset file (photoinj scan --out)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--screen", a->screen, "Screen whose beam parameters to learn (a group of /outputs)")->required();
  cmd->add_option("--out", a->out,
                  "Model file to write (HDF5; written beside and renamed, so that a failed or interrupted run leaves "
                  "an earlier model there whole; never --data, --init-from or --config)")
      ->required();
  cmd->add_option("--epochs", a->epochs, "Maximum epochs over all optimizer stages (default 1000)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--init-from", a->init_from,
                  "Start from this model's weights and architecture (transfer, e.g. "
                  "the gun model to start the CC2 model)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--onnx", a->onnx,
                  "Also write the network as ONNX (opset 13, batch 1; written beside and renamed, never an input or "
                  "--out)");
  cmd->add_option("--seed", a->seed, "Seed of the weights, shuffling and validation split (default 1)")
      ->check(photoinj::cli::unsigned_integer(std::numeric_limits<std::int64_t>::max()));
  cmd->add_option("--ensemble", a->ensemble,
                  "Train a deep ensemble of K networks (own seeds, same splits); "
                  "predictions are their mean, with their spread (default 1)")
      ->check(CLI::Range(1, 64));
  cmd->add_option("--config", a->config, "Training settings (TOML; unknown keys are errors)")->check(CLI::ExistingFile);
  cmd->add_flag("-q,--quiet", a->quiet, "No progress on stderr");
  cmd->add_flag("--resume", a->resume,
                "Continue an interrupted ensemble: take the finished members from OUT.partial.h5 (written after "
                "each member) and train the rest; the result equals an uninterrupted run's");
  cmd->callback([a, cmd] { run(*a, *cmd); });
}

static photoinj::cli::Registration reg(80, &setup);

}  // namespace
