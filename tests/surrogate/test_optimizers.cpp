// SPDX-License-Identifier: GPL-3.0-or-later
// Optimizers on a quadratic, overfitting a tiny batch, determinism for any thread count, early stopping, transfer.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstdio>

#include "photoinj/common/error.hpp"
#include "photoinj/surrogate/optimizer.hpp"
#include "photoinj/surrogate/rng.hpp"
#include "photoinj/surrogate/trainer.hpp"
#include "synthetic.hpp"
#include "test_support.hpp"
#include "training_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;

namespace {

/// f(x) = 1/2 sum a_i (x_i - c_i)^2 with curvatures a_i from 0.1 to 10 (condition number 100).
struct Quadratic {
  Vec<double> a, c;
  explicit Quadratic(Index n) : a(n), c(n) {
    for (Index i = 0; i < n; ++i) {
      a[i] = 0.1 * std::pow(100.0, double(i) / double(n - 1));
      c[i] = std::sin(1.0 + i);
    }
  }
  double f(const Vec<double>& x) const { return 0.5 * (a.array() * (x - c).array().square()).sum(); }
  Vec<double> grad(const Vec<double>& x) const { return (a.array() * (x - c).array()).matrix(); }
};

double minimize(Optimizer<double>& opt, const Quadratic& q, int steps, Vec<double>& x) {
  for (int s = 0; s < steps; ++s) opt.step(x, q.grad(x));
  return q.f(x);
}

}  // namespace

TEST(Optimizers, AdamFirstStepAndQuadratic) {
  // Bias correction makes Adam's first step lr * g / (|g| + eps) per component (Kingma and Ba, section 2).
  Quadratic q(10);
  Vec<double> x = Vec<double>::Zero(10);
  Adam<double> first(10, {0.01, 0.9, 0.999, 1e-8});
  const Vec<double> g = q.grad(x);
  Vec<double> x1 = x;
  first.step(x1, g);
  for (Index i = 0; i < 10; ++i) EXPECT_NEAR(x1[i], -0.01 * g[i] / (std::abs(g[i]) + 1e-8), 1e-15);
  // Converges on the ill-conditioned quadratic: f falls by 10 orders of magnitude in 3000 steps.
  Adam<double> adam(10, {0.05, 0.9, 0.999, 1e-8});
  const double f0 = q.f(x);
  const double f = minimize(adam, q, 3000, x);
  std::printf("  Adam: f %.3e -> %.3e in 3000 steps\n", f0, f);
  EXPECT_LT(f, 1e-10 * f0);
  EXPECT_LT((x - q.c).cwiseAbs().maxCoeff(), 1e-4);
}

TEST(Optimizers, AdadeltaFirstStepAndQuadratic) {
  // ADADELTA's first step (Zeiler, Algorithm 1, from zero accumulators): -sqrt(eps) / sqrt((1 - rho) g^2 + eps) g.
  Quadratic q(10);
  Vec<double> x = Vec<double>::Zero(10);
  const AdadeltaSettings s{1.0, 0.95, 1e-6};
  Adadelta<double> first(10, s);
  const Vec<double> g = q.grad(x);
  Vec<double> x1 = x;
  first.step(x1, g);
  for (Index i = 0; i < 10; ++i)
    EXPECT_NEAR(x1[i], -std::sqrt(s.eps) / std::sqrt((1 - s.rho) * g[i] * g[i] + s.eps) * g[i], 1e-15);
  // Converges: ADADELTA has no learning rate to tune and starts slowly (steps ~ sqrt(eps)), then accelerates.
  Adadelta<double> ada(10, s);
  const double f0 = q.f(x);
  const double f = minimize(ada, q, 20000, x);
  std::printf("  ADADELTA: f %.3e -> %.3e in 20000 steps\n", f0, f);
  EXPECT_LT(f, 1e-6 * f0);
}

