// SPDX-License-Identifier: GPL-3.0-or-later
// The main job end to end (`photoinj pipeline` on a tiny configuration), `photoinj compare`, and the figure
// scripts. The scan is small (one top-hat, 200 macroparticles, no space charge, to the gun exit) so that the test
// takes well under a minute; the physics of each step is tested in its own suite.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>

#include "photoinj/common/h5.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using photoinj::testing::exe;
using photoinj::testing::run;

namespace {

// Training grid: 17 phases x 7 solenoid strengths. Comparison points lie between the grid lines (new settings).
const char* kTrainScan = R"(beamline = "fast"
screens = ["gun_exit"]
lasers = ["tophat:r=1.0mm"]
particles = 200
charge_C = 1e-9
space_charge = false
seed = 3
phase_deg = { start = -40.0, stop = 40.0, step = 5.0 }
solenoid = { start = 0.7, stop = 1.3, step = 0.1 }
[image]
size_px = 32
fov_m = 4e-3
)";
const char* kCompareScan = R"(beamline = "fast"
screens = ["gun_exit"]
lasers = ["tophat:r=1.0mm"]
particles = 200
charge_C = 1e-9
space_charge = false
seed = 4
phase_deg = { values = [-22.5, 2.5, 17.5] }
solenoid = { values = [0.75, 1.05] }
[image]
size_px = 32
fov_m = 4e-3
)";

bool is_png(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  unsigned char sig[8] = {0};
  f.read(reinterpret_cast<char*>(sig), 8);
  const unsigned char png[8] = {0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A};
  return f.gcount() == 8 && std::equal(sig, sig + 8, png) && fs::file_size(p) > 1000;
}

struct PipelineFixture : public ::testing::Test {
  static fs::path dir;
  static photoinj::testing::RunResult pipeline;
  static void SetUpTestSuite() {
    dir = photoinj::testing::temp_dir("pipeline");
    std::ofstream(dir / "train_scan.toml") << kTrainScan;
    std::ofstream(dir / "compare_scan.toml") << kCompareScan;
    std::ofstream(dir / "pipeline.toml") << "scan = \"train_scan.toml\"\ncompare_scan = \"compare_scan.toml\"\n"
                                            "epochs = 200\nensemble = 3\nseed = 5\n";
    pipeline =
        run(exe() + " pipeline --config " + (dir / "pipeline.toml").string() + " --out " + (dir / "out").string());
  }
};
fs::path PipelineFixture::dir;
photoinj::testing::RunResult PipelineFixture::pipeline;

}  // namespace

