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

void DoubledFft::pass_z_forward(const double* src, int lines_x, int lines_y, int src_ny, int src_nz,
                                std::complex<double>* spec, int out_ny) {
  const int nthreads = omp_get_max_threads();
  while (static_cast<int>(buffers_.size()) < nthreads) {
    double* b = fftw_alloc_real(static_cast<std::size_t>(mz_));
    if (!b) throw Error("space charge: FFTW could not allocate a line buffer");
    buffers_.push_back(b);
  }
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
  const int tx = nx_ + 1, ty = ny_ + 1;
  if (!scratch_) scratch_ = alloc_spectrum();
  std::complex<double>* w = scratch_;
  const std::size_t row = static_cast<std::size_t>(kzp_), bytes = row * sizeof(std::complex<double>);
  // z: only the (nx + 1)(ny + 1) distinct lines; the mirrored rows in y are copies (the data is even in y).
  pass_z_forward(g, tx, ty, ty, mz_, w, my_);
#pragma omp parallel for schedule(static)
  for (int ix = 0; ix < tx; ++ix)
    for (int iy = ty; iy < my_; ++iy)
      std::memcpy(static_cast<void*>(w + (static_cast<std::size_t>(ix) * my_ + iy) * row),
                  w + (static_cast<std::size_t>(ix) * my_ + (my_ - iy)) * row, bytes);
  // y: only the nx + 1 distinct planes; the mirrored planes in x are copies, needed only for q <= ny (the result is
  // even in q, so the x pass runs on those columns only).
  pass_y(w, tx, true);
#pragma omp parallel for schedule(static)
  for (int ix = tx; ix < mx_; ++ix)
    std::memcpy(static_cast<void*>(w + static_cast<std::size_t>(ix) * my_ * row),
                w + static_cast<std::size_t>(mx_ - ix) * my_ * row, static_cast<std::size_t>(ty) * bytes);
  fftw_plan p = as_plan(plan_x_fwd_);
#pragma omp parallel for schedule(static)
  for (int iy = 0; iy < ty; ++iy) {
    fftw_complex* block = as_fftw(w + static_cast<std::size_t>(iy) * kzp_);
    fftw_execute_dft(p, block, block);
  }
#pragma omp parallel for schedule(static)
  for (int ix = 0; ix < tx; ++ix)
    std::memcpy(static_cast<void*>(reduced + static_cast<std::size_t>(ix) * ty * row),
                w + static_cast<std::size_t>(ix) * my_ * row, static_cast<std::size_t>(ty) * bytes);
}

void DoubledFft::inverse_compact(std::complex<double>* spec, double* out) {
  pass_x(spec, false);
  pass_y(spec, nx_, false);
  const int nthreads = omp_get_max_threads();
  while (static_cast<int>(buffers_.size()) < nthreads) {
    double* b = fftw_alloc_real(static_cast<std::size_t>(mz_));
    if (!b) throw Error("space charge: FFTW could not allocate a line buffer");
    buffers_.push_back(b);
  }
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

}  // namespace photoinj::physics::sc_detail
