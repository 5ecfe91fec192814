#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// A smooth on-axis profile f(z) with its first three derivatives, the input of the paraxial off-axis expansion.
//
// Representation: a quintic B-spline on uniform knots (C4 continuous, so f''' is continuous and its derivative,
// which Maxwell's equations probe at the next order, is bounded), stored as one quintic polynomial per knot
// interval so that eval() is one index computation and four Horner sums. See docs/physics.md "Field models".

#include <functional>
#include <string>
#include <vector>

namespace photoinj::fieldmaps {

/// f and its z-derivatives at one point (f in the profile's units; d1 per m, d2 per m^2, d3 per m^3).
struct AxisDerivs {
  double f = 0.0, d1 = 0.0, d2 = 0.0, d3 = 0.0;
};

/// A smooth representation of sampled on-axis data in local coordinates. Zero outside [z_min, z_max].
/// Normalized so that max |f| = 1 (the element's peak field multiplies it, as ASTRA's MaxE/MaxB do).
class AxisProfile {
 public:
  AxisProfile() = default;
  /// From samples (z strictly increasing, m). Throws InputError naming `source` for too few rows, non-monotonic z,
  /// non-finite values or an all-zero profile. The samples are rescaled to max |f_i| = 1 (the ASTRA convention)
  /// and fitted in the least-squares sense by a quintic B-spline whose knot spacing is `knot_spacing_m`
  /// (0: automatic, twice the mean sample spacing). A knot spacing coarser than the sample spacing smooths
  /// mesh noise of SUPERFISH/POISSON data before it is differentiated (the role of ASTRA's C_smooth).
  static AxisProfile from_samples(const std::vector<double>& z_m, const std::vector<double>& f,
                                  const std::string& source);
  static AxisProfile from_samples(const std::vector<double>& z_m, const std::vector<double>& f,
                                  const std::string& source, double knot_spacing_m);

  /// Interpolates a smooth function exactly at uniform nodes z_min + i h (i = 0..n, h <= max_spacing_m) with the
  /// function's first and second derivatives matched at both ends (the "complete" quintic spline: error O(h^6)).
  /// Used for the embedded analytic/fitted models. With `normalize` the result is divided by max |f(node)|;
  /// otherwise it is kept in the function's units (scale() then returns 1).
  static AxisProfile from_function(const std::function<AxisDerivs(double)>& fn, double z_min_m, double z_max_m,
                                   double max_spacing_m, bool normalize = true);

  /// f, f', f'', f''' at local z (m); all zero outside [z_min, z_max].
  AxisDerivs eval(double z_local_m) const {
    AxisDerivs d;
    const double u = (z_local_m - z_min_) * inv_h_;
    if (!(u >= 0.0) || z_local_m > z_max_ || coeff_.empty()) return d;
    std::size_t j = static_cast<std::size_t>(u);
    if (j >= n_) j = n_ - 1;
    const double t = u - static_cast<double>(j);
    const double* p = coeff_.data() + 6 * j;
    d.f = p[0] + t * (p[1] + t * (p[2] + t * (p[3] + t * (p[4] + t * p[5]))));
    d.d1 = (p[1] + t * (2.0 * p[2] + t * (3.0 * p[3] + t * (4.0 * p[4] + t * (5.0 * p[5]))))) * inv_h_;
    d.d2 = (2.0 * p[2] + t * (6.0 * p[3] + t * (12.0 * p[4] + t * (20.0 * p[5])))) * (inv_h_ * inv_h_);
    d.d3 = (6.0 * p[3] + t * (24.0 * p[4] + t * (60.0 * p[5]))) * (inv_h_ * inv_h_ * inv_h_);
    return d;
  }
  double z_min() const { return z_min_; }  ///< m, local
  double z_max() const { return z_max_; }  ///< m, local
  bool empty() const { return coeff_.empty(); }
  /// Knot spacing of the representation, m.
  double knot_spacing() const { return h_; }
  /// Factor that was divided out to normalize (max |input| for samples; 1 when not normalized).
  double scale() const { return scale_; }
  /// The samples this profile was built from, rescaled to max |f| = 1 (for writers and tests).
  const std::vector<double>& sample_z() const { return sample_z_; }
  const std::vector<double>& sample_f() const { return sample_f_; }

 private:
  void set_from_bspline(const std::vector<double>& c);
  double z_min_ = 0.0, z_max_ = 0.0;
  std::vector<double> sample_z_, sample_f_;
  double scale_ = 1.0;
  // The smooth representation: n_ uniform intervals of length h_; coeff_[6 j + k] is the t^k coefficient of the
  // quintic on interval j, t = (z - z_min)/h - j in [0, 1].
  double h_ = 0.0;             // uniform knot spacing of the representation, m
  double inv_h_ = 0.0;         // 1/h_, 1/m
  std::size_t n_ = 0;          // number of knot intervals
  std::vector<double> coeff_;  // representation coefficients
};

}  // namespace photoinj::fieldmaps
