// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/surrogate/trainer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <limits>
#include <map>
#include <memory>
#include <sstream>

#include "photoinj/common/error.hpp"
#include "photoinj/common/version.hpp"
#include "photoinj/surrogate/optimizer.hpp"
#include "photoinj/surrogate/rng.hpp"

namespace photoinj::surrogate {

namespace {

std::size_t resolve(const SplitSize& s, std::size_t available) {
  switch (s.kind) {
    case SplitSize::Kind::Count: return static_cast<std::size_t>(s.value);
    case SplitSize::Kind::Fraction: return static_cast<std::size_t>(std::llround(s.value * double(available)));
    case SplitSize::Kind::Rest: return available;
  }
  return 0;
}

// Random-stream identifiers of one seed (see Rng).
constexpr std::uint64_t kStreamSplit = 3, kStreamShuffle = 2, kStreamMixup = 4, kStreamQuarterTurn = 5;

}  // namespace

Splits make_splits(const Dataset& data, const FilterResult& filtered, const TrainConfig::Split& cfg,
                   std::uint64_t seed) {
  Splits s;
  std::vector<bool> held(data.n_lasers(), false);
  if (cfg.test == "list") {
    for (std::int64_t i : cfg.test_lasers) {
      if (i < 0 || static_cast<std::size_t>(i) >= data.n_lasers())
        throw InputError("split.test_lasers: " + std::to_string(i) + " is not a laser index of " + data.path + " (0.." +
                         std::to_string(data.n_lasers() - 1) + ")");
      held[static_cast<std::size_t>(i)] = true;
    }
    for (const std::string& spec : cfg.test_laser_specs) {
      auto it = std::find(data.lasers.begin(), data.lasers.end(), spec);
      if (it == data.lasers.end())
        throw InputError("split.test_lasers: '" + spec + "' is not one of the lasers of " + data.path);
      held[static_cast<std::size_t>(it - data.lasers.begin())] = true;
    }
  } else if (cfg.test == "auto") {
    // Per kind with >= 3 distributions that have usable points: hold out the one of median rms image size, so the
    // test asks the network to interpolate between distributions it has seen rather than to extrapolate.
    std::vector<std::size_t> points_of(data.n_lasers(), 0);
    for (std::size_t i : filtered.kept) ++points_of[static_cast<std::size_t>(data.laser_index[i])];
    std::map<std::string, std::vector<std::pair<double, std::size_t>>> by_kind;
    for (std::size_t l = 0; l < data.n_lasers(); ++l)
      if (points_of[l] > 0)
        by_kind[laser_kind(data.lasers[l])].push_back({image_rms_px(data.image(l), data.height, data.width), l});
    for (auto& [kind, v] : by_kind) {
      if (v.size() < 3) continue;
      std::stable_sort(v.begin(), v.end());
      held[v[v.size() / 2].second] = true;
    }
  }
  for (std::size_t l = 0; l < data.n_lasers(); ++l)
    if (held[l]) s.test_lasers.push_back(l);

  std::vector<std::size_t> pool;
  for (std::size_t i : filtered.kept)
    (held[static_cast<std::size_t>(data.laser_index[i])] ? s.test : pool).push_back(i);
  if (pool.empty())
    throw InputError(data.path + ": every point that passes the filter belongs to a held-out test distribution; " +
                     "hold out fewer ([split] test)");
  Rng rng(seed, kStreamSplit);
  rng.shuffle(pool);
  std::size_t n_val, n_train;
  if (cfg.validation.kind == SplitSize::Kind::Rest) {
    n_train = resolve(cfg.train, pool.size());
    n_val = n_train <= pool.size() ? pool.size() - n_train : 0;
  } else {
    n_val = resolve(cfg.validation, pool.size());
    n_train = cfg.train.kind == SplitSize::Kind::Rest ? (n_val <= pool.size() ? pool.size() - n_val : 0)
                                                      : resolve(cfg.train, pool.size());
  }
  if (n_train + n_val > pool.size())
    throw InputError(data.path + ": split asks for " + std::to_string(n_train) + " training + " +
                     std::to_string(n_val) + " validation points but only " + std::to_string(pool.size()) +
                     " are available (" + std::to_string(filtered.kept.size()) + " pass the filter, " +
                     std::to_string(s.test.size()) + " are held out for test)");
  if (n_train == 0) throw InputError(data.path + ": the training split is empty ([split] train)");
  s.validation.assign(pool.begin(), pool.begin() + static_cast<std::ptrdiff_t>(n_val));
  s.train.assign(pool.begin() + static_cast<std::ptrdiff_t>(n_val),
                 pool.begin() + static_cast<std::ptrdiff_t>(n_val + n_train));
  std::sort(s.validation.begin(), s.validation.end());
  std::sort(s.train.begin(), s.train.end());
  return s;
}

Normalization fit_normalization(const Dataset& data, const std::vector<std::size_t>& points,
                                const std::vector<bool>& log_output, bool image_moments) {
  Normalization n;
  n.set_outputs(data.output_keys);
  if (!log_output.empty()) {
    if (log_output.size() != n.n_outputs())
      throw Error("fit_normalization: " + std::to_string(log_output.size()) + " log flags for " +
                  std::to_string(n.n_outputs()) + " outputs");
    n.log_output = log_output;
  }
  n.image_moments = image_moments;
  if (points.empty()) throw Error("fit_normalization: no points");
  // Standard deviation from the centred sum of squares; a constant input or output carries no information and
  // keeps a unit scale (it is 0 after normalization).
  auto scale = [](double centred_sum2, double count, double mean) {
    const double sd = std::sqrt(centred_sum2 / count);
    return sd > 1e-12 * std::max(1.0, std::abs(mean)) ? sd : 1.0;
  };
  // Images: every pixel of every training point's image (a laser counted once per point that uses it); two passes.
  std::vector<double> uses(data.n_lasers(), 0);
  for (std::size_t i : points) uses[static_cast<std::size_t>(data.laser_index[i])] += 1;
  double sum = 0, count = 0;
  for (std::size_t l = 0; l < data.n_lasers(); ++l) {
    if (uses[l] == 0) continue;
    double sl = 0;
    for (std::size_t j = 0; j < data.image_size(); ++j) sl += data.image(l)[j];
    sum += uses[l] * sl;
    count += uses[l] * double(data.image_size());
  }
  n.image_mean = sum / count;
  double ss = 0;
  for (std::size_t l = 0; l < data.n_lasers(); ++l) {
    if (uses[l] == 0) continue;
    double sl = 0;
    for (std::size_t j = 0; j < data.image_size(); ++j)
      sl += (data.image(l)[j] - n.image_mean) * (data.image(l)[j] - n.image_mean);
    ss += uses[l] * sl;
  }
  n.image_std = scale(ss, count, n.image_mean);

  auto fit = [&](auto value, double& mean, double& sd) {
    double m = 0;
    for (std::size_t i : points) m += value(i);
    m /= double(points.size());
    double v = 0;
    for (std::size_t i : points) v += (value(i) - m) * (value(i) - m);
    mean = m;
    sd = scale(v, double(points.size()), m);
  };
  fit([&](std::size_t i) { return data.phase_deg[i]; }, n.scalar_mean[0], n.scalar_std[0]);
  fit([&](std::size_t i) { return data.solenoid[i]; }, n.scalar_mean[1], n.scalar_std[1]);
  if (image_moments) {  // each point weighted by its laser's rms widths, like the images above
    std::vector<std::array<double, 2>> rms(data.n_lasers());
    for (std::size_t l = 0; l < data.n_lasers(); ++l)
      if (uses[l] > 0) rms[l] = image_rms_widths_px(data.image(l), data.height, data.width);
    for (std::size_t k = 0; k < 2; ++k)
      fit([&](std::size_t i) { return rms[static_cast<std::size_t>(data.laser_index[i])][k]; }, n.moment_mean[k],
          n.moment_std[k]);
  }
  for (std::size_t k = 0; k < n.n_outputs(); ++k)
    fit([&](std::size_t i) { return n.log_output[k] ? std::log(data.outputs[i][k]) : data.outputs[i][k]; },
        n.output_mean[k], n.output_std[k]);
  return n;
}

std::vector<std::vector<std::size_t>> mixup_partners(const Dataset& data, const std::vector<std::size_t>& train) {
  std::map<std::pair<long long, long long>, std::vector<std::size_t>> by_setting;
  for (std::size_t i : train)
    by_setting[{std::llround(data.phase_deg[i] * 1e6), std::llround(data.solenoid[i] * 1e9)}].push_back(i);
  std::vector<std::vector<std::size_t>> partners(data.n_points());
  for (const auto& [setting, points] : by_setting)
    for (std::size_t i : points)
      for (std::size_t j : points)
        if (data.laser_index[j] != data.laser_index[i]) partners[i].push_back(j);
  return partners;
}

namespace {

/// The normalized inputs and standardized targets of a set of points, gathered column by column.
struct Batch {
  Mat<float> images, scalars, targets;
};

class Gatherer {
 public:
  /// `quarter_turns`: also prepare every laser's image turned a quarter turn (TrainConfig::Augment).
  Gatherer(const Dataset& d, const Model& m, bool quarter_turns) : d_(d), m_(m) {
    m.check_outputs(d);
    const Index hw = static_cast<Index>(d.image_size());
    laser_images_.resize(hw, static_cast<Index>(d.n_lasers()));
    for (std::size_t l = 0; l < d.n_lasers(); ++l) m.normalize_image(d.image(l), laser_images_.col(Index(l)).data());
    if (quarter_turns) {
      turned_outputs_ = quarter_turn_outputs(d.output_keys);
      turned_raw_.resize(d.n_lasers());
      turned_images_.resize(hw, static_cast<Index>(d.n_lasers()));
      for (std::size_t l = 0; l < d.n_lasers(); ++l) {
        turned_raw_[l] = quarter_turn(d.image(l), d.height, d.width);
        m.normalize_image(turned_raw_[l].data(), turned_images_.col(Index(l)).data());
      }
    }
  }
  /// Mixup: column j of `b` (gathered for some point) becomes lam * itself + (1 - lam) * point `partner`'s inputs
  /// and standardized targets, the partner turned as column j is (`turned`). The normalization is affine, so
  /// mixing normalized images is normalizing the mix.
  void mix(Batch& b, Index j, std::size_t partner, double lam, bool turned) const {
    Batch p;
    resize(p, 1);
    fill(p, 0, partner, turned);
    const float l = static_cast<float>(lam), m = 1.0f - l;
    b.images.col(j) = l * b.images.col(j) + m * p.images.col(0);
    b.scalars.col(j) = l * b.scalars.col(j) + m * p.scalars.col(0);
    b.targets.col(j) = l * b.targets.col(j) + m * p.targets.col(0);
  }
  /// The points idx[0..n) as columns; column j turned a quarter turn where turned[j] (null: none).
  void gather(const std::size_t* idx, std::size_t n, Batch& b, const std::vector<char>* turned = nullptr) const {
    resize(b, n);
    for (std::size_t j = 0; j < n; ++j) fill(b, Index(j), idx[j], turned && (*turned)[j]);
  }

