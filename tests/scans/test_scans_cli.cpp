// SPDX-License-Identifier: GPL-3.0-or-later
// `photoinj scan | merge | describe | render` end to end with the real tracker, kept small (few particles, no space
// charge, to gun_exit): layout read back with h5py, determinism over jobs/threads/shards/MPI ranks, SIGKILL of the
// real process and --resume, describe --all, combine --allow-unfinished, render's noise and blur, and every bad
// input a clear one-line error naming the file or key.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "photoinj/physics/simulation.hpp"
#include "photoinj/scans/dataset.hpp"
#include "photoinj/scans/journal.hpp"
#include "scan_test_support.hpp"
#include "test_support.hpp"

using namespace photoinj::scans;
using photoinj::testing::run;
namespace fs = std::filesystem;

namespace {

std::string exe() { return scantest::photoinj_exe(); }

// 2 lasers x 3 phases x 2 solenoids = 12 points of 200 particles each, no space charge, cathode to gun exit.
std::string small_scan(std::uint64_t seed = 3, const std::string& extra = "") {
  return "beamline = \"fast\"\n"
         "screens = [\"gun_exit\"]\n"
         "lasers = [\"tophat:r=1.2mm\", \"gaussian:sx=0.6mm,sy=1.2mm\"]\n"
         "particles = 200\n"
         "charge_C = 1e-9\n"
         "space_charge = false\n"
         "seed = " +
         std::to_string(seed) +
         "\n"
         "phase_deg = { values = [-20.0, 0.0, 20.0] }\n"
         "solenoid = { values = [0.9, 1.1] }\n" +
         extra + "[image]\nsize_px = 32\nfov_m = 4e-3\n";
}

struct Dir {
  fs::path path;
  explicit Dir(const std::string& name) : path(photoinj::testing::temp_dir(name)) {}
  ~Dir() { fs::remove_all(path); }
  std::string operator/(const std::string& f) const { return (path / f).string(); }
};

// OMP_WAIT_POLICY=passive: idle OpenMP threads sleep instead of spinning, which on a shared, oversubscribed test
// machine makes --threads-per-point 2 runs an order of magnitude faster (the results do not depend on it).
std::string scan_cmd(const std::string& toml, const std::string& out, const std::string& flags = "") {
  return "OMP_WAIT_POLICY=passive " + exe() + " scan " + toml + " --out " + out + " --progress lines " + flags;
}

void expect_error(const std::string& cmd, const std::vector<std::string>& mentions) {
  const auto r = run(cmd);
  EXPECT_NE(r.status, 0) << cmd << "\n" << r.output;
  EXPECT_NE(r.output.find("error"), std::string::npos) << r.output;
  for (const auto& m : mentions) EXPECT_NE(r.output.find(m), std::string::npos) << "'" << m << "' not in: " << r.output;
}

}  // namespace

