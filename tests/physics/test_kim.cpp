// SPDX-License-Identifier: GPL-3.0-or-later
// Kim's model of an RF gun (K.-J. Kim, "RF and space-charge effects in laser-driven RF electron guns", NIM A 275
// (1989) 201): on axis Ez = E0 cos(kz) sin(wt + phi0) for 0 <= z <= 3 lambda/4, the field accelerating the electron
// (Kim writes the force +e Ez). With alpha = e E0 / (2 m c^2 k), the exit energy is
//   gamma_f = 1 + alpha [ (3 pi / 2) sin(phi_e) + cos(phi_e) ],
// phi_e the electron's RF phase phi = wt - kz + phi0 taken as constant over the gun (its value at the exit), and the
// phase tends to phi_inf ~ phi0 + 1/(2 alpha sin(phi0)) (Kim's eq. 13).
#include <gtest/gtest.h>

#include <cmath>

#include "photoinj/common/units.hpp"
#include "photoinj/fieldmaps/axis_profile.hpp"
#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/physics/tracker.hpp"

using namespace photoinj;
using namespace photoinj::physics;
using constants::c_m_per_s;
using constants::m_e_c2_eV;
using constants::pi;

namespace {

constexpr double f_rf = 1.3e9;
const double lambda = c_m_per_s / f_rf, k = 2 * pi / lambda, omega = 2 * pi * f_rf;
const double z_exit = 0.75 * lambda;

/// The Kim cavity as an RFCavity: profile cos(kz) on [0, 3 lambda/4] (max |f| = 1 at z = 0). RFCavity's field is
/// peak f(z) cos(wt + phase) and the electron's force is -e Ez, so Kim's accelerating Ez = -E0 cos(kz) sin(wt + phi0)
/// in our sign is obtained with phase = phi0 + pi/2: cos(wt + phi0 + pi/2) = -sin(wt + phi0).
fieldmaps::Beamline kim_gun(double E0, double phi0) {
  std::vector<double> z, f;
  const int n = 2001;
  for (int i = 0; i < n; ++i) {
    z.push_back(z_exit * i / (n - 1));
    f.push_back(std::cos(k * z.back()));
  }
  fieldmaps::RFCavity cav;
  cav.name = "kim";
  cav.profile = fieldmaps::AxisProfile::from_samples(z, f, "Kim profile");
  cav.frequency_Hz = f_rf;
  cav.peak_field_V_per_m = E0;
  cav.phase_rad = phi0 + pi / 2;
  cav.autophase = false;
  fieldmaps::Beamline b = fieldmaps::make_drift_beamline();
  b.elements.push_back(cav);
  return b;
}

/// An independent code path: classical RK4 with a fixed small step of the on-axis equations in t with the analytic
/// field, dz/dt = c u/gamma, du/dt = (e E0/(m c)) cos(kz) sin(wt + phi0), started at rest at z = 0, t = 0; returns
/// gamma and t where z = z_exit (linear interpolation between the last two steps: h^2 error negligible at h = 1e-15
/// s). The test checks that halving the step changes gamma_f by < 1e-10.
std::pair<double, double> direct(double E0, double phi0, double h = 2e-15) {
  const double a = E0 / m_e_c2_eV * c_m_per_s;  // e E0/(m c), 1/s
  auto rhs = [&](double t, double z, double u, double& dz, double& du) {
    const double g = std::sqrt(1 + u * u);
    dz = c_m_per_s * u / g;
    du = (z <= z_exit ? a * std::cos(k * z) : 0.0) * std::sin(omega * t + phi0);
  };
  double t = 0, z = 0, u = 0;
  while (true) {
    double k1z, k1u, k2z, k2u, k3z, k3u, k4z, k4u;
    rhs(t, z, u, k1z, k1u);
    rhs(t + h / 2, z + h / 2 * k1z, u + h / 2 * k1u, k2z, k2u);
    rhs(t + h / 2, z + h / 2 * k2z, u + h / 2 * k2u, k3z, k3u);
    rhs(t + h, z + h * k3z, u + h * k3u, k4z, k4u);
    const double zn = z + h / 6 * (k1z + 2 * k2z + 2 * k3z + k4z);
    const double un = u + h / 6 * (k1u + 2 * k2u + 2 * k3u + k4u);
    if (zn >= z_exit) {
      const double s = (z_exit - z) / (zn - z);
      const double uf = u + s * (un - u);
      return {std::sqrt(1 + uf * uf), t + s * h};
    }
    if (zn < 0 || t > 5e-9) return {std::nan(""), std::nan("")};
    t += h;
    z = zn;
    u = un;
  }
}

}  // namespace