 private:
  void resize(Batch& b, std::size_t n) const {
    const Index B = static_cast<Index>(n);
    b.images.resize(laser_images_.rows(), B);
    b.scalars.resize(m_.normalization().n_scalar_inputs(), B);
    b.targets.resize(Index(m_.n_outputs()), B);
  }
  /// Column j: point i, or point i with its beam turned a quarter turn about the axis (image turned, x and y
  /// targets exchanged, image-moment inputs from the turned image).
  void fill(Batch& b, Index j, std::size_t i, bool turned) const {
    const std::size_t l = static_cast<std::size_t>(d_.laser_index[i]);
    const Normalization& nm = m_.normalization();
    b.images.col(j) = turned ? turned_images_.col(Index(l)) : laser_images_.col(Index(l));
    m_.normalize_scalars(turned ? turned_raw_[l].data() : d_.image(l), d_.phase_deg[i], d_.solenoid[i],
                         b.scalars.col(j).data());
    for (std::size_t k = 0; k < m_.n_outputs(); ++k) {
      const double v = turned ? turned_outputs_[k].sign * d_.outputs[i][turned_outputs_[k].from] : d_.outputs[i][k];
      b.targets(Index(k), j) = static_cast<float>(nm.standardized_output(k, v));
    }
  }

  const Dataset& d_;
  const Model& m_;
  Mat<float> laser_images_, turned_images_;
  std::vector<std::vector<float>> turned_raw_;
  std::vector<TurnedOutput> turned_outputs_;  ///< the targets of a turned beam (quarter_turn_outputs)
};

struct Stage {
  std::string optimizer;
  int epochs;
};

std::vector<Stage> stages_of(const TrainConfig& c) {
  const auto& o = c.optimizer;
  if (o.schedule == "adam") return {{"adam", c.epochs}};
  if (o.schedule == "adadelta") return {{"adadelta", c.epochs}};
  const int first = std::clamp(static_cast<int>(std::lround(o.adadelta_fraction * c.epochs)), 1, c.epochs);
  std::vector<Stage> s{{"adadelta", first}};
  if (c.epochs > first) s.push_back({"adam", c.epochs - first});
  return s;
}

/// What every member's training shares.
struct MemberContext {
  const TrainInputs& in;
  const TrainConfig& cfg;
  const Splits& splits;
  const Gatherer& gather;
  const Batch& val;                                       ///< the validation points, gathered once
  const std::vector<std::vector<std::size_t>>& partners;  ///< mixup partners per point (empty without mixup)
  std::chrono::steady_clock::time_point t0;
};

/// Trains one network (already initialized) with the optimizer stages, early stopping on the validation loss and
/// the best epoch's weights kept; `seed` drives the shuffling. Returns its log and best epoch.
MemberRecord train_member(Network<float>& net, std::uint64_t seed, const MemberContext& c) {
  const auto t_member = std::chrono::steady_clock::now();
  const TrainConfig& cfg = c.cfg;
  const bool has_val = !c.splits.validation.empty();
  MemberRecord r;
  r.seed = seed;
  Rng shuffle(seed, kStreamShuffle);
  Rng mixing(seed, kStreamMixup);         // drawn from only with mixup, so that without it nothing changes
  Rng turning(seed, kStreamQuarterTurn);  // likewise, only with quarter turns
  const double mixup = cfg.augment.mixup, alpha = cfg.augment.mixup_alpha, turn = cfg.augment.quarter_turn;
  std::vector<char> turned;
  std::vector<std::size_t> order = c.splits.train;
  Batch batch;
  Vec<float> grad, best_params = net.params();
  double best = std::numeric_limits<double>::infinity();
  int epoch = 0;
  for (const Stage& stage : stages_of(cfg)) {
    std::unique_ptr<Optimizer<float>> opt;
    if (stage.optimizer == "adam")
      opt = std::make_unique<Adam<float>>(net.n_params(), cfg.optimizer.adam);
    else
      opt = std::make_unique<Adadelta<float>>(net.n_params(), cfg.optimizer.adadelta);
    int wait = 0, lr_wait = 0;
    for (int e = 0; e < stage.epochs; ++e) {
      ++epoch;
      shuffle.shuffle(order);
      double sum = 0;
      for (std::size_t i0 = 0; i0 < order.size(); i0 += static_cast<std::size_t>(cfg.batch_size)) {
        const std::size_t n = std::min(order.size() - i0, static_cast<std::size_t>(cfg.batch_size));
        turned.assign(n, 0);
        if (turn > 0)
          for (std::size_t j = 0; j < n; ++j) turned[j] = turning.uniform() < turn;
        c.gather.gather(order.data() + i0, n, batch, &turned);
        if (mixup > 0)
          for (std::size_t j = 0; j < n; ++j) {
            const std::vector<std::size_t>& pool = c.partners[order[i0 + j]];
            if (pool.empty() || !(mixing.uniform() < mixup)) continue;
            const std::size_t partner = pool[mixing.below(pool.size())];
            c.gather.mix(batch, static_cast<Index>(j), partner, mixing.beta(alpha, alpha), turned[j]);
          }
        const double loss = net.loss_gradient(batch.images, batch.scalars, batch.targets, grad, cfg.loss);
        if (!std::isfinite(loss))
          throw NumericalError("training diverged at epoch " + std::to_string(epoch) + " (" + stage.optimizer +
                               "): the loss is not finite; lower the learning rate");
        opt->step(net.params(), grad);
        sum += loss * double(n);
      }
      EpochRecord rec;
      rec.epoch = epoch;
      rec.optimizer = stage.optimizer;
      rec.learning_rate = opt->learning_rate();
      rec.train_loss = sum / double(order.size());
      rec.validation_loss = has_val ? double(net.loss(c.val.images, c.val.scalars, c.val.targets, cfg.loss))
                                    : std::numeric_limits<double>::quiet_NaN();
      rec.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - c.t0).count();
      const double monitored = has_val ? rec.validation_loss : rec.train_loss;
      if (!std::isfinite(monitored))
        throw NumericalError("training diverged at epoch " + std::to_string(epoch) + " (" + stage.optimizer +
                             "): the validation loss is not finite; lower the learning rate");
      const bool improved = monitored < best;
      if (improved) {
        best = monitored;
        best_params = net.params();
        r.best_epoch = epoch;
        wait = lr_wait = 0;
      } else {
        ++wait;
        ++lr_wait;
      }
      r.log.push_back(rec);
      if (c.in.on_epoch) c.in.on_epoch(rec, improved);
      if (wait >= cfg.patience) break;
      if (stage.optimizer == "adam" && cfg.optimizer.lr_decay_patience > 0 &&
          lr_wait >= cfg.optimizer.lr_decay_patience && opt->learning_rate() > cfg.optimizer.min_lr) {
        opt->set_learning_rate(std::max(cfg.optimizer.min_lr, opt->learning_rate() * cfg.optimizer.lr_decay_factor));
        lr_wait = 0;
      }
    }
    // Each stage (and the result) continues from the best weights so far.
    net.params() = best_params;
  }
  r.best_validation_loss = best;
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_member).count();
  return r;
}

