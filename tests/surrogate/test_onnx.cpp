// SPDX-License-Identifier: GPL-3.0-or-later
// The ONNX export loaded by OpenCV's dnn module (cv::dnn::readNetFromONNX, OpenCV 4.6) gives the same outputs as
// Model::predict. Tolerance: both run the same float32 network (OpenCV with its own kernels and summation order),
// so the standardized outputs agree to a few float roundings (~1e-6 relative of O(1) values); after
// de-standardization (mean + std * y) each parameter is compared within 1e-5 of the larger of its value and its
// standard deviation over the training set (the scale of the standardized output; a parameter whose value passes
// through zero, like alpha, has no relative error of its own there).
#include <gtest/gtest.h>

#include <opencv2/dnn.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <map>
#include <vector>

#include "photoinj/common/error.hpp"
#include "photoinj/surrogate/onnx.hpp"
#include "photoinj/surrogate/rng.hpp"
#include "photoinj/surrogate/trainer.hpp"
#include "synthetic.hpp"
#include "test_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;

namespace {

Model random_model(const Architecture& arch, std::uint64_t seed) {
  Normalization n;
  n.image_mean = 0.21;
  n.image_std = 0.37;
  n.scalar_mean = {-12.5, 1.05};
  n.scalar_std = {40.0, 0.3};
  // Offsets and scales like the paper's Table 1 (particles, emittances in m, Twiss, energy in MeV).
  n.output_mean = {3500, 2e-5, 2.1e-5, -40, -42, 80, 85, 4.2};
  n.output_std = {900, 3e-5, 3.1e-5, 90, 95, 150, 140, 0.3};
  n.image_moments = arch.n_scalars == 4;  // rms widths of the test's top-hats: ~3-9 px
  n.moment_mean = {5.5, 5.0};
  n.moment_std = {1.5, 2.0};
  Model m(arch, n);
  Network<float>& net = m.network();
  net.initialize(seed, 0.3);
  m.fov_m = 4e-3;
  m.record.screen = "gun_exit";
  return m;
}

/// OpenCV's outputs `names` of the ONNX graph for one image (H x W floats) and setting (phase deg, solenoid).
std::vector<cv::Mat> opencv_forward(cv::dnn::Net& net, std::vector<float>& img, int H, int W, double phase,
                                    double solenoid, const std::vector<cv::String>& names) {
  const int dims[4] = {1, 1, H, W};
  cv::Mat image(4, dims, CV_32F, img.data());
  float s[2] = {static_cast<float>(phase), static_cast<float>(solenoid)};
  cv::Mat scalars(1, 2, CV_32F, s);
  net.setInput(image, "image");
  net.setInput(scalars, "scalars");
  std::vector<cv::Mat> outs;
  net.forward(outs, names);
  for (cv::Mat& o : outs) o = o.clone();  // the net reuses its blobs on the next forward
  return outs;
}

double compare_with_opencv(const Model& m, const std::string& onnx_path, int n_points) {
  cv::dnn::Net cvnet = cv::dnn::readNetFromONNX(onnx_path);
  EXPECT_FALSE(cvnet.empty());
  const int H = m.image_height(), W = m.image_width();
  Rng rng(77);
  double worst = 0;
  for (int p = 0; p < n_points; ++p) {
    // A top-hat image of varying radius (what the network sees in use) plus some noise.
    pt::SyntheticLaser l{false, (0.3 + 0.1 * p) * 1e-3};
    std::vector<float> img = pt::render_synthetic(l, H, 4e-3);  // H x H; the first H x W pixels are used
    img.resize(static_cast<std::size_t>(H) * W);
    for (float& v : img) v += float(0.05 * rng.uniform());
    const double phase = rng.uniform(-60, 60), sol = rng.uniform(0.5, 1.5);
    const auto want = m.predict(img.data(), phase, sol);
    const cv::Mat out = opencv_forward(cvnet, img, H, W, phase, sol, {"params"}).at(0);
    EXPECT_EQ(out.total(), m.n_outputs());
    const float* got = out.ptr<float>();
    for (std::size_t k = 0; k < m.n_outputs(); ++k) {
      // A ln-learned output is compared relative to its value (its output_std is in ln units).
      const double scale = m.normalization().log_output[k]
                               ? std::abs(want[k])
                               : std::max(std::abs(want[k]), m.normalization().output_std[k]);
      const double err = std::abs(double(got[k]) - want[k]) / scale;
      worst = std::max(worst, err);
      EXPECT_LE(err, 1e-5) << m.output_keys()[k] << ": OpenCV " << got[k] << ", predict " << want[k];
    }
  }
  return worst;
}

/// n points for a model's H x W images: top-hats of varying radius plus noise (cropped from a square rendering),
/// settings spread over the training ranges; every point differs from the others in image and settings.
struct Points {
  std::vector<std::vector<float>> images;
  std::vector<double> phase, solenoid;
};

Points random_points(int H, int W, int n, std::uint64_t seed) {
  Rng rng(seed);
  Points p;
  const int side = std::max(H, W);
  for (int i = 0; i < n; ++i) {
    pt::SyntheticLaser l{false, (0.35 + 0.05 * i) * 1e-3};
    const std::vector<float> square = pt::render_synthetic(l, side, 4e-3);
    std::vector<float> img(static_cast<std::size_t>(H) * W);
    for (int r = 0; r < H; ++r)
      for (int c = 0; c < W; ++c)
        img[static_cast<std::size_t>(r) * W + c] =
            square[static_cast<std::size_t>(r) * side + c] + float(0.05 * rng.uniform());
    p.images.push_back(std::move(img));
    p.phase.push_back(rng.uniform(-60, 60));
    p.solenoid.push_back(rng.uniform(0.5, 1.5));
  }
  return p;
}

/// OpenCV's outputs `names` for points [b0, b0 + n) fed as one batch: `image` [n, 1, H, W], `scalars` [n, 2].
std::vector<cv::Mat> opencv_forward_batch(cv::dnn::Net& net, const Points& p, int b0, int n, int H, int W,
                                          const std::vector<cv::String>& names) {
  const int dims[4] = {n, 1, H, W};
  cv::Mat image(4, dims, CV_32F);
  cv::Mat scalars(n, 2, CV_32F);
  const std::size_t HW = static_cast<std::size_t>(H) * W;
  for (int i = 0; i < n; ++i) {
    std::copy(p.images[b0 + i].begin(), p.images[b0 + i].end(), image.ptr<float>() + i * HW);
    scalars.at<float>(i, 0) = static_cast<float>(p.phase[b0 + i]);
    scalars.at<float>(i, 1) = static_cast<float>(p.solenoid[b0 + i]);
  }
  net.setInput(image, "image");
  net.setInput(scalars, "scalars");
  std::vector<cv::Mat> outs;
  net.forward(outs, names);
  for (cv::Mat& o : outs) o = o.clone();
  return outs;
}

/// The largest differences of one comparison: in physical units, relative to the parameter's scale (what the
/// tolerance is on) and relative to the value itself.
struct Worst {
  double abs = 0, of_scale = 0, of_value = 0;
};

}  // namespace