// Reference 1: the direct integration above (analytic cos(kz), no spline, no SUNDIALS). Tolerance: 1e-7 relative in
// gamma_f and the exit time: the quintic-spline representation of cos(kz) from 2001 samples is accurate to 1e-10,
// the tracker runs at rtol 1e-10 (global error ~ steps x rtol ~ 1e-8; at the default rtol 1e-8 the deviation is
// 2e-6, the accumulated integration error) and the RK4 reference's own error is < 1e-10.
//
// Reference 2: Kim's formula with the exit phase phi_e of the tracked electron. Tolerance: Kim's derivation takes
// phi as constant although it slips by 1/(2 alpha sin phi0) ~ 0.2 rad while the electron is slow (in the first
// ~1/alpha of a radian in kz), so the formula's error is O(1/alpha); we bound it by 0.1/alpha (2.8% at
// alpha = 3.6, 1.4% at 7.2; measured 1.5% and 0.7%) and check that it falls by about half when alpha doubles.
// Reference 3: Kim's asymptotic phase phi_inf = phi0 + 1/(2 alpha sin phi0), within 0.1 rad (same order of
// approximation).
TEST(KimModel, DirectIntegrationIsConverged) {
  const double g1 = direct(100e6, 0.8).first, g2 = direct(100e6, 0.8, 1e-15).first;
  EXPECT_NEAR(g1, g2, 1e-10 * g2);
}

TEST(KimModel, ExitEnergyAgainstLaunchPhase) {
  double worst_previous = 0;
  for (double E0 : {100e6, 200e6}) {
    const double alpha = E0 / (2 * m_e_c2_eV * k);
    double worst_model = 0, worst_direct = 0;
    for (double phi0_deg : {30.0, 45.0, 60.0, 75.0, 90.0}) {
      const double phi0 = phi0_deg * pi / 180;
      auto b = kim_gun(E0, phi0);
      TrackingConfig cfg;  // 100x tighter than the defaults: this compares two accurate integrations
      cfg.rtol = 1e-10;
      cfg.atol_position_m = 1e-11;
      cfg.atol_momentum = 1e-10;
      Tracker tr(b, cfg);
      Particle p;  // at rest on the cathode at t = 0
      p.weight_C = 1e-15;
      Bunch at = tr.track_one(p, {{"exit", z_exit}});
      ASSERT_TRUE(at[0].alive()) << "phi0 " << phi0_deg;
      const double gamma = at[0].gamma();
      auto [g_ref, t_ref] = direct(E0, phi0);
      EXPECT_NEAR(gamma, g_ref, 1e-7 * g_ref) << "E0 " << E0 << " phi0 " << phi0_deg;
      worst_direct = std::max(worst_direct, std::abs(gamma - g_ref) / g_ref);
      EXPECT_NEAR(at[0].t, t_ref, 1e-7 * t_ref);
      const double phi_e = omega * at[0].t - k * z_exit + phi0;
      const double g_kim = 1 + alpha * (1.5 * pi * std::sin(phi_e) + std::cos(phi_e));
      const double rel = std::abs(gamma - g_kim) / gamma;
      worst_model = std::max(worst_model, rel);
      EXPECT_LT(rel, 0.1 / alpha) << "alpha " << alpha << " phi0 " << phi0_deg << ": tracked " << gamma << ", Kim "
                                  << g_kim;
      const double phi_inf = phi0 + 1 / (2 * alpha * std::sin(phi0));
      EXPECT_NEAR(phi_e, phi_inf, 0.1) << "alpha " << alpha << " phi0 " << phi0_deg;
    }
    std::printf(
        "Kim model: alpha = %.2f, largest relative deviation of gamma_f from Kim's formula %.4f, from the "
        "direct integration %.1e\n",
        alpha, worst_model, worst_direct);
    if (E0 > 150e6) {
      EXPECT_LT(worst_model, 0.6 * worst_previous);
    }
    worst_previous = worst_model;
  }
}
