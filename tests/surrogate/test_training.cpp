// SPDX-License-Identifier: GPL-3.0-or-later
// Datasets, filter, splits and training on synthetic datasets written in the docs/formats.md layout (synthetic.hpp).
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>

#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"
#include "photoinj/surrogate/evaluate.hpp"
#include "photoinj/surrogate/trainer.hpp"
#include "synthetic.hpp"
#include "test_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;

namespace {

std::string write_small(const std::string& dir, const std::string& name, const pt::SyntheticSpec& s) {
  const std::string path = dir + "/" + name;
  pt::write_synthetic(path, s);
  return path;
}

TrainConfig quick_config(int epochs) {
  TrainConfig c;
  c.epochs = epochs;
  c.log_every = 0;
  c.model.net.conv_filters = {4, 4, 3};
  c.model.net.dense = {16, 12};
  return c;
}

}  // namespace

TEST(Dataset, ReadsTheInterfaceLayout) {
  const auto dir = pt::temp_dir("surrogate_read");
  auto spec = pt::small_spec(3, 1, {-20, 0, 20}, {0.9, 1.0, 1.1});
  spec.screens = {"gun_exit", "cc2_exit"};
  const std::string path = write_small(dir, "d.h5", spec);
  const Dataset d = Dataset::read(path, "cc2_exit");
  EXPECT_EQ(d.n_points(), 4u * 3 * 3);
  EXPECT_EQ(d.n_lasers(), 4u);
  EXPECT_EQ(d.height, 16);
  EXPECT_EQ(d.width, 16);
  EXPECT_EQ(d.particles, 5000);
  EXPECT_DOUBLE_EQ(d.fov_m, 4e-3);
  EXPECT_EQ(d.screens, (std::vector<std::string>{"cc2_exit", "gun_exit"}));
  EXPECT_EQ(d.lasers[0], "tophat:r=0.4mm");
  // Point order: laser slowest, solenoid fastest.
  EXPECT_EQ(d.laser_index[9], 1);
  EXPECT_DOUBLE_EQ(d.phase_deg[3], 0.0);
  EXPECT_DOUBLE_EQ(d.solenoid[4], 1.0);
  // cc2_exit outputs are the synthetic function with screen index 1 (the second screen written).
  const auto img = pt::render_synthetic(spec.lasers[1], 16, 4e-3);
  const auto rms = pt::image_rms_m(img, 16, 4e-3);
  const auto o = pt::synthetic_outputs(rms[0], rms[1], d.phase_deg[10], d.solenoid[10], 5000, 1);
  for (std::size_t k = 0; k < kDefaultOutputs; ++k)
    EXPECT_DOUBLE_EQ(d.outputs[10][k], o[k]) << default_output_keys()[k];
}

