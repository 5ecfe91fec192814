// SPDX-License-Identifier: GPL-3.0-or-later
// Virtual-cathode images: file formats, detector effects, measured-like input images made here with OpenCV, and
// the single-source property (the particles are drawn from the density that is rendered).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "photoinj/common/error.hpp"
#include "photoinj/physics/laser.hpp"
#include "photoinj/scans/render.hpp"
#include "photoinj/scans/scan.hpp"
#include "test_support.hpp"

using namespace photoinj::scans;
namespace fs = std::filesystem;

namespace {
std::vector<float> ramp(int n) {
  std::vector<float> v(static_cast<std::size_t>(n) * n);
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = static_cast<float>(i) / static_cast<float>(v.size() - 1);
  return v;
}
}  // namespace

TEST(RenderFiles, PngAndTiffAtEachDepthReadBack) {
  const auto dir = photoinj::testing::temp_dir("render_files");
  const auto img = ramp(8);
  struct Case {
    std::string name;
    int bits, cv_depth;
    double full;
  };
  for (const Case& c : {Case{"a.png", 8, CV_8U, 255.0}, Case{"b.png", 16, CV_16U, 65535.0},
                        Case{"c.tif", 16, CV_16U, 65535.0}, Case{"d.tiff", 32, CV_32F, 1.0}}) {
    const std::string path = (dir / c.name).string();
    write_image(path, img, 8, 8, c.bits);
    const cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(m.empty()) << path;
    EXPECT_EQ(m.depth(), c.cv_depth) << path;
    ASSERT_EQ(m.rows, 8);
    ASSERT_EQ(m.cols, 8);
    cv::Mat f;
    m.convertTo(f, CV_64F, 1.0 / c.full);
    // Quantization error is at most half a level.
    for (int i = 0; i < 64; ++i)
      EXPECT_NEAR(f.at<double>(i / 8, i % 8), img[static_cast<std::size_t>(i)], 0.5 / c.full + 1e-7) << path;
  }
  EXPECT_THROW(write_image((dir / "x.jpg").string(), img, 8, 8, 8), photoinj::InputError);
  EXPECT_THROW(write_image((dir / "x.png").string(), img, 8, 8, 32), photoinj::InputError);
  try {
    write_image("/tmp/photoinj_no_such_dir/x.png", img, 8, 8, 8);
    FAIL();
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/tmp/photoinj_no_such_dir/x.png"), std::string::npos);
  }
  fs::remove_all(dir);
}

TEST(DetectorEffects, OffByDefaultSeededNoiseAndFluxConservingBlur) {
  const int n = 32;
  std::vector<float> spot(n * n, 0.0f);
  for (int i = 12; i < 20; ++i)
    for (int j = 12; j < 20; ++j) spot[static_cast<std::size_t>(i * n + j)] = 1.0f;
  auto clean = spot;
  apply_detector_effects(clean, n, 4e-3, DetectorEffects{});
  EXPECT_EQ(clean, spot);
  // Blur: a Gaussian PSF of 2 px rms spreads the spot but conserves its integral (the spot is 6 rms from every
  // edge, so the zero border loses less than 1e-6 of it; float sums are good to ~1e-6 relative).
  auto blurred = spot;
  DetectorEffects fx;
  fx.blur_m = 2 * 4e-3 / n;
  apply_detector_effects(blurred, n, 4e-3, fx);
  double s0 = 0, s1 = 0;
  for (int i = 0; i < n * n; ++i) {
    s0 += spot[static_cast<std::size_t>(i)];
    s1 += blurred[static_cast<std::size_t>(i)];
  }
  EXPECT_NEAR(s1, s0, 1e-4 * s0);
  EXPECT_LT(blurred[static_cast<std::size_t>(12 * n + 12)], 0.6f);  // a corner of the spot loses flux
  EXPECT_GT(blurred[static_cast<std::size_t>(10 * n + 10)], 0.0f);  // and its surroundings gain it
  // Noise is seeded: the same seed the same image, another seed another.
  fx = DetectorEffects{};
  fx.noise = 0.05;
  auto a = spot, b = spot, c = spot;
  apply_detector_effects(a, n, 4e-3, fx);
  apply_detector_effects(b, n, 4e-3, fx);
  fx.seed = 2;
  apply_detector_effects(c, n, 4e-3, fx);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  for (float v : a) {
    EXPECT_GE(v, 0.0f);
    EXPECT_LE(v, 1.0f);
  }
}

