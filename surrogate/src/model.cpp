// SPDX-License-Identifier: GPL-3.0-or-later
// The model: normalization, inference, and the HDF5 model file (layout in docs/surrogate.md).
#include "photoinj/surrogate/model.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "architecture_io.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"
#include "photoinj/common/output.hpp"
#include "photoinj/common/version.hpp"

namespace photoinj::surrogate {

namespace {
constexpr const char* kFormat = "photoinj-surrogate-model";
// Version 2 adds ensembles (ensemble_members, /ensemble), ln-learned outputs (/normalization/log_outputs) and
// image-moment inputs (n_scalars = 4, /normalization/moment_*); version 3 outputs other than the paper's eight
// (/normalization/output_keys names them). A model that uses none of them is still written as version 1 (and one
// of the eight as version 2 at most), which older readers load with the same meaning.
constexpr std::int64_t kFormatVersion = 3;

/// Where member k's weights live: /weights for member 0 (the single-network layout), /ensemble/memberNN/weights
/// for the others.
std::string member_group(std::size_t k) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "/ensemble/member%02zu", k);
  return buf;
}

std::string block_group(const Architecture& a, int layer, std::size_t member) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "/weights/layer%02d_%s", layer, to_string(a.layers[layer].kind).c_str());
  return member == 0 ? std::string(buf) : member_group(member) + buf;
}

/// One member of every row: the column a model file stores for a table of layers or epochs.
template <class Out, class Row, class Member>
std::vector<Out> column(const std::vector<Row>& rows, Member Row::*member) {
  std::vector<Out> v;
  v.reserve(rows.size());
  for (const Row& r : rows) v.push_back(static_cast<Out>(r.*member));
  return v;
}
void write_log(hid_t f, const std::string& g, const std::vector<EpochRecord>& log) {
  h5::write(f, g + "/epoch", column<std::int32_t>(log, &EpochRecord::epoch));
  h5::write_strings(f, g + "/optimizer", column<std::string>(log, &EpochRecord::optimizer));
  h5::write(f, g + "/learning_rate", column<double>(log, &EpochRecord::learning_rate));
  h5::write(f, g + "/train_loss", column<double>(log, &EpochRecord::train_loss));
  h5::write(f, g + "/validation_loss", column<double>(log, &EpochRecord::validation_loss));
  h5::write(f, g + "/wall_s", column<double>(log, &EpochRecord::wall_s));
}

std::vector<EpochRecord> read_log(hid_t f, const std::string& g) {
  const auto epoch = h5::read<std::int32_t>(f, g + "/epoch");
  const auto opt = h5::read_strings(f, g + "/optimizer");
  const auto lr = h5::read<double>(f, g + "/learning_rate");
  const auto tl = h5::read<double>(f, g + "/train_loss");
  const auto vl = h5::read<double>(f, g + "/validation_loss");
  const auto wall = h5::read<double>(f, g + "/wall_s");
  const std::size_t ne = epoch.size();
  if (opt.size() != ne || lr.size() != ne || tl.size() != ne || vl.size() != ne || wall.size() != ne)
    throw InputError(g + ": columns differ in length");
  std::vector<EpochRecord> log;
  for (std::size_t i = 0; i < ne; ++i) log.push_back({epoch[i], opt[i], lr[i], tl[i], vl[i], wall[i]});
  return log;
}
}  // namespace

const std::shared_ptr<const std::vector<std::string>>& Prediction::default_keys() {
  static const auto keys = std::make_shared<const std::vector<std::string>>(default_output_keys());
  return keys;
}