TEST(Dataset, MissingScreenIsAClearError) {
  const auto dir = pt::temp_dir("surrogate_screen");
  const std::string path = write_small(dir, "d.h5", pt::small_spec(1, 0, {0}, {1.0}));
  try {
    Dataset::read(path, "cc2_exit");
    FAIL() << "no error";
  } catch (const photoinj::InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("no screen 'cc2_exit'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("gun_exit"), std::string::npos) << msg;  // lists what is there
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
  }
  EXPECT_THROW(Dataset::read(dir.string() + "/absent.h5", "gun_exit"), photoinj::InputError);
}

TEST(Dataset, TransmissionFilter) {
  const auto dir = pt::temp_dir("surrogate_filter");
  auto spec = pt::small_spec(2, 0, pt::range_inclusive(-90, 90, 10), {1.0});
  spec.failed_every = 7;
  const std::string path = write_small(dir, "d.h5", spec);
  const Dataset d = Dataset::read(path, "gun_exit");
  const FilterResult f = filter_points(d, -1.0);  // the default: the dataset's, else 0.2
  EXPECT_DOUBLE_EQ(f.transmission_min, 0.2);
  EXPECT_DOUBLE_EQ(f.particles_ref, 5000);
  EXPECT_EQ(f.particles_source, "dataset");
  std::size_t failed = 0, below = 0;
  for (std::size_t i = 0; i < d.n_points(); ++i) {
    const bool ok = d.status[i] == 1 && d.outputs[i][0] >= 1000;
    failed += d.status[i] == 2;
    below += d.status[i] == 1 && d.outputs[i][0] < 1000;
    EXPECT_EQ(ok, std::find(f.kept.begin(), f.kept.end(), i) != f.kept.end()) << i;
  }
  EXPECT_EQ(f.failed, failed);
  EXPECT_EQ(f.below, below);
  EXPECT_GT(below, 0u);
  EXPECT_GT(f.kept.size(), 0u);
  // A stricter threshold keeps fewer; without a recorded count the largest n_particles stands in.
  EXPECT_LT(filter_points(d, 0.6).kept.size(), f.kept.size());
  // A setting that transmits nothing has n_particles = 0 and NaN moments (physics/diagnostics.hpp): it is dropped
  // for its transmission. A NaN among the outputs of a transmitting setting is counted as non-finite.
  {
    Dataset e = d;
    ASSERT_GE(f.kept.size(), 2u);
    const std::size_t empty = f.kept[0], broken = f.kept[1];
    for (auto& v : e.outputs[empty]) v = std::nan("");
    e.outputs[empty][0] = 0.0;
    e.n_particles[empty] = 0.0;
    e.outputs[broken][3] = std::nan("");
    const FilterResult g = filter_points(e, -1.0);
    EXPECT_EQ(g.below, f.below + 1);
    EXPECT_EQ(g.non_finite, f.non_finite + 1);
    EXPECT_EQ(g.kept.size(), f.kept.size() - 2);
  }
  auto spec2 = spec;
  spec2.write_config = false;
  spec2.write_particles_attr = false;
  const Dataset d2 = Dataset::read(write_small(dir, "noconfig.h5", spec2), "gun_exit");
  const FilterResult f2 = filter_points(d2, 0.2);
  EXPECT_EQ(f2.particles_source, "max n_particles of the done points");
  EXPECT_LE(f2.particles_ref, 5000);
  EXPECT_GT(f2.particles_ref, 4000);
}

TEST(Dataset, EmptyAfterFilteringIsAClearError) {
  const auto dir = pt::temp_dir("surrogate_empty");
  // Phases far from the synthetic transmission window: every point transmits < 20%.
  const std::string path = write_small(dir, "d.h5", pt::small_spec(3, 0, {150, 160}, {1.0, 1.1}));
  const Dataset d = Dataset::read(path, "gun_exit");
  TrainInputs in;
  in.data = &d;
  in.config = quick_config(2);
  try {
    train(in);
    FAIL() << "no error";
  } catch (const photoinj::InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("no point of screen 'gun_exit' passes the filter"), std::string::npos) << msg;
    EXPECT_NE(msg.find("below the transmission threshold"), std::string::npos) << msg;
  }
}

TEST(Splits, CountsFractionsAndHeldOutDistributions) {
  const auto dir = pt::temp_dir("surrogate_splits");
  const std::string path = write_small(
      dir, "d.h5", pt::small_spec(3, 4, pt::range_inclusive(-30, 50, 10), pt::range_inclusive(0.6, 1.4, 0.1)));
  const Dataset d = Dataset::read(path, "gun_exit");
  const FilterResult f = filter_points(d, 0.2);
  TrainConfig::Split s;  // defaults: auto test, 12.5% validation, the rest train
  const Splits a = make_splits(d, f, s, 1);
  // auto: one distribution per kind with >= 3 of them: the middle top-hat (0.55 mm) and the Gaussian of median size.
  ASSERT_EQ(a.test_lasers.size(), 2u);
  EXPECT_EQ(d.lasers[a.test_lasers[0]], "tophat:r=0.55mm");
  EXPECT_EQ(laser_kind(d.lasers[a.test_lasers[1]]), "gaussian");
  std::set<std::size_t> all;
  for (auto* v : {&a.train, &a.validation, &a.test})
    for (std::size_t i : *v) EXPECT_TRUE(all.insert(i).second) << "point " << i << " in two splits";
  EXPECT_EQ(all.size(), f.kept.size());
  for (std::size_t i : a.test) EXPECT_TRUE(i / 81 == a.test_lasers[0] || i / 81 == a.test_lasers[1]);
  for (std::size_t i : a.train) EXPECT_TRUE(i / 81 != a.test_lasers[0] && i / 81 != a.test_lasers[1]);
  const std::size_t pool = f.kept.size() - a.test.size();
  EXPECT_EQ(a.validation.size(), static_cast<std::size_t>(std::llround(0.125 * pool)));
  EXPECT_EQ(a.train.size(), pool - a.validation.size());
  // Deterministic for a seed, different for another.
  EXPECT_EQ(make_splits(d, f, s, 1).validation, a.validation);
  EXPECT_NE(make_splits(d, f, s, 2).validation, a.validation);
  // Counts, as the paper's (1395 / 200), and no test split.
  s.test = "none";
  s.train = SplitSize::count(100);
  s.validation = SplitSize::count(40);
  const Splits b = make_splits(d, f, s, 1);
  EXPECT_EQ(b.train.size(), 100u);
  EXPECT_EQ(b.validation.size(), 40u);
  EXPECT_TRUE(b.test.empty());
  // Too many asked: a clear error.
  s.train = SplitSize::count(100000);
  EXPECT_THROW(make_splits(d, f, s, 1), photoinj::InputError);
  // An explicit list, by spec.
  s.train = SplitSize::rest();
  s.test = "list";
  s.test_laser_specs = {"tophat:r=0.4mm"};
  const Splits c = make_splits(d, f, s, 1);
  EXPECT_EQ(c.test_lasers, std::vector<std::size_t>{0});
  s.test_laser_specs = {"tophat:r=9mm"};
  EXPECT_THROW(make_splits(d, f, s, 1), photoinj::InputError);
}