TEST(Training, OverfitsATinyBatch) {
  // The paper's network on 16x16 images can memorize 8 samples: the standardized MSE goes from O(1) to ~0.
  Network<float> net(paper_architecture(16, 16));
  net.initialize(3);
  Rng rng(5);
  const Index B = 8;
  Mat<float> img(256, B), sc(2, B), tg(8, B);
  for (Index i = 0; i < img.size(); ++i) img.data()[i] = float(rng.uniform(-1, 1));
  for (Index i = 0; i < sc.size(); ++i) sc.data()[i] = float(rng.uniform(-1.5, 1.5));
  for (Index i = 0; i < tg.size(); ++i) tg.data()[i] = float(rng.normal());
  Adam<float> opt(net.n_params(), {1e-3, 0.9, 0.999, 1e-8});
  Vec<float> grad;
  const double l0 = net.loss(img, sc, tg);
  double l = l0;
  for (int step = 0; step < 600; ++step) {
    l = net.loss_gradient(img, sc, tg, grad);
    opt.step(net.params(), grad);
  }
  l = net.loss(img, sc, tg);
  std::printf("  tiny batch: loss %.3e -> %.3e in 600 Adam steps\n", l0, l);
  EXPECT_GT(l0, 0.3);
  EXPECT_LT(l, 1e-4);
}

TEST(Determinism, GradientIdenticalForOneAndTwoThreads) {
  Network<float> net(paper_architecture(16, 16));
  net.initialize(9);
  Rng rng(2);
  const Index B = 37;  // not a multiple of the slice size
  Mat<float> img(256, B), sc(2, B), tg(8, B);
  for (Index i = 0; i < img.size(); ++i) img.data()[i] = float(rng.uniform(-1, 1));
  for (Index i = 0; i < sc.size(); ++i) sc.data()[i] = float(rng.uniform(-1, 1));
  for (Index i = 0; i < tg.size(); ++i) tg.data()[i] = float(rng.normal());
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  Vec<float> g1, g2;
  Mat<float> y1, y2;
  const float l1 = net.loss_gradient(img, sc, tg, g1);
  net.predict(img, sc, y1);
  omp_set_num_threads(2);
  const float l2 = net.loss_gradient(img, sc, tg, g2);
  net.predict(img, sc, y2);
  omp_set_num_threads(saved);
  EXPECT_EQ(l1, l2);
  EXPECT_TRUE(g1 == g2) << "gradients differ between 1 and 2 threads";
  EXPECT_TRUE(y1 == y2) << "predictions differ between 1 and 2 threads";
}

TEST(Determinism, PredictionDoesNotDependOnTheBatch) {
  // A point predicted alone, or at any position of a batch (full or partial slices), gives the same bits.
  Network<float> net(paper_architecture(16, 16));
  net.initialize(4);
  Rng rng(8);
  const Index B = 37;
  Mat<float> img(256, B), sc(2, B), all;
  for (Index i = 0; i < img.size(); ++i) img.data()[i] = float(rng.uniform(-1, 1));
  for (Index i = 0; i < sc.size(); ++i) sc.data()[i] = float(rng.uniform(-1, 1));
  net.predict(img, sc, all);
  for (Index j : {Index(0), Index(5), Index(16), Index(36)}) {
    Mat<float> one;
    net.predict(img.col(j), sc.col(j), one);
    EXPECT_TRUE(one.col(0) == all.col(j)) << "sample " << j;
  }
}

namespace {

TrainConfig small_config(int epochs) { return pt::small_train_config(epochs); }

Model train_on(const Dataset& d, const TrainConfig& c, int threads, const Model* init = nullptr) {
  return pt::train_with_threads(d, c, threads, init);
}

}  // namespace

TEST(Determinism, SameSeedSameModelForOneAndTwoThreads) {
  const auto dir = pt::temp_dir("surrogate_det");
  const std::string path = (dir / "d.h5").string();
  pt::write_synthetic(path, pt::small_spec(3, 0, pt::range_inclusive(-30, 50, 10), pt::range_inclusive(0.6, 1.4, 0.2)));
  const Dataset d = Dataset::read(path, "gun_exit");
  const TrainConfig c = small_config(6);
  const Model a = train_on(d, c, 1), b = train_on(d, c, 2);
  EXPECT_TRUE(a.network().params() == b.network().params()) << "weights differ between 1 and 2 threads";
  ASSERT_EQ(a.record.log.size(), b.record.log.size());
  for (std::size_t e = 0; e < a.record.log.size(); ++e) {
    EXPECT_EQ(a.record.log[e].train_loss, b.record.log[e].train_loss) << "epoch " << e + 1;
    EXPECT_EQ(a.record.log[e].validation_loss, b.record.log[e].validation_loss) << "epoch " << e + 1;
  }
  EXPECT_EQ(a.record.validation, b.record.validation);
  TrainConfig other = c;
  other.seed = 2;
  EXPECT_FALSE(train_on(d, other, 2).network().params() == a.network().params());
}