Model::Model(Architecture arch, Normalization norm) : norm_(norm) {
  const std::size_t K = norm_.n_outputs();
  if (arch.n_outputs() != static_cast<Index>(K) || norm_.output_mean.size() != K || norm_.output_std.size() != K ||
      norm_.log_output.size() != K)
    throw Error("Model: the architecture has " + std::to_string(arch.n_outputs()) + " outputs but the normalization " +
                std::to_string(K) + " keys, " + std::to_string(norm_.output_mean.size()) + " means, " +
                std::to_string(norm_.output_std.size()) + " scales and " + std::to_string(norm_.log_output.size()) +
                " log flags");
  if (arch.n_scalars != norm_.n_scalar_inputs())
    throw Error("Model: the architecture has " + std::to_string(arch.n_scalars) + " scalar inputs but the " +
                "normalization " + std::to_string(norm_.n_scalar_inputs()) +
                (norm_.image_moments ? " (phase, solenoid, image rms x, y)" : " (phase, solenoid)"));
  nets_.emplace_back(std::move(arch));
}

void Model::set_params(const Vec<double>& p) {
  if (p.size() != network().n_params()) throw Error("Model::set_params: wrong parameter count");
  network().params() = p.cast<float>();
}

Network<float>& Model::add_member() {
  nets_.emplace_back(architecture());
  nets_.back().params().setZero();
  return nets_.back();
}

Model Model::member_model(std::size_t k) const {
  if (k >= nets_.size())
    throw Error("Model::member_model: member " + std::to_string(k) + " of a model of " + std::to_string(nets_.size()) +
                (nets_.size() == 1 ? " network" : " networks"));
  Model m(architecture(), norm_);
  m.network().params() = nets_[k].params();
  m.fov_m = fov_m;
  m.energy_window = energy_window;
  m.record = record;
  m.record.members.clear();
  if (k > 0) {
    const MemberRecord& r = record.members.at(k - 1);
    m.record.seed = r.seed;
    m.record.log = r.log;
    m.record.best_epoch = r.best_epoch;
    m.record.best_validation_loss = r.best_validation_loss;
    m.record.wall_s = r.wall_s;
  }
  return m;
}

void Model::check_image_size(const Dataset& data) const {
  if (data.height != image_height() || data.width != image_width())
    throw InputError(data.path + ": images are " + std::to_string(data.height) + "x" + std::to_string(data.width) +
                     ", the model takes " + std::to_string(image_height()) + "x" + std::to_string(image_width()));
}

void Model::check_outputs(const Dataset& data) const {
  if (data.output_keys == output_keys()) return;
  auto join = [](const std::vector<std::string>& v) {
    std::string s;
    for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
    return s;
  };
  throw Error(data.path + ": read for the outputs " + join(data.output_keys) + ", but the model predicts " +
              join(output_keys()) + " (read it with Dataset::read(path, screen, model.output_keys()))");
}

void Model::check_energy_window(double data_window, const std::string& model_path, const std::string& data_what) const {
  if (same_energy_window(data_window)) return;
  auto describe = [](double w) {
    return w > 0 ? "energy_window = " + std::to_string(w) : std::string("the whole beam (no energy_window)");
  };
  throw InputError(data_what + " has screen parameters of " + describe(data_window) + ", but the model " + model_path +
                   " was trained on " + describe(energy_window) +
                   ": the labels are different quantities (docs/tracker.md, \"Energy window\")");
}

void Model::normalize_image(const float* image, float* out) const {
  const std::size_t n = static_cast<std::size_t>(image_height()) * image_width();
  const double inv = 1.0 / norm_.image_std;
  for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<float>((double(image[i]) - norm_.image_mean) * inv);
}

void Model::normalize_scalars(const float* image, double phase_deg, double solenoid, float* out) const {
  out[0] = static_cast<float>((phase_deg - norm_.scalar_mean[0]) / norm_.scalar_std[0]);
  out[1] = static_cast<float>((solenoid - norm_.scalar_mean[1]) / norm_.scalar_std[1]);
  if (!norm_.image_moments) return;
  const std::array<double, 2> rms = image_rms_widths_px(image, image_height(), image_width());
  for (std::size_t k = 0; k < 2; ++k)
    out[2 + k] = static_cast<float>((rms[k] - norm_.moment_mean[k]) / norm_.moment_std[k]);
}

