#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Finite-difference Maxwell residuals of a field source, shared by the fieldmaps tests.

#include <Eigen/Core>
#include <cstdlib>
#include <string>

#include "photoinj/common/units.hpp"
#include "photoinj/fieldmaps/field.hpp"

namespace photoinj::testing {

/// The source tree: $PHOTOINJ_SOURCE_DIR, else the one this test was built from.
inline std::string fm_source_dir() {
  const char* d = std::getenv("PHOTOINJ_SOURCE_DIR");
  return d ? d : PHOTOINJ_FM_SOURCE_DIR;
}
/// The photoinj executable: $PHOTOINJ_EXE, else the one built with this test.
inline std::string fm_exe() {
  const char* e = std::getenv("PHOTOINJ_EXE");
  return e ? e : PHOTOINJ_FM_EXE;
}

/// Residuals of the four vacuum Maxwell equations at one point by central differences of step h (m) in space and
/// ht (s) in time: div E, div B (per m), curl E + dB/dt (T/s), curl B - dE/dt / c^2 (T/m).
struct MaxwellResidual {
  double div_E = 0.0;       ///< V/m^2
  double div_B = 0.0;       ///< T/m
  Eigen::Vector3d faraday;  ///< T/s
  Eigen::Vector3d ampere;   ///< T/m
};

template <class F>
MaxwellResidual maxwell_residual(const F& source, double x, double y, double z, double t, double h, double ht) {
  using fieldmaps::FieldEB;
  auto f = [&](double a, double b, double c, double d) -> FieldEB { return source.field(a, b, c, d); };
  const FieldEB xp = f(x + h, y, z, t), xm = f(x - h, y, z, t);
  const FieldEB yp = f(x, y + h, z, t), ym = f(x, y - h, z, t);
  const FieldEB zp = f(x, y, z + h, t), zm = f(x, y, z - h, t);
  const FieldEB tp = f(x, y, z, t + ht), tm = f(x, y, z, t - ht);
  const double i2h = 0.5 / h, i2t = 0.5 / ht;
  // d/dx, d/dy, d/dz of E and B
  const Eigen::Vector3d dEx = (xp.E - xm.E) * i2h, dEy = (yp.E - ym.E) * i2h, dEz = (zp.E - zm.E) * i2h;
  const Eigen::Vector3d dBx = (xp.B - xm.B) * i2h, dBy = (yp.B - ym.B) * i2h, dBz = (zp.B - zm.B) * i2h;
  const Eigen::Vector3d dEt = (tp.E - tm.E) * i2t, dBt = (tp.B - tm.B) * i2t;
  MaxwellResidual r;
  r.div_E = dEx.x() + dEy.y() + dEz.z();
  r.div_B = dBx.x() + dBy.y() + dBz.z();
  const Eigen::Vector3d curlE(dEy.z() - dEz.y(), dEz.x() - dEx.z(), dEx.y() - dEy.x());
  const Eigen::Vector3d curlB(dBy.z() - dBz.y(), dBz.x() - dBx.z(), dBx.y() - dBy.x());
  const double c2 = constants::c_m_per_s * constants::c_m_per_s;
  r.faraday = curlE + dBt;
  r.ampere = curlB - dEt / c2;
  return r;
}

}  // namespace photoinj::testing
