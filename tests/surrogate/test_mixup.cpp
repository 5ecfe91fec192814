// SPDX-License-Identifier: GPL-3.0-or-later
// Mixup across distributions (`[augment] mixup`, TrainConfig::Augment): the Gamma and Beta draws against their
// moments, the partners (same setting, another distribution), the config, determinism over thread counts, that
// mixup = 0 changes nothing, and a dataset without partners refused.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "photoinj/common/error.hpp"
#include "photoinj/surrogate/rng.hpp"
#include "photoinj/surrogate/trainer.hpp"
#include "training_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;

namespace {

struct Moments {
  double mean = 0, var = 0;
};
template <class Draw>
Moments sample(Draw draw, int n) {
  double s = 0, ss = 0;
  for (int i = 0; i < n; ++i) {
    const double x = draw();
    s += x;
    ss += x * x;
  }
  const double m = s / n;
  return {m, ss / n - m * m};
}

}  // namespace

TEST(Mixup, GammaAndBetaDrawsHaveTheirMoments) {
  // Gamma(k): mean k, variance k. Beta(a, a): mean 1/2, variance 1 / (4 (2a + 1)). N = 40000 draws: the sample
  // mean is within 5 standard errors sqrt(var / N); the sample variance within 5 of its standard error
  // sqrt((mu4 - var^2) / N), bounded here by var * sqrt(8 / N) (excess kurtosis <= 6 for these shapes).
  const int N = 40000;
  Rng rng(2024, 7);
  for (double k : {0.4, 1.0, 2.5, 7.0}) {
    const Moments m = sample([&] { return rng.gamma(k); }, N);
    EXPECT_NEAR(m.mean, k, 5 * std::sqrt(k / N)) << "Gamma(" << k << ")";
    EXPECT_NEAR(m.var, k, 5 * k * std::sqrt(8.0 / N)) << "Gamma(" << k << ")";
  }
  for (double a : {0.2, 0.4, 1.0, 3.0}) {
    const double var = 1.0 / (4.0 * (2.0 * a + 1.0));
    const Moments m = sample([&] { return rng.beta(a, a); }, N);
    EXPECT_NEAR(m.mean, 0.5, 5 * std::sqrt(var / N)) << "Beta(" << a << ")";
    EXPECT_NEAR(m.var, var, 5 * var * std::sqrt(8.0 / N)) << "Beta(" << a << ")";
  }
  for (int i = 0; i < 1000; ++i) {
    const double b = rng.beta(0.2, 0.2);
    EXPECT_TRUE(b >= 0.0 && b <= 1.0) << b;
  }
}

TEST(Mixup, PartnersShareTheSettingAndNotTheDistribution) {
  pt::SyntheticGunData f("mixup_partners");
  const Dataset& d = f.data;
  std::vector<std::size_t> train;
  for (std::size_t i = 0; i < d.n_points(); i += 2) train.push_back(i);  // every other point
  const auto partners = mixup_partners(d, train);
  ASSERT_EQ(partners.size(), d.n_points());
  const std::set<std::size_t> in_train(train.begin(), train.end());
  std::size_t total = 0;
  for (std::size_t i = 0; i < d.n_points(); ++i) {
    if (!in_train.count(i)) {
      EXPECT_TRUE(partners[i].empty()) << i;
      continue;
    }
    // Independent count: training points of other lasers at exactly this setting.
    std::size_t want = 0;
    for (std::size_t j : train)
      want +=
          d.phase_deg[j] == d.phase_deg[i] && d.solenoid[j] == d.solenoid[i] && d.laser_index[j] != d.laser_index[i];
    EXPECT_EQ(partners[i].size(), want) << i;
    for (std::size_t j : partners[i]) {
      EXPECT_TRUE(in_train.count(j));
      EXPECT_EQ(d.phase_deg[j], d.phase_deg[i]);
      EXPECT_EQ(d.solenoid[j], d.solenoid[i]);
      EXPECT_NE(d.laser_index[j], d.laser_index[i]);
    }
    total += partners[i].size();
  }
  EXPECT_GT(total, 0u);
}

TEST(Mixup, OffChangesNothingOnIsDeterministicAndDiffers) {
  pt::SyntheticGunData f("mixup_train");
  const TrainConfig plain = pt::small_train_config(3);
  TrainConfig off = plain;
  off.augment.mixup = 0.0;
  off.augment.mixup_alpha = 0.4;  // unused when off
  TrainConfig on = plain;
  on.augment.mixup = 0.5;
  on.augment.mixup_alpha = 0.4;
  const Model c1 = pt::expect_augmentation_contract(f.data, plain, off, on);
  // The resolved config records it and parses back.
  const TrainConfig back = TrainConfig::parse_string(c1.record.config_toml, "again");
  EXPECT_DOUBLE_EQ(back.augment.mixup, 0.5);
  EXPECT_DOUBLE_EQ(back.augment.mixup_alpha, 0.4);
}

TEST(Mixup, BadSettingsAndDatasetsWithoutPartnersAreRefused) {
  for (const char* bad : {"[augment]\nmixup = 1.5\n", "[augment]\nmixup = -0.1\n", "[augment]\nmixup_alpha = 0\n",
                          "[augment]\nmix = 0.5\n"}) {
    try {
      TrainConfig::parse_string(bad, "t.toml");
      ADD_FAILURE() << "no error for " << bad;
    } catch (const photoinj::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("t.toml"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("augment."), std::string::npos) << e.what();
    }
  }
  // One distribution only: nobody to mix with.
  const auto dir = pt::temp_dir("mixup_single");
  const std::string path = (dir / "d.h5").string();
  pt::write_synthetic(path, pt::small_spec(1, 0, pt::range_inclusive(-30, 50, 10), pt::range_inclusive(0.6, 1.4, 0.2)));
  const Dataset d = Dataset::read(path, "gun_exit");
  TrainConfig c = pt::small_train_config(2);
  c.split.test = "none";
  c.augment.mixup = 0.3;
  try {
    pt::train_with_threads(d, c, 2);
    ADD_FAILURE() << "no error";
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("mixup"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}
