// SPDX-License-Identifier: GPL-3.0-or-later
// Scan files: grids, point order, the resolved TOML, point seeds, and every bad input a clear error naming the
// file, the line and the key.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

#include "photoinj/common/error.hpp"
#include "photoinj/scans/config.hpp"
#include "scan_test_support.hpp"
#include "test_support.hpp"

using namespace photoinj::scans;
using photoinj::InputError;

namespace {
std::string error_of(const std::string& text, const std::string& base = "/tmp") {
  try {
    parse_scan_text(text, "s.toml", base);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}
const std::string kHead =
    "screens = [\"gun_exit\"]\nlasers = [\"tophat:r=0.6mm\"]\n"
    "phase_deg = { start = -180.0, stop = 180.0, step = 5.0 }\n";
}  // namespace

TEST(ScanConfig, PaperGridsHaveTheRightSizeAndIncludeTheirStop) {
  // The paper's gun scan: phase -180..180 in 5 deg (73 values), solenoid 0.5..1.5 in 0.05 (21 values; 1.0/0.05 is
  // not an exact binary division, so this checks the tolerant count).
  const ScanConfig c =
      parse_scan_text(kHead + "solenoid = { start = 0.5, stop = 1.5, step = 0.05 }\n", "s.toml", "/tmp");
  ASSERT_EQ(c.phase_deg.values.size(), 73u);
  ASSERT_EQ(c.solenoid.values.size(), 21u);
  EXPECT_EQ(c.phase_deg.values.front(), -180.0);
  EXPECT_EQ(c.phase_deg.values.back(), 180.0);
  EXPECT_EQ(c.solenoid.values.back(), 1.5);
  EXPECT_DOUBLE_EQ(c.solenoid.values[10], 1.0);
  EXPECT_EQ(c.n_points(), 73u * 21u);
  // Defaults of the optional keys.
  EXPECT_EQ(c.beamline, "fast");
  EXPECT_EQ(c.particles, 5000);
  EXPECT_DOUBLE_EQ(c.charge_C, 1e-9);
  EXPECT_TRUE(c.space_charge);
  EXPECT_EQ(c.image.size_px, 64);
  EXPECT_DOUBLE_EQ(c.image.fov_m, 4e-3);
  EXPECT_DOUBLE_EQ(c.min_transmission, 0.2);
}

TEST(ScanConfig, PointsAreLasersTimesPhasesTimesSolenoidsLaserSlowest) {
  const ScanConfig c = parse_scan_text(scantest::tiny_scan_text(), "s.toml", "/tmp");
  ASSERT_EQ(c.n_points(), 2u * 5u * 3u);
  auto p = c.point(0);
  EXPECT_EQ(p.laser_index, 0);
  EXPECT_EQ(p.phase_deg, -100.0);
  EXPECT_EQ(p.solenoid, 0.8);
  p = c.point(1);  // solenoid fastest
  EXPECT_EQ(p.solenoid, 1.0);
  EXPECT_EQ(p.phase_deg, -100.0);
  p = c.point(3);
  EXPECT_EQ(p.phase_deg, -50.0);
  EXPECT_EQ(p.solenoid, 0.8);
  p = c.point(15);  // laser slowest
  EXPECT_EQ(p.laser_index, 1);
  EXPECT_EQ(p.phase_deg, -100.0);
  EXPECT_THROW(c.point(30), photoinj::Error);
}

TEST(ScanConfig, ResolvedTomlParsesBackToTheSameConfig) {
  const ScanConfig c =
      parse_scan_text("description = \"a \\\"quoted\\\" note\"\n" + scantest::tiny_scan_text(), "s.toml", "/tmp");
  const std::string text = c.resolved_toml();
  const ScanConfig again = parse_scan_text(text, "resolved", "/elsewhere");
  EXPECT_EQ(again.resolved_toml(), text);
  EXPECT_EQ(again.phase_deg.values, c.phase_deg.values);
  EXPECT_EQ(again.solenoid.values, c.solenoid.values);
  EXPECT_EQ(again.description, "a \"quoted\" note");
  // tools/plots/figures.py reads the field of view from a "fov_m = ..." line of the config.
  EXPECT_NE(text.find("fov_m   = 0.004"), std::string::npos);
}

TEST(ScanConfig, EnergyWindowIsPassedToTheTrackerAndRecordedOnlyWhenSet) {
  // Default 0 (the whole beam) and absent from the resolved TOML, so datasets made before the key existed resume.
  const ScanConfig off = parse_scan_text(scantest::tiny_scan_text(), "s.toml", "/tmp");
  EXPECT_EQ(off.energy_window, 0.0);
  EXPECT_EQ(off.resolved_toml().find("energy_window"), std::string::npos);
  EXPECT_EQ(track_settings(off, 0).energy_window, 0.0);
  const ScanConfig on = parse_scan_text("energy_window = 0.05\n" + scantest::tiny_scan_text(), "s.toml", "/tmp");
  EXPECT_EQ(track_settings(on, 3).energy_window, 0.05);
  const ScanConfig again = parse_scan_text(on.resolved_toml(), "resolved", "/tmp");
  EXPECT_EQ(again.energy_window, 0.05);
  EXPECT_NE(on.resolved_toml(), off.resolved_toml());  // --resume tells the two apart
  for (const char* bad : {"-0.1", "1.0", "nan"}) {
    const std::string e = error_of(std::string("energy_window = ") + bad + "\n" + scantest::tiny_scan_text());
    EXPECT_NE(e.find("energy_window"), std::string::npos) << bad << ": " << e;
    EXPECT_NE(e.find("s.toml"), std::string::npos) << e;
  }
}

TEST(ScanConfig, RelativeImagePathsAreRelativeToTheScanFile) {
  const auto dir = photoinj::testing::temp_dir("scan_relpath");
  scantest::write_text((dir / "spot.png").string(), "not read at parse time");
  const ScanConfig c = parse_scan_text(
      "screens = [\"gun_exit\"]\nlasers = [\"image:spot.png,pixel=10um\"]\nphase_deg = { values = [0] }\n"
      "solenoid = { values = [1] }\n",
      "s.toml", dir.string());
  EXPECT_EQ(c.lasers[0], "image:" + (dir / "spot.png").string() + ",pixel=10um");
  std::filesystem::remove_all(dir);
}

TEST(ScanConfig, PointSeedIsSplitMix64OfScanSeedAndIndex) {
  // Reference: SplitMix64 started at state 0 first outputs 0xe220a8397b1dcdaf, then 0x6e789e6aa1b965f4
  // (Vigna's splitmix64.c); we clear the top bit.
  EXPECT_EQ(point_seed(0, 0), 0xe220a8397b1dcdafULL & 0x7fffffffffffffffULL);
  EXPECT_EQ(point_seed(0, 1), 0x6e789e6aa1b965f4ULL & 0x7fffffffffffffffULL);
  EXPECT_NE(point_seed(1, 0), point_seed(2, 0));
  const ScanConfig c = parse_scan_text(scantest::tiny_scan_text(7), "s.toml", "/tmp");
  const auto s = track_settings(c, 4);
  EXPECT_EQ(s.seed, point_seed(7, 4));
  EXPECT_EQ(s.laser, "tophat:r=0.6mm");
  EXPECT_EQ(s.particles, 100u);
  EXPECT_FALSE(s.space_charge);
  EXPECT_EQ(s.screens, (std::vector<std::string>{"gun_exit", "cc2_exit"}));
}

TEST(ScanConfig, UnknownKeyNamesFileLineAndKey) {
  const std::string e = error_of(kHead + "solenoid = { values = [1] }\nparticels = 5000\n");
  EXPECT_NE(e.find("s.toml:5"), std::string::npos) << e;
  EXPECT_NE(e.find("particels"), std::string::npos) << e;
  const std::string e2 = error_of(kHead + "solenoid = { values = [1], stepp = 2 }\n");
  EXPECT_NE(e2.find("solenoid.stepp"), std::string::npos) << e2;
  const std::string e3 = error_of(kHead + "solenoid = { values = [1] }\n[image]\nsize = 64\n");
  EXPECT_NE(e3.find("image.size"), std::string::npos) << e3;
}

TEST(ScanConfig, UnknownLaserTypeNamesTheKeyAndSpec) {
  const std::string e = error_of(
      "screens = [\"gun_exit\"]\nlasers = [\"tophat:r=0.6mm\", \"donut:r=1mm\"]\nphase_deg = { values = [0] }\n"
      "solenoid = { values = [1] }\n");
  EXPECT_NE(e.find("s.toml:2"), std::string::npos) << e;
  EXPECT_NE(e.find("lasers[1]"), std::string::npos) << e;
  EXPECT_NE(e.find("donut"), std::string::npos) << e;
}

TEST(ScanConfig, MissingImageFileNamesTheFile) {
  const std::string e = error_of(
      "screens = [\"gun_exit\"]\nlasers = [\"image:no_such_image.png\"]\nphase_deg = { values = [0] }\n"
      "solenoid = { values = [1] }\n",
      "/tmp/photoinj_no_dir");
  EXPECT_NE(e.find("/tmp/photoinj_no_dir/no_such_image.png"), std::string::npos) << e;
  EXPECT_NE(e.find("not found"), std::string::npos) << e;
  EXPECT_NE(e.find("lasers"), std::string::npos) << e;
}

TEST(ScanConfig, EmptyGridsAndBadStepsAreErrors) {
  std::string e = error_of(kHead + "solenoid = { values = [] }\n");
  EXPECT_NE(e.find("solenoid.values"), std::string::npos) << e;
  EXPECT_NE(e.find("empty"), std::string::npos) << e;
  e = error_of(kHead + "solenoid = { start = 0.5, stop = 1.5, step = 0.0 }\n");
  EXPECT_NE(e.find("solenoid.step"), std::string::npos) << e;
  EXPECT_NE(e.find("positive"), std::string::npos) << e;
  e = error_of(kHead + "solenoid = { start = 1.5, stop = 0.5, step = 0.1 }\n");
  EXPECT_NE(e.find("solenoid.stop"), std::string::npos) << e;
  e = error_of(kHead + "solenoid = { start = 0.5, step = 0.1 }\n");
  EXPECT_NE(e.find("solenoid.stop"), std::string::npos) << e;
  e = error_of(kHead + "solenoid = { values = [1.0], step = 0.1 }\n");
  EXPECT_NE(e.find("not both"), std::string::npos) << e;
  e = error_of(kHead + "solenoid = { values = [0.0, 1.0] }\n");
  EXPECT_NE(e.find("outside"), std::string::npos) << e;
  e = error_of("screens = [\"gun_exit\"]\nlasers = []\nphase_deg = { values = [0] }\nsolenoid = { values = [1] }\n");
  EXPECT_NE(e.find("'lasers'"), std::string::npos) << e;
  e = error_of(
      "screens = [\"gun_exit\"]\nlasers = [\"tophat:r=1mm\"]\nphase_deg = { values = [190] }\n"
      "solenoid = { values = [1] }\n");
  EXPECT_NE(e.find("phase_deg.values"), std::string::npos) << e;
  e = error_of("lasers = [\"tophat:r=1mm\"]\nphase_deg = { values = [0] }\nsolenoid = { values = [1] }\n");
  EXPECT_NE(e.find("screens"), std::string::npos) << e;
  e = error_of(kHead + "solenoid = { values = [1] }\nparticles = 0\n");
  EXPECT_NE(e.find("particles"), std::string::npos) << e;
  e = error_of(kHead + "solenoid = { values = [1] }\nbeamline = \"no_such_beamline.toml\"\n");
  EXPECT_NE(e.find("no_such_beamline.toml"), std::string::npos) << e;
  e = error_of(kHead + "solenoid = 1.0\n");
  EXPECT_NE(e.find("solenoid"), std::string::npos) << e;
}

TEST(ScanConfig, MissingScanFileIsAnError) {
  try {
    parse_scan_file("/tmp/photoinj_no_such_scan.toml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/tmp/photoinj_no_such_scan.toml"), std::string::npos);
  }
}

