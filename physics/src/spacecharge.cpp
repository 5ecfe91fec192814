// SPDX-License-Identifier: GPL-3.0-or-later
// Space charge by a quasi-static 3-D Poisson solve in the bunch rest frame (method and sources: docs/spacecharge.md).
//
// For each energy bin (one unless the energy spread demands more):
//  1. Frame: beta_f = sum(|q| uz) / sum(|q| gamma) of the bin (velocity of its centre of energy), gamma_f = 1/sqrt(1 -
//     beta_f^2). At one lab time the rest-frame longitudinal coordinate is s = gamma_f z (Lorentz contraction).
//  2. Grid over all active particles in (x, y, s), following the bunch; nx * ny * nz nodes with one empty cell of
//     margin on each side (so the centred differences of step 5 never reach outside the grid).
//  3. Deposit (cloud in cell, CIC) of the bin's charge in integer quanta: integer sums are exact, so the charge is
//     conserved exactly and the deposit is identical for any thread count and any order.
//  4. Potential phi' = (1/4 pi eps0) Gbar * q by FFT convolution on Hockney's doubled grid with the integrated
//     Green's function Gbar (spacecharge_green.cpp); its FFT is cached while the spacing is unchanged.
//  5. E' = -grad phi' by centred differences at the nodes; CIC interpolation back to every active particle.
//  6. Lab frame: E_perp = gamma_f E'_perp, E_z = E'_z, B = v x E / c^2 with v the bin's mean velocity.
// The cathode's image (the mirror bunch of opposite charge at -z moving with (vx, vy, -vz)) while the mean z of
// the bunch is below image_charge_until_z_m: the image grid is the mirror of the bunch grid, so the image potential
// at the bunch nodes is a convolution with the Green's function shifted by the distance between the two grids
// (IMPACT-T's approach, Qiang et al. 2006); its charge spectrum follows from the bunch's by a phase and a
// conjugation (no second deposit or forward FFT).

#include "photoinj/physics/spacecharge.hpp"

#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <complex>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"
#include "spacecharge_detail.hpp"

namespace photoinj::physics {

namespace {

constexpr double kCoulomb = 1.0 / (4.0 * constants::pi * constants::epsilon0_F_per_m);  // V m / C
constexpr double kC = constants::c_m_per_s;
/// Total |charge| of a bin maps to 2^52 quanta: one quantum is 2e-16 of the bin's charge, and integer sums of up
/// to 2^63 cannot overflow.
constexpr double kQuantaTotal = 4503599627370496.0;  // 2^52

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

struct Frame {
  double gamma = 1.0, beta_z = 0.0;   // boost along z
  double beta_x = 0.0, beta_y = 0.0;  // mean transverse velocity / c (for B only)
};

/// Cell index and fraction along one axis. Every active particle lies within nodes 1 .. n-2 by construction of the
/// grid; the clamp only absorbs rounding at the extremes, so that the outermost nodes never receive charge.
inline void locate(double u, double u0, double h, int n, int& i, double& t) {
  const double f = (u - u0) / h;
  int k = static_cast<int>(std::floor(f));
  k = std::clamp(k, 1, n - 3);
  i = k;
  t = std::clamp(f - k, 0.0, 1.0);
}

struct Cic {
  std::size_t base;  // index of node (i, j, k)
  double w[8];       // weights, order (di, dj, dk) = 000, 001, 010, 011, 100, 101, 110, 111
};

inline Cic cic(const SpaceChargeGrid& g, double x, double y, double s) {
  int i, j, k;
  double tx, ty, tz;
  locate(x, g.x0_m, g.hx_m, g.nx, i, tx);
  locate(y, g.y0_m, g.hy_m, g.ny, j, ty);
  locate(s, g.s0_m, g.hs_m, g.nz, k, tz);
  Cic c;
  c.base = (static_cast<std::size_t>(i) * g.ny + j) * g.nz + k;
  const double wx[2] = {1.0 - tx, tx}, wy[2] = {1.0 - ty, ty}, wz[2] = {1.0 - tz, tz};
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b)
      for (int d = 0; d < 2; ++d) c.w[a * 4 + b * 2 + d] = wx[a] * wy[b] * wz[d];
  return c;
}

inline std::size_t offset(const SpaceChargeGrid& g, int corner) {
  const int a = corner >> 2, b = (corner >> 1) & 1, d = corner & 1;
  return (static_cast<std::size_t>(a) * g.ny + b) * g.nz + d;
}

inline double gamma_of(const SpaceChargeInput& in, std::size_t p) {
  return std::sqrt(1.0 + in.ux[p] * in.ux[p] + in.uy[p] * in.uy[p] + in.uz[p] * in.uz[p]);
}

/// Frame of a set of particles: beta_z = sum(|q| uz) / sum(|q| gamma), the velocity of the centre of energy of the
/// charge (particles without charge, e.g. probes, do not move the frame).
Frame frame_of(const SpaceChargeInput& in, const std::vector<std::size_t>& members) {
  double su[3] = {0, 0, 0}, sg = 0;
  for (std::size_t p : members) {
    const double w = std::abs(in.charge_C[p]);
    su[0] += w * in.ux[p];
    su[1] += w * in.uy[p];
    su[2] += w * in.uz[p];
    sg += w * gamma_of(in, p);
  }
  Frame f;
  if (sg <= 0) return f;
  f.beta_x = su[0] / sg;
  f.beta_y = su[1] / sg;
  f.beta_z = su[2] / sg;
  const double b2 = std::min(f.beta_z * f.beta_z, 1.0 - 1e-15);
  f.gamma = 1.0 / std::sqrt(1.0 - b2);
  return f;
}

/// Extents of all active particles in (x, y, s = gamma z); a degenerate extent is widened to a floor (1e-3 of the
/// largest extent, at least 1 nm) so that the grid has a finite spacing.
std::array<double, 6> extents(const SpaceChargeInput& in, const std::vector<std::size_t>& active, double gamma) {
  const double inf = std::numeric_limits<double>::infinity();
  double lo[3] = {inf, inf, inf}, hi[3] = {-inf, -inf, -inf};
  for (std::size_t p : active) {
    const double u[3] = {in.x[p], in.y[p], gamma * in.z[p]};
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], u[a]);
      hi[a] = std::max(hi[a], u[a]);
    }
  }
  const double largest = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
  const double floor_m = std::max(1e-3 * largest, 1e-9);
  std::array<double, 6> e{};
  for (int a = 0; a < 3; ++a) {
    double c = 0.5 * (lo[a] + hi[a]), w = std::max(hi[a] - lo[a], floor_m);
    e[2 * a] = c;
    e[2 * a + 1] = w;
  }
  return e;
}