TEST(Onnx, OpenCvMatchesPredictDefaultNetwork64px) {
  // The default network for the scan's default 64x64 images: input 2x2 average pool, conv 16@5x5, 16@3x3, 10@3x3
  // with same padding and 2x2 max pooling, dense 150, 70, 8.
  PaperNetOptions o;
  o.input_pool = 2;
  const Model m = random_model(paper_architecture(64, 64, o), 1);
  const auto dir = pt::temp_dir("surrogate_onnx");
  const std::string path = (dir / "m.onnx").string();
  write_onnx(m, path);
  const double worst = compare_with_opencv(m, path, 6);
  std::printf("  default network, 64x64: largest difference OpenCV - predict %.2e (of the parameter's scale)\n", worst);
}

TEST(Onnx, OpenCvMatchesPredictOfATrainedModel) {
  // What `train --onnx` exports: weights and normalization from the trainer (here 40 epochs on a synthetic dataset
  // of four distributions, 16 px images), not the random weights above.
  const auto dir = pt::temp_dir("surrogate_onnx_trained");
  const std::string data = (dir / "d.h5").string();
  pt::write_synthetic(data, pt::small_spec(3, 1, pt::range_inclusive(-30, 50, 10), pt::range_inclusive(0.6, 1.4, 0.2)));
  const Dataset d = Dataset::read(data, "gun_exit");
  TrainInputs in;
  in.data = &d;
  in.config.epochs = 40;
  in.config.log_every = 0;
  in.config.model.net.conv_filters = {4, 4, 3};
  in.config.model.net.dense = {16, 12};
  const Model m = train(in);
  ASSERT_GT(m.record.log.size(), 1u);
  const std::string path = (dir / "m.onnx").string();
  write_onnx(m, path);
  const double worst = compare_with_opencv(m, path, 6);
  std::printf("  trained network: largest difference OpenCV - predict %.2e (of the parameter's scale)\n", worst);
}

