// SPDX-License-Identifier: GPL-3.0-or-later
// Finite-difference checks of the analytic gradients, layer by layer and for whole networks, in double precision.
//
// What is checked: for a loss L (mean squared error against random targets, so every output carries gradient),
// dL/dparams and dL/dinputs from backward() against central differences (L(p + h) - L(p - h)) / 2h.
// Tolerance: the central difference has truncation error h^2 L'''/6 ~ 1e-10 and rounding error ~ 1e-16 |L| / h
// ~ 1e-11 for h = 1e-5 and O(1) losses, so an error-free backward agrees to better than 1e-8; the acceptance is
// a relative error <= 1e-6, taken norm-wise for each block of the gradient (each weight tensor, each bias, each
// input): component-wise, the tiniest components (1e-7 of the largest) are dominated by the finite difference's own
// rounding error, ~1e-12 absolute.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "photoinj/surrogate/network.hpp"
#include "photoinj/surrogate/rng.hpp"

using namespace photoinj::surrogate;

namespace {

struct Problem {
  Mat<double> images, scalars, targets;
};

Problem random_problem(const Network<double>& net, Index batch, std::uint64_t seed) {
  Rng rng(seed, 7);
  Problem p;
  p.images.resize(net.input_size(), batch);
  for (Index i = 0; i < p.images.size(); ++i) p.images.data()[i] = rng.uniform(-1.0, 1.0);
  p.scalars.resize(net.n_scalars(), batch);
  for (Index i = 0; i < p.scalars.size(); ++i) p.scalars.data()[i] = rng.uniform(-1.5, 1.5);
  p.targets.resize(net.n_outputs(), batch);
  for (Index i = 0; i < p.targets.size(); ++i) p.targets.data()[i] = rng.uniform(-1.0, 1.0);
  return p;
}

/// Norm-wise relative error ||a - n|| / ||n|| of one block of the gradient (one weight tensor, one bias, one
/// input). Per block, so that a wrong small block (a bias of the first conv) cannot hide behind a large one.
double relative_error(const Vec<double>& analytic, const Vec<double>& numeric) {
  const double norm = numeric.norm();
  if (norm == 0.0) return analytic.norm();
  return (analytic - numeric).norm() / norm;
}

constexpr double kStep = 1e-5;
constexpr double kTolerance = 1e-6;

/// Checks dL/dparams; returns the relative error.
double check_params(Network<double>& net, const Problem& p, const Loss& loss = {}) {
  Vec<double> grad;
  net.loss_gradient(p.images, p.scalars, p.targets, grad, loss);
  Vec<double> numeric(net.n_params());
  for (Index j = 0; j < net.n_params(); ++j) {
    const double x = net.params()[j];
    net.params()[j] = x + kStep;
    const double lp = net.loss(p.images, p.scalars, p.targets, loss);
    net.params()[j] = x - kStep;
    const double lm = net.loss(p.images, p.scalars, p.targets, loss);
    net.params()[j] = x;
    numeric[j] = (lp - lm) / (2 * kStep);
  }
  double worst = 0;
  for (const ParamBlock& b : net.blocks())
    worst = std::max(worst, relative_error(grad.segment(b.offset, b.size), numeric.segment(b.offset, b.size)));
  return worst;
}

/// Checks dL/dimages and dL/dscalars through forward/backward; returns the larger relative error.
double check_inputs(const Network<double>& net, const Problem& p) {
  const Index B = p.images.cols(), K = net.n_outputs();
  auto ws = net.make_workspace();
  const Mat<double>& y = net.forward(p.images.data(), p.scalars.data(), B, *ws);
  Mat<double> dout = (y - p.targets) * (2.0 / double(B * K));
  Vec<double> grad = Vec<double>::Zero(net.n_params());
  Mat<double> dimg(p.images.rows(), B), dsc(p.scalars.rows(), B);
  net.backward(dout.data(), *ws, grad.data(), dimg.data(), dsc.rows() ? dsc.data() : nullptr);
  auto numeric_of = [&](Mat<double> m, bool image) {
    Vec<double> num(m.size());
    for (Index j = 0; j < m.size(); ++j) {
      const double x = m.data()[j];
      m.data()[j] = x + kStep;
      const double lp = image ? net.loss(m, p.scalars, p.targets) : net.loss(p.images, m, p.targets);
      m.data()[j] = x - kStep;
      const double lm = image ? net.loss(m, p.scalars, p.targets) : net.loss(p.images, m, p.targets);
      m.data()[j] = x;
      num[j] = (lp - lm) / (2 * kStep);
    }
    return num;
  };
  double err = relative_error(Eigen::Map<Vec<double>>(dimg.data(), dimg.size()), numeric_of(p.images, true));
  if (p.scalars.size() > 0)
    err = std::max(err, relative_error(Eigen::Map<Vec<double>>(dsc.data(), dsc.size()), numeric_of(p.scalars, false)));
  return err;
}

void check_layer(const char* name, Architecture arch, Index batch = 3) {
  Network<double> net(std::move(arch));
  net.initialize(11, 0.3);  // larger biases than the default so that biases matter in the check
  const Problem p = random_problem(net, batch, 5);
  const double e_in = check_inputs(net, p);
  std::printf("  %-34s dL/dinput rel. error %.2e", name, e_in);
  EXPECT_LE(e_in, kTolerance) << name;
  if (net.n_params() > 0) {
    const double e_p = check_params(net, p);
    std::printf("   dL/dparams rel. error %.2e (%ld params)", e_p, static_cast<long>(net.n_params()));
    EXPECT_LE(e_p, kTolerance) << name;
  }
  std::printf("\n");
}

Architecture single(Shape in, LayerSpec layer, int n_scalars = 0) {
  Architecture a;
  a.input = in;
  a.n_scalars = n_scalars;
  a.layers = {layer};
  return a;
}

}  // namespace

