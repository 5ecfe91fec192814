// SPDX-License-Identifier: GPL-3.0-or-later
// Deep ensembles (TrainConfig::ensemble, `train --ensemble K`): K networks trained from their own seeds on the same
// splits and normalization; the model predicts their mean and reports their spread (sample standard deviation).
// References checked here: member 0 is the single network of the seed (an independent training run); the mean and
// spread equal the statistics of the members' own predictions (computed member by member, another code path);
// the file round trip is bitwise; evaluate's spread statistics match a direct count; deterministic for 1 and 2
// threads.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <filesystem>
#include <vector>

#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"
#include "photoinj/surrogate/evaluate.hpp"
#include "photoinj/surrogate/trainer.hpp"
#include "training_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;
namespace h5 = photoinj::h5;

namespace {

TrainConfig small_config(int epochs, int members) { return pt::small_train_config(epochs, members); }

Model train_on(const Dataset& d, const TrainConfig& c, int threads = 2, const Model* init = nullptr,
               const std::string& data_sha256 = "") {
  return pt::train_with_threads(d, c, threads, init, data_sha256);
}

using Fixture = pt::SyntheticGunData;

/// The losses of two training logs are equal epoch by epoch (the wall-clock column is not compared).
void expect_same_losses(const std::vector<EpochRecord>& a, const std::vector<EpochRecord>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t e = 0; e < a.size(); ++e) {
    EXPECT_EQ(a[e].train_loss, b[e].train_loss) << "epoch " << e + 1;
    EXPECT_EQ(a[e].validation_loss, b[e].validation_loss) << "epoch " << e + 1;
    EXPECT_EQ(a[e].optimizer, b[e].optimizer) << "epoch " << e + 1;
  }
}

}  // namespace

TEST(Ensemble, MemberZeroIsTheSingleNetworkOfTheSeed) {
  Fixture f("ensemble_member0");
  const Model one = train_on(f.data, small_config(5, 1));
  const Model three = train_on(f.data, small_config(5, 3));
  ASSERT_EQ(one.n_members(), 1u);
  ASSERT_EQ(three.n_members(), 3u);
  EXPECT_TRUE(three.member(0).params() == one.network().params()) << "member 0 is not the single network";
  expect_same_losses(three.record.log, one.record.log);
  EXPECT_EQ(three.normalization(), one.normalization());
  // Same splits for every member (the seed's), but other initializations and shuffles.
  EXPECT_EQ(three.record.validation, one.record.validation);
  EXPECT_EQ(three.record.train, one.record.train);
  ASSERT_EQ(three.record.members.size(), 2u);
  for (std::size_t k = 1; k < 3; ++k) {
    EXPECT_FALSE(three.member(k).params() == three.member(0).params()) << "member " << k;
    EXPECT_EQ(three.record.members[k - 1].seed, member_seed(1, static_cast<int>(k)));
    EXPECT_EQ(three.record.members[k - 1].log.size(), 5u);
  }
  EXPECT_NE(member_seed(1, 1), member_seed(1, 2));
  EXPECT_EQ(member_seed(9, 0), 9u);
}

// Model::member_model (`evaluate --member K`): member k alone, with its own training record and the ensemble's
// splits and normalization; reference: the ensemble's stored members and records (what save/load keeps).
TEST(Ensemble, MemberModelIsOneMemberWithItsOwnRecord) {
  Fixture f("ensemble_member_model");
  const Model m = train_on(f.data, small_config(4, 3));
  for (std::size_t k = 0; k < 3; ++k) {
    const Model s = m.member_model(k);
    ASSERT_EQ(s.n_members(), 1u);
    EXPECT_TRUE(s.network().params() == m.member(k).params()) << "member " << k;
    EXPECT_EQ(s.normalization(), m.normalization());
    EXPECT_EQ(s.record.train, m.record.train);
    EXPECT_EQ(s.record.validation, m.record.validation);
    EXPECT_EQ(s.record.test, m.record.test);
    EXPECT_TRUE(s.record.members.empty());
    const std::uint64_t seed = k == 0 ? m.record.seed : m.record.members[k - 1].seed;
    const int best = k == 0 ? m.record.best_epoch : m.record.members[k - 1].best_epoch;
    EXPECT_EQ(s.record.seed, seed);
    EXPECT_EQ(s.record.best_epoch, best);
    EXPECT_EQ(s.record.log.size(), 4u);
  }
  EXPECT_THROW(m.member_model(3), photoinj::Error);
}

