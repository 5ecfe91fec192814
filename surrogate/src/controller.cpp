// SPDX-License-Identifier: GPL-3.0-or-later
// The neural controller (controller.hpp): labels from the surrogate's search, the fit, the file, and the check of a
// choice on the surrogate.
#include "photoinj/surrogate/controller.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

#include "architecture_io.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"
#include "photoinj/common/output.hpp"
#include "photoinj/common/version.hpp"
#include "photoinj/surrogate/domain.hpp"
#include "photoinj/surrogate/optimizer.hpp"
#include "photoinj/surrogate/rng.hpp"

namespace photoinj::surrogate {

namespace {
constexpr const char* kFormat = "photoinj-controller";
constexpr std::int64_t kFormatVersion = 1;
// Random streams of one seed (Rng): the validation split and the epoch shuffles; the weights use Network::initialize.
constexpr std::uint64_t kStreamSplit = 11, kStreamShuffle = 12;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

PaperNetOptions default_controller_net() {
  PaperNetOptions o;
  o.input_pool = 2;
  o.conv_filters = {8, 8, 8};
  o.conv_kernels = {5, 3, 3};
  o.conv_strides = {1, 1, 1};
  o.dense = {64, 32};
  o.n_outputs = 2;
  o.n_scalars = 0;
  return o;
}

Controller::Controller(Architecture arch, ControllerNormalization norm) : net_(std::move(arch)), norm_(norm) {
  if (net_.n_scalars() != 0 || net_.n_outputs() != 2)
    throw Error("Controller: the network must have no scalar inputs and 2 outputs (phase, solenoid)");
}

std::vector<Setting> Controller::predict(const std::vector<const float*>& images) const {
  const Index HW = net_.input_size(), B = static_cast<Index>(images.size());
  Mat<float> x(HW, B), none(0, B), y;
  const double inv = 1.0 / norm_.image_std;
  for (Index b = 0; b < B; ++b)
    for (Index i = 0; i < HW; ++i)
      x(i, b) = static_cast<float>((double(images[static_cast<std::size_t>(b)][i]) - norm_.image_mean) * inv);
  net_.predict(x, none, y);
  std::vector<Setting> out(static_cast<std::size_t>(B));
  for (Index b = 0; b < B; ++b)
    out[static_cast<std::size_t>(b)] = {norm_.setting_mean[0] + norm_.setting_std[0] * double(y(0, b)),
                                        norm_.setting_mean[1] + norm_.setting_std[1] * double(y(1, b))};
  return out;
}

Setting Controller::predict(const float* image) const { return predict(std::vector<const float*>{image})[0]; }

// ---------------------------------------------------------------------------------------------------------------
// Labels and fit

std::vector<ControllerLabel> label_images(const std::vector<std::vector<float>>& images,
                                          const std::vector<std::string>& lasers, const OptimizeRequest& request,
                                          const EvaluatorFactory& factory) {
  if (!lasers.empty() && lasers.size() != images.size())
    throw Error("label_images: " + std::to_string(lasers.size()) + " names for " + std::to_string(images.size()) +
                " images");
  std::vector<ControllerLabel> labels(images.size());
  if (images.empty()) return labels;
  // An error (a bad request throws on every image) is kept per image and the first one rethrown after the loop.
  std::vector<std::string> errors(images.size());
  const long n = static_cast<long>(images.size());
  // One image per iteration: each search is serial inside (Network::predict runs serially within a parallel
  // region), so every label is what a lone search gives, whatever the thread count.
#pragma omp parallel for schedule(dynamic, 1)
  for (long i = 0; i < n; ++i) {
    const std::size_t k = static_cast<std::size_t>(i);
    try {
      const OptimizeResult r = optimize(request, factory(images[k]));
      ControllerLabel& l = labels[k];
      l.laser = lasers.empty() ? "" : lasers[k];
      l.feasible = r.status == OptimizeStatus::Optimal;
      l.setting = l.feasible ? r.optimum.setting : Setting{std::nan(""), std::nan("")};
      l.objective = l.feasible ? r.optimum.objective : std::nan("");
    } catch (const std::exception& e) {
      errors[k] = e.what();
    }
  }
  for (std::size_t k = 0; k < errors.size(); ++k)
    if (!errors[k].empty())
      throw InputError("label_images: image " + std::to_string(k) + (lasers.empty() ? "" : " (" + lasers[k] + ")") +
                       ": " + errors[k]);
  return labels;
}

Controller fit_controller(const std::vector<std::vector<float>>& images, const std::vector<ControllerLabel>& labels,
                          const OptimizeRequest& request, int image_height, int image_width,
                          const ControllerTrainConfig& config) {
  const auto t0 = std::chrono::steady_clock::now();
  if (images.size() != labels.size())
    throw Error("fit_controller: " + std::to_string(images.size()) + " images but " + std::to_string(labels.size()) +
                " labels");
  const std::size_t HW = static_cast<std::size_t>(image_height) * static_cast<std::size_t>(image_width);
  for (std::size_t i = 0; i < images.size(); ++i)
    if (images[i].size() != HW)
      throw InputError("fit_controller: image " + std::to_string(i) + " has " + std::to_string(images[i].size()) +
                       " pixels, not " + std::to_string(image_height) + " x " + std::to_string(image_width));
  if (config.epochs < 1 || config.batch < 1 || !(config.learning_rate > 0) ||
      !(config.validation >= 0 && config.validation < 1))
    throw InputError("fit_controller: epochs and batch must be >= 1, the learning rate > 0, validation in [0, 1)");
  std::vector<std::size_t> usable;
  for (std::size_t i = 0; i < labels.size(); ++i)
    if (labels[i].feasible) usable.push_back(i);
  if (usable.size() < 2)
    throw InputError("fit_controller: " + std::to_string(usable.size()) + " of " + std::to_string(labels.size()) +
                     " images have a feasible optimum; at least 2 are needed");

  // Validation split: a seeded shuffle of the feasible images, the first round(v n) held out (at least one when
  // v > 0), both lists ascending.
  std::vector<std::size_t> order = usable;
  Rng split_rng(config.seed, kStreamSplit);
  split_rng.shuffle(order);
  std::size_t n_val = static_cast<std::size_t>(std::llround(config.validation * double(order.size())));
  if (config.validation > 0) n_val = std::clamp<std::size_t>(n_val, 1, order.size() - 1);
  std::vector<std::size_t> val(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(n_val));
  std::vector<std::size_t> train(order.begin() + static_cast<std::ptrdiff_t>(n_val), order.end());
  std::sort(val.begin(), val.end());
  std::sort(train.begin(), train.end());

  // Normalization over the training images and labels (population moments; a zero std becomes 1).
  ControllerNormalization norm;
  {
    double s = 0, ss = 0;
    for (std::size_t i : train)
      for (float v : images[i]) s += v;
    const double n = double(train.size()) * double(HW);
    norm.image_mean = s / n;
    for (std::size_t i : train)
      for (float v : images[i]) ss += (v - norm.image_mean) * (v - norm.image_mean);
    norm.image_std = std::sqrt(ss / n);
    if (!(norm.image_std > 0)) norm.image_std = 1.0;
    for (int k = 0; k < 2; ++k) {
      double m = 0, v = 0;
      for (std::size_t i : train) m += k == 0 ? labels[i].setting.phase_deg : labels[i].setting.solenoid;
      m /= double(train.size());
      for (std::size_t i : train) {
        const double d = (k == 0 ? labels[i].setting.phase_deg : labels[i].setting.solenoid) - m;
        v += d * d;
      }
      norm.setting_mean[static_cast<std::size_t>(k)] = m;
      const double sd = std::sqrt(v / double(train.size()));
      norm.setting_std[static_cast<std::size_t>(k)] = sd > 0 ? sd : 1.0;
    }
  }

  PaperNetOptions net = config.net;
  net.n_scalars = 0;
  net.n_outputs = 2;
  Controller c(paper_architecture(image_height, image_width, net), norm);
  c.network().initialize(config.seed);
  c.phase_range_deg = request.phase_range_deg;
  c.solenoid_range = request.solenoid_range;

  // The network's inputs and standardized targets as columns.
  auto columns = [&](const std::vector<std::size_t>& idx, Mat<float>& x, Mat<float>& t) {
    x.resize(static_cast<Index>(HW), static_cast<Index>(idx.size()));
    t.resize(2, static_cast<Index>(idx.size()));
    for (std::size_t j = 0; j < idx.size(); ++j) {
      const std::size_t i = idx[j];
      for (std::size_t p = 0; p < HW; ++p)
        x(static_cast<Index>(p), static_cast<Index>(j)) =
            static_cast<float>((double(images[i][p]) - norm.image_mean) / norm.image_std);
      t(0, static_cast<Index>(j)) =
          static_cast<float>((labels[i].setting.phase_deg - norm.setting_mean[0]) / norm.setting_std[0]);
      t(1, static_cast<Index>(j)) =
          static_cast<float>((labels[i].setting.solenoid - norm.setting_mean[1]) / norm.setting_std[1]);
    }
  };
  Mat<float> xt, tt, xv, tv;
  columns(train, xt, tt);
  columns(val, xv, tv);
  const Mat<float> none_t(0, xt.cols()), none_v(0, xv.cols());

  // Mini-batch Adam on L = mean over samples and both outputs of (y - t)^2 (standardized), each epoch a seeded
  // permutation of the training columns; the weights of the best validation loss are kept (the last epoch's
  // training loss when there is no validation split).
  Adam<float> adam(c.network().n_params(), AdamSettings{config.learning_rate});
  Rng shuffle(config.seed, kStreamShuffle);
  std::vector<Index> perm(static_cast<std::size_t>(xt.cols()));
  std::iota(perm.begin(), perm.end(), Index(0));
  Vec<float> grad, best = c.network().params();
  double best_loss = std::numeric_limits<double>::infinity();
  int best_epoch = 0;
  std::vector<EpochRecord> log;
  Mat<float> xb, tb;
  for (int epoch = 1; epoch <= config.epochs; ++epoch) {
    shuffle.shuffle(perm);
    double sum = 0;
    std::size_t batches = 0;
    for (std::size_t b0 = 0; b0 < perm.size(); b0 += config.batch) {
      const std::size_t nb = std::min(config.batch, perm.size() - b0);
      xb.resize(xt.rows(), static_cast<Index>(nb));
      tb.resize(2, static_cast<Index>(nb));
      for (std::size_t j = 0; j < nb; ++j) {
        xb.col(static_cast<Index>(j)) = xt.col(perm[b0 + j]);
        tb.col(static_cast<Index>(j)) = tt.col(perm[b0 + j]);
      }
      const Mat<float> none(0, static_cast<Index>(nb));
      const float l = c.network().loss_gradient(xb, none, tb, grad);
      if (!std::isfinite(l)) throw NumericalError("fit_controller: the training loss became non-finite");
      adam.step(c.network().params(), grad);
      sum += l;
      ++batches;
    }
    EpochRecord e;
    e.epoch = epoch;
    e.optimizer = "adam";
    e.learning_rate = config.learning_rate;
    e.train_loss = sum / double(batches);
    e.validation_loss = val.empty() ? std::nan("") : double(c.network().loss(xv, none_v, tv));
    e.wall_s = seconds_since(t0);
    const double monitored = val.empty() ? e.train_loss : e.validation_loss;
    const bool is_best = monitored < best_loss;
    if (is_best) {
      best_loss = monitored;
      best_epoch = epoch;
      best = c.network().params();
    }
    log.push_back(e);
    if (config.on_epoch) config.on_epoch(e, is_best);
  }
  c.network().params() = best;

  ControllerRecord& r = c.record;
  r.objective = request.objective.text();
  for (const Constraint& k : request.constraints) r.constraints.push_back(k.text());
  r.constraint_sigmas = request.constraint_sigmas;
  r.grid = request.grid;
  r.seed = config.seed;
  r.images = labels.size();
  r.skipped = labels.size() - usable.size();
  r.labels = labels;
  r.train.assign(train.begin(), train.end());
  r.validation.assign(val.begin(), val.end());
  r.log = std::move(log);
  r.epochs = config.epochs;
  r.best_epoch = best_epoch;
  r.best_validation_loss = best_loss;
  r.fit_wall_s = seconds_since(t0);
  r.photoinj_version = photoinj::version();
  return c;
}

// ---------------------------------------------------------------------------------------------------------------
// Applying it

const char* to_string(UnsureReason r) {
  switch (r) {
    case UnsureReason::ImageOutsideDomain: return "image_outside_domain";
    case UnsureReason::SettingOutsideBounds: return "setting_outside_bounds";
    case UnsureReason::ConstraintViolated: return "constraint_violated";
    case UnsureReason::ObjectiveUncertain: return "objective_uncertain";
  }
  return "?";
}

OptimizeRequest controller_request(const Controller& c, const Model& model, int grid) {
  OptimizeRequest r;
  r.output_keys = model.output_keys();
  r.objective = Objective::parse(c.record.objective, "the controller's objective");
  for (const std::string& k : c.record.constraints)
    r.constraints.push_back(Constraint::parse(k, "the controller's constraint"));
  r.constraint_sigmas = c.record.constraint_sigmas;
  r.phase_range_deg = c.phase_range_deg;
  r.solenoid_range = c.solenoid_range;
  r.particles_ref = model.record.particles_ref;
  r.grid = grid;
  return r;
}

ControlResult apply_controller(const Controller& c, const Model& model, const std::vector<float>& image,
                               const ControlOptions& options) {
  if (c.image_height() != model.image_height() || c.image_width() != model.image_width())
    throw InputError("the controller takes " + std::to_string(c.image_height()) + "x" +
                     std::to_string(c.image_width()) + " images, the surrogate " +
                     std::to_string(model.image_height()) + "x" + std::to_string(model.image_width()));
  if (image.size() != static_cast<std::size_t>(c.image_height()) * static_cast<std::size_t>(c.image_width()))
    throw InputError("apply_controller: the image has " + std::to_string(image.size()) + " pixels");
  ControlResult res;
  const OptimizeRequest req = controller_request(c, model, options.check_grid);
  auto t0 = std::chrono::steady_clock::now();
  res.setting = c.predict(image.data());
  res.controller_wall_s = seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  const Model::ImageSweep sweep(model, image.data());
  res.beam = sweep.predict_with_spread({res.setting.phase_deg}, {res.setting.solenoid})[0];
  res.surrogate_wall_s = seconds_since(t0);
  res.objective = quantity(req.objective.key, res.beam, req.particles_ref);

  auto flag = [&res](UnsureReason why, const std::string& message) {
    if (std::find(res.reasons.begin(), res.reasons.end(), why) == res.reasons.end()) res.reasons.push_back(why);
    res.messages.push_back(message);
  };
  // The surrogate's own guardrails (domain.hpp): the image's statistics and the setting against its training data.
  for (const OutOfDomain& o : outside_domain(model.record.domain, image.data(), model.image_height(),
                                             model.image_width(), res.setting.phase_deg, res.setting.solenoid))
    flag(o.key == "phase_deg" || o.key == "solenoid" ? UnsureReason::SettingOutsideBounds
                                                     : UnsureReason::ImageOutsideDomain,
         o.message() + " (the surrogate's training domain)");
  // The bounds the controller was taught (the labels all lie inside them; a choice outside is extrapolation).
  auto outside = [](double v, const std::array<double, 2>& r) {
    const double slack = 1e-9 * (r[1] - r[0]);
    return v < r[0] - slack || v > r[1] + slack;
  };
  char buf[256];
  if (outside(res.setting.phase_deg, c.phase_range_deg)) {
    std::snprintf(buf, sizeof buf, "phase_deg = %g is outside the controller's bounds [%g, %g]", res.setting.phase_deg,
                  c.phase_range_deg[0], c.phase_range_deg[1]);
    flag(UnsureReason::SettingOutsideBounds, buf);
  }
  if (outside(res.setting.solenoid, c.solenoid_range)) {
    std::snprintf(buf, sizeof buf, "solenoid = %g is outside the controller's bounds [%g, %g]", res.setting.solenoid,
                  c.solenoid_range[0], c.solenoid_range[1]);
    flag(UnsureReason::SettingOutsideBounds, buf);
  }
  for (const Constraint& k : req.constraints) {
    OptimizeRequest one = req;
    one.constraints = {k};
    if (!feasible(one, res.beam)) {
      std::snprintf(buf, sizeof buf, "%s fails at the choice: the surrogate predicts %s = %g", k.text().c_str(),
                    k.key.c_str(), quantity(k.key, res.beam, req.particles_ref).mean);
      flag(UnsureReason::ConstraintViolated, buf);
    }
  }
  // The objective's uncertainty: calibrated where the model is, else the members' spread; none for one network.
  res.objective_uncertainty = std::isfinite(res.objective.uncertainty) ? res.objective.uncertainty
                              : model.n_members() > 1                  ? res.objective.spread
                                                                       : std::nan("");
  if (std::isfinite(res.objective_uncertainty) &&
      res.objective_uncertainty > options.uncertainty_fraction * std::abs(res.objective.mean)) {
    std::snprintf(buf, sizeof buf, "%s = %g has %s %g, more than %g of its value", req.objective.key.c_str(),
                  res.objective.mean, model.calibrated() ? "a calibrated uncertainty" : "an ensemble spread",
                  res.objective_uncertainty, options.uncertainty_fraction);
    flag(UnsureReason::ObjectiveUncertain, buf);
  }
  res.unsure = !res.reasons.empty();

  if (options.check) {
    res.checked = true;
    res.search = optimize(req, model_evaluator(model, image));
    if (res.search.status == OptimizeStatus::Optimal) {
      const double sign = req.objective.sense == Sense::Minimize ? 1.0 : -1.0;
      res.objective_gap =
          sign * (res.objective.mean - res.search.optimum.objective) / std::abs(res.search.optimum.objective);
    } else {
      res.objective_gap = std::nan("");
    }
  }
  return res;
}

// ---------------------------------------------------------------------------------------------------------------
// File

void Controller::save(const std::string& path) const {
  write_atomically(path, [&](const std::string& tmp) {
    h5::Handle f = h5::create_file(tmp);
    const Architecture& a = architecture();
    h5::set_attr(f, "format", std::string(kFormat));
    h5::set_attr(f, "format_version", kFormatVersion);
    h5::set_attr(f, "photoinj_version", std::string(photoinj::version()));
    h5::set_attr(f, "image_height", static_cast<std::int64_t>(image_height()));
    h5::set_attr(f, "image_width", static_cast<std::int64_t>(image_width()));
    h5::set_attr(f, "fov_m", fov_m);
    h5::set_attr(f, "architecture", a.str());
    write_architecture(f, a);
    // Weights as float (the network's own precision: the round trip is bit for bit), one dataset per block.
    const Vec<float>& p = net_.params();
    for (const ParamBlock& b : net_.blocks()) {
      char name[64];
      std::snprintf(name, sizeof name, "/weights/layer%02d_%s/%s", b.layer, to_string(a.layers[b.layer].kind).c_str(),
                    b.bias ? "b" : "W");
      std::vector<hsize_t> dims(b.dims.begin(), b.dims.end());
      h5::write(f, name, p.data() + b.offset, dims);
    }
    h5::write(f, "/normalization/image_mean", std::vector<double>{norm_.image_mean});
    h5::write(f, "/normalization/image_std", std::vector<double>{norm_.image_std});
    h5::write_strings(f, "/normalization/setting_keys", {"phase_deg", "solenoid"});
    h5::write(f, "/normalization/setting_mean",
              std::vector<double>(norm_.setting_mean.begin(), norm_.setting_mean.end()));
    h5::write(f, "/normalization/setting_std", std::vector<double>(norm_.setting_std.begin(), norm_.setting_std.end()));
    h5::write(f, "/bounds/phase_deg", std::vector<double>(phase_range_deg.begin(), phase_range_deg.end()));
    h5::write(f, "/bounds/solenoid", std::vector<double>(solenoid_range.begin(), solenoid_range.end()));

    const ControllerRecord& r = record;
    {
      h5::Handle g = h5::group(f, "/training");
      h5::set_attr(g, "model_file", r.model_file);
      h5::set_attr(g, "model_sha256", r.model_sha256);
      h5::set_attr(g, "objective", r.objective);
      h5::set_attr(g, "constraint_sigmas", r.constraint_sigmas);
      h5::set_attr(g, "grid", static_cast<std::int64_t>(r.grid));
      h5::set_attr(g, "family_file", r.family_file);
      h5::set_attr(g, "family_sha256", r.family_sha256);
      h5::set_attr_uint64(g, "family_seed", r.family_seed);
      h5::set_attr_uint64(g, "seed", r.seed);
      h5::set_attr(g, "images", static_cast<std::int64_t>(r.images));
      h5::set_attr(g, "skipped", static_cast<std::int64_t>(r.skipped));
      h5::set_attr(g, "epochs", static_cast<std::int64_t>(r.epochs));
      h5::set_attr(g, "best_epoch", static_cast<std::int64_t>(r.best_epoch));
      h5::set_attr(g, "best_validation_loss", r.best_validation_loss);
      h5::set_attr(g, "label_wall_s", r.label_wall_s);
      h5::set_attr(g, "fit_wall_s", r.fit_wall_s);
      h5::set_attr(g, "photoinj_version", r.photoinj_version);
    }
    h5::write_strings(f, "/training/constraints", r.constraints);
    std::vector<std::string> lasers;
    std::vector<std::int32_t> feasible;
    std::vector<double> phase, solenoid, objective;
    for (const ControllerLabel& l : r.labels) {
      lasers.push_back(l.laser);
      feasible.push_back(l.feasible ? 1 : 0);
      phase.push_back(l.setting.phase_deg);
      solenoid.push_back(l.setting.solenoid);
      objective.push_back(l.objective);
    }
    h5::write_strings(f, "/labels/laser", lasers);
    h5::write(f, "/labels/feasible", feasible);
    h5::write(f, "/labels/phase_deg", phase);
    h5::write(f, "/labels/solenoid", solenoid);
    h5::write(f, "/labels/objective", objective);
    h5::write(f, "/training/splits/train", r.train);
    h5::write(f, "/training/splits/validation", r.validation);
    std::vector<std::int32_t> epoch;
    std::vector<double> lr, tl, vl, wall;
    for (const EpochRecord& e : r.log) {
      epoch.push_back(e.epoch);
      lr.push_back(e.learning_rate);
      tl.push_back(e.train_loss);
      vl.push_back(e.validation_loss);
      wall.push_back(e.wall_s);
    }
    h5::write(f, "/training/log/epoch", epoch);
    h5::write(f, "/training/log/learning_rate", lr);
    h5::write(f, "/training/log/train_loss", tl);
    h5::write(f, "/training/log/validation_loss", vl);
    h5::write(f, "/training/log/wall_s", wall);
    h5::flush(f);
    f.close(tmp);
  });
}

namespace {

std::vector<double> read_n(hid_t f, const std::string& obj, std::size_t n) {
  std::vector<double> v = h5::read<double>(f, obj);
  if (v.size() != n) throw InputError(obj + " has " + std::to_string(v.size()) + " values, not " + std::to_string(n));
  for (double x : v)
    if (!std::isfinite(x)) throw InputError(obj + ": a value is not finite");
  return v;
}

Controller load_controller(const std::string& path) {
  h5::Handle f = h5::open_file(path);
  if (!h5::has_attr(f, "format") || h5::get_attr_string(f, "format") != kFormat)
    throw InputError("no attribute format = \"" + std::string(kFormat) + "\" (not a photoinj controller)");
  const std::int64_t fv = h5::get_attr_int(f, "format_version");
  if (fv != kFormatVersion)
    throw InputError("format_version " + std::to_string(fv) + " (this photoinj reads " +
                     std::to_string(kFormatVersion) + ")");
  const Architecture a = read_architecture(f);
  if (a.n_scalars != 0 || a.n_outputs() != 2)
    throw InputError("the architecture has " + std::to_string(a.n_scalars) + " scalar inputs and " +
                     std::to_string(a.n_outputs()) + " outputs; a controller has 0 and 2");
  ControllerNormalization n;
  n.image_mean = read_n(f, "/normalization/image_mean", 1)[0];
  n.image_std = read_n(f, "/normalization/image_std", 1)[0];
  const auto sm = read_n(f, "/normalization/setting_mean", 2), ss = read_n(f, "/normalization/setting_std", 2);
  n.setting_mean = {sm[0], sm[1]};
  n.setting_std = {ss[0], ss[1]};
  if (!(n.image_std > 0 && n.setting_std[0] > 0 && n.setting_std[1] > 0))
    throw InputError("/normalization holds a non-positive scale");
  Controller c(a, n);
  Vec<float>& p = c.network().params();
  for (const ParamBlock& b : c.network().blocks()) {
    char name[64];
    std::snprintf(name, sizeof name, "/weights/layer%02d_%s/%s", b.layer, to_string(a.layers[b.layer].kind).c_str(),
                  b.bias ? "b" : "W");
    std::vector<hsize_t> dims;
    const std::vector<float> v = h5::read<float>(f, name, &dims);
    if (dims != std::vector<hsize_t>(b.dims.begin(), b.dims.end()))
      throw InputError(std::string(name) + ": shape does not match the architecture");
    for (float x : v)
      if (!std::isfinite(x)) throw InputError(std::string(name) + ": non-finite weight");
    std::copy(v.begin(), v.end(), p.data() + b.offset);
  }
  const auto pr = read_n(f, "/bounds/phase_deg", 2), sr = read_n(f, "/bounds/solenoid", 2);
  c.phase_range_deg = {pr[0], pr[1]};
  c.solenoid_range = {sr[0], sr[1]};
  if (!(pr[0] < pr[1] && sr[0] < sr[1])) throw InputError("/bounds: a range is empty (min must be below max)");
  c.fov_m = h5::get_attr_double(f, "fov_m");

  ControllerRecord& r = c.record;
  {
    h5::Handle g = h5::group(f, "/training", false);
    r.model_file = h5::get_attr_string(g, "model_file");
    r.model_sha256 = h5::get_attr_string(g, "model_sha256");
    r.objective = h5::get_attr_string(g, "objective");
    r.constraint_sigmas = h5::get_attr_double(g, "constraint_sigmas");
    r.grid = static_cast<int>(h5::get_attr_int(g, "grid"));
    r.family_file = h5::get_attr_string(g, "family_file");
    r.family_sha256 = h5::get_attr_string(g, "family_sha256");
    r.family_seed = h5::get_attr_uint64(g, "family_seed");
    r.seed = h5::get_attr_uint64(g, "seed");
    r.images = static_cast<std::size_t>(h5::get_attr_int(g, "images"));
    r.skipped = static_cast<std::size_t>(h5::get_attr_int(g, "skipped"));
    r.epochs = static_cast<int>(h5::get_attr_int(g, "epochs"));
    r.best_epoch = static_cast<int>(h5::get_attr_int(g, "best_epoch"));
    r.best_validation_loss = h5::get_attr_double(g, "best_validation_loss");
    r.label_wall_s = h5::get_attr_double(g, "label_wall_s");
    r.fit_wall_s = h5::get_attr_double(g, "fit_wall_s");
    r.photoinj_version = h5::get_attr_string(g, "photoinj_version");
  }
  // The objective and constraints must read back (control re-runs the search for them).
  (void)Objective::parse(r.objective, "/training@objective");
  r.constraints = h5::read_strings(f, "/training/constraints");
  for (const std::string& k : r.constraints) (void)Constraint::parse(k, "/training/constraints");
  const auto lasers = h5::read_strings(f, "/labels/laser");
  const auto feasible = h5::read<std::int32_t>(f, "/labels/feasible");
  const auto phase = h5::read<double>(f, "/labels/phase_deg"), sol = h5::read<double>(f, "/labels/solenoid"),
             obj = h5::read<double>(f, "/labels/objective");
  const std::size_t nl = lasers.size();
  if (feasible.size() != nl || phase.size() != nl || sol.size() != nl || obj.size() != nl || nl != r.images)
    throw InputError("/labels: columns differ in length or from /training@images");
  for (std::size_t i = 0; i < nl; ++i) r.labels.push_back({lasers[i], feasible[i] != 0, {phase[i], sol[i]}, obj[i]});
  r.train = h5::read<std::int64_t>(f, "/training/splits/train");
  r.validation = h5::read<std::int64_t>(f, "/training/splits/validation");
  const auto epoch = h5::read<std::int32_t>(f, "/training/log/epoch");
  const auto lr = h5::read<double>(f, "/training/log/learning_rate");
  const auto tl = h5::read<double>(f, "/training/log/train_loss");
  const auto vl = h5::read<double>(f, "/training/log/validation_loss");
  const auto wall = h5::read<double>(f, "/training/log/wall_s");
  if (lr.size() != epoch.size() || tl.size() != epoch.size() || vl.size() != epoch.size() ||
      wall.size() != epoch.size())
    throw InputError("/training/log: columns differ in length");
  for (std::size_t i = 0; i < epoch.size(); ++i) r.log.push_back({epoch[i], "adam", lr[i], tl[i], vl[i], wall[i]});
  return c;
}

}  // namespace

Controller Controller::load(const std::string& path) {
  try {
    return load_controller(path);
  } catch (const Error& e) {
    const std::string what = e.what();
    if (what.rfind(path, 0) == 0) throw InputError(what);
    throw InputError(path + ": not a valid photoinj controller: " + what);
  }
}

}  // namespace photoinj::surrogate
