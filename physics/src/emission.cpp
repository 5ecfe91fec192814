// SPDX-License-Identifier: GPL-3.0-or-later
// Cathode emission (docs/tracker.md, "Emission").
//   time:      Gaussian, rms sigma_t, truncated at +-cut sigma_t (rejection), mean 0 (the bunch centre);
//   position:  drawn from the laser's 2-D density (LaserDensity::sample), z = 0;
//   momentum:  kinetic energy E_k (0.55 eV for Cs2Te), direction isotropic in the half space z > 0: cos(theta)
//              uniform in (0, 1], phi uniform in [0, 2 pi) (uniform over the hemisphere's solid angle).
#include "photoinj/physics/emission.hpp"

#include <cmath>

#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"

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

Bunch emit_from_cathode(const LaserDensity& laser, std::size_t n, double charge_C, const EmissionConfig& cfg,
                        std::uint64_t seed) {
  require(n > 0, "emission", "the number of particles must be positive");
  require(std::isfinite(charge_C) && charge_C > 0, "emission", "the bunch charge must be positive and finite");
  Bunch bunch(n);
  std::mt19937_64 rng_pos = stream(seed, 1), rng_time = stream(seed, 2), rng_mom = stream(seed, 3);
  std::vector<double> xy;
  laser.sample(rng_pos, n, xy);
  const double u0 = u_of_kinetic(cfg.kinetic_energy_eV);
  for (std::size_t i = 0; i < n; ++i) {
    Particle& p = bunch[i];
    p.x = xy[2 * i];
    p.y = xy[2 * i + 1];
    p.z = 0.0;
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
    const double cos_th = 1.0 - uniform(rng_mom);  // (0, 1]
    const double sin_th = std::sqrt(std::max(0.0, 1.0 - cos_th * cos_th));
    const double phi = 2.0 * pi * uniform(rng_mom);
    p.ux = u0 * sin_th * std::cos(phi);
    p.uy = u0 * sin_th * std::sin(phi);
    p.uz = u0 * cos_th;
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
