// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/surrogate/train_config.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "photoinj/common/config.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/surrogate/dataset.hpp"
#include "photoinj/surrogate/rng.hpp"

namespace photoinj::surrogate {

std::string SplitSize::str() const {
  std::ostringstream os;
  switch (kind) {
    case Kind::Count: os << static_cast<std::int64_t>(value); break;
    case Kind::Fraction:
      os.precision(17);
      os << value;
      if (value == static_cast<std::int64_t>(value)) os << ".0";
      break;
    case Kind::Rest: os << "\"rest\""; break;
  }
  return os.str();
}

namespace {

SplitSize read_split_size(ConfigTable& t, std::string_view key, SplitSize fallback) {
  if (!t.contains(key)) return fallback;
  const toml::node* node = t.raw().get(key);
  if (node->is_string()) {
    if (t.required<std::string>(key) != "rest") t.fail(key, "must be a count (integer), a fraction or \"rest\"");
    return SplitSize::rest();
  }
  if (node->is_integer()) {
    const std::int64_t n = t.required<std::int64_t>(key);
    if (n < 0) t.fail(key, "a count must be >= 0");
    return SplitSize::count(static_cast<std::size_t>(n));
  }
  const double f = t.required<double>(key);
  if (!(f >= 0.0 && f <= 1.0)) t.fail(key, "a fraction must be in [0, 1] (write an integer for a count)");
  return SplitSize::fraction(f);
}

int positive_int(ConfigTable& t, std::string_view key, int fallback, int min = 1) {
  const std::int64_t v = t.get<std::int64_t>(key, fallback);
  if (v < min || v > 1'000'000'000) t.fail(key, "must be an integer >= " + std::to_string(min));
  return static_cast<int>(v);
}

double positive(ConfigTable& t, std::string_view key, double fallback) {
  const double v = t.get<double>(key, fallback);
  if (!(v > 0)) t.fail(key, "must be > 0");
  return v;
}

std::vector<int> int_list(ConfigTable& t, std::string_view key, std::vector<int> fallback) {
  if (!t.contains(key)) return fallback;
  std::vector<int> out;
  for (std::int64_t v : t.array<std::int64_t>(key)) {
    if (v < 1 || v > 100000) t.fail(key, "every entry must be an integer >= 1");
    out.push_back(static_cast<int>(v));
  }
  return out;
}

TrainConfig parse(const toml::table& root, const std::string& file) {
  TrainConfig c;
  ConfigTable t(root, file);
  c.seed = static_cast<std::uint64_t>(t.get<std::int64_t>("seed", static_cast<std::int64_t>(c.seed)));
  c.epochs = positive_int(t, "epochs", c.epochs);
  c.batch_size = positive_int(t, "batch_size", c.batch_size);
  c.patience = positive_int(t, "patience", c.patience);
  c.log_every = positive_int(t, "log_every", c.log_every, 0);
  c.ensemble = positive_int(t, "ensemble", c.ensemble);
  if (c.ensemble > 64) t.fail("ensemble", "at most 64 networks");

  if (auto d = t.table("data")) {
    c.data.transmission_min = d->get<double>("transmission_min", c.data.transmission_min);
    if (d->contains("transmission_min") && !(c.data.transmission_min >= 0 && c.data.transmission_min <= 1))
      d->fail("transmission_min", "must be a fraction in [0, 1]");
    c.data.particles = d->get<std::int64_t>("particles", c.data.particles);
    if (c.data.particles < 0) d->fail("particles", "must be >= 0 (0: from the dataset)");
    d->finish();
  }
  if (auto s = t.table("split")) {
    c.split.train = read_split_size(*s, "train", c.split.train);
    c.split.validation = read_split_size(*s, "validation", c.split.validation);
    if (c.split.validation.kind == SplitSize::Kind::Rest && c.split.train.kind == SplitSize::Kind::Rest)
      s->fail("validation", "train and validation cannot both be \"rest\"");
    c.split.test = s->get<std::string>("test", c.split.test);
    if (c.split.test != "auto" && c.split.test != "none" && c.split.test != "list")
      s->fail("test", "must be \"auto\", \"none\" or \"list\"");
    if (s->contains("test_lasers")) {
      const toml::node* node = s->raw().get("test_lasers");
      const toml::array* arr = node->as_array();
      if (arr && !arr->empty() && (*arr)[0].is_string())
        c.split.test_laser_specs = s->array<std::string>("test_lasers");
      else
        c.split.test_lasers = s->array<std::int64_t>("test_lasers");
      if (!s->contains("test")) c.split.test = "list";
      if (c.split.test != "list") s->fail("test_lasers", "given, but test is not \"list\"");
    } else if (c.split.test == "list") {
      s->fail("test", "\"list\" needs test_lasers = [indices] or [\"spec\", ...]");
    }
    s->finish();
  }
  if (auto m = t.table("model")) {
    c.model.input_pool = positive_int(*m, "input_pool", c.model.input_pool, 0);
    auto& n = c.model.net;
    n.conv_filters = int_list(*m, "conv_filters", n.conv_filters);
    n.conv_kernels = int_list(*m, "conv_kernels", n.conv_kernels);
    n.conv_strides = int_list(*m, "conv_strides", std::vector<int>(n.conv_filters.size(), 1));
    if (n.conv_kernels.size() != n.conv_filters.size() || n.conv_strides.size() != n.conv_filters.size())
      m->fail("conv_filters", "conv_filters, conv_kernels and conv_strides must have the same length");
    const std::string padding = m->get<std::string>("padding", n.same_padding ? "same" : "valid");
    if (padding != "same" && padding != "valid") m->fail("padding", "must be \"same\" or \"valid\"");
    n.same_padding = padding == "same";
    const std::string pool = m->get<std::string>("pool", "max");
    if (pool == "max")
      n.pool = LayerKind::MaxPool;
    else if (pool == "avg")
      n.pool = LayerKind::AvgPool;
    else if (pool == "none")
      n.pool = LayerKind::Flatten;
    else
      m->fail("pool", "must be \"max\", \"avg\" or \"none\"");
    n.dense = int_list(*m, "dense", n.dense);
    c.model.image_moments = m->get<bool>("image_moments", c.model.image_moments);
    m->finish();
  }
  if (auto g = t.table("targets")) {
    if (g->contains("outputs")) {
      c.targets.outputs = g->array<std::string>("outputs");
      try {
        check_output_keys(c.targets.outputs, "the list");
      } catch (const InputError& e) {
        g->fail("outputs", e.what());
      }
    }
    if (g->contains("log")) {
      c.targets.log = g->array<std::string>("log");
      for (const std::string& key : c.targets.log) {
        if (key_index(c.targets.outputs, key) == c.targets.outputs.size()) {
          std::string list;
          for (const auto& k : c.targets.outputs) list += (list.empty() ? "" : ", ") + k;
          g->fail("log", "'" + key + "' is not one of the outputs (" + list + ")");
        }
        if (std::count(c.targets.log.begin(), c.targets.log.end(), key) > 1) g->fail("log", "'" + key + "' twice");
      }
    }
    g->finish();
  }
  if (auto l = t.table("loss")) {
    const std::string kind = l->get<std::string>("kind", c.loss.kind == Loss::Kind::Huber ? "huber" : "mse");
    if (kind == "mse")
      c.loss.kind = Loss::Kind::MeanSquared;
    else if (kind == "huber")
      c.loss.kind = Loss::Kind::Huber;
    else
      l->fail("kind", "must be \"mse\" or \"huber\"");
    c.loss.huber_delta = l->get<double>("huber_delta", c.loss.huber_delta);
    if (!(c.loss.huber_delta > 0 && std::isfinite(c.loss.huber_delta)))
      l->fail("huber_delta", "is in standard deviations of the outputs: must be positive and finite");
    if (l->contains("huber_delta") && c.loss.kind != Loss::Kind::Huber)
      l->fail("huber_delta", "given, but kind is not \"huber\"");
    l->finish();
  }
  if (auto a = t.table("augment")) {
    c.augment.mixup = a->get<double>("mixup", c.augment.mixup);
    if (!(c.augment.mixup >= 0.0 && c.augment.mixup <= 1.0)) a->fail("mixup", "is a probability: must be in [0, 1]");
    c.augment.mixup_alpha = a->get<double>("mixup_alpha", c.augment.mixup_alpha);
    if (!(c.augment.mixup_alpha > 0.0 && std::isfinite(c.augment.mixup_alpha)))
      a->fail("mixup_alpha", "is the Beta distribution's parameter: must be positive and finite");
    c.augment.quarter_turn = a->get<double>("quarter_turn", c.augment.quarter_turn);
    if (!(c.augment.quarter_turn >= 0.0 && c.augment.quarter_turn <= 1.0))
      a->fail("quarter_turn", "is a probability: must be in [0, 1]");
    a->finish();
  }
  if (auto o = t.table("optimizer")) {
    c.optimizer.schedule = o->get<std::string>("schedule", c.optimizer.schedule);
    if (c.optimizer.schedule != "adadelta+adam" && c.optimizer.schedule != "adam" && c.optimizer.schedule != "adadelta")
      o->fail("schedule", "must be \"adadelta+adam\", \"adam\" or \"adadelta\"");
    c.optimizer.adadelta_fraction = o->get<double>("adadelta_fraction", c.optimizer.adadelta_fraction);
    if (!(c.optimizer.adadelta_fraction > 0 && c.optimizer.adadelta_fraction < 1))
      o->fail("adadelta_fraction", "must be in (0, 1)");
    c.optimizer.lr_decay_factor = o->get<double>("lr_decay_factor", c.optimizer.lr_decay_factor);
    if (!(c.optimizer.lr_decay_factor > 0 && c.optimizer.lr_decay_factor <= 1))
      o->fail("lr_decay_factor", "must be in (0, 1]");
    c.optimizer.lr_decay_patience = positive_int(*o, "lr_decay_patience", c.optimizer.lr_decay_patience, 0);
    c.optimizer.min_lr = positive(*o, "min_lr", c.optimizer.min_lr);
    if (auto a = o->table("adadelta")) {
      c.optimizer.adadelta.lr = positive(*a, "lr", c.optimizer.adadelta.lr);
      c.optimizer.adadelta.rho = a->get<double>("rho", c.optimizer.adadelta.rho);
      if (!(c.optimizer.adadelta.rho > 0 && c.optimizer.adadelta.rho < 1)) a->fail("rho", "must be in (0, 1)");
      c.optimizer.adadelta.eps = positive(*a, "eps", c.optimizer.adadelta.eps);
      a->finish();
    }
    if (auto a = o->table("adam")) {
      c.optimizer.adam.lr = positive(*a, "lr", c.optimizer.adam.lr);
      c.optimizer.adam.beta1 = a->get<double>("beta1", c.optimizer.adam.beta1);
      c.optimizer.adam.beta2 = a->get<double>("beta2", c.optimizer.adam.beta2);
      if (!(c.optimizer.adam.beta1 >= 0 && c.optimizer.adam.beta1 < 1)) a->fail("beta1", "must be in [0, 1)");
      if (!(c.optimizer.adam.beta2 > 0 && c.optimizer.adam.beta2 < 1)) a->fail("beta2", "must be in (0, 1)");
      c.optimizer.adam.eps = positive(*a, "eps", c.optimizer.adam.eps);
      a->finish();
    }
    o->finish();
  }
  t.finish();
  return c;
}

std::string num(double v) {
  std::ostringstream os;
  os.precision(17);
  os << v;
  std::string s = os.str();
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

std::string ints(const std::vector<int>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v[i]);
  return s + "]";
}

}  // namespace

TrainConfig TrainConfig::parse_file(const std::string& path) { return parse(parse_toml_file(path), path); }

TrainConfig TrainConfig::parse_string(const std::string& text, const std::string& source_name) {
  return parse(parse_toml_string(text, source_name), source_name);
}

std::string TrainConfig::to_toml() const {
  std::ostringstream os;
  os << "seed = " << static_cast<std::int64_t>(seed) << "\nepochs = " << epochs << "\nbatch_size = " << batch_size
     << "\npatience = " << patience << "\nlog_every = " << log_every << "\nensemble = " << ensemble << "\n\n[data]\n"
     << (data.transmission_min >= 0 ? "transmission_min = " + num(data.transmission_min) + "\n" : "")
     << "particles = " << data.particles << "\n\n[split]\ntrain = " << split.train.str()
     << "\nvalidation = " << split.validation.str() << "\ntest = \"" << split.test << "\"\n";
  if (split.test == "list") {
    os << "test_lasers = [";
    if (!split.test_laser_specs.empty()) {
      for (std::size_t i = 0; i < split.test_laser_specs.size(); ++i)
        os << (i ? ", " : "") << toml::value<std::string>(split.test_laser_specs[i]);
    } else {
      for (std::size_t i = 0; i < split.test_lasers.size(); ++i) os << (i ? ", " : "") << split.test_lasers[i];
    }
    os << "]\n";
  }
  const auto& n = model.net;
  os << "\n[model]\ninput_pool = " << model.input_pool << "\nconv_filters = " << ints(n.conv_filters)
     << "\nconv_kernels = " << ints(n.conv_kernels) << "\nconv_strides = " << ints(n.conv_strides) << "\npadding = \""
     << (n.same_padding ? "same" : "valid") << "\"\npool = \""
     << (n.pool == LayerKind::MaxPool   ? "max"
         : n.pool == LayerKind::AvgPool ? "avg"
                                        : "none")
     << "\"\ndense = " << ints(n.dense) << "\nimage_moments = " << (model.image_moments ? "true" : "false")
     << "\n\n[targets]\noutputs = [";
  for (std::size_t i = 0; i < targets.outputs.size(); ++i)
    os << (i ? ", " : "") << toml::value<std::string>(targets.outputs[i]);
  os << "]\nlog = [";
  for (std::size_t i = 0; i < targets.log.size(); ++i)
    os << (i ? ", " : "") << toml::value<std::string>(targets.log[i]);
  os << "]\n\n[loss]\nkind = \"" << (loss.kind == Loss::Kind::Huber ? "huber" : "mse") << "\"\n"
     << (loss.kind == Loss::Kind::Huber ? "huber_delta = " + num(loss.huber_delta) + "\n" : "")
     << "\n[augment]\nmixup = " << num(augment.mixup) << "\nmixup_alpha = " << num(augment.mixup_alpha)
     << "\nquarter_turn = " << num(augment.quarter_turn) << "\n\n[optimizer]\nschedule = \"" << optimizer.schedule
     << "\"\nadadelta_fraction = " << num(optimizer.adadelta_fraction)
     << "\nlr_decay_factor = " << num(optimizer.lr_decay_factor)
     << "\nlr_decay_patience = " << optimizer.lr_decay_patience << "\nmin_lr = " << num(optimizer.min_lr)
     << "\n\n[optimizer.adadelta]\nlr = " << num(optimizer.adadelta.lr) << "\nrho = " << num(optimizer.adadelta.rho)
     << "\neps = " << num(optimizer.adadelta.eps) << "\n\n[optimizer.adam]\nlr = " << num(optimizer.adam.lr)
     << "\nbeta1 = " << num(optimizer.adam.beta1) << "\nbeta2 = " << num(optimizer.adam.beta2)
     << "\neps = " << num(optimizer.adam.eps) << "\n";
  return os.str();
}

std::vector<bool> TrainConfig::Targets::log_flags() const {
  std::vector<bool> f(outputs.size(), false);
  for (const std::string& key : log)
    for (std::size_t k = 0; k < outputs.size(); ++k) f[k] = f[k] || outputs[k] == key;
  return f;
}

std::uint64_t member_seed(std::uint64_t seed, int k) {
  if (k == 0) return seed;
  // Streams 1000 + k are used for nothing else (initialization, shuffling, splits, mixup and quarter turns use
  // streams 0-5).
  return Rng(seed, 1000 + static_cast<std::uint64_t>(k)).next();
}

int resolve_input_pool(int configured, int height, int width) {
  if (configured > 0) {
    if (height % configured != 0 || width % configured != 0)
      throw InputError("model.input_pool = " + std::to_string(configured) + " does not divide the image size " +
                       std::to_string(height) + "x" + std::to_string(width));
    return configured;
  }
  int f = 1;
  while (height % (2 * f) == 0 && width % (2 * f) == 0 && height / (2 * f) >= 32 && width / (2 * f) >= 32) f *= 2;
  return f;
}

}  // namespace photoinj::surrogate
