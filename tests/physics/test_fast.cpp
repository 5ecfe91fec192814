// SPDX-License-Identifier: GPL-3.0-or-later
// The tracker on the FAST injector: reference energies at the screens (embedded models and the public reference
// maps), Busch's theorem along the whole beamline, solenoid focusing, convergence in the tolerances, and that no
// particle gets out of the gun at phases where the reference particle cannot.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "photoinj/common/units.hpp"
#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/physics/autophase.hpp"
#include "photoinj/physics/emission.hpp"
#include "photoinj/physics/simulation_detail.hpp"
#include "photoinj/physics/tracker.hpp"
#include "test_support.hpp"

using namespace photoinj;
using namespace photoinj::physics;
using constants::c_m_per_s;
using constants::m_e_c2_eV;

namespace {

std::map<std::string, double> nominal_reference_energies(const fieldmaps::Beamline& b) {
  TrackSettings s;
  s.space_charge = false;
  s.particles = 50;
  s.phase_deg = 0.0;
  TrackResult r = simulate(b, s);
  return r.reference_energy_MeV;
}

void expect_fast_energies(const std::map<std::string, double>& e, const std::string& what) {
  // The public FAST reference: about 4.27, 22.5 and 46.0 MeV on crest; asked: 0.5%.
  const std::pair<const char*, double> expected[] = {{"gun_exit", 4.27}, {"cc1_exit", 22.5}, {"cc2_exit", 46.0}};
  for (const auto& [name, value] : expected) {
    ASSERT_TRUE(e.count(name)) << what << ": " << name;
    EXPECT_NEAR(e.at(name), value, 0.005 * value) << what << ": " << name;
    std::printf("%s: reference particle at %s: %.4f MeV (expected %.2f MeV +- 0.5%%)\n", what.c_str(), name, e.at(name),
                value);
  }
}

}  // namespace

// Physics: on-axis reference particle, gun and capture cavities auto-phased to crest, no space charge. Reference:
// the README of the public FAST reference maps (fast-reference/ under PHOTOINJ_SHARED_DIR): one-particle tracking
// of the public maps gives 4.27, 22.5, 46.0 MeV kinetic.
// Tolerance: 0.5% (the bound asked; the embedded models agree with the maps to ~0.1% in voltage).
TEST(Fast, NominalEnergiesWithTheEmbeddedModels) {
  expect_fast_energies(nominal_reference_energies(fieldmaps::make_fast_beamline()), "embedded models");
}

TEST(Fast, NominalEnergiesWithTheReferenceMaps) {
  const auto gun = photoinj::testing::fast_reference("rfgun_SF2013.dat");
  const auto tesla = photoinj::testing::fast_reference("tesla_SF2013.dat");
  const auto sol = photoinj::testing::fast_reference("fastbothsol_main100A.dat");
  if (gun.empty() || tesla.empty() || sol.empty())
    PHOTOINJ_SKIP_WITHOUT_REFERENCE(
        "fast-reference/ (rfgun_SF2013.dat, tesla_SF2013.dat, fastbothsol_main100A.dat) not found under "
        "PHOTOINJ_SHARED_DIR: skipping the reference-map energies");
  auto dir = photoinj::testing::temp_dir("fast_maps");
  const auto toml = dir / "fast_maps.toml";
  std::ofstream(toml) << "name = \"fast_maps\"\nz_end_m = 8.0\n"
                      << "[[element]]\nname = \"gun\"\ntype = \"rf_cavity\"\nfile = \"" << gun.string()
                      << "\"\nformat = \"astra\"\norigin_m = 0.0\nfrequency_Hz = 1.3e9\npeak_V_per_m = 40.0e6\n"
                      << "[[element]]\nname = \"solenoid\"\ntype = \"solenoid\"\nfile = \"" << sol.string()
                      << "\"\nformat = \"astra\"\norigin_m = 0.0\npeak_T = 0.18\n"
                      << "[[element]]\nname = \"cc1\"\ntype = \"rf_cavity\"\nfile = \"" << tesla.string()
                      << "\"\nformat = \"astra\"\norigin_m = 2.7976\nfrequency_Hz = 1.3e9\npeak_V_per_m = 34.29e6\n"
                      << "[[element]]\nname = \"cc2\"\ntype = \"rf_cavity\"\nfile = \"" << tesla.string()
                      << "\"\nformat = \"astra\"\norigin_m = 5.5008\nfrequency_Hz = 1.3e9\npeak_V_per_m = 44.0e6\n"
                      << "[[screen]]\nname = \"gun_exit\"\nz_m = 0.50\n[[screen]]\nname = \"cc1_exit\"\nz_m = 4.15\n"
                      << "[[screen]]\nname = \"cc2_exit\"\nz_m = 6.20\n";
  expect_fast_energies(nominal_reference_energies(fieldmaps::load_beamline(toml.string())), "reference maps");
  std::filesystem::remove_all(dir);
}