class EnsembleStats : public ::testing::TestWithParam<bool> {};

// Linear outputs, and (parameter true) beta_x and emit_ny learned as ln(value): the spread is then that of the
// exponentiated member predictions, as the ONNX graph computes it.
TEST_P(EnsembleStats, MeanAndSpreadAreTheMembersStatistics) {
  Fixture f(GetParam() ? "ensemble_stats_log" : "ensemble_stats");
  TrainConfig c = small_config(4, 3);
  if (GetParam()) c.targets.log = {"beta_x_m", "emit_ny_m"};
  const Model m = train_on(f.data, c);
  EXPECT_EQ(m.normalization().log_output[5], GetParam());
  std::vector<const float*> images;
  std::vector<double> ph, so;
  for (std::size_t i = 0; i < f.data.n_points(); i += 5) {
    images.push_back(f.data.image(static_cast<std::size_t>(f.data.laser_index[i])));
    ph.push_back(f.data.phase_deg[i]);
    so.push_back(f.data.solenoid[i]);
  }
  const auto pred = m.predict_with_spread(images, ph, so);
  const auto mean_only = m.predict(images, ph, so);
  std::vector<std::vector<std::vector<double>>> per(3);
  for (std::size_t k = 0; k < 3; ++k) per[k] = m.member_model(k).predict(images, ph, so);
  for (std::size_t b = 0; b < images.size(); ++b) {
    EXPECT_EQ(pred[b].mean, mean_only[b]);
    for (std::size_t j = 0; j < kDefaultOutputs; ++j) {
      // The reference de-standardizes each member, then averages: the same algebra in another order, so they
      // agree to double rounding of values of size output_mean + output_std (1e-12 of that).
      const double scale = std::abs(m.normalization().output_mean[j]) + m.normalization().output_std[j];
      const double mu = (per[0][b][j] + per[1][b][j] + per[2][b][j]) / 3.0;
      double ss = 0;
      for (std::size_t k = 0; k < 3; ++k) ss += (per[k][b][j] - mu) * (per[k][b][j] - mu);
      EXPECT_NEAR(pred[b].mean[j], mu, 1e-12 * scale) << default_output_keys()[j];
      EXPECT_NEAR(pred[b].spread[j], std::sqrt(ss / 2.0), 1e-10 * scale) << default_output_keys()[j];
      EXPECT_GT(pred[b].spread[j], 0.0);
    }
  }
  // A single network: spread 0, and the mean is its prediction bit for bit.
  const Model s = m.member_model(0);
  const auto p1 = s.predict_with_spread(images, ph, so);
  for (std::size_t b = 0; b < images.size(); ++b) {
    EXPECT_EQ(p1[b].mean, per[0][b]);
    for (double v : p1[b].spread) EXPECT_EQ(v, 0.0);
  }
}

INSTANTIATE_TEST_SUITE_P(LinearAndLog, EnsembleStats, ::testing::Bool());

TEST(Ensemble, CalibratedCoverageReference) {
  // P(|t_{K-1}| <= 2 / sqrt(1 + 1/K)) against closed forms: t_1 is Cauchy, P(|t_1| <= a) = (2/pi) atan(a); t_2 has
  // P(|t_2| <= a) = a / sqrt(2 + a^2). Tolerance 1e-9: Simpson's rule with 2000 intervals on a smooth density.
  const double a2 = 2.0 / std::sqrt(1.5), a3 = 2.0 / std::sqrt(1.0 + 1.0 / 3.0);
  EXPECT_NEAR(calibrated_within_2_spread(2), 2.0 / M_PI * std::atan(a2), 1e-9);
  EXPECT_NEAR(calibrated_within_2_spread(3), a3 / std::sqrt(2.0 + a3 * a3), 1e-9);
  EXPECT_NEAR(calibrated_within_2_spread(5), 0.858, 0.002);
  // K = 64: the normal value at a = 2 / sqrt(1 + 1/64), less the t tail correction, which to first order in 1/nu is
  // 2 phi(a) (a^3 + a) / (4 nu) = 0.0044 for nu = 63 (Abramowitz and Stegun 26.7.5); tolerance 0.001 about it.
  const double a64 = 2.0 / std::sqrt(1.0 + 1.0 / 64.0);
  const double phi = std::exp(-a64 * a64 / 2) / std::sqrt(2 * M_PI);
  EXPECT_NEAR(calibrated_within_2_spread(64),
              std::erf(a64 / std::sqrt(2.0)) - 2 * phi * (a64 * a64 * a64 + a64) / (4 * 63.0), 0.001);
  EXPECT_TRUE(std::isnan(calibrated_within_2_spread(1)));
}

