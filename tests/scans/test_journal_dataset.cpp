// SPDX-License-Identifier: GPL-3.0-or-later
// The journal (exact round trips, torn lines dropped, wrong config refused) and the dataset file (round trip,
// atomic replacement, unwritable paths).
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <limits>

#include "photoinj/common/error.hpp"
#include "photoinj/scans/journal.hpp"
#include "scan_test_support.hpp"
#include "test_support.hpp"

using namespace photoinj::scans;
namespace fs = std::filesystem;

namespace {
PointRecord sample_record(std::size_t index) {
  PointRecord r;
  r.index = index;
  r.status = kDone;
  r.wall_s = 1.25;
  r.crest_phase_deg = -12.345678901234567;
  r.values = {
      1.0 / 3.0, std::numeric_limits<double>::quiet_NaN(), -0.0, std::numeric_limits<double>::infinity(), 5e-300, -7.5};
  return r;
}
}  // namespace

TEST(Journal, RecordsRoundTripBitForBit) {
  PointRecord r = sample_record(123);
  r.status = kFailed;
  r.error = "solver: 100% # - failed\nat z = 0.3 m";
  PointRecord back;
  const std::string line = format_record(r);
  ASSERT_EQ(line.back(), '\n');
  ASSERT_TRUE(parse_record(line, back));
  EXPECT_EQ(back.index, 123u);
  EXPECT_EQ(back.status, kFailed);
  EXPECT_EQ(back.error, r.error);
  ASSERT_EQ(back.values.size(), r.values.size());
  for (std::size_t i = 0; i < r.values.size(); ++i) EXPECT_TRUE(scantest::same_bits(back.values[i], r.values[i])) << i;
  EXPECT_TRUE(scantest::same_bits(back.crest_phase_deg, r.crest_phase_deg));
  // Any damage is detected by the checksum: a flipped character, a torn line.
  std::string bad = line;
  bad[5] = bad[5] == '1' ? '2' : '1';
  EXPECT_FALSE(parse_record(bad, back));
  EXPECT_FALSE(parse_record(line.substr(0, line.size() / 2), back));
  EXPECT_FALSE(parse_record("", back));
}

TEST(Journal, TornTailIsDroppedAndCutAndAppendingContinues) {
  const auto dir = photoinj::testing::temp_dir("journal_torn");
  const std::string path = (dir / "d.h5.journal").string();
  {
    Journal j(path, "config A", "");
    j.append(sample_record(0));
    j.append(sample_record(1));
  }
  const auto intact_size = fs::file_size(path);
  {  // a kill in the middle of a write leaves part of a line
    std::ofstream out(path, std::ios::app | std::ios::binary);
    out << format_record(sample_record(2)).substr(0, 20);
  }
  auto recs = Journal::recover(path, "config A", "");
  ASSERT_EQ(recs.size(), 2u);
  EXPECT_EQ(recs[1].index, 1u);
  EXPECT_EQ(fs::file_size(path), intact_size);  // the torn tail was cut
  {
    Journal j(path, "config A", "");
    j.append(sample_record(3));
  }
  recs = Journal::recover(path, "config A", "");
  ASSERT_EQ(recs.size(), 3u);
  EXPECT_EQ(recs[2].index, 3u);
  // Another config's journal is refused, naming the file.
  try {
    Journal::recover(path, "config B", "");
    FAIL();
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
  }
  EXPECT_THROW(Journal::recover(path, "config A", "0/2"), photoinj::InputError);
  EXPECT_TRUE(Journal::recover((dir / "missing").string(), "config A", "").empty());
  fs::remove_all(dir);
}

TEST(Dataset, WritesAndReadsBackEveryObject) {
  const auto dir = photoinj::testing::temp_dir("dataset_rt");
  const ScanConfig c = parse_scan_text(scantest::tiny_scan_text(), "s.toml", "/tmp");
  std::vector<std::vector<float>> images;
  for (const auto& l : c.lasers) images.push_back(scantest::fake_render(l, c.image.size_px, c.image.fov_m));
  Dataset ds = make_dataset(c, images);
  const scantest::FakeRunner fake;
  apply(ds, record_of(c, 3, fake(track_settings(c, 3))));
  apply(ds, failed_record(c, 4, "it broke"));
  const std::string path = (dir / "d.h5").string();
  write_dataset(path, ds);
  // Nothing but the file is left behind (the temporary was renamed).
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 1u);
  const Dataset back = read_dataset(path);
  scantest::expect_same_results(ds, back);
  EXPECT_EQ(back.status[3], kDone);
  EXPECT_EQ(back.status[4], kFailed);
  EXPECT_EQ(back.error[4], "it broke");
  EXPECT_EQ(back.particles, 100);
  EXPECT_EQ(back.image_size_px, 16);
  EXPECT_DOUBLE_EQ(back.image_fov_m, 4e-3);
  EXPECT_DOUBLE_EQ(back.screen_z_m.at("gun_exit"), 0.5);
  EXPECT_EQ(back.config, c.resolved_toml());
  EXPECT_EQ(back.photoinj_version, ds.photoinj_version);
  fs::remove_all(dir);
}

TEST(Dataset, UnwritablePathIsAnErrorNamingIt) {
  const ScanConfig c = parse_scan_text(scantest::tiny_scan_text(), "s.toml", "/tmp");
  std::vector<std::vector<float>> images(2, std::vector<float>(16 * 16, 0.5f));
  const Dataset ds = make_dataset(c, images);
  try {
    write_dataset("/tmp/photoinj_no_such_dir/sub/d.h5", ds);
    FAIL();
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/tmp/photoinj_no_such_dir/sub/d.h5"), std::string::npos) << e.what();
  }
}

TEST(Dataset, FilterNeedsSuccessAndTransmission) {
  // The paper's filter: at least min_transmission (20%) of the launched particles reach the screen.
  const ScanConfig c = parse_scan_text(scantest::tiny_scan_text(), "s.toml", "/tmp");
  std::vector<std::vector<float>> images(2, std::vector<float>(16 * 16, 0.5f));
  Dataset ds = make_dataset(c, images);
  PointRecord r = record_of(c, 0, scantest::FakeRunner{}(track_settings(c, 0)));
  const std::size_t n_idx = 2;  // values: reference energy, z, then n_particles first
  r.values[n_idx] = 20;         // exactly 20% of 100
  apply(ds, r);
  r.index = 1;
  r.values[n_idx] = 19;
  apply(ds, r);
  EXPECT_TRUE(passes_filter(ds, "gun_exit", 0));
  EXPECT_FALSE(passes_filter(ds, "gun_exit", 1));
  EXPECT_FALSE(passes_filter(ds, "gun_exit", 2));  // not run
}
