// SPDX-License-Identifier: GPL-3.0-or-later
// The models kept in models/ are what models/README.md says they are: the files whose checksums it records,
// trained on the dataset whose checksum data/SHA256SUMS records, as accurate on their own validation points as
// the docs report, and their ONNX files compute what the HDF5 models compute.
#include <gtest/gtest.h>

#include <opencv2/dnn.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "photoinj/surrogate/evaluate.hpp"
#include "photoinj/surrogate/model.hpp"
#include "test_support.hpp"

namespace {

using namespace photoinj::surrogate;
namespace fs = std::filesystem;

/// NAME -> SHA-256 of a `sha256sum` listing.
std::map<std::string, std::string> checksums(const fs::path& listing) {
  std::map<std::string, std::string> m;
  std::ifstream in(listing);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string sum, name;
    if (ls >> sum >> name) m[name] = sum;
  }
  return m;
}

const fs::path kModels = photoinj::testing::source_dir() / "models";
const fs::path kData = photoinj::testing::source_dir() / "data";

TEST(ShippedModels, FilesAreTheRecordedOnesAndTheModelNamesItsDataset) {
  const auto sums = checksums(kModels / "SHA256SUMS");
  for (const char* f :
       {"gun_exit.h5", "gun_exit.onnx", "gun_exit_controller.h5", "gun_exit_controller.onnx", "gun_exit_centroid.h5",
        "gun_exit_centroid.onnx", "cc2_exit.h5", "cc2_exit.onnx", "gun_exit_wide.h5", "gun_exit_wide.onnx"}) {
    ASSERT_TRUE(fs::exists(kModels / f)) << f;
    ASSERT_TRUE(sums.count(f)) << f << " is not in models/SHA256SUMS";
    EXPECT_EQ(sha256_file((kModels / f).string()), sums.at(f)) << f;
  }
  // A five-member calibrated ensemble of its screen, recording the data file it was trained on and that file's
  // checksum in data/SHA256SUMS.
  const auto data_sums = checksums(kData / "SHA256SUMS");
  for (const auto& [file, screen, data] : {std::tuple{"gun_exit.h5", "gun_exit", "gun_sampled.h5"},
                                           std::tuple{"cc2_exit.h5", "cc2_exit", "cc2_sampled.h5"},
                                           std::tuple{"gun_exit_wide.h5", "gun_exit", "gun_wide.h5"}}) {
    SCOPED_TRACE(file);
    const Model m = Model::load((kModels / file).string());
    EXPECT_EQ(m.record.screen, screen);
    EXPECT_EQ(m.n_members(), 5u);
    EXPECT_TRUE(m.calibrated());
    EXPECT_EQ(m.record.data_file, std::string("data/") + data);
    EXPECT_EQ(m.record.data_sha256, data_sums.at(data));
  }
}

/// The validation split of a shipped model of the eight default outputs, evaluated from its data file and weights:
/// `points` points, each parameter's MAE (% of range) at most 1.25 x `reference`, and 90-98% of the errors within 2u.
void expect_validation_figures(const char* model_file, const char* data_file, const char* screen, std::size_t points,
                               const double (&reference)[kDefaultOutputs]) {
  const Model m = Model::load((kModels / model_file).string());
  const std::string data_path = (kData / data_file).string();
  const Dataset data = Dataset::read(data_path, screen);
  const Evaluation e = evaluate(m, data, sha256_file(data_path));
  const SplitStats* val = nullptr;
  for (const SplitStats& s : e.splits)
    if (s.name == "validation") val = &s;
  ASSERT_NE(val, nullptr);
  ASSERT_EQ(val->points.size(), points);
  for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
    EXPECT_LE(val->params[k].mae_pct_of_range, 1.25 * reference[k]) << default_output_keys()[k];
    EXPECT_GE(val->params[k].within_2_uncertainty, 0.90) << default_output_keys()[k];
    EXPECT_LE(val->params[k].within_2_uncertainty, 0.98) << default_output_keys()[k];
  }
}

// The validation split's MAE as % of the range, recomputed here from the data and the weights, against the paper's
// Table 2 (docs/results.md): the shipped model measured 0.44-0.80% for the eight parameters (7 of 8 below the
// paper; energy 0.44 against 0.39). The bound is the paper's figure x 1.25 for each parameter: it holds the model to
// the paper's accuracy within the 400-point split's sampling spread (~8% of the MAE: the errors' std over the MAE is
// ~1.2, over sqrt(400)) plus a margin, so that a damaged file, a changed inference path or a model trained on other
// data fails. The calibrated uncertainty must cover 90-98% of those errors within 2u (split conformal: 95.45% on the
// points it was fitted on, which these are).
TEST(ShippedModels, GunExitMeetsItsValidationFigures) {
  const double paper[kDefaultOutputs] = {1.77, 0.97, 1.01, 1.38, 1.33, 1.56, 1.59, 0.39};
  expect_validation_figures("gun_exit.h5", "gun_sampled.h5", "gun_exit", 400, paper);
}