TEST(Ensemble, DeterministicForOneAndTwoThreads) {
  Fixture f("ensemble_threads");
  const Model a = train_on(f.data, small_config(4, 2), 1), b = train_on(f.data, small_config(4, 2), 2);
  for (std::size_t k = 0; k < 2; ++k) EXPECT_TRUE(a.member(k).params() == b.member(k).params()) << "member " << k;
  ASSERT_EQ(a.record.members.size(), 1u);
  ASSERT_EQ(b.record.members.size(), 1u);
  EXPECT_EQ(a.record.members[0].seed, b.record.members[0].seed);
  EXPECT_EQ(a.record.members[0].best_epoch, b.record.members[0].best_epoch);
  expect_same_losses(a.record.members[0].log, b.record.members[0].log);
}

TEST(Ensemble, ResumeFromACheckpointEqualsTheUninterruptedRun) {
  // An interrupted ensemble resumed from the checkpoint of its finished members (TrainInputs::on_member_done,
  // ::resume) must give the uninterrupted run's model bit for bit: member k's training depends only on its seed,
  // the splits and the normalization. Reference: the same training run in one go.
  Fixture f("ensemble_resume");
  const TrainConfig c = small_config(4, 3);
  std::vector<Model> checkpoints;
  TrainInputs in;
  in.data = &f.data;
  in.config = c;
  in.data_sha256 = "sha";
  in.on_member_done = [&](const Model& m) { checkpoints.push_back(m); };
  const Model full = train(in);
  ASSERT_EQ(checkpoints.size(), 2u);  // after members 1 and 2 of 3; none after the last
  EXPECT_EQ(checkpoints[0].n_members(), 1u);
  EXPECT_EQ(checkpoints[1].n_members(), 2u);
  for (const Model& cp : checkpoints) {
    // Through the file, as `photoinj train --resume` reads it.
    const std::string path = (f.dir / "checkpoint.h5").string();
    cp.save(path);
    const Model loaded = Model::load(path);
    TrainInputs r = in;
    r.on_member_done = nullptr;
    r.resume = &loaded;
    r.resume_path = path;
    const Model resumed = train(r);
    ASSERT_EQ(resumed.n_members(), 3u);
    for (std::size_t k = 0; k < 3; ++k)
      EXPECT_TRUE(resumed.member(k).params() == full.member(k).params())
          << "member " << k << " of a resume after " << cp.n_members();
    expect_same_losses(resumed.record.log, full.record.log);
    ASSERT_EQ(resumed.record.members.size(), 2u);
    for (std::size_t k = 0; k < 2; ++k) expect_same_losses(resumed.record.members[k].log, full.record.members[k].log);
    EXPECT_EQ(resumed.record.members[1].seed, full.record.members[1].seed);
  }
  // A checkpoint of another training (here another seed, so other splits and config) is refused, naming the file.
  TrainInputs other = in;
  other.on_member_done = nullptr;
  other.config.seed = c.seed + 1;
  other.resume = &checkpoints[1];
  other.resume_path = "other_run.partial.h5";
  try {
    train(other);
    ADD_FAILURE() << "a checkpoint of another run was accepted";
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("other_run.partial.h5"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("differs"), std::string::npos) << e.what();
  }
  TrainInputs other_data = in;
  other_data.on_member_done = nullptr;
  other_data.data_sha256 = "another dataset";
  other_data.resume = &checkpoints[0];
  other_data.resume_path = "x.partial.h5";
  EXPECT_THROW(train(other_data), photoinj::InputError);
}