TEST(Onnx, OpenCvMatchesAModelOfOtherOutputs) {
  // A model of the centroid and the emittances ([targets] outputs): `params` is [batch, 6] in the model's order,
  // the metadata names the keys, and OpenCV's values are predict's (compare_with_opencv checks the width too).
  const auto dir = pt::temp_dir("surrogate_onnx_keys");
  const std::string data = (dir / "d.h5").string();
  pt::SyntheticSpec spec = pt::small_spec(2, 0, pt::range_inclusive(-30, 50, 20), pt::range_inclusive(0.6, 1.4, 0.4));
  spec.lasers.push_back({false, 0.6e-3, 0, 0, 0.4e-3, -0.2e-3});
  spec.write_centroid = true;
  pt::write_synthetic(data, spec);
  const std::vector<std::string> keys{"mean_x_m", "mean_y_m", "mean_xp_rad", "mean_yp_rad", "emit_nx_m", "emit_ny_m"};
  const Dataset d = Dataset::read(data, "gun_exit", keys);
  TrainInputs in;
  in.data = &d;
  in.config.epochs = 3;
  in.config.log_every = 0;
  in.config.split.test = "none";
  in.config.targets.outputs = keys;
  in.config.model.net.conv_filters = {4, 4, 3};
  in.config.model.net.dense = {16, 12};
  const Model m = train(in);
  const std::string path = (dir / "m.onnx").string();
  write_onnx(m, path);
  compare_with_opencv(m, path, 4);
  // Protobuf stores a string's bytes as they are: the metadata value appears verbatim in the file.
  std::ifstream f(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_NE(bytes.find("mean_x_m,mean_y_m,mean_xp_rad,mean_yp_rad,emit_nx_m,emit_ny_m"), std::string::npos);
}

TEST(Onnx, OpenCvMatchesPredictOtherLayerOptions) {
  // Average pooling, valid padding, a strided conv, no input pool, a non-square image (64 x 56).
  PaperNetOptions o;
  o.pool = LayerKind::AvgPool;
  o.same_padding = false;
  o.conv_filters = {6, 5, 4};
  o.conv_strides = {2, 1, 1};
  o.dense = {20, 10};
  const Model m = random_model(paper_architecture(64, 56, o), 2);
  const auto dir = pt::temp_dir("surrogate_onnx2");
  const std::string path = (dir / "m.onnx").string();
  write_onnx(m, path);
  const double worst = compare_with_opencv(m, path, 4);
  std::printf("  avg pool, valid padding, stride 2, 64x56: largest difference %.2e\n", worst);
}

TEST(Onnx, OpenCvMatchesPredictWithImageMoments) {
  // Image-moment inputs: the graph computes the image's rms widths from `image` (intensity sums by Gemm, then
  // sqrt(S2/S0 - (S1/S0)^2) in float) where predict uses image_rms_widths_px in double; the widths enter normalized
  // (O(1)), so float rounding moves the outputs by ~1e-7 of their scale, well inside the 1e-5.
  PaperNetOptions o;
  o.n_scalars = 4;
  o.dense = {30, 20};
  const Model m = random_model(paper_architecture(32, 40, o), 7);
  const auto dir = pt::temp_dir("surrogate_onnx_moments");
  const std::string path = (dir / "m.onnx").string();
  write_onnx(m, path);
  const double worst = compare_with_opencv(m, path, 6);
  std::printf("  image moments, 32x40: largest difference %.2e\n", worst);
}

TEST(Onnx, OpenCvMatchesAnEnsemblesMeanAndSpread) {
  // Three members of the default 32x32 network: `params` is their mean and `params_std` their sample standard
  // deviation, both compared with Model::predict_with_spread within 1e-5 of the parameter's output_std (the spread
  // is O(output_std) here: the members are independent random networks).
  Model m = random_model(paper_architecture(32, 32), 4);
  m.add_member().initialize(5, 0.3);
  m.add_member().initialize(6, 0.3);
  const auto dir = pt::temp_dir("surrogate_onnx_ensemble");
  const std::string path = (dir / "m.onnx").string();
  write_onnx(m, path);
  const double worst_mean = compare_with_opencv(m, path, 3);
  cv::dnn::Net cvnet = cv::dnn::readNetFromONNX(path);
  double worst = 0;
  for (int p = 0; p < 3; ++p) {
    pt::SyntheticLaser l{false, (0.5 + 0.2 * p) * 1e-3};
    std::vector<float> img = pt::render_synthetic(l, 32, 4e-3);
    const double phase = -20.0 + 15.0 * p, sol = 0.7 + 0.2 * p;
    const Prediction want = m.predict_with_spread({img.data()}, {phase}, {sol})[0];
    const std::vector<cv::Mat> outs = opencv_forward(cvnet, img, 32, 32, phase, sol, {"params", "params_std"});
    ASSERT_EQ(outs.size(), 2u);
    ASSERT_EQ(outs[1].total(), kDefaultOutputs);
    for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
      const double sd = m.normalization().output_std[k];
      EXPECT_GT(want.spread[k], 0.01 * sd) << default_output_keys()[k];
      const double err = std::abs(double(outs[1].ptr<float>()[k]) - want.spread[k]) / sd;
      worst = std::max(worst, err);
      EXPECT_LE(err, 1e-5) << m.output_keys()[k] << ": OpenCV " << outs[1].ptr<float>()[k] << ", predict "
                           << want.spread[k];
    }
  }
  std::printf("  ensemble of 3, 32x32: largest difference of the mean %.2e, of the spread %.2e\n", worst_mean, worst);
}