TEST(Initialization, GlorotUniformWeightsAndNormalBiasesAsThePaper) {
  // The paper: weights "initialized using the layer-by-layer method described in [10] with a uniform distribution"
  // (Glorot and Bengio 2010, eq. 16: U[-a, a], a = sqrt(6 / (fan_in + fan_out))), biases from a normal
  // distribution of mean 0 and standard deviation 0.01. Checked on the default network (64 px images):
  // fans from each block's shape, every weight inside +-a, and the sampled moments against the distributions'.
  // U[-a, a] has variance a^2/3 and Var(w^2) = 4 a^4 / 45, so the sample mean of w^2 has relative sd
  // sqrt(0.8 / n); N(0, s^2) gives a sample variance of relative sd sqrt(2 / n). Tolerances are 4 of those sds
  // (n >= 400 weights per block: 18%; 270 biases in all: 34% on the variance).
  Network<double> net(paper_architecture(64, 64));
  net.initialize(7);
  const auto& layers = net.architecture().layers;
  double bias_sum = 0, bias_sq = 0, bias_n = 0;
  for (const ParamBlock& b : net.blocks()) {
    const double* p = net.params().data() + b.offset;
    if (b.bias) {
      for (Index j = 0; j < b.size; ++j) {
        bias_sum += p[j];
        bias_sq += p[j] * p[j];
      }
      bias_n += double(b.size);
      continue;
    }
    const LayerSpec& l = layers[static_cast<std::size_t>(b.layer)];
    if (l.kind == LayerKind::Conv) {  // dims [F, C, k, k]
      ASSERT_EQ(b.dims.size(), 4u);
      EXPECT_EQ(b.fan_in, b.dims[1] * b.dims[2] * b.dims[3]);
      EXPECT_EQ(b.fan_out, b.dims[0] * b.dims[2] * b.dims[3]);
    } else {  // dense, dims [out, in]
      ASSERT_EQ(b.dims.size(), 2u);
      EXPECT_EQ(b.fan_in, b.dims[1]);
      EXPECT_EQ(b.fan_out, b.dims[0]);
    }
    const double a = std::sqrt(6.0 / double(b.fan_in + b.fan_out)), n = double(b.size);
    double sum = 0, sq = 0, amax = 0;
    for (Index j = 0; j < b.size; ++j) {
      sum += p[j];
      sq += p[j] * p[j];
      amax = std::max(amax, std::abs(p[j]));
    }
    EXPECT_LE(amax, a) << "layer " << b.layer;
    EXPECT_GT(amax, 0.9 * a) << "layer " << b.layer;  // P(all n >= 400 inside 0.9 a) = 0.9^n < 1e-18
    EXPECT_NEAR(sum / n, 0.0, 4.0 * a / std::sqrt(3.0 * n)) << "layer " << b.layer;
    EXPECT_NEAR(sq / n / (a * a / 3.0), 1.0, 4.0 * std::sqrt(0.8 / n)) << "layer " << b.layer;
  }
  ASSERT_GT(bias_n, 0.0);
  EXPECT_NEAR(bias_sum / bias_n, 0.0, 4.0 * 0.01 / std::sqrt(bias_n));
  EXPECT_NEAR(bias_sq / bias_n / 1e-4, 1.0, 4.0 * std::sqrt(2.0 / bias_n));
  // Seeded: the same seed gives the same weights, another seed others.
  Network<double> again(paper_architecture(64, 64)), other(paper_architecture(64, 64));
  again.initialize(7);
  other.initialize(8);
  EXPECT_TRUE(again.params() == net.params());
  EXPECT_FALSE(other.params() == net.params());
}

