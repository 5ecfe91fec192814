// SPDX-License-Identifier: GPL-3.0-or-later
// The scan engine with a fake point runner: failures recorded, determinism over jobs/threads/shards, merge, combine,
// --resume refusals, and the durability claim tested by really SIGKILLing a scanning process at random moments.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>

#include <nlohmann/json.hpp>

#include "photoinj/common/error.hpp"
#include "photoinj/scans/journal.hpp"
#include "photoinj/scans/tables.hpp"
#include "scan_test_support.hpp"
#include "test_support.hpp"

using namespace photoinj::scans;
namespace fs = std::filesystem;

namespace {

struct Fixture {
  fs::path dir;
  ScanConfig config;
  explicit Fixture(const std::string& name, std::uint64_t seed = 7)
      : dir(photoinj::testing::temp_dir(name)),
        config(parse_scan_text(scantest::tiny_scan_text(seed), "tiny.toml", "/tmp")) {}
  ~Fixture() { fs::remove_all(dir); }
  std::string path(const std::string& f) const { return (dir / f).string(); }
};

ScanOptions options(const std::string& out, scantest::FakeRunner fake = {}) {
  ScanOptions o;
  o.out = out;
  o.runner = fake;
  o.renderer = scantest::fake_render;
  o.progress = Progress::Mode::Off;
  o.jobs = 2;
  return o;
}

ScanSummary run(const ScanConfig& c, const ScanOptions& o) {
  Communicator serial;
  return run_scan(c, o, serial);
}

}  // namespace

TEST(ScanEngine, RunsEveryPointAndRecordsFailuresWithoutStopping) {
  Fixture f("engine_basic");
  scantest::FakeRunner fake;
  fake.fail_phase = 50.0;  // 2 lasers x 3 solenoids fail
  const ScanSummary s = run(f.config, options(f.path("d.h5"), fake));
  EXPECT_EQ(s.points, 30u);
  EXPECT_EQ(s.ran, 30u);
  EXPECT_EQ(s.done, 24u);
  EXPECT_EQ(s.failed, 6u);
  EXPECT_FALSE(fs::exists(Journal::path_for(f.path("d.h5"))));  // removed once the file holds everything
  const Dataset ds = read_dataset(f.path("d.h5"));
  for (std::size_t i = 0; i < ds.n_points(); ++i) {
    if (ds.phase_deg[i] == 50.0) {
      EXPECT_EQ(ds.status[i], kFailed);
      EXPECT_NE(ds.error[i].find("no convergence"), std::string::npos);
      EXPECT_TRUE(std::isnan(ds.outputs.at("gun_exit").at("emit_nx_m")[i]));
    } else {
      EXPECT_EQ(ds.status[i], kDone);
      EXPECT_EQ(ds.error[i], "");
      EXPECT_EQ(ds.outputs.at("cc2_exit").at("energy_MeV")[i],
                4.0 + std::cos(ds.phase_deg[i] * 3.14159265358979 / 180.0) + 1.5);
    }
    EXPECT_EQ(ds.point_seed[i], point_seed(7, i));
  }
  EXPECT_EQ(ds.images.size(), 2u * 16u * 16u);
}

TEST(ScanEngine, SameOutputsForAnyNumberOfJobsAndThreads) {
  Fixture f("engine_jobs");
  auto o = options(f.path("j1.h5"));
  o.jobs = 1;
  run(f.config, o);
  o = options(f.path("j3.h5"));
  o.jobs = 3;
  run(f.config, o);
  o = options(f.path("t2.h5"));
  o.jobs = 2;
  o.threads_per_point = 2;
  run(f.config, o);
  const Dataset a = read_dataset(f.path("j1.h5"));
  scantest::expect_same_results(a, read_dataset(f.path("j3.h5")));
  scantest::expect_same_results(a, read_dataset(f.path("t2.h5")));
}

