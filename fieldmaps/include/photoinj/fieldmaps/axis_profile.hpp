#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// A smooth on-axis profile f(z) with its first three derivatives, the input of the paraxial off-axis expansion.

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
  /// non-finite values or an all-zero profile.
  static AxisProfile from_samples(const std::vector<double>& z_m, const std::vector<double>& f,
                                  const std::string& source);

  AxisDerivs eval(double z_local_m) const;
  double z_min() const { return z_min_; }  ///< m, local
  double z_max() const { return z_max_; }  ///< m, local
  /// The samples this profile was built from, rescaled to max |f| = 1 (for writers and tests).
  const std::vector<double>& sample_z() const { return sample_z_; }
  const std::vector<double>& sample_f() const { return sample_f_; }

 private:
  double z_min_ = 0.0, z_max_ = 0.0;
  std::vector<double> sample_z_, sample_f_;
  // The smooth representation (implementation-defined; see axis_profile.cpp).
  double h_ = 0.0;                 // uniform knot spacing of the representation, m
  std::vector<double> coeff_;      // representation coefficients
};

}  // namespace photoinj::fieldmaps
