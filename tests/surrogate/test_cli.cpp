// SPDX-License-Identifier: GPL-3.0-or-later
// `photoinj train`, `evaluate` and `predict` end to end on a small synthetic dataset, their JSON (docs/formats.md),
// transfer with --init-from, thread-count independence through the CLI, and clear errors for bad input.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "photoinj/physics/laser.hpp"
#include "photoinj/surrogate/evaluate.hpp"
#include "photoinj/surrogate/model.hpp"
#include "photoinj/surrogate/trainer.hpp"
#include "synthetic.hpp"
#include "test_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;

namespace {

struct Fixture {
  std::filesystem::path dir;
  std::string data, config, model, onnx;
};

const Fixture& fixture() {
  static Fixture f = [] {
    Fixture x;
    x.dir = pt::temp_dir("surrogate_cli");
    x.data = (x.dir / "data.h5").string();
    auto spec = pt::small_spec(3, 1, pt::range_inclusive(-30, 50, 10), pt::range_inclusive(0.6, 1.4, 0.2));
    spec.screens = {"gun_exit", "cc2_exit"};
    pt::write_synthetic(x.data, spec);
    x.config = (x.dir / "train.toml").string();
    std::ofstream(x.config) << "log_every = 1\n[model]\nconv_filters = [4, 4, 3]\ndense = [16, 12]\n";
    x.model = (x.dir / "gun.h5").string();
    x.onnx = (x.dir / "gun.onnx").string();
    const auto r = pt::run(pt::exe() + " train --data " + x.data + " --screen gun_exit --out " + x.model +
                           " --epochs 4 --seed 3 --onnx " + x.onnx + " --config " + x.config);
    EXPECT_EQ(r.status, 0) << r.output;
    return x;
  }();
  return f;
}

nlohmann::json run_json(const std::string& cmd) {
  const auto r = pt::run(cmd, /*merge_stderr=*/false);
  EXPECT_EQ(r.status, 0) << cmd << "\n" << r.output;
  try {
    return nlohmann::json::parse(r.output);
  } catch (const std::exception& e) {
    ADD_FAILURE() << cmd << ": not JSON: " << r.output;
    return {};
  }
}

}  // namespace

TEST(Cli, TrainWritesModelAndOnnx) {
  const Fixture& f = fixture();
  EXPECT_TRUE(std::filesystem::exists(f.model));
  EXPECT_GT(std::filesystem::file_size(f.onnx), 1000u);
  const Model m = Model::load(f.model);
  EXPECT_EQ(m.record.screen, "gun_exit");
  EXPECT_EQ(m.record.seed, 3u);
  EXPECT_EQ(m.record.log.size(), 4u);
  EXPECT_EQ(m.record.data_file, f.data);
  EXPECT_EQ(m.record.data_sha256, sha256_file(f.data));
  EXPECT_DOUBLE_EQ(m.fov_m, 4e-3);
  EXPECT_EQ(m.architecture().layers[0].units, 4);  // from --config
}

TEST(Cli, EvaluateJsonHasTheInterfaceKeys) {
  const Fixture& f = fixture();
  const auto j = run_json(pt::exe() + " evaluate --model " + f.model + " --data " + f.data + " --json");
  EXPECT_EQ(j["screen"], "gun_exit");
  const Model m = Model::load(f.model);
  for (const char* split : {"train", "validation", "test"}) {
    ASSERT_TRUE(j["splits"].contains(split)) << split;
    const auto& s = j["splits"][split];
    EXPECT_GT(s["count"].get<int>(), 0) << split;
    for (const auto& key : default_output_keys()) {
      ASSERT_TRUE(s.contains(key)) << split << " " << key;
      for (const char* field : {"mae", "std", "range", "mae_pct_of_range"})
        EXPECT_TRUE(s[key][field].is_number()) << split << " " << key << " " << field;
      EXPECT_NEAR(s[key]["mae_pct_of_range"].get<double>(),
                  100 * s[key]["mae"].get<double>() / s[key]["range"].get<double>(), 1e-9);
    }
  }
  EXPECT_EQ(j["splits"]["train"]["count"].get<std::size_t>(), m.record.train.size());
  EXPECT_EQ(j["splits"]["test"]["count"].get<std::size_t>(), m.record.test.size());
  // The text form: the paper's Table 2 layout.
  const auto r = pt::run(pt::exe() + " evaluate --model " + f.model + " --data " + f.data);
  EXPECT_EQ(r.status, 0) << r.output;
  for (const char* s : {"MAE", "STD", "train", "validation", "test", "energy_MeV", "% of range"})
    EXPECT_NE(r.output.find(s), std::string::npos) << s << "\n" << r.output;
  // --range-of: the ranges of another dataset (here the same one, so the same numbers) and where they came from.
  const auto jr =
      run_json(pt::exe() + " evaluate --model " + f.model + " --data " + f.data + " --range-of " + f.data + " --json");
  EXPECT_EQ(jr["range_of"]["data"], f.data);
  EXPECT_EQ(jr["splits"], j["splits"]);
  const auto bad = pt::run(pt::exe() + " evaluate --model " + f.model + " --data " + f.data +
                           " --range-of /tmp/photoinj_no_such_range.h5");
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.output.find("photoinj_no_such_range.h5"), std::string::npos) << bad.output;
}

