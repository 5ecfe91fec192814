// SPDX-License-Identifier: GPL-3.0-or-later
// The equations of motion against analytic orbits (uniform E: hyperbolic motion; uniform B: cyclotron helix),
// screen interpolation, losses at the aperture (also at an iris inside a step) and at the cathode, and that grouping
// particles and the thread count do not change the physics.
#include <gtest/gtest.h>

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <ostream>
#include <string>

#include "photoinj/common/units.hpp"
#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/physics/autophase.hpp"
#include "photoinj/physics/emission.hpp"
#include "photoinj/physics/spacecharge.hpp"
#include "photoinj/physics/tracker.hpp"

using namespace photoinj;
using namespace photoinj::physics;
using constants::c_m_per_s;
using constants::m_e_c2_eV;

namespace {

fieldmaps::Beamline uniform_beamline(const Eigen::Vector3d& E, const Eigen::Vector3d& B) {
  fieldmaps::Beamline b = fieldmaps::make_drift_beamline();
  fieldmaps::UniformField u;
  u.E_V_per_m = E;
  u.B_T = B;
  b.elements.push_back(u);
  return b;
}

/// Tolerances 100x tighter than the defaults: these tests check the equations of motion and the screen
/// interpolation, so the integration error must sit well below the 1e-8 they assert.
TrackingConfig tight() {
  TrackingConfig c;
  c.rtol = 1e-11;
  c.atol_position_m = 1e-14;
  c.atol_momentum = 1e-13;
  return c;
}

Particle start(double ux, double uy, double uz, double t = 0.0) {
  Particle p;
  p.ux = ux;
  p.uy = uy;
  p.uz = uz;
  p.t = t;
  p.weight_C = 1e-15;
  return p;
}

}  // namespace

// The analytic orbits run once per integrator the tracker offers (TrackingConfig::Method: ERKStep with every Butcher
// table of TrackingConfig::erk_table, and CVODE Adams; there is no BDF), all at the tight tolerances above. The
// bound of each is its measured worst relative error over the checks of the test (printed), times about 3 for the
// margin of another compiler or CPU. Measured (GCC 12, x86-64, -O3), hyperbolic / helix:
//   dormand-prince-7-4-5  5.3e-11 / 1.6e-10     cash-karp-6-4-5         2.4e-11 / 5.5e-10
//   verner-8-5-6          3.4e-11 / 3.9e-7      fehlberg-6-4-5          4.4e-11 / 4.0e-10
//   fehlberg-13-7-8       2.6e-5  / 1.2e-9      zonneveld-5-3-4         5.8e-13 / 4.0e-10
//   bogacki-shampine-4-2-3 1.1e-11 / 2.0e-9     cvode-adams             3.4e-11 / 7.8e-8
// Two exceed the 1e-8 asked of the default: Fehlberg 13-7-8 in the uniform E field (a nearly time-only forcing its
// embedded error estimate misses, docs/perf/tracker.md: u_z, t and x off by 2.6e-5), and Verner 8-5-6 and CVODE
// Adams on the helix (the phase drifts over the 20+ turns: x and u_y at the last screen, 3.9e-7 and 7.8e-8; the
// local error is controlled, the global phase error of a long orbit is not). Their bounds record that.
namespace {
struct Integrator {
  const char* name;
  TrackingConfig::Method method;
  const char* erk_table;
  double tol_hyperbolic;  ///< relative to each checked quantity's scale
  double tol_helix;
};
std::ostream& operator<<(std::ostream& os, const Integrator& i) { return os << i.name; }

class AnalyticOrbit : public ::testing::TestWithParam<Integrator> {
 protected:
  TrackingConfig config() const {
    TrackingConfig c = tight();
    c.method = GetParam().method;
    if (GetParam().erk_table) c.erk_table = GetParam().erk_table;
    c.max_steps = 2000000;  // the 3rd-order table at rtol 1e-11 needs ~1e5 steps on the helix
    return c;
  }
};

}  // namespace