TEST(ScanShard, ParsesAndRejects) {
  const Shard s = Shard::parse("1/3");
  EXPECT_EQ(s.index, 1);
  EXPECT_EQ(s.count, 3);
  EXPECT_TRUE(s.contains(4));
  EXPECT_FALSE(s.contains(5));
  EXPECT_THROW(Shard::parse("3/3"), InputError);
  EXPECT_THROW(Shard::parse("1"), InputError);
  EXPECT_THROW(Shard::parse("a/2"), InputError);
  EXPECT_THROW(Shard::parse("0/0"), InputError);
}

TEST(ScanConfig, ShippedScanFilesParseAndThePaperScansHaveThePaperSizes) {
  // Every scan under scans/ is one a user is told to run (README, docs/results.md); a typo in one must fail here,
  // not after an hour.
  // The paper's grids: gun 3 top-hats x 73 phases x 21 solenoid values; CC2 9 distributions x 37 x 11.
  const auto dir = photoinj::testing::source_dir() / "examples" / "scans";
  ASSERT_TRUE(std::filesystem::is_directory(dir)) << dir;
  int parsed = 0;
  // A test set of a sampled family scan: `count` points, each its own new member, none of them a training image,
  // seen through the same field of view.
  auto expect_test_set_of = [&](const ScanConfig& c, const char* training_file, std::size_t count) {
    EXPECT_EQ(c.n_points(), count);
    EXPECT_EQ(c.family_count, count);
    const ScanConfig train = parse_scan_file((dir / training_file).string());
    for (const auto& spec : c.lasers) EXPECT_EQ(std::count(train.lasers.begin(), train.lasers.end(), spec), 0) << spec;
    EXPECT_EQ(c.image.fov_m, train.image.fov_m);
  };
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".toml") continue;
    SCOPED_TRACE(e.path().string());
    const ScanConfig c = parse_scan_file(e.path().string());
    EXPECT_GT(c.n_points(), 0u);
    if (e.path().filename() == "gun_fine.toml") {
      EXPECT_EQ(c.n_points(), 3u * 73u * 21u);
    } else if (e.path().filename() == "cc2_coarse.toml") {
      EXPECT_EQ(c.n_points(), 9u * 37u * 11u);
    } else if (e.path().filename() == "cc2_fine.toml") {  // the transmitting window, 5 deg x 0.05, whole beam
      EXPECT_EQ(c.n_points(), 9u * 23u * 21u);
      EXPECT_EQ(c.energy_window, 0.0);
    } else if (e.path().filename() == "cc2_window.toml") {  // the paper's CC2 grid over -40..70 deg, 5% window
      EXPECT_EQ(c.n_points(), 9u * 12u * 11u);
      EXPECT_EQ(c.energy_window, 0.05);
      const ScanConfig coarse = parse_scan_file((dir / "cc2_coarse.toml").string());
      EXPECT_EQ(c.lasers, coarse.lasers);
      EXPECT_EQ(c.particles, coarse.particles);
      EXPECT_EQ(c.image.fov_m, coarse.image.fov_m);
    } else if (e.path().filename() == "gun_sampled.toml") {  // 4000 points over 1000 members, the gun dataset
      EXPECT_EQ(c.n_points(), 4000u);
      EXPECT_EQ(c.family_count, 1000u);
    } else if (e.path().filename() == "cc2_sampled.toml") {  // 3000 points over 1000 members, whole beam
      EXPECT_EQ(c.n_points(), 3000u);
      EXPECT_EQ(c.family_count, 1000u);
      EXPECT_EQ(c.energy_window, 0.0);
    } else if (e.path().filename() == "gun_sampled_test.toml") {  // each point its own new member
      expect_test_set_of(c, "gun_sampled.toml", 400);
    } else if (e.path().filename() == "gun_idealized_test.toml") {  // the paper's nine x 40 settings
      EXPECT_EQ(c.n_points(), 9u * 40u);
    } else if (e.path().filename() == "gun_wide.toml") {  // 4000 points over 1000 members of the wide family
      EXPECT_EQ(c.n_points(), 4000u);
      EXPECT_EQ(c.family_count, 1000u);
    } else if (e.path().filename() == "gun_wide_test.toml") {  // each point its own new member of the wide family
      expect_test_set_of(c, "gun_wide.toml", 400);
    } else if (e.path().filename() == "gun_wide8.toml") {  // the wide family through an 8 mm image, order in log
      EXPECT_EQ(c.n_points(), 4000u);
      EXPECT_EQ(c.family_count, 1000u);
      EXPECT_EQ(c.image.fov_m, 8e-3);
      EXPECT_NE(c.resolved_toml().find("log_scale = [\"order\"]"), std::string::npos);
    } else if (e.path().filename() == "gun_wide8_test.toml") {  // new members of that family
      expect_test_set_of(c, "gun_wide8.toml", 400);
      EXPECT_NE(c.resolved_toml().find("log_scale = [\"order\"]"), std::string::npos);
    } else if (e.path().filename() == "gun_wide8_idealized_test.toml") {  // the nine x 40 through the 8 mm image
      const ScanConfig five = parse_scan_file((dir / "gun_idealized_test.toml").string());
      EXPECT_EQ(c.lasers, five.lasers);
      ASSERT_EQ(c.n_points(), five.n_points());
      for (std::size_t i = 0; i < c.n_points(); ++i) {
        EXPECT_EQ(c.point(i).phase_deg, five.point(i).phase_deg);
        EXPECT_EQ(c.point(i).solenoid, five.point(i).solenoid);
      }
      EXPECT_EQ(c.image.fov_m, parse_scan_file((dir / "gun_wide8.toml").string()).image.fov_m);
    } else if (e.path().filename() == "cc2_sampled_test.toml") {  // each point its own new member, whole beam
      expect_test_set_of(c, "cc2_sampled.toml", 200);
      EXPECT_EQ(c.energy_window, 0.0);
    } else if (e.path().filename() == "cc2_idealized_test.toml") {  // the paper's nine x 20 settings, whole beam
      EXPECT_EQ(c.n_points(), 9u * 20u);
      EXPECT_EQ(c.energy_window, 0.0);
    } else if (e.path().filename() == "gun_small.toml") {  // gun_fine's top-hats and beam line, 2000 particles
      EXPECT_EQ(c.n_points(), 4u * 13u * 21u);
    } else if (e.path().filename() == "gun_small_calibration_wide.toml") {  // six more new top-hats, same settings
      EXPECT_EQ(c.n_points(), 6u * 12u * 10u);
      const ScanConfig small = parse_scan_file((dir / "gun_small.toml").string());
      const ScanConfig two = parse_scan_file((dir / "gun_small_calibration.toml").string());
      for (const std::string& l : c.lasers) {
        EXPECT_EQ(std::count(small.lasers.begin(), small.lasers.end(), l), 0) << l << " is a training distribution";
        EXPECT_EQ(std::count(two.lasers.begin(), two.lasers.end(), l), 0) << l << " is in gun_small_calibration";
      }
      EXPECT_EQ(c.particles, small.particles);
      EXPECT_EQ(c.phase_deg.values, two.phase_deg.values);
      EXPECT_EQ(c.solenoid.values, two.solenoid.values);
    } else if (e.path().filename() == "gun_small_calibration.toml") {  // gun_small's beam, new top-hats, off grid
      EXPECT_EQ(c.n_points(), 2u * 12u * 10u);
      const ScanConfig small = parse_scan_file((dir / "gun_small.toml").string());
      for (const std::string& l : c.lasers)
        EXPECT_EQ(std::count(small.lasers.begin(), small.lasers.end(), l), 0) << l << " is a training distribution";
      EXPECT_EQ(c.particles, small.particles);
      EXPECT_EQ(c.image.fov_m, small.image.fov_m);
      EXPECT_EQ(c.image.size_px, small.image.size_px);
    } else if (e.path().filename() == "gun_heldout.toml") {  // gun_fine's beam and image, other top-hats, 10 x 0.1
      EXPECT_EQ(c.n_points(), 2u * 37u * 11u);
      const ScanConfig fine = parse_scan_file((dir / "gun_fine.toml").string());
      for (const std::string& l : c.lasers)
        EXPECT_EQ(std::count(fine.lasers.begin(), fine.lasers.end(), l), 0) << l << " is a training distribution";
      EXPECT_EQ(c.particles, fine.particles);
      EXPECT_EQ(c.charge_C, fine.charge_C);
      EXPECT_EQ(c.space_charge, fine.space_charge);
      EXPECT_EQ(c.image.size_px, fine.image.size_px);
      EXPECT_EQ(c.image.fov_m, fine.image.fov_m);
      EXPECT_NE(c.seed, fine.seed);
    }
    ++parsed;
  }
  EXPECT_GE(parsed, 4);
}