TEST(Cli, EvaluatePointsOutHoldsEveryPointAndReproducesTheTable) {
  // --points-out: one CSV row per evaluated point. Independent checks: each row's prediction is the library's
  // Model::predict of that point (17 significant digits round-trip a double exactly), and the MAE recomputed from
  // the rows is evaluate --json's to rounding (1e-12 relative: the same sum, re-read from text).
  const Fixture& f = fixture();
  const std::string csv = (f.dir / "points.csv").string();
  const auto j =
      run_json(pt::exe() + " evaluate --model " + f.model + " --data " + f.data + " --points-out " + csv + " --json");
  const Model m = Model::load(f.model);
  const Dataset d = Dataset::read(f.data, "gun_exit");
  std::ifstream in(csv);
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  EXPECT_EQ(line.rfind("split,point,laser,phase_deg,solenoid,transmission,n_particles,n_particles_pred,", 0), 0u)
      << line;
  std::map<std::string, std::size_t> rows;
  std::map<std::string, std::array<double, kDefaultOutputs>> abs_err_sum;
  while (std::getline(in, line)) {
    // The laser field is quoted and holds commas: split it off first.
    const auto q0 = line.find('"'), q1 = line.find('"', q0 + 1);
    ASSERT_NE(q1, std::string::npos) << line;
    const std::string laser = line.substr(q0 + 1, q1 - q0 - 1);
    std::vector<std::string> head, tail;
    std::stringstream a(line.substr(0, q0)), b(line.substr(q1 + 2));
    for (std::string c; std::getline(a, c, ',');) head.push_back(c);
    for (std::string c; std::getline(b, c, ',');) tail.push_back(c);
    if (!line.empty() && line.back() == ',') tail.push_back("");  // an empty last column (no calibrated uncertainty)
    ASSERT_EQ(head.size(), 2u) << line;
    ASSERT_EQ(tail.size(), 3u + 4 * kDefaultOutputs) << line;
    const std::size_t i = std::stoul(head[1]);
    EXPECT_EQ(laser, d.lasers[static_cast<std::size_t>(d.laser_index[i])]);
    EXPECT_EQ(std::stod(tail[0]), d.phase_deg[i]);
    const auto want = m.predict(d.image(d.laser_index[i]), d.phase_deg[i], d.solenoid[i]);
    for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
      EXPECT_EQ(std::stod(tail[3 + 4 * k]), d.outputs[i][k]) << line;
      EXPECT_EQ(std::stod(tail[4 + 4 * k]), want[k]) << line;
      EXPECT_TRUE(tail[5 + 4 * k].empty()) << "one network has no spread: " << line;
      EXPECT_TRUE(tail[6 + 4 * k].empty()) << "one network has no calibrated uncertainty: " << line;
      abs_err_sum[head[0]][k] += std::abs(want[k] - d.outputs[i][k]);
    }
    ++rows[head[0]];
  }
  for (const char* split : {"train", "validation", "test"}) {
    ASSERT_EQ(rows[split], j["splits"][split]["count"].get<std::size_t>()) << split;
    for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
      const double mae = j["splits"][split][default_output_keys()[k]]["mae"].get<double>();
      EXPECT_NEAR(abs_err_sum[split][k] / double(rows[split]), mae, 1e-12 * std::abs(mae) + 1e-300) << split;
    }
  }
  const auto bad = pt::run(pt::exe() + " evaluate --model " + f.model + " --data " + f.data +
                           " --points-out /nonexistent_dir/points.csv");
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.output.find("/nonexistent_dir/points.csv"), std::string::npos) << bad.output;
}

