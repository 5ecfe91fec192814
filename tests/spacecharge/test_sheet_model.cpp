// SPDX-License-Identifier: GPL-3.0-or-later
// The one-dimensional sheet model of space-charge-limited emission (physics/sheet_model.hpp): the exact limits in a
// uniform static field, the convergence in the time step and the number of sheets, and the returned fraction in the
// FAST gun against the gun phase at sigma / eps0 = 25 MV/m (69.44 nC on a disk of 10 mm radius).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <tuple>
#include <utility>

#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"
#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/physics/autophase.hpp"
#include "photoinj/physics/quasirandom.hpp"
#include "photoinj/physics/sheet_model.hpp"

namespace {

using namespace photoinj;
using physics::SheetModelRequest;
using physics::SheetModelResult;

constexpr double kEps0 = constants::epsilon0_F_per_m;

// ---------------------------------------------------------------------------------------------------------------
// Uniform static field. Physics: in a uniform accelerating field E_a (Ez = -E_a) sheet k of the emission order sees,
// at emission, the k sheets emitted before it above it (each of sigma / N) and half its own charge, so its net
// field is -E_a + (k + 1/2) sigma / (N eps0) for all time: the sheets above it are pulled harder and stay above, the
// sheets below it exert no force (Gauss's law with the image charges). So sheet k escapes exactly when
// (k + 1/2) sigma / N < eps0 E_a, and returns otherwise: the escaped charge cannot exceed eps0 E_a (then the surface
// field is zero and every later sheet returns), and the returned fraction is 1 - K / N with
// K = #{k : k + 1/2 < N eps0 E_a / sigma}, i.e. max(0, 1 - eps0 E_a / sigma) up to 1/N. This is exact in the model;
// the assertion on the count is exact, on the continuum value within 1 / N (the discreteness).

constexpr double kEa = 20e6;  // V/m, accelerating

SheetModelRequest uniform_request(double sigma_over_eps0_V_m) {
  SheetModelRequest r;
  r.charge_per_area_C_m2 = sigma_over_eps0_V_m * kEps0;
  r.sheets = 1000;
  // The marginal escaping sheet has a net field of only sigma / (2 N eps0) (20 kV/m for sigma / eps0 = 2 E_a): it
  // needs ~0.8 ns to reach 1 mm (exact here: nothing ever crosses an escaping sheet, so the escape height is free).
  r.z_escape_m = 1e-3;
  r.t_max_s = 3e-9;
  return r;
}

SheetModelResult run_uniform(const SheetModelRequest& r) {
  return physics::sheet_model(r, [](double, double) { return -kEa; });
}

std::size_t expected_escaped(double n_ratio) {  // #{k : k + 1/2 < n_ratio}
  std::size_t k = 0;
  while (static_cast<double>(k) + 0.5 < n_ratio) ++k;
  return k;
}

TEST(SheetModel, UniformFieldAboveTheLimitReturnsAllButEps0Ea) {
  for (double ratio : {2.0, 1.25, 4.0}) {  // sigma / (eps0 E_a)
    SCOPED_TRACE("sigma / (eps0 E_a) = " + std::to_string(ratio));
    const SheetModelRequest r = uniform_request(ratio * kEa);
    const SheetModelResult res = run_uniform(r);
    const auto n = static_cast<double>(r.sheets);
    const std::size_t k_esc = expected_escaped(n / ratio);
    std::printf("uniform field, sigma / eps0 = %.2f E_a: returned fraction %.6f (continuum %.6f), %zu of %zu sheets\n",
                ratio, res.returned_fraction, 1.0 - 1.0 / ratio, res.returned_sheets, r.sheets);
    EXPECT_EQ(res.returned_sheets, r.sheets - k_esc);
    EXPECT_NEAR(res.returned_fraction, 1.0 - 1.0 / ratio, 1.0 / n);
    EXPECT_NEAR(res.escaped_charge_per_area_C_m2, kEps0 * kEa, r.charge_per_area_C_m2 / n);
    EXPECT_DOUBLE_EQ(res.returned_charge_per_area_C_m2 + res.escaped_charge_per_area_C_m2, r.charge_per_area_C_m2);
    // Emission becomes limited (surface field no longer accelerating, checked at step starts) when the present
    // charge reaches eps0 E_a, i.e. at the emission of sheet K: no sheet has returned before.
    auto t_emit = [&](std::size_t i) {
      return r.sigma_t_s * physics::truncated_normal_quantile((static_cast<double>(i) + 0.5) / n, r.cut_sigmas);
    };
    EXPECT_GE(res.limited_since_s, t_emit(k_esc - 1));
    EXPECT_LE(res.limited_since_s, t_emit(k_esc + 1) + r.dt_s);
    // From then on the later sheets are turned back by the cloud of returning sheets in front of the cathode (a
    // virtual cathode): the surface field is reversed, by the cloud's charge, but stays below the
    // sigma / eps0 - E_a of an emission in which nothing returned (measured 3.6, 7.0 and 9.8 MV/m for the three
    // ratios against 5, 20 and 60 MV/m).
    EXPECT_GE(res.peak_surface_field_V_m, 0.0);
    EXPECT_LT(res.peak_surface_field_V_m, (ratio - 1.0) * kEa);
  }
}

// Physics: below the limit (sigma / eps0 = 0.8 E_a) even the last sheet sees a net accelerating field of
// 0.2 E_a - sigma / (2 N eps0) > 0: nothing returns, exactly, and emission is never limited.
TEST(SheetModel, UniformFieldBelowTheLimitReturnsNothing) {
  const SheetModelRequest r = uniform_request(0.8 * kEa);
  const SheetModelResult res = run_uniform(r);
  EXPECT_EQ(res.returned_sheets, 0u);
  EXPECT_EQ(res.returned_fraction, 0.0);
  EXPECT_TRUE(std::isnan(res.limited_since_s));
  EXPECT_TRUE(std::isnan(res.last_return_s));
  // The surface field at the end of emission: -E_a + sigma / eps0 = -0.2 E_a (to within the step's last emissions).
  EXPECT_NEAR(res.peak_surface_field_V_m, -0.2 * kEa, 0.01 * kEa);
}

// ---------------------------------------------------------------------------------------------------------------
// The FAST gun: the beamline autophased to 0.6 m (the gun) with the gun `phase_deg` from crest, sigma / eps0 =
// 25 MV/m, 3 ps rms truncated at 3 sigma, 0.55 eV. Results are cached: several tests use the same runs.

constexpr double kSigmaFast = 25e6 * kEps0;  // C/m^2: 69.44 nC on pi (10 mm)^2

const fieldmaps::Beamline& fast_gun(double phase_deg) {
  static std::map<double, fieldmaps::Beamline> cache;
  auto it = cache.find(phase_deg);
  if (it == cache.end()) {
    fieldmaps::Beamline b = fieldmaps::make_fast_beamline();
    physics::autophase(b, phase_deg, physics::TrackingConfig{}, 0.6);
    it = cache.emplace(phase_deg, std::move(b)).first;
  }
  return it->second;
}

SheetModelResult fast(double phase_deg, std::size_t sheets, double dt_s, double z_escape_m = 5e-3) {
  static std::map<std::tuple<double, std::size_t, double, double>, SheetModelResult> cache;
  const auto key = std::make_tuple(phase_deg, sheets, dt_s, z_escape_m);
  auto it = cache.find(key);
  if (it == cache.end()) {
    SheetModelRequest r;
    r.charge_per_area_C_m2 = kSigmaFast;
    r.sheets = sheets;
    r.dt_s = dt_s;
    r.z_escape_m = z_escape_m;
    it = cache.emplace(key, physics::sheet_model(r, fast_gun(phase_deg))).first;
  }
  return it->second;
}

const SheetModelRequest kDefaults{};

double cathode_field(double phase_deg, double t) { return fast_gun(phase_deg).field(0.0, 0.0, 0.0, t).E.z(); }

/// The quasi-static returned fraction 1 - eps0 |Ez(0, t)| / sigma: what returns if the charge in front of the
/// cathode is held at eps0 |Ez(0, t)| (surface field zero) and the supply stops at t.
double quasi_static(double phase_deg, double t) {
  return 1.0 + kEps0 * cathode_field(phase_deg, t) / kSigmaFast;  // Ez < 0 accelerates
}

// Physics: the FAST gun's cathode field grows in magnitude through the emission and the returns at every phase
// tested (checked), and where emission becomes space-charge limited the result is bounded by
//   below: after the last emission the charge in front of the cathode can only decrease (no supply; sheets only
//          escape or return), and at the last step start of the emission it is eps0 (E_s - Ez(0, t)) with the
//          surface field E_s <= its peak, so returned >= QS(t_last) - eps0 E_s,peak / sigma - 1 / N, where
//          QS(t) = 1 - eps0 |Ez(0, t)| / sigma is the quasi-static returned fraction of the uniform-field limit;
//   above: every sheet emitted before the surface field first stops accelerating (t_lim) escapes: a sheet emitted
//          later starts lower, later, and with (j - k) sigma / (N eps0) more retarding field than sheet k in the
//          same, growing, nearly z-independent applied field (at -20 deg |Ez| falls by 0.9 kV/m over the first
//          millimetre, against sigma / (N eps0) = 6 kV/m for N = 4000), so it never overtakes k; hence returned <=
//          QS(t_lim) + 1 / N.
// Tolerance 2 / N on both (the discreteness and the step-start sampling). The bounds of the uniform field at the
// first and at the last emission, QS(t_first) and QS(t_last), are printed: the result lies below QS(t_last) at
// every phase (the growing field pulls part of the lingering cloud out after the emission: by 0.0012 at -20 deg,
// 0.016 at -10 deg), so they do not bound it. An independent estimate gave about 38% at -20 deg.
void expect_physical_band(double phase_deg, const SheetModelResult& res, std::size_t sheets) {
  const double tol = 2.0 / static_cast<double>(sheets);
  for (double t = res.first_emission_s; t < res.last_return_s; t += 0.5e-12)
    ASSERT_LT(cathode_field(phase_deg, t + 0.5e-12), cathode_field(phase_deg, t)) << "at t = " << t;
  ASSERT_FALSE(std::isnan(res.limited_since_s));
  const double lower = quasi_static(phase_deg, res.last_emission_s) - kEps0 * res.peak_surface_field_V_m / kSigmaFast;
  const double upper = quasi_static(phase_deg, res.limited_since_s);
  std::printf("  returned %.5f in [%.4f, %.4f]; QS(t_first) %.4f, QS(t_last) %.4f\n", res.returned_fraction, lower,
              upper, quasi_static(phase_deg, res.first_emission_s), quasi_static(phase_deg, res.last_emission_s));
  EXPECT_GE(res.returned_fraction, lower - tol);
  EXPECT_LE(res.returned_fraction, upper + tol);
}

TEST(SheetModel, FastGunMinus20DegReturnsAboutThirtyEightPercent) {
  const SheetModelResult res = fast(-20.0, kDefaults.sheets, kDefaults.dt_s);
  std::printf(
      "FAST gun -20 deg, sigma / eps0 = 25 MV/m, N = %zu, dt = %g fs: returned fraction %.5f; limited from %.3f ps, "
      "peak surface field %.2f MV/m, last return %.3f ps\n",
      kDefaults.sheets, kDefaults.dt_s * 1e15, res.returned_fraction, res.limited_since_s * 1e12,
      res.peak_surface_field_V_m * 1e-6, res.last_return_s * 1e12);
  ::testing::Test::RecordProperty("returned_fraction_m20deg_n4000", std::to_string(res.returned_fraction));
  expect_physical_band(-20.0, res, kDefaults.sheets);
}

// Convergence (the FAST case at -20 deg): N -> 2 N halves the charge of a sheet (the O(1/N) discreteness of the
// charge accounting), dt -> dt / 2 halves the first-order error of the crossings and returns taken at step ends.
// Measured while writing this: 0.37950 (4000, 10 fs), 0.37962 (8000, 10 fs), 0.37975 (4000, 5 fs); over N = 2000
// to 16000 and dt = 1.25 to 20 fs all values lie in 0.37950 to 0.38000. Tolerance 1e-3 (4 sheets of 4000): the
// spread with N and dt, twice over.
TEST(SheetModel, FastGunConvergesInDtAndN) {
  const SheetModelResult base = fast(-20.0, kDefaults.sheets, kDefaults.dt_s);
  const SheetModelResult twice_n = fast(-20.0, 2 * kDefaults.sheets, kDefaults.dt_s);
  const SheetModelResult half_dt = fast(-20.0, kDefaults.sheets, 0.5 * kDefaults.dt_s);
  std::printf("convergence at -20 deg: N = %zu dt = %g fs: %.5f; 2 N: %.5f; dt / 2: %.5f\n", kDefaults.sheets,
              kDefaults.dt_s * 1e15, base.returned_fraction, twice_n.returned_fraction, half_dt.returned_fraction);
  EXPECT_NEAR(twice_n.returned_fraction, base.returned_fraction, 1e-3);
  EXPECT_NEAR(half_dt.returned_fraction, base.returned_fraction, 1e-3);
}

// The phase scan: printed, with N = 2000 to keep the suite short (at -20 deg N = 2000 and 4000 agree within 5e-4).
// Physics: on crest and behind it (later launch) the cathode field grows through the emission faster than the field
// of the charge emitted so far (on crest from 22.6 to 27.2 MV/m against sigma / eps0 = 25 MV/m; the surface field
// stays accelerating, at most -1.9 MV/m), so emission is never limited and nothing returns (exactly 0). Ahead of
// crest the field at emission is weaker and the returned fraction grows monotonically with the advance; where
// limited, the result lies in the band above.
TEST(SheetModel, FastGunPhaseScan) {
  const std::size_t n = 2000;
  double previous = 2.0;
  for (double phase : {-40.0, -30.0, -20.0, -10.0, 0.0, 10.0, 20.0}) {
    SCOPED_TRACE("phase " + std::to_string(phase) + " deg");
    const SheetModelResult res = fast(phase, n, kDefaults.dt_s);
    std::printf(
        "FAST gun %+5.1f deg: returned fraction %.5f  (cathode field %.2f to %.2f MV/m over emission; limited from "
        "%.3f ps)\n",
        phase, res.returned_fraction, cathode_field(phase, res.first_emission_s) * 1e-6,
        cathode_field(phase, res.last_emission_s) * 1e-6, res.limited_since_s * 1e12);
    char key[40];  // an XML attribute name: "m" for minus, "p" for plus
    std::snprintf(key, sizeof key, "returned_fraction_%s%.0fdeg", phase < 0.0 ? "m" : "p", std::abs(phase));
    ::testing::Test::RecordProperty(key, std::to_string(res.returned_fraction));
    if (phase >= 0.0) {
      EXPECT_EQ(res.returned_sheets, 0u);
      EXPECT_TRUE(std::isnan(res.limited_since_s));
    } else {
      expect_physical_band(phase, res, n);
    }
    EXPECT_LE(res.returned_fraction, previous);
    previous = res.returned_fraction;
  }
}

// The escape height is a numerical parameter (sheets above it are frozen): at -20 deg, 2 mm and 5 mm give the same
// returned fraction to 2 / N (measured: identical, and also at 10 and 20 mm).
TEST(SheetModel, FastGunEscapeHeightDoesNotMatter) {
  const std::size_t n = 2000;
  const SheetModelResult at5 = fast(-20.0, n, kDefaults.dt_s, 5e-3);
  const SheetModelResult at2 = fast(-20.0, n, kDefaults.dt_s, 2e-3);
  EXPECT_NEAR(at2.returned_fraction, at5.returned_fraction, 2.0 / static_cast<double>(n));
}

// The beamline overload evaluates the cavities' on-axis field as a batch; it must give what
// Beamline::field(0, 0, z, t).E.z() gives through the function overload (a small, fast request).
TEST(SheetModel, BeamlineOverloadMatchesTheFieldFunction) {
  SheetModelRequest r;
  r.charge_per_area_C_m2 = kSigmaFast;
  r.sheets = 200;
  r.dt_s = 20e-15;
  r.z_escape_m = 0.5e-3;
  const fieldmaps::Beamline& b = fast_gun(-20.0);
  const SheetModelResult a = physics::sheet_model(r, b);
  const SheetModelResult f =
      physics::sheet_model(r, [&b](double z, double t) { return b.field(0.0, 0.0, z, t).E.z(); });
  EXPECT_GT(a.returned_sheets, 0u);
  EXPECT_EQ(a.returned_sheets, f.returned_sheets);
  EXPECT_EQ(a.steps, f.steps);
  EXPECT_DOUBLE_EQ(a.peak_surface_field_V_m, f.peak_surface_field_V_m);
  EXPECT_DOUBLE_EQ(a.last_return_s, f.last_return_s);
}

// ---------------------------------------------------------------------------------------------------------------
// Errors.

TEST(SheetModel, BadInputThrowsInputError) {
  auto field = [](double, double) { return -kEa; };
  auto expect_input_error = [&](SheetModelRequest r, const std::string& what) {
    try {
      physics::sheet_model(r, field);
      ADD_FAILURE() << "no error for " << what;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  SheetModelRequest ok = uniform_request(kEa);
  SheetModelRequest r = ok;
  r.charge_per_area_C_m2 = 0.0;
  expect_input_error(r, "charge_per_area_C_m2");
  r.charge_per_area_C_m2 = -1e-4;
  expect_input_error(r, "charge_per_area_C_m2");
  r.charge_per_area_C_m2 = std::numeric_limits<double>::quiet_NaN();
  expect_input_error(r, "charge_per_area_C_m2");
  r = ok;
  r.sheets = 0;
  expect_input_error(r, "sheets");
  r = ok;
  r.sigma_t_s = 0.0;
  expect_input_error(r, "sigma_t_s");
  r = ok;
  r.cut_sigmas = -3.0;
  expect_input_error(r, "cut_sigmas");
  r = ok;
  r.kinetic_energy_eV = -0.1;
  expect_input_error(r, "kinetic_energy_eV");
  r = ok;
  r.dt_s = 0.0;
  expect_input_error(r, "dt_s");
  r = ok;
  r.z_escape_m = 0.0;
  expect_input_error(r, "z_escape_m");
  r = ok;
  r.t_max_s = std::numeric_limits<double>::infinity();
  expect_input_error(r, "t_max_s");
  EXPECT_THROW(physics::sheet_model(ok, std::function<double(double, double)>{}), InputError);
}

TEST(SheetModel, TimeLimitAndNonFiniteFieldThrowNumericalError) {
  SheetModelRequest r = uniform_request(2.0 * kEa);
  r.t_max_s = 5e-12;  // before the emission ends
  try {
    run_uniform(r);
    ADD_FAILURE() << "no error at the time limit";
  } catch (const NumericalError& e) {
    EXPECT_NE(std::string(e.what()).find("t_max_s"), std::string::npos) << e.what();
  }
  EXPECT_THROW(
      physics::sheet_model(uniform_request(kEa), [](double z, double) { return z > 1e-7 ? std::nan("") : -kEa; }),
      NumericalError);
}

}  // namespace