/// Grid for given extents and spacings: bunch centred, so one empty cell of margin on each side; or, anchored at the
/// cathode, with the plane s = 0 on the face midway between nodes 0 and 1 (see solve(), "cathode-anchored grid").
SpaceChargeGrid make_grid(const SpaceChargeConfig& cfg, int nz, const std::array<double, 6>& e, const double h[3],
                          const Frame& f, bool anchored = false) {
  SpaceChargeGrid g;
  g.nx = cfg.nx;
  g.ny = cfg.ny;
  g.nz = nz;
  g.hx_m = h[0];
  g.hy_m = h[1];
  g.hs_m = h[2];
  g.x0_m = e[0] - 0.5 * (g.nx - 1) * h[0];
  g.y0_m = e[2] - 0.5 * (g.ny - 1) * h[1];
  g.s0_m = anchored ? -0.5 * h[2] : e[4] - 0.5 * (g.nz - 1) * h[2];
  g.gamma_frame = f.gamma;
  g.beta_z = f.beta_z;
  return g;
}

/// Spacing that fits the extents exactly in n - 3 cells (nodes 1 .. n-2).
void fitting_spacing(const SpaceChargeConfig& cfg, const std::array<double, 6>& e, double h[3]) {
  const int n[3] = {cfg.nx, cfg.ny, cfg.nz};
  for (int a = 0; a < 3; ++a) h[a] = e[2 * a + 1] / (n[a] - 3);
}

/// Rounds half away from zero (inline; |v| < 2^62 here).
inline std::int64_t round_to_int(double v) { return static_cast<std::int64_t>(v + (v >= 0 ? 0.5 : -0.5)); }

/// CIC deposit in integer quanta; per-thread grids summed (integer addition is exact, hence order-independent).
void deposit_quanta(const SpaceChargeInput& in, const std::vector<std::size_t>& members, const SpaceChargeGrid& g,
                    double quanta_per_C, std::vector<std::vector<std::int64_t>>& thread_grids,
                    std::vector<std::int64_t>& quanta, std::int64_t& particle_quanta, std::vector<double>& charge) {
  const std::size_t nodes = static_cast<std::size_t>(g.nx) * g.ny * g.nz;
  const int nthreads = omp_get_max_threads();
  if (static_cast<int>(thread_grids.size()) < nthreads) thread_grids.resize(static_cast<std::size_t>(nthreads));
  for (int t = 0; t < nthreads; ++t) thread_grids[static_cast<std::size_t>(t)].assign(nodes, 0);
  quanta.assign(nodes, 0);
  const long m = static_cast<long>(members.size());
  const long nn = static_cast<long>(nodes);
  charge.resize(nodes);
  const double inv_q = 1.0 / quanta_per_C;
  std::int64_t total = 0;
#pragma omp parallel reduction(+ : total)
  {
    std::int64_t* grid = thread_grids[static_cast<std::size_t>(omp_get_thread_num())].data();
#pragma omp for schedule(static)
    for (long q = 0; q < m; ++q) {
      const std::size_t p = members[static_cast<std::size_t>(q)];
      const Cic c = cic(g, in.x[p], in.y[p], g.gamma_frame * in.z[p]);
      const std::int64_t Q = round_to_int(in.charge_C[p] * quanta_per_C);
      std::int64_t given = 0;
      for (int corner = 0; corner < 7; ++corner) {
        const std::int64_t part = round_to_int(static_cast<double>(Q) * c.w[corner]);
        grid[c.base + offset(g, corner)] += part;
        given += part;
      }
      grid[c.base + offset(g, 7)] += Q - given;  // the eight parts sum to Q exactly
      total += Q;
    }
    // (implicit barrier) Sum of the threads' grids: integer, so exact in any order.
#pragma omp for schedule(static)
    for (long i = 0; i < nn; ++i) {
      std::int64_t s = 0;
      for (int t = 0; t < nthreads; ++t) s += thread_grids[static_cast<std::size_t>(t)][static_cast<std::size_t>(i)];
      quanta[static_cast<std::size_t>(i)] = s;
      charge[static_cast<std::size_t>(i)] = static_cast<double>(s) * inv_q;  // node charge, C
    }
  }
  particle_quanta = total;
}

double total_abs_charge(const SpaceChargeInput& in, const std::vector<std::size_t>& members) {
  double s = 0;
  for (std::size_t p : members) s += std::abs(in.charge_C[p]);
  return s;
}

// --- The cathode-anchored grid (see solve()) -------------------------------------------------------------------

/// On an anchored grid, the macroparticle's own fields are handled for cells starting at a node layer up to this one
/// (see solve(), "own fields near the cathode"): a source's own deposit is subtracted (on the regular grid away from
/// the face it vanishes by symmetry), a probe is given its own image. The own image's pull falls as 1/(2 s)^2,
/// negligible
/// (< 1e-3 of the first cell's) beyond a few cells.
constexpr int kSelfLayers = 4;

/// The own image is kept once the grid's transverse spacing is the bunch's: from one source per ten cell columns of
/// the bunch's transverse extent on. Before that (the first few dozen sources of an emission) it is subtracted with
/// the own deposit: the grid then fits a handful of particles, and the first one alone fits a grid of nanometre
/// cells, where its own image would be ~1e18 V/m.
constexpr double kOwnImageFromPerColumn = 0.1;