// Physics: Busch's theorem. In axisymmetric fields the canonical angular momentum
//   L = x p_y - y p_x + q r A_theta,   r A_theta = r^2 Bz0(z)/2 - r^4 Bz0''(z)/16   (to the order of the field
// expansion, consistent with Br = -r Bz0'/2 + r^3 Bz0'''/16 and Bz = Bz0 - r^2 Bz0''/4), q = -e,
// is conserved (H. Busch, Ann. Phys. 81 (1926) 974; Reiser, Theory and Design of Charged Particle Beams, 3.3.3). The
// bucked solenoid makes Bz0 = 0 on the cathode, so L is the small thermal value at emission, although the kinetic part
// x p_y - y p_x swings to large values inside the solenoid. Reference: L at emission. Tolerance: 1e-6 of the largest
// kinetic angular momentum seen (the integration's rtol is 1e-8 and the field expansion is exactly consistent).
// The built-in bucked solenoid sets its field to zero beyond z_end_m = 1.5 m, where Bz0 is still 7.8e-5 T (4e-4 of
// the peak): crossing that step changes L by (e/mc) r^2 Bz0/2 (~8e-7 m at r = 6 mm), a real violation of Busch's
// theorem by the truncated field, not by the tracker. The test extends the coil field to the end of the beamline.
TEST(Fast, BuschTheoremAlongTheWholeBeamline) {
  fieldmaps::Beamline b = fieldmaps::make_fast_beamline();
  for (auto* s : b.all<fieldmaps::BuckedSolenoid>()) {
    s->z_end_m = b.z_end_m;
    s->update_currents();  // rebuilds its on-axis representation over the new range
  }
  TrackingConfig cfg = TrackingConfig::from_beamline(b);
  autophase(b, 0.0, cfg);
  const fieldmaps::BuckedSolenoid* sol = b.all<fieldmaps::BuckedSolenoid>().at(0);
  auto laser = LaserDensity::from_spec(LaserSpec::parse("gaussian:sx=0.8mm,sy=0.5mm"));
  Bunch bunch = emit_from_cathode(laser, 64, 1e-12, cfg.emission, 11);
  const std::vector<Plane> planes{{"a", 0.05}, {"b", 0.12}, {"c", 0.176},       {"d", 0.3},       {"gun_exit", 0.5},
                                  {"e", 1.0},  {"f", 1.6},  {"cc1_exit", 4.15}, {"cc2_exit", 6.2}};
  auto out = Tracker(b, cfg).track(bunch, planes);
  const double e_over_mc = c_m_per_s / m_e_c2_eV;  // e/(m c), 1/(T m)
  auto canonical = [&](const Particle& p) {        // L / (m c), m
    double Bz0 = 0, Bz2 = 0;
    if (p.z >= sol->z_min() && p.z <= sol->z_max()) {  // the same on-axis representation the field uses
      const auto d = sol->shape.empty() ? sol->on_axis(p.z) : sol->shape.eval(p.z);
      const double scale = sol->shape.empty() ? 1.0 : sol->scale * sol->peak_T;
      Bz0 = scale * d.f;
      Bz2 = scale * d.d2;
    }
    const double r2 = p.x * p.x + p.y * p.y;
    return (p.x * p.uy - p.y * p.ux) - e_over_mc * (r2 * Bz0 / 2 - r2 * r2 * Bz2 / 16);
  };
  double kinetic_max = 0, worst = 0;
  std::size_t checked = 0;
  for (std::size_t k = 0; k < planes.size(); ++k)
    for (std::size_t i = 0; i < bunch.size(); ++i) {
      const Particle& p = out.at_screen[k][i];
      if (!p.alive()) continue;
      kinetic_max = std::max(kinetic_max, std::abs(p.x * p.uy - p.y * p.ux));
      worst = std::max(worst, std::abs(canonical(p) - canonical(bunch[i])));
      ++checked;
    }
  ASSERT_GT(checked, planes.size() * bunch.size() * 9 / 10);
  std::printf("Busch: largest kinetic angular momentum %.3e m, largest change of the canonical one %.3e m\n",
              kinetic_max, worst);
  EXPECT_GT(kinetic_max, 100 * std::abs(canonical(bunch[0])));  // the test is not trivial
  EXPECT_LT(worst, 1e-6 * kinetic_max);
}

