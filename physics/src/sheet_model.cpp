// SPDX-License-Identifier: GPL-3.0-or-later
// The one-dimensional sheet model of space-charge-limited emission (physics/include/photoinj/physics/sheet_model.hpp
// states the physics).
//
// Emission: sheet i (0-based, of N) leaves z = 0 at t_i = sigma_t * truncated_normal_quantile((i + 1/2) / N, cut),
// the midpoint quantiles of the truncated Gaussian (deterministic, ascending), with the normal momentum u0 / 2,
// u0 = sqrt(gamma^2 - 1), gamma = 1 + E_k / (m_e c^2): for an isotropic emission into the half space z > 0,
// cos(theta) is uniform in (0, 1] (as in emission.cpp), and its mean, 1/2, gives the mean normal momentum. A sheet
// emitted inside a step starts at z = 0 at exactly t_i and is integrated over the rest of the step.
//
// Step: the sheets are kept ordered by z (insertion sort per step: the order changes rarely, so it is ~linear), and
// sheet p of the n_active ordered sheets sees (n_active - 1 - p + n_escaped + 1/2) * sigma / (N eps0); the field of
// the ordering at the step start is held over the step while classical RK4 advances (z, u) in the applied field.
// Between crossings the error is RK4's, O(dt^4); a crossing inside a step applies the jump sigma / (N eps0) up to one
// step early or late, an O(dt) error in that sheet's velocity change, so the scheme is first order overall. The same
// holds for a return to the cathode, detected at the step end. The default step, 10 fs, resolves the shortest time
// scale, the turnaround of a sheet emitted into a retarding field (2 (u0/2) m_e c / (e E): 0.3 ps at 4 MV/m, 0.1 ps
// at 25 MV/m for 0.55 eV; the path is a parabola there, which RK4 follows to rounding), while the spacing of the
// emissions (~2 fs at the peak for N = 4000) needs no resolving (each sheet starts at its own time, inside its first
// step). In the FAST gun at 25 MV/m the returned fraction at 10 fs agrees with 5, 2.5 and 1.25 fs to one sheet of 4000
// at -20 deg (tests/spacecharge/test_sheet_model.cpp checks dt / 2 and 2 N); the cost is ~2e7 sheet steps per run.
//
// The RK4 stages are taken for all sheets at once (every sheet of a step sees the same stage times), so that a field
// can be evaluated as a batch at one time: for a beamline, the RF cavities' on-axis field is separable,
// E0 f(z - z0) cos(omega t + phase), and the cosine is taken once per stage rather than once per sheet (the same
// arithmetic as Beamline::field at x = y = 0; the test compares the two).
//
// Escape: a sheet at z >= z_escape_m at a step end is frozen; it still counts as charge above every active sheet
// (they are all below it). This neglects that a field reversal higher up could still turn it back: the height must
// be small next to the gun (5 mm by default, where a sheet has gained tens of keV in the FAST gun) and large next to
// the region where the surface field decides a sheet's fate (well under 1 mm; in the FAST gun at -20 deg, 2, 5 and
// 20 mm give the same returned fraction).
#include "photoinj/physics/sheet_model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"
#include "photoinj/physics/quasirandom.hpp"

namespace photoinj::physics {

namespace {

constexpr double c = constants::c_m_per_s;
constexpr double eps0 = constants::epsilon0_F_per_m;
/// q / (m_e c) for an electron (q = -e): du/dt = q_over_mc * Ez with u = gamma beta_z, in 1 / (V s / m).
constexpr double q_over_mc = -constants::e_C / (constants::m_e_kg * c);

/// The applied on-axis field at one time and n heights: ez[i] = Ez(z[i], t), V/m.
using BatchField = std::function<void(double t, const double* z, double* ez, std::size_t n)>;

/// dz/dt for u = gamma beta_z, m/s.
double velocity(double u) { return c * u / std::sqrt(1.0 + u * u); }

/// The active sheets (structure of arrays, ordered by z ascending) and the RK4 stage buffers.
struct Sheets {
  std::vector<double> z, u;            ///< height, m; gamma beta_z
  std::vector<double> e_sc;            ///< the space-charge field of the step, V/m
  std::vector<double> zs, us, ez;      ///< stage state and applied field
  std::vector<double> kz_sum, ku_sum;  ///< weighted sums of the stage slopes

