#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// A trained surrogate: the network, its input and output normalization, and the record of how it was trained.
// Saved as HDF5 (layout in docs/surrogate.md, "Model file"), exported to ONNX by onnx.hpp.
//
// Inference runs the float network (the precision it was trained in); normalization and de-standardization are
// done in double.

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "photoinj/surrogate/calibration.hpp"
#include "photoinj/surrogate/dataset.hpp"
#include "photoinj/surrogate/domain.hpp"
#include "photoinj/surrogate/network.hpp"

namespace photoinj::surrogate {

/// Input normalization (inputs -> what the network sees) and output standardization (targets are
/// (value - mean) / std over the training set; the network predicts those).
struct Normalization {
  double image_mean = 0.0, image_std = 1.0;                   ///< over every pixel of the training points' images
  std::array<double, 2> scalar_mean{0, 0}, scalar_std{1, 1};  ///< phase_deg, solenoid over the training points
  /// Whether the network has two more scalar inputs, the image's rms widths x, y (image_rms_widths_px, px), normalized
  /// by moment_mean / moment_std over the training points (TrainConfig::Model::image_moments).
  bool image_moments = false;
  std::array<double, 2> moment_mean{0, 0}, moment_std{1, 1};
  /// Scalar inputs of the network: 2, or 4 with the image moments.
  int n_scalar_inputs() const { return image_moments ? 4 : 2; }
  /// The beam parameters the network predicts, in the order of its outputs (TrainConfig::Targets::outputs).
  std::vector<std::string> output_keys = default_output_keys();
  std::size_t n_outputs() const { return output_keys.size(); }
  /// Per output, over the training points.
  std::vector<double> output_mean = std::vector<double>(default_output_keys().size(), 0.0);
  std::vector<double> output_std = std::vector<double>(default_output_keys().size(), 1.0);
  /// Outputs learned as ln(value) (TrainConfig::Targets::log): output_mean / output_std are then those of
  /// ln(value), and the prediction exp(mean + std * y) is positive whatever the network says.
  std::vector<bool> log_output = std::vector<bool>(default_output_keys().size(), false);
  /// Sets the outputs to `keys` with zero means, unit scales and linear learning.
  void set_outputs(const std::vector<std::string>& keys) {
    output_keys = keys;
    output_mean.assign(keys.size(), 0.0);
    output_std.assign(keys.size(), 1.0);
    log_output.assign(keys.size(), false);
  }
  /// The network's target for output k: (value or ln(value) - mean) / std.
  double standardized_output(std::size_t k, double value) const {
    return ((log_output[k] ? std::log(value) : value) - output_mean[k]) / output_std[k];
  }
  /// Output k in physical units from the network's standardized value y.
  double physical_output(std::size_t k, double y) const {
    const double v = output_mean[k] + output_std[k] * y;
    return log_output[k] ? std::exp(v) : v;
  }
  bool operator==(const Normalization&) const = default;
};

struct EpochRecord {
  int epoch = 0;          ///< 1-based, over all stages
  std::string optimizer;  ///< "adadelta" or "adam"
  double learning_rate = 0;
  double train_loss = 0;       ///< mean of the mini-batch losses during the epoch (TrainConfig::loss on standardized
                               ///< outputs: MSE by default)
  double validation_loss = 0;  ///< after the epoch (NaN without a validation split)
  double wall_s = 0;           ///< since training started
  bool operator==(const EpochRecord&) const = default;
};

/// How one further member of a deep ensemble was trained (members 1..K-1; member 0's record is the
/// TrainingRecord's own seed, log, best_epoch, best_validation_loss and wall_s).
struct MemberRecord {
  std::uint64_t seed = 0;  ///< of its weights and shuffling (member_seed); the splits are the ensemble's
  std::vector<EpochRecord> log;
  int best_epoch = 0;
  double best_validation_loss = 0;
  double wall_s = 0;  ///< its own training time
  bool operator==(const MemberRecord&) const = default;
};

/// How the model was made.
struct TrainingRecord {
  std::string data_file;    ///< the dataset path as given
  std::string data_sha256;  ///< SHA-256 of the dataset file's bytes
  std::string screen;
  std::uint64_t seed = 0;
  std::string config_toml;  ///< the resolved TrainConfig
  std::string init_from;    ///< path of the model it started from ("" if none)
  std::string init_from_sha256;
  std::string photoinj_version;  ///< of the code that trained it
  double transmission_min = 0.2, particles_ref = 0;
  std::vector<std::string> lasers;                    ///< the dataset's /lasers
  std::vector<std::int64_t> train, validation, test;  ///< point indices into the dataset
  std::vector<std::int64_t> test_lasers;              ///< laser indices held out for the test split
  /// The ranges of the training split's inputs (domain.hpp); unknown for a model saved before they were recorded.
  TrainingDomain domain;
  std::vector<EpochRecord> log;
  int best_epoch = 0;
  double best_validation_loss = 0;
  double wall_s = 0;                  ///< member 0's training time (all members: total_wall_s())
  std::vector<MemberRecord> members;  ///< members 1..K-1 of an ensemble; empty for a single network
  double total_wall_s() const {
    double t = wall_s;
    for (const MemberRecord& m : members) t += m.wall_s;
    return t;
  }
};

/// One prediction of the model's beam parameters (Model::output_keys, in that order) in physical units: the ensemble
/// mean and the spread (sample standard deviation over the members, ddof 1; 0 for a single network), a measure of the
/// model's uncertainty where the members disagree (they agree where the training data pins them down). `uncertainty` is
/// the calibrated one (SpreadCalibration: calibration.scale * spread, same units), NaN when the model is not calibrated
/// (a single network, or an ensemble trained before calibration or without enough validation points).
struct Prediction {
  /// The beam parameters of mean, spread and uncertainty, in order (the model's output keys); shared by every
  /// prediction of one batch. A default Prediction is of the paper's eight, all zero.
  std::shared_ptr<const std::vector<std::string>> keys = default_keys();
  std::vector<double> mean = std::vector<double>(keys->size(), 0.0), spread = mean, uncertainty = mean;

