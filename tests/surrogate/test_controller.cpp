// SPDX-License-Identifier: GPL-3.0-or-later
// The neural controller (surrogate/controller.hpp, `photoinj train-controller`, `photoinj control`): trained on an
// analytic stand-in whose optimum is a known smooth function of the image, it reproduces that optimum on held-out
// images; deterministic for a seed and a thread count; the file round-trips bit for bit; the ONNX export gives
// predict's settings; the check of a choice names its reasons; the command line's answers and errors.
#include <gtest/gtest.h>
#include <omp.h>

#include <nlohmann/json.hpp>
#include <opencv2/dnn.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "photoinj/common/error.hpp"
#include "photoinj/surrogate/controller.hpp"
#include "photoinj/surrogate/dataset.hpp"
#include "photoinj/surrogate/rng.hpp"
#include "test_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;

namespace {

constexpr int kPx = 32;  // image side, pixels

// A synthetic spot: a Gaussian of rms width sigma_px (pixels, both planes) centred (cx, cy) px from the image
// centre, on kPx x kPx pixels (row-major, y over rows).
std::vector<float> spot(double cx, double cy, double sigma_px) {
  std::vector<float> img(kPx * kPx);
  for (int r = 0; r < kPx; ++r)
    for (int c = 0; c < kPx; ++c) {
      const double x = c - 0.5 * (kPx - 1) - cx, y = r - 0.5 * (kPx - 1) - cy;
      img[r * kPx + c] = static_cast<float>(std::exp(-(x * x + y * y) / (2 * sigma_px * sigma_px)));
    }
  return img;
}

// n spots with centroids uniform in [-4, 4] px and widths in [2, 5] px, from one seeded stream.
std::vector<std::vector<float>> spots(std::size_t n, std::uint64_t seed) {
  Rng rng(seed, 3);
  std::vector<std::vector<float>> out;
  for (std::size_t i = 0; i < n; ++i) {
    const double cx = rng.uniform(-4, 4), cy = rng.uniform(-4, 4), s = rng.uniform(2, 5);
    out.push_back(spot(cx, cy, s));
  }
  return out;
}

// The stand-in's optimum for an image, from its measured moments (image_rms_widths_px, image_centroid_px: what a
// controller must infer from the pixels): phase p0 = -20 + 12 (w - 2) deg with w the rms width (px), so -20..16 deg
// over the widths drawn; solenoid s0 = 1 + 0.04 cx, so 0.84..1.16 over the centroids drawn. Both smooth (linear) in
// the image's first and second moments.
Setting stand_in_optimum(const std::vector<float>& img) {
  const auto w = image_rms_widths_px(img.data(), kPx, kPx);
  const auto c = image_centroid_px(img.data(), kPx, kPx);
  return {-20.0 + 12.0 * (0.5 * (w[0] + w[1]) - 2.0), 1.0 + 0.04 * c[0]};
}

// A bowl in (phase, solenoid) around the image's optimum: emit_n_m = 1.05e-6 (1 + ((p - p0)/20)^2 +
// ((s - s0)/0.2)^2), as test_optimize.cpp's. `nan_above_px`: images wider than that give non-finite predictions
// (never feasible), to test the skipping of infeasible labels.
EvaluatorFactory stand_in(double nan_above_px = 1e9) {
  return [nan_above_px](const std::vector<float>& img) -> Evaluator {
    const Setting o = stand_in_optimum(img);
    const auto w = image_rms_widths_px(img.data(), kPx, kPx);
    const bool broken = 0.5 * (w[0] + w[1]) > nan_above_px;
    return [o, broken](const std::vector<Setting>& s) {
      std::vector<Prediction> out(s.size());
      for (std::size_t i = 0; i < s.size(); ++i) {
        const double dp = (s[i].phase_deg - o.phase_deg) / 20.0, ds = (s[i].solenoid - o.solenoid) / 0.2;
        const double e = broken ? std::nan("") : 1e-6 * (1.0 + dp * dp + ds * ds);
        out[i].mean = {1000.0, e, 1.1 * e, -1.0, -1.0, 5.0, 5.0, 4.0};
        out[i].uncertainty.assign(out[i].mean.size(), std::nan(""));
      }
      return out;
    };
  };
}

OptimizeRequest stand_in_request(int grid = 31) {
  OptimizeRequest r;
  r.objective = Objective::parse("min:emit_n_m", "--objective");
  r.phase_range_deg = {-30.0, 30.0};
  r.solenoid_range = {0.5, 1.5};
  r.grid = grid;
  r.particles_ref = 1000.0;
  return r;
}

ControllerTrainConfig small_config(int epochs) {
  ControllerTrainConfig c;
  c.epochs = epochs;
  c.seed = 3;
  return c;
}

template <class F>
auto with_threads(int threads, F&& f) {
  const int saved = omp_get_max_threads();
  omp_set_num_threads(threads);
  auto r = f();
  omp_set_num_threads(saved);
  return r;
}

/// A controller trained on 160 stand-in images (shared by the tests below).
struct Trained {
  std::vector<std::vector<float>> images = spots(160, 1);
  std::vector<ControllerLabel> labels = label_images(images, {}, stand_in_request(), stand_in());
  Controller c = fit_controller(images, labels, stand_in_request(), kPx, kPx, small_config(120));
};
const Trained& trained() {
  static Trained t;
  return t;
}

}  // namespace