TEST(Normalization, FitAndRoundTrip) {
  const auto dir = pt::temp_dir("surrogate_norm");
  const std::string path = write_small(dir, "d.h5", pt::small_spec(3, 0, {-20, 0, 20}, {0.9, 1.0, 1.2}));
  const Dataset d = Dataset::read(path, "gun_exit");
  std::vector<std::size_t> pts(d.n_points());
  for (std::size_t i = 0; i < pts.size(); ++i) pts[i] = i;
  const Normalization n = fit_normalization(d, pts);
  // The normalized scalars and standardized outputs of the fitted points have mean 0 and standard deviation 1.
  Model m(paper_architecture(16, 16), n);
  double s0 = 0, s1 = 0, q0 = 0, q1 = 0;
  for (std::size_t i : pts) {
    float z[2];
    m.normalize_scalars(d.image(static_cast<std::size_t>(d.laser_index[i])), d.phase_deg[i], d.solenoid[i], z);
    s0 += z[0];
    s1 += z[1];
    q0 += double(z[0]) * z[0];
    q1 += double(z[1]) * z[1];
  }
  const double N = double(pts.size());
  EXPECT_NEAR(s0 / N, 0.0, 1e-6);
  EXPECT_NEAR(s1 / N, 0.0, 1e-6);
  EXPECT_NEAR(q0 / N, 1.0, 1e-6);
  EXPECT_NEAR(q1 / N, 1.0, 1e-6);
  // The library's standardized targets of the fitted points have mean 0 and standard deviation 1 (the population
  // sd, as fit_normalization takes it; 1e-9: sums of ~27 doubles), and de-standardizing them gives the value back
  // within rounding (a few ulp of |v| + |mean|).
  for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
    double zs = 0, zq = 0;
    for (std::size_t i : pts) {
      const double v = d.outputs[i][k];
      const double z = n.standardized_output(k, v);
      zs += z;
      zq += z * z;
      EXPECT_NEAR(n.physical_output(k, z), v, 4e-16 * (std::abs(v) + std::abs(n.output_mean[k]))) << k;
    }
    EXPECT_NEAR(zs / N, 0.0, 1e-9) << default_output_keys()[k];
    EXPECT_NEAR(zq / N, 1.0, 1e-9) << default_output_keys()[k];
  }
  // Images: the pixels of the fitted points have mean 0, standard deviation 1 after normalization.
  std::vector<float> out(d.image_size());
  double ps = 0, pq = 0, cnt = 0;
  for (std::size_t i : pts) {
    m.normalize_image(d.image(static_cast<std::size_t>(d.laser_index[i])), out.data());
    for (float v : out) {
      ps += v;
      pq += double(v) * v;
      cnt += 1;
    }
  }
  EXPECT_NEAR(ps / cnt, 0.0, 1e-6);
  EXPECT_NEAR(pq / cnt, 1.0, 1e-5);
  // A constant (here the solenoid of a one-value scan) keeps a unit scale instead of dividing by zero.
  const std::string path1 = write_small(dir, "d1.h5", pt::small_spec(2, 0, {-20, 0, 20}, {1.0}));
  const Dataset d1 = Dataset::read(path1, "gun_exit");
  std::vector<std::size_t> p1(d1.n_points());
  for (std::size_t i = 0; i < p1.size(); ++i) p1[i] = i;
  const Normalization n1 = fit_normalization(d1, p1);
  EXPECT_DOUBLE_EQ(n1.scalar_std[1], 1.0);
  EXPECT_DOUBLE_EQ(n1.scalar_mean[1], 1.0);
}