std::vector<Prediction> Model::predict_with_spread(const std::vector<const float*>& images,
                                                   const std::vector<double>& phase_deg,
                                                   const std::vector<double>& solenoid) const {
  const Index B = static_cast<Index>(images.size());
  if (phase_deg.size() != images.size() || solenoid.size() != images.size())
    throw Error("Model::predict_with_spread: images, phases and solenoids differ in number");
  const Index HW = network().input_size();
  Mat<float> x(HW, B), s(norm_.n_scalar_inputs(), B);
  for (Index b = 0; b < B; ++b) {
    const std::size_t i = static_cast<std::size_t>(b);
    normalize_image(images[i], x.col(b).data());
    normalize_scalars(images[i], phase_deg[i], solenoid[i], s.col(b).data());
  }
  // A batch that shares one image (a sweep over the settings): the image's layers run once per member, with the
  // same bits (Network::predict_shared_image).
  const bool shared =
      B > 1 && std::all_of(images.begin(), images.end(), [&](const float* p) { return p == images[0]; });
  std::vector<Mat<float>> y(nets_.size());
  for (std::size_t k = 0; k < nets_.size(); ++k) {
    if (shared)
      nets_[k].predict_shared_image(x.col(0).data(), s, y[k]);
    else
      nets_[k].predict(x, s, y[k]);
  }
  return combine_members(y);
}

std::vector<Prediction> Model::combine_members(const std::vector<Mat<float>>& y) const {
  // Every member's output in physical units (ln-learned outputs exponentiated member by member), then their
  // mean and sample standard deviation (ddof 1, two passes). One member: its values, bit for bit.
  const std::size_t K = y.size();
  const Index B = y.front().cols();
  const std::size_t J = n_outputs();
  std::vector<Eigen::MatrixXd> phys(K, Eigen::MatrixXd(Index(J), B));
  for (std::size_t k = 0; k < K; ++k)
    for (Index b = 0; b < B; ++b)
      for (std::size_t j = 0; j < J; ++j) phys[k](Index(j), b) = norm_.physical_output(j, double(y[k](Index(j), b)));
  const auto keys = norm_.output_keys == default_output_keys()
                        ? Prediction::default_keys()
                        : std::make_shared<const std::vector<std::string>>(norm_.output_keys);
  std::vector<Prediction> out(static_cast<std::size_t>(B), Prediction(keys));
  for (Index b = 0; b < B; ++b)
    for (std::size_t j = 0; j < J; ++j) {
      Prediction& p = out[static_cast<std::size_t>(b)];
      if (K == 1) {
        p.mean[j] = phys[0](Index(j), b);
        continue;
      }
      double sum = 0;
      for (std::size_t k = 0; k < K; ++k) sum += phys[k](Index(j), b);
      const double mean = sum / double(K);
      double ss = 0;
      for (std::size_t k = 0; k < K; ++k) ss += (phys[k](Index(j), b) - mean) * (phys[k](Index(j), b) - mean);
      p.mean[j] = mean;
      p.spread[j] = std::sqrt(ss / double(K - 1));
    }
  for (Prediction& p : out)
    for (std::size_t j = 0; j < J; ++j)
      p.uncertainty[j] = calibrated() ? calibration.scale[j] * p.spread[j] : std::numeric_limits<double>::quiet_NaN();
  return out;
}

Model::ImageSweep::ImageSweep(const Model& model, const float* image) : model_(&model) {
  const Index HW = model.network().input_size();
  image_.assign(image, image + HW);
  std::vector<float> x(static_cast<std::size_t>(HW));
  model.normalize_image(image, x.data());
  for (std::size_t k = 0; k < model.n_members(); ++k) features_.push_back(model.member(k).image_features(x.data()));
}

