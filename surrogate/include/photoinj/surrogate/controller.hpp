#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// The neural controller (docs/optimize.md, "The neural controller"): the seed paper's next step, a network that
// takes the measured laser image (the virtual-cathode image) and gives the gun phase and solenoid strength that the
// surrogate's search would give, in one forward pass instead of a search.
//
// Training is supervised by the search itself: for each training image the label is optimize()'s optimum on the
// surrogate for one request (objective, constraints, bounds); the network (a small CNN of Network<float>, no scalar
// inputs, two outputs) is fitted by Adam on the mean squared error of the standardized labels
// z = (setting - mean) / std, with a random validation split and the best-validation weights kept. Deterministic
// for a seed and for any thread count (the labels are each image's own search; the fit is Network's fixed-slice
// gradient).
//
// Applied, the controller's choice is checked on the surrogate (apply_controller): the predicted beam there with
// its calibrated uncertainty, and an `unsure` flag with its reasons (the image outside the surrogate's training
// domain, the setting outside the controller's bounds, a constraint broken at the choice, the objective's
// uncertainty above a fraction of its value), optionally against a fresh search (the objective's gap).

#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "photoinj/surrogate/model.hpp"
#include "photoinj/surrogate/network.hpp"
#include "photoinj/surrogate/optimize.hpp"

namespace photoinj::surrogate {

/// What the controller's network sees and says: images normalized by one mean and standard deviation over every
/// pixel of the training images; outputs the standardized settings z_k = (x_k - setting_mean_k) / setting_std_k,
/// x = (phase_deg, solenoid), means and standard deviations (ddof 0) over the training labels.
struct ControllerNormalization {
  double image_mean = 0.0, image_std = 1.0;
  std::array<double, 2> setting_mean{0.0, 1.0}, setting_std{1.0, 1.0};
  bool operator==(const ControllerNormalization&) const = default;
};

/// One training image's label: the surrogate's optimum for it, or infeasible (skipped in the fit).
struct ControllerLabel {
  std::string laser;       ///< the spec the image was rendered from ("" for an array given directly)
  bool feasible = false;   ///< the search found a feasible optimum
  Setting setting;         ///< the optimum (meaningful when feasible)
  double objective = 0.0;  ///< the objective's quantity there (physical units; NaN when infeasible)
  /// Field by field, NaN equal to NaN (an infeasible label's setting and objective).
  bool operator==(const ControllerLabel& o) const {
    auto same = [](double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); };
    return laser == o.laser && feasible == o.feasible && same(setting.phase_deg, o.setting.phase_deg) &&
           same(setting.solenoid, o.setting.solenoid) && same(objective, o.objective);
  }
};

/// How the controller was made.
struct ControllerRecord {
  std::string model_file, model_sha256;  ///< the surrogate that labelled the images (path as given, SHA-256)
  std::string objective;                 ///< "min:emit_n_m"
  std::vector<std::string> constraints;  ///< "transmission>=0.95", ...
  double constraint_sigmas = 0.0;
  int grid = 0;                                 ///< the labelling search's sweep points per axis
  std::string family_file, family_sha256;       ///< the scan file whose [laser_family] drew the images ("" if none)
  std::uint64_t family_seed = 0;                ///< the family's seed as used
  std::uint64_t seed = 0;                       ///< of the weights, the validation split and the shuffling
  std::size_t images = 0, skipped = 0;          ///< training images, and of them infeasible (not fitted)
  std::vector<ControllerLabel> labels;          ///< per image, in order
  std::vector<std::int64_t> train, validation;  ///< indices into labels (feasible ones only)
  std::vector<EpochRecord> log;
  int epochs = 0, best_epoch = 0;
  double best_validation_loss = 0.0;
  double label_wall_s = 0.0, fit_wall_s = 0.0;  ///< the searches, the fit
  std::string photoinj_version;
  bool operator==(const ControllerRecord&) const = default;
};

/// The network's options: the paper's network shape (paper_architecture) with no scalar inputs and two outputs.
/// The default is a smaller one than the surrogate's (average-pooled to half the image, 8 filters per conv, dense
/// 64 and 32): a few hundred labelled images cannot pin down the surrogate's 10^5 weights, and a forward pass costs
/// well under a millisecond.
PaperNetOptions default_controller_net();

class Controller {
 public:
  Controller(Architecture arch, ControllerNormalization norm);

  const Architecture& architecture() const { return net_.architecture(); }
  const ControllerNormalization& normalization() const { return norm_; }
  const Network<float>& network() const { return net_; }
  Network<float>& network() { return net_; }
  int image_height() const { return architecture().input.h; }
  int image_width() const { return architecture().input.w; }

  /// The setting for one image (image_height x image_width floats, as the surrogate takes them), physical units.
  Setting predict(const float* image) const;
  /// The same for a batch, one Network::predict call (each sample on its own: the same bits as one at a time).
  std::vector<Setting> predict(const std::vector<const float*>& images) const;

