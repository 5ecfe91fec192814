// SPDX-License-Identifier: GPL-3.0-or-later
// Hockney's doubled-grid convolution by FFTW3 (Hockney & Eastwood, "Computer Simulation Using Particles", ch. 6;
// Qiang et al., PRST-AB 9, 044204 (2006)). The 3-D transform is done as three passes of 1-D transforms:
//   forward: z (real to complex, only the nx * ny lines that hold charge), y (only the nx planes that hold
//   charge), x (all lines); inverse: x (all), y (only the nx planes whose result is kept), z (complex to real,
//   only the nx * ny lines kept).
// Pruning the zero padding saves about 40% of a full 3-D transform. Each pass executes one single-threaded plan
// over many lines in an OpenMP loop: the arithmetic of a line does not depend on the thread that runs it, so the
// result is bitwise the same for any thread count (FFTW's own threaded plans may choose a different algorithm for
// a different thread count). Plans are created once per grid size under a mutex (FFTW's planner is not
// thread-safe) with FFTW_ESTIMATE (deterministic planning: FFTW_MEASURE could pick a different plan, and so
// different rounding, from run to run).

#include <fftw3.h>
#include <omp.h>

#include <algorithm>
#include <cstring>
#include <mutex>

#include "photoinj/common/error.hpp"
#include "spacecharge_detail.hpp"

