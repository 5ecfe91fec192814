// SPDX-License-Identifier: GPL-3.0-or-later
#include <gtest/gtest.h>

#include <cstdlib>

#include "photoinj/common/error.hpp"
#include "photoinj/common/numbers.hpp"
#include "photoinj/common/units.hpp"
#include "test_support.hpp"

TEST(Units, LengthSuffixes) {
  EXPECT_DOUBLE_EQ(photoinj::parse_length_m("0.6mm", "r"), 0.6e-3);
  EXPECT_DOUBLE_EQ(photoinj::parse_length_m("600um", "r"), 600e-6);
  EXPECT_DOUBLE_EQ(photoinj::parse_length_m("6e-4m", "r"), 6e-4);
  EXPECT_DOUBLE_EQ(photoinj::parse_length_m("6e-4", "r"), 6e-4);
  EXPECT_DOUBLE_EQ(photoinj::parse_length_m("2cm", "r"), 0.02);
}

TEST(Units, MalformedLengthNamesContext) {
  try {
    photoinj::parse_length_m("0.6parsec", "tophat:r");
    FAIL();
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("tophat:r"), std::string::npos);
  }
  EXPECT_THROW(photoinj::parse_length_m("mm", "r"), photoinj::InputError);
  EXPECT_THROW(photoinj::parse_finite("nan", "x"), photoinj::InputError);
  EXPECT_THROW(photoinj::parse_finite("inf", "x"), photoinj::InputError);
}

// What tests/CMakeLists.txt gives every test: the source tree, the executable's path and two OpenMP threads.
TEST(TestEnvironment, PathsAndThreadsArrive) {
  EXPECT_TRUE(std::filesystem::exists(photoinj::testing::source_dir() / "CMakeLists.txt"));
  EXPECT_NE(photoinj::testing::exe().find("bin/photoinj"), std::string::npos);
  ASSERT_NE(std::getenv("OMP_NUM_THREADS"), nullptr);
  EXPECT_STREQ(std::getenv("OMP_NUM_THREADS"), "2");
}

// A number of a text file (particle files, field maps) is the whole token, finite; Fortran's D exponent only where
// the format allows it (IMPACT-T's maps).
TEST(Numbers, WholeFiniteTokenAndTheFortranExponent) {
  using photoinj::FortranExponent;
  using photoinj::parse_finite_number;
  double v = 0.0;
  EXPECT_TRUE(parse_finite_number("1.5E+02", v));
  EXPECT_EQ(v, 150.0);
  EXPECT_TRUE(parse_finite_number("-2.5e-3", v));
  EXPECT_EQ(v, -2.5e-3);
  EXPECT_FALSE(parse_finite_number("1.5D+02", v));
  EXPECT_TRUE(parse_finite_number("1.5D+02", v, FortranExponent::Accept));
  EXPECT_EQ(v, 150.0);
  EXPECT_TRUE(parse_finite_number("-1.0d-01", v, FortranExponent::Accept));
  EXPECT_EQ(v, -0.1);
  for (const char* bad : {"", "3x", "1e400", "nan", "inf", "1.0 2.0", "--1"})
    EXPECT_FALSE(parse_finite_number(bad, v, FortranExponent::Accept)) << "'" << bad << "'";
}