/// The field E' = -grad(pot) at a target from the potential `pot(node)` by centred differences at the nodes of its
/// cell, with CIC weights. With near_face (a target between the cathode face and node 1, all weight on node 1), the
/// field is w_face * (the face's) + (1 - w_face) * (node 1's): at the face, E_z = -(pot_1 - pot_0)/hs + corr(column)
/// (the difference across the face and the correction to the exact face field, CathodeFace::face_kernel) and E_x,
/// E_y the mean of nodes 0 and 1 (zero for bunch plus image: the total potential is odd about the plane, the
/// conductor's tangential field vanishes). A probe on the cathode (s = 0) feels the face field.
template <class Pot, class Corr>
inline void field_at(const SpaceChargeGrid& g, const Cic& c, double w_face, const Pot& pot, const Corr& corr,
                     double* acc, bool near_face) {
  const std::size_t sx = static_cast<std::size_t>(g.ny) * g.nz, sy = static_cast<std::size_t>(g.nz), sz = 1;
  const double ix2 = -0.5 / g.hx_m, iy2 = -0.5 / g.hy_m, iz2 = -0.5 / g.hs_m;
  auto node = [&](std::size_t id, double w, double* out) {
    out[0] += w * ((pot(id + sx) - pot(id - sx)) * ix2);
    out[1] += w * ((pot(id + sy) - pot(id - sy)) * iy2);
    out[2] += w * ((pot(id + sz) - pot(id - sz)) * iz2);
  };
  if (!near_face) {
    for (int corner = 0; corner < 8; ++corner) node(c.base + offset(g, corner), c.w[corner], acc);
    return;
  }
  for (int corner = 0; corner < 8; corner += 2) {  // the corners on node 1 (dk = 0); the dk = 1 weights are 0
    const std::size_t id1 = c.base + offset(g, corner), id0 = id1 - sz;
    const double w = c.w[corner] + c.w[corner + 1];
    double at1[3] = {0, 0, 0};
    node(id1, 1.0, at1);
    const double at_face[3] = {0.5 * (at1[0] + (pot(id0 + sx) - pot(id0 - sx)) * ix2),
                               0.5 * (at1[1] + (pot(id0 + sy) - pot(id0 - sy)) * iy2),
                               -(pot(id1) - pot(id0)) / g.hs_m + corr(id1 / sy)};
    for (int k = 0; k < 3; ++k) acc[k] += w * ((1.0 - w_face) * at1[k] + w_face * at_face[k]);
  }
}

/// Per column (i, j) of an anchored grid, the correction of the face's E_z: sum over the charge of node layers
/// 1 .. kLayers and transverse offsets up to kReach of CathodeFace::face_kernel (V/m).
void face_correction(const SpaceChargeGrid& g, const sc_detail::CathodeFace& face, const std::vector<double>& rho,
                     std::vector<double>& corr) {
  using CF = sc_detail::CathodeFace;
  corr.assign(static_cast<std::size_t>(g.nx) * g.ny, 0.0);
  for (int i = 0; i < g.nx; ++i)
    for (int j = 0; j < g.ny; ++j) {
      double e = 0.0;
      for (int di = -CF::kReach; di <= CF::kReach; ++di)
        for (int dj = -CF::kReach; dj <= CF::kReach; ++dj) {
          const int ib = i + di, jb = j + dj;
          if (ib < 0 || jb < 0 || ib >= g.nx || jb >= g.ny) continue;
          for (int k = 1; k <= CF::kLayers && k < g.nz; ++k)
            e += face.face_kernel(di, dj, k) * rho[(static_cast<std::size_t>(ib) * g.ny + jb) * g.nz + k];
        }
      corr[static_cast<std::size_t>(i) * g.ny + j] = e;
    }
}

/// The field that a source's own deposit (unit charge on the 8 nodes of its cell with the weights `ws`) and that
/// deposit's image produce through the interpolation at the target `t` (weights t.w): sb (bunch) and si (image), V/m
/// per C. With ws = t.w this is the macroparticle's own field: the bunch part is an artefact of the grid near the face
/// (the forces among the electrons one macroparticle stands for cancel), the image part is physical (their attraction
/// to each other's images). It is bilinear in (t.w, ws): SelfFieldTable tabulates it once per spacing.
void self_field_reference(const SpaceChargeGrid& g, const sc_detail::CathodeFace& face, const Cic& t, const double* ws,
                          double w_face, bool near_face, double* sb, double* si) {
  using CF = sc_detail::CathodeFace;
  const std::size_t syz = static_cast<std::size_t>(g.ny) * g.nz;
  auto ijk = [&](std::size_t id, int& i, int& j, int& k) {
    i = static_cast<int>(id / syz);
    j = static_cast<int>((id / static_cast<std::size_t>(g.nz)) % static_cast<std::size_t>(g.ny));
    k = static_cast<int>(id % static_cast<std::size_t>(g.nz));
  };
  int own_i[8], own_j[8], own_k[8];
  for (int corner = 0; corner < 8; ++corner)
    ijk(t.base + offset(g, corner), own_i[corner], own_j[corner], own_k[corner]);
  auto bunch = [&](std::size_t id) {
    int i, j, k;
    ijk(id, i, j, k);
    double v = 0.0;
    for (int b = 0; b < 8; ++b)
      if (ws[b] != 0.0) v += ws[b] * face.bunch_potential(i - own_i[b], j - own_j[b], k - own_k[b]);
    return v;
  };
  auto image = [&](std::size_t id) {
    int i, j, k;
    ijk(id, i, j, k);
    double v = 0.0;
    for (int b = 0; b < 8; ++b)
      if (ws[b] != 0.0) v += ws[b] * face.image_potential(i - own_i[b], j - own_j[b], k + own_k[b]);
    return v;
  };
  auto corr = [&](std::size_t col) {
    const int i = static_cast<int>(col / static_cast<std::size_t>(g.ny)), j = static_cast<int>(col % g.ny);
    double e = 0.0;
    for (int b = 0; b < 8; ++b)
      if (ws[b] != 0.0 && own_k[b] >= 1 && own_k[b] <= CF::kLayers && std::abs(i - own_i[b]) <= CF::kReach &&
          std::abs(j - own_j[b]) <= CF::kReach)
        e += ws[b] * face.face_kernel(own_i[b] - i, own_j[b] - j, own_k[b]);
    return e;
  };
  for (int k = 0; k < 3; ++k) sb[k] = si[k] = 0.0;
  field_at(g, t, w_face, bunch, corr, sb, near_face);
  field_at(
      g, t, w_face, image, [](std::size_t) { return 0.0; }, si, near_face);
}