TEST(Gradients, Conv2D) {
  check_layer("conv 4@3x3 stride 1 pad 1", single({2, 7, 6}, LayerSpec::conv(4, 3, 1, 1)));
  check_layer("conv 3@3x3 stride 2 pad 0", single({2, 7, 6}, LayerSpec::conv(3, 3, 2, 0)));
  check_layer("conv 2@5x5 stride 2 pad 2", single({1, 9, 8}, LayerSpec::conv(2, 5, 2, 2)));
  check_layer("conv 3@1x1", single({3, 4, 4}, LayerSpec::conv(3, 1)));
}

TEST(Gradients, Tanh) { check_layer("tanh", single({3, 4, 5}, LayerSpec::tanh())); }

TEST(Gradients, Pooling) {
  check_layer("maxpool 2 (odd width: floor)", single({2, 6, 5}, LayerSpec::max_pool(2)));
  check_layer("avgpool 2 (odd width: floor)", single({2, 6, 5}, LayerSpec::avg_pool(2)));
  check_layer("avgpool 3", single({1, 9, 9}, LayerSpec::avg_pool(3)));
}

TEST(Gradients, FlattenConcatDense) {
  check_layer("flatten", single({2, 3, 3}, LayerSpec::flatten()));
  check_layer("concat 3 scalars", single({5, 1, 1}, LayerSpec::concat(3), 3));
  check_layer("dense 7 -> 4", single({7, 1, 1}, LayerSpec::dense(4)));
}

TEST(Gradients, WholePaperNetwork) {
  // The paper's layer sequence (conv-tanh-pool x3, flatten, concat, dense-tanh x2, linear dense) at a small size,
  // with an input average pool as used for large images.
  PaperNetOptions o;
  o.input_pool = 2;
  o.conv_filters = {3, 3, 2};
  o.dense = {6, 5};
  o.n_outputs = 4;
  check_layer("paper network (small), max pooling", paper_architecture(32, 32, o), 5);
  o.pool = LayerKind::AvgPool;
  o.input_pool = 1;
  o.same_padding = false;
  check_layer("paper network, avg pooling, valid", paper_architecture(24, 24, o), 5);
}

