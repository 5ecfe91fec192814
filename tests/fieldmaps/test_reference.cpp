// SPDX-License-Identifier: GPL-3.0-or-later
// Agreement of the embedded FAST models with the public SUPERFISH/POISSON maps (read from fast-reference/ under
// the directory PHOTOINJ_SHARED_DIR names, tests/common/test_support.hpp).
//
// Physics/reference: the maps of the NIUaard/FAST start-to-end set (P. Piot). Both sides are normalized as
// ASTRA does (max |field| = 1 for the RF maps; the solenoid pair in units of its 0.18 T nominal peak against the
// map over its max). Tolerances are the acceptance figures of docs/physics.md: RMS difference <= 2% of the peak
// over each map's range, and the beta = 1 voltage |int e(z) exp(i k z) dz| (k = w/c, 1.3 GHz) within 0.5%.
// The maps are not in this repository; without them the tests skip.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <cstdio>
#include <functional>

#include "photoinj/common/units.hpp"
#include "photoinj/fieldmaps/astra_io.hpp"
#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/fieldmaps/fast_models.hpp"
#include "test_support.hpp"

using namespace photoinj;
using namespace photoinj::fieldmaps;

namespace {

AxisSamples load_ref(const std::string& name) {
  const auto p = photoinj::testing::fast_reference(name);
  if (p.empty()) return {};
  return read_astra_1d(p.string());
}

double peak_of(const AxisSamples& s) {
  double m = 0;
  for (double v : s.value) m = std::max(m, std::abs(v));
  return m;
}

/// RMS of (model - map/max|map|) over the map's samples, as a fraction of the peak (1).
template <class F>
double rms_diff(const AxisSamples& s, const F& model) {
  const double pk = peak_of(s);
  double ss = 0;
  for (std::size_t i = 0; i < s.z_m.size(); ++i) {
    const double d = model(s.z_m[i]) - s.value[i] / pk;
    ss += d * d;
  }
  return std::sqrt(ss / static_cast<double>(s.z_m.size()));
}

/// |int e(z) exp(i k z) dz| of the map (trapezoid over its samples).
double voltage_map(const AxisSamples& s, double k) {
  const double pk = peak_of(s);
  std::complex<double> sum = 0;
  for (std::size_t i = 1; i < s.z_m.size(); ++i) {
    const double h = s.z_m[i] - s.z_m[i - 1];
    sum += 0.5 * h *
           (s.value[i - 1] / pk * std::polar(1.0, k * s.z_m[i - 1]) + s.value[i] / pk * std::polar(1.0, k * s.z_m[i]));
  }
  return std::abs(sum);
}

/// The same integral of a profile by composite Simpson on 20000 intervals (error << 1e-8).
double voltage_profile(const AxisProfile& p, double k) {
  const int n = 20000;
  const double a = p.z_min(), b = p.z_max(), h = (b - a) / n;
  std::complex<double> sum = 0;
  for (int i = 0; i <= n; ++i) {
    const double z = a + h * i, w = (i == 0 || i == n) ? 1 : (i % 2 ? 4 : 2);
    sum += w * p.eval(z).f * std::polar(1.0, k * z);
  }
  return std::abs(sum) * h / 3;
}

const double kK = 2 * constants::pi * 1.3e9 / constants::c_m_per_s;

#define REQUIRE_REF(s, name)                                                \
  if (s.z_m.empty())                                                        \
  PHOTOINJ_SKIP_WITHOUT_REFERENCE(                                          \
      "fast-reference/" name                                                \
      " is absent under PHOTOINJ_SHARED_DIR (a fresh clone has none); the " \
      "agreement with the public FAST maps is checked where the reference material exists")

}  // namespace