  Prediction() = default;
  /// Zeros for the beam parameters `k`.
  explicit Prediction(std::shared_ptr<const std::vector<std::string>> k)
      : keys(std::move(k)), mean(keys->size(), 0.0), spread(mean), uncertainty(mean) {}
  /// The position of `key` in keys, or keys->size() when the prediction does not hold it.
  std::size_t index(const std::string& key) const { return key_index(*keys, key); }
  /// default_output_keys(), shared.
  static const std::shared_ptr<const std::vector<std::string>>& default_keys();
};

/// A trained surrogate: one network, or a deep ensemble of K networks of one architecture sharing one
/// normalization (TrainConfig::ensemble), whose prediction is the members' mean.
class Model {
 public:
  Model(Architecture arch, Normalization norm);

  const Architecture& architecture() const { return nets_.front().architecture(); }
  const Normalization& normalization() const { return norm_; }
  Normalization& normalization() { return norm_; }
  /// Parameters of member 0 in double (the saved values; exact images of the float network's).
  Vec<double> params() const { return nets_.front().params().cast<double>(); }
  void set_params(const Vec<double>& p);
  /// Member 0 (the only one of a single-network model).
  const Network<float>& network() const { return nets_.front(); }
  Network<float>& network() { return nets_.front(); }
  std::size_t n_members() const { return nets_.size(); }
  const Network<float>& member(std::size_t k) const { return nets_.at(k); }
  Network<float>& member(std::size_t k) { return nets_.at(k); }
  /// Appends a member of the same architecture (weights zero until set) and returns it.
  Network<float>& add_member();
  /// Member k (0..n_members()-1) as a single-network model of its own: the same normalization, splits and
  /// dataset record, with member k's weights and its own training record (seed, log, best epoch, wall time).
  /// What `evaluate --member K` reports, to compare one network with the ensemble's mean.
  /// Throws Error if k is out of range.
  Model member_model(std::size_t k) const;

  /// The beam parameters it predicts, in order (Normalization::output_keys).
  const std::vector<std::string>& output_keys() const { return norm_.output_keys; }
  std::size_t n_outputs() const { return norm_.output_keys.size(); }
  /// The position of `key` among output_keys(), or n_outputs() when the model does not predict it.
  std::size_t output_index(const std::string& key) const { return key_index(norm_.output_keys, key); }
  /// Throws InputError naming the dataset's path when it was not read with the model's output keys
  /// (Dataset::read(path, screen, model.output_keys())): its labels would not line up with the predictions.
  void check_outputs(const Dataset& data) const;

