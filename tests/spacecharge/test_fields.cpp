// SPDX-License-Identifier: GPL-3.0-or-later
// Fields of the space-charge solver against analytic and independently computed references. Bunches are smooth
// weighted lattices (no shot noise) and fields are read at zero-charge probe particles (which neither source a field
// nor move the frame).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "sc_support.hpp"

namespace {

using namespace photoinj;
using namespace photoinj::sctest;
using physics::SpaceChargeConfig;
using physics::SpaceChargeSolver;

constexpr double kQ = -1e-9;  // 1 nC of electrons
constexpr double kLight = constants::c_m_per_s;

SpaceChargeConfig config(int n, bool image = false) {
  SpaceChargeConfig c;
  c.nx = c.ny = c.nz = n;
  c.image_charge = image;
  c.grid_slack = 0.0;
  return c;
}

using Vec = std::array<double, 3>;

/// Probes along the three axes and a diagonal, at u * (scale_x, scale_y, scale_z) for |u| <= umax.
std::vector<Vec> axis_probes(const double scale[3], double umax, int steps) {
  std::vector<Vec> p;
  for (int k = -steps; k <= steps; ++k) {
    const double u = umax * k / steps;
    p.push_back({u * scale[0], 0, 0});
    p.push_back({0, u * scale[1], 0});
    p.push_back({0, 0, u * scale[2]});
    p.push_back({u * scale[0] / std::sqrt(3.0), u * scale[1] / std::sqrt(3.0), u * scale[2] / std::sqrt(3.0)});
  }
  return p;
}

struct Errors {
  double max_over_peak = 0;  ///< max |E - E_ref| / max |E_ref|
  double peak = 0;
};

Errors compare(const Ensemble& e, std::size_t first_probe, const std::vector<Vec>& ref) {
  Errors r;
  for (const auto& v : ref) r.peak = std::max(r.peak, std::hypot(v[0], v[1], v[2]));
  for (std::size_t i = 0; i < ref.size(); ++i) {
    const std::size_t p = first_probe + i;
    const double d = std::hypot(e.Ex[p] - ref[i][0], e.Ey[p] - ref[i][1], e.Ez[p] - ref[i][2]);
    r.max_over_peak = std::max(r.max_over_peak, d / r.peak);
  }
  return r;
}

// ---------------------------------------------------------------------------------------------------------------
// Physics: inside a uniformly charged ellipsoid the field is linear, E_i = rho N_i x_i / eps0, with the
// depolarization factors N_i (Kellogg; Landau-Lifshitz vol. 8 sec. 4). Reference: N_i by quadrature of their
// integral (independent of the solver). Interior points: ellipsoidal radius <= 0.7, i.e. at least ~4 cells from the
// surface, where the grid's smoothing of the surface (CIC, ~1 cell) does not reach. Tolerance 2% of the interior
// peak field (the accuracy asked); measured 0.1-0.4% on 32^3, the rest being the lattice's staircase surface.
TEST(SpaceChargeFields, UniformEllipsoidAtRestIsLinearInside) {
  const double shapes[][3] = {{1e-3, 1e-3, 1e-3}, {1e-3, 2e-3, 5e-3}, {2e-3, 1e-3, 0.5e-3}, {1e-3, 1e-3, 10e-3}};
  for (const auto& a : shapes) {
    Ensemble e;
    const double c[3] = {0, 0, 0.05};
    const double rho = add_uniform_ellipsoid_lattice(e, kQ, a, c, 80);
    const std::size_t first = e.size();
    const auto probes = axis_probes(a, 0.7, 7);
    for (const auto& p : probes) e.add(p[0], p[1], c[2] + p[2], 0.0);
    SpaceChargeSolver solver(config(32));
    e.solve(solver);
    const auto N = depolarization(a);
    EXPECT_NEAR(N[0] + N[1] + N[2], 1.0, 1e-7);  // quadrature accuracy of the references
    std::vector<Vec> ref;
    for (const auto& p : probes)
      ref.push_back({rho * N[0] * p[0] / kEps0, rho * N[1] * p[1] / kEps0, rho * N[2] * p[2] / kEps0});
    const Errors err = compare(e, first, ref);
    std::printf("ellipsoid (%g, %g, %g) mm, 32^3: max |E - E_ref| / peak = %.4f\n", a[0] * 1e3, a[1] * 1e3, a[2] * 1e3,
                err.max_over_peak);
    EXPECT_LT(err.max_over_peak, 0.02);
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Gaussian bunches. Reference: the 1-D quadrature of Coulomb's law for a 3-D Gaussian (sc_support.hpp), an
// independent code path. Relativistic bunches: rest-frame sizes (sx, sy, gamma sz), then E_perp = gamma E'_perp,
// E_z = E'_z, B = beta x E / c.
struct GaussianCase {
  double s[3];  // lab rms sizes, m
  double uz;    // gamma beta_z
  int n;        // grid cells per axis
};

Errors gaussian_errors(const GaussianCase& gc, double* b_error = nullptr, double* b_consistency = nullptr) {
  Ensemble e;
  const double c[3] = {0, 0, 0.5};
  add_gaussian_lattice(e, kQ, gc.s, c, 64, 4.0, gc.uz);
  const std::size_t first = e.size();
  const auto probes = axis_probes(gc.s, 3.0, 12);
  for (const auto& p : probes) e.add(p[0], p[1], c[2] + p[2], 0.0, gc.uz);
  SpaceChargeSolver solver(config(gc.n));
  e.solve(solver);
  const double gamma = std::sqrt(1.0 + gc.uz * gc.uz), beta = gc.uz / gamma;
  const double rest[3] = {gc.s[0], gc.s[1], gamma * gc.s[2]};
  std::vector<Vec> ref;
  for (const auto& p : probes) {
    const double r[3] = {p[0], p[1], gamma * p[2]};
    auto E = gaussian_field(kQ, rest, r);
    ref.push_back({gamma * E[0], gamma * E[1], E[2]});
  }
  const Errors err = compare(e, first, ref);
  if (b_error) {
    // B = beta z x E / c = (-beta E_y, beta E_x, 0) / c, against the reference E and against the solver's own E.
    double worst = 0, worst_self = 0;
    const double bscale = beta * err.peak / kLight;
    for (std::size_t i = 0; i < ref.size(); ++i) {
      const std::size_t p = first + i;
      const double bx = -beta * ref[i][1] / kLight, by = beta * ref[i][0] / kLight;
      worst = std::max(worst, std::hypot(e.Bx[p] - bx, e.By[p] - by, e.Bz[p]) / bscale);
      const double sx = -beta * e.Ey[p] / kLight, sy = beta * e.Ex[p] / kLight;
      worst_self = std::max(worst_self, std::hypot(e.Bx[p] - sx, e.By[p] - sy, e.Bz[p]) / bscale);
    }
    *b_error = worst;
    *b_consistency = worst_self;
  }
  return err;
}

// Physics: a Gaussian bunch at rest, round and elongated (and flat), has the field of the 1-D Coulomb quadrature.
// Tolerance 2% of the peak field on a 64^3 grid. The error is the grid's smoothing: CIC deposit (variance h^2/6),
// cell-uniform charge of the integrated Green's function (h^2/12), CIC interpolation (h^2/6) and the centred
// difference (h^2/3 along the derivative) together act like an extra rms size of ~0.8 h, i.e. a relative error of
// ~(0.8 h / sigma)^2 in the core. With the grid spanning +-4 sigma (29 cells on 32^3, h = 0.28 sigma) that is
// ~5-8% on 32^3 and ~1% on 64^3 (h = 0.13 sigma). 32^3 is checked against the 10% that estimate allows, and the
// error must fall at least 3-fold from 32^3 to 64^3 (second-order convergence: h^2 falls 4.4-fold).
TEST(SpaceChargeFields, GaussianAtRestMatchesCoulombQuadrature) {
  const GaussianCase cases[] = {
      {{1e-3, 1e-3, 1e-3}, 0.0, 64}, {{1e-3, 1e-3, 5e-3}, 0.0, 64}, {{1e-3, 0.5e-3, 0.25e-3}, 0.0, 64}};
  for (const auto& gc : cases) {
    const Errors fine = gaussian_errors(gc);
    GaussianCase coarse_case = gc;
    coarse_case.n = 32;
    const Errors coarse = gaussian_errors(coarse_case);
    std::printf("gaussian (%g, %g, %g) mm at rest: error/peak 64^3 %.4f, 32^3 %.4f\n", gc.s[0] * 1e3, gc.s[1] * 1e3,
                gc.s[2] * 1e3, fine.max_over_peak, coarse.max_over_peak);
    EXPECT_LT(fine.max_over_peak, 0.02);
    EXPECT_LT(coarse.max_over_peak, 0.10);
    EXPECT_GT(coarse.max_over_peak, 3.0 * fine.max_over_peak);
  }
}

// Physics: a relativistic Gaussian bunch (gamma ~ 10) is Lorentz-contracted in the lab; its rest-frame field
// transforms as E_perp = gamma E'_perp, E_z = E'_z, B = beta x E / c. Reference: the Coulomb quadrature in the rest
// frame, transformed. Tolerances: E 2% of peak on 64^3 (as at rest: the rest-frame bunch is what is discretized);
// B against beta x E_ref / c likewise 2%; B against beta x E of the solver's own E to 1e-12 (the same numbers, so
// only rounding).
TEST(SpaceChargeFields, RelativisticGaussianLabFrameTransform) {
  const double uz = std::sqrt(10.0 * 10.0 - 1.0);                 // gamma = 10
  const GaussianCase cases[] = {{{1e-3, 1e-3, 0.1e-3}, uz, 64},   // round in the rest frame
                                {{1e-3, 1e-3, 0.5e-3}, uz, 64}};  // long in the rest frame (5:1)
  for (const auto& gc : cases) {
    double berr = 0, bself = 0;
    const Errors err = gaussian_errors(gc, &berr, &bself);
    std::printf("gaussian (%g, %g, %g) mm, gamma 10, 64^3: E error/peak %.4f, B error/peak %.4f, B vs own E %.2e\n",
                gc.s[0] * 1e3, gc.s[1] * 1e3, gc.s[2] * 1e3, err.max_over_peak, berr, bself);
    EXPECT_LT(err.max_over_peak, 0.02);
    EXPECT_LT(berr, 0.02);
    EXPECT_LT(bself, 1e-12);
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Physics: momentum conservation. With the same (CIC) weights for deposit and interpolation, an even Green's
// function and centred differences, the total self-force sum_p q_p E(x_p) = rho^T D G rho vanishes (D G is
// antisymmetric), for any distribution; for a symmetric bunch the field is also antisymmetric point by point.
// Reference: zero. Tolerance: 1e-9 of sum |q E| (rounding of sums over ~1e5 terms and of the FFT).
TEST(SpaceChargeFields, NoNetSelfForce) {
  // Symmetric: an off-centre Gaussian lattice; fields of mirror particles cancel.
  Ensemble e;
  const double s[3] = {1e-3, 0.7e-3, 2e-3}, c[3] = {0.3e-3, -0.2e-3, 0.1};
  add_gaussian_lattice(e, kQ, s, c, 24, 3.5, 3.0);
  SpaceChargeSolver solver(config(32));
  e.solve(solver);
  double F[3] = {0, 0, 0}, Fabs = 0;
  for (std::size_t p = 0; p < e.size(); ++p) {
    F[0] += e.q[p] * e.Ex[p];
    F[1] += e.q[p] * e.Ey[p];
    F[2] += e.q[p] * e.Ez[p];
    Fabs += std::abs(e.q[p]) * std::hypot(e.Ex[p], e.Ey[p], e.Ez[p]);
  }
  EXPECT_LT(std::hypot(F[0], F[1], F[2]) / Fabs, 1e-9);
  // Lattice index (i, j, k) mirrors to (m-1-i, m-1-j, m-1-k), i.e. particle p to n-1-p.
  const std::size_t n = e.size();
  double worst = 0, emax = 0;
  for (std::size_t p = 0; p < n; ++p) {
    const std::size_t q = n - 1 - p;
    worst = std::max(worst, std::hypot(e.Ex[p] + e.Ex[q], e.Ey[p] + e.Ey[q], e.Ez[p] + e.Ez[q]));
    emax = std::max(emax, std::hypot(e.Ex[p], e.Ey[p], e.Ez[p]));
  }
  EXPECT_LT(worst / emax, 1e-9);

  // Asymmetric: a lopsided cloud (deterministic pseudo-random points); still no net force.
  Ensemble a;
  std::uint64_t state = 12345;
  auto next = [&]() {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) / 9007199254740992.0;
  };
  for (int p = 0; p < 20000; ++p) {
    const double u = next(), v = next(), w = next();
    a.add(1e-3 * u * u, 1e-3 * (v - 0.3) * w, 0.02 + 3e-3 * w * w * w, kQ / 20000 * (0.5 + u), 1.0);
  }
  SpaceChargeSolver s2(config(32));
  a.solve(s2);
  double G[3] = {0, 0, 0}, Gabs = 0;
  for (std::size_t p = 0; p < a.size(); ++p) {
    G[0] += a.q[p] * a.Ex[p];
    G[1] += a.q[p] * a.Ey[p];
    G[2] += a.q[p] * a.Ez[p];
    Gabs += std::abs(a.q[p]) * std::hypot(a.Ex[p], a.Ey[p], a.Ez[p]);
  }
  EXPECT_LT(std::hypot(G[0], G[1], G[2]) / Gabs, 1e-9);
}

// ---------------------------------------------------------------------------------------------------------------
// The cathode's image. Physics: a conducting plane at z = 0 is replaced by the mirror bunch (opposite charge, at -z,
// moving with -vz). For a spherical Gaussian bunch (rms s, centre at z = d) the image's field at a point r is that
// of a spherical Gaussian of charge -Q centred at (0, 0, -d): Gauss's law with the enclosed charge. Reference: that
// closed form (sc_support.hpp). The image part of the solver's field is isolated as solve(image on) - solve(image
// off). Tolerance: 1% of the image field's peak over the probes: the image is a smooth far source here, the
// remaining error is the CIC interpolation of its (curved) potential and the far-formula Green's function.
void image_case(double s, double d, double uz, int n) {
  const double gamma = std::sqrt(1 + uz * uz), beta = uz / gamma;
  const double lab[3] = {s, s, s / gamma};  // spherical in the rest frame
  const double c[3] = {0, 0, d};
  auto build = [&](Ensemble& e, std::vector<Vec>& probes) {
    add_gaussian_lattice(e, kQ, lab, c, 40, 4.0, uz);
    probes = axis_probes(lab, 3.0, 6);
    for (const auto& p : probes) e.add(p[0], p[1], d + p[2], 0.0, uz);
  };
  Ensemble on, off;
  std::vector<Vec> probes;
  build(on, probes);
  build(off, probes);
  const std::size_t first = on.size() - probes.size();
  SpaceChargeConfig con = config(n, true);
  con.image_charge_until_z_m = 10.0;
  SpaceChargeSolver s_on(con), s_off(config(n, false));
  on.solve(s_on);
  off.solve(s_off);
  EXPECT_EQ(s_on.stats().image_solves, 1u);
  double peak = 0, worst = 0, worst_b = 0;
  std::vector<Vec> ref(probes.size());
  for (std::size_t i = 0; i < probes.size(); ++i) {
    // Image-frame coordinates of the probe relative to the image centre (image moves with -beta).
    const double r[3] = {probes[i][0], probes[i][1], gamma * (d + probes[i][2] + d)};
    const double R = std::hypot(r[0], r[1], r[2]);
    const double Er = spherical_gaussian_field(-kQ, s, R);
    ref[i] = {gamma * Er * r[0] / R, gamma * Er * r[1] / R, Er * r[2] / R};
    peak = std::max(peak, std::hypot(ref[i][0], ref[i][1], ref[i][2]));
  }
  for (std::size_t i = 0; i < probes.size(); ++i) {
    const std::size_t p = first + i;
    const double ex = on.Ex[p] - off.Ex[p], ey = on.Ey[p] - off.Ey[p], ez = on.Ez[p] - off.Ez[p];
    worst = std::max(worst, std::hypot(ex - ref[i][0], ey - ref[i][1], ez - ref[i][2]) / peak);
    if (beta > 0) {
      // B of the image = v_img x E_img / c^2 with v_img = -beta c z: (beta E_y, -beta E_x, 0) / c.
      const double bx = on.Bx[p] - off.Bx[p], by = on.By[p] - off.By[p];
      const double rbx = beta * ref[i][1] / kLight, rby = -beta * ref[i][0] / kLight;
      worst_b = std::max(worst_b, std::hypot(bx - rbx, by - rby) / (beta * peak / kLight));
    }
  }
  std::printf("image: s %g mm, d %g mm, gamma %g, %d^3: error/peak E %.4f B %.4f (peak %.3g V/m)\n", s * 1e3, d * 1e3,
              gamma, n, worst, worst_b, peak);
  EXPECT_LT(worst, 0.01);
  EXPECT_LT(worst_b, 0.01);
}

TEST(SpaceChargeImage, MirrorBunchFieldAtRest) {
  image_case(0.5e-3, 2.5e-3, 0.0, 32);  // 5 sigma from the cathode: the bunch nearly touches its image's tail
  image_case(0.5e-3, 25e-3, 0.0, 32);   // 50 sigma: point-like image
}

TEST(SpaceChargeImage, MirrorBunchFieldRelativistic) {
  image_case(0.5e-3, 5e-3, 2.0, 32);    // gamma 2.24
  image_case(0.5e-3, 50e-3, 9.95, 32);  // gamma 10
}

/// The points of an m x m square lattice over [-R, R]^2 that lie inside the circle of radius R (a flat disc).
std::vector<std::array<double, 2>> disc_lattice(double R, int m) {
  std::vector<std::array<double, 2>> pts;
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < m; ++j) {
      const double x = -R + (i + 0.5) * 2 * R / m, y = -R + (j + 0.5) * 2 * R / m;
      if (x * x + y * y <= R * R) pts.push_back({x, y});
    }
  return pts;
}

// Physics: during emission the bunch is a thin disc just in front of the cathode; between the disc and the cathode
// the field is that of the disc and its image, like a parallel-plate capacitor: on axis, for a uniform disc of
// radius R and charge density sigma at z = d, E_z(z) = E_disc(z - d) - E_disc(z + d), E_disc(u) = sigma/(2 eps0)
// (sign u - u / sqrt(u^2 + R^2)) (~ sigma/eps0 ~ 90 MV/m for 1 nC on r = 0.6 mm). Reference: that closed form.
// The image grid here nearly touches the bunch grid (the shifted Green's function at small shifts, near formula).
// Tolerance 2% (the lattice disc's staircase edge and its 10 um thickness against the sheet formula).
TEST(SpaceChargeImage, ThinDiscAtTheCathodeIsACapacitor) {
  for (double d : {50e-6, 200e-6}) {
    Ensemble e;
    const double R = 0.6e-3, t = 10e-6;
    const int m = 80;
    const std::vector<std::array<double, 2>> pts = disc_lattice(R, m);
    for (const auto& p : pts)
      for (int k = 0; k < 4; ++k)
        e.add(p[0], p[1], d - 0.5 * t + k * t / 3, kQ / (4.0 * static_cast<double>(pts.size())));
    const std::size_t first = e.size();
    const double zs[] = {0.3 * d, 0.6 * d};
    for (double z : zs) e.add(0, 0, z, 0.0);
    SpaceChargeSolver solver(config(32, true));
    e.solve(solver);
    ASSERT_EQ(solver.stats().image_solves, 1u);
    const double sigma = kQ / (kPi * R * R);
    auto disc = [&](double u) { return sigma / (2 * kEps0) * ((u > 0 ? 1.0 : -1.0) - u / std::sqrt(u * u + R * R)); };
    for (int k = 0; k < 2; ++k) {
      const double ref = disc(zs[k] - d) - disc(zs[k] + d);
      const double got = e.Ez[first + static_cast<std::size_t>(k)];
      std::printf("disc at %g um from the cathode, z = %g um: E_z %.4g V/m, capacitor %.4g V/m\n", d * 1e6, zs[k] * 1e6,
                  got, ref);
      EXPECT_NEAR(got / ref, 1.0, 0.02);
    }
  }
}

// Physics: Gauss's law at a conducting cathode. The field on the cathode's surface at the centre of wide, thin
// discs of charge in front of it is that of each disc and its image, sigma/eps0 (1 - d/sqrt(d^2 + R^2)) for a disc of
// radius R at height d, whatever d: in particular for a layer closer to the cathode than one grid cell, which is
// where the newest electrons of a space-charge-limited emission are. The setting: a disc at 1 mm (which sets the
// grid: cells ~35 um long) and a layer of the same charge at d = 1, 4, 10 or 20 um (inside the first cell), read by
// a probe on the cathode (z = 0, where a particle is emitted). A grid that let the layer's charge share a node with
// its image would lose the fraction 1 - d/h of the layer's field (the d = 1 um case gave 0.49 of the reference
// before the cathode-anchored grid; with it but without the face correction, 0.87: a quarter of the first layer's
// field missed by the difference across the face). Reference: the disc formula; tolerance 0.5%: measured 0.1-0.2%
// (the transverse grid's smoothing of the disc edges, R = 10 mm on 32 cells, and the lattice's discreteness). The
// field inside the first cell is the grid's (the layer is spread over the cell there), not checked against the
// infinitely thin layer.
TEST(SpaceChargeImage, FieldOnTheCathodeCountsChargeInsideTheFirstCell) {
  for (double d_layer : {1e-6, 4e-6, 10e-6, 20e-6}) {
    Ensemble e;
    const double R = 10e-3, d_far = 1e-3;
    const int m = 60;
    const std::vector<std::array<double, 2>> pts = disc_lattice(R, m);
    const double q_each = kQ / static_cast<double>(pts.size());
    for (const auto& p : pts) {
      e.add(p[0], p[1], d_far, q_each);
      e.add(p[0], p[1], d_layer, q_each);
    }
    const std::size_t first = e.size();
    e.add(0, 0, 0.0, 0.0);
    e.active[first] = 2;  // a probe: feels the field, carries no charge
    SpaceChargeSolver solver(config(32, true));
    e.solve(solver);
    // The area of the lattice points inside the circle, not pi R^2 (the discrete disc's charge per area).
    const double sigma = kQ / (static_cast<double>(pts.size()) * (2 * R / m) * (2 * R / m));
    // E_z = -sigma/eps0 (1 - d/sqrt(d^2 + R^2)) on the cathode (sigma < 0 for electrons: E_z > 0, retarding).
    auto on_cathode = [&](double d) { return -sigma / kEps0 * (1.0 - d / std::sqrt(d * d + R * R)); };
    const double ref0 = on_cathode(d_far) + on_cathode(d_layer);
    const double got0 = e.Ez[first];
    std::printf("layer at %g um: E_z on the cathode %.5g V/m (reference %.5g)\n", d_layer * 1e6, got0, ref0);
    EXPECT_NEAR(got0 / ref0, 1.0, 0.005) << "layer at " << d_layer;
    EXPECT_NEAR(e.Ex[first], 0.0, 1e-6 * std::abs(ref0));  // tangential field on the conductor
  }
}

// Physics: a macroparticle stands for a cloud of electrons; the forces among them cancel, but their attraction to
// each other's images does not, so near the cathode a source feels its own image (and not its own deposit), and a
// probe about to be emitted there is given the same own image: it feels, from its emission on, what it will feel as
// a source at the next solve. (Without the own image every macroparticle leaves with the field it would see if its
// charge were absent, and space-charge-limited emission lets out about half a macroparticle too many per cell
// column: docs/spacecharge.md.) Setting: an emitted layer (a disc lattice, R = 1 mm, 2 x 700 points at 5 and 50 um:
// more than one per cell column, so the whole own image is kept) and one macroparticle X of 1/200 of its charge on
// the cathode (z = 0), once as a source, once as a probe with its charge, once as a probe without charge (the
// others' field alone). Reference: the source's field. Tolerance 1e-9 of it (the own image through the image
// convolution against the tabulated form, the same arithmetic in another order). The own image is retarding
// (E_z > 0 for electrons) and much larger than the tolerance.
TEST(SpaceChargeImage, ProbeOnTheCathodeFeelsWhatItWillFeelOnceEmitted) {
  const double R = 1e-3, qx = kQ / 200;
  const std::vector<std::array<double, 2>> pts = disc_lattice(R, 30);
  auto build = [&](Ensemble& e, unsigned char role, double q) {
    for (const auto& p : pts)
      for (double d : {5e-6, 50e-6}) e.add(p[0], p[1], d, kQ / (2.0 * static_cast<double>(pts.size())));
    e.add(0.1e-3, -0.05e-3, 0.0, q);
    e.active.back() = role;
  };
  Ensemble source, probe, bare;
  build(source, 1, qx);
  build(probe, 2, qx);
  build(bare, 2, 0.0);
  SpaceChargeSolver s1(config(32, true)), s2(config(32, true)), s3(config(32, true));
  source.solve(s1);
  probe.solve(s2);
  bare.solve(s3);
  const std::size_t x = source.size() - 1;
  const double scale = std::hypot(source.Ex[x], source.Ey[x], source.Ez[x]);
  const double own_z = probe.Ez[x] - bare.Ez[x];
  std::printf(
      "E_z at X: source %.6g V/m, probe %.6g V/m (|difference| / |E| %.2g), without its charge %.6g V/m (own image "
      "%.4g V/m)\n",
      source.Ez[x], probe.Ez[x],
      std::hypot(probe.Ex[x] - source.Ex[x], probe.Ey[x] - source.Ey[x], probe.Ez[x] - source.Ez[x]) / scale,
      bare.Ez[x], own_z);
  EXPECT_NEAR(probe.Ex[x], source.Ex[x], 1e-9 * scale);
  EXPECT_NEAR(probe.Ey[x], source.Ey[x], 1e-9 * scale);
  EXPECT_NEAR(probe.Ez[x], source.Ez[x], 1e-9 * scale);
  EXPECT_GT(own_z, 1e-4 * scale);
}

// Physics: the own image is that of a cloud no smaller than the bunch's area per macroparticle, and it is left out
// while there are too few sources to tell that area (docs/spacecharge.md, "The cathode's face"). The first
// macroparticle of an emission, alone on the cathode, spans a degenerate grid (nanometre cells): its own image there
// would be ~1e18 V/m and send it back at once. Setting: one 1 pC source on the cathode, and the same with a second
// one 1 mm away. Reference: no field beyond what the others give (none; the second's, a charge on the cathode with
// its image, none on the cathode either). Tolerance 1e5 V/m, the rounding left by subtracting own fields of ~1e18 V/m
// (measured 4e4 V/m alone, 0.3 V/m with two; the gun's field is ~4e7 V/m).
TEST(SpaceChargeImage, ALoneMacroparticleOnTheCathodeIsNotHeldByItsOwnImage) {
  for (int n : {1, 2}) {
    Ensemble e;
    e.add(0.1e-3, 0.0, 0.0, -1e-12);
    if (n == 2) e.add(-0.9e-3, 0.2e-3, 0.0, -1e-12);
    SpaceChargeSolver solver(config(32, true));
    e.solve(solver);
    std::printf("%d source(s) on the cathode: E_z at the first %.4g V/m\n", n, e.Ez[0]);
    EXPECT_LT(std::abs(e.Ez[0]), 1e5);
  }
}

// Physics: the image is switched off once the bunch's mean z exceeds image_charge_until_z_m. Reference: the solve
// without image. Tolerance: bitwise (the same computation).
TEST(SpaceChargeImage, SwitchedOffBeyondTheConfiguredDistance) {
  Ensemble a, b;
  const double s[3] = {1e-3, 1e-3, 1e-3}, c[3] = {0, 0, 0.2};
  add_gaussian_lattice(a, kQ, s, c, 12, 3.0, 1.0);
  add_gaussian_lattice(b, kQ, s, c, 12, 3.0, 1.0);
  SpaceChargeConfig with = config(32, true);
  with.image_charge_until_z_m = 0.15;
  SpaceChargeSolver sa(with), sb(config(32, false));
  a.solve(sa);
  b.solve(sb);
  EXPECT_EQ(sa.stats().image_solves, 0u);
  EXPECT_EQ(a.Ex, b.Ex);
  EXPECT_EQ(a.Ez, b.Ez);
  EXPECT_EQ(a.By, b.By);
}

// Physics: inactive particles (not yet emitted, lost) neither source a field nor feel one. Reference: the same
// ensemble without them, bitwise; zero fields at the inactive ones.
/// Two copies of a 1 mm Gaussian lattice at z = 1 cm: `b` gets extra particles that must not act as sources.
void same_lattice(Ensemble& a, Ensemble& b) {
  const double s[3] = {1e-3, 1e-3, 1e-3}, c[3] = {0, 0, 0.01};
  add_gaussian_lattice(a, kQ, s, c, 10, 3.0);
  add_gaussian_lattice(b, kQ, s, c, 10, 3.0);
}

/// The fields at a's particles are bitwise those at the same particles of b.
void expect_same_fields_at(const Ensemble& a, const Ensemble& b) {
  for (std::size_t p = 0; p < a.size(); ++p) {
    ASSERT_EQ(a.Ex[p], b.Ex[p]);
    ASSERT_EQ(a.Ez[p], b.Ez[p]);
  }
}

TEST(SpaceChargeFields, InactiveParticlesAreIgnored) {
  Ensemble a, b;
  same_lattice(a, b);
  b.add(0.5, 0.5, 3.0, -1e-9);  // far away and heavy: would change everything if it counted
  b.active.back() = 0;
  b.add(0.0, 0.0, 0.0, -1e-9);
  b.active.back() = 3;  // anything but 1 (source) and 2 (probe) is inactive
  SpaceChargeSolver sa(config(32, true)), sb(config(32, true));
  a.solve(sa);
  b.solve(sb);
  expect_same_fields_at(a, b);
  for (std::size_t p = a.size(); p < b.size(); ++p) {
    EXPECT_EQ(b.Ex[p], 0.0);
    EXPECT_EQ(b.Ey[p], 0.0);
    EXPECT_EQ(b.Ez[p], 0.0);
    EXPECT_EQ(b.Bx[p], 0.0);
  }
}

// Physics: a probe (active = 2, a particle about to be emitted) feels the field but carries no charge. Reference:
// the ensemble without the probe, bitwise at every source; and a probe placed exactly on a source particle (inside
// the bunch, so the grid is unchanged) gets exactly that particle's field (the same CIC interpolation).
TEST(SpaceChargeFields, ProbesFeelTheFieldAndCarryNoCharge) {
  Ensemble a, b;
  same_lattice(a, b);
  const std::size_t on = a.size() / 3;      // an interior source particle
  b.add(a.x[on], a.y[on], a.z[on], -1e-9);  // heavy: would change everything if it counted
  b.active.back() = 2;
  SpaceChargeSolver sa(config(32, true)), sb(config(32, true));
  a.solve(sa);
  b.solve(sb);
  expect_same_fields_at(a, b);
  const std::size_t probe = b.size() - 1;
  EXPECT_NE(b.Ex[probe], 0.0);
  EXPECT_EQ(b.Ex[probe], a.Ex[on]);
  EXPECT_EQ(b.Ey[probe], a.Ey[on]);
  EXPECT_EQ(b.Ez[probe], a.Ez[on]);
  EXPECT_EQ(b.By[probe], a.By[on]);
}

// Physics: with energy bins every bin is solved in its own rest frame on a grid covering the whole bunch, and the
// fields add. Reference: each group solved alone (the other group as zero-charge probes, which leave frame and grid
// unchanged). Tolerance 1e-12 relative to the peak (the same arithmetic summed in another order at most).
TEST(SpaceChargeFields, EnergyBinsSuperpose) {
  const double s[3] = {1e-3, 1e-3, 1e-3}, c1[3] = {0, 0, 0.30}, c2[3] = {0.2e-3, 0, 0.302};
  auto build = [&](Ensemble& e, double q1, double q2) {
    add_gaussian_lattice(e, q1, s, c1, 12, 3.0, 1.0);   // gamma 1.41
    add_gaussian_lattice(e, q2, s, c2, 12, 3.0, 10.0);  // gamma 10.05
  };
  Ensemble both, first, second;
  build(both, kQ, kQ);
  build(first, kQ, 0.0);
  build(second, 0.0, kQ);
  SpaceChargeConfig binned = config(32);
  binned.energy_bins = 2;
  binned.max_bin_spread = 0.5;
  SpaceChargeSolver sb(binned), s1(config(32)), s2(config(32));
  both.solve(sb);
  first.solve(s1);
  second.solve(s2);
  EXPECT_EQ(sb.stats().bins_used, 2);
  double worst = 0, peak = 0;
  for (std::size_t p = 0; p < both.size(); ++p) {
    const double ex = first.Ex[p] + second.Ex[p], ez = first.Ez[p] + second.Ez[p], by = first.By[p] + second.By[p];
    worst = std::max({worst, std::abs(both.Ex[p] - ex), std::abs(both.Ez[p] - ez), std::abs(both.By[p] - by) * kLight});
    peak = std::max(peak, std::hypot(both.Ex[p], both.Ez[p]));
  }
  EXPECT_LT(worst / peak, 1e-12);
  // Bins differ: the two groups' frames are far apart, so the binned field is not the single-frame one.
  SpaceChargeSolver single(config(32));
  Ensemble one;
  build(one, kQ, kQ);
  one.solve(single);
  double diff = 0;
  for (std::size_t p = 0; p < both.size(); ++p) diff = std::max(diff, std::abs(one.Ex[p] - both.Ex[p]));
  EXPECT_GT(diff / peak, 0.05);
}

// ---------------------------------------------------------------------------------------------------------------
// Physics: the charge filter (SpaceChargeConfig::filter) is a low-pass of the gridded charge. On a smooth bunch
// (the Gaussian lattice) it must leave the field as it is, up to its own smoothing; on a bunch of few macroparticles
// (5000 drawn at random from the same Gaussian, 0.15 per cell of 32^3) it removes the grid-scale part of the shot
// noise, and only that: most of the sample's deviation from the smooth field is at the bunch's own scales (k sigma
// < 3, where a filter that keeps the physics passes everything), which only more particles or a quiet sample
// lower. Reference: the Coulomb quadrature (sc_support.hpp), rms over the probes of |E - E_ref| / peak, mean over
// three samples. Measured: lattice none 0.0354, compensated 0.0363, low-pass (half the Nyquist wavenumber)
// 0.0354; random samples none 0.0672, compensated 0.0641, low-pass 0.0635 (-4.6% and -5.5%). Tolerances: the
// lattice's change at most 3x the measured (0.003 of peak, and 0.001 for the low-pass, whose cut is above the
// Gaussian's spectrum); each filter lowers the noisy error by at least 2% (measured 4.6-5.5%, seeds averaged).
struct FilterErrors {
  double smooth = 0, noisy = 0;
};

FilterErrors filter_errors(physics::ChargeFilter filter, double cutoff) {
  const double s[3] = {1e-3, 1e-3, 1e-3}, c[3] = {0, 0, 0.5};
  const auto probes = axis_probes(s, 2.5, 10);
  std::vector<Vec> ref;
  for (const auto& p : probes) ref.push_back(gaussian_field(kQ, s, p.data()));
  double peak = 0;
  for (const auto& v : ref) peak = std::max(peak, std::hypot(v[0], v[1], v[2]));
  auto rms_error = [&](Ensemble& e, std::size_t first) {
    SpaceChargeConfig cfg = config(32);
    cfg.filter = filter;
    cfg.filter_cutoff = cutoff;
    for (const auto& p : probes) e.add(p[0], p[1], c[2] + p[2], 0.0);
    SpaceChargeSolver solver(cfg);
    e.solve(solver);
    double sum = 0;
    for (std::size_t i = 0; i < ref.size(); ++i) {
      const std::size_t k = first + i;
      const double d = std::hypot(e.Ex[k] - ref[i][0], e.Ey[k] - ref[i][1], e.Ez[k] - ref[i][2]) / peak;
      sum += d * d;
    }
    return std::sqrt(sum / static_cast<double>(ref.size()));
  };
  FilterErrors out;
  {
    Ensemble e;
    add_gaussian_lattice(e, kQ, s, c, 64, 4.0);
    out.smooth = rms_error(e, e.size());
  }
  for (std::uint64_t seed : {1, 2, 3}) {
    Ensemble e;
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> g(0.0, 1.0);
    const int n = 5000;
    for (int k = 0; k < n; ++k) e.add(s[0] * g(rng), s[1] * g(rng), c[2] + s[2] * g(rng), kQ / n);
    out.noisy += rms_error(e, e.size()) / 3.0;
  }
  return out;
}

TEST(SpaceChargeFields, ChargeFilterRemovesShotNoiseAndKeepsTheSmoothField) {
  const auto none = filter_errors(physics::ChargeFilter::none, 0.5);
  const auto comp = filter_errors(physics::ChargeFilter::compensated, 0.5);
  const auto low = filter_errors(physics::ChargeFilter::lowpass, 0.5);
  std::printf(
      "rms |E - E_ref| / peak, 32^3: lattice none %.5f compensated %.5f lowpass(0.5) %.5f; "
      "5000 random none %.4f compensated %.4f lowpass(0.5) %.4f\n",
      none.smooth, comp.smooth, low.smooth, none.noisy, comp.noisy, low.noisy);
  EXPECT_LT(std::abs(comp.smooth - none.smooth), 0.003);
  EXPECT_LT(std::abs(low.smooth - none.smooth), 0.001);
  EXPECT_LT(comp.noisy, 0.98 * none.noisy);
  EXPECT_LT(low.noisy, 0.98 * none.noisy);
}

}  // namespace
