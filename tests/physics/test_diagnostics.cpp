// SPDX-License-Identifier: GPL-3.0-or-later
// Beam parameters from particles, with openPMD-beamphysics' definitions, against values computed by hand.
#include <gtest/gtest.h>

#include <cmath>

#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"
#include "photoinj/physics/diagnostics.hpp"

using namespace photoinj;
using namespace photoinj::physics;

// Physics: emit_n = sqrt(<dx^2><dux^2> - <dx dux>^2) (u = p/(m c)), Twiss from (x, x' = ux/uz), mean kinetic energy,
// weighted by charge; lost particles do not count. Reference: the same formulas evaluated by hand on four particles.
// Tolerance: rounding only (1e-12 relative).
TEST(Diagnostics, DefinitionsOnAHandCase) {
  Bunch b(5);
  const double xs[4] = {1e-3, -1e-3, 2e-3, 0.0}, uxs[4] = {1e-3, -2e-3, 0.0, 1e-3}, uz = 10.0;
  const double w[4] = {1.0, 1.0, 2.0, 1.0};
  for (int i = 0; i < 4; ++i) {
    b[i].x = xs[i];
    b[i].ux = uxs[i];
    b[i].y = -xs[i];
    b[i].uy = -uxs[i];
    b[i].uz = uz;
    b[i].t = 1e-12 * i;
    b[i].weight_C = w[i] * 1e-12;
  }
  b[4].x = 1.0;  // lost: ignored
  b[4].uz = 1.0;
  b[4].weight_C = 1e-12;
  b[4].status = Status::LostAperture;
  auto p = beam_parameters(b, "s", 1.0);
  EXPECT_EQ(p.n_particles, 4);
  EXPECT_NEAR(p.charge_C, 5e-12, 1e-24);
  double W = 5, mx = 0, mu = 0, mt = 0;
  for (int i = 0; i < 4; ++i) {
    mx += w[i] * xs[i] / W;
    mu += w[i] * uxs[i] / W;
    mt += w[i] * 1e-12 * i / W;
  }
  double xx = 0, xu = 0, uu = 0, tt = 0;
  for (int i = 0; i < 4; ++i) {
    xx += w[i] * (xs[i] - mx) * (xs[i] - mx) / W;
    xu += w[i] * (xs[i] - mx) * (uxs[i] - mu) / W;
    uu += w[i] * (uxs[i] - mu) * (uxs[i] - mu) / W;
    tt += w[i] * (1e-12 * i - mt) * (1e-12 * i - mt) / W;
  }
  const double en = std::sqrt(xx * uu - xu * xu);
  EXPECT_NEAR(p.emit_nx_m, en, 1e-12 * en);
  EXPECT_NEAR(p.emit_ny_m, en, 1e-12 * en);
  const double eg = en / uz;  // all uz equal: x' = ux / uz
  EXPECT_NEAR(p.beta_x_m, xx / eg, 1e-10 * xx / eg);
  EXPECT_NEAR(p.alpha_x, -(xu / uz) / eg, 1e-10);
  EXPECT_NEAR(p.sigma_x_m, std::sqrt(xx), 1e-15);
  EXPECT_NEAR(p.sigma_t_s, std::sqrt(tt), 1e-24);
  // Mean kinetic energy: (gamma - 1) m c^2 averaged with the weights.
  double ek = 0;
  for (int i = 0; i < 4; ++i)
    ek += w[i] * (std::sqrt(1 + uxs[i] * uxs[i] * 2 + uz * uz) - 1) * constants::m_e_c2_eV / W;
  EXPECT_NEAR(p.energy_MeV, ek * 1e-6, 1e-12 * ek);
  EXPECT_DOUBLE_EQ(parameter(p, "emit_nx_m"), p.emit_nx_m);
  EXPECT_THROW(parameter(p, "nonsense"), InputError);
}

TEST(Diagnostics, NoTransmittedParticle) {
  Bunch b(3);
  for (auto& p : b) {
    p.uz = 1;
    p.weight_C = 1e-12;
    p.status = Status::LostCathode;
  }
  auto p = beam_parameters(b, "s", 0.5);
  EXPECT_EQ(p.n_particles, 0);
  EXPECT_EQ(p.charge_C, 0);
  EXPECT_TRUE(std::isnan(p.emit_nx_m));
  EXPECT_TRUE(std::isnan(p.energy_MeV));
}

// The energy window (beam_parameters' energy_window): only transmitted particles within +-window x the median
// kinetic energy count. Physics: a low-energy tail far from the core dominates <x'^2> and so the rms emittance;
// cutting it must give exactly the parameters of the core alone, and a window wide enough to hold every particle
// must change nothing. Reference: an independent code path, beam_parameters of a bunch holding only the core
// particles (bitwise: the same particles summed in the same order). The tail particle here has 1/3 of the core's
// energy and 30x its divergence, so without the window the emittance grows by more than 10x, which the test
// also checks (it would fail if the window were ignored).
TEST(Diagnostics, EnergyWindowKeepsTheCoreOnly) {
  const double uz_core = 90.0;  // about 45 MeV
  Bunch full, core;
  for (int i = 0; i < 40; ++i) {
    Particle p;
    p.x = 1e-4 * ((i % 7) - 3);
    p.ux = 1e-3 * ((i % 5) - 2) + 2e-4 * p.x * 1e4;
    p.y = -p.x;
    p.uy = -p.ux;
    p.uz = uz_core * (1.0 + 1e-3 * ((i % 3) - 1));  // +-0.1% energy spread
    p.t = 1e-12 * (i % 4);
    p.weight_C = 1e-12;
    full.push_back(p);
    core.push_back(p);
  }
  Particle tail = full[3];
  tail.uz = uz_core / 3.0;
  tail.ux = 30.0 * 4e-3;  // x' = ux/uz: ~90x the core's largest
  tail.x = 2e-3;
  full.insert(full.begin() + 17, tail);  // anywhere in the bunch
  Particle lost = tail;                  // a lost particle is never counted, window or not
  lost.status = Status::LostAperture;
  full.push_back(lost);
  core.push_back(lost);

  const BeamParameters all = beam_parameters(full, "s", 6.2);
  const BeamParameters cut = beam_parameters(full, "s", 6.2, 0.05);
  const BeamParameters ref = beam_parameters(core, "s", 6.2);
  EXPECT_EQ(all.n_particles, 41);
  EXPECT_GT(all.emit_nx_m, 10.0 * ref.emit_nx_m);
  EXPECT_EQ(cut.n_particles, 40);
  EXPECT_EQ(cut.charge_C, ref.charge_C);
  for (const char* key : {"emit_nx_m", "emit_ny_m", "alpha_x", "alpha_y", "beta_x_m", "beta_y_m", "energy_MeV",
                          "sigma_x_m", "sigma_y_m", "sigma_t_s"})
    EXPECT_EQ(parameter(cut, key), parameter(ref, key)) << key;
  // A window of 0.7 holds the tail (E_tail/E_med = 0.33 is outside 0.05 but inside 0.7); 0 is off.
  const BeamParameters wide = beam_parameters(full, "s", 6.2, 0.7);
  EXPECT_EQ(wide.n_particles, 41);
  EXPECT_EQ(wide.emit_nx_m, all.emit_nx_m);
  EXPECT_EQ(beam_parameters(full, "s", 6.2, 0.0).emit_nx_m, all.emit_nx_m);
}