// Physics: a thin solenoid lens focuses a parallel beam at f = 4 (B rho)^2 / integral(Bz^2 dz) (Reiser 3.3.3).
// Setup: the FAST bucked solenoid alone, a ring of parallel electrons at r0 = 0.1 mm starting on the cathode plane
// (Bz = 0 there, so no canonical angular momentum), energies 20 and 50 MeV; f measured from the exit slope,
// f = -r0 / r'. Reference 1: the thin-lens formula; its error for a lens of effective length
// L = (int Bz)^2 / int Bz^2 is ~ L/(6 f) (hard-edge thick lens: f = 1/(k sin kL) vs 1/(k^2 L)); tolerance 3 L/(6 f).
// Reference 2: the paraxial Larmor-frame equation r'' = -(Bz/(2 B rho))^2 r integrated independently (RK4 in z,
// 20000 steps); tolerance 2e-4 (paraxial terms r0^2 Bz''/Bz ~ 1e-6, energy constant, integration 1e-8).
TEST(Fast, SolenoidFocalLength) {
  fieldmaps::Beamline full = fieldmaps::make_fast_beamline();
  fieldmaps::Beamline b = fieldmaps::make_drift_beamline();
  const fieldmaps::BuckedSolenoid sol = *full.all<fieldmaps::BuckedSolenoid>().at(0);
  b.elements.push_back(sol);
  const double z0 = 0.0, z1 = sol.z_max();
  // Field integrals (Simpson) and the Larmor-frame reference.
  const int n = 20000;
  const double h = (z1 - z0) / n;
  double i1 = 0, i2 = 0;
  for (int j = 0; j <= n; ++j) {
    const double w = (j == 0 || j == n) ? 1 : (j % 2 ? 4 : 2);
    const double B = sol.on_axis(z0 + j * h).f;
    i1 += w * B;
    i2 += w * B * B;
  }
  i1 *= h / 3;
  i2 *= h / 3;
  const double L_eff = i1 * i1 / i2;
  for (double ek_MeV : {20.0, 50.0}) {
    const double gamma = 1 + ek_MeV * 1e6 / m_e_c2_eV, u = std::sqrt(gamma * gamma - 1);
    const double Brho = u * m_e_c2_eV / c_m_per_s;  // p/e, T m
    const double f_thin = 4 * Brho * Brho / i2;
    auto kk = [&](double z) {
      const double B = sol.on_axis(z).f;
      return (B / (2 * Brho)) * (B / (2 * Brho));
    };
    double r = 1e-4, rp = 0;
    for (int j = 0; j < n; ++j) {
      const double z = z0 + j * h;
      const double a1 = rp, b1 = -kk(z) * r;
      const double a2 = rp + h / 2 * b1, b2 = -kk(z + h / 2) * (r + h / 2 * a1);
      const double a3 = rp + h / 2 * b2, b3 = -kk(z + h / 2) * (r + h / 2 * a2);
      const double a4 = rp + h * b3, b4 = -kk(z + h) * (r + h * a3);
      r += h / 6 * (a1 + 2 * a2 + 2 * a3 + a4);
      rp += h / 6 * (b1 + 2 * b2 + 2 * b3 + b4);
    }
    const double f_larmor = -1e-4 / rp;
    Bunch ring;
    for (int a = 0; a < 8; ++a) {
      Particle p;
      p.x = 1e-4 * std::cos(a * constants::pi / 4);
      p.y = 1e-4 * std::sin(a * constants::pi / 4);
      p.uz = u;
      p.weight_C = 1e-15;
      ring.push_back(p);
    }
    auto out = Tracker(b, TrackingConfig{}).track(ring, {{"p1", z1 + 0.1}, {"p2", z1 + 1.1}});
    for (std::size_t i = 0; i < ring.size(); ++i) {
      const Particle &p1 = out.at_screen[0][i], &p2 = out.at_screen[1][i];
      ASSERT_TRUE(p1.alive() && p2.alive());
      const double slope = (std::hypot(p2.x, p2.y) - std::hypot(p1.x, p1.y)) / 1.0;
      const double f = -1e-4 / slope;
      const double thin_err = L_eff / (6 * f_thin);
      EXPECT_NEAR(f / f_thin, 1.0, 3 * thin_err) << ek_MeV << " MeV";
      EXPECT_NEAR(f / f_larmor, 1.0, 2e-4) << ek_MeV << " MeV";
      if (i == 0)
        std::printf(
            "solenoid lens at %.0f MeV: f tracked %.5f m, thin lens %.5f m (stated error %.2f%%), "
            "Larmor-frame %.5f m\n",
            ek_MeV, f, f_thin, 100 * thin_err, f_larmor);
    }
  }
}