TEST(Training, ScheduleEarlyStoppingAndBestWeights) {
  const auto dir = pt::temp_dir("surrogate_stop");
  const std::string path = (dir / "d.h5").string();
  pt::write_synthetic(path, pt::small_spec(3, 0, pt::range_inclusive(-30, 50, 10), pt::range_inclusive(0.6, 1.4, 0.2)));
  const Dataset d = Dataset::read(path, "gun_exit");
  TrainConfig c = small_config(40);
  // A learning rate so large that the validation loss stops improving: early stopping must end the Adam stage
  // after `patience` epochs without a new best, and the model must hold the best epoch's weights.
  c.optimizer.adam.lr = 0.2;
  c.optimizer.lr_decay_patience = 0;
  c.patience = 3;
  const Model m = train_on(d, c, 2);
  const auto& log = m.record.log;
  ASSERT_FALSE(log.empty());
  // The paper's combination: ADADELTA for round(0.25 * 40) = 10 epochs (unless stopped early), then Adam.
  EXPECT_EQ(log.front().optimizer, "adadelta");
  EXPECT_EQ(log.back().optimizer, "adam");
  int n_ada = 0;
  for (const auto& e : log) n_ada += e.optimizer == "adadelta";
  EXPECT_LE(n_ada, 10);
  EXPECT_LT(static_cast<int>(log.size()), 40) << "early stopping did not stop";
  double best = 1e300;
  int best_epoch = 0;
  for (const auto& e : log)
    if (e.validation_loss < best) {
      best = e.validation_loss;
      best_epoch = e.epoch;
    }
  EXPECT_EQ(m.record.best_epoch, best_epoch);
  EXPECT_EQ(m.record.best_validation_loss, best);
  EXPECT_GE(log.back().epoch - best_epoch, c.patience);
}

TEST(Training, TransferFromAnotherModel) {
  const auto dir = pt::temp_dir("surrogate_transfer");
  const std::string path = (dir / "d.h5").string();
  auto spec = pt::small_spec(3, 0, pt::range_inclusive(-30, 50, 10), pt::range_inclusive(0.6, 1.4, 0.2));
  spec.screens = {"gun_exit", "cc2_exit"};
  pt::write_synthetic(path, spec);
  const Dataset gun = Dataset::read(path, "gun_exit"), cc2 = Dataset::read(path, "cc2_exit");
  const Model a = train_on(gun, small_config(10), 2);
  // The CC2 model starts from the gun model: its architecture (whatever [model] says) and its weights. With a
  // vanishing step size, one epoch leaves the weights where they started: exactly the gun model's, to 1e-6.
  TrainConfig c = small_config(1);
  c.model.net.conv_filters = {8, 8, 8};
  c.optimizer.adadelta.lr = 1e-12;
  const Model b = train_on(cc2, c, 2, &a);
  EXPECT_EQ(b.architecture(), a.architecture());
  EXPECT_EQ(b.record.init_from, "init.h5");
  const double moved = (b.network().params() - a.network().params()).norm() / a.network().params().norm();
  EXPECT_LT(moved, 1e-6);
  // The normalization is the CC2 data's, not the gun's.
  EXPECT_NE(b.normalization().output_mean[7], a.normalization().output_mean[7]);
  // With the default step size the CC2 training moves on from there.
  const Model b2 = train_on(cc2, small_config(3), 2, &a);
  EXPECT_GT((b2.network().params() - a.network().params()).norm() / a.network().params().norm(), 1e-4);
  // A model for another image size cannot start the training.
  const std::string path32 = (dir / "d32.h5").string();
  pt::write_synthetic(path32, pt::small_spec(3, 0, {0, 10}, {1.0}, 32));
  const Dataset d32 = Dataset::read(path32, "gun_exit");
  EXPECT_THROW(train_on(d32, small_config(1), 1, &a), photoinj::InputError);
}