TEST(Onnx, CalibratedEnsembleHasTheUncertaintyOutput) {
  // A calibrated ensemble (calibration.hpp) gets a third output `params_uncertainty` = spread_scale * params_std,
  // compared with Prediction::uncertainty within 1e-5 of scale_k * output_std_k (the spread's tolerance above,
  // times the factor); an uncalibrated one has no such output (OpenCV then refuses to name it).
  Model m = random_model(paper_architecture(32, 32), 8);
  m.add_member().initialize(9, 0.3);
  m.add_member().initialize(10, 0.3);
  m.calibration.scale = {1.5, 2.0, 2.5, 3.0, 0.5, 1.0, 4.0, 1.25};
  m.calibration.points = 30;
  m.calibration.split = "validation";
  ASSERT_TRUE(m.calibrated());
  const auto dir = pt::temp_dir("surrogate_onnx_calibrated");
  const std::string path = (dir / "m.onnx").string();
  write_onnx(m, path);
  cv::dnn::Net cvnet = cv::dnn::readNetFromONNX(path);
  pt::SyntheticLaser l{false, 0.7e-3};
  std::vector<float> img = pt::render_synthetic(l, 32, 4e-3);
  const double phase = 5.0, sol = 0.9;
  const Prediction want = m.predict_with_spread({img.data()}, {phase}, {sol})[0];
  const std::vector<cv::Mat> outs =
      opencv_forward(cvnet, img, 32, 32, phase, sol, {"params", "params_std", "params_uncertainty"});
  ASSERT_EQ(outs.size(), 3u);
  ASSERT_EQ(outs[2].total(), kDefaultOutputs);
  for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
    EXPECT_DOUBLE_EQ(want.uncertainty[k], m.calibration.scale[k] * want.spread[k]) << default_output_keys()[k];
    const double tol = 1e-5 * m.calibration.scale[k] * m.normalization().output_std[k];
    EXPECT_NEAR(double(outs[2].ptr<float>()[k]), want.uncertainty[k], tol) << default_output_keys()[k];
  }
  // Uncalibrated: the graph ends at params_std.
  m.calibration = {};
  const std::string plain = (dir / "plain.onnx").string();
  write_onnx(m, plain);
  cv::dnn::Net cvplain = cv::dnn::readNetFromONNX(plain);
  EXPECT_ANY_THROW(opencv_forward(cvplain, img, 32, 32, phase, sol, {"params_uncertainty"}));
}

