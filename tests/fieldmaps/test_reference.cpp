// SPDX-License-Identifier: GPL-3.0-or-later
// Agreement of the embedded FAST models with the public SUPERFISH/POISSON maps in ../shared/fast-reference/.
//
// Physics/reference: the maps of the NIUaard/FAST start-to-end set (README there). Both sides are normalized as
// ASTRA does (max |field| = 1 for the RF maps; the solenoid pair in units of its 0.18 T nominal peak against the
// map over its max). Tolerances are the acceptance figures: RMS difference <= 2% of the peak over each
// map's range, and the beta = 1 voltage |int e(z) exp(i k z) dz| (k = w/c, 1.3 GHz) within 0.5%.
// The maps are not in this repository; without ../shared the tests skip.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <cstdio>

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

#define REQUIRE_REF(s, name)                                                                              \
  if (s.z_m.empty())                                                                                      \
  GTEST_SKIP() << "../shared/fast-reference/" name " is absent (a fresh clone has no ../shared); the "   \
                  "agreement with the public FAST maps is checked where the reference material exists"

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
    if (s.z_m.empty()) GTEST_SKIP() << "../shared/fast-reference/" << name << " is absent";
    const AxisProfile p = load_astra_profile(photoinj::testing::fast_reference(name).string());
    const double rms = rms_diff(s, [&](double z) { return p.eval(z).f; });
    std::printf("%s: spline fit of the file, RMS %.2g%% of peak\n", name, 100 * rms);
    EXPECT_LE(rms, 1e-3) << name;
  }
}
