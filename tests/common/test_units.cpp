// SPDX-License-Identifier: GPL-3.0-or-later
#include <gtest/gtest.h>

#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"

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
