// SPDX-License-Identifier: GPL-3.0-or-later
// A surrogate's outputs are its training config's list of beam parameters ([targets] outputs; the paper's eight by
// default): the beam's alignment (the centroid mean x, y, x', y' at a screen) is learned like the eight, kept by
// name in the model file (format version 3) and the ONNX graph, mapped as a vector by the quarter-turn
// augmentation, and named by the search.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"
#include "photoinj/surrogate/evaluate.hpp"
#include "photoinj/surrogate/optimize.hpp"
#include "photoinj/surrogate/rng.hpp"
#include "photoinj/surrogate/train_config.hpp"
#include "training_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;
namespace h5 = photoinj::h5;

namespace {

const std::vector<std::string> kCentroid{"mean_x_m", "mean_y_m", "mean_xp_rad", "mean_yp_rad"};

/// 0.5 mm top-hats centred on a 5 x 5 grid of offsets (-0.8..0.8 mm, 0.4 mm apart: 1.6 px at 16 px over 4 mm),
/// phase -20..20 / 10 deg, solenoid 0.6..1.4 / 0.2, with the synthetic centroid (synthetic_centroid).
struct OffsetData {
  std::filesystem::path dir;
  std::string path;
  explicit OffsetData(const std::string& name) : dir(pt::temp_dir(name)), path((dir / "offsets.h5").string()) {
    pt::SyntheticSpec s = pt::small_spec(0, 0, pt::range_inclusive(-20, 20, 10), pt::range_inclusive(0.6, 1.4, 0.2));
    for (int i = 0; i < 5; ++i)
      for (int j = 0; j < 5; ++j)
        s.lasers.push_back({false, 0.5e-3, 0, 0, (-0.8 + 0.4 * i) * 1e-3, (-0.8 + 0.4 * j) * 1e-3});
    s.write_centroid = true;
    pt::write_synthetic(path, s);
  }
};

TrainConfig centroid_config(int epochs) {
  TrainConfig c = pt::small_train_config(epochs);
  c.targets.outputs = kCentroid;
  c.split.test = "none";
  return c;
}

std::string message(const std::function<void()>& f) {
  try {
    f();
  } catch (const photoinj::Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(OutputKeys, ConfigNamesTheOutputsAndRejectsWhatIsNotOne) {
  const TrainConfig c = TrainConfig::parse_string(
      "[targets]\noutputs = [\"mean_x_m\", \"mean_y_m\", \"emit_nx_m\"]\nlog = [\"emit_nx_m\"]\n", "c.toml");
  EXPECT_EQ(c.targets.outputs, (std::vector<std::string>{"mean_x_m", "mean_y_m", "emit_nx_m"}));
  EXPECT_EQ(c.targets.log_flags(), (std::vector<bool>{false, false, true}));
  EXPECT_EQ(TrainConfig::parse_string(c.to_toml(), "again.toml").targets.outputs, c.targets.outputs);
  EXPECT_EQ(TrainConfig{}.targets.outputs, default_output_keys());
  struct Bad {
    const char* text;
    const char* fragment;
  };
  for (const Bad& b : {Bad{"[targets]\noutputs = [\"mean_z_m\"]\n", "mean_z_m"},
                       Bad{"[targets]\noutputs = [\"mean_x_m\", \"mean_x_m\"]\n", "twice"},
                       Bad{"[targets]\noutputs = []\n", "no beam parameter"},
                       Bad{"[targets]\noutputs = [\"mean_x_m\"]\nlog = [\"emit_nx_m\"]\n", "not one of the outputs"}}) {
    const std::string m = message([&] { TrainConfig::parse_string(b.text, "bad.toml"); });
    EXPECT_NE(m.find("bad.toml"), std::string::npos) << m;
    EXPECT_NE(m.find("outputs") == std::string::npos ? m.find("log") : 0, std::string::npos) << m;
    EXPECT_NE(m.find(b.fragment), std::string::npos) << b.text << ": " << m;
  }
}

// The turn (x, y) -> (-y, x) of the whole beam: first moments turn as a vector, <x> -> -<y>, <y> -> <x> (and x', y'
// alike); second moments exchange planes with their sign. Checked against the definition on a cloud of points
// turned by hand (an independent path), and two turns must be the half turn (x, y) -> (-x, -y).
TEST(OutputKeys, QuarterTurnMapsTheCentroidAsAVector) {
  const std::vector<std::string> keys{"mean_x_m",  "mean_y_m",  "mean_xp_rad", "mean_yp_rad",
                                      "sigma_x_m", "sigma_y_m", "n_particles"};
  const std::vector<TurnedOutput> map = quarter_turn_outputs(keys);
  ASSERT_EQ(map.size(), keys.size());
  // A cloud of (x, y, x', y') and its moments before and after the turn.
  Rng rng(5);
  std::vector<std::array<double, 4>> cloud(200), turned(200);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    cloud[i] = {1e-3 + 3e-4 * rng.uniform(-1, 1), -2e-3 + 5e-4 * rng.uniform(-1, 1), 2e-4 + 1e-4 * rng.uniform(-1, 1),
                -5e-4 + 1e-4 * rng.uniform(-1, 1)};
    turned[i] = {-cloud[i][1], cloud[i][0], -cloud[i][3], cloud[i][2]};
  }
  auto moments = [](const std::vector<std::array<double, 4>>& c) {
    std::vector<double> m(7, 0.0);
    for (const auto& p : c)
      for (int k = 0; k < 4; ++k) m[k] += p[k] / double(c.size());
    for (const auto& p : c) {
      m[4] += (p[0] - m[0]) * (p[0] - m[0]) / double(c.size());
      m[5] += (p[1] - m[1]) * (p[1] - m[1]) / double(c.size());
    }
    m[4] = std::sqrt(m[4]);
    m[5] = std::sqrt(m[5]);
    m[6] = double(c.size());
    return m;
  };
  const std::vector<double> before = moments(cloud), after = moments(turned);
  for (std::size_t k = 0; k < keys.size(); ++k)
    EXPECT_NEAR(after[k], map[k].sign * before[map[k].from], 1e-15) << keys[k];
  for (std::size_t k = 0; k < keys.size(); ++k) {
    const TurnedOutput twice{map[map[k].from].from, map[k].sign * map[map[k].from].sign};
    EXPECT_EQ(twice.from, k) << keys[k];
    EXPECT_EQ(twice.sign, keys[k].rfind("mean_", 0) == 0 ? -1.0 : 1.0) << keys[k];
  }
  // A key whose partner in the other plane is not an output cannot be turned: named, not guessed.
  const std::string m = message([] { quarter_turn_outputs({"mean_x_m", "energy_MeV"}); });
  EXPECT_NE(m.find("mean_y_m"), std::string::npos) << m;
}

TEST(OutputKeys, DatasetReadsTheNamedKeysAndNamesAMissingOne) {
  const OffsetData f("output_keys_read");
  const Dataset d = Dataset::read(f.path, "gun_exit", kCentroid);
  EXPECT_EQ(d.output_keys, kCentroid);
  h5::Handle file = h5::open_file(f.path);
  for (std::size_t k = 0; k < kCentroid.size(); ++k) {
    const std::vector<double> v = h5::read<double>(file, "/outputs/gun_exit/" + kCentroid[k]);
    for (std::size_t i = 0; i < d.n_points(); ++i) ASSERT_EQ(d.outputs[i][k], v[i]) << kCentroid[k] << " " << i;
  }
  // The transmission filter reads n_particles whether or not it is an output.
  EXPECT_EQ(d.n_particles, h5::read<double>(file, "/outputs/gun_exit/n_particles"));
  EXPECT_EQ(filter_points(d, -1.0).kept, filter_points(Dataset::read(f.path, "gun_exit"), -1.0).kept);
  // A dataset without the centroid (scanned before it was recorded) names the key it lacks.
  const std::string old = (f.dir / "old.h5").string();
  pt::write_synthetic(old, pt::small_spec(2, 0, {0.0, 10.0}, {1.0}));
  const std::string m = message([&] { Dataset::read(old, "gun_exit", kCentroid); });
  EXPECT_NE(m.find(old), std::string::npos) << m;
  EXPECT_NE(m.find("mean_x_m"), std::string::npos) << m;
}

// The centroid is a linear function of the spot's offset (synthetic_centroid: a solenoid-like scaled rotation), which
// the network must read from where the spot lies in the image. A position-blind model (one predicting each output's
// training mean, the best constant) has error 1 in units of its own; a small network of 60 epochs reaches 0.03-0.05
// of it, so 0.3 fails a model that ignores the spot's position (e.g. targets taken from other keys or a turned
// image) with margin.
TEST(OutputKeys, CentroidModelLearnsWhereTheSpotIs) {
  const OffsetData f("output_keys_learn");
  const Dataset d = Dataset::read(f.path, "gun_exit", kCentroid);
  const std::string sha = sha256_file(f.path);
  const Model m = pt::train_with_threads(d, centroid_config(60), 2, nullptr, sha);
  EXPECT_EQ(m.output_keys(), kCentroid);
  ASSERT_EQ(m.architecture().n_outputs(), 4);
  const Evaluation e = evaluate(m, d, sha);
  EXPECT_EQ(e.output_keys, kCentroid);
  const SplitStats& val = e.splits.at(1);
  ASSERT_EQ(val.name, "validation");
  ASSERT_GT(val.points.size(), 50u);
  std::vector<double> blind(kCentroid.size(), 0.0);
  for (std::size_t k = 0; k < kCentroid.size(); ++k) {
    double mean = 0;
    for (std::int64_t i : m.record.train) mean += d.outputs[static_cast<std::size_t>(i)][k];
    mean /= double(m.record.train.size());
    for (std::size_t i : val.points) blind[k] += std::abs(d.outputs[i][k] - mean) / double(val.points.size());
    EXPECT_LT(val.params[k].mae, 0.3 * blind[k])
        << kCentroid[k] << ": MAE " << val.params[k].mae << ", blind " << blind[k];
  }
  // Quarter turns (TrainConfig::Augment) with the centroid: the offset grid is symmetric under the turn, so a turned
  // spot is another spot of the data, and a wrong sign in the turned targets would contradict that spot's own
  // labels (the error would stay near the blind one). With the vector map the turned samples agree with the data.
  TrainConfig turned = centroid_config(60);
  turned.augment.quarter_turn = 0.5;
  const Evaluation et = evaluate(pt::train_with_threads(d, turned, 2, nullptr, sha), d, sha);
  for (std::size_t k = 0; k < kCentroid.size(); ++k)
    EXPECT_LT(et.splits.at(1).params[k].mae, 0.3 * blind[k])
        << kCentroid[k] << " with quarter turns: MAE " << et.splits.at(1).params[k].mae << ", blind " << blind[k];
  // The evaluation's JSON names the model's outputs, not the eight.
  const auto j = to_json(e);
  EXPECT_TRUE(j["splits"]["validation"].contains("mean_xp_rad"));
  EXPECT_FALSE(j["splits"]["validation"].contains("emit_nx_m"));
}

TEST(OutputKeys, ModelFileIsVersionThreeAndKeepsTheKeys) {
  const OffsetData f("output_keys_file");
  const Dataset d = Dataset::read(f.path, "gun_exit", kCentroid);
  const Model m = pt::train_with_threads(d, centroid_config(2), 2);
  const std::string p = (f.dir / "centroid.h5").string();
  m.save(p);
  {
    h5::Handle h = h5::open_file(p);
    EXPECT_EQ(h5::get_attr_int(h, "format_version"), 3);
    EXPECT_EQ(h5::read_strings(h, "/normalization/output_keys"), kCentroid);
  }
  const Model l = Model::load(p);
  EXPECT_EQ(l.output_keys(), kCentroid);
  const auto a = m.predict_with_spread({d.image(3)}, {5.0}, {0.9});
  const auto b = l.predict_with_spread({d.image(3)}, {5.0}, {0.9});
  EXPECT_EQ(a[0].mean, b[0].mean);
  EXPECT_EQ(*a[0].keys, kCentroid);
  // A model of the eight stays version 1 (an older reader loads it with the same meaning).
  const Dataset d8 = Dataset::read(f.path, "gun_exit");
  TrainConfig c8 = centroid_config(2);
  c8.targets.outputs = default_output_keys();
  const std::string p8 = (f.dir / "eight.h5").string();
  pt::train_with_threads(d8, c8, 2).save(p8);
  EXPECT_EQ(h5::get_attr_int(h5::open_file(p8), "format_version"), 1);
  // Damage is named: an unknown key, a key list against the weights, other keys in an older version.
  auto damaged = [&](const std::function<void(hid_t)>& edit) {
    m.save(p);
    {
      h5::Handle h = h5::open_file(p, true);
      edit(h);
    }
    return message([&] { Model::load(p); });
  };
  std::string e = damaged([](hid_t h) {
    H5Ldelete(h, "/normalization/output_keys", H5P_DEFAULT);
    h5::write_strings(h, "/normalization/output_keys", {"mean_x_m", "mean_y_m", "mean_xp_rad", "mean_zp_rad"});
  });
  EXPECT_NE(e.find("mean_zp_rad"), std::string::npos) << e;
  e = damaged([](hid_t h) {
    H5Ldelete(h, "/normalization/output_keys", H5P_DEFAULT);
    h5::write_strings(h, "/normalization/output_keys", {"mean_x_m", "mean_y_m"});
  });
  EXPECT_NE(e.find("outputs"), std::string::npos) << e;
  e = damaged([](hid_t h) { h5::set_attr(h, "format_version", std::int64_t{2}); });
  EXPECT_NE(e.find("format_version 2"), std::string::npos) << e;
  // A dataset read for other keys than the model's is refused before any label is compared.
  EXPECT_THROW(evaluate(l, d8, ""), photoinj::Error);
}

TEST(OutputKeys, SearchNamesWhatTheModelPredicts) {
  const OffsetData f("output_keys_search");
  const Dataset d = Dataset::read(f.path, "gun_exit", kCentroid);
  const Model m = pt::train_with_threads(d, centroid_config(2), 2);
  EXPECT_EQ(available_keys(m.output_keys()), kCentroid);
  EXPECT_EQ(available_keys(default_output_keys()).back(), "transmission");
  OptimizeRequest r;
  r.output_keys = m.output_keys();
  r.grid = 5;
  r.phase_range_deg = {-20, 20};
  r.solenoid_range = {0.6, 1.4};
  r.objective = Objective::parse("min:emit_n_m", "--objective");
  const std::string err =
      message([&] { optimize(r, model_evaluator(m, std::vector<float>(d.image(0), d.image(0) + d.image_size()))); });
  EXPECT_NE(err.find("not predicted"), std::string::npos) << err;
  EXPECT_NE(err.find("mean_x_m"), std::string::npos) << err;
  // The centroid itself can be searched: the setting that brings the beam closest to the axis in x.
  r.objective = Objective::parse("min:mean_x_m", "--objective");
  const OptimizeResult res =
      optimize(r, model_evaluator(m, std::vector<float>(d.image(0), d.image(0) + d.image_size())));
  EXPECT_EQ(res.status, OptimizeStatus::Optimal);
  EXPECT_EQ(*res.optimum.beam.keys, kCentroid);
  EXPECT_EQ(quantity("mean_x_m", res.optimum.beam, 0.0).mean, res.optimum.beam.mean[0]);
  const std::string q = message([&] { quantity("beta_x_m", res.optimum.beam, 0.0); });
  EXPECT_NE(q.find("not predicted"), std::string::npos) << q;
}
