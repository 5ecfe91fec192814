// SPDX-License-Identifier: GPL-3.0-or-later
// Quintic B-spline representation of on-axis profiles (docs/physics.md, "Field models").
//
// Uniform quintic B-spline: on knot interval j, with t = (z - z_min)/h - j in [0, 1],
//   S(z) = sum_{m=0..5} c_{j+m} B_m(t),   B_m(t) = (1/120) sum_k M[k][m] t^k,
// where M is the standard uniform quintic B-spline basis matrix (e.g. K. Qin, "General matrix representations
// for B-splines", The Visual Computer 16 (2000) 177; rows are powers of t, columns the six control points).
#include "photoinj/fieldmaps/axis_profile.hpp"

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseLU>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "photoinj/common/error.hpp"

namespace photoinj::fieldmaps {

namespace {

constexpr double kM[6][6] = {{1, 26, 66, 26, 1, 0},    {-5, -50, 0, 50, 5, 0},  {10, 20, -60, 20, 10, 0},
                             {-10, 20, 0, -20, 10, 0}, {5, -20, 30, -20, 5, 0}, {-1, 5, -10, 10, -5, 1}};

/// Weights of the six control points c_{j..j+5} for the `deriv`-th derivative with respect to t at t.
void basis(double t, int deriv, double w[6]) {
  // d^deriv/dt^deriv t^k = k!/(k-deriv)! t^(k-deriv)
  double tp[6] = {0, 0, 0, 0, 0, 0};
  for (int k = deriv; k < 6; ++k) {
    double fac = 1.0;
    for (int q = 0; q < deriv; ++q) fac *= static_cast<double>(k - q);
    tp[k] = fac * std::pow(t, k - deriv);
  }
  for (int m = 0; m < 6; ++m) {
    double s = 0.0;
    for (int k = 0; k < 6; ++k) s += kM[k][m] * tp[k];
    w[m] = s / 120.0;
  }
}

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(9);
  os << v;
  return os.str();
}

}  // namespace

void AxisProfile::set_from_bspline(const std::vector<double>& c) {
  coeff_.assign(6 * n_, 0.0);
  for (std::size_t j = 0; j < n_; ++j)
    for (int k = 0; k < 6; ++k) {
      double s = 0.0;
      for (int m = 0; m < 6; ++m) s += kM[k][m] * c[j + static_cast<std::size_t>(m)];
      coeff_[6 * j + static_cast<std::size_t>(k)] = s / 120.0;
    }
}

AxisProfile AxisProfile::from_samples(const std::vector<double>& z_m, const std::vector<double>& f,
                                      const std::string& source) {
  return from_samples(z_m, f, source, 0.0);
}

AxisProfile AxisProfile::from_samples(const std::vector<double>& z_m, const std::vector<double>& f,
                                      const std::string& source, double knot_spacing_m) {
  const std::size_t n_s = z_m.size();
  require(f.size() == n_s, source, "z and field columns differ in length");
  require(n_s >= 8, source, "an on-axis profile needs at least 8 rows, got " + std::to_string(n_s));
  double peak = 0.0;
  for (std::size_t i = 0; i < n_s; ++i) {
    require(std::isfinite(z_m[i]) && std::isfinite(f[i]), source,
            "row " + std::to_string(i + 1) + ": value is not finite");
    if (i > 0)
      require(z_m[i] > z_m[i - 1], source,
              "row " + std::to_string(i + 1) + ": z = " + fmt(z_m[i]) +
                  " m is not greater than the previous z = " + fmt(z_m[i - 1]) + " m (z must increase strictly)");
    peak = std::max(peak, std::abs(f[i]));
  }
  require(peak > 0.0, source, "the profile is zero everywhere");
  require(std::isfinite(knot_spacing_m) && knot_spacing_m >= 0.0, source,
          "knot spacing " + fmt(knot_spacing_m) + " m must be >= 0 (0: automatic)");

  AxisProfile p;
  p.z_min_ = z_m.front();
  p.z_max_ = z_m.back();
  p.scale_ = peak;
  p.sample_z_ = z_m;
  p.sample_f_.resize(n_s);
  for (std::size_t i = 0; i < n_s; ++i) p.sample_f_[i] = f[i] / peak;

  const double length = p.z_max_ - p.z_min_;
  const double h_req = knot_spacing_m > 0.0 ? knot_spacing_m : 2.0 * length / static_cast<double>(n_s - 1);
  p.n_ = std::max<std::size_t>(1, static_cast<std::size_t>(std::llround(length / h_req)));
  p.h_ = length / static_cast<double>(p.n_);
  p.inv_h_ = 1.0 / p.h_;
  const std::size_t nc = p.n_ + 5;
  require(nc <= 4 * n_s + 16, source, "knot spacing " + fmt(h_req) + " m is far finer than the samples");

  // Least squares with a small third-difference penalty (a P-spline, Eilers & Marx, Stat. Sci. 11 (1996) 89):
  // (A^T A + lambda D3^T D3) c = A^T f. The penalty only regularizes knot intervals without samples; its weight
  // is 1e-6 of the mean diagonal of A^T A, far below the data term where there are samples.
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(36 * n_s + 16 * nc);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(nc));
  std::vector<double> diag(nc, 0.0);
  for (std::size_t i = 0; i < n_s; ++i) {
    const double u = (z_m[i] - p.z_min_) * p.inv_h_;
    std::size_t j = static_cast<std::size_t>(std::max(0.0, u));
    if (j >= p.n_) j = p.n_ - 1;
    double w[6];
    basis(u - static_cast<double>(j), 0, w);
    for (int a = 0; a < 6; ++a) {
      rhs[static_cast<Eigen::Index>(j + a)] += w[a] * p.sample_f_[i];
      diag[j + a] += w[a] * w[a];
      for (int b = 0; b < 6; ++b) trip.emplace_back(static_cast<int>(j + a), static_cast<int>(j + b), w[a] * w[b]);
    }
  }
  double mean_diag = 0.0;
  for (double d : diag) mean_diag += d;
  mean_diag /= static_cast<double>(nc);
  const double lambda = 1e-6 * mean_diag;
  const double d3[4] = {-1.0, 3.0, -3.0, 1.0};
  for (std::size_t r = 0; r + 3 < nc; ++r)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        trip.emplace_back(static_cast<int>(r + a), static_cast<int>(r + b), lambda * d3[a] * d3[b]);
  Eigen::SparseMatrix<double> N(static_cast<Eigen::Index>(nc), static_cast<Eigen::Index>(nc));
  N.setFromTriplets(trip.begin(), trip.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(N);
  if (solver.info() != Eigen::Success) throw NumericalError(source + ": spline fit: factorization failed");
  Eigen::VectorXd c = solver.solve(rhs);
  std::vector<double> cv(c.data(), c.data() + c.size());
  p.set_from_bspline(cv);
  return p;
}