namespace photoinj::physics::sc_detail {

namespace {
std::mutex& planner_mutex() {
  static std::mutex m;
  return m;
}
fftw_plan as_plan(void* p) { return static_cast<fftw_plan>(p); }
fftw_complex* as_fftw(std::complex<double>* p) { return reinterpret_cast<fftw_complex*>(p); }
}  // namespace

DoubledFft::DoubledFft(int nx, int ny, int nz)
    : nx_(nx), ny_(ny), nz_(nz), mx_(2 * nx), my_(2 * ny), mz_(2 * nz), kzp_((nz + 1) % 2 == 0 ? nz + 1 : nz + 2) {
  std::lock_guard<std::mutex> lock(planner_mutex());
  // FFTW's thread support (fftw3_omp) once per process: a thread-safe planner in case other code plans too. Our
  // plans are single-threaded (the parallelism is over lines, see above), so set 1 thread before planning.
  static const bool threads_ready = [] {
    if (!fftw_init_threads()) throw Error("space charge: fftw_init_threads failed");
    fftw_make_planner_thread_safe();
    return true;
  }();
  (void)threads_ready;
  fftw_plan_with_nthreads(1);
  double* rbuf = fftw_alloc_real(static_cast<std::size_t>(mz_));
  fftw_complex* cline = fftw_alloc_complex(static_cast<std::size_t>(kzp_));
  fftw_complex* spec = fftw_alloc_complex(spectrum_size());
  if (!rbuf || !cline || !spec) throw Error("space charge: FFTW could not allocate the doubled grid");
  const unsigned flags = FFTW_ESTIMATE;
  plan_r2c_ = fftw_plan_dft_r2c_1d(mz_, rbuf, cline, flags);
  plan_c2r_ = fftw_plan_dft_c2r_1d(mz_, cline, rbuf, flags);
  const int kz = nz_ + 1;
  // y pass: one block of my * kzp values, transform along y (stride kzp) for each of the kz columns (dist 1).
  plan_y_fwd_ = fftw_plan_many_dft(1, &my_, kz, spec, nullptr, kzp_, 1, spec, nullptr, kzp_, 1, FFTW_FORWARD, flags);
  plan_y_bwd_ = fftw_plan_many_dft(1, &my_, kz, spec, nullptr, kzp_, 1, spec, nullptr, kzp_, 1, FFTW_BACKWARD, flags);
  // x pass: for one iy, transform along x (stride my * kzp) for each of the kz columns (dist 1).
  const int sx = my_ * kzp_;
  plan_x_fwd_ = fftw_plan_many_dft(1, &mx_, kz, spec, nullptr, sx, 1, spec, nullptr, sx, 1, FFTW_FORWARD, flags);
  plan_x_bwd_ = fftw_plan_many_dft(1, &mx_, kz, spec, nullptr, sx, 1, spec, nullptr, sx, 1, FFTW_BACKWARD, flags);
  fftw_free(rbuf);
  fftw_free(cline);
  fftw_free(spec);
  if (!plan_r2c_ || !plan_c2r_ || !plan_y_fwd_ || !plan_y_bwd_ || !plan_x_fwd_ || !plan_x_bwd_)
    throw Error("space charge: FFTW could not create the plans for the doubled grid");
}

DoubledFft::~DoubledFft() {
  std::lock_guard<std::mutex> lock(planner_mutex());
  for (void* p : {plan_r2c_, plan_c2r_, plan_y_fwd_, plan_y_bwd_, plan_x_fwd_, plan_x_bwd_})
    if (p) fftw_destroy_plan(as_plan(p));
  for (double* b : buffers_) fftw_free(b);
  if (scratch_) fftw_free(scratch_);
}

std::complex<double>* DoubledFft::alloc_spectrum() const {
  auto* p = reinterpret_cast<std::complex<double>*>(fftw_alloc_complex(spectrum_size()));
  if (!p) throw Error("space charge: FFTW could not allocate a spectrum");
  std::memset(static_cast<void*>(p), 0, spectrum_size() * sizeof(std::complex<double>));
  return p;
}

void DoubledFft::free_spectrum(std::complex<double>* p) { fftw_free(p); }

double* DoubledFft::thread_buffer(int thread) { return buffers_[static_cast<std::size_t>(thread)]; }

void DoubledFft::ensure_buffers() {
  const int nthreads = omp_get_max_threads();
  while (static_cast<int>(buffers_.size()) < nthreads) {
    double* b = fftw_alloc_real(static_cast<std::size_t>(mz_));
    if (!b) throw Error("space charge: FFTW could not allocate a line buffer");
    buffers_.push_back(b);
  }
}

void DoubledFft::pass_z_forward(const double* src, int lines_x, int lines_y, int src_ny, int src_nz,
                                std::complex<double>* spec, int out_ny) {
  ensure_buffers();
  const long lines = static_cast<long>(lines_x) * lines_y;
#pragma omp parallel for schedule(static)
  for (long L = 0; L < lines; ++L) {
    const long ix = L / lines_y, iy = L % lines_y;
    double* buf = thread_buffer(omp_get_thread_num());
    const double* line = src + (ix * src_ny + iy) * src_nz;
    for (int k = 0; k < src_nz; ++k) buf[k] = line[k];
    for (int k = src_nz; k < mz_; ++k) buf[k] = 0.0;
    std::complex<double>* out = spec + (ix * out_ny + iy) * kzp_;
    fftw_execute_dft_r2c(as_plan(plan_r2c_), buf, as_fftw(out));
    for (int k = nz_ + 1; k < kzp_; ++k) out[k] = 0.0;
  }
}

void DoubledFft::pass_y(std::complex<double>* spec, int lines_x, bool forward) {
  fftw_plan p = as_plan(forward ? plan_y_fwd_ : plan_y_bwd_);
#pragma omp parallel for schedule(static)
  for (int ix = 0; ix < lines_x; ++ix) {
    fftw_complex* block = as_fftw(spec + static_cast<std::size_t>(ix) * my_ * kzp_);
    fftw_execute_dft(p, block, block);
  }
}

void DoubledFft::pass_x(std::complex<double>* spec, bool forward) {
  fftw_plan p = as_plan(forward ? plan_x_fwd_ : plan_x_bwd_);
#pragma omp parallel for schedule(static)
  for (int iy = 0; iy < my_; ++iy) {
    fftw_complex* block = as_fftw(spec + static_cast<std::size_t>(iy) * kzp_);
    fftw_execute_dft(p, block, block);
  }
}

void DoubledFft::forward_compact(const double* rho, std::complex<double>* spec) {
  pass_z_forward(rho, nx_, ny_, ny_, nz_, spec, my_);
  // The padded half in y of the planes that hold charge, and the padded half in x, are zero.
  const std::size_t row = static_cast<std::size_t>(kzp_);
#pragma omp parallel for schedule(static)
  for (int ix = 0; ix < nx_; ++ix)
    std::memset(static_cast<void*>(spec + (static_cast<std::size_t>(ix) * my_ + ny_) * row), 0,
                static_cast<std::size_t>(my_ - ny_) * row * sizeof(std::complex<double>));
  pass_y(spec, nx_, true);
  std::memset(static_cast<void*>(spec + static_cast<std::size_t>(nx_) * my_ * row), 0,
              static_cast<std::size_t>(mx_ - nx_) * my_ * row * sizeof(std::complex<double>));
  pass_x(spec, true);
}

void DoubledFft::forward_even_xy(const double* g, std::complex<double>* reduced) {
  ensure_buffers();
  const int tx = nx_ + 1, ty = ny_ + 1;
  if (!scratch_) scratch_ = alloc_spectrum();
  std::complex<double>* w = scratch_;
  const std::size_t row = static_cast<std::size_t>(kzp_), plane = static_cast<std::size_t>(my_) * row;
  const std::size_t bytes = row * sizeof(std::complex<double>);
  fftw_plan r2c = as_plan(plan_r2c_), yf = as_plan(plan_y_fwd_), xf = as_plan(plan_x_fwd_);
#pragma omp parallel
  {
    double* buf = thread_buffer(omp_get_thread_num());
    // Per distinct x plane: z of the (ny + 1) distinct lines, the mirrored rows in y as copies (the data is even in
    // y), y forward.
#pragma omp for schedule(static)
    for (int ix = 0; ix < tx; ++ix) {
      std::complex<double>* P = w + static_cast<std::size_t>(ix) * plane;
      for (int iy = 0; iy < ty; ++iy) {
        const double* line = g + (static_cast<std::size_t>(ix) * ty + iy) * mz_;
        for (int k = 0; k < mz_; ++k) buf[k] = line[k];
        std::complex<double>* out = P + static_cast<std::size_t>(iy) * row;
        fftw_execute_dft_r2c(r2c, buf, as_fftw(out));
        for (int k = nz_ + 1; k < kzp_; ++k) out[k] = 0.0;
      }
      for (int iy = ty; iy < my_; ++iy)
        std::memcpy(static_cast<void*>(P + static_cast<std::size_t>(iy) * row),
                    P + static_cast<std::size_t>(my_ - iy) * row, bytes);
      fftw_execute_dft(yf, as_fftw(P), as_fftw(P));
    }
    // Per kept column q <= ny (the result is even in q): the mirrored planes' rows as copies (even in x), x forward,
    // the kept rows p <= nx into the reduced layout.
#pragma omp for schedule(static)
    for (int iy = 0; iy < ty; ++iy) {
      for (int ix = tx; ix < mx_; ++ix)
        std::memcpy(static_cast<void*>(w + static_cast<std::size_t>(ix) * plane + iy * row),
                    w + static_cast<std::size_t>(mx_ - ix) * plane + iy * row, bytes);
      fftw_execute_dft(xf, as_fftw(w + iy * row), as_fftw(w + iy * row));
      for (int ix = 0; ix < tx; ++ix)
        std::memcpy(static_cast<void*>(reduced + (static_cast<std::size_t>(ix) * ty + iy) * row),
                    w + static_cast<std::size_t>(ix) * plane + iy * row, bytes);
    }
  }
}

void DoubledFft::inverse_compact(std::complex<double>* spec, double* out) {
  pass_x(spec, false);
  pass_y(spec, nx_, false);
  ensure_buffers();
  const long lines = static_cast<long>(nx_) * ny_;
#pragma omp parallel for schedule(static)
  for (long L = 0; L < lines; ++L) {
    const long ix = L / ny_, iy = L % ny_;
    double* buf = thread_buffer(omp_get_thread_num());
    fftw_execute_dft_c2r(as_plan(plan_c2r_), as_fftw(spec + (ix * my_ + iy) * kzp_), buf);
    double* line = out + L * nz_;
    for (int k = 0; k < nz_; ++k) line[k] = buf[k];
  }
}

void DoubledFft::convolve(const double* rho, const double* ghat, std::complex<double>* spec, double* phi,
                          const Image* image) {
  ensure_buffers();
  const std::size_t row = static_cast<std::size_t>(kzp_), plane = static_cast<std::size_t>(my_) * row;
  const int kz = nz_ + 1, ty = ny_ + 1;
  fftw_plan r2c = as_plan(plan_r2c_), c2r = as_plan(plan_c2r_);
  fftw_plan yf = as_plan(plan_y_fwd_), yb = as_plan(plan_y_bwd_), xf = as_plan(plan_x_fwd_), xb = as_plan(plan_x_bwd_);
  std::complex<double>* ispec = image ? image->spectrum : nullptr;
#pragma omp parallel
  {
    double* buf = thread_buffer(omp_get_thread_num());
    // 1. Per x plane: z (real to complex) of the lines holding charge, zero rows, y forward; planes >= nx are zero.
#pragma omp for schedule(static)
    for (int ix = 0; ix < mx_; ++ix) {
      std::complex<double>* P = spec + static_cast<std::size_t>(ix) * plane;
      if (ix >= nx_) {
        std::memset(static_cast<void*>(P), 0, plane * sizeof(std::complex<double>));
        continue;
      }
      for (int iy = 0; iy < ny_; ++iy) {
        const double* line = rho + (static_cast<std::size_t>(ix) * ny_ + iy) * nz_;
        for (int k = 0; k < nz_; ++k) buf[k] = line[k];
        for (int k = nz_; k < mz_; ++k) buf[k] = 0.0;
        std::complex<double>* out = P + static_cast<std::size_t>(iy) * row;
        fftw_execute_dft_r2c(r2c, buf, as_fftw(out));
        for (int k = kz; k < kzp_; ++k) out[k] = 0.0;
      }
      std::memset(static_cast<void*>(P + static_cast<std::size_t>(ny_) * row), 0,
                  static_cast<std::size_t>(my_ - ny_) * row * sizeof(std::complex<double>));
      fftw_execute_dft(yf, as_fftw(P), as_fftw(P));
    }
    // 2. Per pair of columns (q, my - q): x forward, image spectrum, multiply, x inverse.
#pragma omp for schedule(static)
    for (int q = 0; q <= ny_; ++q) {
      const int qm = (my_ - q) % my_;
      const int cols[2] = {q, qm};
      const int ncols = (qm == q) ? 1 : 2;
      for (int c = 0; c < ncols; ++c)
        fftw_execute_dft(xf, as_fftw(spec + cols[c] * row), as_fftw(spec + cols[c] * row));
      if (image) {
        for (int c = 0; c < ncols; ++c) {
          const int qq = cols[c], qn = (my_ - qq) % my_, qr = std::min(qq, my_ - qq);
          for (int p = 0; p < mx_; ++p) {
            const int pn = (mx_ - p) % mx_, pr = std::min(p, mx_ - p);
            const std::complex<double>* src = spec + static_cast<std::size_t>(pn) * plane + qn * row;
            const std::complex<double>* gi = image->ghat + (static_cast<std::size_t>(pr) * ty + qr) * row;
            std::complex<double>* dst = ispec + static_cast<std::size_t>(p) * plane + qq * row;
            for (int r = 0; r < kz; ++r) dst[r] = image->phase[r] * std::conj(src[r]) * gi[r];
          }
        }
      }
      for (int c = 0; c < ncols; ++c) {
        const int qq = cols[c], qr = std::min(qq, my_ - qq);
        for (int p = 0; p < mx_; ++p) {
          std::complex<double>* x = spec + static_cast<std::size_t>(p) * plane + qq * row;
          const double* g = ghat + (static_cast<std::size_t>(std::min(p, mx_ - p)) * ty + qr) * row;
          for (int r = 0; r < kz; ++r) x[r] *= g[r];
        }
        fftw_execute_dft(xb, as_fftw(spec + qq * row), as_fftw(spec + qq * row));
        if (image) fftw_execute_dft(xb, as_fftw(ispec + qq * row), as_fftw(ispec + qq * row));
      }
    }
    // 3. Per x plane kept: y inverse, z (complex to real) of the lines kept.
#pragma omp for schedule(static)
    for (int ix = 0; ix < nx_; ++ix) {
      for (int which = 0; which < (image ? 2 : 1); ++which) {
        std::complex<double>* P = (which == 0 ? spec : ispec) + static_cast<std::size_t>(ix) * plane;
        double* out = which == 0 ? phi : image->phi;
        fftw_execute_dft(yb, as_fftw(P), as_fftw(P));
        for (int iy = 0; iy < ny_; ++iy) {
          fftw_execute_dft_c2r(c2r, as_fftw(P + static_cast<std::size_t>(iy) * row), buf);
          double* line = out + (static_cast<std::size_t>(ix) * ny_ + iy) * nz_;
          for (int k = 0; k < nz_; ++k) line[k] = buf[k];
        }
      }
    }
  }
}

}  // namespace photoinj::physics::sc_detail