/// The own field of a macroparticle near the cathode (self_field_reference with ws = t.w) as bilinear forms of its CIC
/// weights, tabulated once per spacing: E_self = q sum_ab w_a w_b M[a][b] per component. The bunch part is
/// translation invariant; the image part depends on the source's node layer k (1 .. kSelfLayers; locate() never
/// gives 0); between the face and node 1 (layer 1, all weight on dk = 0) the field is linear in w_face, so two forms
/// (w_face = 0 and 1) give it. Exact up to rounding, and 192 multiply-adds per part instead of the reference's ~800
/// kernel lookups.
class SelfFieldTable {
 public:
  using Form = std::array<double, 3 * 64>;  // [component][a][b]
  SelfFieldTable(const SpaceChargeGrid& g, const sc_detail::CathodeFace& face) {
    const int i0 = g.nx / 2, j0 = g.ny / 2;
    auto tabulate = [&](int layer, double w_face, bool near_face, Form& fb, Form& fi) {
      Cic t;
      t.base = (static_cast<std::size_t>(i0) * g.ny + j0) * g.nz + static_cast<std::size_t>(layer);
      for (int a = 0; a < 8; ++a) {
        for (int c = 0; c < 8; ++c) t.w[c] = c == a ? 1.0 : 0.0;
        for (int b = 0; b < 8; ++b) {
          double ws[8] = {0, 0, 0, 0, 0, 0, 0, 0};
          ws[b] = 1.0;
          double sb[3], si[3];
          self_field_reference(g, face, t, ws, w_face, near_face, sb, si);
          for (int k = 0; k < 3; ++k) {
            fb[static_cast<std::size_t>(k * 64 + a * 8 + b)] = sb[k];
            fi[static_cast<std::size_t>(k * 64 + a * 8 + b)] = si[k];
          }
        }
      }
    };
    tabulate(1, 0.0, true, near_bunch_[0], near_image_[0]);
    tabulate(1, 1.0, true, near_bunch_[1], near_image_[1]);
    Form unused;
    tabulate(1, 0.0, false, bunch_, image_[1]);
    for (int layer = 2; layer <= kSelfLayers; ++layer)
      tabulate(layer, 0.0, false, unused, image_[static_cast<std::size_t>(layer)]);
  }
  /// Subtracts the field of the own deposit of charge q at c from E (the bunch's field at that source).
  void subtract_own_deposit(const Cic& c, double q, double w_face, bool near_face, double* E) const {
    if (near_face) {
      subtract_form(near_bunch_[0], c.w, q * (1.0 - w_face), E);
      subtract_form(near_bunch_[1], c.w, q * w_face, E);
      return;
    }
    subtract_form(bunch_, c.w, q, E);
  }
  /// Adds the field that the image of charge q deposited at c (its layer `layer` = c.base's node layer) would give
  /// there to Ei (a probe's image field: the own image it feels once it is a source).
  void add_own_image(const Cic& c, int layer, double q, double w_face, bool near_face, double* Ei) const {
    if (near_face) {
      subtract_form(near_image_[0], c.w, -q * (1.0 - w_face), Ei);
      subtract_form(near_image_[1], c.w, -q * w_face, Ei);
      return;
    }
    subtract_form(image_[static_cast<std::size_t>(layer)], c.w, -q, Ei);
  }

 private:
  static void subtract_form(const Form& m, const double* w, double q, double* E) {
    for (int k = 0; k < 3; ++k) {
      double e = 0.0;
      for (int a = 0; a < 8; ++a) {
        double row = 0.0;
        for (int b = 0; b < 8; ++b) row += m[static_cast<std::size_t>(k * 64 + a * 8 + b)] * w[b];
        e += w[a] * row;
      }
      E[k] -= q * e;
    }
  }
  Form bunch_{}, near_bunch_[2]{}, near_image_[2]{};
  std::array<Form, kSelfLayers + 1> image_{};
};

struct GreenEntry {
  double hx = 0, hy = 0, hs = 0;
  bool filtered = false;  // the charge filter folded in
  std::vector<double>
      ghat;  // real spectrum (even Green's function), reduced layout of DoubledFft, normalization included
  std::size_t last_use = 0;
};

}  // namespace

// ---------------------------------------------------------------------------------------------------------------

SpaceChargeConfig SpaceChargeConfig::parse(ConfigTable& table) {
  SpaceChargeConfig c;
  auto cells = [&](const char* key, int fallback) {
    const std::int64_t v = table.get<std::int64_t>(key, fallback);
    if (v < 8 || v > 512) table.fail(key, "grid cells must lie in [8, 512], got " + std::to_string(v));
    return static_cast<int>(v);
  };
  c.nx = cells("nx", c.nx);
  c.ny = cells("ny", c.ny);
  c.nz = cells("nz", c.nz);
  if (table.contains("nz_cathode")) c.nz_cathode = cells("nz_cathode", c.anchored_nz());
  c.image_charge = table.get<bool>("image_charge", c.image_charge);
  c.image_charge_until_z_m = table.get<double>("image_charge_until_z_m", c.image_charge_until_z_m);
  if (c.image_charge_until_z_m < 0)
    table.fail("image_charge_until_z_m", "must be >= 0 m, got " + std::to_string(c.image_charge_until_z_m));
  const std::int64_t bins = table.get<std::int64_t>("energy_bins", c.energy_bins);
  if (bins < 1 || bins > 64) table.fail("energy_bins", "must lie in [1, 64], got " + std::to_string(bins));
  c.energy_bins = static_cast<int>(bins);
  c.interval_s = table.get<double>("interval_s", c.interval_s);
  if (c.interval_s < 0) table.fail("interval_s", "must be >= 0 s, got " + std::to_string(c.interval_s));
  c.grid_slack = table.get<double>("grid_slack", c.grid_slack);
  if (c.grid_slack < 0 || c.grid_slack > 1)
    table.fail("grid_slack", "must lie in [0, 1], got " + std::to_string(c.grid_slack));
  c.max_bin_spread = table.get<double>("max_bin_spread", c.max_bin_spread);
  if (!(c.max_bin_spread > 0)) table.fail("max_bin_spread", "must be > 0, got " + std::to_string(c.max_bin_spread));
  const std::string filter = table.get<std::string>("filter", "none");
  if (filter == "none")
    c.filter = ChargeFilter::none;
  else if (filter == "binomial")
    c.filter = ChargeFilter::binomial;
  else if (filter == "compensated")
    c.filter = ChargeFilter::compensated;
  else if (filter == "lowpass")
    c.filter = ChargeFilter::lowpass;
  else
    table.fail("filter", "must be \"none\", \"binomial\" or \"compensated\", got \"" + filter + "\"");
  const std::int64_t passes = table.get<std::int64_t>("filter_passes", c.filter_passes);
  if (passes < 1 || passes > 8) table.fail("filter_passes", "must lie in [1, 8], got " + std::to_string(passes));
  c.filter_passes = static_cast<int>(passes);
  const std::string axes = table.get<std::string>("filter_axes", "xyz");
  if (axes != "xyz" && axes != "xy" && axes != "z")
    table.fail("filter_axes", "must be \"xyz\", \"xy\" or \"z\", got \"" + axes + "\"");
  c.filter_transverse = axes != "z";
  c.filter_longitudinal = axes != "xy";
  c.filter_cutoff = table.get<double>("filter_cutoff", c.filter_cutoff);
  if (!(c.filter_cutoff > 0.0 && c.filter_cutoff <= 1.0))
    table.fail("filter_cutoff", "is a fraction of the grid's Nyquist wavenumber: must lie in (0, 1], got " +
                                    std::to_string(c.filter_cutoff));
  table.finish();
  return c;
}