  std::size_t size() const { return z.size(); }
  void resize_buffers() {
    const std::size_t n = z.size();
    for (auto* v : {&e_sc, &zs, &us, &ez, &kz_sum, &ku_sum}) v->resize(n);
  }
};

/// One classical RK4 step of length h from time t for every sheet, each with its e_sc held fixed.
void rk4_all(const BatchField& field, double t, double h, Sheets& s) {
  const std::size_t n = s.size();
  const double hh = 0.5 * h;
  // Stage k's state is (z + a_k kz_{k-1}, u + a_k ku_{k-1}) with a = (0, h/2, h/2, h); weights (1, 2, 2, 1) / 6.
  const double a[4] = {0.0, hh, hh, h};
  const double w[4] = {1.0, 2.0, 2.0, 1.0};
  for (std::size_t i = 0; i < n; ++i) {
    s.zs[i] = s.z[i];
    s.us[i] = s.u[i];
    s.kz_sum[i] = 0.0;
    s.ku_sum[i] = 0.0;
  }
  for (int k = 0; k < 4; ++k) {
    field(t + a[k], s.zs.data(), s.ez.data(), n);
    const double a_next = k < 3 ? a[k + 1] : 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      const double kz = velocity(s.us[i]);
      const double ku = q_over_mc * (s.ez[i] + s.e_sc[i]);
      s.kz_sum[i] += w[k] * kz;
      s.ku_sum[i] += w[k] * ku;
      s.zs[i] = s.z[i] + a_next * kz;
      s.us[i] = s.u[i] + a_next * ku;
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    s.z[i] += h / 6.0 * s.kz_sum[i];
    s.u[i] += h / 6.0 * s.ku_sum[i];
  }
}

/// One RK4 step of one sheet (a fresh emission's partial step).
void rk4_one(const BatchField& field, double e_sc, double t, double h, double& z, double& u) {
  const double hh = 0.5 * h;
  auto du = [&](double zz, double tt) {
    double e = 0.0;
    field(tt, &zz, &e, 1);
    return q_over_mc * (e + e_sc);
  };
  const double kz1 = velocity(u), ku1 = du(z, t);
  const double kz2 = velocity(u + hh * ku1), ku2 = du(z + hh * kz1, t + hh);
  const double kz3 = velocity(u + hh * ku2), ku3 = du(z + hh * kz2, t + hh);
  const double kz4 = velocity(u + h * ku3), ku4 = du(z + h * kz3, t + h);
  z += h / 6.0 * (kz1 + 2.0 * kz2 + 2.0 * kz3 + kz4);
  u += h / 6.0 * (ku1 + 2.0 * ku2 + 2.0 * ku3 + ku4);
}

/// Orders (z, u) by z ascending; ~linear when the order is (nearly) unchanged.
void insertion_sort(std::vector<double>& z, std::vector<double>& u) {
  for (std::size_t i = 1; i < z.size(); ++i) {
    const double zi = z[i], ui = u[i];
    std::size_t j = i;
    while (j > 0 && z[j - 1] > zi) {
      z[j] = z[j - 1];
      u[j] = u[j - 1];
      --j;
    }
    z[j] = zi;
    u[j] = ui;
  }
}

void check_request(const SheetModelRequest& r) {
  const std::string where = "sheet model";
  auto positive = [](double x) { return std::isfinite(x) && x > 0.0; };
  require(positive(r.charge_per_area_C_m2), where, "charge_per_area_C_m2 must be positive and finite");
  require(positive(r.sigma_t_s), where, "sigma_t_s must be positive and finite");
  require(positive(r.cut_sigmas), where, "cut_sigmas must be positive and finite");
  require(std::isfinite(r.kinetic_energy_eV) && r.kinetic_energy_eV >= 0.0, where,
          "kinetic_energy_eV must be finite and not negative");
  require(r.sheets > 0, where, "sheets must be positive");
  require(positive(r.dt_s), where, "dt_s must be positive and finite");
  require(positive(r.z_escape_m), where, "z_escape_m must be positive and finite");
  require(positive(r.t_max_s), where, "t_max_s must be positive and finite");
  require(r.t_max_s / r.dt_s < 1e12, where, "t_max_s / dt_s must be below 1e12 steps");
}

void throw_not_finite(double e, double z, double t) {
  std::ostringstream os;
  os << "sheet model: the applied field is not finite (" << e << " V/m) at z = " << z << " m, t = " << t << " s";
  throw NumericalError(os.str());
}

SheetModelResult run(const SheetModelRequest& request, const BatchField& field) {
  const std::size_t n = request.sheets;
  const double dt = request.dt_s;

  std::vector<double> t_emit(n);
  for (std::size_t i = 0; i < n; ++i)
    t_emit[i] = request.sigma_t_s *
                truncated_normal_quantile((static_cast<double>(i) + 0.5) / static_cast<double>(n), request.cut_sigmas);
  const double gamma0 = 1.0 + request.kinetic_energy_eV / constants::m_e_c2_eV;
  const double u_normal = 0.5 * std::sqrt((gamma0 - 1.0) * (gamma0 + 1.0));
  const double e_sheet = request.charge_per_area_C_m2 / static_cast<double>(n) / eps0;  // V/m per sheet

  SheetModelResult res;
  res.first_emission_s = t_emit.front();
  res.last_emission_s = t_emit.back();
  const double t0 = t_emit.front();
  const auto max_steps = static_cast<std::size_t>(std::ceil(request.t_max_s / dt));

  Sheets act;  // in flight, ordered by z
  std::vector<double> fresh_z, fresh_u, next_z, next_u;
  act.z.reserve(n);
  act.u.reserve(n);
  next_z.reserve(n);
  next_u.reserve(n);
  std::size_t emitted = 0, escaped = 0, returned = 0, step = 0;
  for (;; ++step) {
    if (emitted == n && act.size() == 0) break;
    const double t = t0 + static_cast<double>(step) * dt;
    const double t_end = t0 + static_cast<double>(step + 1) * dt;
    if (step >= max_steps) {
      std::ostringstream os;
      os << "sheet model: the time limit t_max_s = " << request.t_max_s
         << " s after the first emission was reached with " << act.size()
         << " sheets still between the cathode and z_escape_m = " << request.z_escape_m << " m";
      if (act.size() > 0) os << " (from z = " << act.z.front() << " to " << act.z.back() << " m)";
      os << " and " << (n - emitted) << " not yet emitted; raise t_max_s";
      throw NumericalError(os.str());
    }
    const std::size_t n_active = act.size();

    // The surface field (below every sheet: the applied field plus sigma_present / eps0) during emission.
    if (t <= res.last_emission_s) {
      const double z_surface = 0.0;
      double e_applied = 0.0;
      field(t, &z_surface, &e_applied, 1);
      const double e_surface = e_applied + static_cast<double>(n_active + escaped) * e_sheet;
      if (e_surface >= 0.0 && std::isnan(res.limited_since_s)) res.limited_since_s = t;
      if (e_surface > res.peak_surface_field_V_m) {
        res.peak_surface_field_V_m = e_surface;
        res.peak_surface_field_time_s = t;
      }
    }

    // The sheets in flight, each with the field of the sheets above it at the step start.
    act.resize_buffers();
    for (std::size_t p = 0; p < n_active; ++p)
      act.e_sc[p] = (static_cast<double>(n_active - 1 - p + escaped) + 0.5) * e_sheet;
    rk4_all(field, t, dt, act);
    // The sheets emitted in [t, t_end): from z = 0 at their emission time, below everything emitted before them.
    fresh_z.clear();
    fresh_u.clear();
    while (emitted < n && t_emit[emitted] < t_end) {
      double z = 0.0, u = u_normal;
      const double above = static_cast<double>(n_active + escaped + fresh_z.size()) + 0.5;
      rk4_one(field, above * e_sheet, t_emit[emitted], t_end - t_emit[emitted], z, u);
      fresh_z.push_back(z);
      fresh_u.push_back(u);
      ++emitted;
    }

    // Returned below the cathode, escaped above z_escape_m, or still in flight (the latest emitted first: they are
    // the lowest, so the insertion sort stays ~linear).
    next_z.clear();
    next_u.clear();
    auto classify = [&](double z, double u) {
      if (!std::isfinite(z) || !std::isfinite(u)) throw NumericalError("sheet model: a sheet's state is not finite");
      if (z < 0.0) {
        ++returned;
        res.last_return_s = t_end;
      } else if (z >= request.z_escape_m) {
        ++escaped;
      } else {
        next_z.push_back(z);
        next_u.push_back(u);
      }
    };
    for (std::size_t k = fresh_z.size(); k-- > 0;) classify(fresh_z[k], fresh_u[k]);
    for (std::size_t p = 0; p < n_active; ++p) classify(act.z[p], act.u[p]);
    insertion_sort(next_z, next_u);
    std::swap(act.z, next_z);
    std::swap(act.u, next_u);
  }

  res.steps = step;
  res.end_time_s = t0 + static_cast<double>(step) * dt;
  res.returned_sheets = returned;
  res.returned_fraction = static_cast<double>(returned) / static_cast<double>(n);
  res.returned_charge_per_area_C_m2 = res.returned_fraction * request.charge_per_area_C_m2;
  res.escaped_charge_per_area_C_m2 =
      static_cast<double>(escaped) / static_cast<double>(n) * request.charge_per_area_C_m2;
  return res;
}

template <class>
inline constexpr bool always_false = false;

/// The on-axis Ez of a beamline's elements as a batch at one time: the terms of Beamline::field(0, 0, z, t).E.z()
/// in the same order and arithmetic (RFCavity: E0 cos(omega t + phase) f(z - z0); UniformField: its E_z inside its
/// range; solenoids: none, they are static magnets).
class BeamlineAxisField {
 public:
  explicit BeamlineAxisField(const fieldmaps::Beamline& b) : beamline_(b) {}
  void operator()(double t, const double* z, double* ez, std::size_t n) const {
    double z_lo = std::numeric_limits<double>::infinity(), z_hi = -z_lo;
    for (std::size_t i = 0; i < n; ++i) {
      ez[i] = 0.0;
      z_lo = std::min(z_lo, z[i]);
      z_hi = std::max(z_hi, z[i]);
    }
    for (const fieldmaps::Element& e : beamline_.elements) {
      std::visit(
          [&](const auto& el) {
            using T = std::decay_t<decltype(el)>;
            if (!(z_hi >= el.z_min() && z_lo <= el.z_max())) return;  // no point of the batch in its range
            if constexpr (std::is_same_v<T, fieldmaps::RFCavity>) {
              const double w = 2.0 * constants::pi * el.frequency_Hz;
              const double amplitude = el.peak_field_V_per_m * std::cos(w * t + el.phase_rad);
              for (std::size_t i = 0; i < n; ++i) {
                if (!(z[i] >= el.z_min() && z[i] <= el.z_max())) continue;
                const double zl = z[i] - el.z_origin_m;
                if (zl < el.profile.z_min() || zl > el.profile.z_max()) continue;
                ez[i] += amplitude * el.profile.eval(zl).f;
              }
            } else if constexpr (std::is_same_v<T, fieldmaps::UniformField>) {
              for (std::size_t i = 0; i < n; ++i)
                if (z[i] >= el.z_min() && z[i] <= el.z_max()) ez[i] += el.E_V_per_m.z();
            } else if constexpr (std::is_same_v<T, fieldmaps::Solenoid> ||
                                 std::is_same_v<T, fieldmaps::BuckedSolenoid>) {
              // Static magnetic fields only.
            } else {
              static_assert(always_false<T>, "a new beamline element: say what its on-axis Ez is");
            }
          },
          e);
    }
    for (std::size_t i = 0; i < n; ++i)
      if (!std::isfinite(ez[i])) throw_not_finite(ez[i], z[i], t);
  }