TEST(ReferenceMaps, GunProfile) {
  const AxisSamples s = load_ref("rfgun_SF2013.dat");
  REQUIRE_REF(s, "rfgun_SF2013.dat");
  const AxisProfile& p = fast_gun_profile();
  const double rms = rms_diff(s, [&](double z) { return p.eval(z).f; });
  const double vm = voltage_map(s, kK), vp = voltage_profile(p, kK);
  std::printf("gun: RMS difference %.4f%% of peak; beta=1 voltage model/map - 1 = %+.4f%%\n", 100 * rms,
              100 * (vp / vm - 1));
  EXPECT_LE(rms, 0.02);
  EXPECT_NEAR(vp / vm, 1.0, 0.005);
}

TEST(ReferenceMaps, Tesla9CellProfile) {
  const AxisSamples s = load_ref("tesla_SF2013.dat");
  REQUIRE_REF(s, "tesla_SF2013.dat");
  const AxisProfile& p = tesla_9cell_profile();
  const double rms = rms_diff(s, [&](double z) { return p.eval(z).f; });
  const double vm = voltage_map(s, kK), vp = voltage_profile(p, kK);
  std::printf("tesla: RMS difference %.4f%% of peak; beta=1 voltage model/map - 1 = %+.4f%%\n", 100 * rms,
              100 * (vp / vm - 1));
  EXPECT_LE(rms, 0.02);
  EXPECT_NEAR(vp / vm, 1.0, 0.005);
}

TEST(ReferenceMaps, BuckedSolenoidPair) {
  const AxisSamples s = load_ref("fastbothsol_main100A.dat");
  REQUIRE_REF(s, "fastbothsol_main100A.dat");
  const Beamline b = make_fast_beamline();
  const BuckedSolenoid* sol = b.all<BuckedSolenoid>().front();
  // Model in units of its nominal peak (0.18 T); the element field on axis (the cached spline the tracker uses).
  const double rms = rms_diff(s, [&](double z) { return sol->field(0, 0, z, 0).B.z() / sol->peak_T; });
  std::size_t ipk = 0;
  for (std::size_t i = 0; i < s.z_m.size(); ++i)
    if (std::abs(s.value[i]) > std::abs(s.value[ipk])) ipk = i;
  std::printf("solenoid pair: RMS difference %.4f%% of peak; peak at z = %.4f m (map %.4f m)\n", 100 * rms,
              sol->z_peak_m, s.z_m[ipk]);
  EXPECT_LE(rms, 0.02);
  EXPECT_NEAR(sol->z_peak_m, s.z_m[ipk], 0.004);  // within two map samples
}

TEST(ReferenceMaps, AstraFilesLoadAsProfiles) {
  // Each reference map read through the ASTRA reader and the spline fit reproduces its own samples: the fit is a
  // smoothing least-squares spline with knots at twice the sample spacing, so it departs from the samples by the
  // mesh noise it removes; 0.1% RMS of the peak bounds that (SUPERFISH prints 7 digits; the noise is far lower).
  for (const char* name : {"rfgun_SF2013.dat", "tesla_SF2013.dat", "fastbothsol_main100A.dat", "sol_alone_100A.dat"}) {
    const AxisSamples s = load_ref(name);
    if (s.z_m.empty())
      PHOTOINJ_SKIP_WITHOUT_REFERENCE("fast-reference/" << name << " is absent under PHOTOINJ_SHARED_DIR");
    const AxisProfile p = load_astra_profile(photoinj::testing::fast_reference(name).string());
    const double rms = rms_diff(s, [&](double z) { return p.eval(z).f; });
    std::printf("%s: spline fit of the file, RMS %.2g%% of peak\n", name, 100 * rms);
    EXPECT_LE(rms, 1e-3) << name;
  }
}

