#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Internals of the space-charge solver (physics/src/spacecharge*.cpp only): the integrated Green's function and the
// zero-padded (Hockney) FFT convolution on the doubled grid.

#include <complex>
#include <cstddef>
#include <vector>

namespace photoinj::physics::sc_detail {

/// Cell average of 1/r, (1/V) * integral over the box |x - X| <= hx/2, |y - Y| <= hy/2, |z - Z| <= hz/2 of
/// dV / sqrt(x^2 + y^2 + z^2), 1/m. Closed form of the triple antiderivative (Qiang et al., PRST-AB 9, 044204
/// (2006); the same integral as Abell/Mayes' OpenSpaceCharge) at the 8 corners.
double cell_average_inverse_r(double X, double Y, double Z, double hx, double hy, double hz);

/// The same average from the midpoint rule with its second-order correction,
/// 1/R + sum_i h_i^2 (3 X_i^2 - R^2) / (24 R^5); the next term is O((h/R)^4) relative.
double cell_average_inverse_r_far(double X, double Y, double Z, double hx, double hy, double hz);

/// Fills g with the integrated Green's function on Hockney's doubled grid, using its evenness in x and y: g holds
/// (nx + 1) * (ny + 1) * 2nz values, entry (ax, ay, m) at (ax * (ny + 1) + ay) * 2nz + m, the cell average of 1/r at
/// offset (ax hx, ay hy, d hz + z_shift) with d = m for m <= nz and m - 2nz above (the slot m == nz is never used by
/// the convolution). The doubled grid's entry (i, j, m) is entry (min(i, 2nx - i), min(j, 2ny - j), m).
/// Cells whose centre is closer than kNearCells times the largest spacing use the exact corner formula, the others
/// the far formula. z_shift = 0 gives the bunch's own (even) Green's function; z_shift != 0 the shifted one for the
/// image bunch.
void integrated_green(int nx, int ny, int nz, double hx, double hy, double hz, double z_shift, double* g);

/// Distance (in units of the largest cell size) from which the far formula replaces the exact one.
inline constexpr double kNearCells = 8.0;

/// The cathode's face on a cathode-anchored grid (nodes at s_k = (k - 1/2) hs: the cathode plane s = 0 is the face
/// between nodes 0 and 1, and the image grid, the bunch grid's mirror, lies on the same lattice). Two local
/// corrections of the grid field near that face, both tabulated once per spacing from the exact cell average of 1/r
/// (the integrated Green's function's own kernel), so that they are consistent with the convolution:
///  * the field on the face. A node's charge is uniform over its cell in the integrated-Green's-function model; the
///    charge of node 1 fills [0, hs], right against the face. E_z at the face from the difference -(phi_1 - phi_0)/hs
///    is the mean field over [-hs/2, hs/2], which misses a quarter of that layer's field in the 1-D limit (the field
///    falls linearly through the layer). face_kernel is, per coulomb at a node of layers 1..3 and transverse offset
///    (di, dj), the exact face field of its cell and its image minus the difference estimate: adding it to the
///    difference gives the face field of the deposited charge exactly.
///  * the self-field of a macroparticle near the cathode: its own deposit and own image act on it (an attraction to
///    the cathode of order q / (eps0 hx hy), which is an artefact of the macro-charge: it falls as 1/N). The
///    potentials of a unit charge at a node, bunch and image parts, let the tracker subtract it exactly.
class CathodeFace {
 public:
  static constexpr int kReach = 2;   ///< transverse offsets |di|, |dj| <= kReach in face_kernel
  static constexpr int kLayers = 3;  ///< node layers k = 1 .. kLayers in face_kernel
  static constexpr int kDepth = 8;   ///< z offsets tabulated for the potentials: |dk| <= kDepth
  CathodeFace(double hx, double hy, double hs);
  double hx() const { return hx_; }
  double hy() const { return hy_; }
  double hs() const { return hs_; }
  /// E_z at the face (V/m per C of charge at node layer k, offset (di, dj)): exact minus the difference estimate.
  double face_kernel(int di, int dj, int k) const;
  /// Potential (V per C) at a node of a unit charge at another node di, dj, dk = (a - b) away (the bunch's own
  /// integrated Green's function, times 1/(4 pi eps0)).
  double bunch_potential(int di, int dj, int dk) const;
  /// Potential (V per C) at node a of the image of a unit charge at node b: -1/(4 pi eps0) times the cell average of
  /// 1/r at the distance (ka + kb - 1) hs in z between a and b's mirror.
  double image_potential(int di, int dj, int ka_plus_kb) const;

