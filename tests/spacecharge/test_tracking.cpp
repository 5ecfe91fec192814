// SPDX-License-Identifier: GPL-3.0-or-later
// Space charge coupled to the tracker (photoinj::physics::simulate): free expansion of a cold uniform bunch in the
// drift against the envelope equation, the FAST nominal case (pinned; emittance compensation by the solenoid,
// charge dependence) and the convergence of the split-kick schedule and of the quiet start. Long: label `slow`.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/fieldmaps/builtin_beamlines.hpp"
#include "photoinj/physics/openpmd.hpp"
#include "photoinj/physics/simulation.hpp"
#include "sc_support.hpp"

namespace {

using namespace photoinj;
using namespace photoinj::sctest;
using physics::BeamParameters;
using physics::TrackSettings;

std::filesystem::path temp_file(const std::string& name) {
  auto d = std::filesystem::temp_directory_path() / ("photoinj_sc_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d / name;
}

const BeamParameters& screen(const physics::TrackResult& r, const std::string& name) {
  for (const auto& s : r.screens)
    if (s.name == name) return s;
  throw std::runtime_error("no screen " + name);
}

// ---------------------------------------------------------------------------------------------------------------
// Physics: a cold, uniformly charged ellipsoidal bunch (semi-axes a, b in x, y and c in z, lab frame) drifting at
// gamma feels linear self-forces, stays a uniform ellipsoid and its semi-axes obey (Sacherer's rms envelope
// equations for a uniform ellipsoid, zero emittance):
//   a'' = K N_x / (b c),  b'' = K N_y / (a c),  c'' = K N_z / (a b),  K = 3 q Q / (4 pi eps0 m c^2 beta^2 gamma^3),
// with the depolarization factors N_i of the rest-frame ellipsoid (a, b, gamma c) (E_x = gamma E'_x is reduced by
// the magnetic force to E'_x / gamma; longitudinally E_z = E'_z with the gamma^3 longitudinal mass). rms size
// sigma = a / sqrt 5. Reference: those equations integrated by RK4 with N_i by quadrature (independent of the
// solver and of the tracker). The bunch is started with `--beam` (an openPMD file, TrackSettings::beam_file) in the
// `drift` beamline with the image charge off (free space). Tolerance 2% on sigma_x, sigma_y at screens until the
// size has doubled: shot noise of 20000 macroparticles in the rms (~0.5%), the grid's smoothing of the bunch edge
// and the split-kick schedule.
TEST(SpaceChargeTracking, FreeExpansionFollowsTheEnvelopeEquation) {
  const int n = 20000;
  const double Q = 1e-9, a0 = 1.0e-3, b0 = 0.8e-3, c0 = 1.0e-3, z0 = 0.05;
  const double Ek_eV = 5e6, gamma = 1.0 + Ek_eV / constants::m_e_c2_eV, u0 = std::sqrt(gamma * gamma - 1.0);
  const double beta = u0 / gamma;

  // The bunch: uniform in the ellipsoid, seeded; cold (no transverse momentum, one uz).
  const auto sample = sctest::uniform_ellipsoid_bunch(n, Q, a0, b0, c0, z0, u0, 2024);
  const auto& bunch = sample.bunch;
  const double sx0 = sample.sigma_x_m, sy0 = sample.sigma_y_m;
  const auto beam_file = temp_file("ellipsoid.h5");
  physics::write_openpmd(beam_file.string(), bunch, physics::ParticleFileInfo{});

  // Envelope: the rms envelope equations by RK4 (sctest::EllipsoidEnvelope).
  const double K = 3.0 * constants::e_C * Q * kCoulomb /
                   (constants::m_e_c2_eV * constants::e_C * beta * beta * gamma * gamma * gamma);
  const sctest::EllipsoidEnvelope envelope(a0, b0, c0, gamma, K);
  ASSERT_GE(envelope.a_end_m(), 2.0 * a0) << "the envelope does not double within the drift";
  const double s_double = envelope.s_doubling_m();

  // Track through the drift, image charge off (free space), screens up to the doubling.
  std::string text(fieldmaps::builtin_drift_toml());
  text += "\n[space_charge]\nimage_charge = false\n";
  const auto beamline = fieldmaps::parse_beamline_toml(text, "drift+space_charge");
  TrackSettings ts;
  ts.beam_file = beam_file.string();
  ts.space_charge = true;
  const double fractions[] = {0.25, 0.5, 0.75, 1.0};
  for (int k = 0; k < 4; ++k) {
    char spec[64];
    std::snprintf(spec, sizeof spec, "f%d@%.6f", k, z0 + fractions[k] * s_double);
    ts.screens.emplace_back(spec);
  }
  const auto r = physics::simulate(beamline, ts);
  ASSERT_EQ(r.screens.size(), 4u);
  for (int k = 0; k < 4; ++k) {
    const auto& sc = r.screens[static_cast<std::size_t>(k)];
    const double sv = sc.z_m - z0;
    const double ex = envelope.a_at(sv) / a0 * sx0, ey = envelope.b_at(sv) / b0 * sy0;
    std::printf("free expansion z - z0 = %.3f m: sigma_x %.4f mm (envelope %.4f), sigma_y %.4f mm (envelope %.4f)\n",
                sv, sc.sigma_x_m * 1e3, ex * 1e3, sc.sigma_y_m * 1e3, ey * 1e3);
    EXPECT_EQ(sc.n_particles, n);
    EXPECT_NEAR(sc.sigma_x_m / ex, 1.0, 0.02) << sc.name;
    EXPECT_NEAR(sc.sigma_y_m / ey, 1.0, 0.02) << sc.name;
  }
  // Without space charge the cold bunch does not grow at all (the expansion is the self-field's).
  ts.space_charge = false;
  const auto r0 = physics::simulate(beamline, ts);
  EXPECT_NEAR(r0.screens.back().sigma_x_m / sx0, 1.0, 1e-6);
  std::filesystem::remove(beam_file);
}

/// The built-in FAST beamline with these [tracking] keys (TOML lines).
fieldmaps::Beamline fast_with_tracking(const char* tracking) {
  std::string text(fieldmaps::builtin_fast_toml());
  text += std::string("\n[tracking]\n") + tracking;
  return fieldmaps::parse_beamline_toml(text, "fast+tracking");
}

/// The built-in FAST beamline with a [space_charge] table (TOML lines).
fieldmaps::Beamline fast_with_space_charge(const char* space_charge) {
  std::string text(fieldmaps::builtin_fast_toml());
  text += std::string("\n[space_charge]\n") + space_charge;
  return fieldmaps::parse_beamline_toml(text, "fast+space_charge");
}

// ---------------------------------------------------------------------------------------------------------------
// FAST cases (built-in beamline, on crest, 3 ps, 0.55 eV, image charge on, quiet start, seed 1). The charge test
// runs on the 0.6 mm hard edge, where space charge dominates at every charge tested, so the emittance orders with
// charge at the fixed nominal solenoid; on FAST's 1.2 mm spot the nominal solenoid compensates the 1 nC bunch and
// that ordering does not hold (the compensated minimum would have to be searched). The solenoid test and the pin
// use the 1.2 mm spot.
TrackSettings fast_settings(double solenoid, double charge_C, std::size_t particles) {
  TrackSettings ts;
  ts.laser = "tophat:r=0.6mm";
  ts.solenoid = solenoid;
  ts.charge_C = charge_C;
  ts.particles = particles;
  ts.seed = 1;
  ts.space_charge = true;
  ts.screens = {"gun_exit", "cc2_exit"};
  return ts;
}

// Physics: emittance compensation. Space charge's linear part, correlated with the slice position, is undone by
// the solenoid's focusing near a matched strength, so the emittance after CC2 against the solenoid strength has a
// sharp minimum (the paper's Figure 2), at the nominal 1.0 for FAST's 1.2 mm spot at 1 nC. Reference: the scan of
// `photoinj track --solenoid S --particles 2000 --seed 1 --screens gun_exit,cc2_exit` (quiet start), measured
// 4.80, 2.47, 10.9 um at 0.9, 1.0, 1.1 (4.85, 2.44, 11.1 before the macroparticles kept their own image near the
// cathode; and 10.0 at 0.8, 15.3 at 1.2, with losses on the apertures beyond). The minimum must be at 1.0 with both
// neighbours at least 1.6x above it (measured 1.94x and 4.39x; the seed spread of
// one value at 2000 quiet particles is about 1%, and the ratio is asked to 3x less than measured, so a regression
// that moves the matched strength by 0.05 fails). Energies: 45.88 MeV after CC2 and 4.256 MeV at the gun,
// independent of the solenoid to 0.02%; asked to 0.1%.
TEST(SpaceChargeTracking, FastEmittanceHasAMinimumAgainstSolenoid) {
  const auto beamline = fieldmaps::make_fast_beamline();
  const double strengths[] = {0.9, 1.0, 1.1};
  std::vector<double> emit;
  for (double sol : strengths) {
    auto ts = fast_settings(sol, 1e-9, 2000);
    ts.laser = "tophat:r=1.2mm";
    const auto r = physics::simulate(beamline, ts);
    const auto& gun = screen(r, "gun_exit");
    const auto& cc2 = screen(r, "cc2_exit");
    const double e = std::sqrt(cc2.emit_nx_m * cc2.emit_ny_m);
    std::printf(
        "solenoid %.2f: gun_exit emit %.4g/%.4g m rad, %.4f MeV; cc2_exit emit %.4g/%.4g m rad, %.4f MeV, "
        "%g particles\n",
        sol, gun.emit_nx_m, gun.emit_ny_m, gun.energy_MeV, cc2.emit_nx_m, cc2.emit_ny_m, cc2.energy_MeV,
        cc2.n_particles);
    emit.push_back(e);
    EXPECT_NEAR(cc2.energy_MeV / 45.88, 1.0, 1e-3);
    EXPECT_NEAR(gun.energy_MeV / 4.256, 1.0, 1e-3);
    EXPECT_EQ(cc2.n_particles, 2000.0);  // no losses within 0.9 .. 1.1
  }
  std::printf("cc2_exit emittance ratios to the one at 1.0: %.3f (0.9), %.3f (1.1)\n", emit[0] / emit[1],
              emit[2] / emit[1]);
  EXPECT_GT(emit[0], 1.6 * emit[1]);
  EXPECT_GT(emit[2], 1.6 * emit[1]);
}

// Physics: space charge grows the emittance with the bunch charge at a fixed solenoid on the 0.6 mm hard-edge spot,
// where space charge dominates at every charge tested (at 1 nC over half the charge, at 0.5 nC a quarter, returns
// to the cathode: the spot is beyond the emission limit). Reference: `photoinj track --laser tophat:r=0.6mm --charge
// Q --particles 2000 --screens cc2_exit` (quiet start), measured 1.380, 1.482, 1.791 um at 0.1, 0.5, 1 nC, seed 1
// (0.1 and 1 nC: 1.383 and 1.785 um with seed 2, 1.393 and 1.801 um with seed 3; ratios 1.30, 1.29, 1.29x; 62-63%
// of the 1 nC returned). Before the integrator kept an interval's stop time after a loss, the survivors of the
// returned charge's groups slipped in time and the 1 nC figure was 2.06-2.26 um (ratios 1.49-1.63x). Asked: the
// ordering, and the 1 nC figure at least 1.2x the 0.1 nC one (the lowest of the three seeds' ratios, 1.29x, less
// twice the seeds' spread of the 1 nC figure, 0.5%, and the 5% a compiler's other rounding may move a chaotic
// realization at the limit).
TEST(SpaceChargeTracking, FastEmittanceGrowsWithCharge) {
  const auto beamline = fieldmaps::make_fast_beamline();
  std::vector<double> emit;
  for (double q : {0.1e-9, 0.5e-9, 1e-9}) {
    const auto r = physics::simulate(beamline, fast_settings(1.0, q, 2000));
    const auto& cc2 = screen(r, "cc2_exit");
    emit.push_back(std::sqrt(cc2.emit_nx_m * cc2.emit_ny_m));
    std::printf("charge %.2g C: cc2_exit emittance %.4g m rad\n", q, emit.back());
  }
  EXPECT_LT(emit[0], emit[1]);
  EXPECT_LT(emit[1], emit[2]);
  EXPECT_GT(emit[2], 1.2 * emit[0]);
}

// Convergence of the coupling: the field of each solve enters the equations of motion over an interval of
// sc_interval_s * <gamma>^2, capped at sc_interval_max_s (docs/tracker.md, "Space-charge coupling"). Halving both
// (the schedule's only parameters after emission: 1 -> 0.5 ps, 160 -> 80 ps) must change the nominal emittance at
// gun_exit and cc2_exit by less than 1% (the accuracy asked). Reference: the run at the default schedule, same seed
// and particles, so sampling noise cancels and the difference is the scheme's error. Measured (2000 particles):
// see docs/spacecharge.md, "Coupling". The former impulse-kick scheme failed this (-10%).
TEST(SpaceChargeTracking, HalvingTheSolveIntervalChangesEmittanceByLessThanOnePercent) {
  const auto base = fieldmaps::make_fast_beamline();
  std::string text(fieldmaps::builtin_fast_toml());
  text += "\n[tracking]\nsc_interval_s = 0.5e-12\nsc_interval_max_s = 80e-12\n";
  const auto halved = fieldmaps::parse_beamline_toml(text, "fast+halved");
  // FAST's nominal spot (round_1nC.in: radially uniform, rms 0.6 mm, hard edge 1.2 mm). A 0.6 mm hard-edge spot at
  // 1 nC is beyond the space-charge limit of emission (a virtual cathode turns a fifth of the charge back), a regime
  // that needs a finer emission-phase interval; docs/spacecharge.md, "Coupling".
  auto settings = fast_settings(1.0, 1e-9, 2000);
  settings.laser = "tophat:r=1.2mm";
  const auto r1 = physics::simulate(base, settings);
  const auto r2 = physics::simulate(halved, settings);
  for (const char* name : {"gun_exit", "cc2_exit"}) {
    const auto& a = screen(r1, name);
    const auto& b = screen(r2, name);
    std::printf("%s: emit_nx %.5g -> %.5g (%.3f%%), emit_ny %.5g -> %.5g (%.3f%%)\n", name, a.emit_nx_m, b.emit_nx_m,
                100 * (b.emit_nx_m / a.emit_nx_m - 1), a.emit_ny_m, b.emit_ny_m, 100 * (b.emit_ny_m / a.emit_ny_m - 1));
    EXPECT_NEAR(b.emit_nx_m / a.emit_nx_m, 1.0, 0.01) << name;
    EXPECT_NEAR(b.emit_ny_m / a.emit_ny_m, 1.0, 0.01) << name;
  }
}

// Convergence in the number of macroparticles: the quiet start. The initial sample's shot noise, amplified by space
// charge, puts a numerical error on the beam; a low-discrepancy (quiet) sample removes it, so that a small quiet run
// is closer to the converged beam than a pseudo-random run of the same size. Setting: FAST nominal (on crest,
// solenoid 1.0, tophat r = 1.2 mm, 1 nC), gun_exit, 32^3. Reference: a 10000-particle quiet run. Checked on the
// Twiss beta and alpha (x, y mean), averaged over seeds 2 and 3 so that one lucky random seed cannot pass it:
// |quiet 2000 - reference| < |random 2000 - reference|, and the quiet run within 3% of the reference (about twice
// the measured). Measured (the runs of docs/convergence.md): beta -1.4% quiet against -6.4% random, alpha -2.0%
// against -5.7%. The
// emittance at gun_exit is not checked: its excess at 2000 particles (+4.0% quiet, +3.2% random) is the grid's
// (too few particles per cell), the same for both samples; after CC2 the quiet sample's gain is large (2.40 against
// 3.24 um at 2000 particles, 1.91 converged), but that case is too slow for a test.
TEST(SpaceChargeTracking, QuietStartConvergesFasterThanRandom) {
  const auto beamline = fieldmaps::make_fast_beamline();
  auto run = [&](physics::Sampling sampling, std::size_t n, std::uint64_t seed) {
    TrackSettings ts;
    ts.particles = n;
    ts.seed = seed;
    ts.sampling = sampling;
    ts.screens = {"gun_exit"};
    const auto& s = physics::simulate(beamline, ts).screens.at(0);
    return std::array<double, 2>{0.5 * (s.beta_x_m + s.beta_y_m), 0.5 * (s.alpha_x + s.alpha_y)};
  };
  const auto ref = run(physics::Sampling::Quiet, 10000, 1);
  std::array<double, 2> quiet{0, 0}, random{0, 0};
  for (std::uint64_t seed : {2, 3}) {
    const auto q = run(physics::Sampling::Quiet, 2000, seed), r = run(physics::Sampling::Random, 2000, seed);
    for (int k = 0; k < 2; ++k) {
      quiet[k] += 0.5 * q[k];
      random[k] += 0.5 * r[k];
    }
  }
  const char* names[] = {"beta", "alpha"};
  for (int k = 0; k < 2; ++k) {
    std::printf("gun_exit %s: 10000 quiet %.5g; 2000 quiet %.5g (%+.2f%%), 2000 random %.5g (%+.2f%%)\n", names[k],
                ref[k], quiet[k], 100 * (quiet[k] / ref[k] - 1), random[k], 100 * (random[k] / ref[k] - 1));
    EXPECT_LT(std::abs(quiet[k] - ref[k]), std::abs(random[k] - ref[k])) << names[k];
    EXPECT_NEAR(quiet[k] / ref[k], 1.0, 0.03) << names[k];
  }
}

// The linear coupling against the held field (tracking_config.hpp, ScCoupling): extrapolating each
// particle's field from the last two solves makes the coupling second order in the interval, holding it first order.
// Reference: the same case, seed and particles with the linear coupling at a quarter of the default cap and half the
// interval at gamma = 1 (40 ps, 0.5 ps), so that sampling noise cancels and a difference is the schedule's error. At
// the default cap (160 ps) the linear coupling must be within 1% of it in eps_n and beta at gun_exit and cc2_exit (the
// accuracy asked of the schedule), and nearer to it than the held field at the same cap. Measured (2000 particles): the
// linear coupling's largest difference 0.42% (beta at gun_exit), the held field's 5.2% (beta at cc2_exit).
TEST(SpaceChargeTracking, TheLinearCouplingIsNearerTheShortIntervalLimit) {
  auto settings = fast_settings(1.0, 1e-9, 2000);
  settings.laser = "tophat:r=1.2mm";
  const auto ref =
      physics::simulate(fast_with_tracking("sc_interval_s = 0.5e-12\nsc_interval_max_s = 40e-12\n"), settings);
  const auto linear = physics::simulate(fieldmaps::make_fast_beamline(), settings);
  const auto held = physics::simulate(fast_with_tracking("sc_coupling = \"constant\"\n"), settings);
  auto worst = [&](const physics::TrackResult& r, const char* what) {
    double w = 0.0;
    for (const char* name : {"gun_exit", "cc2_exit"}) {
      const auto& a = screen(ref, name);
      const auto& b = screen(r, name);
      const double de = b.emit_nx_m / a.emit_nx_m - 1, db = b.beta_x_m / a.beta_x_m - 1;
      std::printf("%s %s: eps_nx %+.3f%%, beta_x %+.3f%% from the reference\n", what, name, 100 * de, 100 * db);
      w = std::max({w, std::abs(de), std::abs(db)});
    }
    return w;
  };
  const double w_linear = worst(linear, "linear"), w_held = worst(held, "held");
  EXPECT_LT(w_linear, 0.01);
  EXPECT_LT(w_linear, w_held);
}

/// The space-charge-limited case of the two tests below: 2000 particles, tophat r = 1.2 mm, -20 deg, to gun_exit.
TrackSettings limit_settings() {
  auto settings = fast_settings(1.0, 1e-9, 2000);
  settings.laser = "tophat:r=1.2mm";
  settings.phase_deg = -20.0;
  settings.screens = {"gun_exit"};
  return settings;
}

/// The larger of |eps_nx| and |beta_x| relative deviation at gun_exit of `r` from `ref`, printed.
double worst_at_gun_exit(const physics::TrackResult& ref, const physics::TrackResult& r, const char* what) {
  const auto& a = screen(ref, "gun_exit");
  const auto& b = screen(r, "gun_exit");
  const double de = b.emit_nx_m / a.emit_nx_m - 1, db = b.beta_x_m / a.beta_x_m - 1;
  std::printf("%s: eps_nx %+.3f%%, beta_x %+.3f%% from the reference; %.0f (reference %.0f) transmitted\n", what,
              100 * de, 100 * db, b.n_particles, a.n_particles);
  return std::max(std::abs(de), std::abs(db));
}

// The emission in the space-charge limit: at -20 deg a third of the charge returns to the cathode, where the net
// field hovers about zero and each interval's new charge moves it by a large part of what is left. Reference: the
// same case, seed and particles with a cap eight times finer over the whole emission (0.03125 ps; halving it again
// changes eps_n at gun_exit by 0.1% at 20000 particles), so that sampling noise cancels. The default cap, 0.25 ps,
// must be within 2% of it in eps_n and beta at gun_exit (the schedule's share of the 5% asked of a label: another
// compiler's rounding makes another chaotic realization, and the seeds' own scatter at the limit is 1-4%). Measured
// (2000 particles, seed 1): -0.30% in eps_n, +0.26% in beta; at 5000 particles, seeds 1-2, within 0.3%, and at -30
// and -10 deg within 0.7% (docs/spacecharge.md, "The emission interval in the space-charge limit"). Before the
// integrator kept an interval's stop time after a loss, the 0.25 ps cap was 10-12% off in beta here.
TEST(SpaceChargeTracking, TheEmissionCapIsConvergedAtTheLimit) {
  const auto settings = limit_settings();
  const auto ref = physics::simulate(
      fast_with_tracking("sc_emission_interval_s = 0.03125e-12\nsc_emission_limit_interval_s = 0.03125e-12\n"),
      settings);
  const auto cap = physics::simulate(fieldmaps::make_fast_beamline(), settings);
  EXPECT_LT(worst_at_gun_exit(ref, cap, "the default 0.25 ps cap"), 0.02);
}

// The grid in the space-charge limit (SpaceChargeConfig::nz_cathode): at -20 deg the face field that returns a third
// of the charge is decided in a thin layer at the cathode, so the anchored grid's cells along s decide the
// emittance and beta at gun_exit, while the transverse cells do not (docs/convergence.md, "The space-charge limit and
// the other gun cases"). Reference: the same case, seed and particles with 128 cells along s on the anchored grid
// (doubling them again moves eps_n and beta at 5000 particles by 0.8% and 0.7%), so that sampling noise cancels.
// The default (64, twice the free grid's 32) must be within 2.5% of it in eps_n and beta (the grid's share of the
// 5% asked of a label) and nearer to it than 32 cells. Measured (2000 particles, seed 1): the default +1.34% in
// eps_n and -2.05% in beta, 32 cells +3.56% and -5.20%.
TEST(SpaceChargeTracking, TheAnchoredGridResolvesTheSpaceChargeLimit) {
  const auto settings = limit_settings();
  const auto ref = physics::simulate(fast_with_space_charge("nz_cathode = 128\n"), settings);
  const auto def = physics::simulate(fieldmaps::make_fast_beamline(), settings);
  const auto coarse = physics::simulate(fast_with_space_charge("nz_cathode = 32\n"), settings);
  const double w_default = worst_at_gun_exit(ref, def, "default"),
               w_coarse = worst_at_gun_exit(ref, coarse, "32 cells along s");
  EXPECT_LT(w_default, 0.025);
  EXPECT_LT(w_default, w_coarse);
}

// ---------------------------------------------------------------------------------------------------------------
// The FAST nominal case, pinned: the defaults of `photoinj track` (built-in beamline, on crest, solenoid 1.0,
// tophat r = 1.2 mm, 3 ps, 0.55 eV, 1 nC, 5000 quiet-start macroparticles, 32^3 grid, image charge on), seed 1.
// Reference: the mean over seeds 1-5 of the same case (`photoinj track --screens gun_exit,cc2_exit --seed S
// --json`, S = 1..5), x and y averaged, with the linear space-charge coupling at the 160 ps cap (docs/spacecharge.md,
// "Coupling"; with the held field at the 40 ps cap, commit a362ab2, the gun_exit pin was 8.2719 um and 5.2001 m,
// cc2_exit 1.9235 um and 20.849 m: the held field's interval error at the gun) and 64 cells along s on the
// cathode-anchored grid (with 32, as the free grid, it was 8.4153 um and 5.0614 m, 1.9238 um and 20.841 m). Tolerances:
// about 3x the measured seed-to-seed rms spread (another compiler or CPU rounds differently, and the chaotic many-body
// motion turns that into what amounts to another sample, so the pin must admit the seed scatter): gun_exit emittance
// and beta 0.2% (spread 0.054% and 0.046%), cc2_exit 2.5% (spread 0.84% and 0.81%): a change of a few per cent in the
// emittance after CC2, or of a few tenths of a per cent at the gun, fails. The energy is the same for every seed to
// 1e-5; 0.05% is 2 keV at the gun and 23 keV after CC2. These are the 5000-particle values, not the converged beam
// (50000 particles: 8.20 um at the gun, 1.74 um and 22.2 m after CC2; the bias is shown in docs/convergence.md).
TEST(SpaceChargeTracking, FastNominalIsPinnedAtTheGunAndAfterCc2) {
  TrackSettings ts;
  ts.seed = 1;
  ts.screens = {"gun_exit", "cc2_exit"};
  const auto r = physics::simulate(fieldmaps::make_fast_beamline(), ts);
  struct Pin {
    const char* screen;
    double energy_MeV, emit_n_um, beta_m, emit_beta_tolerance;
  };
  const Pin pins[] = {{"gun_exit", 4.2560, 8.4534, 5.0334, 0.002}, {"cc2_exit", 45.879, 1.8897, 21.266, 0.025}};
  for (const auto& pin : pins) {
    const auto& s = screen(r, pin.screen);
    const double emit_um = 0.5e6 * (s.emit_nx_m + s.emit_ny_m), beta_m = 0.5 * (s.beta_x_m + s.beta_y_m);
    std::printf("%s: %.5g MeV (pin %.5g), eps_n %.5g um (pin %.5g, %+.2f%%), beta %.5g m (pin %.5g, %+.2f%%)\n",
                pin.screen, s.energy_MeV, pin.energy_MeV, emit_um, pin.emit_n_um, 100 * (emit_um / pin.emit_n_um - 1),
                beta_m, pin.beta_m, 100 * (beta_m / pin.beta_m - 1));
    EXPECT_EQ(s.n_particles, 5000.0) << pin.screen;
    EXPECT_NEAR(s.energy_MeV / pin.energy_MeV, 1.0, 5e-4) << pin.screen;
    EXPECT_NEAR(emit_um / pin.emit_n_um, 1.0, pin.emit_beta_tolerance) << pin.screen;
    EXPECT_NEAR(beta_m / pin.beta_m, 1.0, pin.emit_beta_tolerance) << pin.screen;
  }
}

}  // namespace
