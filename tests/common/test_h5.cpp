// SPDX-License-Identifier: GPL-3.0-or-later
// The HDF5 layer: round trips of numeric and fixed-length string data, partial overwrites, clear errors.
#include <gtest/gtest.h>

#include <filesystem>

#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"

namespace h5 = photoinj::h5;

TEST(H5, RoundTrip) {
  auto path = (std::filesystem::temp_directory_path() / "photoinj_test_h5.h5").string();
  {
    auto f = h5::create_file(path);
    h5::write<double>(f, "/a/b/values", std::vector<double>{1.0, 2.0, 3.0});
    std::vector<float> img(2 * 3, 0.5f);
    h5::write<float>(f, "/img", img.data(), {2, 3});
    h5::write_strings(f, "/names", {"tophat:r=0.6mm", "g"});
    h5::set_attr(f, "config", std::string("x = 1\n"));
    h5::set_attr(f, "seed", std::int64_t{42});
    double two[2] = {9.0, 8.0};
    h5::write_range<double>(f, "/a/b/values", 1, two, 2);
  }
  auto f = h5::open_file(path);
  EXPECT_EQ(h5::read<double>(f, "/a/b/values"), (std::vector<double>{1.0, 9.0, 8.0}));
  std::vector<hsize_t> dims;
  auto img = h5::read<float>(f, "/img", &dims);
  EXPECT_EQ(dims, (std::vector<hsize_t>{2, 3}));
  EXPECT_EQ(h5::read_strings(f, "/names"), (std::vector<std::string>{"tophat:r=0.6mm", "g"}));
  EXPECT_EQ(h5::get_attr_string(f, "config"), "x = 1\n");
  EXPECT_EQ(h5::get_attr_int(f, "seed"), 42);
  EXPECT_TRUE(h5::exists(f, "/a/b/values"));
  EXPECT_FALSE(h5::exists(f, "/a/missing/values"));
  EXPECT_THROW(h5::read<double>(f, "/nope"), photoinj::InputError);
  std::filesystem::remove(path);
}

TEST(H5, NotAnHdf5FileIsAClearError) {
  auto path = (std::filesystem::temp_directory_path() / "photoinj_test_not_h5.h5").string();
  {
    std::FILE* fp = std::fopen(path.c_str(), "w");
    std::fputs("garbage", fp);
    std::fclose(fp);
  }
  try {
    h5::open_file(path);
    FAIL();
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
  }
  std::filesystem::remove(path);
}