TEST(Cli, ErrorBreakdownFromPointsCsvEqualsPredictPerPoint) {
  // tools/analysis/error_breakdown.py has two independent sources of the predictions: `photoinj predict --point`
  // per point, and evaluate --points-out. Both must give the same table to the printed digit.
  if (pt::run("/usr/bin/python3 -c 'import h5py, numpy'").status != 0)
    GTEST_SKIP() << "/usr/bin/python3 with h5py and numpy not available";
  const Fixture& f = fixture();
  const std::string csv = (f.dir / "points_eb.csv").string();
  ASSERT_EQ(pt::run(pt::exe() + " evaluate --model " + f.model + " --data " + f.data + " --points-out " + csv).status,
            0);
  const std::string script = "/usr/bin/python3 " + (pt::source_dir() / "tools/analysis/error_breakdown.py").string() +
                             " --model " + f.model + " --data " + f.data + " --screen gun_exit --by phase,laser";
  const auto from_csv = pt::run(script + " --points " + csv, /*merge_stderr=*/false);
  const auto from_predict = pt::run(script + " --photoinj " + pt::exe() + " --jobs 2", /*merge_stderr=*/false);
  ASSERT_EQ(from_csv.status, 0) << from_csv.output;
  ASSERT_EQ(from_predict.status, 0) << from_predict.output;
  EXPECT_NE(from_csv.output.find("by phase"), std::string::npos) << from_csv.output;
  EXPECT_EQ(from_csv.output, from_predict.output);
  // A CSV of another split's points (here: only the header) is refused, naming the file.
  const std::string empty = (f.dir / "points_empty.csv").string();
  {
    std::ifstream in(csv);
    std::string header;
    std::getline(in, header);
    std::ofstream(empty) << header << "\n";
  }
  const auto bad = pt::run(script + " --points " + empty);
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.output.find("points_empty.csv"), std::string::npos) << bad.output;
}

TEST(Cli, PredictDataPointEqualsTheLibrary) {
  const Fixture& f = fixture();
  const auto j = run_json(pt::exe() + " predict --model " + f.model + " --data " + f.data + " --point 12 --json");
  const Model m = Model::load(f.model);
  const Dataset d = Dataset::read(f.data, "gun_exit");
  const auto want = m.predict(d.image(d.laser_index[12]), d.phase_deg[12], d.solenoid[12]);
  ASSERT_EQ(j.size(), kDefaultOutputs + 2);  // the eight values and the guardrails
  for (std::size_t k = 0; k < kDefaultOutputs; ++k)
    EXPECT_EQ(j[default_output_keys()[k]].get<double>(), want[k]) << default_output_keys()[k];
  EXPECT_TRUE(j["outside_training_range"].empty()) << j.dump();  // a dataset point the model was trained beside
  const auto t = pt::run(pt::exe() + " predict --model " + f.model + " --data " + f.data + " --point 12");
  EXPECT_EQ(t.status, 0);
  EXPECT_NE(t.output.find("dataset"), std::string::npos) << t.output;  // the tracker's values beside
}

TEST(Cli, PredictLaserRendersAsTheScan) {
  // --laser renders with physics::LaserDensity at the model's image size and field of view, as `photoinj scan`.
  const Fixture& f = fixture();
  const std::string spec = "gaussian:sx=0.5mm,sy=0.7mm";
  const auto j =
      run_json(pt::exe() + " predict --model " + f.model + " --laser " + spec + " --phase 5 --solenoid 1.1 --json");
  const Model m = Model::load(f.model);
  const auto img = photoinj::physics::LaserDensity::from_spec(photoinj::physics::LaserSpec::parse(spec))
                       .render(m.image_height(), m.fov_m);
  const auto want = m.predict(img.data(), 5.0, 1.1);
  for (std::size_t k = 0; k < kDefaultOutputs; ++k)
    EXPECT_EQ(j[default_output_keys()[k]].get<double>(), want[k]) << default_output_keys()[k];
}