/// How many members of the checkpoint `c` can be taken into `fresh` (the model being trained, before its first
/// member): all of them (at most K), once `c` is shown to come from the same training. Throws InputError otherwise.
int resumable_members(const Model& c, const Model& fresh, int K, const std::string& path) {
  const TrainingRecord &a = c.record, &b = fresh.record;
  auto mismatch = [&](const std::string& what) {
    return InputError(path + ": cannot resume from it: its " + what +
                      " differs from this training's (a checkpoint of another run; remove it to start afresh)");
  };
  if (a.data_sha256 != b.data_sha256) throw mismatch("dataset (SHA-256 " + a.data_sha256 + ")");
  if (a.screen != b.screen) throw mismatch("screen '" + a.screen + "'");
  if (a.config_toml != b.config_toml) throw mismatch("resolved training config");
  if (a.init_from_sha256 != b.init_from_sha256) throw mismatch("starting model (--init-from)");
  if (a.train != b.train || a.validation != b.validation || a.test != b.test) throw mismatch("splits");
  if (a.photoinj_version != b.photoinj_version)
    throw mismatch("code version (" + a.photoinj_version + " against " + b.photoinj_version +
                   "; another build may train other members)");
  if (c.architecture().str() != fresh.architecture().str()) throw mismatch("architecture");
  if (a.members.size() + 1 != c.n_members()) throw mismatch("member records");
  return std::min(K, static_cast<int>(c.n_members()));
}
}  // namespace

