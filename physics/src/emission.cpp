// SPDX-License-Identifier: GPL-3.0-or-later
// Cathode emission (docs/tracker.md, "Emission").
//   time:      Gaussian, rms sigma_t, truncated at +-cut sigma_t, mean 0 (the bunch centre);
//   position:  from the laser's 2-D density, z = 0;
//   momentum:  kinetic energy E_k (0.55 eV for Cs2Te), direction isotropic in the half space z > 0: cos(theta)
//              uniform in (0, 1], phi uniform in [0, 2 pi) (uniform over the hemisphere's solid angle).
// Quiet sampling (the default) draws all five coordinates of a particle from one point of a scrambled Sobol'
// sequence through their inverse cumulative distributions; random sampling draws them pseudo-randomly (time by
// rejection of Box-Muller pairs, position by LaserDensity::sample).
#include "photoinj/physics/emission.hpp"

#include <cmath>
#include <limits>
#include <random>

#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"
#include "photoinj/physics/quasirandom.hpp"

namespace photoinj::physics {

namespace {
using constants::pi;
/// Uniform in [0, 1) from the top 53 bits: the same on every platform (std::uniform_real_distribution is not).
double uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }
/// Independent streams from one seed through std::seed_seq (also well mixed for nearby seeds).
std::mt19937_64 stream(std::uint64_t seed, std::uint32_t which) {
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32), which, 0x70686fu};
  return std::mt19937_64(seq);
}
/// |u| = gamma beta for kinetic energy E_k: gamma = 1 + E_k / (m c^2).
double u_of_kinetic(double ek_eV) {
  const double g = 1.0 + ek_eV / constants::m_e_c2_eV;
  return std::sqrt((g - 1.0) * (g + 1.0));
}
}  // namespace

namespace {

/// The momentum of kinetic energy u0 (as gamma beta) into the half space z > 0 with cos(theta) = 1 - a (a in [0, 1))
/// and phi = 2 pi b: uniform over the hemisphere's solid angle for uniform (a, b).
void set_direction(Particle& p, double u0, double a, double b) {
  const double cos_th = 1.0 - a;  // (0, 1]
  const double sin_th = std::sqrt(std::max(0.0, 1.0 - cos_th * cos_th));
  const double phi = 2.0 * pi * b;
  p.ux = u0 * sin_th * std::cos(phi);
  p.uy = u0 * sin_th * std::sin(phi);
  p.uz = u0 * cos_th;
}

/// Pseudo-random: three std::mt19937_64 streams (positions, times, directions); the sample of earlier versions.
void emit_random(Bunch& bunch, const LaserDensity& laser, const EmissionConfig& cfg, std::uint64_t seed, double u0) {
  const std::size_t n = bunch.size();
  std::mt19937_64 rng_pos = stream(seed, 1), rng_time = stream(seed, 2), rng_mom = stream(seed, 3);
  std::vector<double> xy;
  laser.sample(rng_pos, n, xy);
  for (std::size_t i = 0; i < n; ++i) {
    Particle& p = bunch[i];
    p.x = xy[2 * i];
    p.y = xy[2 * i + 1];
    // Truncated Gaussian by rejection on Box-Muller pairs (each pair gives two candidates).
    double t = 0.0;
    while (true) {
      const double a = 1.0 - uniform(rng_time), b = uniform(rng_time);  // a in (0, 1]
      const double r = std::sqrt(-2.0 * std::log(a));
      const double g1 = r * std::cos(2.0 * pi * b);
      if (std::abs(g1) <= cfg.cut_sigmas) {
        t = g1;
        break;
      }
      const double g2 = r * std::sin(2.0 * pi * b);
      if (std::abs(g2) <= cfg.cut_sigmas) {
        t = g2;
        break;
      }
    }
    p.t = t * cfg.sigma_t_s;
    const double a = uniform(rng_mom);  // [0, 1)
    set_direction(p, u0, a, uniform(rng_mom));
  }
}

/// Quiet: particle i is point i of a five-dimensional Owen-scrambled Sobol' sequence seeded by `seed`. Dimensions 0
/// and 1 (the best two-dimensional projection, a (0, 2)-sequence) give the transverse position through the laser's
/// inverse transform, dimension 2 the emission time through the truncated Gaussian's quantile, dimensions 3 and 4
/// the direction. Each particle depends on (seed, i) alone.
void emit_quiet(Bunch& bunch, const LaserDensity& laser, const EmissionConfig& cfg, std::uint64_t seed, double u0) {
  const ScrambledSobol sobol(5, seed);
  for (std::size_t i = 0; i < bunch.size(); ++i) {
    Particle& p = bunch[i];
    const auto k = static_cast<std::uint32_t>(i);
    const auto xy = laser.position(sobol(k, 0), sobol(k, 1));
    p.x = xy[0];
    p.y = xy[1];
    p.t = truncated_normal_quantile(sobol(k, 2), cfg.cut_sigmas) * cfg.sigma_t_s;
    set_direction(p, u0, sobol(k, 3), sobol(k, 4));
  }
}

}  // namespace

Bunch emit_from_cathode(const LaserDensity& laser, std::size_t n, double charge_C, const EmissionConfig& cfg,
                        std::uint64_t seed) {
  require(n > 0, "emission", "the number of particles must be positive");
  require(std::isfinite(charge_C) && charge_C > 0, "emission", "the bunch charge must be positive and finite");
  require(n <= std::numeric_limits<std::uint32_t>::max(), "emission",
          "at most 2^32 - 1 particles (the quiet start's sequence index is 32 bits)");
  Bunch bunch(n);
  const double u0 = u_of_kinetic(cfg.kinetic_energy_eV);
  if (cfg.sampling == Sampling::Quiet)
    emit_quiet(bunch, laser, cfg, seed, u0);
  else
    emit_random(bunch, laser, cfg, seed, u0);
  for (Particle& p : bunch) {
    p.z = 0.0;
    p.weight_C = charge_C / static_cast<double>(n);
    p.status = Status::Alive;
    p.cathode_armed = true;
  }
  return bunch;
}

Particle reference_particle(const EmissionConfig& cfg) {
  Particle p;
  p.uz = u_of_kinetic(cfg.kinetic_energy_eV);
  p.t = 0.0;
  p.weight_C = 0.0;
  return p;
}

const char* status_name(Status s) {
  switch (s) {
    case Status::Alive: return "alive";
    case Status::LostCathode: return "cathode";
    case Status::LostAperture: return "aperture";
    case Status::IntegratorFailed: return "integrator";
    case Status::StepLimit: return "step-limit";
    case Status::TimeLimit: return "time-limit";
  }
  return "unknown";
}

}  // namespace photoinj::physics