// [laser_family] appends its members to the lasers as `shaped:` specs (the dataset's /lasers then holds every
// member's parameters); the resolved TOML names the family; a bad range names its line.
TEST(ScanConfig, LaserFamilyAppendsSeededShapedMembers) {
  const std::string text = R"(screens = ["gun_exit"]
lasers = ["tophat:r=1.2mm"]
phase_deg = { values = [0.0] }
solenoid = { values = [1.0] }
[laser_family]
count = 6
seed = 4
r_mm = [0.9, 1.4]
speckle = [0.0, 0.2]
)";
  const auto c = parse_scan_text(text, "fam.toml", "");
  ASSERT_EQ(c.lasers.size(), 7u);
  EXPECT_EQ(c.lasers[0], "tophat:r=1.2mm");
  EXPECT_EQ(c.family_count, 6u);
  for (std::size_t k = 1; k < 7; ++k) EXPECT_EQ(c.lasers[k].rfind("shaped:r=", 0), 0u) << c.lasers[k];
  EXPECT_EQ(parse_scan_text(text, "fam.toml", "").lasers, c.lasers);  // deterministic
  EXPECT_NE(c.resolved_toml().find("[laser_family] count = 6, seed = 4"), std::string::npos) << c.resolved_toml();
  std::string bad = text + "ellipticity = [1.5, 1.1]\n";
  try {
    (void)parse_scan_text(bad, "fam.toml", "");
    ADD_FAILURE();
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("fam.toml:10"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("ellipticity"), std::string::npos) << e.what();
  }
  bad = text + "sparkle = [0, 1]\n";
  try {
    (void)parse_scan_text(bad, "fam.toml", "");
    ADD_FAILURE();
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("sparkle"), std::string::npos) << e.what();
  }
  // log_scale: the members change, the resolved TOML records it and parses back to the same members; a key without
  // a range here, or one whose range starts at 0, names log_scale.
  const auto logged = parse_scan_text(text + "order = [1.0, 20.0]\nlog_scale = [\"order\"]\n", "fam.toml", "");
  EXPECT_NE(logged.lasers, parse_scan_text(text + "order = [1.0, 20.0]\n", "fam.toml", "").lasers);
  EXPECT_NE(logged.resolved_toml().find("log_scale = [\"order\"]"), std::string::npos) << logged.resolved_toml();
  EXPECT_EQ(parse_scan_text(logged.resolved_toml(), "resolved", "").lasers, logged.lasers);
  EXPECT_NE(error_of(text + "log_scale = [\"order\"]\n").find("log_scale"), std::string::npos);
  EXPECT_NE(error_of(text + "log_scale = [\"speckle\"]\n").find("min > 0"), std::string::npos);
}

