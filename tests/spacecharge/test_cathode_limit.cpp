// SPDX-License-Identifier: GPL-3.0-or-later
// Space-charge-limited emission in the tracker against the independent 1-D sheet model (physics::sheet_model, which
// shares no code with the space-charge solver or the tracker).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "photoinj/common/units.hpp"
#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/physics/autophase.hpp"
#include "photoinj/physics/sheet_model.hpp"
#include "photoinj/physics/simulation.hpp"

namespace {

using namespace photoinj;

/// The fraction of the launched macroparticles returned to the cathode.
double returned_fraction(const physics::TrackResult& r, std::size_t launched) {
  const auto it = r.lost.find("cathode");
  return it == r.lost.end() ? 0.0 : static_cast<double>(it->second) / static_cast<double>(launched);
}

/// The sheet model on the axis and over a top-hat disc of radius R (four rings of equal area, each in the gun's field
/// at its radius; physics::sheet_model_over_disc), returned fractions.
struct SheetReference {
  double axis, disc;
};
SheetReference sheet_reference(const fieldmaps::Beamline& phased, double R, double Q) {
  physics::SheetModelRequest req;
  req.charge_per_area_C_m2 = Q / (constants::pi * R * R);
  req.sheets = 1000;  // 0.05 points from 4000 sheets at -30 .. -10 deg (measured); each ring costs ~1 s
  return {physics::sheet_model(req, phased).returned_fraction, physics::sheet_model_over_disc(req, phased, R, 4)};
}

physics::TrackSettings limit_settings(const char* laser, double Q, std::size_t n, double phase) {
  physics::TrackSettings ts;
  ts.laser = laser;
  ts.charge_C = Q;
  ts.particles = n;
  ts.phase_deg = phase;
  ts.screens = {"near@5cm"};
  return ts;
}

}  // namespace

// Physics: when the laser brings more charge than the gun's field can pull away, the field of the emitted charge and
// its image turns the field at the cathode around and the rest falls back. For a spot much wider than the distance
// the bunch moves while the laser is on (here a 20 mm disc against ~0.5 mm), the problem is one-dimensional at each
// radius and the sheet model is exact there: each sheet feels the applied field minus the charge in front of it over
// eps0 (Gauss's law with the image). Setting: FAST's gun, a 20 mm top-hat of 277.8 nC (sigma/eps0 = 25 MV/m, the
// charge per area of 1 nC on FAST's 1.2 mm spot), 3 ps, 0.55 eV, tracked to z = 5 cm (the returns happen within the
// first millimetre; the disc is scraped by the gun's irises further on). Phases where the limit bites: -30, -20,
// -10 deg from crest; on crest the sheet model returns nothing. Reference: the sheet model in the gun's field at
// each radius, averaged over four rings of equal area (the field is 6% weaker at the disc's edge than on the axis,
// which near the threshold matters: at -10 deg 15.0% over the disc against 11.7% on the axis; eight rings give the
// same to 0.05 points). Tolerance 2 percentage points: the finite disc's 3-D correction (its field at height d
// falls as 1 - d/sqrt(d^2 + R^2): ~2% of the field for the ~0.5 mm the bunch moves during emission; the field of
// the edge's charge spreads outward) and the grid's resolution of the edge (a band of about one transverse cell,
// 1.45 mm, returns less; 64^3 against 32^3 at 20000 particles: +0.9, +1.1, 0.0 points at -30, -20, -10 deg).
// Measured with 5000 macroparticles (docs/spacecharge.md): 66.1, 38.7, 15.5% against 64.8, 39.6, 15.0%.
TEST(CathodeLimit, WideDiscReturnsWhatTheSheetModelReturns) {
  const auto beamline = fieldmaps::make_fast_beamline();
  const double R = 20e-3, Q = 277.8e-9;
  const std::size_t n = 5000;
  for (double phase : {-30.0, -20.0, -10.0, 0.0}) {
    auto phased = beamline;
    physics::autophase(phased, phase, physics::TrackingConfig{}, 0.6);
    const auto [axis, sheet] = sheet_reference(phased, R, Q);
    const auto r = physics::simulate(beamline, limit_settings("tophat:r=20mm", Q, n, phase));
    const double tracked = returned_fraction(r, n);
    std::printf(
        "phase %+.0f deg: returned %.2f%% (tracker, %zu particles), %.2f%% (sheet model over the disc; on the "
        "axis %.2f%%)\n",
        phase, 100 * tracked, n, 100 * sheet, 100 * axis);
    if (phase == 0.0) {
      // On crest the cathode field stays accelerating, but only just: at least 1.94 MV/m on the axis at the end of
      // the emission, 0.35 MV/m at the disc's edge (sheet model with the field there). A macroparticle of this run
      // (56 pC; q / (eps0 h^2) = 3 MV/m on a 1.45 mm cell, shared by the four columns of its deposit) turns the field
      // under it by ~1 MV/m, and with its own image it leaves only where the margin exceeds about half of that:
      // where it does not, the rounding to whole macroparticles turns one back (measured: 4 of 5000, at r = 13 to
      // 18 mm; none of 20000). Two tenths of a per cent (10 macroparticles) bound that.
      EXPECT_EQ(sheet, 0.0);
      EXPECT_EQ(axis, 0.0);
      EXPECT_LE(tracked, 2e-3);
    } else {
      EXPECT_GT(sheet, 0.05);  // the limit bites
      EXPECT_NEAR(tracked, sheet, 0.02);
    }
  }
}

// Physics: the returned fraction is a property of the charge per area and the field, not of how many macroparticles
// carry the charge. Each cell column of the cathode lets charge out until the field of that charge and its image
// turns the field at the cathode around; the macroparticles must then feel their own image (the attraction of the
// electrons each stands for to each other's images), or the last one out of every column overshoots the limit by
// about half its charge and too little returns, by ~1/(particles per column) (before the own image was kept:
// 33.7% with 2000 particles and 37.5% with 8000 for the disc, 27.2% and 30.6% for FAST's spot). Setting: -20 deg
// from crest, the 20 mm disc of the test above and FAST's spot (tophat:r=1.2mm, 1 nC), 32^3. Reference: the same
// run with four times the macroparticles (8000 against 2000: ~3 and ~12 particles per transverse cell column).
// Tolerance 1 percentage point (measured: 38.85 against 38.79%, 32.05 against 31.51%; at 20000 particles 39.1 and
// 31.5%, docs/spacecharge.md).
TEST(CathodeLimit, ReturnedFractionDoesNotDependOnTheMacroparticleCount) {
  const auto beamline = fieldmaps::make_fast_beamline();
  struct Spot {
    const char* laser;
    double Q;
  };
  for (const Spot spot : {Spot{"tophat:r=20mm", 277.8e-9}, Spot{"tophat:r=1.2mm", 1e-9}}) {
    double f[2];
    const std::size_t ns[2] = {2000, 8000};
    for (int k = 0; k < 2; ++k)
      f[k] = returned_fraction(physics::simulate(beamline, limit_settings(spot.laser, spot.Q, ns[k], -20.0)), ns[k]);
    std::printf("%s, -20 deg: returned %.2f%% (2000 particles), %.2f%% (8000)\n", spot.laser, 100 * f[0], 100 * f[1]);
    EXPECT_GT(f[1], 0.25);  // the limit bites
    EXPECT_NEAR(f[0], f[1], 0.01) << spot.laser;
  }
}