AxisProfile AxisProfile::from_function(const std::function<AxisDerivs(double)>& fn, double z_min_m, double z_max_m,
                                       double max_spacing_m, bool normalize) {
  if (!(z_max_m > z_min_m) || !(max_spacing_m > 0.0))
    throw Error("AxisProfile::from_function: empty range or non-positive spacing");
  AxisProfile p;
  p.z_min_ = z_min_m;
  p.z_max_ = z_max_m;
  const double length = z_max_m - z_min_m;
  p.n_ = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(length / max_spacing_m - 1e-9)));
  p.h_ = length / static_cast<double>(p.n_);
  p.inv_h_ = 1.0 / p.h_;
  const std::size_t n = p.n_;
  const std::size_t nc = n + 5;

  p.sample_z_.resize(n + 1);
  p.sample_f_.resize(n + 1);
  double peak = 0.0;
  for (std::size_t i = 0; i <= n; ++i) {
    p.sample_z_[i] = (i == n) ? z_max_m : z_min_m + static_cast<double>(i) * p.h_;
    p.sample_f_[i] = fn(p.sample_z_[i]).f;
    peak = std::max(peak, std::abs(p.sample_f_[i]));
  }
  const AxisDerivs lo = fn(z_min_m), hi = fn(z_max_m);
  p.scale_ = (normalize && peak > 0.0) ? peak : 1.0;
  const double s = 1.0 / p.scale_;

  // Rows: n+1 interpolation conditions at the nodes, then f' and f'' at both ends.
  std::vector<Eigen::Triplet<double>> trip;
  Eigen::VectorXd rhs(static_cast<Eigen::Index>(nc));
  double w0[6], w1[6], w2[6];
  basis(0.0, 0, w0);
  for (std::size_t i = 0; i <= n; ++i) {
    const std::size_t j = (i == n) ? n - 1 : i;
    if (i == n) basis(1.0, 0, w1);
    for (int m = 0; m < 6; ++m) trip.emplace_back(static_cast<int>(i), static_cast<int>(j + m), i == n ? w1[m] : w0[m]);
    rhs[static_cast<Eigen::Index>(i)] = p.sample_f_[i] * s;
  }
  const double ih = p.inv_h_;
  basis(0.0, 1, w1);
  basis(0.0, 2, w2);
  for (int m = 0; m < 6; ++m) {
    trip.emplace_back(static_cast<int>(n + 1), m, w1[m] * ih);
    trip.emplace_back(static_cast<int>(n + 2), m, w2[m] * ih * ih);
  }
  rhs[static_cast<Eigen::Index>(n + 1)] = lo.d1 * s;
  rhs[static_cast<Eigen::Index>(n + 2)] = lo.d2 * s;
  basis(1.0, 1, w1);
  basis(1.0, 2, w2);
  for (int m = 0; m < 6; ++m) {
    trip.emplace_back(static_cast<int>(n + 3), static_cast<int>(n - 1 + m), w1[m] * ih);
    trip.emplace_back(static_cast<int>(n + 4), static_cast<int>(n - 1 + m), w2[m] * ih * ih);
  }
  rhs[static_cast<Eigen::Index>(n + 3)] = hi.d1 * s;
  rhs[static_cast<Eigen::Index>(n + 4)] = hi.d2 * s;
  Eigen::SparseMatrix<double> A(static_cast<Eigen::Index>(nc), static_cast<Eigen::Index>(nc));
  A.setFromTriplets(trip.begin(), trip.end());
  A.makeCompressed();
  Eigen::SparseLU<Eigen::SparseMatrix<double>> solver;
  solver.compute(A);
  if (solver.info() != Eigen::Success) throw NumericalError("AxisProfile::from_function: factorization failed");
  Eigen::VectorXd c = solver.solve(rhs);
  std::vector<double> cv(c.data(), c.data() + c.size());
  p.set_from_bspline(cv);
  for (double& v : p.sample_f_) v *= s;
  return p;
}

}  // namespace photoinj::fieldmaps
