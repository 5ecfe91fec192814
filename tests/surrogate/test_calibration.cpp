// SPDX-License-Identifier: GPL-3.0-or-later
// Calibration of an ensemble's uncertainty by split conformal prediction (calibration.hpp): u_k = c_k spread_k with
// c = q / 2, q the ceil((n + 1) coverage)-th smallest |error| / spread over n calibration points.
// References:
//  - the factor recovers the true scale of normal errors (|error| = c_true spread |z|, z ~ N(0, 1): the 95.45%
//    quantile of |z| is 2, so c -> c_true), within the sampling error of a sample quantile;
//  - the distribution-free finite-sample guarantee (Lei et al. 2018, Theorem 2.2): for exchangeable continuous
//    scores a new point is covered with probability exactly rank / (n + 1), checked by Monte Carlo on heavy-tailed
//    (Student t_2) errors, where a normal-theory interval would be wrong;
//  - a trained ensemble is calibrated on its validation split, the factors equal a recomputation from its own
//    predictions, evaluate counts the validation share within 2u at the target, and the model file keeps it.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <vector>

#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"
#include "photoinj/surrogate/calibration.hpp"
#include "photoinj/surrogate/evaluate.hpp"
#include "training_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;
namespace h5 = photoinj::h5;

namespace {

/// Standard normal draws by Box-Muller from a seeded 64-bit Mersenne twister (the same numbers on every platform,
/// unlike std::normal_distribution).
struct Normal {
  std::mt19937_64 gen;
  explicit Normal(std::uint64_t seed) : gen(seed) {}
  double uniform() { return (double(gen() >> 11) + 0.5) * 0x1.0p-53; }  // (0, 1)
  double operator()() { return std::sqrt(-2.0 * std::log(uniform())) * std::cos(2.0 * M_PI * uniform()); }
};

}  // namespace

TEST(Calibration, MinimumPointsIsWhereTheQuantileBecomesFinite) {
  // ceil((n + 1) 0.9545) <= n first at n = 21 (n = 20: ceil(20.04) = 21 > 20); at coverage 0.9, n = 9.
  EXPECT_EQ(min_calibration_points(kTwoSigmaCoverage), 21u);
  EXPECT_EQ(min_calibration_points(0.9), 9u);
  EXPECT_NEAR(kTwoSigmaCoverage, std::erf(2.0 / std::sqrt(2.0)), 1e-15);
  EXPECT_THROW(min_calibration_points(1.0), photoinj::InputError);
  EXPECT_THROW(min_calibration_points(0.0), photoinj::InputError);
}

TEST(Calibration, FactorRecoversTheScaleOfNormalErrors) {
  // Errors c_true * spread * |z| with spreads spread over 0.5..2 (a factor that only the normalized score handles).
  // The sample 95.45% quantile of |z| has sd sqrt(p (1 - p) / n) / f(2), f(2) = 2 phi(2) = 0.108 the density of
  // |z| there: 0.0136 for n = 20000, so c has a relative sd of 0.0136 / 2 = 0.7%; tolerance 3% (4 sd).
  Normal z(2026);
  const double c_true = 1.7;
  const std::size_t n = 20000;
  std::vector<double> err(n), spread(n);
  for (std::size_t i = 0; i < n; ++i) {
    spread[i] = 0.5 + 1.5 * z.uniform();
    err[i] = std::abs(c_true * spread[i] * z());
  }
  const double c = conformal_spread_scale(err, spread, kTwoSigmaCoverage, "normal errors");
  EXPECT_NEAR(c, c_true, 0.03 * c_true);
  // Calibrated, 95.45% of these very points are within 2u: at least the conformal rank (the quantile point itself
  // included, in floating point), at most one more.
  std::size_t within = 0;
  for (std::size_t i = 0; i < n; ++i) within += err[i] <= 2.0 * c * spread[i];
  const double rank = std::ceil(double(n + 1) * kTwoSigmaCoverage);
  EXPECT_GE(double(within), rank);
  EXPECT_LE(double(within), rank + 1);
}

TEST(Calibration, CoverageOfANewPointIsTheConformalRankOverNPlusOne) {
  // n = 30 calibration points: rank ceil(31 * 0.9545) = 30, so a new exchangeable point is within 2u with
  // probability 30/31 = 0.9677, whatever the error distribution (here Student t_2: infinite variance). Monte Carlo
  // over T = 20000 independent calibrations: binomial sd sqrt(p (1 - p) / T) = 0.00125; tolerance 0.005 (4 sd).
  Normal z(7);
  const std::size_t n = 30, trials = 20000;
  std::size_t covered = 0;
  std::vector<double> err(n), spread(n);
  auto t2 = [&] {  // Student t with 2 degrees of freedom: z / sqrt(chi2_2 / 2)
    const double a = z(), b = z(), c = z();
    return a / std::sqrt((b * b + c * c) / 2.0);
  };
  for (std::size_t t = 0; t < trials; ++t) {
    for (std::size_t i = 0; i < n; ++i) {
      spread[i] = 0.2 + z.uniform();
      err[i] = std::abs(0.8 * spread[i] * t2());
    }
    const double c = conformal_spread_scale(err, spread, kTwoSigmaCoverage, "t2");
    const double s_new = 0.2 + z.uniform();
    covered += std::abs(0.8 * s_new * t2()) <= 2.0 * c * s_new;
  }
  EXPECT_NEAR(double(covered) / double(trials), 30.0 / 31.0, 0.005);
}