TEST(ScanEngine, ShardsMergeIntoTheWholeScan) {
  Fixture f("engine_shards");
  run(f.config, options(f.path("whole.h5")));
  std::vector<std::string> shards;
  for (int i = 0; i < 3; ++i) {
    auto o = options(f.path("s" + std::to_string(i) + ".h5"));
    o.shard = Shard{i, 3};
    const ScanSummary s = run(f.config, o);
    EXPECT_EQ(s.in_shard, 10u);
    shards.push_back(o.out);
    const Dataset d = read_dataset(o.out);
    EXPECT_EQ(d.shard, std::to_string(i) + "/3");
    EXPECT_EQ(d.count(kDone), 10u);
  }
  std::size_t not_run = 99;
  const Dataset merged = merge_datasets(shards, &not_run);
  EXPECT_EQ(not_run, 0u);
  EXPECT_EQ(merged.shard, "");
  scantest::expect_same_results(read_dataset(f.path("whole.h5")), merged);
  // A missing shard leaves its points not run (reported), an overlapping identical file is fine.
  merge_datasets({shards[0], shards[1], f.path("whole.h5")}, &not_run);
  EXPECT_EQ(not_run, 0u);
  merge_datasets({shards[0], shards[1]}, &not_run);
  EXPECT_EQ(not_run, 10u);
}

TEST(ScanEngine, MergeRefusesOtherConfigsConflictsAndUnfinishedShards) {
  Fixture f("engine_merge_bad");
  Fixture g("engine_merge_bad2", 8);
  run(f.config, options(f.path("a.h5")));
  run(g.config, options(f.path("b.h5")));
  try {
    merge_datasets({f.path("a.h5"), f.path("b.h5")});
    FAIL();
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("another scan config"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("seed"), std::string::npos) << e.what();
  }
  // Same config, different results for a point (as if the tracker had changed between the runs).
  scantest::FakeRunner other;
  other.fail_phase = 0.0;
  run(f.config, options(f.path("c.h5"), other));
  EXPECT_THROW(merge_datasets({f.path("a.h5"), f.path("c.h5")}), photoinj::InputError);
  scantest::write_text(Journal::path_for(f.path("a.h5")), "x\n");
  try {
    merge_datasets({f.path("a.h5")});
    FAIL();
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("unfinished"), std::string::npos) << e.what();
  }
}

namespace {
// The tiny scan with another seed and another grid: phases -75, 0, 75 deg (0 is also on the tiny grid), solenoid
// 1.0 (also on it) and 1.1.
std::string other_grid_scan_text(std::uint64_t seed) {
  std::string t = scantest::tiny_scan_text(seed);
  auto swap = [&t](const std::string& from, const std::string& to) { t.replace(t.find(from), from.size(), to); };
  swap("phase_deg = { start = -100.0, stop = 100.0, step = 50.0 }", "phase_deg = { values = [-75.0, 0.0, 75.0] }");
  swap("solenoid = { values = [0.8, 1.0, 1.2] }", "solenoid = { values = [1.0, 1.1] }");
  return t;
}
}  // namespace

