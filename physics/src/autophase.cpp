// SPDX-License-Identifier: GPL-3.0-or-later
// Auto-phasing of the RF cavities with the reference particle (docs/tracker.md, "Auto-phasing").
#include "photoinj/physics/autophase.hpp"

#include <algorithm>
#include <cmath>

#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"
#include "photoinj/physics/emission.hpp"
#include "photoinj/physics/tracker.hpp"

namespace photoinj::physics {

namespace {

using constants::pi;

/// Wraps to (-pi, pi].
double wrap(double phi) {
  double w = std::remainder(phi, 2.0 * pi);
  if (w <= -pi) w += 2.0 * pi;
  return w;
}

}  // namespace

AutophaseResult autophase(fieldmaps::Beamline& beamline, double gun_phase_deg, const TrackingConfig& config,
                          double z_limit_m) {
  require(std::isfinite(gun_phase_deg), "phase", "must be finite");
  AutophaseResult result;
  std::vector<fieldmaps::RFCavity*> cavs = beamline.all<fieldmaps::RFCavity>();
  std::stable_sort(cavs.begin(), cavs.end(),
                   [](const fieldmaps::RFCavity* a, const fieldmaps::RFCavity* b) { return a->z_min() < b->z_min(); });
  if (cavs.empty()) return result;
  std::vector<fieldmaps::Screen> screens = beamline.screens;
  std::stable_sort(screens.begin(), screens.end(), [](const auto& a, const auto& b) { return a.z_m < b.z_m; });

  // The crest is where dE/dphi = 0, so the energy there is flat to second order: an integration error dE/E moves
  // the maximum by ~ sqrt(dE/E / c2) (c2 ~ 1.5e-4 per deg^2 for cos), i.e. 0.01 deg at rtol 1e-8, and the beam
  // downstream is sensitive to the gun phase at the percent-per-degree level. The coarse scan uses the tracking
  // tolerances; Brent's refinement and the reference between cavities use tolerances 1000 times tighter.
  TrackingConfig fine_cfg = config;
  fine_cfg.rtol = config.rtol * 1e-3;
  fine_cfg.atol_position_m = config.atol_position_m * 1e-3;
  fine_cfg.atol_momentum = config.atol_momentum * 1e-3;
  fine_cfg.group_size = 1;
  const Tracker coarse(beamline, config), tracker(beamline, fine_cfg);
  const Particle cathode_ref = reference_particle(config.emission);
  constexpr double c = constants::c_m_per_s;
  // A reference slower than c/10 on average is useless for phasing: give up on it early (bounded cost per trial).
  auto time_limit = [](const Particle& s, double z_to) { return s.t + 10.0 * std::max(0.0, z_to - s.z) / c + 1e-9; };
  auto track_to = [&](const Particle& s, double z_to, const std::string& name) {
    return tracker.track_one(s, {Plane{name, z_to}}, time_limit(s, z_to))[0];
  };

  fieldmaps::RFCavity* gun = nullptr;
  if (cavs.front()->z_min() <= 1e-9 && cavs.front()->z_max() > 0.0) gun = cavs.front();
  Particle s = cathode_ref;  // the reference at the start of the cavity being phased
  bool s_valid = true;
  double gun_crest = 0.0;

  for (std::size_t k = 0; k < cavs.size(); ++k) {
    fieldmaps::RFCavity& cav = *cavs[k];
    CavityPhase cp;
    cp.name = cav.name;
    cp.gun = (&cav == gun);
    if (cav.z_min() >= z_limit_m) {  // never reached by the tracked beam: left as it is
      cp.phase_rad = cav.phase_rad;
      result.cavities.push_back(cp);
      continue;
    }
    // Evaluation plane.
    const double mid = 0.5 * (cav.z_min() + cav.z_max());
    const double next_start = (k + 1 < cavs.size()) ? cavs[k + 1]->z_min() : std::numeric_limits<double>::infinity();
    cp.eval_z_m = cav.z_max();
    cp.eval_plane = cav.name + " end";
    for (const auto& sc : screens)
      if (sc.z_m >= mid && sc.z_m > 0.0) {
        if (sc.z_m <= next_start + 1e-12) {
          cp.eval_z_m = sc.z_m;
          cp.eval_plane = sc.name;
        }
        break;
      }
    // The reference at this cavity's start (its field is zero upstream, so the state does not depend on its phase).
    if (!cp.gun) {
      if (s_valid && s.z < cav.z_min()) {
        s = track_to(s, cav.z_min(), cav.name + " start");
        s_valid = s.alive();
      }
      if (!s_valid && gun) {
        // The reference does not get here at the requested gun phase: phase this cavity for a reference launched on
        // the gun's crest instead (the beam that does arrive is close to that one).
        const double keep = gun->phase_rad;
        gun->phase_rad = gun_crest;
        Particle f = track_to(cathode_ref, cav.z_min(), cav.name + " start");
        gun->phase_rad = keep;
        if (f.alive()) {
          s = f;
          s_valid = true;
        }
      }
    }
    const bool do_phase = cav.autophase && (cp.gun || s_valid);
    if (do_phase) {
      const Particle start = cp.gun ? cathode_ref : s;
      auto energy_with = [&](const Tracker& tr, double phi) {
        cav.phase_rad = phi;
        ++cp.evaluations;
        const Particle e = tr.track_one(start, {Plane{cp.eval_plane, cp.eval_z_m}}, time_limit(start, cp.eval_z_m))[0];
        return e.alive() ? e.kinetic_eV() : -1.0;
      };
      auto energy = [&](double phi) { return energy_with(tracker, phi); };
      const int n = config.phase_scan_points;
      int best = -1;
      double best_e = -1.0;
      for (int j = 0; j < n; ++j) {
        const double phi = -pi + 2.0 * pi * j / n;
        const double e = energy_with(coarse, phi);
        if (e > best_e) {
          best_e = e;
          best = j;
        }
      }
      if (best < 0 || best_e <= 0.0)
        throw NumericalError("auto-phasing of '" + cav.name + "': the reference particle reaches " + cp.eval_plane +
                             " (z = " + std::to_string(cp.eval_z_m) + " m) at no phase");
      const double h = 2.0 * pi / n;
      const double phi0 = -pi + 2.0 * pi * best / n;
      double e_brent = 0.0;
      double phi = brent_maximize(energy, phi0 - h, phi0 + h, deg_to_rad(config.phase_tolerance_deg), &e_brent);
      const double e_grid = energy(phi0);  // the grid's best, re-evaluated with the fine tolerances
      if (!(e_brent >= e_grid)) {
        phi = phi0;
        e_brent = e_grid;
      }
      // Polish. Near its flat top the energy is its maximum less E (dphi)^2 / 2, and the integration's error
      // (~1e-9 of E at the default tolerances, changing in steps as the step sequence does) makes every phase within
      // sqrt(2e-9) rad (~3e-3 deg) of the crest look alike: Brent's tolerance is below that floor, and what it
      // returns moves by ~3e-3 deg with the tolerances or the rounding of the fields. The vertex of the parabola
      // through the energies at phi and phi +- d (d = 0.1 deg) is far less sensitive: an error e in the energies
      // moves it by ~e / (E d) (~2e-5 deg), and the curve's asymmetry biases it by ~d^2 / 2 (~1e-4 deg).
      {
        const double d = deg_to_rad(0.1);
        const double em = energy(phi - d), ep = energy(phi + d);
        const double curvature = 2.0 * e_brent - em - ep;
        if (em > 0.0 && ep > 0.0 && curvature > 0.0) {
          const double shift = 0.5 * d * (ep - em) / curvature;
          if (std::abs(shift) < d) {
            phi += shift;
            e_brent = energy(phi);
          }
        }
      }
      cp.crest_rad = wrap(phi);
      cp.crest_energy_MeV = e_brent * 1e-6;
      cp.autophased = true;
      double set = cp.crest_rad + cav.crest_offset_rad;
      if (cp.gun) set += deg_to_rad(gun_phase_deg);
      cav.phase_rad = wrap(set);
    } else {
      // Not auto-phased: the beamline's phase is taken as the crest; the gun still gets the requested offset.
      cp.crest_rad = wrap(cav.phase_rad);
      if (cp.gun) cav.phase_rad = wrap(cav.phase_rad + deg_to_rad(gun_phase_deg));
    }
    cp.phase_rad = cav.phase_rad;
    if (cp.gun) {
      result.has_gun = true;
      result.gun_crest_rad = gun_crest = cp.crest_rad;
      s = cathode_ref;
      s_valid = true;
    }
    result.cavities.push_back(cp);
  }
  return result;
}

AutophaseResult autophase(fieldmaps::Beamline& beamline, double gun_phase_deg) {
  return autophase(beamline, gun_phase_deg, TrackingConfig::from_beamline(beamline));
}

}  // namespace photoinj::physics