 private:
  double green(int di, int dj, int dk) const;  // kC * cell average of 1/r at (di hx, dj hy, dk hs)
  double hx_, hy_, hs_;
  std::vector<double> table_;  // green(|di|, |dj|, |dk|) for |di|, |dj| <= kReach + 2, |dk| <= 2 kDepth
  std::vector<double> face_;   // face_kernel(di, dj, k), |di|, |dj| <= kReach, k = 1 .. kLayers
};

/// Open-boundary convolution on the doubled grid by FFTW with one-dimensional single-threaded plans executed over
/// lines by OpenMP: every line is transformed by the same plan whatever the thread count, so results are bitwise
/// identical for any number of threads. The zero padding is pruned: only lines that hold data are transformed.
/// Spectrum layout: (ix * 2ny + iy) * kzp + kz, kz < nz + 1, kzp = nz + 1 rounded up to even (alignment).
class DoubledFft {
 public:
  DoubledFft(int nx, int ny, int nz);
  ~DoubledFft();
  DoubledFft(const DoubledFft&) = delete;
  DoubledFft& operator=(const DoubledFft&) = delete;

  std::size_t spectrum_size() const { return static_cast<std::size_t>(mx_) * my_ * kzp_; }
  int kz() const { return nz_ + 1; }
  int kzp() const { return kzp_; }
  int mx() const { return mx_; }
  int my() const { return my_; }
  int mz() const { return mz_; }

  /// Forward transform of a compact nx * ny * nz real grid (zero-padded to the doubled grid).
  void forward_compact(const double* rho, std::complex<double>* spec);
  /// Forward transform of a doubled real grid that is even in x and y, given as its (nx + 1) * (ny + 1) * 2nz
  /// corner (the layout of integrated_green). Evenness prunes the work: z lines only for x, y <= n (the others are
  /// copies), y only for x <= n, x only for the q <= ny columns kept (about 40% of a full transform). Writes the
  /// reduced spectrum, entry (p', q', r) at (p' * (ny + 1) + q') * kzp + r for p' <= nx, q' <= ny; the full spectrum's
  /// (p, q, r) is (min(p, 2nx - p), min(q, 2ny - q), r).
  void forward_even_xy(const double* g, std::complex<double>* reduced);
  std::size_t reduced_size() const { return static_cast<std::size_t>(nx_ + 1) * (ny_ + 1) * kzp_; }
  /// Inverse transform (unnormalized); writes the compact nx * ny * nz corner; spec is destroyed.
  void inverse_compact(std::complex<double>* spec, double* out);

  /// The whole convolution phi = IFFT(Ghat * FFT(rho)) (unnormalized: the normalization is in ghat) in one OpenMP
  /// region with two barriers: [per x plane: z and y forward] | [per pair of y columns q, 2ny - q: x forward,
  /// multiply, x inverse] | [per x plane: y and z inverse]. ghat is the real reduced spectrum of an even Green's
  /// function (layout of forward_even_xy). With `image` the image potential is computed too, from the same charge
  /// spectrum: image spectrum (p, q, r) = img_phase[r] * conj(spectrum((-p), (-q), r)) * img_ghat(p, q, r) (the
  /// charge reversed in z and negated; img_phase holds the phase, sign and normalization), img_ghat the complex
  /// reduced spectrum of the shifted Green's function.
  struct Image {
    const std::complex<double>* ghat = nullptr;
    const std::complex<double>* phase = nullptr;  // kz values
    std::complex<double>* spectrum = nullptr;     // work space (alloc_spectrum)
    double* phi = nullptr;                        // nx * ny * nz result
  };
  void convolve(const double* rho, const double* ghat, std::complex<double>* spec, double* phi,
                const Image* image = nullptr);

  /// Allocates a spectrum with FFTW's alignment.
  std::complex<double>* alloc_spectrum() const;
  static void free_spectrum(std::complex<double>* p);

 private:
  void pass_z_forward(const double* src, int lines_x, int lines_y, int src_ny, int src_nz, std::complex<double>* spec,
                      int out_ny);
  void pass_y(std::complex<double>* spec, int lines_x, bool forward);
  void pass_x(std::complex<double>* spec, bool forward);
  double* thread_buffer(int thread);
  void ensure_buffers();

  int nx_, ny_, nz_, mx_, my_, mz_, kzp_;
  void* plan_r2c_ = nullptr;
  void* plan_c2r_ = nullptr;
  void* plan_y_fwd_ = nullptr;
  void* plan_y_bwd_ = nullptr;
  void* plan_x_fwd_ = nullptr;
  void* plan_x_bwd_ = nullptr;
  std::complex<double>* scratch_ = nullptr;  // full spectrum for forward_even_xy
  std::vector<double*> buffers_;
};

}  // namespace photoinj::physics::sc_detail