// combine joins two scans of one physics with other seeds and grids: every run point of the first, then those of
// the second at settings the first does not hold, each with its own seed and its results bit for bit.
TEST(ScanEngine, CombineJoinsScansOfOnePhysicsWithoutRepeatingASetting) {
  Fixture f("engine_combine");
  run(f.config, options(f.path("a.h5")));
  const ScanConfig other = parse_scan_text(other_grid_scan_text(8), "other.toml", "/tmp");
  run(other, options(f.path("b.h5")));
  const Dataset a = read_dataset(f.path("a.h5")), b = read_dataset(f.path("b.h5"));
  ASSERT_EQ(a.n_points(), 30u);
  ASSERT_EQ(b.n_points(), 12u);

  std::vector<CombineSource> report;
  const Dataset c = combine_datasets({f.path("a.h5"), f.path("b.h5")}, false, &report);
  // b's points at phase 0 deg, solenoid 1.0 (one per laser) are settings a holds.
  ASSERT_EQ(report.size(), 2u);
  EXPECT_EQ(report[0].taken, 30u);
  EXPECT_EQ(report[0].duplicates, 0u);
  EXPECT_EQ(report[1].taken, 10u);
  EXPECT_EQ(report[1].duplicates, 2u);
  ASSERT_EQ(c.n_points(), 40u);
  EXPECT_EQ(c.images, a.images);
  EXPECT_EQ(c.grid_phase_deg, (std::vector<double>{-100.0, -75.0, -50.0, 0.0, 50.0, 75.0, 100.0}));
  EXPECT_EQ(c.grid_solenoid, (std::vector<double>{0.8, 1.0, 1.1, 1.2}));
  std::size_t mismatches = 0;
  for (std::size_t i = 0; i < c.n_points(); ++i) {
    const Dataset& src = i < 30 ? a : b;
    // The source point: a's in order, then b's without the two duplicates.
    std::size_t j = i;
    if (i >= 30) {
      std::size_t seen = 29;
      for (j = 0; j < b.n_points(); ++j) {
        if (b.phase_deg[j] == 0.0 && b.solenoid[j] == 1.0) continue;
        if (++seen == i) break;
      }
    }
    mismatches += c.laser_index[i] != src.laser_index[j] || c.phase_deg[i] != src.phase_deg[j] ||
                  c.solenoid[i] != src.solenoid[j] || c.point_seed[i] != src.point_seed[j];
    for (const auto& [key, v] : src.outputs.at("cc2_exit"))
      mismatches += !scantest::same_bits(c.outputs.at("cc2_exit").at(key)[i], v[j]);
  }
  EXPECT_EQ(mismatches, 0u);

  // On disk: the record of the inputs survives, and the config is the shared physics without seed or grid, so
  // that it cannot be resumed as if it were one scan.
  write_dataset(f.path("c.h5"), c);
  const Dataset back = read_dataset(f.path("c.h5"));
  const nlohmann::json from = nlohmann::json::parse(back.combined_from);
  ASSERT_EQ(from.size(), 2u);
  EXPECT_EQ(from[1]["seed"], 8);
  EXPECT_EQ(from[1]["duplicates_left_out"], 2);
  EXPECT_EQ(from[1]["config"], b.config);
  EXPECT_EQ(back.config.find("\nseed"), std::string::npos) << back.config;
  EXPECT_EQ(back.config.find("\nphase_deg"), std::string::npos) << back.config;
  EXPECT_NE(back.config.find("\nparticles   "), std::string::npos) << back.config;
  auto o = options(f.path("c.h5"));
  o.resume = true;
  EXPECT_THROW(run(f.config, o), photoinj::InputError);
}

TEST(ScanEngine, CombineRefusesOtherPhysicsAndUnfinishedInputs) {
  Fixture f("engine_combine_bad");
  run(f.config, options(f.path("a.h5")));
  std::string more_particles = other_grid_scan_text(8);
  more_particles.replace(more_particles.find("particles = 100"), 15, "particles = 200");
  run(parse_scan_text(more_particles, "p.toml", "/tmp"), options(f.path("p.h5")));
  try {
    combine_datasets({f.path("a.h5"), f.path("p.h5")}, false);
    FAIL();
  } catch (const photoinj::InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(f.path("p.h5")), std::string::npos) << m;
    EXPECT_NE(m.find("not the same physics"), std::string::npos) << m;
    EXPECT_NE(m.find("particles"), std::string::npos) << m;
  }
  EXPECT_THROW(combine_datasets({f.path("a.h5")}, false), photoinj::InputError);

  // A scan still running (its journal beside the file) only with allow_unfinished, from its snapshot.
  run(parse_scan_text(other_grid_scan_text(8), "b.toml", "/tmp"), options(f.path("b.h5")));
  scantest::write_text(Journal::path_for(f.path("b.h5")), "x\n");
  try {
    combine_datasets({f.path("a.h5"), f.path("b.h5")}, false);
    FAIL();
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("unfinished"), std::string::npos) << e.what();
  }
  std::vector<CombineSource> report;
  EXPECT_EQ(combine_datasets({f.path("a.h5"), f.path("b.h5")}, true, &report).n_points(), 40u);
  EXPECT_TRUE(report[1].unfinished);
}