TEST(ScanCli, TinyScanLayoutReadBackWithH5py) {
  Dir d("cli_layout");
  // A third, measured-like laser: a 16-bit, non-square camera image made here (background 500 counts, an
  // elliptical spot of 30000), named relative to the scan file.
  cv::Mat img(60, 90, CV_16U, cv::Scalar(500));
  cv::ellipse(img, cv::Point(45, 30), cv::Size(40, 25), 0, 0, 360, cv::Scalar(30000), cv::FILLED);
  ASSERT_TRUE(cv::imwrite(d / "vc.png", img));
  std::string text = small_scan();
  text.replace(text.find("\"gaussian"), 0, "\"image:vc.png,pixel=20um,background=500,threshold=0.02\", ");
  scantest::write_text(d / "s.toml", text);
  const auto r = run(scan_cmd(d / "s.toml", d / "data.h5"));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("18 done, 0 failed"), std::string::npos) << r.output;
  const std::string script = scantest::source_root() + "/tests/scans/check_dataset.py";
  const auto py = run("/usr/bin/python3 " + script + " " + (d / "data.h5") + " 3 18 gun_exit");
  EXPECT_EQ(py.status, 0) << py.output;
  // The physics is right: on crest the mean kinetic energy after the FAST gun is the public FAST ASTRA model's
  // 4.27 MeV (quoted to three digits; the embedded models agree with its maps to ~0.1%). Measured at phase 0,
  // solenoid 0.9, first laser: 4.26520, 4.26520, 4.26517 MeV with seeds 3, 4, 5 (scatter 3e-5 MeV), 0.0048 MeV
  // (0.11%) below 4.27. Tolerance 0.015 MeV: 3x that deviation.
  const Dataset ds = read_dataset(d / "data.h5");
  const double e = ds.outputs.at("gun_exit").at("energy_MeV")[2];  // phase 0, solenoid 0.9, first laser
  EXPECT_NEAR(e, 4.27, 0.015);
  EXPECT_EQ(ds.status, std::vector<std::int8_t>(18, kDone));
  // The image laser's spec was made absolute, and its rendered image shows the spot (1.8 x 1.2 mm wide inside the
  // 4 mm field: its centre pixel lit, a corner dark).
  EXPECT_EQ(ds.lasers[1], "image:" + (d / "vc.png") + ",pixel=20um,background=500,threshold=0.02");
  const std::size_t px = 32 * 32, centre = 16 * 32 + 16;
  EXPECT_FLOAT_EQ(ds.images[px + centre], 1.0f);
  EXPECT_FLOAT_EQ(ds.images[px + 0], 0.0f);
}

TEST(ScanCli, SameFileForAnyJobsThreadsShardsAndMpiRanks) {
  Dir d("cli_determinism");
  scantest::write_text(d / "s.toml", small_scan());
  ASSERT_EQ(run(scan_cmd(d / "s.toml", d / "j1.h5", "--jobs 1")).status, 0);
  const Dataset ref = read_dataset(d / "j1.h5");
  ASSERT_EQ(run(scan_cmd(d / "s.toml", d / "j2.h5", "--jobs 2")).status, 0);
  scantest::expect_same_results(ref, read_dataset(d / "j2.h5"));
  ASSERT_EQ(run(scan_cmd(d / "s.toml", d / "t2.h5", "--jobs 1 --threads-per-point 2")).status, 0);
  scantest::expect_same_results(ref, read_dataset(d / "t2.h5"));
  ASSERT_EQ(run(scan_cmd(d / "s.toml", d / "s0.h5", "--shard 0/2")).status, 0);
  ASSERT_EQ(run(scan_cmd(d / "s.toml", d / "s1.h5", "--shard 1/2")).status, 0);
  const auto m = run(exe() + " merge " + (d / "s0.h5") + " " + (d / "s1.h5") + " --out " + (d / "merged.h5"));
  ASSERT_EQ(m.status, 0) << m.output;
  scantest::expect_same_results(ref, read_dataset(d / "merged.h5"));
  // combine: the same scan twice holds every setting once (all of the second's are the first's), and one input
  // alone is an error with a non-zero exit.
  const auto c = run(exe() + " combine " + (d / "j1.h5") + " " + (d / "merged.h5") + " --out " + (d / "c.h5"));
  ASSERT_EQ(c.status, 0) << c.output;
  EXPECT_NE(c.output.find("0 of " + std::to_string(ref.n_points()) + " points taken"), std::string::npos) << c.output;
  EXPECT_EQ(read_dataset(d / "c.h5").n_points(), ref.n_points());
  const auto one = run(exe() + " combine " + (d / "j1.h5") + " --out " + (d / "c1.h5"));
  EXPECT_NE(one.status, 0);
  EXPECT_NE(one.output.find("at least two"), std::string::npos) << one.output;
  // MPI: two ranks share the points, rank 0 writes the file.
  const auto mpi = run("mpirun --allow-run-as-root --oversubscribe -np 2 -x OMP_WAIT_POLICY=passive " + exe() +
                       " scan " + (d / "s.toml") + " --out " + (d / "mpi.h5") + " --progress lines");
  ASSERT_EQ(mpi.status, 0) << mpi.output;
  EXPECT_NE(mpi.output.find("2 rank(s)"), std::string::npos) << mpi.output;
  scantest::expect_same_results(ref, read_dataset(d / "mpi.h5"));
}

