// SPDX-License-Identifier: GPL-3.0-or-later
// Cathode emission: Gaussian times truncated at the cut, isotropic momenta into the half space with the emission
// kinetic energy, equal weights, reproducible from the seed.
#include <gtest/gtest.h>

#include <cmath>

#include "photoinj/common/units.hpp"
#include "photoinj/physics/emission.hpp"

using namespace photoinj;
using namespace photoinj::physics;

// Physics: emission times ~ N(0, sigma_t) truncated at +-c sigma_t; directions uniform over the hemisphere
// (<cos theta> = 1/2, <cos^2 theta> = 1/3, phi uniform), kinetic energy exactly E_k. Reference: the truncated-normal
// variance sigma^2 (1 - 2 c phi(c) / (2 Phi(c) - 1)) and the hemisphere's moments. Tolerance: 100000 particles,
// statistical errors ~ 1/sqrt(N) ~ 0.3%; checks at 1%.
TEST(Emission, TimesMomentaAndWeights) {
  auto laser = LaserDensity::from_spec(LaserSpec::parse("tophat:r=0.6mm"));
  EmissionConfig cfg;
  cfg.sigma_t_s = 3e-12;
  cfg.cut_sigmas = 2.0;
  cfg.kinetic_energy_eV = 0.55;
  const std::size_t n = 100000;
  Bunch b = emit_from_cathode(laser, n, 1e-9, cfg, 42);
  ASSERT_EQ(b.size(), n);
  double mt = 0, vt = 0, mc = 0, mc2 = 0, mx = 0, wsum = 0;
  for (const auto& p : b) {
    EXPECT_EQ(p.z, 0.0);
    EXPECT_EQ(p.status, Status::Alive);
    ASSERT_LE(std::abs(p.t), 2.0 * 3e-12 * (1 + 1e-12));
    ASSERT_GT(p.uz, 0.0);
    EXPECT_NEAR(p.kinetic_eV(), 0.55, 1e-9);
    const double u = std::sqrt(p.ux * p.ux + p.uy * p.uy + p.uz * p.uz);
    const double ct = p.uz / u;
    mt += p.t;
    vt += p.t * p.t;
    mc += ct;
    mc2 += ct * ct;
    mx += p.ux / u;
    wsum += p.weight_C;
  }
  mt /= n;
  vt = vt / n - mt * mt;
  mc /= n;
  mc2 /= n;
  mx /= n;
  const double c = 2.0, phi = std::exp(-0.5 * c * c) / std::sqrt(2 * constants::pi),
               Phi = 0.5 * std::erfc(-c / std::sqrt(2.0));
  const double var = 3e-12 * 3e-12 * (1 - 2 * c * phi / (2 * Phi - 1));
  EXPECT_NEAR(mt, 0.0, 0.01 * 3e-12);
  EXPECT_NEAR(std::sqrt(vt), std::sqrt(var), 0.01 * std::sqrt(var));
  EXPECT_NEAR(mc, 0.5, 0.005);
  EXPECT_NEAR(mc2, 1.0 / 3.0, 0.005);
  EXPECT_NEAR(mx, 0.0, 0.005);
  EXPECT_NEAR(wsum, 1e-9, 1e-21);
}

TEST(Emission, SameSeedSameParticlesOtherSeedOthers) {
  auto laser = LaserDensity::from_spec(LaserSpec::parse("gaussian:sx=0.6mm,sy=1.2mm"));
  EmissionConfig cfg;
  auto a = emit_from_cathode(laser, 1000, 1e-9, cfg, 5);
  auto b = emit_from_cathode(laser, 1000, 1e-9, cfg, 5);
  auto c = emit_from_cathode(laser, 1000, 1e-9, cfg, 6);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].x, b[i].x);
    EXPECT_EQ(a[i].t, b[i].t);
    EXPECT_EQ(a[i].ux, b[i].ux);
  }
  EXPECT_NE(a[0].x, c[0].x);
  // The times and momenta come from their own streams: another laser keeps them.
  auto d = emit_from_cathode(LaserDensity::from_spec(LaserSpec::parse("tophat:r=1mm")), 1000, 1e-9, cfg, 5);
  EXPECT_EQ(a[10].t, d[10].t);
  EXPECT_EQ(a[10].uz, d[10].uz);
}

TEST(Emission, ReferenceParticleAndBadInput) {
  EmissionConfig cfg;
  auto r = reference_particle(cfg);
  EXPECT_EQ(r.x, 0.0);
  EXPECT_EQ(r.ux, 0.0);
  EXPECT_EQ(r.t, 0.0);
  EXPECT_NEAR(r.kinetic_eV(), 0.55, 1e-9);
  auto laser = LaserDensity::from_spec(LaserSpec::parse("tophat:r=0.6mm"));
  EXPECT_THROW(emit_from_cathode(laser, 0, 1e-9, cfg, 1), InputError);
  EXPECT_THROW(emit_from_cathode(laser, 10, std::nan(""), cfg, 1), InputError);
}
