#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Auto-phasing (as ASTRA does it): the reference particle (on axis, emitted at the bunch centre t = 0, zero
// transverse momentum) is tracked through each RF cavity in turn, and the cavity's phase is set where the
// reference's kinetic energy at the cavity's evaluation plane is largest: a coarse scan over 360 deg, then Brent's
// maximizer around the best point. The gun's phase is then offset by the requested gun phase; every cavity's
// crest_offset_rad is added. Cavities with autophase = false keep their phase. docs/tracker.md, "Auto-phasing".
//
// Conventions: an RFCavity's on-axis field is peak * f(z) * cos(omega t + phase_rad). The gun phase offset is added
// to the crest phase: a positive --phase means the RF is further along its cycle when the bunch centre leaves the
// cathode, i.e. the same as launching the bunch later than crest (behind crest).

#include <limits>
#include <string>
#include <vector>

#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/physics/tracking_config.hpp"

namespace photoinj::physics {

struct CavityPhase {
  std::string name;
  bool gun = false;         ///< the cavity whose field reaches the cathode
  bool autophased = false;  ///< false: autophase = false in the beamline, or beyond the tracked range
  double crest_rad = 0.0;   ///< phase of maximum energy at the evaluation plane, rad, in (-pi, pi]
  double phase_rad = 0.0;   ///< the phase set, rad
  std::string eval_plane;   ///< screen name, or "<name> end" for a cavity's own end
  double eval_z_m = 0.0;    ///< m
  double crest_energy_MeV = std::numeric_limits<double>::quiet_NaN();  ///< reference kinetic energy on crest, MeV
  int evaluations = 0;  ///< reference-particle trackings spent on this cavity
};

struct AutophaseResult {
  bool has_gun = false;
  double gun_crest_rad = 0.0;         ///< the gun's crest (absolute RF phase), rad
  std::vector<CavityPhase> cavities;  ///< in beamline order (by z)
};

/// Phases every RF cavity of `beamline` that starts before z_limit_m, with the gun `gun_phase_deg` from its crest.
/// The evaluation plane of a cavity is the first beamline screen past its centre (gun -> gun_exit, CC1 -> cc1_exit,
/// CC2 -> cc2_exit for FAST) when that screen is before the next cavity starts, else the cavity's end.
AutophaseResult autophase(fieldmaps::Beamline& beamline, double gun_phase_deg, const TrackingConfig& config,
                          double z_limit_m = std::numeric_limits<double>::infinity());
/// The same with the beamline's own [tracking] configuration and every cavity (for `photoinj field`).
AutophaseResult autophase(fieldmaps::Beamline& beamline, double gun_phase_deg);

/// Brent's maximizer of f on [a, b] (R. P. Brent, Algorithms for Minimization without Derivatives, 1973, ch. 5:
/// golden section with parabolic interpolation), to absolute tolerance tol in x. Returns the argmax; f_best its
/// value. Exposed for tests.
template <class F>
double brent_maximize(F f, double a, double b, double tol, double* f_best = nullptr, int max_iter = 100);

}  // namespace photoinj::physics

#include "photoinj/physics/detail/brent.hpp"
