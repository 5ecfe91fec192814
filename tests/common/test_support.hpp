#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Helpers shared by the test suites: where the reference material and the executable are, and running photoinj.

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace photoinj::testing {

/// An environment variable, else the value CMake compiled in (tests/CMakeLists.txt), else "".
inline std::string setting(const char* env, const char* compiled) {
  const char* v = std::getenv(env);
  return v ? std::string(v) : std::string(compiled);
}
#ifndef PHOTOINJ_TEST_SHARED_DIR
#define PHOTOINJ_TEST_SHARED_DIR ""
#endif
#ifndef PHOTOINJ_TEST_SOURCE_DIR
#define PHOTOINJ_TEST_SOURCE_DIR ""
#endif
#ifndef PHOTOINJ_TEST_EXE
#define PHOTOINJ_TEST_EXE "photoinj"
#endif

/// ../shared (PHOTOINJ_SHARED_DIR, else the path CMake was given); empty if absent.
inline std::filesystem::path shared_dir() {
  const std::string s = setting("PHOTOINJ_SHARED_DIR", PHOTOINJ_TEST_SHARED_DIR);
  const char* d = s.empty() ? nullptr : s.c_str();
  if (!d || !std::filesystem::exists(d)) return {};
  return std::filesystem::path(d);
}
/// ../shared/fast-reference/<file>, or empty if missing (callers GTEST_SKIP with a clear message).
inline std::filesystem::path fast_reference(const std::string& file) {
  auto d = shared_dir();
  if (d.empty()) return {};
  auto p = d / "fast-reference" / file;
  return std::filesystem::exists(p) ? p : std::filesystem::path{};
}
inline std::filesystem::path source_dir() {
  const std::string d = setting("PHOTOINJ_SOURCE_DIR", PHOTOINJ_TEST_SOURCE_DIR);
  return d.empty() ? std::filesystem::current_path() : std::filesystem::path(d);
}
inline std::string exe() { return setting("PHOTOINJ_EXE", PHOTOINJ_TEST_EXE); }

struct RunResult {
  int status = -1;     ///< exit status
  std::string output;  ///< stdout (and stderr when merged)
};
/// Runs a shell command; `merge_stderr` appends 2>&1.
inline RunResult run(const std::string& command, bool merge_stderr = true) {
  RunResult r;
  std::string cmd = command + (merge_stderr ? " 2>&1" : "");
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.output.append(buf.data(), n);
  int st = pclose(pipe);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}
/// A fresh temporary directory for one test.
inline std::filesystem::path temp_dir(const std::string& name) {
  auto p = std::filesystem::temp_directory_path() / ("photoinj_test_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}

}  // namespace photoinj::testing
