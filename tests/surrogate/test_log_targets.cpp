// SPDX-License-Identifier: GPL-3.0-or-later
// Outputs learned as ln(value) (`[targets] log = [...]`): the normalization is that of ln(value) over the training
// points (checked against a direct computation), predictions are exp(...) and so positive even far outside the
// training settings, non-positive labels are refused by name, and the flags survive the model file and the
// config round trip.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"
#include "photoinj/surrogate/trainer.hpp"
#include "training_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;
namespace h5 = photoinj::h5;

namespace {

using Fixture = pt::SyntheticGunData;

TrainConfig small_config(std::vector<std::string> log) {
  TrainConfig c = pt::small_train_config(4);
  c.targets.log = std::move(log);
  return c;
}

Model train_on(const Dataset& d, const TrainConfig& c) { return pt::train_with_threads(d, c, 2); }

}  // namespace

TEST(LogTargets, NormalizationIsOfTheLogAndPredictionsStayPositive) {
  Fixture f("log_targets");
  const Model m = train_on(f.data, small_config({"emit_nx_m", "beta_x_m"}));
  const Normalization& n = m.normalization();
  EXPECT_TRUE(n.log_output[1] && n.log_output[5]);
  EXPECT_FALSE(n.log_output[0] || n.log_output[2] || n.log_output[3] || n.log_output[7]);
  // Direct: mean and population sd of ln(emit_nx) over the training points (1e-12 relative: the same sums in
  // another order).
  const auto& train = m.record.train;
  double s = 0, ss = 0;
  for (auto i : train) s += std::log(f.data.outputs[static_cast<std::size_t>(i)][1]);
  const double mean = s / double(train.size());
  for (auto i : train) ss += std::pow(std::log(f.data.outputs[static_cast<std::size_t>(i)][1]) - mean, 2);
  EXPECT_NEAR(n.output_mean[1], mean, 1e-12 * std::abs(mean));
  EXPECT_NEAR(n.output_std[1], std::sqrt(ss / double(train.size())), 1e-12);
  // Standardize and back: the identity to double rounding of exp and log (4 ulp of the value).
  for (double v : {1e-7, 3.3e-6, 2e-4})
    EXPECT_NEAR(n.physical_output(1, n.standardized_output(1, v)), v, 1e-15 * v + 4 * 2.2e-16 * v);
  // Positive for every point of the dataset and for settings far outside the scan (phase 170 deg, solenoid 4),
  // where a linear output layer can land anywhere.
  std::vector<const float*> images;
  std::vector<double> ph, so;
  for (std::size_t i = 0; i < f.data.n_points(); ++i) {
    images.push_back(f.data.image(static_cast<std::size_t>(f.data.laser_index[i])));
    ph.push_back(i % 2 ? f.data.phase_deg[i] : 170.0);
    so.push_back(i % 3 ? f.data.solenoid[i] : 4.0);
  }
  for (const auto& p : m.predict(images, ph, so)) {
    EXPECT_GT(p[1], 0.0);
    EXPECT_GT(p[5], 0.0);
  }
}

TEST(LogTargets, NonPositiveLabelsAreRefusedByName) {
  Fixture f("log_targets_bad");
  try {
    train_on(f.data, small_config({"alpha_x"}));  // alpha changes sign in the synthetic data
    ADD_FAILURE() << "no error";
  } catch (const photoinj::InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("alpha_x"), std::string::npos) << msg;
    EXPECT_NE(msg.find(f.path), std::string::npos) << msg;
  }
}

TEST(LogTargets, ConfigParsesRoundTripsAndRejectsUnknownKeys) {
  const TrainConfig c = TrainConfig::parse_string("[targets]\nlog = [\"beta_x_m\", \"beta_y_m\"]\n", "t.toml");
  EXPECT_EQ(c.targets.log, (std::vector<std::string>{"beta_x_m", "beta_y_m"}));
  const auto flags = c.targets.log_flags();
  EXPECT_TRUE(flags[5] && flags[6] && !flags[1]);
  EXPECT_EQ(TrainConfig::parse_string(c.to_toml(), "again").targets.log, c.targets.log);
  EXPECT_TRUE(TrainConfig{}.targets.log.empty());
  for (const char* bad :
       {"[targets]\nlog = [\"beta\"]\n", "[targets]\nlog = [\"beta_x_m\", \"beta_x_m\"]\n", "[targets]\nlin = []\n"}) {
    try {
      TrainConfig::parse_string(bad, "t.toml");
      ADD_FAILURE() << "no error for " << bad;
    } catch (const photoinj::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("t.toml"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("targets."), std::string::npos) << e.what();
    }
  }
}

TEST(LogTargets, FlagsSurviveTheModelFile) {
  Fixture f("log_targets_io");
  const Model m = train_on(f.data, small_config({"emit_ny_m", "energy_MeV"}));
  const std::string p = (f.dir / "m.h5").string();
  m.save(p);
  const Model l = Model::load(p);
  EXPECT_EQ(l.normalization(), m.normalization());
  const auto a = m.predict(f.data.image(0), 10.0, 1.0), b = l.predict(f.data.image(0), 10.0, 1.0);
  EXPECT_EQ(a, b);
  // A value other than 0/1 is named; a file without the dataset (written before) is all linear.
  {
    h5::Handle h = h5::open_file(p, true);
    h5::write(h, "/normalization/log_outputs", std::vector<std::int32_t>{0, 0, 2, 0, 0, 0, 0, 0});
  }
  EXPECT_THROW(Model::load(p), photoinj::InputError);
  {
    h5::Handle h = h5::open_file(p, true);
    H5Ldelete(h, "/normalization/log_outputs", H5P_DEFAULT);
  }
  const Model old = Model::load(p);
  for (bool flag : old.normalization().log_output) EXPECT_FALSE(flag);
}
