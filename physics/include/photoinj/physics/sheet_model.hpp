#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// An independent one-dimensional "sheet model" of space-charge-limited photoemission, a reference for the tracker.
//
// The bunch is N equal charge sheets (infinite planes parallel to the cathode), each of charge per area sigma / N,
// emitted at the grounded cathode z = 0 at the deterministic quantiles of the truncated Gaussian emission time and
// pulled away by the applied on-axis field Ez(z, t). The grounded plane is replaced by the sheets' images (method of
// images; J. D. Jackson, Classical Electrodynamics, 3rd ed., 1999, sec. 2.1). By Gauss's law for infinite planes
// (Jackson sec. 1.3) a sheet of charge per area s at height h and its image -s at -h give the field s / eps0 between
// them and none outside, so the charge below a sheet (with its image: a dipole layer) exerts no force on it, and the
// space-charge field on a sheet is (sigma_above + sigma_own / 2) / eps0, directed to decelerate electrons (its own
// sheet contributes half: the mean of the field just above, 0, and just below, s / eps0). The field at the cathode
// surface is Ez(0, t) + sigma_present / eps0 (sigma_present: emitted, not returned); when it stops accelerating,
// emission is space-charge limited and further sheets return to the cathode. The returned fraction of the charge is
// the result; it is exact for a laser spot much wider than the distance the bunch moves during emission (no
// transverse fields). A sheet that comes back to z < 0 is absorbed and no longer counts.
//
// Dynamics (SI, electrons, q = -e): u = gamma beta_z, du/dt = (q / (m_e c)) (Ez_applied(z, t) + Ez_sc),
// dz/dt = c u / sqrt(1 + u^2), Ez_sc = +(sigma_above + sigma_own / 2) / eps0 (positive Ez decelerates electrons;
// the applied field accelerates them where it is negative). Every sheet is advanced by classical RK4 over a fixed
// time step with its space-charge field frozen at the step start (from the ordering by z then). The field on a sheet
// is piecewise constant in z (it jumps by sigma / (N eps0) where two sheets cross), so the scheme is fourth order
// between crossings and first order in dt at crossings; physics/src/sheet_model.cpp discusses the step.

#include <cstddef>
#include <functional>
#include <limits>

#include "photoinj/fieldmaps/beamline.hpp"

namespace photoinj::physics {

struct SheetModelRequest {
  double charge_per_area_C_m2 = 0.0;  ///< |sigma|, the bunch's charge per area, C/m^2 (> 0)
  double sigma_t_s = 3e-12;           ///< rms of the Gaussian emission time, s (mean 0: the bunch centre at t = 0)
  double cut_sigmas = 3.0;            ///< the emission time is truncated at +-cut_sigmas * sigma_t_s
  double kinetic_energy_eV = 0.55;    ///< initial kinetic energy, eV (normal momentum: half its u0, see .cpp)
  std::size_t sheets = 4000;          ///< N, the number of sheets
  double dt_s = 10e-15;               ///< the fixed time step, s (the .cpp says why 10 fs)
  double z_escape_m = 5e-3;           ///< a sheet above this height is frozen as escaped, m
  double t_max_s = 200e-12;           ///< time limit after the first emission, s (NumericalError when reached)
};

struct SheetModelResult {
  double returned_fraction = 0.0;              ///< the fraction of the charge that came back to the cathode
  double returned_charge_per_area_C_m2 = 0.0;  ///< returned_fraction * sigma, C/m^2
  double escaped_charge_per_area_C_m2 = 0.0;   ///< (1 - returned_fraction) * sigma, C/m^2
  std::size_t returned_sheets = 0;             ///< of SheetModelRequest::sheets
  /// The first step start within the emission window (first to last emission time) at which the surface field
  /// Ez(0, t) + sigma_present / eps0 was not accelerating (>= 0): emission became space-charge limited, s.
  /// NaN when it never did.
  double limited_since_s = std::numeric_limits<double>::quiet_NaN();
  /// The largest surface field (most reversed; positive = decelerating) at the step starts within the emission
  /// window, V/m, and when it occurred, s.
  double peak_surface_field_V_m = -std::numeric_limits<double>::infinity();
  double peak_surface_field_time_s = std::numeric_limits<double>::quiet_NaN();
  double first_emission_s = 0.0;  ///< the first sheet's emission time, s
  double last_emission_s = 0.0;   ///< the last sheet's emission time, s
  /// The end of the last step in which a sheet returned to the cathode, s (NaN when none returned).
  double last_return_s = std::numeric_limits<double>::quiet_NaN();
  double end_time_s = 0.0;  ///< when every sheet had escaped or returned, s
  std::size_t steps = 0;    ///< time steps taken
};

/// Runs the sheet model in the applied on-axis field applied_ez(z_m, t_s), V/m (negative accelerates electrons to
/// +z). Throws InputError for a bad request (non-positive or non-finite charge, time spread, cut, step, escape height
/// or time limit, negative kinetic energy, zero sheets, an empty field function) and NumericalError when the applied
/// field is not finite or t_max_s passes before every sheet has escaped or returned.
SheetModelResult sheet_model(const SheetModelRequest& request, const std::function<double(double, double)>& applied_ez);

/// The same in the on-axis field of a beamline whose cavities are already phased (see autophase()):
/// applied_ez(z, t) = phased_beamline.field(0, 0, z, t).E.z(), evaluated per RK4 stage for all sheets at once (the
/// cavities' cosine once per stage) with the same arithmetic.
SheetModelResult sheet_model(const SheetModelRequest& request, const fieldmaps::Beamline& phased_beamline);

/// The sheet model over a top-hat disc of radius radius_m: each of `rings` rings of equal area is its own wide sheet
/// problem in the applied field at its mid-area radius r_k = radius_m sqrt((k + 1/2) / rings), E_z(r_k, 0, z, t) of
/// the phased beamline's RF cavities and uniform fields that reach below request.z_escape_m (an RF gun's field
/// varies with r: FAST's is 6% weaker at 20 mm than on the axis, and near the threshold the returned fraction follows
/// it); returns the mean of the rings' returned fractions. Each ring keeps the 1-D model's assumptions (no
/// transverse fields, no edge). Throws InputError for a bad request, radius or ring count (rings >= 1).
double sheet_model_over_disc(const SheetModelRequest& request, const fieldmaps::Beamline& phased_beamline,
                             double radius_m, int rings);

}  // namespace photoinj::physics