Model train(const TrainInputs& in) {
  const auto t0 = std::chrono::steady_clock::now();
  const Dataset& d = *in.data;
  const TrainConfig& cfg = in.config;

  const FilterResult filtered = filter_points(d, cfg.data.transmission_min, cfg.data.particles);
  if (filtered.kept.empty())
    throw InputError(d.path + ": no point of screen '" + d.screen + "' passes the filter: " + filtered.summary());
  const Splits splits = make_splits(d, filtered, cfg.split, cfg.seed);

  Architecture arch;
  if (in.init) {
    arch = in.init->architecture();
    if (in.init->output_keys() != cfg.targets.outputs)
      throw InputError(in.init_path +
                       ": the model it starts from predicts other outputs than [targets] outputs (transfer keeps "
                       "the starting model's output layer)");
    if (cfg.model.image_moments && arch.n_scalars != 4)
      throw InputError(in.init_path +
                       ": [model] image_moments = true, but the model it starts from has no "
                       "image-moment inputs (transfer keeps the starting model's architecture)");
    if (arch.input.h != d.height || arch.input.w != d.width)
      throw InputError(in.init_path + ": the model starts from " + std::to_string(arch.input.h) + "x" +
                       std::to_string(arch.input.w) + " images but " + d.path + " has " + std::to_string(d.height) +
                       "x" + std::to_string(d.width));
  } else {
    PaperNetOptions o = cfg.model.net;
    o.input_pool = resolve_input_pool(cfg.model.input_pool, d.height, d.width);
    o.n_scalars = cfg.model.image_moments ? 4 : 2;
    o.n_outputs = static_cast<int>(cfg.targets.outputs.size());
    arch = paper_architecture(d.height, d.width, o);
  }

  // ln-learned outputs must be positive wherever a loss is taken (training and validation points).
  if (d.output_keys != cfg.targets.outputs)
    throw Error("train: " + d.path + " was read for other outputs than [targets] outputs");
  const std::vector<bool> log_output = cfg.targets.log_flags();
  for (std::size_t k = 0; k < log_output.size(); ++k) {
    if (!log_output[k]) continue;
    for (const auto* split : {&splits.train, &splits.validation})
      for (std::size_t i : *split)
        if (!(d.outputs[i][k] > 0))
          throw InputError(d.path + ": [targets] log asks for ln(" + d.output_keys[k] + ") but point " +
                           std::to_string(i) + " has " + d.output_keys[k] + " = " + std::to_string(d.outputs[i][k]) +
                           " at screen '" + d.screen + "' (only positive quantities can be learned as logs)");
  }
  // Image-moment inputs as the architecture has them (with --init-from, the starting model's choice).
  Model model(arch, fit_normalization(d, splits.train, log_output, arch.n_scalars == 4));
  model.fov_m = d.fov_m;
  model.energy_window = d.energy_window;
  TrainingRecord& r = model.record;
  r.data_file = d.path;
  r.data_sha256 = in.data_sha256;
  r.screen = d.screen;
  r.seed = cfg.seed;
  r.config_toml = cfg.to_toml();
  r.init_from = in.init ? in.init_path : "";
  r.init_from_sha256 = in.init ? in.init_sha256 : "";
  r.photoinj_version = photoinj::version();
  r.transmission_min = filtered.transmission_min;
  r.particles_ref = filtered.particles_ref;
  r.lasers = d.lasers;
  auto to64 = [](const std::vector<std::size_t>& v) { return std::vector<std::int64_t>(v.begin(), v.end()); };
  r.train = to64(splits.train);
  r.validation = to64(splits.validation);
  r.test = to64(splits.test);
  r.test_lasers = to64(splits.test_lasers);
  r.domain = training_domain(d, splits.train);

  if (in.on_info) {
    std::ostringstream os;
    os << d.path << " screen " << d.screen << ": " << filtered.summary() << "\n";
    os << "splits: " << splits.train.size() << " train, " << splits.validation.size() << " validation (random), "
       << splits.test.size() << " test (held-out distributions:";
    if (splits.test_lasers.empty()) os << " none";
    for (std::size_t l : splits.test_lasers) os << " " << d.lasers[l];
    os << ")\nnetwork: " << arch.str() << " (" << model.network().n_params() << " parameters)"
       << (in.init ? ", weights from " + in.init_path : ", Glorot-uniform weights, N(0, 0.01) biases") << "\n";
    if (in.init && cfg.ensemble > 1 && in.init->n_members() < static_cast<std::size_t>(cfg.ensemble))
      os << "note: " << in.init_path << " has " << in.init->n_members() << " member(s) for " << cfg.ensemble
         << ": members k and k + " << in.init->n_members()
         << " start from the same weights and differ only in their batch order (a smaller spread); "
            "an ensemble gun model gives each its own start\n";
    os << "training: "
       << (cfg.ensemble > 1 ? "an ensemble of " + std::to_string(cfg.ensemble) + " networks, each " : "");
    for (const Stage& s : stages_of(cfg)) os << s.optimizer << " up to " << s.epochs << " epochs; ";
    os << "batch " << cfg.batch_size << ", early stopping after " << cfg.patience
       << " epochs without a better validation loss; loss "
       << (cfg.loss.kind == Loss::Kind::Huber ? "Huber, delta " + std::to_string(cfg.loss.huber_delta) + " sd"
                                              : std::string("mean squared error"))
       << " on standardized outputs";
    in.on_info(os.str());
  }

  if (cfg.augment.quarter_turn > 0 && d.height != d.width)
    throw InputError(d.path + ": [augment] quarter_turn = " + std::to_string(cfg.augment.quarter_turn) + ", but its " +
                     std::to_string(d.height) + "x" + std::to_string(d.width) +
                     " images are not square (a quarter turn does not map the pixel grid onto itself)");
  const Gatherer gather(d, model, cfg.augment.quarter_turn > 0);
  Batch val;
  if (!splits.validation.empty()) gather.gather(splits.validation.data(), splits.validation.size(), val);
  const std::vector<std::vector<std::size_t>> partners =
      cfg.augment.mixup > 0 ? mixup_partners(d, splits.train) : std::vector<std::vector<std::size_t>>{};
  if (cfg.augment.mixup > 0) {
    std::size_t with = 0;
    for (std::size_t i : splits.train) with += partners[i].empty() ? 0 : 1;
    if (with == 0)
      throw InputError(d.path + ": [augment] mixup = " + std::to_string(cfg.augment.mixup) +
                       ", but no training point has a point of another distribution at its phase and solenoid");
    if (in.on_info) {
      std::ostringstream os;
      os << "mixup: probability " << cfg.augment.mixup << ", lambda ~ Beta(" << cfg.augment.mixup_alpha << ", "
         << cfg.augment.mixup_alpha << "); " << with << " of " << splits.train.size()
         << " training points have a partner of another distribution at their setting";
      in.on_info(os.str());
    }
  }
  if (cfg.augment.quarter_turn > 0 && in.on_info)
    in.on_info("quarter turns: probability " + std::to_string(cfg.augment.quarter_turn) +
               " per training sample and epoch, image turned by 90 degrees and the targets with it "
               "(x and y exchanged, the centroid turned as a vector)");
  const MemberContext ctx{in, cfg, splits, gather, val, partners, t0};

  const int K = cfg.ensemble;
  const int resumed = in.resume ? resumable_members(*in.resume, model, K, in.resume_path) : 0;
  for (int k = 0; k < K; ++k) {
    Network<float>& member = k == 0 ? model.network() : model.add_member();
    const std::uint64_t seed = member_seed(cfg.seed, k);
    MemberRecord rec;
    if (k < resumed) {
      member.params() = in.resume->member(static_cast<std::size_t>(k)).params();
      const TrainingRecord& c = in.resume->record;
      rec = k == 0 ? MemberRecord{c.seed, c.log, c.best_epoch, c.best_validation_loss, c.wall_s}
                   : c.members[static_cast<std::size_t>(k - 1)];
      if (in.on_info)
        in.on_info("ensemble member " + std::to_string(k + 1) + "/" + std::to_string(K) + " (seed " +
                   std::to_string(seed) + "): taken from " + in.resume_path);
    } else {
      // Transfer: member k starts from the initial model's member k (cycling when it has fewer).
      if (in.init)
        member.params() = in.init->member(static_cast<std::size_t>(k) % in.init->n_members()).params();
      else
        member.initialize(seed);
      if (in.on_member && K > 1) in.on_member(k, K, seed);
      rec = train_member(member, seed, ctx);
    }
    if (k == 0) {
      r.log = std::move(rec.log);
      r.best_epoch = rec.best_epoch;
      r.best_validation_loss = rec.best_validation_loss;
      r.wall_s = rec.wall_s;
    } else {
      r.members.push_back(std::move(rec));
    }
    if (in.on_member_done && K > 1 && k + 1 < K && k >= resumed) in.on_member_done(model);
  }
  // The ensemble's uncertainty, calibrated on the validation split (calibration.hpp): u = c * spread with
  // mean +- 2u covering 95.45% of it. A calibration that cannot be fitted (e.g. members agreeing exactly where the
  // mean is wrong) leaves the trained ensemble uncalibrated rather than losing it.
  if (K > 1) {
    const std::size_t need = min_calibration_points();
    if (splits.validation.size() >= need) {
      try {
        model.calibration = fit_spread_calibration(model, d, splits.validation, "validation");
        model.calibration.data_sha256 = in.data_sha256;
        if (in.on_info) {
          std::ostringstream os;
          os << "calibration: u = c * spread with mean +- 2u covering 95.45% (split conformal on the "
             << splits.validation.size() << " validation points), c:";
          for (std::size_t j = 0; j < model.n_outputs(); ++j)
            os << " " << model.output_keys()[j] << " " << std::setprecision(3) << model.calibration.scale[j];
          in.on_info(os.str());
        }
      } catch (const InputError& e) {
        model.calibration = {};
        if (in.on_info) in.on_info(std::string("calibration: none: ") + e.what());
      }
    } else if (in.on_info) {
      in.on_info("calibration: none (" + std::to_string(splits.validation.size()) +
                 " validation points; split conformal calibration needs at least " + std::to_string(need) + ")");
    }
  }
  return model;
}

}  // namespace photoinj::surrogate