TEST_F(PipelineFixture, WritesDatasetModelOnnxReportAndFigures) {
  ASSERT_EQ(pipeline.status, 0) << pipeline.output;
  const fs::path out = dir / "out";
  for (const char* f : {"dataset.h5", "model.h5", "model.onnx", "compare.h5", "report.md"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  // The four figures are valid PNG files (signature and a non-trivial size).
  for (const char* f : {"fig1_cathode_images.png", "fig2_emittance_vs_solenoid.png", "fig4_surrogate_vs_tracker.png",
                        "fig_loss.png", "fig_reliability.png"})
    EXPECT_TRUE(is_png(out / f)) << f;
  std::ifstream r(out / "report.md");
  std::string report((std::istreambuf_iterator<char>(r)), std::istreambuf_iterator<char>());
  for (const char* section : {"Table 1", "Table 2 analog", "Surrogate against tracker", "Figures", "Run time"})
    EXPECT_NE(report.find(section), std::string::npos) << section;
  EXPECT_NE(report.find("training settings `train.toml`, --epochs 200, --ensemble 3"), std::string::npos) << report;

  // The comparison figure for a chosen distribution (the paper's Figure 4 bottom is the asymmetric Gaussian), by
  // its spec; an unknown spec or an index past the compare scan's one laser is an error that names it.
  const std::string fig = "/usr/bin/python3 " + (photoinj::testing::source_dir() / "tools/plots/figures.py").string() +
                          " compare " + (out / "compare.h5").string() + " ";
  auto by_spec = run(fig + (dir / "fig4_by_spec.png").string() + " tophat:r=1.0mm");
  EXPECT_EQ(by_spec.status, 0) << by_spec.output;
  EXPECT_TRUE(is_png(dir / "fig4_by_spec.png"));
  for (const char* bad : {"donut:r=1mm", "1"}) {
    auto res = run(fig + (dir / "fig4_none.png").string() + " " + bad);
    EXPECT_EQ(res.status, 1) << res.output;
    EXPECT_NE(res.output.find(std::string("'") + bad + "'"), std::string::npos) << res.output;
  }
  EXPECT_FALSE(fs::exists(dir / "fig4_none.png"));
}

// The surrogate has learned the tracker's dependence on the settings: on points between the training grid lines,
// its mean absolute error is at most a quarter of that of the trivial model that predicts the training mean.
// Why a quarter: the gun-exit energy and beta are smooth in phase and solenoid (a few % of their range change per
// grid step), so interpolating between grid lines should cost little, while a constant predictor's error is a
// sizeable fraction of the range; an untrained or broken network sits near ratio 1. Measured with this
// configuration (seed 5, 200 epochs): energy 0.17, beta_x 0.08, beta_y 0.06 for one network (the pipeline's
// default before commit d2bc61c); 0.06, 0.07, 0.03 for the three-member ensemble the fixture trains. A coarser 9 x 5
// grid with 300 epochs gave 0.25-0.32 (underfit), which is why the grid is 17 x 7. Only smooth parameters are checked:
// the count of transmitted particles at 200 macroparticles is noisy at the level of its range here.
TEST_F(PipelineFixture, SurrogatePredictsTrackerOnUnseenSettings) {
  ASSERT_EQ(pipeline.status, 0) << pipeline.output;
  const fs::path out = dir / "out";
  auto res =
      run(exe() + " compare --model " + (out / "model.h5").string() + " --scan " +
              (dir / "compare_scan.toml").string() + " --json --progress off --data-out " + (dir / "cmp.h5").string(),
          false);
  ASSERT_EQ(res.status, 0) << res.output;
  const auto j = nlohmann::json::parse(res.output);
  EXPECT_EQ(j["points"].get<int>(), 6);
  // The timings are reported (positive, finite); which is faster is not asserted: wall-clock ratios depend on the
  // machine's load, and the speed-up is a benchmark's claim (bench/), not a test's.
  for (const char* t : {"surrogate_s_per_point", "tracker_s_per_point"}) {
    EXPECT_GT(j[t].get<double>(), 0.0) << t;
    EXPECT_TRUE(std::isfinite(j[t].get<double>())) << t;
  }

  // The trivial baseline from the files: training-set mean against the compared tracker values.
  auto train = photoinj::h5::open_file((out / "dataset.h5").string());
  auto cmp = photoinj::h5::open_file((dir / "cmp.h5").string());
  for (const char* key : {"energy_MeV", "beta_x_m", "beta_y_m"}) {
    auto t = photoinj::h5::read<double>(train, std::string("/outputs/gun_exit/") + key);
    auto c = photoinj::h5::read<double>(cmp, std::string("/outputs/gun_exit/") + key);
    double mean = 0;
    for (double v : t) mean += v / static_cast<double>(t.size());
    double baseline = 0;
    for (double v : c) baseline += std::abs(v - mean) / static_cast<double>(c.size());
    const double mae = j[key]["mae"].get<double>();
    EXPECT_LT(mae, 0.25 * baseline) << key << ": surrogate MAE " << mae << ", constant-predictor MAE " << baseline;
  }
}

// An ensemble through compare: the JSON adds per parameter the members' mean spread and the share of points whose
// error is within two spreads, and --out the spread per point; both are the statistics of the stored arrays
// (recomputed here from /tracker, /surrogate and /spread).
TEST_F(PipelineFixture, CompareReportsAnEnsemblesSpread) {
  ASSERT_EQ(pipeline.status, 0) << pipeline.output;
  const fs::path out = dir / "out";
  const std::string model = (dir / "ens.h5").string();
  auto tr = run(exe() + " train --data " + (out / "dataset.h5").string() + " --screen gun_exit --out " + model +
                " --epochs 30 --ensemble 2 -q");
  ASSERT_EQ(tr.status, 0) << tr.output;
  const std::string cmp = (dir / "cmp_ens.h5").string();
  auto res = run(exe() + " compare --model " + model + " --scan " + (dir / "compare_scan.toml").string() +
                     " --json --progress off --out " + cmp,
                 false);
  ASSERT_EQ(res.status, 0) << res.output;
  const auto j = nlohmann::json::parse(res.output);
  EXPECT_EQ(j["ensemble_members"].get<int>(), 2);
  auto f = photoinj::h5::open_file(cmp);
  for (const char* key : {"energy_MeV", "beta_x_m", "alpha_y"}) {
    const auto t = photoinj::h5::read<double>(f, std::string("/tracker/") + key);
    const auto p = photoinj::h5::read<double>(f, std::string("/surrogate/") + key);
    const auto sd = photoinj::h5::read<double>(f, std::string("/spread/") + key);
    ASSERT_EQ(sd.size(), t.size());
    double mean_sd = 0, within = 0;
    for (std::size_t i = 0; i < t.size(); ++i) {
      EXPECT_GT(sd[i], 0.0) << key;
      mean_sd += sd[i] / double(t.size());
      within += (std::abs(p[i] - t[i]) <= 2 * sd[i]) / double(t.size());
    }
    EXPECT_NEAR(j[key]["spread_mean"].get<double>(), mean_sd, 1e-12 * mean_sd) << key;
    EXPECT_NEAR(j[key]["within_2_spread"].get<double>(), within, 1e-12) << key;
  }
}

// compare --resume: the tracker's scan of a compare run, SIGKILLed once its journal (of --data-out) holds 2 of the
// 6 points (progress, not time), is continued by --resume to the same tracker values and the same report as an
// uninterrupted run (the surrogate is deterministic, the scan resumes bit for bit: ScanCli tests).
TEST_F(PipelineFixture, CompareResumedAfterAKillEqualsAnUninterruptedRun) {
  ASSERT_EQ(pipeline.status, 0) << pipeline.output;
  const fs::path out = dir / "out";
  const std::string model = (out / "model.h5").string(), scan = (dir / "compare_scan.toml").string();
  const std::string base = exe() + " compare --model " + model + " --scan " + scan + " --json --progress off --jobs 1";
  auto ref = run(base + " --data-out " + (dir / "cmp_ref.h5").string(), false);
  ASSERT_EQ(ref.status, 0) << ref.output;
  const std::string killed = (dir / "cmp_killed.h5").string();
  ASSERT_TRUE(photoinj::testing::kill_at_journal_records({exe(), "compare", "--model", model, "--scan", scan, "--json",
                                                          "--progress", "off", "--jobs", "1", "--data-out", killed},
                                                         killed + ".journal", 2))
      << "compare finished before its second point";
  ASSERT_TRUE(fs::exists(killed + ".journal"));
  auto resumed = run(base + " --data-out " + killed + " --resume", false);
  ASSERT_EQ(resumed.status, 0) << resumed.output;
  EXPECT_FALSE(fs::exists(killed + ".journal"));
  const auto a = nlohmann::json::parse(ref.output), b = nlohmann::json::parse(resumed.output);
  EXPECT_EQ(b["points"], a["points"]);
  for (const char* key :
       {"n_particles", "emit_nx_m", "emit_ny_m", "alpha_x", "alpha_y", "beta_x_m", "beta_y_m", "energy_MeV"})
    EXPECT_EQ(b[key]["mae"].get<double>(), a[key]["mae"].get<double>()) << key;
  auto fa = photoinj::h5::open_file((dir / "cmp_ref.h5").string());
  auto fb = photoinj::h5::open_file(killed);
  for (const char* key : {"energy_MeV", "emit_nx_m", "beta_y_m", "sigma_t_s"})
    EXPECT_EQ(photoinj::h5::read<double>(fb, std::string("/outputs/gun_exit/") + key),
              photoinj::h5::read<double>(fa, std::string("/outputs/gun_exit/") + key))
        << key;
}

// An interrupted pipeline loses nothing and a re-run finishes the job: `pipeline` killed (SIGKILL, the worst case)
// once its training scan has journalled 40 of its 119 points, then run again with the same command, gives the
// same dataset, bit for bit, and the same model as the fixture's uninterrupted run; the killed pipeline's running
// step (the scan, a child process) dies with it. The scan's points are seeded by
// their index and the training by the pipeline's seed, so "the same" is exact equality, not a tolerance.
TEST_F(PipelineFixture, ReRunAfterAKillMidScanEqualsAnUninterruptedRun) {
  ASSERT_EQ(pipeline.status, 0) << pipeline.output;
  const fs::path ref = dir / "out", killed = dir / "out_killed";
  const std::string config = (dir / "pipeline.toml").string();
  ASSERT_TRUE(photoinj::testing::kill_at_journal_records(
      {exe(), "pipeline", "--config", config, "--out", killed.string()}, killed / "dataset.h5.journal", 40))
      << "the pipeline's scan finished before its 40th point";
  // The step dies with the pipeline: once its lock is released the scan is still unfinished (an orphaned scan would
  // have run on to its 119th point and removed its journal, or still hold the lock at the re-run).
  ASSERT_TRUE(photoinj::testing::wait_for_journal_unlocked(killed / "dataset.h5.journal"));
  ASSERT_TRUE(fs::exists(killed / "dataset.h5.journal"));
  EXPECT_LT(photoinj::testing::journal_records(killed / "dataset.h5.journal"), 119u);
  EXPECT_FALSE(fs::exists(killed / "model.h5")) << "killed mid-scan, the pipeline must not have trained yet";
  const auto rerun = run(exe() + " pipeline --config " + config + " --out " + killed.string());
  ASSERT_EQ(rerun.status, 0) << rerun.output;
  EXPECT_FALSE(fs::exists(killed / "dataset.h5.journal")) << "the finished scan leaves no journal";
  EXPECT_TRUE(photoinj::testing::temporaries_in(killed).empty());

  auto fa = photoinj::h5::open_file((ref / "dataset.h5").string());
  auto fb = photoinj::h5::open_file((killed / "dataset.h5").string());
  for (const char* key :
       {"n_particles", "energy_MeV", "emit_nx_m", "emit_ny_m", "alpha_x", "beta_x_m", "beta_y_m", "sigma_t_s"})
    EXPECT_EQ(photoinj::h5::read<double>(fb, std::string("/outputs/gun_exit/") + key),
              photoinj::h5::read<double>(fa, std::string("/outputs/gun_exit/") + key))
        << key;
  // The model: its predictions on the comparison scan (the pipeline's own compare step) are the same numbers.
  auto ca = photoinj::h5::open_file((ref / "compare.h5").string());
  auto cb = photoinj::h5::open_file((killed / "compare.h5").string());
  for (const char* key : {"energy_MeV", "emit_nx_m", "beta_y_m"})
    EXPECT_EQ(photoinj::h5::read<double>(cb, std::string("/surrogate/") + key),
              photoinj::h5::read<double>(ca, std::string("/surrogate/") + key))
        << key;
}

TEST(Figures, BadInputFailsLoudly) {
  const std::string script = (photoinj::testing::source_dir() / "tools/plots/figures.py").string();
  const auto dir = photoinj::testing::temp_dir("figures_bad");
  auto missing =
      run("/usr/bin/python3 " + script + " cathode " + (dir / "none.h5").string() + " " + (dir / "x.png").string());
  EXPECT_EQ(missing.status, 1) << missing.output;
  EXPECT_NE(missing.output.find("none.h5"), std::string::npos) << missing.output;
  std::ofstream(dir / "junk.h5") << "not hdf5";
  auto junk =
      run("/usr/bin/python3 " + script + " loss " + (dir / "junk.h5").string() + " " + (dir / "x.png").string());
  EXPECT_EQ(junk.status, 1) << junk.output;
  auto unknown = run("/usr/bin/python3 " + script + " nosuchfigure a b");
  EXPECT_EQ(unknown.status, 1) << unknown.output;
  EXPECT_FALSE(fs::exists(dir / "x.png"));
}

// With no train_config the pipeline trains by its default settings, written into --out as train.toml so the run
// can be repeated from its files; `ensemble` overrides their member count (the fixture asks for 3 to keep the test
// short, so the default of 5 is checked here only as the text of train.toml). The model is then an ensemble whose
// uncertainty is calibrated: the default 20% validation share of this fixture's 119 points gives 24 validation
// points, above the 21 the conformal fit needs (docs/surrogate.md), and evaluate's points file carries it.
TEST_F(PipelineFixture, TrainsACalibratedEnsembleByDefault) {
  ASSERT_EQ(pipeline.status, 0) << pipeline.output;
  const fs::path out = dir / "out";
  ASSERT_TRUE(fs::exists(out / "train.toml"));
  std::ifstream t(out / "train.toml");
  const std::string train_toml((std::istreambuf_iterator<char>(t)), std::istreambuf_iterator<char>());
  EXPECT_NE(train_toml.find("ensemble = 5"), std::string::npos) << train_toml;
  auto ev = run(exe() + " evaluate --model " + (out / "model.h5").string() + " --data " +
                    (out / "dataset.h5").string() + " --json",
                false);
  ASSERT_EQ(ev.status, 0) << ev.output;
  const auto j = nlohmann::json::parse(ev.output);
  EXPECT_EQ(j["ensemble_members"].get<int>(), 3);
  EXPECT_EQ(j["calibration"]["points"].get<int>(), 24) << j["calibration"].dump();
  std::ifstream pts(out / "evaluate_points.csv");
  std::string header;
  std::getline(pts, header);
  EXPECT_NE(header.find("energy_MeV_uncertainty"), std::string::npos) << header;
}

// tools/analysis/paper_tables.py (the validation MAE against the paper's Tables 2 and 3, with a bootstrap band)
// recomputes from evaluate's points file exactly the MAE % of range that evaluate itself reports: the same points,
// labels, predictions and ranges, so they agree to rounding (the CSV holds 17 significant digits).
TEST_F(PipelineFixture, PaperTablesScriptAgreesWithEvaluate) {
  ASSERT_EQ(pipeline.status, 0) << pipeline.output;
  const fs::path out = dir / "out";
  auto ev = run(exe() + " evaluate --model " + (out / "model.h5").string() + " --data " +
                    (out / "dataset.h5").string() + " --json",
                false);
  ASSERT_EQ(ev.status, 0) << ev.output;
  const auto j = nlohmann::json::parse(ev.output);
  const std::string script =
      "/usr/bin/python3 " + (photoinj::testing::source_dir() / "tools/analysis/paper_tables.py").string();
  const fs::path js = dir / "paper_tables.json";
  auto pt = run(script + " --table 2 --resamples 500 " + (out / "evaluate_points.csv").string() + " " +
                (out / "evaluate_points.csv").string() + " --json " + js.string());
  ASSERT_EQ(pt.status, 0) << pt.output;
  std::ifstream f(js);
  const auto p = nlohmann::json::parse(f);
  ASSERT_EQ(p["runs"].size(), 2u);
  const auto& r = p["runs"][0];
  EXPECT_EQ(r["points"].get<int>(), j["splits"]["validation"]["count"].get<int>());
  for (std::size_t k = 0; k < p["parameters"].size(); ++k) {
    const std::string key = p["parameters"][k];
    const double want = j["splits"]["validation"][key]["mae_pct_of_range"];
    EXPECT_NEAR(r["mae_pct"][k].get<double>(), want, 1e-9 * want) << key;
    // The bootstrap band brackets the sample's own MAE, and the paper's verdict is the comparison itself.
    EXPECT_LE(r["band_5_95_pct"][k][0].get<double>(), want) << key;
    EXPECT_GE(r["band_5_95_pct"][k][1].get<double>(), want) << key;
    EXPECT_EQ(r["meets"][k].get<bool>(), want <= p["paper_mae_pct"][k].get<double>()) << key;
  }
  EXPECT_FALSE(r.contains("test_over_validation"));  // one distribution: no held-out test split
  EXPECT_EQ(p["summary"]["runs"].get<int>(), 2);
  // Bad input names the file.
  auto bad = run(script + " --table 3 " + (dir / "no_such.csv").string());
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.output.find("no_such.csv"), std::string::npos) << bad.output;
}

// tools/analysis/generalization.py (a model on test sets of images it never saw, against the paper's tables, and
// the guards on frames outside the family): its validation row is evaluate's own validation MAE % of range (the
// same points and ranges, so they agree to rounding), a test set's row is evaluate's on that set, and each frame
// no family member looks like (saturated, a spot at the edge of the field of view, blank) is refused or flagged by
// predict, never predicted silently.
TEST_F(PipelineFixture, GeneralizationScriptAgreesWithEvaluateAndFlagsForeignFrames) {
  ASSERT_EQ(pipeline.status, 0) << pipeline.output;
  const fs::path out = dir / "out";
  const std::string model = (out / "model.h5").string(), data = (out / "dataset.h5").string();
  auto ev = run(exe() + " evaluate --model " + model + " --data " + data + " --json", false);
  ASSERT_EQ(ev.status, 0) << ev.output;
  const auto j = nlohmann::json::parse(ev.output);
  const std::string script =
      "/usr/bin/python3 " + (photoinj::testing::source_dir() / "tools/analysis/generalization.py").string();
  const fs::path js = dir / "generalization.json";
  auto g = run(script + " --photoinj " + exe() + " --model " + model + " --train " + data + " --table 2 --json " +
               js.string());
  ASSERT_EQ(g.status, 0) << g.output;
  std::ifstream f(js);
  const auto r = nlohmann::json::parse(f);
  const char* keys[] = {"n_particles", "emit_nx_m", "emit_ny_m", "alpha_x",
                        "alpha_y",     "beta_x_m",  "beta_y_m",  "energy_MeV"};
  const auto& row = r["sets"]["validation"];
  EXPECT_EQ(row["count"].get<int>(), j["splits"]["validation"]["count"].get<int>());
  for (std::size_t k = 0; k < 8; ++k) {
    const double want = j["splits"]["validation"][keys[k]]["mae_pct_of_range"];
    EXPECT_NEAR(row["mae_pct"][k].get<double>(), want, 1e-9 * want) << keys[k];
  }
  ASSERT_EQ(r["frames"].size(), 3u);
  for (const auto& fr : r["frames"]) EXPECT_NE(fr["verdict"].get<std::string>(), "PREDICTED SILENTLY") << fr.dump();
  auto bad = run(script + " --photoinj " + exe() + " --model " + model + " --train " + data +
                 " --table 2 --test x=" + (dir / "none.h5").string());
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.output.find("none.h5"), std::string::npos) << bad.output;
}