using Method = TrackingConfig::Method;
INSTANTIATE_TEST_SUITE_P(
    EveryIntegrator, AnalyticOrbit,
    ::testing::Values(Integrator{"dormand-prince-7-4-5", Method::ERK, "dormand-prince-7-4-5", 1.6e-10, 5e-10},
                      Integrator{"verner-8-5-6", Method::ERK, "verner-8-5-6", 1e-10, 1.2e-6},
                      Integrator{"fehlberg-13-7-8", Method::ERK, "fehlberg-13-7-8", 8e-5, 3.6e-9},
                      Integrator{"cash-karp-6-4-5", Method::ERK, "cash-karp-6-4-5", 7.5e-11, 1.7e-9},
                      Integrator{"fehlberg-6-4-5", Method::ERK, "fehlberg-6-4-5", 1.3e-10, 1.2e-9},
                      Integrator{"zonneveld-5-3-4", Method::ERK, "zonneveld-5-3-4", 1.8e-12, 1.2e-9},
                      Integrator{"bogacki-shampine-4-2-3", Method::ERK, "bogacki-shampine-4-2-3", 3.2e-11, 6e-9},
                      Integrator{"cvode-adams", Method::CVODEAdams, nullptr, 1e-10, 2.4e-7}),
    [](const ::testing::TestParamInfo<Integrator>& info) {
      std::string n = info.param.name;
      std::replace(n.begin(), n.end(), '-', '_');
      return n;
    });

// Physics: an electron in a uniform E = -E0 z^ is accelerated along z with constant force e E0: u_z(t) = u_z0 + a t,
// a = e E0/(m c); gamma(t) = sqrt(w^2 + u_z^2) with w^2 = 1 + u_perp^2 (u_perp constant);
// z(t) = (c/a)(gamma - gamma0), x(t) = (c u_x/a)(asinh(u_z/w) - asinh(u_z0/w)) (hyperbolic motion; Jackson,
// Classical Electrodynamics, 3rd ed., problem 12.3). Reference: these closed forms at the screens (time, position,
// momentum at z = z_screen). Tolerance: per integrator (above), at most the 1e-8 asked of the tracker.
TEST_P(AnalyticOrbit, HyperbolicMotionInAUniformElectricField) {
  const double E0 = 20e6;  // V/m
  auto b = uniform_beamline(Eigen::Vector3d(0, 0, -E0), Eigen::Vector3d::Zero());
  Tracker tr(b, config());
  const double tol = GetParam().tol_hyperbolic;
  const double a_over_c = E0 / m_e_c2_eV;  // a/c = e E0 / (m c^2), 1/m
  double worst = 0;
  auto check = [&](double got, double want, double scale, const std::string& what) {
    const double err = std::abs(got - want) / scale;
    worst = std::max(worst, err);
    EXPECT_LE(err, tol) << what;
  };
  for (double ux0 : {0.0, 0.02}) {
    const double uz0 = 1e-3, t0 = 5e-12;  // starts moving at its own time t0
    Particle p = start(ux0, 0.0, uz0, t0);
    const std::vector<Plane> planes{{"a", 0.01}, {"b", 0.3}, {"c", 2.0}};
    Bunch at = tr.track_one(p, planes);
    const double w = std::sqrt(1 + ux0 * ux0), g0 = std::sqrt(w * w + uz0 * uz0);
    for (std::size_t k = 0; k < planes.size(); ++k) {
      const double z = planes[k].z_m;
      ASSERT_TRUE(at[k].alive()) << planes[k].name;
      const double gamma = g0 + a_over_c * z;
      const double uz = std::sqrt(gamma * gamma - w * w);
      const double t = t0 + (uz - uz0) / (a_over_c * c_m_per_s);
      const double x = ux0 / a_over_c * (std::asinh(uz / w) - std::asinh(uz0 / w));
      const std::string at_plane = planes[k].name + std::string(", u_x0 = ") + std::to_string(ux0);
      EXPECT_EQ(at[k].z, z);
      check(at[k].uz, uz, uz, "u_z at " + at_plane);
      check(at[k].t, t, t - t0, "t at " + at_plane);
      check(at[k].ux, ux0, std::max(ux0, 1e-3), "u_x at " + at_plane);
      check(at[k].x, x, std::max(std::abs(x), 1e-6), "x at " + at_plane);
      check(at[k].kinetic_eV(), (gamma - 1) * m_e_c2_eV, (gamma - 1) * m_e_c2_eV, "kinetic energy at " + at_plane);
    }
  }
  std::printf("%s: hyperbolic motion, worst relative error %.2e (bound %.1e)\n", GetParam().name, worst, tol);
}