std::vector<Prediction> Model::ImageSweep::predict_with_spread(const std::vector<double>& phase_deg,
                                                               const std::vector<double>& solenoid) const {
  if (phase_deg.size() != solenoid.size())
    throw Error("Model::ImageSweep::predict_with_spread: phases and solenoids differ in number");
  const Model& m = *model_;
  const Index B = static_cast<Index>(phase_deg.size());
  Mat<float> s(m.norm_.n_scalar_inputs(), B);
  for (Index b = 0; b < B; ++b)
    m.normalize_scalars(image_.data(), phase_deg[static_cast<std::size_t>(b)], solenoid[static_cast<std::size_t>(b)],
                        s.col(b).data());
  if (B == 0) return {};
  std::vector<Mat<float>> y(features_.size());
  for (std::size_t k = 0; k < features_.size(); ++k) m.member(k).predict_from_features(features_[k], s, y[k]);
  return m.combine_members(y);
}

std::vector<std::vector<double>> Model::predict(const std::vector<const float*>& images,
                                                const std::vector<double>& phase_deg,
                                                const std::vector<double>& solenoid) const {
  const std::vector<Prediction> p = predict_with_spread(images, phase_deg, solenoid);
  std::vector<std::vector<double>> out(p.size());
  for (std::size_t b = 0; b < p.size(); ++b) out[b] = p[b].mean;
  return out;
}

std::vector<double> Model::predict(const float* image, double phase_deg, double solenoid) const {
  return predict(std::vector<const float*>{image}, {phase_deg}, {solenoid})[0];
}

// ---------------------------------------------------------------------------------------------------------------
// Model file

void Model::save(const std::string& path) const {
  if (record.members.size() + 1 != nets_.size())  // before the file is created: a failed save leaves no file
    throw Error("Model::save: " + std::to_string(nets_.size()) + " members but " +
                std::to_string(record.members.size() + 1) + " training records");
  const bool any_log = std::find(norm_.log_output.begin(), norm_.log_output.end(), true) != norm_.log_output.end();
  const std::int64_t format_version = norm_.output_keys != default_output_keys()           ? 3
                                      : nets_.size() > 1 || any_log || norm_.image_moments ? 2
                                                                                           : 1;
  // Written beside and renamed (photoinj/common/output.hpp): a failed or killed save leaves the previous model.
  write_atomically(path, [&](const std::string& tmp) { save_to(tmp, format_version); });
}