// A Latin hypercube puts exactly one point in each of the n equal strata of every dimension (McKay et al. 1979):
// the defining property, checked by counting, in 20 dimensions (a family's 18 and the two settings). Sobol' (the
// first 8 dimensions) is a (t, s)-sequence: the first 2^m points put 2^(m-t) in each elementary interval; in one
// dimension t = 0, so 256 points fill the 256 strata of every Sobol' dimension once as well. Same seed, same
// design bit for bit; another seed, another design.
TEST(SampleDesign, EveryDimensionIsStratifiedAndTheDesignIsDeterministic) {
  const std::size_t n = 256, dims = 20;
  for (SampleMethod m : {SampleMethod::LatinHypercube, SampleMethod::Sobol}) {
    const std::vector<double> u = sample_design(m, n, dims, 7);
    ASSERT_EQ(u.size(), n * dims);
    for (std::size_t d = 0; d < dims; ++d) {
      std::vector<int> hits(n, 0);
      for (std::size_t i = 0; i < n; ++i) {
        const double x = u[i * dims + d];
        ASSERT_GE(x, 0.0);
        ASSERT_LT(x, 1.0);
        ++hits[static_cast<std::size_t>(x * static_cast<double>(n))];
      }
      EXPECT_EQ(*std::min_element(hits.begin(), hits.end()), 1) << to_string(m) << " dimension " << d;
    }
    EXPECT_EQ(sample_design(m, n, dims, 7), u);
    EXPECT_NE(sample_design(m, n, dims, 8), u);
  }
  // The dimensions are independent orderings, not copies: the correlation of two LHS dimensions is small
  // (|r| < 4 / sqrt(n) = 0.25, four standard errors of a correlation of independent uniforms).
  const std::vector<double> u = sample_design(SampleMethod::LatinHypercube, n, 2, 3);
  double sxy = 0, sx = 0, sy = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sx += u[2 * i] - 0.5;
    sy += u[2 * i + 1] - 0.5;
    sxy += (u[2 * i] - 0.5) * (u[2 * i + 1] - 0.5);
  }
  const double r = (sxy / n - (sx / n) * (sy / n)) / (1.0 / 12.0);
  EXPECT_LT(std::abs(r), 0.25);
}