// Physics/numerics: the results are converged in the integration tolerances. Reference: the same run with rtol and
// both atol halved. Measured, 800 particles, largest relative change over every beam parameter at every screen:
// 6.60e-5, 6.80e-5, 6.33e-5 with seeds 1, 2, 3 (always beta at gun_exit, near its waist; the other parameters
// ~1e-5, docs/perf/tracker.md); 4.1e-5 (seed 1) since auto-phasing polishes the crest with a parabola (without it the
// crest moves by up to 3e-3 deg with the tolerances, and beta at gun_exit by 3.6e-4: autophase.cpp). Tolerance
// 2e-4: 3x the largest, well inside the 0.1% asked. The centroid keys, whose
// value is near zero here, are compared on the beam's size and divergence.
TEST(Fast, ConvergedInTheTolerances) {
  fieldmaps::Beamline b = fieldmaps::make_fast_beamline();
  TrackSettings s;
  s.space_charge = false;
  s.particles = 800;
  TrackResult base = simulate(b, s);
  fieldmaps::Beamline half = b;
  TrackingConfig c = TrackingConfig::from_beamline(b);
  toml::table t;
  t.insert("rtol", c.rtol / 2);
  t.insert("atol_position_m", c.atol_position_m / 2);
  t.insert("atol_momentum", c.atol_momentum / 2);
  half.physics_tables.insert_or_assign("tracking", t);
  TrackResult fine = simulate(half, s);
  ASSERT_EQ(base.screens.size(), 3u);
  double worst = 0;
  std::string worst_what;
  for (std::size_t k = 0; k < base.screens.size(); ++k)
    for (const auto& key : beam_parameter_keys()) {
      const double a = parameter(base.screens[k], key), f = parameter(fine.screens[k], key);
      // The centroid of this centred beam is ~1e-7 of nothing: its scale is the beam's own size, sigma_x for the
      // position and sigma_x' = sigma_x sqrt(1 + alpha^2) / beta for the angle (Twiss), not its value.
      const BeamParameters& p = fine.screens[k];
      const bool is_x = key.find("_x") != std::string::npos;
      const double size = is_x ? p.sigma_x_m : p.sigma_y_m, alpha = is_x ? p.alpha_x : p.alpha_y,
                   beta = is_x ? p.beta_x_m : p.beta_y_m;
      const double scale = key.rfind("mean_", 0) != 0               ? std::abs(f)
                           : key.find("p_rad") != std::string::npos ? size * std::sqrt(1 + alpha * alpha) / beta
                                                                    : size;
      EXPECT_NEAR(a, f, 2e-4 * scale) << base.screens[k].name << " " << key;
      if (std::abs(a - f) > worst * scale) {
        worst = std::abs(a - f) / scale;
        worst_what = base.screens[k].name + " " + key;
      }
    }
  std::printf("convergence: largest relative change on halving the tolerances %.2e (%s)\n", worst, worst_what.c_str());
}