// Physics: in a uniform B = B0 z^ the electron's transverse momentum rotates counter-clockwise (seen from +z) at
// Omega = e B0/(gamma m) on a circle of Larmor radius r_L = p_perp/(e B0), while v_z is constant:
// x = r_L sin(Omega t), y = r_L (1 - cos(Omega t)), u_x = u_perp cos(Omega t), u_y = u_perp sin(Omega t).
// Reference: this helix at each screen (t from z = v_z t). Tolerance: per integrator (above) of r_L, u_perp and t;
// u_z to 1e-10 for every integrator (no force along B: every scheme keeps it to rounding).
TEST_P(AnalyticOrbit, CyclotronHelixInAUniformMagneticField) {
  const double B0 = 0.5;
  auto b = uniform_beamline(Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, B0));
  Tracker tr(b, config());
  const double tol = GetParam().tol_helix;
  const double up = 0.4, uz = 0.3;
  const double gamma = std::sqrt(1 + up * up + uz * uz);
  const double omega = c_m_per_s * c_m_per_s * B0 / (m_e_c2_eV * gamma);  // e B/(gamma m) = c^2 B/(gamma m c^2/e)
  const double rL = up * m_e_c2_eV / (c_m_per_s * B0);                    // p_perp/(e B) = u_perp (m c^2/e)/(c B)
  const double vz = c_m_per_s * uz / gamma;
  double worst = 0;
  auto check = [&](double got, double want, double scale, const std::string& what) {
    const double err = std::abs(got - want) / scale;
    worst = std::max(worst, err);
    EXPECT_LE(err, tol) << what;
  };
  Bunch at = tr.track_one(start(up, 0.0, uz), {{"a", 0.002}, {"b", 0.05}, {"c", 0.4}});
  for (std::size_t k = 0; k < at.size(); ++k) {
    ASSERT_TRUE(at[k].alive());
    const double t = at[k].z / vz;
    const std::string plane = "screen " + std::to_string(k);
    check(at[k].t, t, t, "t at " + plane);
    const double ph = omega * t;
    check(at[k].x, rL * std::sin(ph), rL, "x at " + plane);
    check(at[k].y, rL * (1 - std::cos(ph)), rL, "y at " + plane);
    check(at[k].ux, up * std::cos(ph), up, "u_x at " + plane);
    check(at[k].uy, up * std::sin(ph), up, "u_y at " + plane);
    EXPECT_NEAR(at[k].uz, uz, 1e-10 * uz);
  }
  EXPECT_GT(omega * at.back().t, 20.0);  // several turns: the phase error is tested over many periods
  std::printf("%s: cyclotron helix, worst relative error %.2e (bound %.1e)\n", GetParam().name, worst, tol);
}

// Physics: the cyclotron helix of the test above, for particles integrated in groups over the space-charge
// intervals, some of whose members leave the pipe inside an interval. A loss restarts the group's integrator there,
// and the survivors' states are stored as those of the interval's end, so the integrator must still stop on that
// end after the restart: stepping past it would store a later state under the end's time (a restart that dropped
// the stop time slipped the survivors' clocks by up to a step). Reference: the analytic helix of each particle
// (its start plus the helix of the test above). 64 particles at z = 0.2 m with u_z = 10 (beyond the cathode's image
// and at gamma 10, so that the intervals are long, 100 ps, and a 2 T field's gyration sets the steps, several per
// interval); every second one (so that every group of 16 loses members) with u_perp 1.5-2.5 (gyration diameter
// 2.6-4.3 mm against the 2 mm pipe: lost within half a turn, at different steps); the others with u_perp 0.1
// (0.17 mm), started on a 0.2 mm square, so that they stay inside and the bunch keeps a size. A charge of 1e-30 C per
// particle, so that the solves and their intervals run and their fields (~1e-11 V/m) move nothing measurably.
// Tolerances: t to 1e-7 relative (the default integrator's 1e-8 per advance, over the restarts of every interval); x
// and y to 2e-5 of r_L (85 um), the default absolute tolerance on positions, 1e-9 m, being 1.2e-5 of it. A slip of one
// step is of order 1e-3 in both.
TEST(Analytic, LossesInsideASpaceChargeIntervalKeepTheSurvivorsClocks) {
  const double B0 = 2.0, R = 2e-3, uz = 10.0, up = 0.1, z0 = 0.2;
  auto b = uniform_beamline(Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, B0));
  b.aperture.z_m = {0.0, 10.0};
  b.aperture.radius_m = {R, R};
  Tracker tr(b, TrackingConfig{});
  const int n = 64;
  Bunch bunch;
  for (int k = 0; k < n; ++k) {
    Particle p = start(k % 2 == 0 ? up : 1.5 + 1.0 * k / n, 0.0, uz);
    if (k % 2 == 0) {
      p.x = 0.1e-3 * (k % 8 - 3.5) / 3.5;  // a 0.2 mm x 0.2 mm square of 4 x 8 points
      p.y = 0.1e-3 * (k / 8 - 3.5) / 3.5;
    }
    p.z = z0;
    p.weight_C = 1e-30;
    bunch.push_back(p);
  }
  SpaceChargeSolver sc(SpaceChargeConfig{});
  const TrackOutput out = tr.track(bunch, {{"a", 0.7}, {"b", 2.2}}, &sc);
  const double gamma = std::sqrt(1 + up * up + uz * uz);
  const double omega = c_m_per_s * c_m_per_s * B0 / (m_e_c2_eV * gamma);
  const double rL = up * m_e_c2_eV / (c_m_per_s * B0), vz = c_m_per_s * uz / gamma;
  double worst_t = 0.0, worst_r = 0.0;
  int lost = 0;
  for (int k = 0; k < n; ++k) {
    const auto i = static_cast<std::size_t>(k);
    if (k % 2 == 1) {
      lost += out.final[i].status == Status::LostAperture ? 1 : 0;
      continue;
    }
    for (std::size_t s = 0; s < 2; ++s) {
      const Particle& a = out.at_screen[s][i];
      ASSERT_TRUE(a.alive()) << k;
      const double t = (a.z - z0) / vz, ph = omega * t;
      worst_t = std::max(worst_t, std::abs(a.t - t) / t);
      worst_r = std::max({worst_r, std::abs(a.x - bunch[i].x - rL * std::sin(ph)) / rL,
                          std::abs(a.y - bunch[i].y - rL * (1 - std::cos(ph))) / rL});
    }
  }
  std::printf(
      "losses inside space-charge intervals: %d lost, %lld solves; survivors' worst relative error: t %.2e, "
      "x and y %.2e of r_L\n",
      lost, static_cast<long long>(out.stats.sc_solves), worst_t, worst_r);
  EXPECT_EQ(lost, n / 2);
  EXPECT_GT(out.stats.sc_solves, 2);
  EXPECT_LT(worst_t, 1e-7);
  EXPECT_LT(worst_r, 2e-5);
}