// A sampled scan: `count` points over the phase and solenoid ranges, each `per_laser` points one family member of its
// own; the settings stratified in each range (one per stratum of count), the resolved TOML parses back to the same
// points and members (what --resume compares), and a list of lasers gets every setting per laser.
TEST(ScanConfig, SampledScanDrawsSettingsAndAMemberPerPoint) {
  const std::string text = R"(screens = ["gun_exit"]
phase_deg = [-30.0, 20.0]
solenoid = [0.75, 1.25]
[laser_family]
seed = 4
r_mm = [0.9, 1.4]
offset_mm = [0.0, 0.2]
hotspots = [0, 3]
[sampled]
count = 40
per_laser = 2
seed = 9
)";
  const auto c = parse_scan_text(text, "sampled.toml", "");
  ASSERT_TRUE(c.is_sampled());
  EXPECT_EQ(c.n_points(), 40u);
  EXPECT_EQ(c.family_count, 20u);
  ASSERT_EQ(c.lasers.size(), 20u);
  std::vector<int> phase_hits(40, 0), sol_hits(40, 0);
  for (std::size_t i = 0; i < 40; ++i) {
    const auto p = c.point(i);
    EXPECT_EQ(p.laser_index, static_cast<int>(i / 2));
    ASSERT_GE(p.phase_deg, -30.0);
    ASSERT_LT(p.phase_deg, 20.0);
    ASSERT_GE(p.solenoid, 0.75);
    ASSERT_LT(p.solenoid, 1.25);
    ++phase_hits[static_cast<std::size_t>((p.phase_deg + 30.0) / 50.0 * 40)];
    ++sol_hits[static_cast<std::size_t>((p.solenoid - 0.75) / 0.5 * 40)];
  }
  EXPECT_EQ(*std::min_element(phase_hits.begin(), phase_hits.end()), 1);
  EXPECT_EQ(*std::min_element(sol_hits.begin(), sol_hits.end()), 1);
  for (const auto& spec : c.lasers) EXPECT_EQ(spec.rfind("shaped:r=", 0), 0u) << spec;
  EXPECT_EQ(std::set<std::string>(c.lasers.begin(), c.lasers.end()).size(), 20u);  // distinct members
  const auto back = parse_scan_text(c.resolved_toml(), "resolved", "");
  EXPECT_EQ(back.resolved_toml(), c.resolved_toml());
  EXPECT_EQ(back.lasers, c.lasers);
  for (std::size_t i = 0; i < 40; ++i) {
    EXPECT_EQ(back.point(i).phase_deg, c.point(i).phase_deg);
    EXPECT_EQ(back.point(i).solenoid, c.point(i).solenoid);
  }
  // pixel_um sets every member's raster pixel (recorded in its spec), and is kept by the resolved TOML.
  const auto fine = parse_scan_text(text + "", "sampled.toml", "");
  const std::string coarse_text = std::string(text).insert(text.find("[sampled]"), "pixel_um = 20.0\n");
  const auto coarse = parse_scan_text(coarse_text, "sampled.toml", "");
  for (const auto& spec : coarse.lasers) EXPECT_NE(spec.find(",pixel=20um"), std::string::npos) << spec;
  EXPECT_EQ(parse_scan_text(coarse.resolved_toml(), "resolved", "").lasers, coarse.lasers);
  EXPECT_NE(error_of(std::string(text).insert(text.find("[sampled]"), "pixel_um = 0.5\n")).find("pixel_um"),
            std::string::npos);
  EXPECT_EQ(fine.lasers, c.lasers);
  EXPECT_EQ(c.phase_deg.values.size(), 40u);  // the dataset's /grid axes: the distinct drawn values
  EXPECT_TRUE(std::is_sorted(c.phase_deg.values.begin(), c.phase_deg.values.end()));

  const auto listed = parse_scan_text(
      "screens = [\"gun_exit\"]\nlasers = [\"tophat:r=1mm\", \"gaussian:s=0.5mm\"]\nphase_deg = [-10.0, 10.0]\n"
      "solenoid = 1.0\n[sampled]\ncount = 5\nmethod = \"sobol\"\n",
      "l.toml", "");
  EXPECT_EQ(listed.n_points(), 10u);
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(listed.point(i).laser_index, 0);
    EXPECT_EQ(listed.point(i + 5).laser_index, 1);
    EXPECT_EQ(listed.point(i + 5).phase_deg, listed.point(i).phase_deg);
    EXPECT_EQ(listed.point(i).solenoid, 1.0);
  }
}