/// The FFT plan of one grid size with its work spectra and Green's-function caches: one for the free grid
/// (nx, ny, nz) and one for the cathode-anchored grid (nx, ny, SpaceChargeConfig::anchored_nz()) where the two
/// differ.
struct GridPlan {
  explicit GridPlan(int nx, int ny, int nz) : fft(nx, ny, nz) {
    spec = fft.alloc_spectrum();
    spec_img = fft.alloc_spectrum();
    ghat_img = fft.alloc_spectrum();
  }
  ~GridPlan() {
    sc_detail::DoubledFft::free_spectrum(spec);
    sc_detail::DoubledFft::free_spectrum(spec_img);
    sc_detail::DoubledFft::free_spectrum(ghat_img);
  }
  GridPlan(const GridPlan&) = delete;
  GridPlan& operator=(const GridPlan&) = delete;

  sc_detail::DoubledFft fft;
  std::complex<double>* spec = nullptr;
  std::complex<double>* spec_img = nullptr;
  std::complex<double>* ghat_img = nullptr;
  std::vector<GreenEntry> cache;
  // The last image Green's spectrum and what it was made for: on an anchored grid the bunch-to-image shift is a
  // fixed multiple of hs, so while the spacing is kept (slack rule) the spectrum is reused, bit for bit.
  double img_hx = 0, img_hy = 0, img_hs = 0, img_shift = 0;
  bool img_filtered = false, img_valid = false;
};

struct SpaceChargeSolver::Impl {
  explicit Impl(const SpaceChargeConfig& c) : cfg(c), plan(c.nx, c.ny, c.nz) {
    if (c.anchored_nz() != c.nz) cathode_plan = std::make_unique<GridPlan>(c.nx, c.ny, c.anchored_nz());
    make_filter();
  }

  const std::vector<double>& green(GridPlan& P, const SpaceChargeGrid& g, bool filtered);
  void make_filter();
  void solve(const SpaceChargeInput& in, const SpaceChargeOutput& out);

  SpaceChargeConfig cfg;
  SpaceChargeStats stats;
  GridPlan plan;                           // the free grid's (and the anchored grid's where its nz is the same)
  std::unique_ptr<GridPlan> cathode_plan;  // the anchored grid's, where its nz is another
  std::size_t use_counter = 0;
  std::vector<std::array<double, 3>> last_h;  // spacing per bin, for the slack rule
  std::vector<std::vector<std::int64_t>> thread_grids;
  std::vector<std::int64_t> quanta;
  std::vector<double> rho, phi, phi_img, gtmp;
  std::vector<std::complex<double>> phase;
  std::vector<std::size_t> active;
  std::vector<std::size_t> targets;  // active particles, then probes (fields wanted, no charge)
  std::vector<std::vector<std::size_t>> bins;
  std::optional<sc_detail::CathodeFace> cathode_face;  // kernels of the anchored grid's spacing
  std::optional<SelfFieldTable> self_field;            // the self-field forms of that spacing
  std::vector<char> last_anchored;                     // per bin: the spacing in last_h is of an anchored grid
  std::vector<double> face_corr;                       // per column: the face E_z correction, V/m
  std::vector<double> filter;                          // transfer function, reduced layout (empty: no filter)
};

void SpaceChargeSolver::Impl::make_filter() {
  filter.clear();
  if (cfg.filter == ChargeFilter::none) return;
  // Per axis the reduced spectrum holds the wavenumbers p' = 0 .. n of the doubled grid (2n points of spacing h):
  // theta = k h = 2 pi p' / (2 n).
  auto axis = [&](int n) {
    std::vector<double> f(static_cast<std::size_t>(n + 1));
    for (int p = 0; p <= n; ++p) {
      const double s = std::sin(0.5 * constants::pi * p / n), s2 = s * s;
      const double x8 = std::pow(static_cast<double>(p) / (n * cfg.filter_cutoff), 8);
      const double one = cfg.filter == ChargeFilter::binomial      ? 1.0 - s2
                         : cfg.filter == ChargeFilter::compensated ? 1.0 - s2 * s2
                                                                   : std::exp(-std::log(2.0) * x8);
      f[static_cast<std::size_t>(p)] = std::pow(one, cfg.filter_passes);
    }
    return f;
  };
  const auto one = [](int n) { return std::vector<double>(static_cast<std::size_t>(n + 1), 1.0); };
  const auto fx = cfg.filter_transverse ? axis(cfg.nx) : one(cfg.nx);
  const auto fy = cfg.filter_transverse ? axis(cfg.ny) : one(cfg.ny);
  const auto fz = cfg.filter_longitudinal ? axis(cfg.nz) : one(cfg.nz);
  const int ty = cfg.ny + 1, kzp = plan.fft.kzp();
  filter.assign(plan.fft.reduced_size(), 0.0);
  for (int p = 0; p <= cfg.nx; ++p)
    for (int q = 0; q <= cfg.ny; ++q)
      for (int r = 0; r <= cfg.nz; ++r)
        filter[(static_cast<std::size_t>(p) * ty + q) * kzp + r] =
            fx[static_cast<std::size_t>(p)] * fy[static_cast<std::size_t>(q)] * fz[static_cast<std::size_t>(r)];
}