  /// The search bounds of the labels (the settings the controller was taught to choose among).
  std::array<double, 2> phase_range_deg{0.0, 0.0}, solenoid_range{0.0, 0.0};
  double fov_m = 0.0;  ///< the images' field of view (full width, m): the surrogate's
  ControllerRecord record;

  /// Writes the controller file (HDF5) atomically (photoinj/common/output.hpp). Throws naming the path.
  void save(const std::string& path) const;
  /// Reads a controller file; one that is not one (or is damaged) is an InputError naming it and what is wrong.
  static Controller load(const std::string& path);

 private:
  Network<float> net_;
  ControllerNormalization norm_;
};

/// An Evaluator for one image (e.g. model_evaluator(model, image), or an analytic stand-in in a test). Called from
/// several threads at once: it must be thread-safe.
using EvaluatorFactory = std::function<Evaluator(const std::vector<float>& image)>;

/// The labels: optimize(request, factory(image)) for each image, in parallel over images (each search runs
/// serially inside, so the labels do not depend on the thread count). An infeasible search gives feasible = false.
/// `lasers` names the images (may be empty). Throws InputError for a bad request.
std::vector<ControllerLabel> label_images(const std::vector<std::vector<float>>& images,
                                          const std::vector<std::string>& lasers, const OptimizeRequest& request,
                                          const EvaluatorFactory& factory);

struct ControllerTrainConfig {
  std::uint64_t seed = 1;
  int epochs = 300;
  std::size_t batch = 16;
  double learning_rate = 1e-3;  ///< Adam's (Kingma and Ba, arXiv:1412.6980)
  double validation = 0.2;      ///< fraction of the feasible labels held out (at least 1 when there are >= 2)
  PaperNetOptions net = default_controller_net();  ///< n_scalars and n_outputs are set to 0 and 2
  /// Called after every epoch (progress lines); `best` tells whether it set a new best validation loss.
  std::function<void(const EpochRecord&, bool best)> on_epoch;
};

/// Fits a controller on labelled images (images[i] has labels[i]; the infeasible ones are skipped). `request` gives
/// the bounds and is recorded with the labels; the caller fills the rest of the record (model, family). Throws
/// InputError when fewer than 2 labels are feasible or the images differ in size.
Controller fit_controller(const std::vector<std::vector<float>>& images, const std::vector<ControllerLabel>& labels,
                          const OptimizeRequest& request, int image_height, int image_width,
                          const ControllerTrainConfig& config);

/// Why the controller's choice should not be trusted without a check.
enum class UnsureReason {
  ImageOutsideDomain,    ///< the image's centroid or rms width lies outside the surrogate's training images'
  SettingOutsideBounds,  ///< the chosen setting lies outside the bounds the controller was trained on
  ConstraintViolated,    ///< the surrogate says a constraint fails at the chosen setting
  ObjectiveUncertain,    ///< the objective's calibrated uncertainty there exceeds the threshold
};
const char* to_string(UnsureReason r);

struct ControlOptions {
  /// ObjectiveUncertain when u > uncertainty_fraction * |value| of the objective at the choice, u the calibrated
  /// uncertainty (the members' spread for an uncalibrated ensemble; not tested for a single network). 0.25: the
  /// surrogate's 1-sigma-like band is a quarter of the value it claims to optimize.
  double uncertainty_fraction = 0.25;
  bool check = false;  ///< also run the search on the surrogate (optimize) and report the gap
  int check_grid = 101;
};

struct ControlResult {
  Setting setting;                     ///< the controller's choice
  Prediction beam;                     ///< the surrogate there
  QuantityValue objective;             ///< the objective's quantity there
  double objective_uncertainty = 0.0;  ///< the u the threshold tested (NaN when none)
  bool unsure = false;
  std::vector<UnsureReason> reasons;
  std::vector<std::string> messages;  ///< one line per reason
  double controller_wall_s = 0.0;     ///< the controller's forward pass
  double surrogate_wall_s = 0.0;      ///< the surrogate's evaluation at the choice
  bool checked = false;               ///< with ControlOptions::check
  OptimizeResult search;              ///< the search's result (when checked)
  /// When checked and optimal: (cost at the controller's choice - cost at the optimum) / |objective at the optimum|,
  /// cost the objective's value for min and its negation for max: >= 0 means the controller is worse by that share.
  double objective_gap = 0.0;
};

/// The request the controller was trained for (its record), with the model's particles_ref, its bounds, `grid`.
OptimizeRequest controller_request(const Controller& c, const Model& model, int grid);

/// Applies the controller to one image and checks its choice on `model`. Throws InputError when the controller's
/// images are not the model's size.
ControlResult apply_controller(const Controller& c, const Model& model, const std::vector<float>& image,
                               const ControlOptions& options = {});

/// Writes the controller's network as ONNX (onnx.cpp): input `image` [batch, 1, H, W] raw (as a dataset's /images),
/// normalized in the graph; output `settings` [batch, 2] = phase_deg, solenoid in physical units (de-standardized in
/// the graph). Throws InputError if the file cannot be written.
void write_controller_onnx(const Controller& c, const std::string& path);

}  // namespace photoinj::surrogate