// A measured-like virtual-cathode image, made here: 16 bit, non-square (120 x 80 px), a camera background of
// 1000 counts with +-300 counts of pixel noise everywhere, and a bright 30 x 20 px spot of 40000 counts whose
// centre is 20 px right of and 10 px above the image centre. background=1000 removes the offset, threshold=0.05
// (2000 counts above background) removes the residual noise, leaving exactly the spot.
TEST(MeasuredImages, BackgroundThresholdNonSquareAndBothBitDepths) {
  const auto dir = photoinj::testing::temp_dir("measured");
  cv::Mat img(80, 120, CV_16U);
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> noise(-300, 300);
  for (int r = 0; r < 80; ++r)
    for (int c = 0; c < 120; ++c) img.at<std::uint16_t>(r, c) = static_cast<std::uint16_t>(1000 + noise(rng));
  // Spot columns 65..94 (centre 80 = 60 + 20), rows 20..39 (centre 30 = 40 - 10: above the centre, +y).
  img(cv::Rect(65, 20, 30, 20)).setTo(40000);
  const std::string p16 = (dir / "vc16.png").string();
  ASSERT_TRUE(cv::imwrite(p16, img));
  cv::Mat img8;
  img.convertTo(img8, CV_8U, 255.0 / 65535.0);
  const std::string p8 = (dir / "vc8.tif").string();
  ASSERT_TRUE(cv::imwrite(p8, img8));

  const double pixel = 20e-6;  // 120 px = 2.4 mm wide, 80 px = 1.6 mm high
  // Render at the image's own pixel size and extent: a 120 px wide, 2.4 mm field.
  for (const std::string& spec : {"image:" + p16 + ",pixel=20um,background=1000,threshold=0.05",
                                  "image:" + p8 + ",pixel=20um,background=4,threshold=0.05"}) {
    const auto r = render_laser(spec, 120, 120 * pixel);
    // The rendered square covers rows -20..99 of the source (20 rows of margin above and below).
    double inside = 0, outside = 0;
    int inside_n = 0;
    for (int row = 0; row < 120; ++row)
      for (int col = 0; col < 120; ++col) {
        const float v = r[static_cast<std::size_t>(row * 120 + col)];
        const int src_row = row - 20;
        const bool in_spot = col >= 65 && col < 95 && src_row >= 20 && src_row < 40;
        if (in_spot) {
          inside += v;
          ++inside_n;
        } else {
          outside += v;
        }
      }
    EXPECT_NEAR(inside / inside_n, 1.0, 1e-3) << spec;  // uniform spot, normalized to max 1
    EXPECT_EQ(outside, 0.0) << spec;                    // background and noise removed
    // The particles come from the same density: their mean is the spot centre, (+0.4 mm, +0.2 mm).
    const auto density = photoinj::physics::LaserDensity::from_spec(photoinj::physics::LaserSpec::parse(spec));
    std::mt19937_64 g(3);
    std::vector<double> xy;
    density.sample(g, 20000, xy);
    double mx = 0, my = 0;
    for (std::size_t i = 0; i < 20000; ++i) {
      mx += xy[2 * i] / 20000;
      my += xy[2 * i + 1] / 20000;
    }
    // Uniform over 0.6 x 0.4 mm: rms 0.17 / 0.12 mm, so the mean of 20000 is good to ~1.2 um (1 sigma); 6 um = 5 sigma.
    EXPECT_NEAR(mx, 0.4e-3, 6e-6) << spec;
    EXPECT_NEAR(my, 0.2e-3, 6e-6) << spec;
  }
  // A missing image file is an error naming it.
  try {
    render_laser("image:" + (dir / "missing.png").string(), 16, 1e-3);
    FAIL();
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("missing.png"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

// One density for particles and image: the histogram of particles drawn by LaserDensity::sample on the image grid
// matches LaserDensity::render, pixel by pixel, within counting statistics. Each pixel's count is binomial; the
// comparison uses 5 sigma per pixel (with 4096 pixels a false alarm has probability ~2e-3) plus a chi-square per
// degree of freedom near 1 (within 0.15: the chi-square of ~1000 occupied pixels has a relative rms of 4.5%).
TEST(SingleSource, SampledParticlesFollowTheRenderedImage) {
  for (const std::string spec : {"gaussian:sx=0.6mm,sy=1.2mm", "tophat:r=1.2mm"}) {
    const auto density = photoinj::physics::LaserDensity::from_spec(photoinj::physics::LaserSpec::parse(spec));
    const int n = 64;
    const double fov = 8e-3;
    const auto img = density.render(n, fov);
    double img_sum = 0;
    for (float v : img) img_sum += v;
    const std::size_t N = 400000;
    std::mt19937_64 g(11);
    std::vector<double> xy;
    density.sample(g, N, xy);
    std::vector<double> hist(static_cast<std::size_t>(n * n), 0.0);
    for (std::size_t i = 0; i < N; ++i) {
      const int col = static_cast<int>(std::floor((xy[2 * i] + fov / 2) / fov * n));
      const int row = static_cast<int>(std::floor((fov / 2 - xy[2 * i + 1]) / fov * n));  // row 0 at +y
      if (col >= 0 && col < n && row >= 0 && row < n) hist[static_cast<std::size_t>(row * n + col)] += 1;
    }
    double chi2 = 0;
    int dof = 0, outliers = 0;
    for (int k = 0; k < n * n; ++k) {
      const double p = img[static_cast<std::size_t>(k)] / img_sum;
      const double expected = p * static_cast<double>(N);
      const double sigma = std::sqrt(std::max(expected * (1 - p), 1.0));
      if (std::abs(hist[static_cast<std::size_t>(k)] - expected) > 5 * sigma) ++outliers;
      if (expected > 20) {
        chi2 += std::pow(hist[static_cast<std::size_t>(k)] - expected, 2) / (expected * (1 - p));
        ++dof;
      }
    }
    EXPECT_EQ(outliers, 0) << spec;
    ASSERT_GT(dof, 100) << spec;
    EXPECT_NEAR(chi2 / dof, 1.0, 0.15) << spec;
  }
}