// With space charge on, points running concurrently (each with its own Poisson solver and FFTW plans) and OpenMP
// threads inside a point (the deposit sums integer charge quanta, so the order of addition does not matter) give
// bit-identical outputs.
TEST(ScanCli, SpaceChargeOnSameForAnyJobsAndThreads) {
  Dir d("cli_sc_determinism");
  scantest::write_text(d / "s.toml",
                       "screens = [\"gun_exit\"]\nlasers = [\"tophat:r=1.2mm\"]\nparticles = 500\n"
                       "space_charge = true\nseed = 5\nphase_deg = { values = [-10.0, 10.0] }\n"
                       "solenoid = { values = [0.9, 1.1] }\n[image]\nsize_px = 16\nfov_m = 4e-3\n");
  ASSERT_EQ(run(scan_cmd(d / "s.toml", d / "j1.h5", "--jobs 1")).status, 0);
  ASSERT_EQ(run(scan_cmd(d / "s.toml", d / "j2.h5", "--jobs 2")).status, 0);
  ASSERT_EQ(run(scan_cmd(d / "s.toml", d / "t2.h5", "--jobs 1 --threads-per-point 2")).status, 0);
  const Dataset ref = read_dataset(d / "j1.h5");
  EXPECT_EQ(ref.count(kDone), 4u);
  scantest::expect_same_results(ref, read_dataset(d / "j2.h5"));
  scantest::expect_same_results(ref, read_dataset(d / "t2.h5"));
}

// The real process, SIGKILLed at chosen points of its progress, then resumed: the file completes and equals an
// uninterrupted run. The kills are triggered by progress, not by time (so the test does not depend on the
// machine's speed or load): each attempt is killed once `k` more records than it started with are in the journal
// (k = 0: as soon as the attempt's journal has its header). With --snapshot-every 0.05 the dataset is also
// rewritten while points run, so some kills land during file writes. The schedule adds at most 5 records (plus
// those finishing between the poll and the kill) of the 12, so at least the first three attempts cannot finish.
TEST(ScanCli, SigkillAndResumeEqualsUninterruptedRun) {
  Dir d("cli_sigkill");
  scantest::write_text(d / "s.toml", small_scan());
  ASSERT_EQ(run(scan_cmd(d / "s.toml", d / "ref.h5", "--jobs 2")).status, 0);
  const std::string out = d / "killed.h5", journal = Journal::path_for(out);
  const std::size_t schedule[] = {0, 1, 1, 2, 1, 0};
  int kills = 0;
  for (int attempt = 0; attempt < 6; ++attempt) {
    std::vector<std::string> argv{exe(), "scan", d / "s.toml", "--out", out, "--jobs", "2", "--snapshot-every", "0.05"};
    if (attempt > 0) argv.push_back("--resume");
    const std::size_t target = photoinj::testing::journal_records(journal) + schedule[attempt];
    kills += photoinj::testing::kill_at_journal_records(argv, journal, target);
    if (fs::exists(out)) {
      EXPECT_NO_THROW(read_dataset(out)) << "attempt " << attempt;
    }
  }
  EXPECT_GE(kills, 3);
  const auto r = run(scan_cmd(d / "s.toml", out, "--resume"));
  ASSERT_EQ(r.status, 0) << r.output;
  scantest::expect_same_results(read_dataset(d / "ref.h5"), read_dataset(out));
  EXPECT_FALSE(fs::exists(Journal::path_for(out)));
  // Resuming against another config is refused and leaves the file alone.
  scantest::write_text(d / "other.toml", small_scan(4));
  expect_error(scan_cmd(d / "other.toml", out, "--resume"), {out, "another scan config", "other.toml", "seed"});
  scantest::expect_same_results(read_dataset(d / "ref.h5"), read_dataset(out));
}