namespace {

/// Kinetic energy (MeV) at z_stop of an electron started at rest-ish (0.5 keV) on the cathode at t = 0 and pushed
/// along the axis by Ez alone (on axis Er = B = 0): d(gamma beta)/dt = -e Ez / (m c), dz/dt = c beta; RK4 with
/// dt = 0.1 ps (w dt = 8e-4, the RK4 error ~1e-12 relative is far below the tolerance). Returns -1 if the
/// electron falls back onto the cathode.
double track_on_axis(const Beamline& b, double z_stop) {
  const double c = constants::c_m_per_s, mc2 = constants::m_e_c2_eV;
  double z = 0.0, u = 0.044, t = 0.0;  // u = gamma beta (0.5 keV)
  const double dt = 1e-13;
  auto f = [&](double zz, double uu, double tt, double& dz, double& du) {
    dz = c * uu / std::sqrt(1 + uu * uu);
    du = -b.field(0, 0, zz, tt).E.z() / mc2 * c;
  };
  while (z < z_stop) {
    double k1z, k1u, k2z, k2u, k3z, k3u, k4z, k4u;
    f(z, u, t, k1z, k1u);
    f(z + 0.5 * dt * k1z, u + 0.5 * dt * k1u, t + 0.5 * dt, k2z, k2u);
    f(z + 0.5 * dt * k2z, u + 0.5 * dt * k2u, t + 0.5 * dt, k3z, k3u);
    f(z + dt * k3z, u + dt * k3u, t + dt, k4z, k4u);
    z += dt / 6 * (k1z + 2 * k2z + 2 * k3z + k4z);
    u += dt / 6 * (k1u + 2 * k2u + 2 * k3u + k4u);
    t += dt;
    if (z < 0.0 || t > 1e-7) return -1.0;
  }
  return (std::sqrt(1 + u * u) - 1) * mc2 / 1e6;
}

/// Maximizes energy(phase) over one cavity's phase: 15-degree scan, then golden section to 0.01 degree.
double crest(RFCavity& cav, const std::function<double()>& energy) {
  double best = -2, bp = 0;
  for (double p = -180; p < 180; p += 15) {
    cav.phase_rad = deg_to_rad(p);
    const double e = energy();
    if (e > best) best = e, bp = p;
  }
  double a = bp - 15, b = bp + 15;
  const double g = 0.5 * (std::sqrt(5.0) - 1);
  auto at = [&](double p) {
    cav.phase_rad = deg_to_rad(p);
    return energy();
  };
  double x1 = b - g * (b - a), x2 = a + g * (b - a), f1 = at(x1), f2 = at(x2);
  while (b - a > 0.01) {
    if (f1 < f2)
      a = x1, x1 = x2, f1 = f2, x2 = a + g * (b - a), f2 = at(x2);
    else
      b = x2, x2 = x1, f2 = f1, x1 = b - g * (b - a), f1 = at(x1);
  }
  cav.phase_rad = deg_to_rad(0.5 * (a + b));
  return energy();
}

}  // namespace

TEST(ReferenceMaps, OnCrestEnergyGainMatchesTheReferenceTracking) {
  // Physics: a reference electron on axis, each cavity on crest (maximum energy), as ASTRA's auto-phasing does.
  // Reference: the start-to-end set's own one-particle tracking through the public maps (on crest):
  // about 4.27 MeV kinetic after the gun (0.50 m), 22.5 MeV after CC1 (4.15 m), 46.0 MeV after CC2 (6.20 m).
  // Tolerance: 0.5%: the reference quotes three digits, and the models' voltages agree with the maps to < 0.1%
  // (tests above); this test needs no file, so it runs without the maps too.
  Beamline b = make_fast_beamline();
  auto cav = b.all<RFCavity>();
  const double e_gun = crest(*cav[0], [&] { return track_on_axis(b, 0.50); });
  const double e_cc1 = crest(*cav[1], [&] { return track_on_axis(b, 4.15); });
  const double e_cc2 = crest(*cav[2], [&] { return track_on_axis(b, 6.20); });
  std::printf("on crest: %.4f MeV at 0.50 m, %.3f MeV at 4.15 m, %.3f MeV at 6.20 m\n", e_gun, e_cc1, e_cc2);
  EXPECT_NEAR(e_gun, 4.27, 0.005 * 4.27);
  EXPECT_NEAR(e_cc1, 22.5, 0.005 * 22.5);
  EXPECT_NEAR(e_cc2, 46.0, 0.005 * 46.0);
}