// Guardrails: a query outside the training ranges (the fixture's phases are -30..50 deg) is answered with a warning
// naming the input and its range, listed in --json, and refused with --strict (exit 1, the same reason); a query
// inside is answered silently.
TEST(Cli, PredictWarnsOutsideTheTrainingRangeAndStrictRefuses) {
  const Fixture& f = fixture();
  // A top-hat between the fixture's (0.4, 0.55, 0.7 mm): its image statistics are inside the training ranges.
  const std::string q = " predict --model " + f.model + " --laser tophat:r=0.55mm --solenoid 1.0 --phase ";
  const auto inside = pt::run(pt::exe() + q + "10");
  EXPECT_EQ(inside.status, 0) << inside.output;
  EXPECT_EQ(inside.output.find("warning"), std::string::npos) << inside.output;
  const auto outside = pt::run(pt::exe() + q + "80");
  EXPECT_EQ(outside.status, 0) << outside.output;
  EXPECT_NE(outside.output.find("warning: phase_deg = 80 is outside the training range [-30, 50]"), std::string::npos)
      << outside.output;
  const auto j = run_json(pt::exe() + q + "80 --json");
  ASSERT_EQ(j["outside_training_range"].size(), 1u) << j.dump();
  EXPECT_EQ(j["outside_training_range"][0]["key"], "phase_deg");
  EXPECT_EQ(j["outside_training_range"][0]["min"].get<double>(), -30.0);
  EXPECT_EQ(j["outside_training_range"][0]["max"].get<double>(), 50.0);
  const auto strict = pt::run(pt::exe() + q + "80 --strict");
  EXPECT_EQ(strict.status, 1) << strict.output;
  EXPECT_NE(strict.output.find("--strict"), std::string::npos) << strict.output;
  EXPECT_NE(strict.output.find("phase_deg = 80"), std::string::npos) << strict.output;
  EXPECT_EQ(pt::run(pt::exe() + q + "10 --strict").status, 0);
}

TEST(Cli, TransferAndThreadIndependence) {
  const Fixture& f = fixture();
  const std::string a = (f.dir / "cc2_t1.h5").string(), b = (f.dir / "cc2_t2.h5").string();
  const std::string common = " train --data " + f.data + " --screen cc2_exit --epochs 3 -q --init-from " + f.model;
  auto r1 = pt::run(pt::exe() + " --threads 1" + common + " --out " + a);
  auto r2 = pt::run(pt::exe() + " --threads 2" + common + " --out " + b);
  ASSERT_EQ(r1.status, 0) << r1.output;
  ASSERT_EQ(r2.status, 0) << r2.output;
  const Model ma = Model::load(a), mb = Model::load(b), gun = Model::load(f.model);
  EXPECT_EQ(ma.record.init_from, f.model);
  EXPECT_EQ(ma.record.init_from_sha256, sha256_file(f.model));
  EXPECT_EQ(ma.architecture(), gun.architecture());
  EXPECT_TRUE(ma.network().params() == mb.network().params()) << "1 and 2 threads give different models";
}