TEST(ScanCli, BadInputsAreClearErrors) {
  Dir d("cli_bad");
  const std::string grids = "phase_deg = { values = [0.0] }\nsolenoid = { values = [1.0] }\n";
  // A missing image file.
  scantest::write_text(d / "img.toml", "screens = [\"gun_exit\"]\nlasers = [\"image:nope.png\"]\n" + grids);
  expect_error(scan_cmd(d / "img.toml", d / "o.h5"), {"img.toml:2", "lasers", "nope.png", "not found"});
  // An unknown laser type.
  scantest::write_text(d / "laser.toml", "screens = [\"gun_exit\"]\nlasers = [\"donut:r=1mm\"]\n" + grids);
  expect_error(scan_cmd(d / "laser.toml", d / "o.h5"), {"laser.toml:2", "lasers[0]", "donut"});
  // An empty grid and a zero step.
  scantest::write_text(d / "empty.toml",
                       "screens = [\"gun_exit\"]\nlasers = [\"tophat:r=1mm\"]\n"
                       "phase_deg = { values = [] }\nsolenoid = { values = [1.0] }\n");
  expect_error(scan_cmd(d / "empty.toml", d / "o.h5"), {"empty.toml:3", "phase_deg.values", "empty"});
  scantest::write_text(d / "step.toml",
                       "screens = [\"gun_exit\"]\nlasers = [\"tophat:r=1mm\"]\n"
                       "phase_deg = { values = [0.0] }\nsolenoid = { start = 0.5, stop = 1.5, step = 0 }\n");
  expect_error(scan_cmd(d / "step.toml", d / "o.h5"), {"step.toml:4", "solenoid.step", "positive"});
  // An unknown key, an unknown screen.
  scantest::write_text(d / "key.toml", small_scan(3, "partcles = 10\n"));
  expect_error(scan_cmd(d / "key.toml", d / "o.h5"), {"key.toml:10", "unknown key 'partcles'"});
  scantest::write_text(d / "screen.toml", "screens = [\"gun_exitt\"]\nlasers = [\"tophat:r=1mm\"]\n" + grids);
  expect_error(scan_cmd(d / "screen.toml", d / "o.h5"), {"screen.toml:1", "screens", "gun_exitt"});
  // An unwritable output path.
  scantest::write_text(d / "ok.toml", small_scan());
  expect_error(scan_cmd(d / "ok.toml", "/tmp/photoinj_no_such_dir/o.h5"), {"/tmp/photoinj_no_such_dir/o.h5"});
  // A bad shard, a missing scan file.
  expect_error(scan_cmd(d / "ok.toml", d / "o.h5", "--shard 2/2"), {"--shard", "2/2"});
  expect_error(scan_cmd(d / "missing.toml", d / "o.h5"), {"missing.toml"});
  // Nothing was left behind by the failed runs.
  EXPECT_FALSE(fs::exists(d / "o.h5"));
}