TEST(Controller, LabelsAreTheStandInsOptimum) {
  // The label of each image is optimize()'s optimum of the bowl, which is (p0, s0) inside the bounds: the sweep
  // (31 x 31, steps 2 deg and 0.033) then Nelder-Mead converge on a quadratic to 1e-4 of a step (test_optimize.cpp);
  // asked to 1e-2 of a step.
  const Trained& t = trained();
  ASSERT_EQ(t.labels.size(), 160u);
  for (std::size_t i = 0; i < t.labels.size(); ++i) {
    const Setting o = stand_in_optimum(t.images[i]);
    ASSERT_TRUE(t.labels[i].feasible);
    EXPECT_NEAR(t.labels[i].setting.phase_deg, o.phase_deg, 0.02);
    EXPECT_NEAR(t.labels[i].setting.solenoid, o.solenoid, 3.3e-4);
  }
  EXPECT_EQ(t.c.record.images, 160u);
  EXPECT_EQ(t.c.record.skipped, 0u);
  EXPECT_EQ(t.c.record.train.size() + t.c.record.validation.size(), 160u);
  EXPECT_EQ(t.c.record.validation.size(), 32u);  // 20% of 160
  EXPECT_EQ(t.c.record.log.size(), 120u);
  EXPECT_GE(t.c.record.best_epoch, 1);
}

TEST(Controller, ReproducesTheStandInsOptimumOnHeldOutImages) {
  // 40 images never seen (another seed of the same distribution): the controller's setting against the stand-in's
  // optimum. The optimum spans 36 deg of phase and 0.32 of solenoid over these images (the bounds' span: 60 deg and
  // 1). Asked: a mean |error| below 2% of the bounds' span (1.2 deg, 0.02) and a worst below 6% (3.6 deg, 0.06): a
  // controller 10 times better than a constant guess (the labels' own spread is ~10 deg and ~0.09) and the search's
  // sweep step on a 51-point grid, which is the precision a coarse search gives.
  const Trained& t = trained();
  const auto held = spots(40, 2);
  std::vector<const float*> ptrs;
  for (const auto& img : held) ptrs.push_back(img.data());
  const std::vector<Setting> s = t.c.predict(ptrs);
  double ep = 0, es = 0, mp = 0, ms = 0;
  for (std::size_t i = 0; i < held.size(); ++i) {
    const Setting o = stand_in_optimum(held[i]);
    const double dp = std::abs(s[i].phase_deg - o.phase_deg), ds = std::abs(s[i].solenoid - o.solenoid);
    ep += dp / held.size();
    es += ds / held.size();
    mp = std::max(mp, dp);
    ms = std::max(ms, ds);
    // One at a time is bit for bit the batch (each sample on its own in the network).
    const Setting one = t.c.predict(held[i].data());
    EXPECT_EQ(one.phase_deg, s[i].phase_deg);
    EXPECT_EQ(one.solenoid, s[i].solenoid);
  }
  std::printf("held-out: mean |error| %.3f deg, %.4f solenoid; max %.3f deg, %.4f\n", ep, es, mp, ms);
  EXPECT_LT(ep, 0.02 * 60.0);
  EXPECT_LT(es, 0.02 * 1.0);
  EXPECT_LT(mp, 0.06 * 60.0);
  EXPECT_LT(ms, 0.06 * 1.0);
}