void Model::save_to(const std::string& path, std::int64_t format_version) const {
  h5::Handle f = h5::create_file(path);
  const Architecture& a = architecture();
  h5::set_attr(f, "format", std::string(kFormat));
  h5::set_attr(f, "format_version", format_version);
  h5::set_attr(f, "photoinj_version", std::string(photoinj::version()));
  h5::set_attr(f, "screen", record.screen);
  h5::set_attr(f, "image_height", static_cast<std::int64_t>(image_height()));
  h5::set_attr(f, "image_width", static_cast<std::int64_t>(image_width()));
  h5::set_attr(f, "fov_m", fov_m);
  h5::set_attr(f, "energy_window", energy_window);
  h5::set_attr(f, "architecture", a.str());

  write_architecture(f, a);

  h5::set_attr(f, "ensemble_members", static_cast<std::int64_t>(nets_.size()));
  for (std::size_t k = 0; k < nets_.size(); ++k) {
    const Vec<double> p = nets_[k].params().cast<double>();
    for (const ParamBlock& b : nets_[k].blocks()) {
      std::vector<hsize_t> dims(b.dims.begin(), b.dims.end());
      h5::write(f, block_group(a, b.layer, k) + (b.bias ? "/b" : "/W"), p.data() + b.offset, dims);
    }
  }

  h5::write(f, "/normalization/image_mean", std::vector<double>{norm_.image_mean});
  h5::write(f, "/normalization/image_std", std::vector<double>{norm_.image_std});
  h5::write_strings(f, "/normalization/scalar_keys", {scalar_keys().begin(), scalar_keys().end()});
  h5::write(f, "/normalization/scalar_mean", std::vector<double>(norm_.scalar_mean.begin(), norm_.scalar_mean.end()));
  h5::write(f, "/normalization/scalar_std", std::vector<double>(norm_.scalar_std.begin(), norm_.scalar_std.end()));
  h5::write_strings(f, "/normalization/output_keys", norm_.output_keys);
  h5::write(f, "/normalization/output_mean", std::vector<double>(norm_.output_mean.begin(), norm_.output_mean.end()));
  h5::write(f, "/normalization/output_std", std::vector<double>(norm_.output_std.begin(), norm_.output_std.end()));
  h5::write(f, "/normalization/log_outputs",
            std::vector<std::int32_t>(norm_.log_output.begin(), norm_.log_output.end()));
  if (norm_.image_moments) {  // scalar inputs 3 and 4: the image's rms widths x, y (px)
    h5::write_strings(f, "/normalization/moment_keys", {"image_rms_x_px", "image_rms_y_px"});
    h5::write(f, "/normalization/moment_mean", std::vector<double>(norm_.moment_mean.begin(), norm_.moment_mean.end()));
    h5::write(f, "/normalization/moment_std", std::vector<double>(norm_.moment_std.begin(), norm_.moment_std.end()));
  }

  const TrainingRecord& r = record;
  {
    h5::Handle g = h5::group(f, "/training");
    h5::set_attr(g, "data_file", r.data_file);
    h5::set_attr(g, "data_sha256", r.data_sha256);
    h5::set_attr(g, "screen", r.screen);
    h5::set_attr_uint64(g, "seed", r.seed);
    h5::set_attr(g, "config", r.config_toml);
    h5::set_attr(g, "init_from", r.init_from);
    h5::set_attr(g, "init_from_sha256", r.init_from_sha256);
    h5::set_attr(g, "photoinj_version", r.photoinj_version);
    h5::set_attr(g, "transmission_min", r.transmission_min);
    h5::set_attr(g, "particles_ref", r.particles_ref);
    h5::set_attr(g, "best_epoch", static_cast<std::int64_t>(r.best_epoch));
    h5::set_attr(g, "best_validation_loss", r.best_validation_loss);
    h5::set_attr(g, "wall_s", r.wall_s);
  }
  h5::write_strings(f, "/training/lasers", r.lasers);
  h5::write(f, "/training/splits/train", r.train);
  h5::write(f, "/training/splits/validation", r.validation);
  h5::write(f, "/training/splits/test", r.test);
  h5::write(f, "/training/test_lasers", r.test_lasers);
  if (r.domain.known()) {  // domain.hpp: min and max of each training input, in the order of /training/domain/keys
    std::vector<double> lo, hi;
    for (const InputRange& x : r.domain.range) {
      lo.push_back(x.min);
      hi.push_back(x.max);
    }
    h5::write_strings(f, "/training/domain/keys", {domain_keys().begin(), domain_keys().end()});
    h5::write(f, "/training/domain/min", lo);
    h5::write(f, "/training/domain/max", hi);
  }
  write_log(f, "/training/log", r.log);
  for (std::size_t k = 1; k < nets_.size(); ++k) {
    const MemberRecord& m = r.members[k - 1];
    h5::Handle g = h5::group(f, member_group(k));
    h5::set_attr_uint64(g, "seed", m.seed);
    h5::set_attr(g, "best_epoch", static_cast<std::int64_t>(m.best_epoch));
    h5::set_attr(g, "best_validation_loss", m.best_validation_loss);
    h5::set_attr(g, "wall_s", m.wall_s);
    write_log(f, member_group(k) + "/log", m.log);
  }
  if (calibrated()) {
    h5::write(f, "/calibration/spread_scale", std::vector<double>(calibration.scale.begin(), calibration.scale.end()));
    h5::Handle g = h5::group(f, "/calibration");
    h5::set_attr(g, "method", std::string("split conformal, score |error| / spread: u = spread_scale * spread"));
    h5::set_attr(g, "coverage", calibration.coverage);
    h5::set_attr(g, "split", calibration.split);
    h5::set_attr(g, "data_sha256", calibration.data_sha256);
    h5::set_attr(g, "points", static_cast<std::int64_t>(calibration.points));
  }
  h5::flush(f);
  f.close(path);  // checked: on a full disk this is the call that fails
}