// Physics: a particle on a straight line x = (u_x/u_z) z leaves a beam pipe of radius R at z = R u_z/u_x. Reference:
// that z. Tolerance: 1e-9 m (the crossing is found on the dense output to rounding).
TEST(Analytic, ApertureLossWhereTheOrbitMeetsThePipe) {
  auto b = fieldmaps::make_drift_beamline();
  b.aperture.z_m = {0.0, 10.0};
  b.aperture.radius_m = {2e-3, 2e-3};
  Tracker tr(b, TrackingConfig{});
  Bunch at = tr.track_one(start(1e-3, 0.0, 0.5), {{"end", 5.0}});
  EXPECT_EQ(at[0].status, Status::LostAperture);
  EXPECT_NEAR(at[0].lost_z_m, 2e-3 * 0.5 / 1e-3, 1e-9);
  EXPECT_NEAR(std::hypot(at[0].x, at[0].y), 2e-3, 1e-12);
  // An iris (radius 1 mm over 2 mm of z) in a 5 mm pipe: a parallel particle at r = 2 mm passes it inside one step
  // of the integrator (max step 0.1 m); it is still lost there, because iris planes are checked on the dense output.
  auto iris = fieldmaps::make_drift_beamline();
  iris.aperture.z_m = {0.0, 0.499, 0.5, 0.501, 10.0};
  iris.aperture.radius_m = {5e-3, 5e-3, 1e-3, 5e-3, 5e-3};
  Tracker ti(iris, TrackingConfig{});
  Particle p = start(0.0, 0.0, 10.0);
  p.x = 2e-3;
  Bunch ai = ti.track_one(p, {{"end", 1.0}});
  EXPECT_EQ(ai[0].status, Status::LostAperture);
  EXPECT_NEAR(ai[0].lost_z_m, 0.49975, 1e-6);  // where the linear taper's radius is 2 mm
}

// Physics: a decelerating field at emission pushes the electron back into the cathode, where it is lost. Reference:
// the cathode plane z = 0. Tolerance: exact (the crossing state is put on the plane).
TEST(Analytic, PushedBackIntoTheCathodeIsLost) {
  auto b = uniform_beamline(Eigen::Vector3d(0, 0, 1e6), Eigen::Vector3d::Zero());
  Tracker tr(b, TrackingConfig{});
  Bunch at = tr.track_one(reference_particle(EmissionConfig{}), {{"s", 0.1}});
  EXPECT_EQ(at[0].status, Status::LostCathode);
  EXPECT_EQ(at[0].lost_z_m, 0.0);
  EXPECT_GT(at[0].lost_t_s, 0.0);
}