TEST(ScanEngine, ResumeRefusesAnotherConfigOrShard) {
  Fixture f("engine_resume_bad");
  run(f.config, options(f.path("d.h5")));
  const ScanConfig other = parse_scan_text(scantest::tiny_scan_text(8), "other.toml", "/tmp");
  auto o = options(f.path("d.h5"));
  o.resume = true;
  try {
    run(other, o);
    FAIL();
  } catch (const photoinj::InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(f.path("d.h5")), std::string::npos) << m;
    EXPECT_NE(m.find("other.toml"), std::string::npos) << m;
    EXPECT_NE(m.find("seed"), std::string::npos) << m;
  }
  o.shard = Shard{1, 2};
  EXPECT_THROW(run(f.config, o), photoinj::InputError);
  // The refused resumes left the file as it was, and no journal beside it.
  EXPECT_EQ(read_dataset(f.path("d.h5")).count(kDone), 30u);
  EXPECT_FALSE(fs::exists(Journal::path_for(f.path("d.h5"))));
  // Resuming a finished scan runs nothing.
  o.shard = Shard{};
  EXPECT_EQ(run(f.config, o).ran, 0u);
}

TEST(ScanEngine, UnwritableOutputIsAnErrorBeforeAnyPointRuns) {
  Fixture f("engine_unwritable");
  try {
    run(f.config, options("/tmp/photoinj_no_such_dir/d.h5"));
    FAIL();
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/tmp/photoinj_no_such_dir/d.h5"), std::string::npos) << e.what();
  }
}

// The durability claim: a scan SIGKILLed at any moment and restarted with --resume completes the file, and the
// result equals an uninterrupted run. The child process runs the engine with a fake runner slow enough that kills
// land before, during and between points, and snapshots every 10 ms so that they also land during file writes.
TEST(ScanEngine, SigkillAtRandomMomentsThenResumeEqualsUninterruptedRun) {
  Fixture f("engine_sigkill");
  run(f.config, options(f.path("reference.h5")));
  const std::string out = f.path("killed.h5");
  scantest::FakeRunner slow;
  slow.sleep_ms = 10;  // long enough that finishing takes several attempts, even on an idle machine
  std::mt19937 rng(2024);
  std::uniform_int_distribution<int> delay_us(0, 60000);
  std::size_t durable_before = 0;
  int kills = 0, completed = 0;
  for (int attempt = 0; attempt < 60 && completed == 0; ++attempt) {
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      try {
        auto o = options(out, slow);
        o.resume = attempt > 0;
        o.snapshot_every_s = 0.01;
        run(f.config, o);
      } catch (...) {
        _exit(3);
      }
      _exit(0);
    }
    ::usleep(static_cast<useconds_t>(delay_us(rng)));
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    if (WIFEXITED(status)) {
      ASSERT_EQ(WEXITSTATUS(status), 0) << "the scan failed instead of finishing";
      ++completed;
    } else {
      ++kills;
    }
    // Whatever the moment of the kill, the dataset on disk is a valid file, and no finished point is lost:
    // points in the file plus those in the journal never decrease.
    if (fs::exists(out)) {
      Dataset d;
      ASSERT_NO_THROW(d = read_dataset(out)) << "attempt " << attempt;
      std::vector<bool> have(d.n_points());
      for (std::size_t i = 0; i < d.n_points(); ++i) have[i] = d.status[i] != kNotRun;
      for (const auto& r : Journal::recover(Journal::path_for(out), d.config, "")) have.at(r.index) = true;
      const auto durable = static_cast<std::size_t>(std::count(have.begin(), have.end(), true));
      EXPECT_GE(durable, durable_before) << "attempt " << attempt;
      durable_before = durable;
    }
  }
  EXPECT_GE(kills, 3) << "the kills all came too late to test anything";
  // Finish (if the loop did not) and compare with the uninterrupted run.
  auto o = options(out);
  o.resume = true;
  run(f.config, o);
  scantest::expect_same_results(read_dataset(f.path("reference.h5")), read_dataset(out));
  EXPECT_FALSE(fs::exists(Journal::path_for(out)));
  for (const auto& e : fs::directory_iterator(f.dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
}

TEST(ScanEngine, TwoScansCannotWriteOneFile) {
  Fixture f("engine_lock");
  const std::string out = f.path("d.h5");
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    scantest::FakeRunner slow;
    slow.sleep_ms = 200;
    slow.started_marker = f.path("first_point_started");
    try {
      run(f.config, options(out, slow));
    } catch (...) {
      _exit(3);
    }
    _exit(0);
  }
  // Wait until the first scan holds the file's lock, then try a second one on it. The journal's existence is not
  // enough: the scan creates it and then locks it, and a second scan that came in between would take the lock
  // itself and refuse the first one instead. A scan runs points only once it holds the lock, so the wait is for the
  // first point to start (the fake tracker leaves a marker). The wait is on that state, not on a time: the bound
  // (60 s) only stops a broken child from hanging the test, and the first scan then runs for 30 x 200 ms, long past
  // the second one's refusal.
  const std::string started = f.path("first_point_started");
  for (int i = 0; i < 60000 && !fs::exists(started); ++i) ::usleep(1000);
  ASSERT_TRUE(fs::exists(started)) << "the first scan never started a point";
  try {
    run(f.config, options(out));
    ADD_FAILURE() << "a second scan on the same file was not refused";
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("another photoinj scan"), std::string::npos) << e.what();
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, nullptr, 0);
  // Once the first scan is gone, resuming works.
  auto o = options(out);
  o.resume = true;
  run(f.config, o);
  EXPECT_EQ(read_dataset(out).count(kDone), 30u);
}