TEST(Controller, DeterministicForASeedAndAnyThreadCount) {
  // The labels are each image's own serial search and the fit is Network's fixed-slice gradient with a seeded
  // shuffle: the same weights, bit for bit, on 1 and 2 threads; another seed gives other weights.
  const auto images = spots(40, 5);
  auto run = [&](int threads, std::uint64_t seed) {
    return with_threads(threads, [&] {
      const auto labels = label_images(images, {}, stand_in_request(), stand_in());
      ControllerTrainConfig c = small_config(15);
      c.seed = seed;
      return fit_controller(images, labels, stand_in_request(), kPx, kPx, c);
    });
  };
  const Controller a = run(1, 3), b = run(2, 3), other = run(2, 4);
  EXPECT_TRUE(a.network().params() == b.network().params());
  EXPECT_EQ(a.record.labels, b.record.labels);
  EXPECT_EQ(a.record.validation, b.record.validation);
  EXPECT_FALSE(a.network().params() == other.network().params());
}

TEST(Controller, InfeasibleImagesAreSkippedAndCounted) {
  // Images wider than 4 px get a non-finite objective everywhere: their search is infeasible, their label says so,
  // and the fit leaves them out (record.skipped, neither split holds them).
  const auto images = spots(40, 6);
  const auto labels = label_images(images, {}, stand_in_request(), stand_in(4.0));
  std::size_t infeasible = 0;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    const auto w = image_rms_widths_px(images[i].data(), kPx, kPx);
    EXPECT_EQ(labels[i].feasible, 0.5 * (w[0] + w[1]) <= 4.0) << i;
    infeasible += labels[i].feasible ? 0 : 1;
  }
  ASSERT_GT(infeasible, 0u);
  const Controller c = fit_controller(images, labels, stand_in_request(), kPx, kPx, small_config(3));
  EXPECT_EQ(c.record.skipped, infeasible);
  for (auto i : c.record.train) EXPECT_TRUE(labels[static_cast<std::size_t>(i)].feasible);
  for (auto i : c.record.validation) EXPECT_TRUE(labels[static_cast<std::size_t>(i)].feasible);
  EXPECT_EQ(c.record.train.size() + c.record.validation.size(), 40u - infeasible);
  // Fewer than two feasible images is an error.
  EXPECT_THROW(fit_controller({images[0], images[1]}, {labels[0], ControllerLabel{}}, stand_in_request(), kPx, kPx,
                              small_config(1)),
               photoinj::InputError);
}