namespace {

template <std::size_t N>
std::array<double, N> read_array(hid_t f, const std::string& obj) {
  std::vector<double> v = h5::read<double>(f, obj);
  if (v.size() != N) throw InputError(obj + " has " + std::to_string(v.size()) + " values, not " + std::to_string(N));
  std::array<double, N> a{};
  std::copy(v.begin(), v.end(), a.begin());
  return a;
}

double read_one(hid_t f, const std::string& obj) { return read_array<1>(f, obj)[0]; }

Model load_model(const std::string& path) {
  h5::Handle f = h5::open_file(path);
  if (!h5::has_attr(f, "format") || h5::get_attr_string(f, "format") != kFormat)
    throw InputError("no attribute format = \"" + std::string(kFormat) + "\" (not a photoinj surrogate model)");
  const std::int64_t fv = h5::get_attr_int(f, "format_version");
  if (fv < 1 || fv > kFormatVersion)
    throw InputError("format_version " + std::to_string(fv) + " (this photoinj reads 1.." +
                     std::to_string(kFormatVersion) + ")");

  const Architecture a = read_architecture(f);
  // The outputs: the paper's eight in versions 1 and 2, any trainable keys in version 3.
  const auto keys = h5::read_strings(f, "/normalization/output_keys");
  check_output_keys(keys, "/normalization/output_keys");
  if (fv < 3 && keys != default_output_keys())
    throw InputError("/normalization/output_keys are not the eight beam parameters in order (format_version " +
                     std::to_string(fv) + "; other outputs are version 3)");
  const std::size_t K = keys.size();
  if ((a.n_scalars != 2 && a.n_scalars != 4) || a.n_outputs() != static_cast<Index>(K))
    throw InputError("architecture has " + std::to_string(a.n_scalars) + " scalar inputs and " +
                     std::to_string(a.n_outputs()) + " outputs; a surrogate has 2 (or 4 with image moments) and " +
                     std::to_string(K) + " (/normalization/output_keys)");

  auto read_vector = [&](const std::string& obj) {
    std::vector<double> v = h5::read<double>(f, obj);
    if (v.size() != K)
      throw InputError(obj + " has " + std::to_string(v.size()) + " values for " + std::to_string(K) + " outputs");
    return v;
  };
  Normalization n;
  n.set_outputs(keys);
  n.image_mean = read_one(f, "/normalization/image_mean");
  n.image_std = read_one(f, "/normalization/image_std");
  n.scalar_mean = read_array<2>(f, "/normalization/scalar_mean");
  n.scalar_std = read_array<2>(f, "/normalization/scalar_std");
  n.output_mean = read_vector("/normalization/output_mean");
  n.output_std = read_vector("/normalization/output_std");
  if (h5::exists(f, "/normalization/log_outputs")) {  // absent in files written before ln-learned outputs
    const auto flags = h5::read<std::int32_t>(f, "/normalization/log_outputs");
    if (flags.size() != K)
      throw InputError("/normalization/log_outputs has " + std::to_string(flags.size()) + " entries, not " +
                       std::to_string(K));
    for (std::size_t k = 0; k < K; ++k) {
      if (flags[k] != 0 && flags[k] != 1) throw InputError("/normalization/log_outputs: entries must be 0 or 1");
      n.log_output[k] = flags[k] == 1;
    }
  }
  n.image_moments = a.n_scalars == 4;
  if (n.image_moments) {
    if (!h5::exists(f, "/normalization/moment_mean") || !h5::exists(f, "/normalization/moment_std"))
      throw InputError("the architecture has 4 scalar inputs but /normalization/moment_mean or moment_std is missing");
    n.moment_mean = read_array<2>(f, "/normalization/moment_mean");
    n.moment_std = read_array<2>(f, "/normalization/moment_std");
  }
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  bool ok = positive(n.image_std) && positive(n.scalar_std[0]) && positive(n.scalar_std[1]) &&
            std::isfinite(n.image_mean) && positive(n.moment_std[0]) && positive(n.moment_std[1]) &&
            std::isfinite(n.moment_mean[0]) && std::isfinite(n.moment_mean[1]);
  for (std::size_t k = 0; k < K; ++k) ok = ok && positive(n.output_std[k]) && std::isfinite(n.output_mean[k]);
  if (!ok) throw InputError("/normalization holds a non-finite or non-positive scale");

  Model m(a, n);
  const std::int64_t members = h5::has_attr(f, "ensemble_members") ? h5::get_attr_int(f, "ensemble_members") : 1;
  if (members < 1 || members > 64)
    throw InputError("attribute ensemble_members = " + std::to_string(members) + " is not in 1..64");
  if (h5::exists(f, member_group(static_cast<std::size_t>(std::max<std::int64_t>(members, 1)))))
    throw InputError("attribute ensemble_members = " + std::to_string(members) + " but the file holds " +
                     member_group(static_cast<std::size_t>(members)) + " (a damaged or edited file)");
  for (std::size_t k = 0; k < static_cast<std::size_t>(members); ++k) {
    Network<float>& net = k == 0 ? m.network() : m.add_member();
    Vec<double> p(net.n_params());
    for (const ParamBlock& b : net.blocks()) {
      const std::string obj = block_group(a, b.layer, k) + (b.bias ? "/b" : "/W");
      std::vector<hsize_t> dims;
      std::vector<double> v = h5::read<double>(f, obj, &dims);
      const std::vector<hsize_t> want(b.dims.begin(), b.dims.end());
      if (dims != want) throw InputError(obj + ": shape does not match the architecture");
      for (double x : v)
        if (!std::isfinite(x)) throw InputError(obj + ": non-finite weight");
      std::copy(v.begin(), v.end(), p.data() + b.offset);
    }
    net.params() = p.cast<float>();
  }
  m.fov_m = h5::get_attr_double(f, "fov_m");
  m.energy_window = h5::has_attr(f, "energy_window") ? h5::get_attr_double(f, "energy_window") : 0.0;
  if (!(m.energy_window >= 0.0 && m.energy_window < 1.0))
    throw InputError("attribute energy_window = " + std::to_string(m.energy_window) + " is not in [0, 1)");

  TrainingRecord& r = m.record;
  {
    h5::Handle g = h5::group(f, "/training", false);
    r.data_file = h5::get_attr_string(g, "data_file");
    r.data_sha256 = h5::get_attr_string(g, "data_sha256");
    r.screen = h5::get_attr_string(g, "screen");
    r.seed = h5::get_attr_uint64(g, "seed");
    r.config_toml = h5::get_attr_string(g, "config");
    r.init_from = h5::get_attr_string(g, "init_from");
    r.init_from_sha256 = h5::get_attr_string(g, "init_from_sha256");
    r.photoinj_version = h5::get_attr_string(g, "photoinj_version");
    r.transmission_min = h5::get_attr_double(g, "transmission_min");
    r.particles_ref = h5::get_attr_double(g, "particles_ref");
    r.best_epoch = static_cast<int>(h5::get_attr_int(g, "best_epoch"));
    r.best_validation_loss = h5::get_attr_double(g, "best_validation_loss");
    r.wall_s = h5::get_attr_double(g, "wall_s");
  }
  r.lasers = h5::read_strings(f, "/training/lasers");
  r.train = h5::read<std::int64_t>(f, "/training/splits/train");
  r.validation = h5::read<std::int64_t>(f, "/training/splits/validation");
  r.test = h5::read<std::int64_t>(f, "/training/splits/test");
  r.test_lasers = h5::read<std::int64_t>(f, "/training/test_lasers");
  if (h5::exists(f, "/training/domain")) {
    const auto keys = h5::read_strings(f, "/training/domain/keys");
    const auto lo = h5::read<double>(f, "/training/domain/min"), hi = h5::read<double>(f, "/training/domain/max");
    if (keys.size() != lo.size() || keys.size() != hi.size())
      throw InputError("/training/domain: keys, min and max have different lengths");
    for (std::size_t j = 0; j < keys.size(); ++j)
      for (std::size_t k = 0; k < kDomainInputs; ++k)
        if (keys[j] == domain_keys()[k]) r.domain.range[k] = {lo[j], hi[j]};
  }
  r.log = read_log(f, "/training/log");
  for (std::size_t k = 1; k < static_cast<std::size_t>(members); ++k) {
    MemberRecord mr;
    h5::Handle g = h5::group(f, member_group(k), false);
    mr.seed = h5::get_attr_uint64(g, "seed");
    mr.best_epoch = static_cast<int>(h5::get_attr_int(g, "best_epoch"));
    mr.best_validation_loss = h5::get_attr_double(g, "best_validation_loss");
    mr.wall_s = h5::get_attr_double(g, "wall_s");
    mr.log = read_log(f, member_group(k) + "/log");
    if (mr.best_epoch < 0 || static_cast<std::size_t>(mr.best_epoch) > mr.log.size())
      throw InputError(member_group(k) + ": best_epoch " + std::to_string(mr.best_epoch) + " is beyond its " +
                       std::to_string(mr.log.size()) + " logged epochs");
    r.members.push_back(std::move(mr));
  }
  if (r.screen != h5::get_attr_string(f, "screen")) throw InputError("/@screen and /training/@screen differ");
  if (h5::exists(f, "/calibration") && !h5::exists(f, "/calibration/spread_scale"))
    throw InputError("/calibration holds no spread_scale (a damaged or edited file)");
  if (h5::exists(f, "/calibration/spread_scale")) {  // absent in uncalibrated models and files before calibration
    SpreadCalibration& c = m.calibration;
    c.scale = read_vector("/calibration/spread_scale");
    for (double v : c.scale)
      if (!(std::isfinite(v) && v >= 0.0))
        throw InputError("/calibration/spread_scale: a factor is negative or not finite");
    h5::Handle g = h5::group(f, "/calibration", false);
    c.coverage = h5::get_attr_double(g, "coverage");
    c.split = h5::get_attr_string(g, "split");
    c.data_sha256 = h5::has_attr(g, "data_sha256") ? h5::get_attr_string(g, "data_sha256") : "";
    const std::int64_t points = h5::get_attr_int(g, "points");
    if (!(c.coverage > 0.0 && c.coverage < 1.0)) throw InputError("/calibration: coverage is not in (0, 1)");
    const std::size_t need = min_calibration_points(c.coverage);
    if (points < static_cast<std::int64_t>(need))
      throw InputError("/calibration: points = " + std::to_string(points) + ", fewer than the " + std::to_string(need) +
                       " a conformal factor at its coverage needs");
    if (members < 2) throw InputError("/calibration is present but the model is a single network (no spread)");
    c.points = static_cast<std::size_t>(points);
  }
  return m;
}

}  // namespace

Model Model::load(const std::string& path) {
  try {
    return load_model(path);
  } catch (const Error& e) {
    const std::string what = e.what();
    // h5::open_file's messages already start with the path.
    if (what.rfind(path, 0) == 0) throw InputError(what);
    throw InputError(path + ": not a valid photoinj surrogate model: " + what);
  }
}

}  // namespace photoinj::surrogate