TEST(Onnx, OpenCvMatchesLnLearnedOutputs) {
  // Emittances and beta functions learned as ln(value) (their mean and std in ln units, as a training would set):
  // the graph's masked Exp matches predict within 1e-5 relative, for one network and for an ensemble.
  Model m = random_model(paper_architecture(32, 32), 7);
  Normalization& n = m.normalization();
  for (std::size_t k : {1u, 2u, 5u, 6u}) n.log_output[k] = true;
  n.output_mean[1] = n.output_mean[2] = std::log(2e-5);
  n.output_std[1] = n.output_std[2] = 0.8;
  n.output_mean[5] = n.output_mean[6] = std::log(30.0);
  n.output_std[5] = n.output_std[6] = 1.1;
  const auto dir = pt::temp_dir("surrogate_onnx_log");
  const std::string path = (dir / "m.onnx").string();
  write_onnx(m, path);
  const double single = compare_with_opencv(m, path, 3);
  m.add_member().initialize(8, 0.3);
  write_onnx(m, path);
  const double pair = compare_with_opencv(m, path, 3);
  // The spread of the exponentiated members (params_std), relative to the predicted value for the ln-learned
  // outputs and to output_std for the others.
  cv::dnn::Net cvnet = cv::dnn::readNetFromONNX(path);
  pt::SyntheticLaser l{false, 0.8e-3};
  std::vector<float> img = pt::render_synthetic(l, 32, 4e-3);
  const Prediction want = m.predict_with_spread({img.data()}, {5.0}, {0.9})[0];
  const std::vector<cv::Mat> outs = opencv_forward(cvnet, img, 32, 32, 5.0, 0.9, {"params", "params_std"});
  for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
    const double scale = n.log_output[k] ? std::abs(want.mean[k]) : n.output_std[k];
    EXPECT_LE(std::abs(double(outs[1].ptr<float>()[k]) - want.spread[k]) / scale, 1e-5) << default_output_keys()[k];
  }
  std::printf("  ln-learned outputs: largest difference %.2e (one network), %.2e (two)\n", single, pair);
}