TEST(ScanEngine, ResumeWithoutAFileStartsAfresh) {
  Fixture f("engine_resume_fresh");
  auto o = options(f.path("d.h5"));
  o.resume = true;
  EXPECT_EQ(run(f.config, o).ran, 30u);
}

// A finished dataset's bytes are its identity: models record its SHA-256 (train --resume refuses a changed one) and
// data/SHA256SUMS checks the datasets kept in git. So --resume of a finished scan or shard, which runs nothing,
// must not rewrite the file (HDF5 stamps each object with its write time, to the second: hence the pause), while a
// resume that does fold in journaled points writes them.
TEST(ScanEngine, ResumingAFinishedScanLeavesItsFileByteForByte) {
  Fixture f("engine_resume_finished");
  auto bytes = [](const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  };
  for (const std::string shard : {"", "1/2"}) {
    const std::string out = f.path(shard.empty() ? "whole.h5" : "shard.h5");
    auto o = options(out);
    if (!shard.empty()) o.shard = Shard::parse(shard);
    const ScanSummary first = run(f.config, o);
    ASSERT_GT(first.ran, 0u);
    const std::string before = bytes(out);
    std::this_thread::sleep_for(std::chrono::milliseconds(1100));
    o.resume = true;
    EXPECT_EQ(run(f.config, o).ran, 0u) << shard;
    EXPECT_EQ(bytes(out), before) << shard << ": a resume with nothing to do rewrote the file";
    EXPECT_FALSE(fs::exists(out + ".journal")) << shard;
  }
}

TEST(Describe, TableOneIsMaxAndMinOverFilteredPoints) {
  Fixture f("describe");
  run(f.config, options(f.path("d.h5")));
  const Dataset ds = read_dataset(f.path("d.h5"));
  const Table1 t = table1(ds, "d.h5");
  ASSERT_EQ(t.screens.size(), 2u);
  EXPECT_EQ(t.keys, photoinj::physics::surrogate_keys());
  // Fake transmission 0.1 + 0.9 exp(-(phase/60)^2): phases +-100 transmit 0.1 + 0.9 * 0.0622 = 15.6% < 20%,
  // so only phases -50, 0, 50 pass: 2 lasers x 3 phases x 3 solenoids = 18 points.
  EXPECT_EQ(t.screens[0].passed, 18u);
  double emax = -1, emin = 1;
  for (std::size_t i = 0; i < ds.n_points(); ++i) {
    if (std::abs(ds.phase_deg[i]) > 60) continue;
    emax = std::max(emax, ds.outputs.at("gun_exit").at("emit_nx_m")[i]);
    emin = std::min(emin, ds.outputs.at("gun_exit").at("emit_nx_m")[i]);
  }
  EXPECT_EQ(t.screens[0].ranges.at("emit_nx_m").max, emax);
  EXPECT_EQ(t.screens[0].ranges.at("emit_nx_m").min, emin);
  EXPECT_EQ(t.screens[0].ranges.at("n_particles").max, 100.0);
  const auto j = table1_json(t);
  EXPECT_EQ(j["screens"]["cc2_exit"]["passed"], 18);
  EXPECT_EQ(j["done"], 30);
  const std::string text = format_table1(t);
  EXPECT_NE(text.find("max gun_exit"), std::string::npos) << text;
  EXPECT_NE(text.find("passed"), std::string::npos) << text;
}