TEST(Calibration, BadCalibrationPointsAreNamedErrors) {
  auto expect_error = [](const std::vector<double>& e, const std::vector<double>& s, const std::string& fragment) {
    try {
      conformal_spread_scale(e, s, kTwoSigmaCoverage, "cal.h5 (validation split, beta_x_m)");
      ADD_FAILURE() << "no error for " << fragment;
    } catch (const photoinj::InputError& x) {
      EXPECT_NE(std::string(x.what()).find("cal.h5 (validation split, beta_x_m)"), std::string::npos) << x.what();
      EXPECT_NE(std::string(x.what()).find(fragment), std::string::npos) << x.what();
    }
  };
  const std::vector<double> ones(21, 1.0);
  expect_error(std::vector<double>(20, 1.0), std::vector<double>(20, 1.0), "needs at least 21");
  expect_error(ones, std::vector<double>(20, 1.0), "21 errors but 20 spreads");
  std::vector<double> bad = ones;
  bad[3] = std::nan("");
  expect_error(bad, ones, "calibration point 3");
  bad[3] = -1.0;
  expect_error(ones, bad, "calibration point 3");
  // Members that agree exactly where the mean is wrong: no finite factor covers the quantile.
  expect_error(ones, std::vector<double>(21, 0.0), "spread 0");
  // Zero error at zero spread scores 0: fine.
  EXPECT_EQ(
      conformal_spread_scale(std::vector<double>(21, 0.0), std::vector<double>(21, 0.0), kTwoSigmaCoverage, "zeros"),
      0.0);
}