TEST(Onnx, BatchAxisIsDynamicOpenCvRunsBatchesOf1And16) {
  // One exported file run by OpenCV with 16 different points fed one at a time (batch 1) and all at once (batch
  // 16): every row of every output equals Model::predict_with_spread of that point alone, for single networks (the
  // default one for 64 x 64 images, and average pooling, valid padding, a strided conv on 64 x 56), a calibrated
  // ensemble of 3 with ln-learned outputs (params, params_std, params_uncertainty) and a model with image moments
  // (32 x 40). Tolerance as above, 1e-5 of the parameter's scale: both sides run the same float32 network, OpenCV
  // with its own kernels and summation order (which could also change with the batch size, e.g. in its GEMM
  // blocking), so they differ by a few float roundings (~1e-7 to 1e-6 of O(1) standardized values). A batch that
  // mixed up, dropped or broadcast rows fails by far more: the 16 points' predictions differ from each other by over
  // 1e-3 of the scale (checked below), and each row is compared with its own point.
  struct Case {
    const char* what;
    Model model;
  };
  std::vector<Case> cases;
  {
    PaperNetOptions o;  // the default network for 64 x 64 images, as OpenCvMatchesPredictDefaultNetwork64px
    o.input_pool = 2;
    cases.push_back({"default network 64x64", random_model(paper_architecture(64, 64, o), 11)});
  }
  {
    PaperNetOptions o;  // as OpenCvMatchesPredictOtherLayerOptions
    o.pool = LayerKind::AvgPool;
    o.same_padding = false;
    o.conv_filters = {6, 5, 4};
    o.conv_strides = {2, 1, 1};
    o.dense = {20, 10};
    cases.push_back({"avg pool, valid, stride 2, 64x56", random_model(paper_architecture(64, 56, o), 16)});
  }
  {
    Model e = random_model(paper_architecture(32, 32), 12);
    e.add_member().initialize(13, 0.3);
    e.add_member().initialize(14, 0.3);
    Normalization& n = e.normalization();
    for (std::size_t k : {1u, 5u}) n.log_output[k] = true;
    n.output_mean[1] = std::log(2e-5);
    n.output_std[1] = 0.8;
    n.output_mean[5] = std::log(30.0);
    n.output_std[5] = 1.1;
    e.calibration.scale = {1.5, 2.0, 2.5, 3.0, 0.5, 1.0, 4.0, 1.25};
    e.calibration.points = 30;
    e.calibration.split = "validation";
    cases.push_back({"calibrated ensemble of 3, ln outputs", std::move(e)});
  }
  {
    PaperNetOptions o;
    o.n_scalars = 4;
    o.dense = {30, 20};
    cases.push_back({"image moments 32x40", random_model(paper_architecture(32, 40, o), 15)});
  }
  const auto dir = pt::temp_dir("surrogate_onnx_batch");
  constexpr int kBatch = 16;
  for (const Case& c : cases) {
    const Model& m = c.model;
    const bool ensemble = m.n_members() > 1;
    ASSERT_EQ(ensemble, m.calibrated()) << c.what;
    const std::string path = (dir / "m.onnx").string();
    write_onnx(m, path);
    cv::dnn::Net net = cv::dnn::readNetFromONNX(path);
    ASSERT_FALSE(net.empty()) << c.what;
    const int H = m.image_height(), W = m.image_width();
    const Points p = random_points(H, W, kBatch, 21);
    std::vector<cv::String> names{"params"};
    if (ensemble) names.insert(names.end(), {"params_std", "params_uncertainty"});
    std::vector<Prediction> want;
    for (int b = 0; b < kBatch; ++b)
      want.push_back(m.predict_with_spread({p.images[b].data()}, {p.phase[b]}, {p.solenoid[b]})[0]);
    const Normalization& nm = m.normalization();
    // The scale of output k's mean (as compare_with_opencv): its value for an ln-learned output, else the larger
    // of its value and its standard deviation over the training set. The spread's (and, times the calibration
    // factor, the uncertainty's) is that standard deviation, or the value for an ln-learned output, as in the
    // ensemble tests above.
    const auto scale = [&](std::size_t k, double v) {
      return nm.log_output[k] ? std::abs(v) : std::max(std::abs(v), nm.output_std[k]);
    };
    const auto spread_scale = [&](std::size_t k, double v) {
      return nm.log_output[k] ? std::abs(v) : nm.output_std[k];
    };
    double least_apart = HUGE_VAL;  // the smallest difference between point 0's prediction and another's
    for (int b = 1; b < kBatch; ++b) {
      double apart = 0;
      for (std::size_t k = 0; k < kDefaultOutputs; ++k)
        apart = std::max(apart, std::abs(want[b].mean[k] - want[0].mean[k]) / scale(k, want[0].mean[k]));
      least_apart = std::min(least_apart, apart);
    }
    EXPECT_GT(least_apart, 1e-3) << c.what << ": the points must predict differently for the test to see rows";
    // OpenCV's values at each batch size, [point][output][k], to show how far batch 16 moves them from batch 1.
    std::map<int, std::vector<double>> seen;
    const auto at = [&](int b, std::size_t o, std::size_t k) { return (b * names.size() + o) * kDefaultOutputs + k; };
    for (const int n : {1, kBatch}) {
      Worst worst;
      seen[n].resize(at(kBatch, 0, 0));
      for (int b0 = 0; b0 < kBatch; b0 += n) {
        const std::vector<cv::Mat> outs = opencv_forward_batch(net, p, b0, n, H, W, names);
        ASSERT_EQ(outs.size(), names.size()) << c.what;
        for (std::size_t o = 0; o < outs.size(); ++o) {
          ASSERT_EQ(outs[o].dims, 2) << c.what << " " << names[o];
          ASSERT_EQ(outs[o].size[0], n) << c.what << " " << names[o];
          ASSERT_EQ(outs[o].size[1], int(kDefaultOutputs)) << c.what << " " << names[o];
        }
        for (int i = 0; i < n; ++i) {
          const Prediction& w = want[b0 + i];
          for (std::size_t o = 0; o < outs.size(); ++o)
            for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
              const double expect = o == 0 ? w.mean[k] : o == 1 ? w.spread[k] : w.uncertainty[k];
              const double factor = o == 2 ? m.calibration.scale[k] : 1.0;
              const double got = outs[o].ptr<float>(i)[k];
              seen[n][at(b0 + i, o, k)] = got;
              const double d = std::abs(got - expect);
              const double err = d / (o == 0 ? scale(k, w.mean[k]) : factor * spread_scale(k, w.mean[k]));
              worst.abs = std::max(worst.abs, d);
              worst.of_scale = std::max(worst.of_scale, err);
              if (expect != 0) worst.of_value = std::max(worst.of_value, d / std::abs(expect));
              EXPECT_LE(err, 1e-5) << c.what << ", batch " << n << ", point " << b0 + i << ", " << names[o] << " "
                                   << default_output_keys()[k] << ": OpenCV " << got << ", predict " << expect;
            }
        }
      }
      std::printf("  %s, batch %2d: largest difference %.2e of the scale, %.2e of the value, %.2e absolute\n", c.what,
                  n, worst.of_scale, worst.of_value, worst.abs);
    }
    double moved = 0;  // informative: OpenCV need not give the same bits at both batch sizes
    for (std::size_t i = 0; i < seen[1].size(); ++i) moved = std::max(moved, std::abs(seen[kBatch][i] - seen[1][i]));
    std::printf("  %s: largest difference OpenCV batch 16 - batch 1 %.2e absolute\n", c.what, moved);
  }
}