TEST(Ensemble, SaveLoadRoundTripIsBitwiseAndDamageIsNamed) {
  Fixture f("ensemble_io");
  const Model m = train_on(f.data, small_config(3, 3));
  const std::string p = (f.dir / "m.h5").string();
  m.save(p);
  const Model l = Model::load(p);
  ASSERT_EQ(l.n_members(), 3u);
  for (std::size_t k = 0; k < 3; ++k) EXPECT_TRUE(l.member(k).params() == m.member(k).params()) << "member " << k;
  EXPECT_EQ(l.record.members, m.record.members);
  EXPECT_EQ(l.record.log, m.record.log);
  EXPECT_EQ(l.record.total_wall_s(), m.record.total_wall_s());
  {
    h5::Handle h = h5::open_file(p);
    EXPECT_EQ(h5::get_attr_int(h, "ensemble_members"), 3);
    EXPECT_TRUE(h5::exists(h, "/ensemble/member02/weights/layer00_conv/W"));
    EXPECT_TRUE(h5::exists(h, "/ensemble/member01/log/validation_loss"));
  }
  // Member seeds are full 64-bit values: stored unsigned, read back exactly; a file that kept them as int64
  // (written before 2026-12-13) reads back the same seed from the bit pattern.
  {
    h5::Handle h = h5::open_file(p, true);
    h5::Handle g = h5::group(h, "/ensemble/member01", false);
    EXPECT_EQ(h5::get_attr_uint64(g, "seed"), m.record.members[0].seed);
    h5::set_attr(g, "seed", static_cast<std::int64_t>(0xF00DFACECAFEBEEFull));
  }
  EXPECT_EQ(Model::load(p).record.members[0].seed, 0xF00DFACECAFEBEEFull);
  {
    h5::Handle h = h5::open_file(p, true);
    h5::Handle g = h5::group(h, "/ensemble/member01", false);
    h5::set_attr_uint64(g, "seed", m.record.members[0].seed);
  }
  const Dataset& d = f.data;
  const auto a = m.predict_with_spread({d.image(0)}, {d.phase_deg[0]}, {d.solenoid[0]});
  const auto b = l.predict_with_spread({d.image(0)}, {d.phase_deg[0]}, {d.solenoid[0]});
  EXPECT_EQ(a[0].mean, b[0].mean);
  EXPECT_EQ(a[0].spread, b[0].spread);

  auto expect_error = [&](const std::string& fragment) {
    try {
      Model::load(p);
      ADD_FAILURE() << "no error";
    } catch (const photoinj::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  // A member's weight missing.
  {
    h5::Handle h = h5::open_file(p, true);
    H5Ldelete(h, "/ensemble/member02/weights/layer03_conv/b", H5P_DEFAULT);
  }
  expect_error("/ensemble/member02/weights/layer03_conv/b");
  // An impossible member count.
  m.save(p);
  {
    h5::Handle h = h5::open_file(p, true);
    h5::set_attr(h, "ensemble_members", static_cast<std::int64_t>(0));
  }
  expect_error("ensemble_members");
  // More member groups than ensemble_members says (an edited file) is named, not silently cut.
  m.save(p);
  {
    h5::Handle h = h5::open_file(p, true);
    h5::set_attr(h, "ensemble_members", static_cast<std::int64_t>(2));
  }
  expect_error("/ensemble/member02");
  // Ensembles of the paper's eight outputs are format version 2 (older readers refuse them rather than read member
  // 0 alone); a version this reader does not know is refused.
  m.save(p);
  {
    h5::Handle h = h5::open_file(p, true);
    EXPECT_EQ(h5::get_attr_int(h, "format_version"), 2);
    h5::set_attr(h, "format_version", static_cast<std::int64_t>(4));
  }
  expect_error("format_version 4");
  // A model whose records do not match its members is not saved, and no file is left behind.
  Model bad = m;
  bad.record.members.pop_back();
  const std::string q = (f.dir / "never.h5").string();
  EXPECT_THROW(bad.save(q), photoinj::Error);
  EXPECT_FALSE(std::filesystem::exists(q));
  // A file written before ensembles existed (no ensemble_members attribute) is one network.
  Model s = m.member_model(0);
  s.record = m.record;
  s.record.members.clear();
  s.save(p);
  {
    h5::Handle h = h5::open_file(p, true);
    H5Adelete(h, "ensemble_members");
  }
  {
    h5::Handle h = h5::open_file(p);
    EXPECT_EQ(h5::get_attr_int(h, "format_version"), 1);  // one linear network: readable by older versions
  }
  const Model old = Model::load(p);
  EXPECT_EQ(old.n_members(), 1u);
  EXPECT_TRUE(old.network().params() == m.member(0).params());
}

TEST(Ensemble, TransferStartsEachMemberFromTheInitialModelsMembers) {
  Fixture f("ensemble_transfer");
  const Model init = train_on(f.data, small_config(3, 2));
  // With a vanishing step size one epoch leaves every member where it started: member k from the initial
  // model's member k mod 2 (to 1e-6 of the weights' norm).
  TrainConfig c = small_config(1, 3);
  c.optimizer.adadelta.lr = 1e-12;
  const Model m = train_on(f.data, c, 2, &init);
  ASSERT_EQ(m.n_members(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    const auto& want = init.member(k % 2).params();
    EXPECT_LT((m.member(k).params() - want).norm() / want.norm(), 1e-6) << "member " << k;
  }
}

TEST(Ensemble, EvaluateReportsTheSpreadAndItsCoverage) {
  Fixture f("ensemble_eval");
  const Model m = train_on(f.data, small_config(4, 3), 2, nullptr, sha256_file(f.path));
  const Evaluation e = evaluate(m, f.data, m.record.data_sha256);
  EXPECT_EQ(e.members, 3u);
  const SplitStats& v = e.splits[1];
  ASSERT_EQ(v.name, "validation");
  ASSERT_FALSE(v.points.empty());
  // Direct count over the validation points.
  std::vector<const float*> images;
  std::vector<double> ph, so;
  for (std::size_t i : v.points) {
    images.push_back(f.data.image(static_cast<std::size_t>(f.data.laser_index[i])));
    ph.push_back(f.data.phase_deg[i]);
    so.push_back(f.data.solenoid[i]);
  }
  const auto pred = m.predict_with_spread(images, ph, so);
  for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
    double spread = 0, within = 0;
    for (std::size_t j = 0; j < v.points.size(); ++j) {
      spread += pred[j].spread[k];
      within += std::abs(pred[j].mean[k] - f.data.outputs[v.points[j]][k]) <= 2 * pred[j].spread[k];
    }
    EXPECT_DOUBLE_EQ(v.params[k].spread_mean, spread / double(v.points.size()));
    EXPECT_DOUBLE_EQ(v.params[k].within_2_spread, within / double(v.points.size()));
  }
  const auto j = to_json(e);
  EXPECT_EQ(j["ensemble_members"], 3);
  EXPECT_DOUBLE_EQ(j["within_2_spread_calibrated"].get<double>(), calibrated_within_2_spread(3));
  EXPECT_TRUE(j["splits"]["validation"]["energy_MeV"].contains("spread_mean"));
  // A single network has no spread keys (the interface's JSON unchanged).
  const auto j1 = to_json(evaluate(m.member_model(0), f.data, ""));
  EXPECT_FALSE(j1.contains("ensemble_members"));
  EXPECT_FALSE(j1["splits"]["test"]["energy_MeV"].contains("spread_mean"));
}

// A sweep over the settings for one image (the optimizer's batches) runs the image's layers once per member
// (Network::predict_shared_image). Every layer computes each sample on its own, so the result must be the same
// bits as the same batch with every point's own copy of the image (the general path), for a batch of 37 points
// (two full inference slices of 16 and a partial one) and for 1 and 2 threads. Reference: that general path.
// Tolerance: none (bitwise).
TEST(Ensemble, ASweepOverOneImageEqualsThePointsWithTheirOwnCopies) {
  Fixture f("ensemble_shared_image");
  const Model m = train_on(f.data, small_config(3, 2));
  const float* image = f.data.image(0);
  const std::size_t n = static_cast<std::size_t>(m.image_height()) * m.image_width();
  std::vector<std::vector<float>> copies(37, std::vector<float>(image, image + n));
  std::vector<const float*> shared(37, image), own;
  std::vector<double> ph, so;
  for (std::size_t b = 0; b < 37; ++b) {
    own.push_back(copies[b].data());
    ph.push_back(-30.0 + 1.5 * static_cast<double>(b));
    so.push_back(0.8 + 0.01 * static_cast<double>(b));
  }
  const int saved = omp_get_max_threads();
  for (int threads : {1, 2}) {
    omp_set_num_threads(threads);
    const auto a = m.predict_with_spread(shared, ph, so);
    const auto b = m.predict_with_spread(own, ph, so);
    const Model::ImageSweep sweep(m, image);
    const auto c = sweep.predict_with_spread(ph, so);
    ASSERT_EQ(c.size(), 37u);
    for (std::size_t i = 0; i < 37; ++i) {
      EXPECT_EQ(a[i].mean, b[i].mean) << "point " << i << ", " << threads << " thread(s)";
      EXPECT_EQ(a[i].spread, b[i].spread) << "point " << i;
      EXPECT_EQ(c[i].mean, b[i].mean) << "point " << i << " (ImageSweep)";
      EXPECT_EQ(c[i].spread, b[i].spread) << "point " << i << " (ImageSweep)";
    }
  }
  omp_set_num_threads(saved);
}