TEST(Cli, EnsembleTrainsPredictsWithSpreadAndEvaluatesCoverage) {
  // `train --ensemble 2`: the model file holds two members; predict --json adds "spread" (the members' sd, same
  // units, positive for two differently seeded networks) beside the interface's eight keys, whose values equal the
  // library's mean; evaluate --json adds spread_mean and within_2_spread per parameter.
  const Fixture& f = fixture();
  const std::string model = (f.dir / "ens.h5").string();
  const auto r = pt::run(pt::exe() + " train --data " + f.data + " --screen gun_exit --out " + model +
                         " --epochs 3 --ensemble 2 --config " + f.config);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("ensemble member 2/2"), std::string::npos) << r.output;
  const Model m = Model::load(model);
  ASSERT_EQ(m.n_members(), 2u);
  const auto j = run_json(pt::exe() + " predict --model " + model + " --data " + f.data + " --point 7 --json");
  const Dataset d = Dataset::read(f.data, "gun_exit");
  const Prediction p = m.predict_with_spread({d.image(static_cast<std::size_t>(d.laser_index[7]))}, {d.phase_deg[7]},
                                             {d.solenoid[7]})[0];
  for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
    EXPECT_EQ(j[default_output_keys()[k]].get<double>(), p.mean[k]) << default_output_keys()[k];
    EXPECT_EQ(j["spread"][default_output_keys()[k]].get<double>(), p.spread[k]) << default_output_keys()[k];
    EXPECT_GT(p.spread[k], 0.0) << default_output_keys()[k];
  }
  EXPECT_EQ(j["ensemble_members"], 2);
  const auto e = run_json(pt::exe() + " evaluate --model " + model + " --data " + f.data + " --json");
  EXPECT_TRUE(e["splits"]["train"]["alpha_x"].contains("within_2_spread")) << e.dump();
  // evaluate --member 1: member 1 alone on the ensemble's splits, as the library's member_model evaluates it.
  const auto e1 = run_json(pt::exe() + " evaluate --model " + model + " --data " + f.data + " --member 1 --json");
  const Evaluation ref1 = evaluate(m.member_model(1), d, sha256_file(f.data));
  const auto j1 = to_json(ref1);
  EXPECT_EQ(e1["splits"]["validation"]["alpha_x"]["mae"], j1["splits"]["validation"]["alpha_x"]["mae"]);
  EXPECT_NE(e1["splits"]["validation"]["alpha_x"]["mae"], e["splits"]["validation"]["alpha_x"]["mae"]);
  const auto no_member = pt::run(pt::exe() + " evaluate --model " + model + " --data " + f.data + " --member 2");
  EXPECT_NE(no_member.status, 0);
  EXPECT_NE(no_member.output.find("--member 2: the model has 2 member(s)"), std::string::npos) << no_member.output;
  // calibrate: the training data's validation split (about 17 points here) is too small for a conformal
  // factor, a named error; a separate calibration dataset (other phases and solenoids, every point that passes
  // the filter) gives one, and predict --json then adds "uncertainty" = factor * spread.
  EXPECT_FALSE(m.calibrated());  // train left it uncalibrated for the same reason
  const std::string cal = (f.dir / "ens_cal.h5").string();
  const auto few = pt::run(pt::exe() + " calibrate --model " + model + " --data " + f.data + " --out " + cal);
  EXPECT_NE(few.status, 0);
  EXPECT_NE(few.output.find("needs at least 21"), std::string::npos) << few.output;
  EXPECT_NE(few.output.find("validation split"), std::string::npos) << few.output;
  const std::string other = (f.dir / "calibration_set.h5").string();
  auto spec = pt::small_spec(3, 1, pt::range_inclusive(-25, 45, 10), pt::range_inclusive(0.7, 1.3, 0.2));
  spec.screens = {"gun_exit", "cc2_exit"};
  pt::write_synthetic(other, spec);
  const auto cj =
      run_json(pt::exe() + " calibrate --model " + model + " --data " + other + " --out " + cal + " --json");
  EXPECT_GE(cj["points"].get<int>(), 21) << cj.dump();
  const Model mc = Model::load(cal);
  ASSERT_TRUE(mc.calibrated());
  EXPECT_EQ(mc.calibration.points, cj["points"].get<std::size_t>());
  EXPECT_EQ(mc.calibration.data_sha256, sha256_file(other));
  // In place (--out = --model), with the ONNX export of the calibrated model: the file is replaced whole, no
  // temporary is left beside it, and the ONNX file is written.
  const std::string onnx = (f.dir / "ens_cal.onnx").string();
  const auto inplace =
      pt::run(pt::exe() + " calibrate --model " + cal + " --data " + other + " --out " + cal + " --onnx " + onnx);
  ASSERT_EQ(inplace.status, 0) << inplace.output;
  EXPECT_TRUE(std::filesystem::exists(onnx));
  EXPECT_FALSE(std::filesystem::exists(cal + ".calibrating.h5"));
  EXPECT_EQ(Model::load(cal).calibration, mc.calibration);
  const auto jc = run_json(pt::exe() + " predict --model " + cal + " --data " + f.data + " --point 7 --json");
  for (std::size_t k = 0; k < kDefaultOutputs; ++k)
    EXPECT_DOUBLE_EQ(jc["uncertainty"][default_output_keys()[k]].get<double>(), mc.calibration.scale[k] * p.spread[k])
        << default_output_keys()[k];
  EXPECT_FALSE(j.contains("uncertainty"));
  // The reliability diagram (tools/plots/figures.py reliability) from evaluate --points-out: its share within 2
  // sigma, computed in Python from the CSV, is evaluate's within_2_spread and within_2_uncertainty (an independent
  // count of the same points; printed to 3 decimals, so equal to half a unit of the last digit, 5e-4).
  if (pt::run("/usr/bin/python3 -c 'import h5py, numpy, matplotlib'").status == 0) {
    const std::string csv = (f.dir / "cal_points.csv").string(), png = (f.dir / "reliability.png").string();
    const auto ev =
        run_json(pt::exe() + " evaluate --model " + cal + " --data " + other + " --json --points-out " + csv);
    const auto fig = pt::run("/usr/bin/python3 " + (pt::source_dir() / "tools/plots/figures.py").string() +
                                 " reliability " + csv + " " + png,
                             /*merge_stderr=*/false);
    ASSERT_EQ(fig.status, 0) << fig.output;
    EXPECT_TRUE(std::filesystem::exists(png));
    for (const std::string& key : {std::string("emit_nx_m"), std::string("beta_y_m")}) {
      const auto at = fig.output.find("  " + key + " ");
      ASSERT_NE(at, std::string::npos) << fig.output;
      std::istringstream line(fig.output.substr(at));
      std::string name, spread_word, unc_word;
      double spread_share = -1, unc_share = -1;
      line >> name >> spread_word >> spread_share >> unc_word >> unc_share;
      const auto& want = ev["splits"]["test"][key];
      EXPECT_NEAR(spread_share, want["within_2_spread"].get<double>(), 5e-4 + 1e-12) << fig.output;
      EXPECT_NEAR(unc_share, want["within_2_uncertainty"].get<double>(), 5e-4 + 1e-12) << fig.output;
    }
    // One network has no uncertainty to check: a one-line error, status 1.
    const std::string one_csv = (f.dir / "single_points.csv").string();
    ASSERT_EQ(
        pt::run(pt::exe() + " evaluate --model " + f.model + " --data " + other + " --points-out " + one_csv).status,
        0);
    const auto single = pt::run("/usr/bin/python3 " + (pt::source_dir() / "tools/plots/figures.py").string() +
                                " reliability " + one_csv + " " + png);
    EXPECT_EQ(single.status, 1) << single.output;
    EXPECT_NE(single.output.find("no ensemble spread"), std::string::npos) << single.output;
  }
  const auto single = pt::run(pt::exe() + " calibrate --model " + f.model + " --data " + other + " --out " + cal);
  EXPECT_NE(single.status, 0);
  EXPECT_NE(single.output.find("single network"), std::string::npos) << single.output;
  const auto bad =
      pt::run(pt::exe() + " train --data " + f.data + " --screen gun_exit --out " + model + " --ensemble 0");
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.output.find("--ensemble"), std::string::npos) << bad.output;
}

