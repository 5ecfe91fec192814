// SPDX-License-Identifier: GPL-3.0-or-later
// The ASTRA 1D on-axis format: round trip and every malformed-input error.
// No physics; each bad file must give an InputError naming the file and the line, with the reason.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "photoinj/common/error.hpp"
#include "photoinj/fieldmaps/astra_io.hpp"
#include "test_support.hpp"

using namespace photoinj;
using namespace photoinj::fieldmaps;

namespace {

std::string write_file(const std::string& name, const std::string& text) {
  static const auto dir = photoinj::testing::temp_dir("astra_io");
  const auto p = (dir / name).string();
  std::ofstream(p) << text;
  return p;
}

/// Runs `f`, expects an InputError whose message contains every one of `parts`.
template <class F>
void expect_input_error(F f, std::initializer_list<std::string> parts) {
  try {
    f();
    FAIL() << "no error";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    for (const auto& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "'" << p << "' not in: " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "message must be one line: " << msg;
  }
}

}  // namespace

TEST(AstraIO, RoundTrip) {
  std::vector<double> z, f;
  for (int i = 0; i <= 100; ++i) {
    z.push_back(-0.1 + 0.002 * i);
    f.push_back(std::sin(30 * z.back()) * 3.7);
  }
  const auto path = write_file("rt.dat", "");
  write_astra_1d(path, z, f);
  const AxisSamples s = read_astra_1d(path);
  ASSERT_EQ(s.z_m.size(), z.size());
  for (std::size_t i = 0; i < z.size(); ++i) {
    EXPECT_EQ(s.z_m[i], z[i]);  // %.17g round-trips doubles exactly
    EXPECT_EQ(s.value[i], f[i]);
  }
}

TEST(AstraIO, ReadsFortranExponentsTabsAndComments) {
  const auto path = write_file("fortran.dat", "# comment\n0\t-1.813936E+00\n\n0.0001325  -1.813934E+00\n! x\n1e-3 2\n");
  const AxisSamples s = read_astra_1d(path);
  ASSERT_EQ(s.z_m.size(), 3u);
  EXPECT_DOUBLE_EQ(s.value[0], -1.813936);
  EXPECT_DOUBLE_EQ(s.z_m[2], 1e-3);
}

TEST(AstraIO, MissingColumn) {
  const auto path = write_file("missing.dat", "0 1\n0.1 2\n0.2\n0.3 4\n");
  expect_input_error([&] { read_astra_1d(path); }, {path + ":3", "two columns"});
}

TEST(AstraIO, ExtraColumn) {
  const auto path = write_file("extra.dat", "0 1\n0.1 2 7\n");
  expect_input_error([&] { read_astra_1d(path); }, {path + ":2", "third"});
}

TEST(AstraIO, NonMonotonicZ) {
  const auto path = write_file("nonmono.dat", "0 1\n0.1 2\n0.1 3\n0.3 4\n");
  expect_input_error([&] { read_astra_1d(path); }, {path + ":3", "increase"});
  const auto path2 = write_file("decreasing.dat", "0 1\n0.1 2\n0.05 3\n");
  expect_input_error([&] { read_astra_1d(path2); }, {path2 + ":3", "increase"});
}

TEST(AstraIO, NaNAndGarbage) {
  const auto path = write_file("nan.dat", "0 1\n0.1 nan\n0.2 3\n");
  expect_input_error([&] { read_astra_1d(path); }, {path + ":2", "not a finite number", "nan"});
  const auto path2 = write_file("inf.dat", "0 1\ninf 2\n");
  expect_input_error([&] { read_astra_1d(path2); }, {path2 + ":2", "not a finite number"});
  const auto path3 = write_file("garbage.dat", "0 1\n0.1 1.0x\n");
  expect_input_error([&] { read_astra_1d(path3); }, {path3 + ":2", "1.0x"});
}

TEST(AstraIO, NoRows) {
  const auto path = write_file("empty.dat", "");
  expect_input_error([&] { read_astra_1d(path); }, {path, "no rows"});
  const auto path2 = write_file("comments_only.dat", "# nothing\n\n");
  expect_input_error([&] { read_astra_1d(path2); }, {path2, "no rows"});
}

TEST(AstraIO, MissingFile) {
  expect_input_error([&] { read_astra_1d("/nonexistent/x.dat"); }, {"/nonexistent/x.dat", "cannot open"});
}

TEST(AstraIO, ProfileNeedsEnoughRowsAndANonZeroField) {
  const auto few = write_file("few.dat", "0 1\n0.1 2\n0.2 1\n");
  expect_input_error([&] { load_astra_profile(few); }, {few, "at least 8 rows"});
  const auto zero = write_file("zero.dat", "0 0\n0.1 0\n0.2 0\n0.3 0\n0.4 0\n0.5 0\n0.6 0\n0.7 0\n0.8 0\n");
  expect_input_error([&] { load_astra_profile(zero); }, {zero, "zero everywhere"});
}

TEST(AstraIO, ProfileIsScaledToUnitPeak) {
  // ASTRA's convention: the file's max |field| becomes 1 (the element's peak field multiplies it). The fit of a
  // smooth, well-sampled Gaussian (200 samples over 8 sigma) reproduces it to ~1e-7; tolerance 1e-5.
  std::vector<double> z, f;
  for (int i = 0; i <= 200; ++i) {
    z.push_back(-0.2 + 0.002 * i);
    f.push_back(-587.99 * std::exp(-0.5 * std::pow(z.back() / 0.05, 2)));
  }
  const auto path = write_file("gauss.dat", "");
  write_astra_1d(path, z, f);
  const AxisProfile p = load_astra_profile(path);
  EXPECT_NEAR(p.eval(0.0).f, -1.0, 1e-5);
  EXPECT_NEAR(p.eval(0.05).f, -std::exp(-0.5), 1e-5);
  EXPECT_NEAR(p.scale(), 587.99, 1e-9);
  EXPECT_EQ(p.eval(-0.3).f, 0.0);  // zero outside the map
  EXPECT_EQ(p.eval(0.21).f, 0.0);
}