TEST(Calibration, TrainedEnsembleIsCalibratedOnItsValidationSplit) {
  pt::SyntheticGunData f("calibration_trained");
  TrainConfig c = pt::small_train_config(6, 3);
  c.split.validation = SplitSize::count(40);
  const Model m = pt::train_with_threads(f.data, c, 2, nullptr, "sha-of-data");
  ASSERT_TRUE(m.calibrated());
  EXPECT_EQ(m.calibration.split, "validation");
  EXPECT_EQ(m.calibration.points, 40u);
  // The factors from the ensemble's own validation predictions, recomputed here.
  std::vector<const float*> images;
  std::vector<double> ph, so;
  for (std::int64_t i : m.record.validation) {
    images.push_back(f.data.image(static_cast<std::size_t>(f.data.laser_index[i])));
    ph.push_back(f.data.phase_deg[i]);
    so.push_back(f.data.solenoid[i]);
  }
  const auto pred = m.predict_with_spread(images, ph, so);
  for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
    std::vector<double> e, s;
    for (std::size_t j = 0; j < pred.size(); ++j) {
      e.push_back(std::abs(pred[j].mean[k] - f.data.outputs[m.record.validation[j]][k]));
      s.push_back(pred[j].spread[k]);
      EXPECT_EQ(pred[j].uncertainty[k], m.calibration.scale[k] * pred[j].spread[k]);
    }
    EXPECT_EQ(m.calibration.scale[k], conformal_spread_scale(e, s, kTwoSigmaCoverage, "ref"))
        << default_output_keys()[k];
    EXPECT_GT(m.calibration.scale[k], 0.0) << default_output_keys()[k];
  }
  // evaluate: on validation at least rank(n)/n = ceil(41 * 0.9545) / 40 = 40/40 within 2u.
  const Evaluation ev = evaluate(m, f.data, "sha-of-data");
  const SplitStats& val = ev.splits[1];
  ASSERT_EQ(val.name, "validation");
  EXPECT_EQ(m.calibration.data_sha256, "sha-of-data");
  for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
    EXPECT_EQ(val.params[k].within_2_uncertainty, 1.0) << default_output_keys()[k];
    EXPECT_NEAR(val.params[k].uncertainty_mean, m.calibration.scale[k] * val.params[k].spread_mean,
                1e-12 * val.params[k].uncertainty_mean);
  }
  const auto j = to_json(ev);
  EXPECT_EQ(j["calibration"]["points"], 40);
  EXPECT_TRUE(j["splits"]["validation"]["beta_x_m"].contains("within_2_uncertainty")) << j.dump();
  EXPECT_NE(format_tables(ev).find("calibrated uncertainty"), std::string::npos);
  // With n <= 42 points the rank ceil((n + 1) 0.9545) is n: every factor is the largest ratio, and the table says so;
  // from n = 43 on (rank 42) it is a true quantile.
  EXPECT_NE(format_tables(ev).find("with only 40 calibration points"), std::string::npos);
  for (const std::size_t n : {42u, 43u}) {
    Evaluation other = ev;
    other.calibration.points = n;
    EXPECT_EQ(format_tables(other).find("with only") != std::string::npos, n == 42u) << n;
  }
  // One member alone is not calibrated (no spread): uncertainty NaN, and evaluate says nothing of it.
  const Model one = m.member_model(0);
  EXPECT_FALSE(one.calibrated());
  EXPECT_TRUE(std::isnan(one.predict_with_spread({images[0]}, {ph[0]}, {so[0]})[0].uncertainty[0]));
  EXPECT_FALSE(to_json(evaluate(one, f.data, "sha-of-data")).contains("calibration"));

  // The model file keeps the calibration exactly; damage to it is named.
  const std::string p = (f.dir / "m.h5").string();
  m.save(p);
  const Model l = Model::load(p);
  EXPECT_EQ(l.calibration, m.calibration);
  EXPECT_EQ(l.predict_with_spread({images[0]}, {ph[0]}, {so[0]})[0].uncertainty,
            m.predict_with_spread({images[0]}, {ph[0]}, {so[0]})[0].uncertainty);
  {
    h5::Handle h = h5::open_file(p, true);
    h5::write(h, "/calibration/spread_scale", std::vector<double>{1, 1, 1, -2, 1, 1, 1, 1});
  }
  auto expect_load_error = [&](const std::string& fragment) {
    try {
      Model::load(p);
      ADD_FAILURE() << "no error for " << fragment;
    } catch (const photoinj::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect_load_error("/calibration/spread_scale: a factor is negative");
  // Fewer points than any conformal factor needs.
  m.save(p);
  {
    h5::Handle h = h5::open_file(p, true);
    h5::Handle g = h5::group(h, "/calibration", false);
    h5::set_attr(g, "points", static_cast<std::int64_t>(20));
  }
  expect_load_error("points = 20");
  // A calibration group without its factors.
  m.save(p);
  {
    h5::Handle h = h5::open_file(p, true);
    H5Ldelete(h, "/calibration/spread_scale", H5P_DEFAULT);
  }
  expect_load_error("/calibration holds no spread_scale");
  // A calibration in a single network's file: it has no spread to scale.
  Model single = m.member_model(0);
  single.save(p);
  {
    h5::Handle h = h5::open_file(p, true);
    h5::write(h, "/calibration/spread_scale", std::vector<double>(kDefaultOutputs, 1.0));
    h5::Handle g = h5::group(h, "/calibration", false);
    h5::set_attr(g, "coverage", kTwoSigmaCoverage);
    h5::set_attr(g, "split", std::string("validation"));
    h5::set_attr(g, "points", static_cast<std::int64_t>(40));
  }
  expect_load_error("single network");
}

TEST(Calibration, AnUnfittableCalibrationLeavesTheTrainedEnsembleUncalibrated) {
  // Members that start from one network and cannot move (step size 1e-12: updates below float resolution) agree
  // exactly: spread 0 at points where the mean is wrong, which no factor covers. Training must still return the
  // ensemble, uncalibrated, and say why, rather than lose the members it trained.
  pt::SyntheticGunData f("calibration_unfittable");
  const Model init = pt::train_with_threads(f.data, pt::small_train_config(2, 1), 2);
  TrainConfig c = pt::small_train_config(1, 2);
  c.split.validation = SplitSize::count(40);
  c.optimizer.adadelta.lr = 1e-12;
  std::vector<std::string> info;
  TrainInputs in;
  in.data = &f.data;
  in.config = c;
  in.init = &init;
  in.init_path = "init.h5";
  in.on_info = [&](const std::string& line) { info.push_back(line); };
  const Model m = train(in);
  ASSERT_EQ(m.n_members(), 2u);
  ASSERT_TRUE(m.member(0).params() == m.member(1).params()) << "the members moved: the premise does not hold";
  EXPECT_FALSE(m.calibrated());
  bool said = false;
  for (const std::string& s : info)
    said = said || (s.rfind("calibration: none: ", 0) == 0 && s.find("spread 0") != std::string::npos);
  EXPECT_TRUE(said);
}

TEST(Calibration, TooFewValidationPointsLeaveTheEnsembleUncalibrated) {
  // 10 validation points (< 21): training says so and the model has no calibration.
  pt::SyntheticGunData f("calibration_few");
  TrainConfig c = pt::small_train_config(2, 2);
  c.split.validation = SplitSize::count(10);
  std::vector<std::string> info;
  TrainInputs in;
  in.data = &f.data;
  in.config = c;
  in.on_info = [&](const std::string& line) { info.push_back(line); };
  const Model m = train(in);
  EXPECT_FALSE(m.calibrated());
  bool said = false;
  for (const std::string& s : info) said = said || s.find("calibration: none (10 validation points") == 0;
  EXPECT_TRUE(said);
}