TEST(Onnx, FileIsValidOnnxForTheOnnxChecker) {
  // When Debian's python3-onnx is installed, its checker validates the file (opset 13, IR 7) and its shapes.
  if (pt::run("/usr/bin/python3 -c 'import onnx'").status != 0) GTEST_SKIP() << "python3-onnx not installed";
  const Model m = random_model(paper_architecture(32, 32), 3);
  const auto dir = pt::temp_dir("surrogate_onnx3");
  const std::string path = (dir / "m.onnx").string();
  write_onnx(m, path);
  // Every input and output with its shape, the batch axis symbolic: [name, dim_param or dim_value, ...].
  const std::string shapes =
      "print(m.opset_import[0].version, [[v.name] + [d.dim_param or d.dim_value for d in "
      "v.type.tensor_type.shape.dim] for v in list(m.graph.input) + list(m.graph.output)])";
  const auto r = pt::run("/usr/bin/python3 -c \"import onnx; m = onnx.load('" + path +
                         "'); onnx.checker.check_model(m, full_check=True); " + shapes + "\"");
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("13 [['scalars', 'batch', 2], ['image', 'batch', 1, 32, 32], ['params', 'batch', 8]]"),
            std::string::npos)
      << r.output;
  // An ensemble with ln-learned outputs: both outputs, every member's nodes.
  Model e = random_model(paper_architecture(32, 32), 4);
  e.add_member().initialize(9, 0.3);
  e.normalization().log_output[5] = true;
  write_onnx(e, path);
  const auto r2 = pt::run("/usr/bin/python3 -c \"import onnx; m = onnx.load('" + path +
                          "'); onnx.checker.check_model(m, full_check=True); " + shapes + "\"");
  EXPECT_EQ(r2.status, 0) << r2.output;
  EXPECT_NE(r2.output.find("['params', 'batch', 8], ['params_std', 'batch', 8]]"), std::string::npos) << r2.output;
}

TEST(Onnx, UnwritablePathIsAClearError) {
  const Model m = random_model(paper_architecture(16, 16), 4);
  EXPECT_THROW(write_onnx(m, "/nonexistent-dir/m.onnx"), photoinj::InputError);
}
