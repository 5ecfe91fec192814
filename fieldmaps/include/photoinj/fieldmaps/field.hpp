#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// The value type every field source returns.

#include <Eigen/Core>

namespace photoinj::fieldmaps {

/// Electromagnetic field at one point and time: E in V/m, B in T (lab frame, SI).
struct FieldEB {
  Eigen::Vector3d E = Eigen::Vector3d::Zero();  ///< electric field, V/m
  Eigen::Vector3d B = Eigen::Vector3d::Zero();  ///< magnetic flux density, T

  FieldEB& operator+=(const FieldEB& o) {
    E += o.E;
    B += o.B;
    return *this;
  }
};

}  // namespace photoinj::fieldmaps