TEST(Controller, FileRoundTripsBitForBit) {
  // save then load: the same weights (stored as float, the network's precision), normalization, bounds and record;
  // so the same predictions, bit for bit. A file that is not a controller is an InputError naming it.
  const Trained& t = trained();
  Controller c = t.c;
  c.fov_m = 4e-3;
  c.record.model_file = "m.h5";
  c.record.family_file = "f.toml";
  const auto dir = pt::temp_dir("controller_io");
  const std::string path = (dir / "c.h5").string();
  c.save(path);
  const Controller d = Controller::load(path);
  EXPECT_TRUE(d.network().params() == c.network().params());
  EXPECT_EQ(d.normalization(), c.normalization());
  EXPECT_EQ(d.architecture(), c.architecture());
  EXPECT_EQ(d.phase_range_deg, c.phase_range_deg);
  EXPECT_EQ(d.solenoid_range, c.solenoid_range);
  EXPECT_EQ(d.fov_m, c.fov_m);
  EXPECT_EQ(d.record, c.record);
  const auto img = spots(1, 9)[0];
  EXPECT_EQ(d.predict(img.data()).phase_deg, c.predict(img.data()).phase_deg);
  // Not a controller: the model loader's error form, naming the file.
  const std::string junk = (dir / "junk.h5").string();
  { std::ofstream(junk) << "not hdf5"; }
  try {
    Controller::load(junk);
    ADD_FAILURE() << "no error";
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(junk), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

TEST(Controller, OnnxMatchesPredict) {
  // The ONNX graph (normalization, the network's layers as the surrogate's export writes them, de-standardization)
  // run by OpenCV's dnn against Controller::predict: float arithmetic in another order (OpenCV's own convolutions),
  // so equal to 1e-4 of the setting's standard deviation, far below any use (1e-3 deg).
  const Trained& t = trained();
  const auto dir = pt::temp_dir("controller_onnx");
  const std::string path = (dir / "c.onnx").string();
  write_controller_onnx(t.c, path);
  cv::dnn::Net net = cv::dnn::readNetFromONNX(path);
  ASSERT_FALSE(net.empty());
  for (auto img : spots(5, 11)) {
    const Setting s = t.c.predict(img.data());
    const int dims[4] = {1, 1, kPx, kPx};
    net.setInput(cv::Mat(4, dims, CV_32F, img.data()), "image");
    const cv::Mat out = net.forward("settings").clone();
    ASSERT_EQ(out.total(), 2u);
    EXPECT_NEAR(out.at<float>(0), s.phase_deg, 1e-4 * t.c.normalization().setting_std[0]);
    EXPECT_NEAR(out.at<float>(1), s.solenoid, 1e-4 * t.c.normalization().setting_std[1]);
  }
  std::filesystem::remove_all(dir);
}

namespace {

/// A two-member surrogate of random weights on kPx images (a spread, no calibration), with a training domain:
/// phase [-30, 30], solenoid [0.5, 1.5], centroids [-5, 5] px, rms widths [1.5, 5.5] px.
Model random_surrogate() {
  PaperNetOptions o;
  o.conv_filters = {2, 2, 2};
  o.dense = {8, 8};
  Normalization n;
  n.output_mean = {1000, 1e-6, 1e-6, 0, 0, 5, 5, 4};
  n.output_std = {10, 1e-7, 1e-7, 1, 1, 1, 1, 0.1};
  Model m(paper_architecture(kPx, kPx, o), n);
  m.network().initialize(1, 0.3);
  m.add_member().initialize(2, 0.3);
  m.record.domain.range = {InputRange{-30, 30}, InputRange{0.5, 1.5}, InputRange{-5, 5},
                           InputRange{-5, 5},   InputRange{1.5, 5.5}, InputRange{1.5, 5.5}};
  m.record.particles_ref = 2000;
  m.record.screen = "gun_exit";
  return m;
}

bool has(const ControlResult& r, UnsureReason why) {
  return std::find(r.reasons.begin(), r.reasons.end(), why) != r.reasons.end();
}

}  // namespace

TEST(Controller, ApplyReportsTheSurrogatesBeamAndWhyItIsUnsure) {
  // At the controller's choice the beam is the surrogate's prediction there (ImageSweep: bit for bit
  // predict_with_spread). The flags: an image outside the surrogate's training domain (a 9 px wide spot against
  // widths up to 5.5 px); a setting outside the controller's bounds (bounds narrowed to exclude its choice); a
  // constraint broken at the choice (transmission >= 2, impossible); the objective's uncertainty above the
  // threshold (a threshold of 0: any non-zero spread exceeds it). With --check, the gap is the objective at the
  // choice against the search's optimum, >= 0 for a minimum up to the search's own tolerance.
  const Model m = random_surrogate();
  Controller c = trained().c;
  const auto img = spot(1.0, -0.5, 3.0);
  ControlOptions opt;
  opt.uncertainty_fraction = 1e9;  // never uncertain
  ControlResult r = apply_controller(c, m, img, opt);
  const Prediction direct = m.predict_with_spread({img.data()}, {r.setting.phase_deg}, {r.setting.solenoid})[0];
  EXPECT_EQ(r.beam.mean, direct.mean);
  EXPECT_EQ(r.beam.spread, direct.spread);
  EXPECT_FALSE(r.unsure) << (r.messages.empty() ? "" : r.messages[0]);
  EXPECT_GT(r.controller_wall_s, 0.0);

  EXPECT_TRUE(has(apply_controller(c, m, spot(0, 0, 9.0), opt), UnsureReason::ImageOutsideDomain));
  opt.uncertainty_fraction = 0.0;
  r = apply_controller(c, m, img, opt);
  EXPECT_TRUE(r.unsure);
  EXPECT_TRUE(has(r, UnsureReason::ObjectiveUncertain));
  opt.uncertainty_fraction = 1e9;
  Controller narrow = c;
  narrow.phase_range_deg = {r.setting.phase_deg + 1.0, r.setting.phase_deg + 2.0};
  EXPECT_TRUE(has(apply_controller(narrow, m, img, opt), UnsureReason::SettingOutsideBounds));
  Controller strict = c;
  strict.record.constraints = {"transmission>=2"};
  EXPECT_TRUE(has(apply_controller(strict, m, img, opt), UnsureReason::ConstraintViolated));
  opt.check = true;
  opt.check_grid = 21;
  r = apply_controller(c, m, img, opt);
  ASSERT_TRUE(r.checked);
  ASSERT_EQ(r.search.status, OptimizeStatus::Optimal);
  EXPECT_GE(r.objective_gap, -1e-9);
  EXPECT_NEAR(r.objective_gap, (r.objective.mean - r.search.optimum.objective) / std::abs(r.search.optimum.objective),
              1e-15);
}

namespace {

/// A random 64 px surrogate file with a field of view, for the command line (the family renders at its size).
struct CliFiles {
  std::filesystem::path dir = pt::temp_dir("controller_cli");
  std::string model = (dir / "m.h5").string(), ctl = (dir / "c.h5").string();
  std::string family = (pt::source_dir() / "examples/scans/gun_family.toml").string();
  CliFiles() {
    PaperNetOptions o;
    o.conv_filters = {2, 2, 2};
    o.dense = {8, 8};
    Normalization n;
    n.output_mean = {1000, 1e-6, 1e-6, 0, 0, 5, 5, 4};
    n.output_std = {10, 1e-7, 1e-7, 1, 1, 1, 1, 0.1};
    Model m(paper_architecture(64, 64, o), n);
    m.network().initialize(1, 0.3);
    m.add_member().initialize(2, 0.3);
    m.record.members.resize(1);
    m.record.domain.range = {InputRange{-30, 30}, InputRange{0.5, 1.5}, InputRange{-10, 10},
                             InputRange{-10, 10}, InputRange{1, 20},    InputRange{1, 20}};
    m.record.particles_ref = 2000;
    m.record.screen = "gun_exit";
    m.fov_m = 5e-3;
    m.save(model);
  }
  ~CliFiles() { std::filesystem::remove_all(dir); }
};
const CliFiles& cli_files() {
  static CliFiles f;
  return f;
}

}  // namespace

TEST(ControllerCli, TrainsAndControls) {
  // train-controller on 6 members of the example family (11 x 11 searches, 5 epochs), then control --json on one
  // spec and --family on 3 held-out members with --check: the recorded model and its SHA-256, the objective, the
  // per-image settings inside the JSON, the gap and the unsure flag present.
  const CliFiles& f = cli_files();
  const auto r = pt::run(pt::exe() + " train-controller --model " + f.model + " --family " + f.family +
                         " --objective min:emit_n_m --constraint 'transmission>=0.5' --images 6 --grid 11 --epochs 5 "
                         "--out " +
                         f.ctl + " -q");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("6 images"), std::string::npos) << r.output;
  const Controller c = Controller::load(f.ctl);
  EXPECT_EQ(c.record.model_file, f.model);
  EXPECT_EQ(c.record.model_sha256, sha256_file(f.model));
  EXPECT_EQ(c.record.objective, "min:emit_n_m");
  EXPECT_EQ(c.record.constraints, std::vector<std::string>{"transmission>=0.5"});
  EXPECT_EQ(c.record.labels.size(), 6u);
  EXPECT_EQ(c.record.family_seed, 2026u);
  EXPECT_EQ(c.record.labels[0].laser.rfind("shaped:", 0), 0u);
  const auto j1 = pt::run(pt::exe() + " control --controller " + f.ctl + " --laser tophat:r=1.2mm --json", false);
  ASSERT_EQ(j1.status, 0) << j1.output;
  const auto j = nlohmann::json::parse(j1.output);
  ASSERT_EQ(j["images"].size(), 1u);
  EXPECT_TRUE(j["images"][0].contains("unsure"));
  EXPECT_TRUE(j["images"][0]["beam"].contains("uncertainty") || j["images"][0]["beam"].contains("spread"));
  const auto jf = pt::run(pt::exe() + " control --controller " + f.ctl + " --family " + f.family +
                              " --family-seed 7 --images 3 --check --check-grid 11 --json",
                          false);
  ASSERT_EQ(jf.status, 0) << jf.output;
  const auto k = nlohmann::json::parse(jf.output);
  EXPECT_EQ(k["images"].size(), 3u);
  EXPECT_EQ(k["summary"]["checked"].get<int>(), 3);
  EXPECT_TRUE(k["images"][0]["check"].contains("objective_gap"));
  EXPECT_NE(k["images"][0]["laser"], c.record.labels[0].laser);  // another family seed, other members
}

TEST(ControllerCli, BadInputIsAClearError) {
  const CliFiles& f = cli_files();
  auto expect_error = [](const std::string& args, const std::string& fragment) {
    const auto r = pt::run(pt::exe() + " " + args);
    EXPECT_NE(r.status, 0) << args << "\n" << r.output;
    EXPECT_NE(r.output.find(fragment), std::string::npos) << args << "\n" << r.output;
  };
  const std::string tc = "train-controller --model " + f.model + " --out " + f.dir.string() + "/x.h5 ";
  expect_error(tc + "--family " + f.family + " --objective min:emit_q", "--objective 'min:emit_q': unknown key");
  expect_error(tc + "--family " + f.family + " --objective min:emit_n_m@cc2_exit", "not 'cc2_exit'");
  const std::string quick = (pt::source_dir() / "examples/scans/quick.toml").string();
  expect_error(tc + "--family " + quick + " --objective min:emit_n_m", "has no [laser_family]");
  expect_error(
      "train-controller --model " + f.model + " --family " + f.family + " --objective min:emit_n_m --out " + f.model,
      "refusing to overwrite an input");
  expect_error("control --controller " + f.model + " --laser tophat:r=1mm", "not a valid photoinj controller");
  if (std::filesystem::exists(f.ctl)) {
    expect_error("control --controller " + f.ctl + " --laser tophat:r=1mm --family " + f.family,
                 "give either --laser SPEC or --family");
    expect_error("control --controller " + f.ctl + " --laser tophat:r=1mm --model " + f.dir.string() + "/none.h5",
                 "--model");
  }
}