const std::vector<double>& SpaceChargeSolver::Impl::green(GridPlan& P, const SpaceChargeGrid& g, bool filtered) {
  ++use_counter;
  auto& cache = P.cache;
  auto& fft = P.fft;
  auto* spec = P.spec;
  for (auto& e : cache)
    if (e.hx == g.hx_m && e.hy == g.hy_m && e.hs == g.hs_m && e.filtered == filtered) {
      e.last_use = use_counter;
      return e.ghat;
    }
  const auto t0 = Clock::now();
  const std::size_t cap = static_cast<std::size_t>(std::max(2, cfg.energy_bins + 1));
  GreenEntry* slot;
  if (cache.size() < cap) {
    cache.emplace_back();
    slot = &cache.back();
  } else {
    slot = &*std::min_element(cache.begin(), cache.end(),
                              [](const GreenEntry& a, const GreenEntry& b) { return a.last_use < b.last_use; });
  }
  slot->hx = g.hx_m;
  slot->hy = g.hy_m;
  slot->hs = g.hs_m;
  slot->filtered = filtered;
  slot->last_use = use_counter;
  gtmp.resize(static_cast<std::size_t>(g.nx + 1) * (g.ny + 1) * fft.mz());
  sc_detail::integrated_green(g.nx, g.ny, g.nz, g.hx_m, g.hy_m, g.hs_m, 0.0, gtmp.data());
  fft.forward_even_xy(gtmp.data(), spec);  // spec is scratch here
  // The Green's function is even in x, y and z: its spectrum is real.
  const double norm = kCoulomb / (static_cast<double>(fft.mx()) * fft.my() * fft.mz());
  slot->ghat.resize(fft.reduced_size());
  for (std::size_t i = 0; i < fft.reduced_size(); ++i) slot->ghat[i] = spec[i].real() * norm;
  if (filtered)
    for (std::size_t i = 0; i < fft.reduced_size(); ++i) slot->ghat[i] *= filter[i];
  ++stats.green_computed;
  stats.green_s += seconds_since(t0);
  return slot->ghat;
}