 private:
  const fieldmaps::Beamline& beamline_;
};

}  // namespace

SheetModelResult sheet_model(const SheetModelRequest& request,
                             const std::function<double(double, double)>& applied_ez) {
  check_request(request);
  require(static_cast<bool>(applied_ez), "sheet model", "the applied field function is empty");
  return run(request, [&applied_ez](double t, const double* z, double* ez, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
      ez[i] = applied_ez(z[i], t);
      if (!std::isfinite(ez[i])) throw_not_finite(ez[i], z[i], t);
    }
  });
}

SheetModelResult sheet_model(const SheetModelRequest& request, const fieldmaps::Beamline& phased_beamline) {
  check_request(request);
  return run(request, BeamlineAxisField(phased_beamline));
}

double sheet_model_over_disc(const SheetModelRequest& request, const fieldmaps::Beamline& phased_beamline,
                             double radius_m, int rings) {
  check_request(request);
  require(std::isfinite(radius_m) && radius_m > 0.0, "sheet model", "the disc radius must be positive and finite");
  require(rings >= 1, "sheet model", "the number of rings must be at least 1");
  // The elements with an electric field where the sheets are (z below the escape height): in a photoinjector the gun.
  fieldmaps::Beamline near = phased_beamline;
  near.elements.clear();
  for (const fieldmaps::Element& e : phased_beamline.elements) {
    const bool electric =
        std::holds_alternative<fieldmaps::RFCavity>(e) || std::holds_alternative<fieldmaps::UniformField>(e);
    const double z_min = std::visit([](const auto& el) { return el.z_min(); }, e);
    if (electric && z_min <= request.z_escape_m) near.elements.push_back(e);
  }
  double mean = 0.0;
  for (int k = 0; k < rings; ++k) {
    const double r = radius_m * std::sqrt((k + 0.5) / rings);
    mean += sheet_model(request, [&](double z, double t) { return near.field(r, 0.0, z, t).E.z(); }).returned_fraction;
  }
  return mean / rings;
}

}  // namespace photoinj::physics