TEST(ScanCli, DescribePrintsTableOne) {
  Dir d("cli_describe");
  scantest::write_text(d / "s.toml", small_scan());
  ASSERT_EQ(run(scan_cmd(d / "s.toml", d / "data.h5")).status, 0);
  const auto t = run(exe() + " describe " + (d / "data.h5"));
  ASSERT_EQ(t.status, 0) << t.output;
  EXPECT_NE(t.output.find("max gun_exit"), std::string::npos) << t.output;
  EXPECT_NE(t.output.find("emit_nx_m"), std::string::npos) << t.output;
  const auto j = run(exe() + " describe " + (d / "data.h5") + " --json", false);
  ASSERT_EQ(j.status, 0) << j.output;
  const auto doc = nlohmann::json::parse(j.output);
  EXPECT_EQ(doc["points"], 12);
  EXPECT_EQ(doc["particles"], 200);
  const Dataset ds = read_dataset(d / "data.h5");
  std::size_t passed = 0;
  for (std::size_t i = 0; i < ds.n_points(); ++i) passed += passes_filter(ds, "gun_exit", i);
  EXPECT_EQ(doc["screens"]["gun_exit"]["passed"], passed);
  EXPECT_GT(passed, 0u);
  // Without --all the table has the surrogate's eight keys; --all adds the rest (spot sizes, bunch length, charge),
  // each the max and min over the filtered points of its stored array.
  EXPECT_FALSE(doc["screens"]["gun_exit"].contains("sigma_x_m")) << doc.dump();
  const auto all = run(exe() + " describe " + (d / "data.h5") + " --json --all", false);
  ASSERT_EQ(all.status, 0) << all.output;
  const auto full = nlohmann::json::parse(all.output)["screens"]["gun_exit"];
  EXPECT_EQ(full["passed"], passed);
  for (const auto& key : photoinj::physics::beam_parameter_keys()) {
    ASSERT_TRUE(full.contains(key)) << key << " not in " << full.dump();
    double mx = -std::numeric_limits<double>::infinity(), mn = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < ds.n_points(); ++i)
      if (passes_filter(ds, "gun_exit", i)) {
        mx = std::max(mx, ds.outputs.at("gun_exit").at(key)[i]);
        mn = std::min(mn, ds.outputs.at("gun_exit").at(key)[i]);
      }
    EXPECT_EQ(full[key]["max"].get<double>(), mx) << key;
    EXPECT_EQ(full[key]["min"].get<double>(), mn) << key;
  }
  const auto text = run(exe() + " describe " + (d / "data.h5") + " --all");
  ASSERT_EQ(text.status, 0) << text.output;
  for (const char* key : {"sigma_x_m", "sigma_t_s", "charge_C"})
    EXPECT_NE(text.output.find(key), std::string::npos) << key << " not in: " << text.output;
  expect_error(exe() + " describe " + (d / "s.toml"), {"s.toml"});
}

// combine refuses an input whose scan is unfinished (its journal exists) and names it; with --allow-unfinished it
// takes the points of that input's latest snapshot, and says so. The unfinished input is a real scan killed once
// its journal holds 3 records (progress, not time), with a snapshot after every point (--snapshot-every 0.001), on
// another phase grid than the finished input (so none of its points are duplicates).
TEST(CombineCli, AllowUnfinishedTakesTheLatestSnapshot) {
  Dir d("cli_combine_unfinished");
  scantest::write_text(d / "a.toml", small_scan());
  std::string other = small_scan();
  other.replace(other.find("[-20.0, 0.0, 20.0]"), 18, "[-10.0, 10.0]");
  scantest::write_text(d / "b.toml", other);
  ASSERT_EQ(run(scan_cmd(d / "a.toml", d / "a.h5")).status, 0);
  const std::string b = d / "b.h5";
  ASSERT_TRUE(photoinj::testing::kill_at_journal_records(
      {exe(), "scan", d / "b.toml", "--out", b, "--jobs", "1", "--snapshot-every", "0.001"}, Journal::path_for(b), 3))
      << "the 8-point scan finished before its third record";
  ASSERT_TRUE(fs::exists(Journal::path_for(b)));
  const Dataset snapshot = read_dataset(b);
  const std::size_t taken = snapshot.count(kDone) + snapshot.count(kFailed);
  ASSERT_EQ(snapshot.n_points(), 8u);
  ASSERT_LT(taken, 8u);
  expect_error(exe() + " combine " + (d / "a.h5") + " " + b + " --out " + (d / "c.h5"),
               {b, "unfinished", "--allow-unfinished"});
  EXPECT_FALSE(fs::exists(d / "c.h5"));
  const auto r = run(exe() + " combine " + (d / "a.h5") + " " + b + " --out " + (d / "c.h5") + " --allow-unfinished");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find(std::to_string(taken) + " of 8 points taken"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("unfinished: its latest snapshot"), std::string::npos) << r.output;
  const Dataset c = read_dataset(d / "c.h5");
  EXPECT_EQ(c.n_points(), 12u + taken);
  EXPECT_EQ(c.count(kNotRun), 0u);
  EXPECT_TRUE(fs::exists(Journal::path_for(b)));  // the unfinished input is left as it was, resumable
}

