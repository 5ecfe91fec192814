// SPDX-License-Identifier: GPL-3.0-or-later
// ConfigTable: every configuration error names the file, the line and the dotted key.
#include <gtest/gtest.h>

#include "photoinj/common/config.hpp"

using photoinj::ConfigTable;
using photoinj::InputError;

namespace {
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Config, ReadsTypedValuesAndDefaults) {
  auto t = photoinj::parse_toml_string("a = 1.5\nb = 2\nname = 'x'\nflag = true\n[sub]\nv = [1, 2.5]\n", "t.toml");
  ConfigTable c(t, "t.toml");
  EXPECT_DOUBLE_EQ(c.required<double>("a"), 1.5);
  EXPECT_DOUBLE_EQ(c.required<double>("b"), 2.0);  // an integer is accepted where a number is expected
  EXPECT_EQ(c.required<std::string>("name"), "x");
  EXPECT_TRUE(c.required<bool>("flag"));
  EXPECT_EQ(c.get<std::int64_t>("missing", 7), 7);
  auto sub = c.table("sub");
  ASSERT_TRUE(sub);
  auto v = sub->array<double>("v");
  ASSERT_EQ(v.size(), 2u);
  EXPECT_DOUBLE_EQ(v[1], 2.5);
  sub->finish();
  EXPECT_NO_THROW(c.finish());
}

TEST(Config, UnknownKeyNamesFileLineAndKey) {
  auto t = photoinj::parse_toml_string("a = 1\n[sub]\nok = 1\ntypo = 2\n", "beam.toml");
  ConfigTable c(t, "beam.toml");
  c.required<double>("a");
  auto sub = c.table("sub");
  sub->required<double>("ok");
  std::string msg = error_of([&] { sub->finish(); });
  EXPECT_NE(msg.find("beam.toml:4"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unknown key 'sub.typo'"), std::string::npos) << msg;
}

TEST(Config, WrongTypeAndMissingKey) {
  auto t = photoinj::parse_toml_string("a = 'text'\n", "x.toml");
  ConfigTable c(t, "x.toml");
  std::string msg = error_of([&] { c.required<double>("a"); });
  EXPECT_NE(msg.find("x.toml:1"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'a'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("must be a number"), std::string::npos) << msg;
  msg = error_of([&] { c.required<double>("b"); });
  EXPECT_NE(msg.find("missing required key 'b'"), std::string::npos) << msg;
}

TEST(Config, NonFiniteRejectedAndSyntaxErrorLocated) {
  auto t = photoinj::parse_toml_string("a = nan\n", "n.toml");
  ConfigTable c(t, "n.toml");
  EXPECT_NE(error_of([&] { c.required<double>("a"); }).find("finite"), std::string::npos);
  std::string msg = error_of([] { photoinj::parse_toml_string("a = = 1\n", "bad.toml"); });
  EXPECT_NE(msg.find("bad.toml:1"), std::string::npos) << msg;
}
