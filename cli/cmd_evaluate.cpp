// SPDX-License-Identifier: GPL-3.0-or-later
// `photoinj evaluate --model MODEL.h5 --data DATA.h5 [--range-of DATA.h5] [--member K] [--json]
// [--points-out FILE.csv]`: the paper's Tables 2 and 3 for a model, and optionally every point's prediction.
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>

#include "command.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/output.hpp"
#include "photoinj/surrogate/evaluate.hpp"

namespace {

struct EvaluateArgs {
  std::string model, data;
  std::string range_of;  ///< dataset the ranges of "% of range" come from; "" = --data
  bool json = false;
  std::string points_out;  ///< CSV of every evaluated point (format_points_csv); "" = none
  int member = -1;         ///< -1: the whole model (an ensemble's mean); k: member k alone
};

void run(const EvaluateArgs& a) {
  using namespace photoinj::surrogate;
  // Before any work: --points-out is none of the inputs and a regular file or absent.
  photoinj::refuse_overwriting_inputs({"--points-out", a.points_out},
                                      {{"--model", a.model}, {"--data", a.data}, {"--range-of", a.range_of}});
  const Model loaded = Model::load(a.model);
  if (a.member >= static_cast<int>(loaded.n_members()))
    throw photoinj::InputError(a.model + ": --member " + std::to_string(a.member) + ": the model has " +
                               std::to_string(loaded.n_members()) + " member(s), 0.." +
                               std::to_string(loaded.n_members() - 1));
  const Model model = a.member >= 0 ? loaded.member_model(static_cast<std::size_t>(a.member)) : loaded;
  const Dataset data = Dataset::read(a.data, model.record.screen, model.output_keys());
  model.check_energy_window(data.energy_window, a.model, a.data);
  std::optional<Dataset> range_data;
  RangeSource range;
  if (!a.range_of.empty()) {
    range_data = Dataset::read(a.range_of, model.record.screen, model.output_keys());
    model.check_energy_window(range_data->energy_window, a.model, a.range_of);
    range = {&*range_data, sha256_file(a.range_of)};
  }
  Evaluation e = evaluate(model, data, sha256_file(a.data), range);
  e.model_path = a.model;
  if (!a.points_out.empty()) photoinj::write_text_atomically(a.points_out, format_points_csv(e, data), "--points-out");
  // The table carries the note in its header; the JSON carries it as a key, and a reader of the JSON on a terminal
  // sees it on stderr as well.
  if (a.json) {
    if (!e.note.empty()) std::fprintf(stderr, "evaluate: note: %s\n", e.note.c_str());
    std::cout << to_json(e).dump(2) << "\n";
  } else {
    std::cout << format_tables(e);
  }
}

void setup(CLI::App& root) {
  auto a = std::make_shared<EvaluateArgs>();
  CLI::App* cmd = root.add_subcommand(
      "evaluate",
      "Print the paper's Tables 2 and 3 for a model: for each beam parameter, the mean absolute error (MAE) and the "
      "standard deviation of the absolute error (STD) on the training, validation and test points, in physical "
      "units and as % of the parameter's range over the points that pass the filter. On another dataset than the "
      "training one, every point that passes the filter counts as test.");
  cmd->add_option("--model", a->model, "Model file (photoinj train --out)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--data", a->data, "Dataset file")->required()->check(CLI::ExistingFile);
  cmd->add_flag("--json", a->json, "One JSON object on stdout (docs/formats.md)");
  cmd->add_option("--member", a->member,
                  "Evaluate member K (0-based) of a deep ensemble alone, on the ensemble's splits (default: the "
                  "ensemble's mean)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--points-out", a->points_out,
                  "Also write every evaluated point (split, index, laser, phase, solenoid, transmission, and per "
                  "parameter the label, the prediction and the ensemble spread) as CSV to this file (written beside "
                  "and renamed; never --model, --data or --range-of)");
  cmd->add_option("--range-of", a->range_of,
                  "Take each parameter's range (for % of range) over the filtered points of this dataset instead of "
                  "--data: the training dataset, when --data is a test set of new distributions, so that test and "
                  "validation % are of the same range")
      ->check(CLI::ExistingFile);
  cmd->callback([a] { run(*a); });
}

static photoinj::cli::Registration reg(81, &setup);

}  // namespace
