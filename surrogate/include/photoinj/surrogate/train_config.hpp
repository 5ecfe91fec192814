#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Every setting of `photoinj train`, with its default, parsed in one place from an optional TOML file
// (`--config TRAIN.toml`; unknown keys are errors that name file, line and key). docs/surrogate.md lists them.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "photoinj/surrogate/dataset.hpp"
#include "photoinj/surrogate/network.hpp"
#include "photoinj/surrogate/optimizer.hpp"

namespace photoinj::surrogate {

/// A split size: an integer count of points, a fraction of the points available, or "the rest".
struct SplitSize {
  enum class Kind { Count, Fraction, Rest } kind = Kind::Rest;
  double value = 0;
  static SplitSize count(std::size_t n) { return {Kind::Count, static_cast<double>(n)}; }
  static SplitSize fraction(double f) { return {Kind::Fraction, f}; }
  static SplitSize rest() { return {Kind::Rest, 0}; }
  std::string str() const;
};

struct TrainConfig {
  std::uint64_t seed = 1;  ///< weights, shuffling and the random validation split
  int epochs = 1000;       ///< maximum epochs over all optimizer stages
  int batch_size = 32;     ///< mini-batch size
  int patience = 150;      ///< early stopping: epochs without a new best validation loss
  int log_every = 10;      ///< progress line every this many epochs (0: none)
  /// Networks in the deep ensemble (Lakshminarayanan, Pritzel and Blundell, NeurIPS 2017): this many networks,
  /// each from its own initialization and shuffling (member_seed) on the same splits and normalization, each with
  /// its own early stopping; the model predicts their mean and reports their spread. 1: a single network.
  int ensemble = 1;

  struct Data {
    /// Keep points with n_particles >= this fraction of the particles launched; negative (the default): the
    /// dataset's `min_transmission` attribute, 0.2 (the paper's) when it has none.
    double transmission_min = -1.0;
    std::int64_t particles = 0;  ///< the scan's particle count; 0: from the dataset's config attribute
  } data;

  struct Split {
    SplitSize train = SplitSize::rest();                ///< of the points not held out for test
    SplitSize validation = SplitSize::fraction(0.125);  ///< the paper's gun ratio, 200 of 1595
    /// "auto": for each laser kind (tophat, gaussian, image) with >= 3 distributions, hold out the one of median
    /// rms image size; "none"; or "list" with test_lasers / test_laser_specs.
    std::string test = "auto";
    std::vector<std::int64_t> test_lasers;      ///< laser indices (with test = "list")
    std::vector<std::string> test_laser_specs;  ///< or laser specs as in /lasers
  } split;

  struct Model {
    /// Average-pooling factor applied to the image before the first conv; 0: automatic, the largest power of two
    /// that divides the image size and leaves at least 32 pixels (64 -> 2, 32 -> 1, 128 -> 4).
    int input_pool = 0;
    PaperNetOptions net;  ///< conv filters/kernels/strides, padding, pooling, dense widths (the paper's by default)
    /// Also give the dense layers the image's rms width in x and in y (image_rms_widths_px) as two more scalar inputs
    /// beside phase and solenoid, bypassing the convolutions. Not the paper's (false): a feature that pins down
    /// how the beam depends on the spot size where the training images are few (docs/surrogate.md, "Image
    /// moments"). With --init-from, the starting model's choice is kept.
    bool image_moments = false;
  } model;

  /// The training loss on the standardized outputs, also the validation loss that early stopping watches
  /// (Loss): kind = "mse" (the default, the paper's) or "huber" with huber_delta in standard deviations.
  Loss loss;

  struct Targets {
    /// The beam parameters the network predicts, in order (trainable_output_keys names): the paper's eight by
    /// default (default_output_keys); e.g. the centroid mean_x_m, mean_y_m, mean_xp_rad, mean_yp_rad for beam
    /// alignment. A model of other outputs than the eight is written as model format version 3.
    std::vector<std::string> outputs = default_output_keys();
    /// Beam parameters (among `outputs`) learned as ln(value): positive quantities spanning decades (the
    /// emittances and beta functions at CC2: 3-120 um, 1-260 m), whose linear prediction can go negative near a
    /// minimum. The loss then weighs relative errors. Empty (the default, the paper's): all linear.
    std::vector<std::string> log;
    /// Per output (in the order of `outputs`): whether it is learned as ln(value).
    std::vector<bool> log_flags() const;
  } targets;

  /// Mixup (Zhang, Cisse, Dauphin and Lopez-Paz, ICLR 2018) across laser distributions at one setting: each
  /// training sample is, with probability `mixup`, replaced by lam * (its image, targets) + (1 - lam) * (those of a
  /// training point at the same phase and solenoid from another distribution), lam ~ Beta(mixup_alpha,
  /// mixup_alpha), drawn anew every epoch. The settings are the same, so the network is taught to vary linearly
  /// between distributions where the data has only a few (docs/surrogate.md, "Mixup"). 0 (the default): off.
  ///
  /// Quarter turns (`quarter_turn`): the beamline is axisymmetric (TM010 cavity maps, solenoids, round apertures,
  /// a space-charge grid square in x and y), so a beam launched from the cathode image turned by 90 degrees about
  /// the axis arrives turned by 90 degrees: its x and y parameters exchange (quarter_turn_outputs). With
  /// probability `quarter_turn` a training sample (after any mixup, partner included) is replaced by that turned
  /// image with the exchanged targets, drawn anew every epoch from its own random stream. This teaches the network
  /// a symmetry of the physics and shows it every label twice, once per plane (docs/surrogate.md, "Quarter
  /// turns"). Needs square images. 0 (the default): off.
  struct Augment {
    double mixup = 0.0;         ///< probability in [0, 1]
    double mixup_alpha = 1.0;   ///< Beta parameter, > 0 (1: lam uniform)
    double quarter_turn = 0.0;  ///< probability in [0, 1]
  } augment;

  struct Optimizer {
    std::string schedule = "adadelta+adam";  ///< "adadelta+adam" (the paper's), "adam" or "adadelta"
    double adadelta_fraction = 0.25;         ///< share of `epochs` for the ADADELTA stage of "adadelta+adam"
    AdadeltaSettings adadelta;
    AdamSettings adam;
    /// Adam stage: multiply the learning rate by lr_decay_factor after lr_decay_patience epochs without a new best
    /// validation loss (0 disables), never below min_lr.
    double lr_decay_factor = 0.5;
    int lr_decay_patience = 40;
    double min_lr = 1e-5;
  } optimizer;

  /// Parses a TOML file; every key optional, unknown keys rejected.
  static TrainConfig parse_file(const std::string& path);
  static TrainConfig parse_string(const std::string& text, const std::string& source_name);
  /// The resolved settings as TOML (what parse_string reads back to the same config); kept in the model file.
  std::string to_toml() const;
};

/// The seed of ensemble member k's weights and shuffling: `seed` itself for k = 0 (so a one-member ensemble is
/// the single network of that seed), the first draw of Rng(seed, stream 1000 + k) otherwise. The splits always use
/// `seed`.
std::uint64_t member_seed(std::uint64_t seed, int k);

/// The input pooling factor for an image of `size` pixels given the config value (0 = automatic).
int resolve_input_pool(int configured, int height, int width);

}  // namespace photoinj::surrogate