/// The ONNX file of a shipped model read by OpenCV's dnn gives predict's mean for the first validation points to
/// float precision: 1e-5 of the value (or of the output's training std where the value is near zero), the float
/// network's rounding.
void expect_onnx_computes_the_model(const std::string& model_file, const std::string& onnx_file) {
  const Model m = Model::load((kModels / model_file).string());
  const Dataset data =
      Dataset::read((photoinj::testing::source_dir() / m.record.data_file).string(), m.record.screen, m.output_keys());
  cv::dnn::Net net = cv::dnn::readNetFromONNX((kModels / onnx_file).string());
  ASSERT_FALSE(net.empty());
  const int H = m.image_height(), W = m.image_width();
  for (std::size_t n = 0; n < 8; ++n) {
    const auto i = static_cast<std::size_t>(m.record.validation.at(n));
    std::vector<float> img(data.image(static_cast<std::size_t>(data.laser_index[i])),
                           data.image(static_cast<std::size_t>(data.laser_index[i])) + data.image_size());
    const auto want = m.predict(img.data(), data.phase_deg[i], data.solenoid[i]);
    const int dims[4] = {1, 1, H, W};
    cv::Mat image(4, dims, CV_32F, img.data());
    float s[2] = {static_cast<float>(data.phase_deg[i]), static_cast<float>(data.solenoid[i])};
    cv::Mat scalars(1, 2, CV_32F, s);
    net.setInput(image, "image");
    net.setInput(scalars, "scalars");
    const cv::Mat out = net.forward("params").clone();
    ASSERT_EQ(out.total(), m.n_outputs());
    for (std::size_t k = 0; k < m.n_outputs(); ++k) {
      const double scale = std::max(std::abs(want[k]), m.normalization().output_std[k]);
      EXPECT_LE(std::abs(double(out.ptr<float>()[k]) - want[k]) / scale, 1e-5)
          << model_file << " " << m.output_keys()[k] << " point " << i;
    }
  }
}

// The ONNX graphs (normalization, the members, their mean) compute what the models compute.
TEST(ShippedModels, OnnxFilesComputeWhatTheModelsCompute) {
  expect_onnx_computes_the_model("gun_exit.h5", "gun_exit.onnx");
  expect_onnx_computes_the_model("gun_exit_centroid.h5", "gun_exit_centroid.onnx");
  expect_onnx_computes_the_model("cc2_exit.h5", "cc2_exit.onnx");
  expect_onnx_computes_the_model("gun_exit_wide.h5", "gun_exit_wide.onnx");
}

// The CC2 model's validation split: MAE as % of the range measured 1.38, 1.95, 2.09, 1.63, 1.40, 1.53, 1.39, 1.18
// (docs/results.md; 7 of 8 at or below the paper's Table 3, energy 1.18 against 1.05). The bound is each figure x
// 1.25: the 300-point split's sampling spread (~9% of the MAE: the errors' std over the MAE is ~1.5, over
// sqrt(300)) plus a margin, so that a damaged file, a changed inference path or a model trained on other data
// fails. Coverage within 2u in [0.90, 0.98] (split conformal: 95.45% on the points it was fitted on).
TEST(ShippedModels, Cc2ExitMeetsItsValidationFigures) {
  const double measured[kDefaultOutputs] = {1.38, 1.95, 2.09, 1.63, 1.40, 1.53, 1.39, 1.18};
  expect_validation_figures("cc2_exit.h5", "cc2_sampled.h5", "cc2_exit", 300, measured);
}

// The wide-family gun model's validation split: MAE as % of the range measured 0.76, 0.67, 0.70, 0.59, 0.55, 0.53,
// 0.46, 0.44 (docs/results.md; 7 of 8 below the paper's Table 2, energy 0.44 against 0.39). The bound is each figure
// x 1.25, the 400-point split's sampling spread (~8% of the MAE) plus a margin, as for the CC2 model; coverage
// within 2u in [0.90, 0.98].
TEST(ShippedModels, GunExitWideMeetsItsValidationFigures) {
  const double measured[kDefaultOutputs] = {0.76, 0.67, 0.70, 0.59, 0.55, 0.53, 0.46, 0.44};
  expect_validation_figures("gun_exit_wide.h5", "gun_wide.h5", "gun_exit", 400, measured);
}

// The centroid model (beam alignment): its validation MAE measured 0.40-0.46% of each centroid key's range (2.4-2.5
// um, 11-13 urad; docs/results.md), 5-6% of a position-blind predictor's. The bound, 0.55%, is that plus the
// 400-point split's sampling spread (~8% of the MAE) and a margin; coverage within 2u in [0.90, 0.98].
TEST(ShippedModels, GunExitCentroidMeetsItsValidationFigures) {
  const Model m = Model::load((kModels / "gun_exit_centroid.h5").string());
  const std::vector<std::string> keys{"mean_x_m", "mean_y_m", "mean_xp_rad", "mean_yp_rad"};
  ASSERT_EQ(m.output_keys(), keys);
  EXPECT_EQ(m.n_members(), 3u);
  EXPECT_TRUE(m.calibrated());
  const std::string data_path = (kData / "gun_sampled.h5").string();
  EXPECT_EQ(m.record.data_sha256, checksums(kData / "SHA256SUMS").at("gun_sampled.h5"));
  const Dataset data = Dataset::read(data_path, "gun_exit", keys);
  const Evaluation e = evaluate(m, data, sha256_file(data_path));
  const SplitStats& val = e.splits.at(1);
  ASSERT_EQ(val.name, "validation");
  ASSERT_EQ(val.points.size(), 400u);
  for (std::size_t k = 0; k < keys.size(); ++k) {
    EXPECT_LE(val.params[k].mae_pct_of_range, 0.55) << keys[k];
    EXPECT_GE(val.params[k].within_2_uncertainty, 0.90) << keys[k];
    EXPECT_LE(val.params[k].within_2_uncertainty, 0.98) << keys[k];
  }
}

}  // namespace
