#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// First-order optimizers on a flat parameter vector: ADADELTA (M. D. Zeiler, arXiv:1212.5701, Algorithm 1, with
// the learning-rate factor of Keras, 1.0 by default) and Adam (D. P. Kingma and J. Ba, arXiv:1412.6980,
// Algorithm 1, with bias correction). The paper trains with ADADELTA and then Adam. Element-wise updates: the
// result does not depend on the thread count.

#include <cmath>
#include <memory>
#include <string>

#include "photoinj/surrogate/network.hpp"

namespace photoinj::surrogate {

struct AdadeltaSettings {
  double lr = 1.0;    ///< factor on Zeiler's update (Keras' learning_rate)
  double rho = 0.95;  ///< decay of the running averages
  double eps = 1e-6;  ///< conditioning constant
};
struct AdamSettings {
  double lr = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
};

template <class T>
class Optimizer {
 public:
  virtual ~Optimizer() = default;
  /// One step: params -= update(grad).
  virtual void step(Vec<T>& params, const Vec<T>& grad) = 0;
  virtual std::string name() const = 0;
  virtual double learning_rate() const = 0;
  virtual void set_learning_rate(double lr) = 0;
};

template <class T>
class Adadelta final : public Optimizer<T> {
 public:
  explicit Adadelta(Index n, AdadeltaSettings s = {}) : s_(s), eg2_(Vec<T>::Zero(n)), edx2_(Vec<T>::Zero(n)) {}
  void step(Vec<T>& x, const Vec<T>& g) override {
    const T rho = T(s_.rho), eps = T(s_.eps), lr = T(s_.lr);
    auto eg2 = eg2_.array();
    auto edx2 = edx2_.array();
    eg2 = rho * eg2 + (T(1) - rho) * g.array().square();
    const Vec<T> dx = (-((edx2 + eps).sqrt() / (eg2 + eps).sqrt()) * g.array()).matrix();
    edx2 = rho * edx2 + (T(1) - rho) * dx.array().square();
    x += lr * dx;
  }
  std::string name() const override { return "adadelta"; }
  double learning_rate() const override { return s_.lr; }
  void set_learning_rate(double lr) override { s_.lr = lr; }

 private:
  AdadeltaSettings s_;
  Vec<T> eg2_, edx2_;
};

template <class T>
class Adam final : public Optimizer<T> {
 public:
  explicit Adam(Index n, AdamSettings s = {}) : s_(s), m_(Vec<T>::Zero(n)), v_(Vec<T>::Zero(n)) {}
  void step(Vec<T>& x, const Vec<T>& g) override {
    ++t_;
    const T b1 = T(s_.beta1), b2 = T(s_.beta2);
    m_.array() = b1 * m_.array() + (T(1) - b1) * g.array();
    v_.array() = b2 * v_.array() + (T(1) - b2) * g.array().square();
    // Bias corrections folded into the step size (Kingma and Ba, end of section 2).
    const double c1 = 1.0 - std::pow(s_.beta1, double(t_)), c2 = 1.0 - std::pow(s_.beta2, double(t_));
    const T alpha = T(s_.lr * std::sqrt(c2) / c1);
    const T eps = T(s_.eps * std::sqrt(c2));
    x.array() -= alpha * m_.array() / (v_.array().sqrt() + eps);
  }
  std::string name() const override { return "adam"; }
  double learning_rate() const override { return s_.lr; }
  void set_learning_rate(double lr) override { s_.lr = lr; }

 private:
  AdamSettings s_;
  Vec<T> m_, v_;
  long t_ = 0;
};

}  // namespace photoinj::surrogate