// Physics: a particle gets out of the gun only in the RF phase window where the field pulls it off the cathode and
// accelerates it. The bunch's particles leave the cathode within +-3 sigma_t = +-9 ps of the reference, i.e. within
// +-4.2 deg of RF; their transverse offsets change the on-axis picture little. Reference: the reference particle,
// tracked at every phase on a 1-deg grid. Check: at each test phase where the reference cannot reach gun_exit at any
// phase within +-(4.2 + 1) deg, no particle reaches it either; where the reference reaches it with that margin, most
// do.
TEST(Fast, NoTransmissionWhereTheReferenceCannotReach) {
  fieldmaps::Beamline b0 = fieldmaps::make_fast_beamline();
  TrackingConfig cfg = TrackingConfig::from_beamline(b0);
  // Reachability of gun_exit for the reference particle against the gun phase from crest.
  fieldmaps::Beamline b = b0;
  auto ap = autophase(b, 0.0, cfg, 0.6);
  fieldmaps::RFCavity* gun = b.all<fieldmaps::RFCavity>().at(0);
  std::map<int, bool> reach;
  for (int d = -180; d <= 180; ++d) {
    gun->phase_rad = ap.gun_crest_rad + d * constants::pi / 180;
    reach[d] = Tracker(b, cfg).track_one(reference_particle(cfg.emission), {{"gun_exit", 0.5}})[0].alive();
  }
  const double window_deg = 360.0 * 1.3e9 * cfg.emission.cut_sigmas * cfg.emission.sigma_t_s + 1.0;
  auto reach_near = [&](int d, bool want) {
    for (int e = -static_cast<int>(std::ceil(window_deg)); e <= static_cast<int>(std::ceil(window_deg)); ++e) {
      int q = d + e;
      while (q > 180) q -= 360;
      while (q < -180) q += 360;
      if (reach[q] != want) return false;
    }
    return true;
  };
  int tested_dark = 0, tested_bright = 0;
  for (int d = -180; d <= 180; d += 15) {
    const bool dark = reach_near(d, false), bright = reach_near(d, true);
    if (!dark && !bright) continue;
    TrackSettings s;
    s.space_charge = false;
    s.particles = 100;
    s.phase_deg = d;
    s.screens = {"gun_exit"};
    TrackResult r = simulate(b0, s);
    if (dark) {
      ++tested_dark;
      EXPECT_EQ(r.screens[0].n_particles, 0) << "phase " << d << " deg: particles reach gun_exit";
    } else {
      ++tested_bright;
      EXPECT_GT(r.screens[0].n_particles, 90) << "phase " << d << " deg";
    }
  }
  std::printf(
      "transmission: %d phases where the reference cannot reach gun_exit (none transmitted), %d where it "
      "can\n",
      tested_dark, tested_bright);
  EXPECT_GT(tested_dark, 5);
  EXPECT_GT(tested_bright, 3);
}

// Auto-phasing conventions: the gun gets crest + --phase, a capture cavity crest + its crest_offset, a cavity with
// autophase = false keeps its phase, and --phase moves the gun's crest by exactly the phase asked. Reference: the
// crests found with no offsets. Tolerance: 1e-9 rad (the same crest search, the offsets added exactly).
TEST(Fast, AutophaseOffsetsAndFixedPhases) {
  fieldmaps::Beamline base = fieldmaps::make_fast_beamline();
  TrackingConfig cfg = TrackingConfig::from_beamline(base);
  fieldmaps::Beamline a = base;
  AutophaseResult ra = autophase(a, 0.0, cfg);
  ASSERT_TRUE(ra.has_gun);
  ASSERT_EQ(ra.cavities.size(), 3u);
  EXPECT_EQ(ra.cavities[0].eval_plane, "gun_exit");
  EXPECT_EQ(ra.cavities[1].eval_plane, "cc1_exit");
  EXPECT_EQ(ra.cavities[2].eval_plane, "cc2_exit");
  fieldmaps::Beamline b = base;
  auto cav = b.all<fieldmaps::RFCavity>();
  cav[1]->crest_offset_rad = 0.2;
  cav[2]->autophase = false;
  cav[2]->phase_rad = 1.234;
  AutophaseResult rb = autophase(b, 30.0, cfg);
  auto wrap = [](double x) { return std::remainder(x, 2 * constants::pi); };
  EXPECT_NEAR(rb.gun_crest_rad, ra.gun_crest_rad, 1e-9);
  EXPECT_NEAR(wrap(cav[0]->phase_rad - (ra.gun_crest_rad + 30.0 * constants::pi / 180)), 0.0, 1e-9);
  EXPECT_FALSE(rb.cavities[2].autophased);
  EXPECT_DOUBLE_EQ(cav[2]->phase_rad, 1.234);
  // CC1 is phased for the reference as it arrives with the gun 30 deg off crest: its crest moves, the offset does not.
  EXPECT_NEAR(wrap(cav[1]->phase_rad - (rb.cavities[1].crest_rad + 0.2)), 0.0, 1e-9);
}