void SpaceChargeSolver::Impl::solve(const SpaceChargeInput& in, const SpaceChargeOutput& out) {
  ++stats.solves;
  const std::size_t n = in.n;
  for (std::size_t p = 0; p < n; ++p) {
    out.Ex[p] = out.Ey[p] = out.Ez[p] = 0.0;
    out.Bx[p] = out.By[p] = out.Bz[p] = 0.0;
  }
  active.clear();
  targets.clear();
  for (std::size_t p = 0; p < n; ++p)
    if (!in.active || in.active[p] == 1) active.push_back(p);
  targets = active;
  if (in.active)
    for (std::size_t p = 0; p < n; ++p)
      if (in.active[p] == 2) targets.push_back(p);
  stats.bins_used = 0;
  stats.deposited_charge_C = 0.0;
  if (active.empty()) return;

  // Energy bins: equal widths in gamma, as many as the spread needs (up to energy_bins).
  double gmin = std::numeric_limits<double>::infinity(), gmax = 0, gsum = 0, zsum = 0;
  for (std::size_t p : active) {
    const double gm = gamma_of(in, p);
    gmin = std::min(gmin, gm);
    gmax = std::max(gmax, gm);
    gsum += gm;
    zsum += in.z[p];
  }
  const double gmean = gsum / static_cast<double>(active.size());
  const double zmean = zsum / static_cast<double>(active.size());
  int nb = 1;
  if (cfg.energy_bins > 1) {
    const double spread = (gmax - gmin) / gmean;
    nb = std::clamp(static_cast<int>(std::ceil(spread / cfg.max_bin_spread)), 1, cfg.energy_bins);
  }
  bins.assign(static_cast<std::size_t>(nb), {});
  for (std::size_t p : active) {
    int b = 0;
    if (nb > 1) b = std::min(nb - 1, static_cast<int>((gamma_of(in, p) - gmin) / (gmax - gmin) * nb));
    bins[static_cast<std::size_t>(b)].push_back(p);
  }
  if (last_h.size() < bins.size()) last_h.resize(bins.size(), {0.0, 0.0, 0.0});
  if (last_anchored.size() < bins.size()) last_anchored.resize(bins.size(), 0);
  const bool image = cfg.image_charge && zmean <= cfg.image_charge_until_z_m;
  if (image) ++stats.image_solves;

  for (std::size_t b = 0; b < bins.size(); ++b) {
    const auto& members = bins[b];
    if (members.empty()) continue;
    const double qabs = total_abs_charge(in, members);
    if (qabs == 0.0) continue;
    ++stats.bins_used;
    const Frame f = frame_of(in, members);

    // Grid: spacing kept while it still fits and is not too coarse (slack rule), else refitted.
    auto t0 = Clock::now();
    const auto e = extents(in, targets, f.gamma);  // probes inside the grid too
    double h[3];
    fitting_spacing(cfg, e, h);
    // Cathode-anchored grid. Near the cathode the bunch grid is placed with the plane s = 0 on the face between
    // nodes 0 and 1 (node 0 at -h/2, inside the cathode, holds no charge), so that the image grid, its mirror, lies
    // on the same lattice. The CIC weight a particle within h/2 of the plane would give to node 0 is folded onto
    // node 1 (the clamp in locate() does it): no real charge sits at or below the plane, where its image would
    // cancel it. Without this, a charge at height a < h above the plane keeps only the fraction a/h of its field
    // at the surface (its CIC share on the node at s = 0 is cancelled by its image there), which underestimates the
    // field that decides space-charge-limited emission: while the laser is on, the slowest, newest electrons are
    // all within the first cells. With it, the field at the cathode is the full Gauss's-law field of the charge in
    // front of it (the 1-D limit: sigma / eps0), whatever its distance. Anchored while the image is on and the
    // lowest particle or probe is within two free-grid cells of the cathode.
    const double s_lo = e[4] - 0.5 * e[5], s_hi = e[4] + 0.5 * e[5];
    const bool anchored = image && s_lo < 2.0 * h[2];
    GridPlan& P = anchored && cathode_plan ? *cathode_plan : plan;
    const int nz = anchored ? cfg.anchored_nz() : cfg.nz;
    if (anchored) h[2] = std::max(s_hi, e[5]) / (nz - 2.5);  // s in [0, s_hi] within nodes 1 .. nz-2
    // A spacing is kept only on a grid of the same kind (the two may have other cell counts along s).
    bool keep = last_h[b][0] > 0 && (!cathode_plan || (last_anchored[b] != 0) == anchored);
    for (int a = 0; a < 3 && keep; ++a)
      keep = h[a] <= last_h[b][static_cast<std::size_t>(a)] &&
             h[a] * (1.0 + 2.0 * cfg.grid_slack) >= last_h[b][static_cast<std::size_t>(a)];
    if (keep) {
      for (int a = 0; a < 3; ++a) h[a] = last_h[b][static_cast<std::size_t>(a)];
    } else {
      for (int a = 0; a < 3; ++a) h[a] *= 1.0 + cfg.grid_slack;
      last_h[b] = {h[0], h[1], h[2]};
      last_anchored[b] = anchored ? 1 : 0;
    }
    const SpaceChargeGrid g = make_grid(cfg, nz, e, h, f, anchored);
    const int kz = P.fft.kz(), mx = P.fft.mx(), my = P.fft.my(), mz = P.fft.mz();
    const std::size_t nodes = static_cast<std::size_t>(g.nx) * g.ny * g.nz;

    // Deposit.
    const double quanta_per_C = kQuantaTotal / qabs;
    std::int64_t pq = 0;
    deposit_quanta(in, members, g, quanta_per_C, thread_grids, quanta, pq, rho);
    stats.deposited_charge_C += static_cast<double>(pq) / quanta_per_C;  // pq = the grid's quanta, exactly
    stats.deposit_s += seconds_since(t0);

    // The charge filter (a convolution, so folded into the Green's functions) off on the anchored grid.
    const bool filtered = !filter.empty() && !anchored;
    const std::vector<double>& ghat = green(P, g, filtered);

    // Bunch and image potentials.
    t0 = Clock::now();
    double t_green_in_fft = 0.0;
    sc_detail::DoubledFft::Image img;
    if (image) {
      // Shifted Green's function between the bunch grid (s0 + k hs) and the image grid (si0 + k hs),
      // si0 = -(s0 + (nz - 1) hs): z_shift = s0 - si0.
      const auto tg = Clock::now();
      const double z_shift = 2.0 * g.s0_m + (g.nz - 1) * g.hs_m;
      if (!(P.img_valid && P.img_hx == g.hx_m && P.img_hy == g.hy_m && P.img_hs == g.hs_m && P.img_shift == z_shift &&
            P.img_filtered == filtered)) {
        gtmp.resize(static_cast<std::size_t>(g.nx + 1) * (g.ny + 1) * mz);
        sc_detail::integrated_green(g.nx, g.ny, g.nz, g.hx_m, g.hy_m, g.hs_m, z_shift, gtmp.data());
        P.fft.forward_even_xy(gtmp.data(), P.ghat_img);
        if (filtered)
          for (std::size_t i = 0; i < P.fft.reduced_size(); ++i) P.ghat_img[i] *= filter[i];
        P.img_hx = g.hx_m;
        P.img_hy = g.hy_m;
        P.img_hs = g.hs_m;
        P.img_shift = z_shift;
        P.img_filtered = filtered;
        P.img_valid = true;
      }
      const double dt = seconds_since(tg);
      stats.green_s += dt;
      t_green_in_fft += dt;
      // Image charge on its grid: rho_img(i, j, k) = -rho(i, j, nz - 1 - k). Its spectrum:
      // R_img(p, q, r) = -exp(-2 pi i r (nz - 1) / mz) conj(R((-p) mod mx, (-q) mod my, r)).
      const double norm = kCoulomb / (static_cast<double>(mx) * my * mz);
      phase.resize(static_cast<std::size_t>(kz));
      for (int r = 0; r < kz; ++r) {
        const double arg = -2.0 * constants::pi * r * (g.nz - 1) / mz;
        phase[static_cast<std::size_t>(r)] = -norm * std::complex<double>(std::cos(arg), std::sin(arg));
      }
      phi_img.resize(nodes);
      img.ghat = P.ghat_img;
      img.phase = phase.data();
      img.spectrum = P.spec_img;
      img.phi = phi_img.data();
    }
    phi.resize(nodes);
    P.fft.convolve(rho.data(), ghat.data(), P.spec, phi.data(), image ? &img : nullptr);
    stats.fft_s += seconds_since(t0) - t_green_in_fft;

    // Interpolation to every active particle and probe (E' = -grad phi' by centred differences at the 8 nodes of its
    // cell, which are never outermost nodes; the grid's extents cover the probes too) and the lab-frame
    // transformation. On a cathode-anchored grid: the face field (corrected to the exact field of the deposited
    // charge, CathodeFace) between the cathode and node 1, and the macroparticle's own fields near the cathode.
    // Own fields near the cathode. A macroparticle stands for a cloud of electrons, here of the deposit's shape. The
    // forces among them cancel, so the field of its own deposit at itself is subtracted from the bunch's field (it
    // is nonzero only where the face field enters: a charge just above the face feels its own node-1 charge as lying
    // in front of it). Their attraction to each other's images does not cancel: the own image's field, which the
    // image convolution already holds for a source, is kept (for a cloud close to the plane it is half its own
    // sheet's field, the sheet model's sigma_own / 2), and a probe, which carries no charge in the solve, is given
    // the own image it will have once emitted (once the grid's spacing is the bunch's: kOwnImageFromPerColumn).
    // Leaving the own image out (as one electron's own image force may be)
    // lets every macroparticle leave the cathode with the field it would see if its charge were not there: the last
    // one out of a cell column overshoots the space-charge limit by up to its own charge (half of it on average), a
    // returned fraction too small by ~1/(particles per cell column) (docs/spacecharge.md, "The space-charge limit at
    // the cathode").
    t0 = Clock::now();
    const sc_detail::CathodeFace* face = nullptr;
    if (anchored) {
      if (!cathode_face || cathode_face->hx() != g.hx_m || cathode_face->hy() != g.hy_m ||
          cathode_face->hs() != g.hs_m) {
        cathode_face.emplace(g.hx_m, g.hy_m, g.hs_m);
        self_field.emplace(g, *cathode_face);
      }
      face = &*cathode_face;
      face_correction(g, *face, rho, face_corr);
    }
    // The own image kept (kOwnImageFromPerColumn): sources per cell column of the bunch's transverse extent.
    const double per_column = static_cast<double>(members.size()) * g.hx_m * g.hy_m / (e[1] * e[3]);
    const bool own_image = per_column >= kOwnImageFromPerColumn;
    const long na = static_cast<long>(targets.size());
    const double bx = f.beta_x, by = f.beta_y, bz = f.beta_z, gf = f.gamma;
    const double* ph = phi.data();
    const double* phm = image ? phi_img.data() : nullptr;
    const double* corr = anchored ? face_corr.data() : nullptr;
    auto no_corr = [](std::size_t) { return 0.0; };
#pragma omp parallel for schedule(static)
    for (long a = 0; a < na; ++a) {
      const std::size_t p = targets[static_cast<std::size_t>(a)];
      const double s_p = gf * in.z[p];
      const Cic c = cic(g, in.x[p], in.y[p], s_p);
      // Between the cathode face (s = 0) and node 1 (s = h/2) every weight is on node 1 (locate()); the field is
      // interpolated linearly from the face (weight w_face) to node 1.
      const bool near_face = anchored && s_p < 0.5 * g.hs_m;
      const double w_face = near_face ? 1.0 - 2.0 * std::max(s_p, 0.0) / g.hs_m : 0.0;
      double E[3] = {0, 0, 0}, Ei[3] = {0, 0, 0};
      field_at(
          g, c, w_face, [ph](std::size_t id) { return ph[id]; }, [corr](std::size_t col) { return corr[col]; }, E,
          near_face);
      if (phm)
        field_at(
            g, c, w_face, [phm](std::size_t id) { return phm[id]; }, no_corr, Ei, near_face);
      const int layer = static_cast<int>(c.base % static_cast<std::size_t>(g.nz));
      if (anchored && layer <= kSelfLayers) {
        const double q = in.charge_C[p];
        if (!in.active || in.active[p] == 1) {
          self_field->subtract_own_deposit(c, q, w_face, near_face, E);
          if (!own_image) self_field->add_own_image(c, layer, -q, w_face, near_face, Ei);
        } else if (phm && own_image) {
          self_field->add_own_image(c, layer, q, w_face, near_face, Ei);
        }
      }
      // Bunch: moves with (bx, by, bz) c. E_perp = gamma E'_perp, E_z = E'_z, B = beta x E / c.
      const double Ex = gf * E[0], Ey = gf * E[1], Ez = E[2];
      double ox = Ex, oy = Ey, oz = Ez;
      double Bx = (by * Ez - bz * Ey) / kC, By = (bz * Ex - bx * Ez) / kC, Bz = (bx * Ey - by * Ex) / kC;
      if (phm) {
        // Image: moves with (bx, by, -bz) c.
        const double Ix = gf * Ei[0], Iy = gf * Ei[1], Iz = Ei[2];
        ox += Ix;
        oy += Iy;
        oz += Iz;
        Bx += (by * Iz + bz * Iy) / kC;
        By += (-bz * Ix - bx * Iz) / kC;
        Bz += (bx * Iy - by * Ix) / kC;
      }
      out.Ex[p] += ox;
      out.Ey[p] += oy;
      out.Ez[p] += oz;
      out.Bx[p] += Bx;
      out.By[p] += By;
      out.Bz[p] += Bz;
    }
    stats.interpolate_s += seconds_since(t0);
  }
}