TEST(Gradients, DefaultPaperNetworkSampledParameters) {
  // The default network at full width (16@5x5, 16@3x3, 10@3x3, dense 150, 70, 8) on a 16x16 image: every block of
  // parameters checked on 12 parameters drawn at random from it (all of them would take minutes).
  Network<double> net(paper_architecture(16, 16));
  net.initialize(21, 0.3);
  const Problem p = random_problem(net, 3, 17);
  Vec<double> grad;
  net.loss_gradient(p.images, p.scalars, p.targets, grad);
  Rng pick(4);
  double worst = 0;
  for (const ParamBlock& b : net.blocks()) {
    Vec<double> a(12), n(12);
    for (int m = 0; m < 12; ++m) {
      const Index j = b.offset + static_cast<Index>(pick.below(static_cast<std::uint64_t>(b.size)));
      const double x = net.params()[j];
      net.params()[j] = x + kStep;
      const double lp = net.loss(p.images, p.scalars, p.targets);
      net.params()[j] = x - kStep;
      const double lm = net.loss(p.images, p.scalars, p.targets);
      net.params()[j] = x;
      a[m] = grad[j];
      n[m] = (lp - lm) / (2 * kStep);
    }
    worst = std::max(worst, relative_error(a, n));
  }
  std::printf("  default network (%ld params), sampled dL/dparams rel. error %.2e\n", long(net.n_params()), worst);
  EXPECT_LE(worst, kTolerance);
}

TEST(Gradients, LossIsMeanSquaredError) {
  // The loss is sum (y - t)^2 / (B * K), evaluated directly.
  Network<double> net(single({3, 1, 1}, LayerSpec::dense(2)));
  net.initialize(3);
  const Problem p = random_problem(net, 4, 9);
  Mat<double> y;
  net.predict(p.images, p.scalars, y);
  const double direct = (y - p.targets).squaredNorm() / double(y.size());
  Vec<double> g;
  EXPECT_NEAR(net.loss_gradient(p.images, p.scalars, p.targets, g), direct, 1e-15 * direct);
  EXPECT_NEAR(net.loss(p.images, p.scalars, p.targets), direct, 1e-15 * direct);
}

TEST(Gradients, HuberLossValueAndWholeNetworkGradient) {
  // Huber's loss (Loss::Kind::Huber): rho(r) = r^2 for |r| <= delta, 2 delta |r| - delta^2 beyond, averaged over
  // samples and outputs; checked against that formula evaluated directly, against the mean squared error when
  // delta exceeds every residual (the two are the same function there), and its gradient through a small paper
  // network against central differences. rho is C1 with a jump in rho'' at |r| = delta, so a residual within
  // ~h |dr/dp| of delta would spoil the difference quotient; with 20 residuals spread over ~[-2, 2] and h = 1e-5
  // that has a chance ~1e-4 for a given seed, and the seed is fixed: the same 1e-6 tolerance as above.
  PaperNetOptions o;
  o.conv_filters = {2, 2};
  o.conv_kernels = {3, 3};
  o.conv_strides = {1, 1};
  o.dense = {6, 5};
  o.n_outputs = 4;
  Network<double> net(paper_architecture(16, 16, o));
  net.initialize(11, 0.3);
  const Problem p = random_problem(net, 5, 23);
  Mat<double> y;
  net.predict(p.images, p.scalars, y);
  const Mat<double> r = y - p.targets;
  const double delta = 0.4;
  Loss huber{Loss::Kind::Huber, delta};
  double direct = 0;
  int beyond = 0;
  for (Index k = 0; k < r.size(); ++k) {
    const double a = std::abs(r.data()[k]);
    direct += a <= delta ? a * a : 2 * delta * a - delta * delta;
    beyond += a > delta;
  }
  direct /= double(r.size());
  // Both branches of rho are exercised by this problem.
  EXPECT_GT(beyond, 2);
  EXPECT_LT(beyond, r.size() - 2);
  Vec<double> g;
  EXPECT_NEAR(net.loss_gradient(p.images, p.scalars, p.targets, g, huber), direct, 1e-14 * direct);
  EXPECT_NEAR(net.loss(p.images, p.scalars, p.targets, huber), direct, 1e-14 * direct);
  const Loss wide{Loss::Kind::Huber, 2 * r.cwiseAbs().maxCoeff()};
  EXPECT_NEAR(net.loss(p.images, p.scalars, p.targets, wide), net.loss(p.images, p.scalars, p.targets), 1e-14 * direct);
  const double e = check_params(net, p, huber);
  std::printf("  paper network (small), Huber delta %.1f (%d of %ld residuals beyond): dL/dparams rel. error %.2e\n",
              delta, beyond, long(r.size()), e);
  EXPECT_LE(e, kTolerance);
}