// tools/reproduce_table3.sh runs hours of scans and trainings across interruptions, so its bookkeeping is what must
// hold: a first run makes every file in order, a second run makes nothing (every output is there), and an
// interrupted ensemble (its OUT.partial.h5 there, OUT not) is resumed, alone, with --resume. A stand-in for the
// photoinj executable records each call and writes the file named by --out (or --points-out: the fixture's real
// points file, so that paper_tables.py runs on real numbers).
TEST_F(PipelineFixture, ReproduceTable3ResumesAndSkipsWhatIsFinished) {
  ASSERT_EQ(pipeline.status, 0) << pipeline.output;
  const fs::path d = dir / "reproduce";
  fs::create_directories(d);
  const fs::path fake = d / "photoinj", calls = d / "calls.txt";
  std::ofstream(fake) << "#!/bin/bash\necho \"$*\" >> " << calls.string() << "\n"
                      << "case \"$1\" in\n  --version) echo fake ;;\n"
                      << "  scan|merge|train) p=; for a; do [ \"$p\" = --out ] && : > \"$a\"; p=$a; done ;;\n"
                      << "  evaluate) p=; for a; do [ \"$p\" = --points-out ] && cp "
                      << (dir / "out" / "evaluate_points.csv").string() << " \"$a\"; p=$a; done ;;\nesac\n";
  fs::permissions(fake, fs::perms::owner_all);
  const std::string cmd = "P=" + fake.string() + " bash " +
                          (photoinj::testing::source_dir() / "tools/reproduce_table3.sh").string() + " --data " +
                          (d / "data").string() + " --out " + (d / "out").string() + " --seeds '1 2' --jobs 1";
  auto read_calls = [&] {
    std::ifstream f(calls);
    std::vector<std::string> lines;
    for (std::string l; std::getline(f, l);) lines.push_back(l);
    fs::remove(calls);
    return lines;
  };
  auto count = [](const std::vector<std::string>& lines, const std::string& what) {
    return std::count_if(lines.begin(), lines.end(), [&](const std::string& l) { return l.find(what) != l.npos; });
  };
  auto first = run(cmd);
  ASSERT_EQ(first.status, 0) << first.output;
  auto c1 = read_calls();
  EXPECT_EQ(count(c1, "scan examples/scans/cc2_fine.toml"), 2);
  EXPECT_EQ(count(c1, "--shard 0/2"), 1);
  EXPECT_EQ(count(c1, "--shard 1/2"), 1);
  EXPECT_EQ(count(c1, "merge "), 1);
  EXPECT_EQ(count(c1, "scan examples/scans/gun_fine.toml"), 1);
  EXPECT_EQ(count(c1, "train "), 3);  // the gun ensemble and one CC2 ensemble per seed
  EXPECT_EQ(count(c1, "--init-from " + (d / "out" / "gun_mix_ens5.h5").string()), 2);
  EXPECT_EQ(count(c1, "--config " + (photoinj::testing::source_dir() / "examples/training/cc2.toml").string()),
            2);  // the committed CC2 recipe, for every seed
  EXPECT_EQ(count(c1, "--resume"), 0);
  EXPECT_NE(first.output.find("every run meets"), std::string::npos) << first.output;  // Table 3 over 2 seeds

  auto second = run(cmd);
  ASSERT_EQ(second.status, 0) << second.output;
  auto c2 = read_calls();
  // gun_fine is scanned again with --resume (a no-op on a finished file: ScanEngine tests); the merged cc2_fine.h5
  // is there, so its shards are not touched.
  EXPECT_EQ(count(c2, "scan "), 1);
  EXPECT_EQ(count(c2, "scan examples/scans/gun_fine.toml"), 1);
  EXPECT_EQ(count(c2, "--resume"), 1);
  EXPECT_EQ(count(c2, "merge "), 0);
  EXPECT_EQ(count(c2, "train "), 0);

  fs::remove(d / "out" / "cc2_ens5_seed2.h5");
  std::ofstream(d / "out" / "cc2_ens5_seed2.h5.partial.h5") << "";
  auto third = run(cmd);
  ASSERT_EQ(third.status, 0) << third.output;
  auto c3 = read_calls();
  EXPECT_EQ(count(c3, "train "), 1);
  const auto resumed = std::find_if(c3.begin(), c3.end(), [](const std::string& l) {
    return l.rfind("train ", 0) == 0 && l.find("--seed 2") != l.npos && l.find("--resume") != l.npos;
  });
  EXPECT_NE(resumed, c3.end()) << "the interrupted seed-2 ensemble is not resumed";

  // --gun small: the CC2 ensembles start from the gun_small ensemble, trained on data/gun_small.h5, which is
  // scanned only when it is not there (git keeps it finished); gun_fine is neither scanned nor trained on.
  const std::string small = "P=" + fake.string() + " bash " +
                            (photoinj::testing::source_dir() / "tools/reproduce_table3.sh").string() + " --data " +
                            (d / "data").string() + " --out " + (d / "out_small").string() +
                            " --seeds '1 2' --jobs 1 --gun small";
  auto fourth = run(small);
  ASSERT_EQ(fourth.status, 0) << fourth.output;
  auto c4 = read_calls();
  EXPECT_EQ(count(c4, "scan examples/scans/gun_small.toml"), 1);
  EXPECT_EQ(count(c4, "gun_fine"), 0);
  EXPECT_EQ(count(c4, "--config examples/training/gun_small.toml"), 1);
  EXPECT_EQ(count(c4, "--init-from " + (d / "out_small" / "gun_small_ens5.h5").string()), 2);
  EXPECT_NE(fourth.output.find("--gun small"), std::string::npos) << fourth.output;  // the deviation is said
  fs::remove(d / "out_small" / "gun_small_ens5.h5");
  auto fifth = run(small);
  ASSERT_EQ(fifth.status, 0) << fifth.output;
  auto c5 = read_calls();
  EXPECT_EQ(count(c5, "scan "), 0);  // gun_small.h5 is there, finished: not scanned again
  EXPECT_EQ(count(c5, "train "), 1);
  // --cc2 F.h5: the CC2 ensembles are trained and evaluated on F (there, so nothing of cc2_fine is scanned), and
  // the same OUT with another CC2 dataset is refused.
  const fs::path window = d / "data" / "cc2_fine_window.h5";
  std::ofstream(window) << "";
  const std::string on_window = "P=" + fake.string() + " bash " +
                                (photoinj::testing::source_dir() / "tools/reproduce_table3.sh").string() +
                                " --data " + (d / "data").string() + " --out " + (d / "out_window").string() +
                                " --seeds '1 2' --jobs 1 --gun small --cc2 " + window.string();
  auto sixth = run(on_window);
  ASSERT_EQ(sixth.status, 0) << sixth.output;
  auto c6 = read_calls();
  EXPECT_EQ(count(c6, "cc2_fine.toml"), 0);
  EXPECT_EQ(count(c6, "--data " + window.string()), 4);  // two trainings, two evaluations
  auto swapped = run(on_window.substr(0, on_window.find(" --cc2 ")));
  EXPECT_EQ(swapped.status, 2);
  EXPECT_NE(swapped.output.find("dataset"), std::string::npos) << swapped.output;
  (void)read_calls();
  auto bad = run(small + " --gun medium");
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.output.find("--gun"), std::string::npos) << bad.output;
  // Another CC2 recipe into the same OUT is refused: its finished models would be skipped as that recipe's.
  auto other = run(small + " --recipe " +
                   (photoinj::testing::source_dir() / "examples/training/cc2_ensemble_capped.toml").string());
  EXPECT_EQ(other.status, 2);
  EXPECT_NE(other.output.find("another recipe"), std::string::npos) << other.output;
  EXPECT_EQ(read_calls().size(), 1u);  // --version only: nothing scanned or trained
}

TEST(Pipeline, BadEnsembleIsAnError) {
  const auto dir = photoinj::testing::temp_dir("pipeline_bad_ensemble");
  std::ofstream(dir / "p.toml") << "scan = \"quick\"\nensemble = 65\n";
  auto res = run(exe() + " pipeline --config " + (dir / "p.toml").string() + " --out " + (dir / "o").string());
  EXPECT_NE(res.status, 0);
  EXPECT_NE(res.output.find("p.toml"), std::string::npos) << res.output;
  EXPECT_NE(res.output.find("ensemble"), std::string::npos) << res.output;
  EXPECT_FALSE(fs::exists(dir / "o" / "dataset.h5"));
}

TEST(Pipeline, UnknownConfigKeyIsAnError) {
  const auto dir = photoinj::testing::temp_dir("pipeline_bad");
  std::ofstream(dir / "p.toml") << "scan = \"quick\"\nepochz = 3\n";
  auto res = run(exe() + " pipeline --config " + (dir / "p.toml").string() + " --out " + (dir / "o").string());
  EXPECT_NE(res.status, 0);
  EXPECT_NE(res.output.find("p.toml:2"), std::string::npos) << res.output;
  EXPECT_NE(res.output.find("epochz"), std::string::npos) << res.output;
}