// Bad sampled scans name the file, the key and the reason.
TEST(ScanConfig, SampledScanErrorsNameTheKey) {
  const std::string head = "screens = [\"gun_exit\"]\nlasers = [\"tophat:r=1mm\"]\n";
  auto err = [&](const std::string& body) { return error_of(head + body); };
  EXPECT_NE(err("phase_deg = { start = 0.0, stop = 1.0, step = 1.0 }\nsolenoid = [1.0, 1.1]\n[sampled]\ncount = 4\n")
                .find("phase_deg"),
            std::string::npos);
  EXPECT_NE(err("phase_deg = [5.0, -5.0]\nsolenoid = 1.0\n[sampled]\ncount = 4\n").find("min must not exceed max"),
            std::string::npos);
  EXPECT_NE(err("phase_deg = [0.0, 5.0]\nsolenoid = 1.0\n[sampled]\ncount = 0\n").find("count"), std::string::npos);
  EXPECT_NE(err("phase_deg = [0.0, 5.0]\nsolenoid = 1.0\n[sampled]\ncount = 4\nmethod = \"grid\"\n").find("method"),
            std::string::npos);
  EXPECT_NE(err("phase_deg = [0.0, 5.0]\nsolenoid = 1.0\n[sampled]\ncount = 4\nper_laser = 2\n").find("per_laser"),
            std::string::npos);
  EXPECT_NE(err("phase_deg = [0.0, 5.0]\nsolenoid = 1.0\n[sampled]\ncount = 4\nsed = 2\n").find("sed"),
            std::string::npos);
  EXPECT_NE(error_of("screens = [\"gun_exit\"]\nphase_deg = [0.0, 5.0]\nsolenoid = 1.0\n[laser_family]\ncount = 3\n"
                     "r_mm = [1.0, 1.2]\n[sampled]\ncount = 4\n")
                .find("count"),
            std::string::npos);
  EXPECT_NE(err("phase_deg = [0.0, 5.0]\nsolenoid = 1.0\n[laser_family]\nr_mm = [1.0, 1.2]\n[sampled]\ncount = 4\n")
                .find("not both"),
            std::string::npos);
}
