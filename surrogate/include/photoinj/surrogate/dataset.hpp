#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Reading a scan dataset (docs/formats.md, "Dataset file"; docs/dataset.md) for one screen, the paper's
// transmission filter, and the train / validation / test splits. The surrogate library reads the HDF5 layout
// directly and does not depend on scans/.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace photoinj::surrogate {

/// The paper's eight beam parameters (N_p, both emittances, alphas and betas, the energy): a model's outputs, in
/// the order of the network's outputs and of the ONNX `params` output, unless its training config names others
/// ([targets] outputs, TrainConfig::Targets::outputs).
const std::vector<std::string>& default_output_keys();
/// How many they are: default_output_keys().size().
inline constexpr std::size_t kDefaultOutputs = 8;
/// Every per-screen beam parameter of a dataset that a model can be trained to predict: the eight, the rms sizes and
/// duration, the charge, and the centroid (mean x, y, x', y'; the beam's alignment). Their units and meaning are
/// dataset_layout::describe_output's.
const std::vector<std::string>& trainable_output_keys();
/// The position of `key` in `keys`, or keys.size() when it is not there.
std::size_t key_index(const std::vector<std::string>& keys, const std::string& key);
/// Throws InputError naming `what` unless `keys` is a non-empty list of distinct trainable_output_keys().
void check_output_keys(const std::vector<std::string>& keys, const std::string& what);
/// The two scalar inputs, in the order of the ONNX `scalars` input.
const std::array<std::string, 2>& scalar_keys();

struct Dataset {
  std::string path;
  std::string screen;                ///< the screen read
  std::vector<std::string> screens;  ///< every group under /outputs
  std::vector<std::string> lasers;   ///< /lasers
  int height = 0, width = 0;         ///< /images is [L, height, width]
  std::vector<float> images;         ///< L * height * width, row-major (row 0 at +y, as rendered)
  std::vector<std::int32_t> laser_index;
  std::vector<double> phase_deg, solenoid;
  std::vector<std::int8_t> status;           ///< 0 not run, 1 done, 2 failed
  std::vector<std::string> output_keys;      ///< the beam parameters read into `outputs`, in order
  std::vector<std::vector<double>> outputs;  ///< /outputs/<screen>/<output_keys[k]>, per point (NaN without a screen)
  /// /outputs/<screen>/n_particles per point, whether or not it is one of output_keys: the transmission filter's.
  std::vector<double> n_particles;
  std::string config_text;       ///< root attribute `config` (the resolved scan TOML), "" if absent
  std::string photoinj_version;  ///< root attribute, "" if absent
  /// Macroparticles launched per point: root attribute `particles`, else `particles` of the config; 0 if neither.
  std::int64_t particles = 0;
  /// The scan's training-filter fraction: root attribute `min_transmission`; NaN when absent.
  double min_transmission = std::nan("");
  int size_px = 0;     ///< /images attribute size_px, else [image] size_px of the config; 0 if absent
  double fov_m = 0.0;  ///< /images attribute fov_m, else [image] fov_m of the config, m; 0 if absent
  /// The scan's relative energy acceptance of the screen parameters (`energy_window` of the config; 0 = the whole
  /// beam, also when the config does not have the key). Labels made with another window are other quantities.
  double energy_window = 0.0;

  /// Reads the file for `screen` and the beam parameters `keys` ("" reads no outputs: they are NaN). Throws
  /// InputError naming the file and dataset for a missing or inconsistent dataset, listing the screens present
  /// when `screen` is not one, and naming a key the file lacks.
  static Dataset read(const std::string& path, const std::string& screen,
                      const std::vector<std::string>& keys = default_output_keys());

  std::size_t n_points() const { return status.size(); }
  std::size_t n_lasers() const { return lasers.size(); }
  std::size_t image_size() const { return static_cast<std::size_t>(height) * width; }
  const float* image(std::size_t laser) const { return images.data() + laser * image_size(); }
};

/// The points that pass the paper's filter: status 1 (done), all outputs read finite, and
/// n_particles >= transmission_min * particles, where particles is the scan's macroparticle count.
struct FilterResult {
  std::vector<std::size_t> kept;  ///< point indices, ascending
  double transmission_min = 0;    ///< the fraction applied
  double particles_ref = 0;       ///< the count the threshold is a fraction of
  std::string particles_source;   ///< "dataset", "train config" or "max n_particles of the done points"
  double min_particles = 0;       ///< the threshold, transmission_min * particles_ref
  std::size_t not_done = 0, failed = 0, non_finite = 0, below = 0;
  std::string summary() const;  ///< one line: how many passed and why the others did not
};
/// `particles_override` > 0 replaces the dataset's count. transmission_min < 0 means the dataset's
/// min_transmission (0.2 when it records none).
FilterResult filter_points(const Dataset& data, double transmission_min, std::int64_t particles_override = 0);

/// rms size of an image about its centroid, in pixels: sqrt(<(x-xc)^2> + <(y-yc)^2>) weighted by intensity
/// (negative pixel values count as 0); 0 for an empty image.
double image_rms_px(const float* image, int height, int width);
/// rms widths of an image about its centroid (px): {sqrt(<(x-xc)^2>), sqrt(<(y-yc)^2>)}, x over columns, y over
/// rows, weighted by intensity (negative pixel values, camera noise below the pedestal, count as 0). The optional
/// image-moment inputs of the network (TrainConfig::Model::image_moments); the ONNX graph computes the same.
/// Throws InputError when the image's total intensity is not positive and finite (empty or corrupt).
std::array<double, 2> image_rms_widths_px(const float* image, int height, int width);
/// Intensity-weighted centroid of an image (px) from the image centre, {<x>, <y>}, x over columns (to the right),
/// y over rows (row index increasing), negative pixels counting as 0. Throws InputError as image_rms_widths_px.
std::array<double, 2> image_centroid_px(const float* image, int height, int width);
/// The image turned a quarter turn (90 degrees, counter-clockwise as displayed, row 0 at +y) about its centre:
/// output pixel (row r, column c) is input pixel (row c, column width - 1 - r). The image must be square (the
/// turn maps the pixel grid onto itself only then); throws InputError otherwise. Four turns are the identity.
std::vector<float> quarter_turn(const float* image, int height, int width);
/// Output k of a turned beam: `sign` times output `from` of the beam before the turn.
struct TurnedOutput {
  std::size_t from = 0;
  double sign = 1.0;
  bool operator==(const TurnedOutput&) const = default;
};
/// The beam parameters `keys` under that turn of the whole beam about the axis, (x, y) -> (-y, x): the x and y
/// emittances, alphas, betas and rms sizes exchange, N_p, E, the duration and the charge stay. Second moments of x
/// and y (and of x' and y') exchange, <x x'> -> <y y'>, so Twiss alpha keeps its sign; the centroid turns as a
/// vector, <x> -> -<y> and <y> -> <x> (and so do <x'>, <y'>). Throws InputError when a key's partner in the other
/// plane is not among `keys` (the turned value would be unknown).
std::vector<TurnedOutput> quarter_turn_outputs(const std::vector<std::string>& keys);
/// "tophat", "gaussian", "image": the part of a laser spec before ':'.
std::string laser_kind(const std::string& spec);

}  // namespace photoinj::surrogate