TEST(RenderCli, WritesPngAndTiffAtTheRequestedDepthAndSize) {
  Dir d("cli_render");
  auto r = run(exe() + " render --laser gaussian:sx=0.6mm,sy=1.2mm --out " + (d / "g.png") + " --size 48 --fov 6mm");
  ASSERT_EQ(r.status, 0) << r.output;
  cv::Mat m = cv::imread(d / "g.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(m.rows, 48);
  EXPECT_EQ(m.depth(), CV_16U);
  double mn, mx;
  cv::minMaxLoc(m, &mn, &mx);
  EXPECT_EQ(mx, 65535.0);  // normalized to full scale
  // Taller than wide: sy = 2 sx, and the image's rows are y.
  int rows_lit = 0, cols_lit = 0;
  for (int i = 0; i < 48; ++i) {
    rows_lit += m.at<std::uint16_t>(i, 24) > 32768;
    cols_lit += m.at<std::uint16_t>(24, i) > 32768;
  }
  EXPECT_GT(rows_lit, cols_lit + 4);
  r = run(exe() + " render --laser tophat:r=1mm --out " + (d / "t.tif") + " --bits 8 --noise 0.02 --blur 50um");
  ASSERT_EQ(r.status, 0) << r.output;
  m = cv::imread(d / "t.tif", cv::IMREAD_UNCHANGED);
  EXPECT_EQ(m.depth(), CV_8U);
  EXPECT_EQ(m.rows, 64);
  expect_error(exe() + " render --laser donut:r=1mm --out " + (d / "x.png"), {"donut"});
  expect_error(exe() + " render --laser tophat:r=1mm --out " + (d / "x.bmp"), {"x.bmp"});
}

// --noise and --blur have the size asked. Images as 32-bit float TIFF (no quantization), 128 px over 4 mm.
// Noise: the difference from the noiseless image, over the pixels between 25% and 75% of full scale (where the
// clamp to [0, 1] cannot act: 8 sigma away), has rms = --noise and mean 0. Blur: a Gaussian point-spread function
// of rms b convolved with the spot adds b^2 to its second moments, so sqrt(var(blurred) - var(sharp)) = b in x and
// y. Measured (printed): noise rms / 0.03 = 1.0232, 1.0042, 0.9890 with seeds 1, 2, 3 over 3820 pixels (rms
// deviation 1.5%; the sampling error of an rms of 3820 values is 1/sqrt(2 x 3820) = 1.1%): tolerance 4.5%; blur
// 99.98 and 199.94 um for 100 and 200 um (-0.03%: the kernel's truncation and the pixels): tolerance 0.1%.
TEST(RenderCli, NoiseAndBlurHaveTheConfiguredSize) {
  Dir d("cli_render_fx");
  auto render = [&](const std::string& laser, const std::string& name, const std::string& fx) {
    const auto r =
        run(exe() + " render --laser " + laser + " --size 128 --fov 4mm --bits 32 --out " + (d / name) + " " + fx);
    EXPECT_EQ(r.status, 0) << r.output;
    cv::Mat m = cv::imread(d / name, cv::IMREAD_UNCHANGED);
    EXPECT_EQ(m.type(), CV_32F);
    return m;
  };
  const std::string gauss = "gaussian:sx=0.6mm,sy=0.9mm";
  const cv::Mat clean = render(gauss, "g.tif", "");
  for (int seed : {1, 2, 3}) {
    const cv::Mat noisy = render(gauss, "gn.tif", "--noise 0.03 --seed " + std::to_string(seed));
    double sum = 0, sum2 = 0;
    int n = 0;
    for (int i = 0; i < clean.rows; ++i)
      for (int j = 0; j < clean.cols; ++j) {
        const double c = clean.at<float>(i, j);
        if (c < 0.25 || c > 0.75) continue;
        const double e = noisy.at<float>(i, j) - c;
        sum += e;
        sum2 += e * e;
        ++n;
      }
    const double mean = sum / n, rms = std::sqrt(sum2 / n - mean * mean);
    std::printf("noise 0.03, seed %d: rms %.5f (ratio %.4f), mean %+.2e over %d pixels\n", seed, rms, rms / 0.03, mean,
                n);
    ASSERT_GT(n, 1000);
    EXPECT_NEAR(rms / 0.03, 1.0, 0.045);
    EXPECT_NEAR(mean, 0.0, 4 * 0.03 / std::sqrt(n));  // 4 standard errors of the mean
  }
  // Second moments in m^2 about the centroid, pixel centres at (k + 0.5) * 4 mm / 128.
  auto variances = [](const cv::Mat& m) {
    const double px = 4e-3 / m.cols;
    double w = 0, sx = 0, sy = 0, sxx = 0, syy = 0;
    for (int i = 0; i < m.rows; ++i)
      for (int j = 0; j < m.cols; ++j) {
        const double v = m.at<float>(i, j), x = (j + 0.5) * px, y = (i + 0.5) * px;
        w += v;
        sx += v * x;
        sy += v * y;
        sxx += v * x * x;
        syy += v * y * y;
      }
    return std::make_pair(sxx / w - (sx / w) * (sx / w), syy / w - (sy / w) * (sy / w));
  };
  const auto sharp = variances(render("tophat:r=1mm", "t.tif", ""));
  for (double b_um : {100.0, 200.0}) {
    const auto blurred = variances(render("tophat:r=1mm", "tb.tif", "--blur " + std::to_string(int(b_um)) + "um"));
    const double bx = std::sqrt(blurred.first - sharp.first), by = std::sqrt(blurred.second - sharp.second);
    std::printf("blur %.0f um: measured %.2f um in x, %.2f um in y\n", b_um, bx * 1e6, by * 1e6);
    EXPECT_NEAR(bx / (b_um * 1e-6), 1.0, 1e-3) << b_um;
    EXPECT_NEAR(by / (b_um * 1e-6), 1.0, 1e-3) << b_um;
  }
}

// The datasets kept in git (data/README.md) are what the paper-scale results train on instead of scanning for hours:
// each must match the checksum it was committed with (a damaged or half-committed file fails here, not in a
// two-hour training), read as a dataset, and hold no failed points. `describe --json` counts its points.
TEST(DataKeptInGit, ChecksumsMatchAndEveryFileReadsAsADataset) {
  const fs::path data = photoinj::testing::source_dir() / "data";
  if (!fs::exists(data / "SHA256SUMS")) GTEST_SKIP() << "no data/SHA256SUMS in this checkout";
  auto sums = run("cd " + data.string() + " && sha256sum --check --strict SHA256SUMS");
  EXPECT_EQ(sums.status, 0) << sums.output;
  std::ifstream list(data / "SHA256SUMS");
  int files = 0;
  for (std::string hash, name; list >> hash >> name; ++files) {
    auto d = run(photoinj::testing::exe() + " describe " + (data / name).string() + " --json", false);
    ASSERT_EQ(d.status, 0) << name << ": " << d.output;
    const auto j = nlohmann::json::parse(d.output);
    EXPECT_EQ(j["failed"].get<int>(), 0) << name;
    EXPECT_GT(j["done"].get<int>(), 0) << name;
    EXPECT_EQ(j["done"].get<int>() + j["failed"].get<int>() + j["not_run"].get<int>(), j["points"].get<int>()) << name;
  }
  EXPECT_GE(files, 1);
}