SpaceChargeSolver::SpaceChargeSolver(const SpaceChargeConfig& config) {
  if (config.nx < 8 || config.ny < 8 || config.nz < 8)
    throw InputError("space charge: the grid needs at least 8 cells per axis");
  if (config.energy_bins < 1) throw InputError("space charge: energy_bins must be >= 1");
  impl_ = std::make_unique<Impl>(config);
}

SpaceChargeSolver::~SpaceChargeSolver() = default;

void SpaceChargeSolver::solve(const SpaceChargeInput& in, const SpaceChargeOutput& out) { impl_->solve(in, out); }

const SpaceChargeConfig& SpaceChargeSolver::config() const { return impl_->cfg; }
std::size_t SpaceChargeSolver::solves() const { return impl_->stats.solves; }
const SpaceChargeStats& SpaceChargeSolver::stats() const { return impl_->stats; }

SpaceChargeDeposit SpaceChargeSolver::deposit(const SpaceChargeInput& in) const {
  SpaceChargeDeposit d;
  std::vector<std::size_t> active;
  for (std::size_t p = 0; p < in.n; ++p)
    if (!in.active || in.active[p] == 1) active.push_back(p);
  if (active.empty()) return d;
  const Frame f = frame_of(in, active);
  const auto e = extents(in, active, f.gamma);
  double h[3];
  fitting_spacing(impl_->cfg, e, h);
  d.grid = make_grid(impl_->cfg, impl_->cfg.nz, e, h, f);
  const double qabs = total_abs_charge(in, active);
  if (qabs == 0.0) return d;
  d.quanta_per_C = kQuantaTotal / qabs;
  std::vector<std::vector<std::int64_t>> thread_grids;
  deposit_quanta(in, active, d.grid, d.quanta_per_C, thread_grids, d.quanta, d.particle_quanta, d.charge_C);
  return d;
}

}  // namespace photoinj::physics
