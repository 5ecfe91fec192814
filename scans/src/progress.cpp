// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/scans/progress.hpp"

#include <unistd.h>

#include <cmath>

namespace photoinj::scans {

Progress::Progress(std::size_t total, std::size_t already, Mode mode, std::FILE* out, double line_every_pct)
    : total_(total), already_(already), mode_(mode), out_(out), line_every_pct_(line_every_pct) {
  if (mode_ == Mode::Auto) mode_ = ::isatty(::fileno(out_)) ? Mode::Bar : Mode::Lines;
  start_ = last_draw_ = std::chrono::steady_clock::now();
  const double pct0 = total_ ? 100.0 * static_cast<double>(already_) / static_cast<double>(total_) : 100.0;
  next_pct_ = (std::floor(pct0 / line_every_pct_) + 1.0) * line_every_pct_;
}

std::string Progress::duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  char buf[32];
  const long t = std::lround(s);
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t % 3600) / 60);
  else if (t >= 60)
    std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  else
    std::snprintf(buf, sizeof buf, "%lds", t);
  return buf;
}

std::string Progress::status_text(std::size_t done, std::size_t failed, double elapsed) const {
  const std::size_t now = done > already_ ? done - already_ : 0;
  const double rate_per_s = elapsed > 0 ? static_cast<double>(now) / elapsed : 0.0;
  const double eta = rate_per_s > 0 ? static_cast<double>(total_ - std::min(done, total_)) / rate_per_s : NAN;
  char buf[160];
  const double pct = total_ ? 100.0 * static_cast<double>(done) / static_cast<double>(total_) : 100.0;
  std::snprintf(buf, sizeof buf, "%zu/%zu points (%.0f%%), %.1f points/min, %s %s%s", done, total_, pct,
                60.0 * rate_per_s, done >= total_ ? "took" : "ETA",
                done >= total_ ? duration(elapsed).c_str() : duration(eta).c_str(),
                failed ? (", " + std::to_string(failed) + " failed").c_str() : "");
  return buf;
}

void Progress::update(std::size_t done, std::size_t failed) {
  if (mode_ == Mode::Off) return;
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  if (mode_ == Mode::Bar) {
    if (drawn_ && std::chrono::duration<double>(now - last_draw_).count() < 0.2 && done < total_) return;
    last_draw_ = now;
    drawn_ = true;
    constexpr int width = 30;
    const double frac = total_ ? static_cast<double>(done) / static_cast<double>(total_) : 1.0;
    const int fill = static_cast<int>(std::lround(frac * width));
    std::string bar(static_cast<std::size_t>(fill), '#');
    bar += std::string(static_cast<std::size_t>(width - fill), '.');
    std::fprintf(out_, "\r\033[Kscan [%s] %s", bar.c_str(), status_text(done, failed, elapsed).c_str());
    std::fflush(out_);
    return;
  }
  const double pct = total_ ? 100.0 * static_cast<double>(done) / static_cast<double>(total_) : 100.0;
  if (pct + 1e-9 < next_pct_ || done >= total_) return;  // the final line comes from finish()
  next_pct_ = (std::floor(pct / line_every_pct_ + 1e-9) + 1.0) * line_every_pct_;
  std::fprintf(out_, "scan: %s\n", status_text(done, failed, elapsed).c_str());
  std::fflush(out_);
}

void Progress::finish(std::size_t done, std::size_t failed) {
  if (mode_ == Mode::Off) return;
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  if (mode_ == Mode::Bar) std::fprintf(out_, "\r\033[K");
  std::fprintf(out_, "scan: %s\n", status_text(done, failed, elapsed).c_str());
  std::fflush(out_);
}

}  // namespace photoinj::scans
