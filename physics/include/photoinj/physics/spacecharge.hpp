#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Space charge: a 3-D Poisson solve in the bunch rest frame with open boundaries (Hockney's doubled grid, FFT
// convolution with the integrated Green's function, Qiang et al. PRST-AB 9, 044204 (2006)), plus the cathode's
// image charge. The tracker calls it on a schedule with a snapshot of the ensemble at one time t.
//
// PUBLIC CONTRACT used by the tracker: keep these names; add freely.

#include <cstddef>
#include <memory>
#include <string>

#include "photoinj/common/config.hpp"

namespace photoinj::physics {

struct SpaceChargeConfig {
  int nx = 32, ny = 32, nz = 32;        ///< grid cells in the rest frame
  bool image_charge = true;             ///< mirror bunch behind the cathode (z = 0)
  double image_charge_until_z_m = 0.1;  ///< image charge switched off once the bunch's mean z exceeds this, m
  int energy_bins = 1;                  ///< solve per energy bin when the spread demands it
  double interval_s = 0.0;              ///< solve interval for split kicks, s (0: tracker's default)
  /// Parses a [space_charge] table; unknown keys are errors.
  static SpaceChargeConfig parse(ConfigTable& table);
};

/// A snapshot of the ensemble at one lab time: structure of arrays, n entries each.
struct SpaceChargeInput {
  const double* x = nullptr;   ///< m
  const double* y = nullptr;   ///< m
  const double* z = nullptr;   ///< m
  const double* ux = nullptr;  ///< gamma * beta_x
  const double* uy = nullptr;  ///< gamma * beta_y
  const double* uz = nullptr;  ///< gamma * beta_z
  const double* charge_C = nullptr;          ///< macroparticle charge, C (electrons negative)
  const unsigned char* active = nullptr;     ///< 1: emitted and not lost; others neither source nor feel a field
  std::size_t n = 0;
};

/// Self-fields at each particle, lab frame: E in V/m, B in T. Arrays of n entries, written by solve().
struct SpaceChargeOutput {
  double* Ex = nullptr;
  double* Ey = nullptr;
  double* Ez = nullptr;
  double* Bx = nullptr;
  double* By = nullptr;
  double* Bz = nullptr;
};

class SpaceChargeSolver {
 public:
  explicit SpaceChargeSolver(const SpaceChargeConfig& config);
  ~SpaceChargeSolver();
  SpaceChargeSolver(const SpaceChargeSolver&) = delete;
  SpaceChargeSolver& operator=(const SpaceChargeSolver&) = delete;

  /// Fields of the whole ensemble (and its image while near the cathode) at every active particle; zero at
  /// inactive ones. Uses the OpenMP threads of the caller.
  void solve(const SpaceChargeInput& in, const SpaceChargeOutput& out);

  const SpaceChargeConfig& config() const;
  std::size_t solves() const;  ///< number of solve() calls so far

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace photoinj::physics
