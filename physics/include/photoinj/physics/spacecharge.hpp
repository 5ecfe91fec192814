#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Space charge: a 3-D Poisson solve in the bunch rest frame with open boundaries (Hockney's doubled grid, FFT
// convolution with the integrated Green's function, Qiang et al. PRST-AB 9, 044204 (2006)), plus the cathode's
// image charge. The tracker calls it on a schedule with a snapshot of the ensemble at one time t.
//
// PUBLIC CONTRACT used by the tracker: keep these names; add freely.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "photoinj/common/config.hpp"

namespace photoinj::physics {

/// Low-pass filter of the gridded charge against the grid's particle noise, applied in Fourier space to the
/// Green's functions (so it costs nothing per solve). Per axis, with theta = k h the wavenumber times the spacing:
///  - none:        S = 1.
///  - binomial:    the (1, 2, 1)/4 stencil, S = cos^2(theta/2) = 1 - sin^2(theta/2): second-order smoothing, which
///                 widens every field feature by a variance of h^2/2 per pass.
///  - compensated: the binomial followed by its compensator (-1, 6, -1)/4 (Vay et al., J. Comput. Phys. 230, 5908
///                 (2011), eq. 28), S = 1 - sin^4(theta/2): flat to fourth order at low k, zero at the grid's
///                 Nyquist wavenumber, where the noise of a few particles per cell lives.
/// Off on a cathode-anchored grid (during emission): there the face field and the self-field subtraction are exact
/// for the unfiltered deposit, and the field at the cathode decides the emitted charge.
///  - lowpass:     S = 2^-(theta / theta_c)^8 with theta_c = pi * filter_cutoff: flat below the cutoff (to 1e-3 at
///                 half of it), gone above it.
enum class ChargeFilter { none, binomial, compensated, lowpass };

struct SpaceChargeConfig {
  int nx = 32, ny = 32, nz = 32;  ///< grid cells in the rest frame
  /// Cells along s while the grid is anchored at the cathode (emission and the first cells of flight); 0: 2 nz (at
  /// most 512). In the space-charge limit the face field that returns charge is decided in a thin layer that nz =
  /// 32 cells over the cathode-to-head span do not resolve: at -20 deg from crest ε_n at gun_exit is 5% high and β
  /// 8% low on them (docs/convergence.md, "The space-charge limit and the other gun cases").
  int nz_cathode = 0;
  /// The anchored grid's cells along s: nz_cathode, or 2 nz (at most 512) when it is 0.
  int anchored_nz() const { return nz_cathode > 0 ? nz_cathode : (2 * nz < 512 ? 2 * nz : 512); }
  bool image_charge = true;             ///< mirror bunch behind the cathode (z = 0)
  double image_charge_until_z_m = 0.1;  ///< image charge switched off once the bunch's mean z exceeds this, m
  int energy_bins = 1;                  ///< solve per energy bin when the spread demands it
  double interval_s = 0.0;              ///< fixed solve interval, s (0: the tracker's gamma^2 schedule)
  /// Grid spacing is kept (and the Green's function's FFT reused) while the bunch still fits and fills at least
  /// 1/(1+2 slack) of the grid; a new spacing is the bunch's extent times (1 + slack). 0: fit exactly every solve.
  double grid_slack = 0.05;
  /// Largest relative spread (gamma_max - gamma_min)/mean gamma held by one energy bin; more bins (up to
  /// energy_bins) are used when the spread is larger.
  double max_bin_spread = 0.02;
  ChargeFilter filter = ChargeFilter::none;  ///< low-pass of the gridded charge (see ChargeFilter)
  int filter_passes = 1;                     ///< times the filter is applied (its transfer function raised to this)
  double filter_cutoff = 0.5;                ///< lowpass: the half-power wavenumber, fraction of the grid's Nyquist
  bool filter_transverse = true;             ///< filter along x and y (key filter_axes = "xyz" | "xy" | "z")
  bool filter_longitudinal = true;           ///< filter along the rest-frame s
  /// Parses a [space_charge] table; unknown keys are errors.
  static SpaceChargeConfig parse(ConfigTable& table);
};

/// A snapshot of the ensemble at one lab time: structure of arrays, n entries each.
struct SpaceChargeInput {
  const double* x = nullptr;         ///< m
  const double* y = nullptr;         ///< m
  const double* z = nullptr;         ///< m
  const double* ux = nullptr;        ///< gamma * beta_x
  const double* uy = nullptr;        ///< gamma * beta_y
  const double* uz = nullptr;        ///< gamma * beta_z
  const double* charge_C = nullptr;  ///< macroparticle charge, C (electrons negative)
  /// 1: emitted and not lost (a source that feels the field); 2: a probe (feels the field, carries no charge: a
  /// particle about to be emitted; the grid is widened to cover it; near the cathode it also feels the image of its
  /// own charge, as it will once it is a source); others neither source nor feel a field.
  /// Null: all are 1.
  const unsigned char* active = nullptr;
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

/// What the last solve did (diagnostics for tests, benchmarks and --verbose).
struct SpaceChargeStats {
  std::size_t solves = 0;
  std::size_t green_computed = 0;   ///< Green's function FFTs computed (not taken from the cache), bunch only
  std::size_t image_solves = 0;     ///< solves that included the cathode's image
  int bins_used = 0;                ///< energy bins in the last solve
  double deposited_charge_C = 0.0;  ///< charge on the grids in the last solve (sum over bins), C
  // Wall time accumulated over all solves, s, by phase: deposit (grid choice, CIC deposit), Green's functions
  // (computing the bunch's when the spacing changes, the image's every image solve), FFT convolution, field
  // (centred differences, CIC interpolation, lab transform).
  double deposit_s = 0.0, green_s = 0.0, fft_s = 0.0, interpolate_s = 0.0;
};

/// The rest-frame grid of one energy bin: node (i, j, k) sits at (x0 + i hx, y0 + j hy, s0 + k hs) where
/// s = gamma_frame * z_lab is the boosted longitudinal coordinate.
struct SpaceChargeGrid {
  int nx = 0, ny = 0, nz = 0;
  double x0_m = 0, y0_m = 0, s0_m = 0;
  double hx_m = 0, hy_m = 0, hs_m = 0;
  double gamma_frame = 1.0;  ///< Lorentz factor of the frame, 1/sqrt(1 - beta_z^2)
  double beta_z = 0.0;       ///< frame velocity / c (mean uz / mean gamma of the bin)
};

/// The charge deposit of one bin, exposed for tests: integer charge quanta per node (exact sums, so the deposit is
/// identical for any thread count), charge_C[node] = quanta[node] / quanta_per_C. Index (i * ny + j) * nz + k.
struct SpaceChargeDeposit {
  SpaceChargeGrid grid;
  std::vector<std::int64_t> quanta;
  std::vector<double> charge_C;
  double quanta_per_C = 0.0;
  std::int64_t particle_quanta = 0;  ///< sum over particles of their rounded charge quanta
};

class SpaceChargeSolver {
 public:
  explicit SpaceChargeSolver(const SpaceChargeConfig& config);
  ~SpaceChargeSolver();
  SpaceChargeSolver(const SpaceChargeSolver&) = delete;
  SpaceChargeSolver& operator=(const SpaceChargeSolver&) = delete;

  /// Fields of the whole ensemble (and its image while near the cathode) at every active particle and probe; zero
  /// at the others. Uses the OpenMP threads of the caller.
  void solve(const SpaceChargeInput& in, const SpaceChargeOutput& out);

  const SpaceChargeConfig& config() const;
  std::size_t solves() const;  ///< number of solve() calls so far
  const SpaceChargeStats& stats() const;

  /// Deposits all active particles as one bin on the grid solve() would choose (tests and diagnostics).
  SpaceChargeDeposit deposit(const SpaceChargeInput& in) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace photoinj::physics