TEST(Progress, PlainLinesEveryFivePercentWhenNotATerminal) {
  std::FILE* tmp = std::tmpfile();
  ASSERT_NE(tmp, nullptr);
  {
    Progress p(100, 0, Progress::Mode::Lines, tmp, 5.0);
    for (std::size_t i = 1; i <= 100; ++i) p.update(i, i / 50);
    p.finish(100, 2);
  }
  std::rewind(tmp);
  char buf[4096];
  std::string all;
  while (std::fgets(buf, sizeof buf, tmp)) all += buf;
  std::fclose(tmp);
  const auto lines = static_cast<std::size_t>(std::count(all.begin(), all.end(), '\n'));
  EXPECT_EQ(lines, 20u) << all;  // 5%, 10%, ..., 95%, then the final line
  EXPECT_NE(all.find("points/min"), std::string::npos);
  EXPECT_NE(all.find("ETA"), std::string::npos);
  EXPECT_NE(all.find("100/100 points (100%)"), std::string::npos);
  EXPECT_NE(all.find("2 failed"), std::string::npos);
  EXPECT_EQ(Progress::duration(3725), "1h02m");
  EXPECT_EQ(Progress::duration(185), "3m05s");
}

// A sampled scan ([sampled] with a laser family, each two points one member) runs through the same engine: its
// points are fixed by the config before any runs, so shards merge into the whole scan and 1 and 3 jobs agree (bit
// for bit, with the fake runner's outputs a function of each point's setting, laser and seed), and the dataset
// holds every point's drawn setting and one image per member.
TEST(ScanEngine, SampledScanShardsAndJobsGiveTheWholeScan) {
  Fixture f("engine_sampled");
  const ScanConfig c = parse_scan_text(R"(screens = ["gun_exit"]
particles = 100
space_charge = false
phase_deg = [-20.0, 20.0]
solenoid = [0.8, 1.2]
[laser_family]
seed = 5
r_mm = [0.8, 1.4]
offset_mm = [0.0, 0.2]
[sampled]
count = 12
per_laser = 2
seed = 3
[image]
size_px = 16
)",
                                       "sampled.toml", "/tmp");
  auto o = options(f.path("whole.h5"));
  o.jobs = 1;
  run(c, o);
  const Dataset whole = read_dataset(f.path("whole.h5"));
  ASSERT_EQ(whole.n_points(), 12u);
  EXPECT_EQ(whole.lasers.size(), 6u);
  for (std::size_t i = 0; i < 12; ++i) {
    EXPECT_EQ(whole.phase_deg[i], c.point(i).phase_deg);
    EXPECT_EQ(whole.solenoid[i], c.point(i).solenoid);
    EXPECT_EQ(whole.laser_index[i], static_cast<int>(i / 2));
  }
  std::vector<std::string> shards;
  for (int i = 0; i < 2; ++i) {
    auto os = options(f.path("s" + std::to_string(i) + ".h5"));
    os.jobs = 3;
    os.shard = Shard{i, 2};
    run(c, os);
    shards.push_back(os.out);
  }
  std::size_t not_run = 99;
  const Dataset merged = merge_datasets(shards, &not_run);
  EXPECT_EQ(not_run, 0u);
  scantest::expect_same_results(whole, merged);
}