TEST(Cli, EnsembleResumeTakesTheCheckpointsMembers) {
  // `train --ensemble 3` writes OUT.partial.h5 after each member and removes it when OUT is written; `--resume`
  // takes a checkpoint's members and trains the rest, giving the uninterrupted run's model bit for bit. The
  // checkpoint here is made by the library with the CLI's resolved settings (an interruption cannot be timed in a
  // test): its first member, as `train` would have left it after member 1.
  const Fixture& f = fixture();
  const std::string full = (f.dir / "ens3.h5").string(), resumed = (f.dir / "ens3_resumed.h5").string();
  const std::string args = " --data " + f.data + " --screen gun_exit --epochs 3 --ensemble 3 --config " + f.config;
  const auto r = pt::run(pt::exe() + " train" + args + " --out " + full);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_FALSE(std::filesystem::exists(full + ".partial.h5"));
  TrainConfig c = TrainConfig::parse_file(f.config);
  c.epochs = 3;
  c.ensemble = 3;
  const Dataset d = Dataset::read(f.data, "gun_exit");
  TrainInputs in;
  in.data = &d;
  in.config = c;
  in.data_sha256 = sha256_file(f.data);
  bool written = false;
  in.on_member_done = [&](const Model& m) {
    if (!written) m.save(resumed + ".partial.h5");
    written = true;
  };
  (void)train(in);
  ASSERT_TRUE(written);
  const auto rr = pt::run(pt::exe() + " train" + args + " --out " + resumed + " --resume");
  ASSERT_EQ(rr.status, 0) << rr.output;
  EXPECT_NE(rr.output.find("resume: 1 finished member(s)"), std::string::npos) << rr.output;
  EXPECT_NE(rr.output.find("ensemble member 1/3 (seed 1): taken from"), std::string::npos) << rr.output;
  EXPECT_FALSE(std::filesystem::exists(resumed + ".partial.h5"));
  const Model a = Model::load(full), b = Model::load(resumed);
  ASSERT_EQ(b.n_members(), 3u);
  for (std::size_t k = 0; k < 3; ++k) EXPECT_TRUE(a.member(k).params() == b.member(k).params()) << "member " << k;
  // A checkpoint of another run (here trained with another seed) is refused with the file's name.
  const auto other = pt::run(pt::exe() + " train" + args + " --seed 9 --out " + resumed);  // leaves no checkpoint
  ASSERT_EQ(other.status, 0) << other.output;
  in.config.seed = 9;
  in.config.epochs = 2;  // not the CLI's --epochs 3
  written = false;
  (void)train(in);
  const auto bad = pt::run(pt::exe() + " train" + args + " --seed 9 --out " + resumed + " --resume");
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.output.find(resumed + ".partial.h5: cannot resume from it"), std::string::npos) << bad.output;
}

