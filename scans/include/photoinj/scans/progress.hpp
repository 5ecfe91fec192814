#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Scan progress on stderr: on a terminal a one-line bar redrawn in place (points done, rate, ETA); otherwise (a log
// file, a batch job) a plain line every few percent, so that logs stay readable.

#include <chrono>
#include <cstddef>
#include <cstdio>
#include <string>

namespace photoinj::scans {

class Progress {
 public:
  enum class Mode { Auto, Bar, Lines, Off };
  /// `total`: points this scan will have done at the end (of its shard); `already`: done before this run.
  Progress(std::size_t total, std::size_t already, Mode mode, std::FILE* out = stderr, double line_every_pct = 5.0);
  /// `done` points done in total (including `already`), `failed` of them failed.
  void update(std::size_t done, std::size_t failed);
  /// Final line.
  void finish(std::size_t done, std::size_t failed);

  /// "1h02m", "3m05s", "12s".
  static std::string duration(double seconds);
  Mode mode() const { return mode_; }

 private:
  std::string status_text(std::size_t done, std::size_t failed, double elapsed) const;
  std::size_t total_, already_;
  Mode mode_;
  std::FILE* out_;
  double line_every_pct_;
  double next_pct_;
  std::chrono::steady_clock::time_point start_, last_draw_;
  bool drawn_ = false;
};

}  // namespace photoinj::scans