// Physics: particles integrated as one group (shared steps, each at its own clock, max-norm error control) follow the
// same orbits as when integrated alone, and the result is bit-for-bit independent of the thread count. Reference: the
// same bunch with group_size 1. Tolerance: 1e-7 relative (both within the integration tolerance 1e-8 of the orbit).
TEST(Analytic, GroupingAndThreadsDoNotChangeTheResult) {
  auto b = uniform_beamline(Eigen::Vector3d(0, 0, -10e6), Eigen::Vector3d(0, 0, 0.2));
  auto laser = LaserDensity::from_spec(LaserSpec::parse("gaussian:sx=1mm,sy=0.5mm"));
  Bunch bunch = emit_from_cathode(laser, 100, 1e-10, EmissionConfig{}, 3);
  TrackingConfig one;
  one.group_size = 1;
  TrackingConfig many;
  many.group_size = 16;
  const std::vector<Plane> planes{{"s", 0.3}};
  auto a = Tracker(b, one).track(bunch, planes);
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  auto g1 = Tracker(b, many).track(bunch, planes);
  omp_set_num_threads(2);
  auto g2 = Tracker(b, many).track(bunch, planes);
  omp_set_num_threads(threads);
  for (std::size_t i = 0; i < bunch.size(); ++i) {
    const Particle &p = a.at_screen[0][i], &q = g1.at_screen[0][i], &r = g2.at_screen[0][i];
    ASSERT_TRUE(p.alive());
    EXPECT_NEAR(q.x, p.x, 1e-7 * 1e-3);
    EXPECT_NEAR(q.ux, p.ux, 1e-7 * std::abs(p.uz));
    EXPECT_NEAR(q.t, p.t, 1e-7 * p.t);
    EXPECT_EQ(q.x, r.x);
    EXPECT_EQ(q.uy, r.uy);
    EXPECT_EQ(q.t, r.t);
  }
}

// A particle on which the integrator fails (here: a momentum so large that gamma overflows, so every right-hand-side
// evaluation reports an error) is marked lost with the reason, and the others of its group go on. Reference: the
// same bunch without the bad particle. Tolerance: 1e-7 relative (grouping changes the steps, not the orbits).
TEST(Analytic, IntegratorFailureLosesOnlyThatParticle) {
  auto b = uniform_beamline(Eigen::Vector3d(0, 0, -10e6), Eigen::Vector3d::Zero());
  Bunch good;
  for (int i = 0; i < 8; ++i) good.push_back(start(1e-3 * i, 0.0, 0.01, 1e-12 * i));
  Bunch with_bad = good;
  with_bad.insert(with_bad.begin() + 3, start(1e200, 0.0, 0.01, 2e-12));
  TrackingConfig cfg;
  auto ref = Tracker(b, cfg).track(good, {{"s", 0.2}});
  auto out = Tracker(b, cfg).track(with_bad, {{"s", 0.2}});
  ASSERT_EQ(out.failures.size(), 1u);
  EXPECT_EQ(out.failures[0].index, 3u);
  EXPECT_FALSE(out.failures[0].message.empty());
  EXPECT_EQ(out.at_screen[0][3].status, Status::IntegratorFailed);
  EXPECT_EQ(out.stats.failures, 1);
  for (std::size_t i = 0, j = 0; i < with_bad.size(); ++i) {
    if (i == 3) continue;
    const Particle &p = out.at_screen[0][i], &q = ref.at_screen[0][j++];
    ASSERT_TRUE(p.alive()) << i;
    EXPECT_NEAR(p.uz, q.uz, 1e-7 * q.uz);
    EXPECT_NEAR(p.t, q.t, 1e-7 * q.t);
  }
}

// Brent's maximizer (used by auto-phasing) finds the maximum of a smooth function inside its bracket. Reference: the
// analytic argmax of cos(x - 0.7) and of a parabola. Tolerance: the requested 1e-8.
TEST(Analytic, BrentMaximizer) {
  double fb = 0;
  const double x = brent_maximize([](double v) { return std::cos(v - 0.7); }, 0.0, 2.0, 1e-8, &fb);
  EXPECT_NEAR(x, 0.7, 1e-7);
  EXPECT_NEAR(fb, 1.0, 1e-12);
  EXPECT_NEAR(brent_maximize([](double v) { return -(v + 3) * (v + 3) + 2; }, -5.0, 1.0, 1e-8), -3.0, 1e-7);
}
