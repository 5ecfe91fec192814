#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Training a surrogate on one screen of a scan dataset (docs/surrogate.md, "Training recipe"):
//   filter (status 1, finite, transmission) -> test split of whole laser distributions -> random validation split
//   -> normalization over the training points -> mini-batch MSE on standardized outputs with ADADELTA, then Adam
//   (the paper's combination), early stopping on the validation loss, the best epoch's weights kept.
// Deterministic for a seed: the same model, bit for bit, for any number of threads.
// An ensemble (TrainConfig::ensemble = K) repeats the optimization K times on the same splits and normalization,
// member k from its own initialization and shuffling (member_seed); member 0 is the single network of the seed.

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "photoinj/surrogate/dataset.hpp"
#include "photoinj/surrogate/model.hpp"
#include "photoinj/surrogate/train_config.hpp"

namespace photoinj::surrogate {

struct Splits {
  std::vector<std::size_t> train, validation, test;  ///< point indices, ascending
  std::vector<std::size_t> test_lasers;              ///< laser indices held out, ascending
};
/// Splits the filtered points (see TrainConfig::Split). Throws InputError when the sizes asked for do not fit.
Splits make_splits(const Dataset& data, const FilterResult& filtered, const TrainConfig::Split& split,
                   std::uint64_t seed);

/// Normalization of the dataset's outputs (Dataset::output_keys) fitted on the given (training) points: means and
/// standard deviations (population, ddof 0);
/// a standard deviation that is zero (a constant input or output) is replaced by 1.
/// Outputs flagged in `log_output` (one flag per output, or empty: none) are fitted as ln(value) (all must be
/// positive). With `image_moments`, also
/// the rms widths of the points' images (image_rms_widths_px), the network's scalar inputs 3 and 4.
Normalization fit_normalization(const Dataset& data, const std::vector<std::size_t>& points,
                                const std::vector<bool>& log_output = {}, bool image_moments = false);

/// Mixup partners (TrainConfig::Augment): for each point index of `train`, the other training points at the same
/// phase and solenoid (to 1e-6 deg and 1e-9) from another laser distribution; empty for every other index. Indexed
/// by point (size data.n_points()).
std::vector<std::vector<std::size_t>> mixup_partners(const Dataset& data, const std::vector<std::size_t>& train);

struct TrainInputs {
  const Dataset* data = nullptr;
  std::string data_sha256;  ///< of the dataset file (recorded in the model)
  TrainConfig config;
  const Model* init = nullptr;  ///< start from this model's weights and architecture (transfer), or null
  std::string init_path, init_sha256;
  /// Called after every epoch; `best` tells whether this epoch set a new best monitored loss.
  std::function<void(const EpochRecord& epoch, bool best)> on_epoch;
  /// With an ensemble (TrainConfig::ensemble > 1): called before member k of K starts, with its seed.
  std::function<void(int k, int K, std::uint64_t seed)> on_member;
  /// Called once before the first epoch with a one-line description of the data, splits and network.
  std::function<void(const std::string& line)> on_info;
  /// With an ensemble: called after each member but the last, with the model of the members finished so far
  /// (record filled for them): the checkpoint `photoinj train` writes, so that an interrupted ensemble loses only
  /// the member in progress.
  std::function<void(const Model& finished)> on_member_done;
  /// Resume an interrupted ensemble from such a checkpoint: its members are taken as they are, the rest trained.
  /// It must come from this very training (same dataset SHA-256, screen, resolved config, starting model, splits,
  /// architecture and code version), else InputError naming `resume_path`. Each member's training depends only on
  /// its seed and these, so the result equals an uninterrupted run's, bit for bit (but the wall-clock times).
  const Model* resume = nullptr;
  std::string resume_path;
};

/// Trains and returns the model with its TrainingRecord filled in. Throws InputError for unusable data (no point
/// passes the filter, an empty training split, a --init-from model for another image size) and NumericalError if
/// the loss becomes non-finite.
Model train(const TrainInputs& in);

}  // namespace photoinj::surrogate