TEST(Cli, PredictShowsDatasetValuesOnlyForTheSameLabels) {
  // A model of energy-windowed labels predicting a point of a whole-beam dataset: the prediction is made (images
  // and settings serve), but the dataset's values, another quantity, are not printed beside it.
  const Fixture& f = fixture();
  Model m = Model::load(f.model);
  const auto same = pt::run(pt::exe() + " predict --model " + f.model + " --data " + f.data + " --point 7");
  ASSERT_EQ(same.status, 0) << same.output;
  EXPECT_NE(same.output.find("dataset"), std::string::npos) << same.output;
  m.energy_window = 0.05;
  const std::string windowed = (f.dir / "windowed.h5").string();
  m.save(windowed);
  const auto other = pt::run(pt::exe() + " predict --model " + windowed + " --data " + f.data + " --point 7");
  ASSERT_EQ(other.status, 0) << other.output;
  EXPECT_NE(other.output.find("not shown"), std::string::npos) << other.output;
  EXPECT_EQ(other.output.find("       dataset"), std::string::npos) << other.output;
}

TEST(Cli, BadInputIsAClearError) {
  const Fixture& f = fixture();
  auto expect_error = [](const std::string& args, const std::string& fragment) {
    const auto r = pt::run(pt::exe() + " " + args);
    EXPECT_NE(r.status, 0) << args;
    EXPECT_NE(r.output.find(fragment), std::string::npos) << args << "\n" << r.output;
  };
  const std::string out = (f.dir / "x.h5").string();
  expect_error("train --data " + f.data + " --screen end --out " + out, "no screen 'end'");
  expect_error("train --data " + f.data + " --screen gun_exit --out /nonexistent-dir/m.h5", "does not exist");
  const std::string strict = (f.dir / "strict.toml").string();
  std::ofstream(strict) << "[data]\ntransmission_min = 1.0\n";
  expect_error("train --data " + f.data + " --screen gun_exit --out " + out + " --config " + strict,
               "passes the filter");
  const std::string typo = (f.dir / "typo.toml").string();
  std::ofstream(typo) << "epocs = 3\n";
  expect_error("train --data " + f.data + " --screen gun_exit --out " + out + " --config " + typo,
               "unknown key 'epocs'");
  const std::string junk = (f.dir / "junk.h5").string();
  std::ofstream(junk) << "junk";
  expect_error("evaluate --model " + junk + " --data " + f.data, junk);
  expect_error("predict --model " + f.data + " --data " + f.data + " --point 0", "not a photoinj surrogate model");
  expect_error("predict --model " + f.model + " --data " + f.data + " --point 100000", "--point 100000");
  expect_error("predict --model " + f.model + " --laser tophat:r=0.5mm --phase 0", "go together");
  expect_error(
      "predict --model " + f.model + " --laser tophat:r=0.5mm --phase 0 --solenoid 1 --data " + f.data + " --point 1",
      "either");
  expect_error("predict --model " + f.model + " --laser blob:r=1mm --phase 0 --solenoid 1", "blob");
}
