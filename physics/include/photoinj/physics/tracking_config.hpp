#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// The tracker's configuration: integrator, tolerances and step limits, cathode emission, the space-charge schedule
// and auto-phasing. Parsed in one place from a beamline's [tracking] table (unknown keys rejected); every key has a
// default, so a beamline without the table tracks with the defaults below. docs/tracker.md explains each choice.

#include <cstdint>
#include <string>

#include "photoinj/common/config.hpp"

namespace photoinj::fieldmaps {
struct Beamline;
}

namespace photoinj::physics {

/// How the cathode sample is drawn (docs/tracker.md, "Emission"). Quiet: every emission coordinate from one point of
/// an Owen-scrambled Sobol' sequence through its inverse cumulative distribution (low discrepancy: the initial
/// density is smooth at any particle count, the default). Random: independent pseudo-random draws (shot noise
/// ~1/sqrt(N); the sample of earlier versions, bit for bit).
enum class Sampling { Quiet, Random };
/// "quiet" or "random".
const char* sampling_name(Sampling s);
/// Parses "quiet" or "random"; anything else throws InputError naming `where`.
Sampling parse_sampling(const std::string& text, const std::string& where);

/// How a particle's space-charge field varies over a solve interval (docs/tracker.md, "Space-charge coupling").
/// Constant: the field of the solve at the interval's start, held (first order in the interval). Linear: that field
/// plus its rate of change along the particle's path, from this solve and the one before (the Adams-Bashforth
/// two-step extrapolation, Hairer, Norsett & Wanner, Solving ODEs I, sec. III.1: second order in the interval).
enum class ScCoupling { Constant, Linear };
/// "constant" or "linear".
const char* sc_coupling_name(ScCoupling c);

/// Cathode emission (docs/tracker.md, "Emission").
struct EmissionConfig {
  Sampling sampling = Sampling::Quiet;  ///< quiet (scrambled Sobol') or pseudo-random sample
  double sigma_t_s = 3e-12;             ///< rms of the Gaussian emission-time distribution, s (FAST: 3 ps)
  double cut_sigmas = 3.0;              ///< emission times truncated at +-cut_sigmas * sigma_t_s
  double kinetic_energy_eV = 0.55;      ///< initial kinetic energy, eV (Cs2Te, isotropic into the half space z > 0)
};

struct TrackingConfig {
  enum class Method { ERK, CVODEAdams };
  /// "erk": ARKODE ERKStep (explicit adaptive Runge-Kutta), the default; "cvode-adams": CVODE Adams-Moulton with
  /// fixed-point iteration.
  Method method = Method::ERK;
  /// ERKStep Butcher table: an ARKODE table name ("ARKODE_DORMAND_PRINCE_7_4_5", ...) or a short alias:
  /// "dormand-prince-7-4-5" (5th order, FSAL; the default: the cheapest at a given accuracy on FAST, and its error
  /// estimate is reliable), "verner-8-5-6" (6th), "fehlberg-13-7-8" (8th; its error estimate misses errors of
  /// nearly time-only forcing, see docs/perf/tracker.md), "cash-karp-6-4-5", "fehlberg-6-4-5" (5th),
  /// "zonneveld-5-3-4" (4th), "bogacki-shampine-4-2-3" (3rd).
  std::string erk_table = "dormand-prince-7-4-5";
  int adams_max_order = 12;  ///< CVODE Adams maximum order (1..12)
  /// Particles integrated together as one ODE system (shared steps, each at its own time; the error norm is the
  /// largest per-particle norm, so every particle meets the tolerances). 1 = every particle alone. Amortizes the
  /// integrator's per-step overhead; results depend on it only within the tolerances, never on the thread count.
  int group_size = 16;
  double rtol = 1e-8;               ///< relative tolerance of every state component
  double atol_position_m = 1e-9;    ///< absolute tolerance of x, y, z, m
  double atol_momentum = 1e-8;      ///< absolute tolerance of u = gamma beta (dimensionless)
  double max_step_m = 0.1;          ///< largest step in c t, m (below a TESLA half cell: no field region is
                                    ///< stepped over unseen)
  double initial_step_m = 0.0;      ///< first step in c t, m (0: the integrator's estimate)
  std::int64_t max_steps = 200000;  ///< steps per particle before it is marked lost (step limit)
  double max_time_s = 100e-9;       ///< a particle short of the last screen at this time is lost (time limit)
  EmissionConfig emission;
  /// Space-charge schedule (used when SpaceChargeConfig::interval_s is 0): the field of one solve is held over an
  /// interval of sc_interval_s * <gamma>^2 of the active particles, capped at sc_interval_max_s (space-charge
  /// forces fall as 1/gamma^2 in the lab). With the linear coupling the 160 ps cap is closer to the limit of short
  /// intervals than the held field at 40 ps (docs/spacecharge.md, "Coupling").
  double sc_interval_s = 1e-12;
  double sc_interval_max_s = 160e-12;
  /// The interval's cap while particles are still being emitted, s (away from the space-charge limit: below).
  double sc_emission_interval_s = 0.25e-12;
  /// A finer cap near the space-charge limit, off by default: while particles are still being emitted and the net
  /// accelerating field at the cathode after a solve (applied plus space charge, over the emission points of the
  /// particles to leave within sc_emission_interval_s) is below sc_emission_limit_ratio of the applied field, the
  /// cap is sc_emission_limit_interval_s (docs/spacecharge.md, "The emission interval in the space-charge limit").
  /// Equal caps (the default) switch it off: the 0.25 ps cap is converged at the limit (within 0.7% of 0.03125 ps
  /// at -30 to -10 deg).
  double sc_emission_limit_ratio = 0.1;
  double sc_emission_limit_interval_s = 0.25e-12;
  /// The field's variation over an interval: held constant, or extrapolated linearly from the last two solves.
  ScCoupling sc_coupling = ScCoupling::Linear;
  /// Auto-phasing: coarse scan over 360 deg with this many points, then Brent to phase_tolerance_deg.
  int phase_scan_points = 72;
  double phase_tolerance_deg = 1e-4;

  /// Parses a [tracking] table; unknown keys and bad values are InputErrors naming file, line and key.
  static TrackingConfig parse(ConfigTable& table);
  /// The [tracking] table of a beamline (Beamline::physics_tables), or the defaults when it has none.
  static TrackingConfig from_beamline(const fieldmaps::Beamline& beamline);
  /// Checks every value (parse() calls it; call it after changing fields in code). `where` prefixes messages.
  void validate(const std::string& where = "tracking") const;
  /// The ARKODE table name of erk_table (aliases resolved).
  std::string erk_table_name() const;
};

}  // namespace photoinj::physics
