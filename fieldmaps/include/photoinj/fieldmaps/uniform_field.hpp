#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// A static, uniform E and B inside a z-range: for tests against analytic orbits (hyperbolic motion, Larmor
// circles) and for user-built test beamlines.

#include <limits>
#include <string>

#include "photoinj/fieldmaps/field.hpp"

namespace photoinj::fieldmaps {

struct UniformField {
  std::string name = "uniform";
  Eigen::Vector3d E_V_per_m = Eigen::Vector3d::Zero();          ///< electric field, V/m
  Eigen::Vector3d B_T = Eigen::Vector3d::Zero();                ///< magnetic flux density, T
  double z_begin_m = -std::numeric_limits<double>::infinity();  ///< field region start, m
  double z_end_m = std::numeric_limits<double>::infinity();     ///< field region end, m

  double z_min() const { return z_begin_m; }
  double z_max() const { return z_end_m; }
  FieldEB field(double /*x*/, double /*y*/, double z, double /*t*/) const {
    FieldEB f;
    if (z >= z_begin_m && z <= z_end_m) {
      f.E = E_V_per_m;
      f.B = B_T;
    }
    return f;
  }
};

}  // namespace photoinj::fieldmaps