  int image_height() const { return architecture().input.h; }
  int image_width() const { return architecture().input.w; }
  /// The dataset's virtual-cathode image field of view (full width, m); 0 if the dataset did not record it.
  double fov_m = 0.0;
  /// The training dataset's energy window (Dataset::energy_window): root attribute `energy_window`, 0 when absent.
  double energy_window = 0.0;
  TrainingRecord record;
  /// The ensemble spread's calibration (calibration.hpp); not fitted() for a single network or an uncalibrated
  /// ensemble. Saved as /calibration in the model file.
  SpreadCalibration calibration;
  /// Throws InputError naming the dataset's path when its images are not the model's size.
  void check_image_size(const Dataset& data) const;
  /// Whether a dataset file of this SHA-256 is the one the model was trained on (its stored splits apply to it).
  bool trained_on(const std::string& data_sha256) const {
    return !record.data_sha256.empty() && record.data_sha256 == data_sha256;
  }
  /// Whether predictions carry a calibrated uncertainty.
  bool calibrated() const { return n_members() > 1 && calibration.fitted(); }

  /// Whether labels made with `data_window` are the quantity this model predicts (the same energy window).
  bool same_energy_window(double data_window) const { return std::abs(data_window - energy_window) <= 1e-12; }
  /// Throws InputError naming `model_path`, `data_what` and both windows when `data_window` differs from the
  /// model's: its labels would be another quantity (e.g. whole-beam emittances against energy-windowed ones).
  void check_energy_window(double data_window, const std::string& model_path, const std::string& data_what) const;

  /// Normalized network inputs of one point: image pixels (image_height*image_width), and the scalars
  /// (Normalization::n_scalar_inputs(): phase, solenoid, and the image's rms widths when the model has them).
  void normalize_image(const float* image, float* out) const;
  void normalize_scalars(const float* image, double phase_deg, double solenoid, float* out) const;

  /// The beam parameters (output_keys()) in physical units (the ensemble mean) for one image and setting.
  std::vector<double> predict(const float* image, double phase_deg, double solenoid) const;
  /// B points: images[b] points at an image (image_height*image_width floats); out is B rows of n_outputs().
  std::vector<std::vector<double>> predict(const std::vector<const float*>& images,
                                           const std::vector<double>& phase_deg,
                                           const std::vector<double>& solenoid) const;
  /// The same with the members' spread. The mean is bitwise what predict() returns.
  std::vector<Prediction> predict_with_spread(const std::vector<const float*>& images,
                                              const std::vector<double>& phase_deg,
                                              const std::vector<double>& solenoid) const;

  /// One image prepared for many settings (an optimizer's sweep and its refinement): the normalized image and each
  /// member's image features (Network::image_features) computed once; predict_with_spread then runs only the layers
  /// that see the settings, with the same bits as Model::predict_with_spread for that image. Keeps a reference to
  /// the model, which must outlive it.
  class ImageSweep {
   public:
    ImageSweep(const Model& model, const float* image);
    std::vector<Prediction> predict_with_spread(const std::vector<double>& phase_deg,
                                                const std::vector<double>& solenoid) const;

   private:
    const Model* model_;
    std::vector<float> image_;          ///< the raw image (the scalars' image moments are taken from it)
    std::vector<Mat<float>> features_;  ///< per member
  };
  /// Writes the model file (HDF5) atomically (photoinj/common/output.hpp): beside the target, every write and the
  /// close checked, fsync'd and renamed over it, so that a failure (a full disk) or a kill leaves the previous file.
  /// Throws naming the path.
  void save(const std::string& path) const;
  /// Reads a model file; a file that is not one (or is damaged) is an InputError naming it and what is wrong.
  static Model load(const std::string& path);

 private:
  void save_to(const std::string& path, std::int64_t format_version) const;  ///< the file's contents, checked
  /// The ensemble's mean, spread and calibrated uncertainty from each member's standardized outputs [n_outputs x B].
  std::vector<Prediction> combine_members(const std::vector<Mat<float>>& member_outputs) const;
  std::vector<Network<float>> nets_;  ///< the members; never empty
  Normalization norm_;
};

/// Fits the calibration of an ensemble's spread (calibration.hpp) on the given points of `data` (point indices;
/// the model's predictions against the dataset's labels, read with the model's output keys), one factor per output, and
/// returns it with `split` as its record of which points they were. Throws InputError for a single network, a dataset
/// whose images are not the model's size, or too few points (min_calibration_points).
SpreadCalibration fit_spread_calibration(const Model& model, const Dataset& data,
                                         const std::vector<std::size_t>& points, const std::string& split,
                                         double coverage = kTwoSigmaCoverage);

/// SHA-256 of a file's bytes, as 64 lowercase hex digits (FIPS 180-4). Throws InputError if unreadable.
std::string sha256_file(const std::string& path);
std::string sha256_hex(const void* data, std::size_t size);

}  // namespace photoinj::surrogate