TEST(Evaluate, MaeStdAndRangeAsThePaperTables) {
  const auto dir = pt::temp_dir("surrogate_eval");
  const std::string path = write_small(
      dir, "d.h5", pt::small_spec(3, 1, pt::range_inclusive(-30, 50, 10), pt::range_inclusive(0.6, 1.4, 0.2)));
  const Dataset d = Dataset::read(path, "gun_exit");
  TrainInputs in;
  in.data = &d;
  in.data_sha256 = sha256_file(path);
  in.config = quick_config(3);
  const Model m = train(in);
  const Evaluation e = evaluate(m, d, in.data_sha256);
  ASSERT_EQ(e.splits.size(), 3u);
  EXPECT_TRUE(e.same_data);
  // Recompute the validation MAE and STD of |error| and the range over the filtered points by hand.
  const FilterResult f = filter_points(d, -1.0);
  for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
    double lo = 1e300, hi = -1e300;
    for (std::size_t i : f.kept) {
      lo = std::min(lo, d.outputs[i][k]);
      hi = std::max(hi, d.outputs[i][k]);
    }
    std::vector<double> err;
    for (std::int64_t i : m.record.validation) {
      const auto p = m.predict(d.image(d.laser_index[i]), d.phase_deg[i], d.solenoid[i]);
      err.push_back(std::abs(p[k] - d.outputs[i][k]));
    }
    double mae = 0, var = 0;
    for (double x : err) mae += x / double(err.size());
    for (double x : err) var += (x - mae) * (x - mae) / double(err.size());
    const ParamStats& s = e.splits[1].params[k];
    // Batched (evaluate) and one-at-a-time (here) predictions are the same bits; only the sums' order differs.
    EXPECT_NEAR(s.mae, mae, 1e-12 * std::abs(mae)) << default_output_keys()[k];
    EXPECT_NEAR(s.std, std::sqrt(var), 1e-9 * std::sqrt(var)) << default_output_keys()[k];
    EXPECT_DOUBLE_EQ(s.range, hi - lo) << default_output_keys()[k];
    EXPECT_DOUBLE_EQ(s.mae_pct_of_range, 100 * s.mae / s.range) << default_output_keys()[k];
  }
  // On another dataset every filtered point is "test" and train/validation are empty.
  const std::string other = write_small(
      dir, "other.h5", pt::small_spec(2, 2, pt::range_inclusive(-20, 40, 20), pt::range_inclusive(0.7, 1.3, 0.3)));
  const Dataset o = Dataset::read(other, "gun_exit");
  const Evaluation eo = evaluate(m, o, sha256_file(other));
  EXPECT_FALSE(eo.same_data);
  EXPECT_FALSE(eo.note.empty());
  ASSERT_EQ(eo.splits.size(), 3u);
  EXPECT_TRUE(eo.splits[0].points.empty());
  EXPECT_TRUE(eo.splits[1].points.empty());
  EXPECT_EQ(eo.splits[2].points.size(), filter_points(o, -1.0).kept.size());
  const auto j = to_json(eo);
  EXPECT_EQ(j["splits"]["train"]["count"], 0);
  EXPECT_FALSE(j["splits"]["train"].contains("n_particles"));
  EXPECT_TRUE(j["splits"]["test"]["n_particles"]["mae"].is_number());
  EXPECT_FALSE(j.contains("range_of"));
  EXPECT_EQ(j["note"], eo.note);              // the JSON says the points are all test, as the table does
  EXPECT_FALSE(to_json(e).contains("note"));  // and says nothing on the training data

  // A test set of other distributions, as % of the training data's range: the same absolute errors, each divided
  // by the range over the training dataset's filtered points (lo, hi above), not over the test set's own.
  const Evaluation er = evaluate(m, o, sha256_file(other), RangeSource{&d, in.data_sha256});
  EXPECT_EQ(er.range_path, path);
  EXPECT_EQ(er.range_points, e.filtered);
  ASSERT_EQ(er.splits.size(), 3u);
  EXPECT_EQ(er.splits[2].points, eo.splits[2].points);
  for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
    const ParamStats& a = er.splits[2].params[k];
    const ParamStats& b = eo.splits[2].params[k];
    EXPECT_EQ(a.mae, b.mae) << default_output_keys()[k];
    EXPECT_EQ(a.range, e.splits[1].params[k].range) << default_output_keys()[k];
    EXPECT_DOUBLE_EQ(a.mae_pct_of_range, 100 * a.mae / a.range) << default_output_keys()[k];
  }
  EXPECT_EQ(to_json(er)["range_of"]["points"], e.filtered);
  EXPECT_NE(format_tables(er).find("ranges: over the"), std::string::npos);
  // Ranges of another screen's parameters are refused, naming both files.
  Dataset other_screen = d;
  other_screen.screen = "cc2_exit";
  try {
    evaluate(m, o, sha256_file(other), RangeSource{&other_screen, ""});
    ADD_FAILURE() << "ranges of another screen were accepted";
  } catch (const photoinj::InputError& x) {
    EXPECT_NE(std::string(x.what()).find(path), std::string::npos) << x.what();
    EXPECT_NE(std::string(x.what()).find(other), std::string::npos) << x.what();
  }
}
