// SPDX-License-Identifier: GPL-3.0-or-later
// Laser specs and the cathode density: parsing, normalization, sampling from exactly the rendered density, images
// (8/16-bit, non-square, background, threshold, HDF5), and the errors for bad specs and images without signal.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <random>
#include <set>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"
#include "photoinj/common/units.hpp"
#include "photoinj/physics/laser.hpp"
#include "test_support.hpp"

using namespace photoinj;
using namespace photoinj::physics;

namespace {

/// Weighted moments of samples.
struct Moments {
  double mx = 0, my = 0, sx = 0, sy = 0;
};
Moments moments(const std::vector<double>& xy) {
  Moments m;
  const std::size_t n = xy.size() / 2;
  for (std::size_t i = 0; i < n; ++i) {
    m.mx += xy[2 * i];
    m.my += xy[2 * i + 1];
  }
  m.mx /= n;
  m.my /= n;
  for (std::size_t i = 0; i < n; ++i) {
    m.sx += (xy[2 * i] - m.mx) * (xy[2 * i] - m.mx);
    m.sy += (xy[2 * i + 1] - m.my) * (xy[2 * i + 1] - m.my);
  }
  m.sx = std::sqrt(m.sx / n);
  m.sy = std::sqrt(m.sy / n);
  return m;
}

/// Integral of the density by the midpoint rule on a fine grid over [-L, L]^2.
double integral(const LaserDensity& d, double L, int n) {
  const double h = 2 * L / n;
  double s = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) s += d.density(-L + (i + 0.5) * h, -L + (j + 0.5) * h);
  return s * h * h;
}

}  // namespace

TEST(LaserSpec, ParsesTheInterfaceForms) {
  auto t = LaserSpec::parse("tophat:r=0.6mm");
  EXPECT_EQ(t.kind, LaserSpec::Kind::TopHat);
  EXPECT_DOUBLE_EQ(t.radius_m, 0.6e-3);
  auto g = LaserSpec::parse("gaussian:sx=0.6mm,sy=1.2mm");
  EXPECT_EQ(g.kind, LaserSpec::Kind::Gaussian);
  EXPECT_DOUBLE_EQ(g.sigma_x_m, 0.6e-3);
  EXPECT_DOUBLE_EQ(g.sigma_y_m, 1.2e-3);
  EXPECT_DOUBLE_EQ(g.cut_sigmas, 3.0);
  EXPECT_DOUBLE_EQ(LaserSpec::parse("gaussian:sx=600um,sy=1e-3m,cut=2").cut_sigmas, 2.0);
  auto im = LaserSpec::parse("image:/tmp/spot.png,pixel=15um,background=3,threshold=0.05");
  EXPECT_EQ(im.kind, LaserSpec::Kind::Image);
  EXPECT_EQ(im.image_path, "/tmp/spot.png");
  EXPECT_TRUE(im.image_h5_path.empty());
  EXPECT_DOUBLE_EQ(im.pixel_m, 15e-6);
  EXPECT_DOUBLE_EQ(im.background, 3.0);
  EXPECT_DOUBLE_EQ(im.threshold, 0.05);
  auto h5 = LaserSpec::parse("image:/tmp/x.h5:/images/0,pixel=10um");
  EXPECT_EQ(h5.image_path, "/tmp/x.h5");
  EXPECT_EQ(h5.image_h5_path, "/images/0");
  EXPECT_DOUBLE_EQ(h5.pixel_m, 10e-6);
}

TEST(LaserSpec, MalformedSpecsNameTheOffendingPart) {
  auto message = [](const std::string& spec) {
    try {
      LaserSpec::parse(spec);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("donut:r=1mm").find("unknown kind 'donut'"), std::string::npos);
  EXPECT_NE(message("tophat:r=-1mm").find("r must be positive"), std::string::npos);
  EXPECT_NE(message("tophat:radius=1mm").find("unknown option 'radius'"), std::string::npos);
  EXPECT_NE(message("tophat:r=1xx").find("r"), std::string::npos);
  EXPECT_NE(message("gaussian:sx=1mm").find("sy"), std::string::npos);
  EXPECT_NE(message("gaussian:sx=1mm,sy=1mm,sx=2mm").find("twice"), std::string::npos);
  EXPECT_NE(message("gaussian:sx=1mm,sy=1mm,cut=0").find("cut"), std::string::npos);
  EXPECT_NE(message("gaussian:sx=nan,sy=1mm").find("sx"), std::string::npos);
  EXPECT_NE(message("tophat").find("expected"), std::string::npos);
  EXPECT_NE(message("image:/a.png,threshold=1.5").find("threshold"), std::string::npos);
  EXPECT_NE(message("image:/a.h5").find("dataset"), std::string::npos);
}

// Physics: the density is a probability density on the cathode: integral 1. Reference: the analytic normalizations
// (tophat 1/(pi r^2); truncated Gaussian 1/(2 pi sx sy (1 - e^{-c^2/2}))). Tolerance: midpoint rule on a 1000^2 grid
// with a hard edge, error ~ perimeter * h / area ~ 1e-3.
TEST(LaserDensity, IsNormalized) {
  for (const char* spec : {"tophat:r=0.6mm", "gaussian:sx=0.6mm,sy=1.2mm", "gaussian:sx=0.3mm,sy=0.3mm,cut=1.5"}) {
    auto d = LaserDensity::from_spec(LaserSpec::parse(spec));
    EXPECT_NEAR(integral(d, 1.05 * d.extent_m(), 1000), 1.0, 3e-3) << spec;
  }
}

// Physics: samples are drawn from exactly this density. Reference: analytic moments: a uniform disc of radius R has
// rms R/2 per axis; a Gaussian truncated at normalized radius c has per-axis variance
// s^2 (1 - (c^2/2) e^{-c^2/2} / (1 - e^{-c^2/2})). Tolerance: 200000 samples, statistical error of an rms
// ~ 1/sqrt(2N) = 0.16%; 1% is 6 sigma.
TEST(LaserDensity, SamplesHaveTheAnalyticMoments) {
  std::mt19937_64 rng(7);
  std::vector<double> xy;
  auto top = LaserDensity::from_spec(LaserSpec::parse("tophat:r=0.6mm"));
  top.sample(rng, 200000, xy);
  auto m = moments(xy);
  EXPECT_NEAR(m.sx, 0.3e-3, 0.01 * 0.3e-3);
  EXPECT_NEAR(m.sy, 0.3e-3, 0.01 * 0.3e-3);
  for (std::size_t i = 0; i < xy.size() / 2; ++i) ASSERT_LE(std::hypot(xy[2 * i], xy[2 * i + 1]), 0.6e-3);
  const double c = 2.0;
  auto g = LaserDensity::from_spec(LaserSpec::parse("gaussian:sx=0.5mm,sy=1mm,cut=2"));
  g.sample(rng, 200000, xy);
  m = moments(xy);
  const double f = 1.0 - (0.5 * c * c) * std::exp(-0.5 * c * c) / (1.0 - std::exp(-0.5 * c * c));
  EXPECT_NEAR(m.sx, 0.5e-3 * std::sqrt(f), 0.01 * 0.5e-3);
  EXPECT_NEAR(m.sy, 1.0e-3 * std::sqrt(f), 0.01 * 1.0e-3);
  for (std::size_t i = 0; i < xy.size() / 2; ++i) {
    const double a = xy[2 * i] / 0.5e-3, b = xy[2 * i + 1] / 1e-3;
    ASSERT_LE(a * a + b * b, c * c * (1 + 1e-12));
  }
}

// An image: an asymmetric 16-bit, non-square picture with a background and a weak noise floor. Physics: the density
// is the background-subtracted, thresholded picture, the image centre on the axis, row 0 at +y. Reference: the
// picture itself. Tolerance: exact up to rounding (the density is piecewise constant per pixel).
TEST(LaserDensity, ImagesWithBackgroundAndThresholdOrientedAsDisplayed) {
  auto dir = photoinj::testing::temp_dir("laser_image");
  const int W = 40, H = 30;
  cv::Mat img(H, W, CV_16UC1, cv::Scalar(100));  // background level 100
  img.at<std::uint16_t>(5, 30) = 100 + 1000;     // bright pixel: upper right (row 5 of 30 -> y > 0, col 30 -> x > 0)
  img.at<std::uint16_t>(20, 10) = 100 + 500;     // dimmer pixel: lower left
  img.at<std::uint16_t>(15, 15) = 100 + 20;      // noise: 2% of max, removed by threshold=0.05
  const std::string path = (dir / "spot16.tif").string();
  ASSERT_TRUE(cv::imwrite(path, img));
  auto d = LaserDensity::from_spec(LaserSpec::parse("image:" + path + ",pixel=10um,background=100,threshold=0.05"));
  const double p = 10e-6;
  auto centre = [&](int r, int c) {
    return std::pair<double, double>{(c + 0.5 - W / 2.0) * p, (H / 2.0 - r - 0.5) * p};
  };
  auto [x1, y1] = centre(5, 30);
  auto [x2, y2] = centre(20, 10);
  auto [x3, y3] = centre(15, 15);
  EXPECT_GT(x1, 0);
  EXPECT_GT(y1, 0);
  const double total = 1500.0 * p * p;  // integral of the cleaned picture in (counts) m^2
  EXPECT_NEAR(d.density(x1, y1), 1000.0 / total, 1e-9 / total);
  EXPECT_NEAR(d.density(x2, y2), 500.0 / total, 1e-9 / total);
  EXPECT_EQ(d.density(x3, y3), 0.0);
  EXPECT_EQ(d.density(0.0, 0.0), 0.0);
  // Samples land in the two pixels in the ratio 2:1.
  std::mt19937_64 rng(3);
  std::vector<double> xy;
  d.sample(rng, 30000, xy);
  int n1 = 0, n2 = 0;
  for (std::size_t i = 0; i < xy.size() / 2; ++i) {
    if (std::abs(xy[2 * i] - x1) <= p / 2 && std::abs(xy[2 * i + 1] - y1) <= p / 2) ++n1;
    if (std::abs(xy[2 * i] - x2) <= p / 2 && std::abs(xy[2 * i + 1] - y2) <= p / 2) ++n2;
  }
  EXPECT_EQ(n1 + n2, 30000);
  EXPECT_NEAR(static_cast<double>(n1) / n2, 2.0, 0.1);  // binomial: sd of the ratio ~ 0.03
  // The rendered image shows the bright pixel in its upper right quadrant, normalized to max 1.
  auto r = d.render(40, 40 * p);
  int best = static_cast<int>(std::max_element(r.begin(), r.end()) - r.begin());
  EXPECT_FLOAT_EQ(r[best], 1.0f);
  EXPECT_LT(best / 40, 20);  // upper half (row 0 = +y)
  EXPECT_GE(best % 40, 20);  // right half (+x)
  // An 8-bit PNG of the same picture (scaled) gives the same density shape.
  cv::Mat img8(H, W, CV_8UC1, cv::Scalar(0));
  img8.at<std::uint8_t>(5, 30) = 200;
  img8.at<std::uint8_t>(20, 10) = 100;
  const std::string png = (dir / "spot8.png").string();
  ASSERT_TRUE(cv::imwrite(png, img8));
  auto d8 = LaserDensity::from_spec(LaserSpec::parse("image:" + png + ",pixel=10um"));
  EXPECT_NEAR(d8.density(x1, y1), d.density(x1, y1), 1e-6 * d.density(x1, y1));
  std::filesystem::remove_all(dir);
}

TEST(LaserDensity, HdfImagesAndImagesWithoutSignal) {
  auto dir = photoinj::testing::temp_dir("laser_h5");
  const std::string file = (dir / "img.h5").string();
  {
    auto f = h5::create_file(file);
    std::vector<float> px(6 * 4, 0.0f);
    px[1 * 4 + 2] = 3.0f;
    h5::write(f, "/images/spot", px.data(), {6, 4});
    std::vector<float> zero(6 * 4, 0.0f);
    h5::write(f, "/images/dark", zero.data(), {6, 4});
  }
  auto d = LaserDensity::from_spec(LaserSpec::parse("image:" + file + ":/images/spot,pixel=1mm"));
  // Row 1, column 2 of a 6 x 4 (H x W) image: x in [0, 1] mm, y in [1, 2] mm.
  EXPECT_NEAR(d.density(0.5e-3, 1.5e-3), 1.0 / 1e-6, 1e-3);
  EXPECT_THROW(LaserDensity::from_spec(LaserSpec::parse("image:" + file + ":/images/dark,pixel=1mm")), InputError);
  EXPECT_THROW(LaserDensity::from_spec(LaserSpec::parse("image:" + file + ":/images/missing")), InputError);
  EXPECT_THROW(LaserDensity::from_spec(LaserSpec::parse("image:" + (dir / "none.png").string())), InputError);
  // A picture that is all background: no signal.
  cv::Mat flat(8, 8, CV_8UC1, cv::Scalar(50));
  const std::string png = (dir / "flat.png").string();
  ASSERT_TRUE(cv::imwrite(png, flat));
  try {
    LaserDensity::from_spec(LaserSpec::parse("image:" + png + ",background=50"));
    FAIL() << "expected an error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no signal"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(png), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

// The rendered image is the pixel average of the same density: a tophat rendered with a field of view of exactly its
// diameter covers pi/4 of the square. Reference: the disc's area. Tolerance: the 16x16 sub-sampling of edge pixels
// on a 64-pixel grid, ~1e-3.
TEST(LaserDensity, RenderIsThePixelAverageOfTheDensity) {
  auto d = LaserDensity::from_spec(LaserSpec::parse("tophat:r=1mm"));
  auto img = d.render(64, 2e-3);
  double s = 0;
  for (float v : img) s += v;
  EXPECT_NEAR(s / (64.0 * 64.0), constants::pi / 4, 2e-3);
  EXPECT_FLOAT_EQ(img[32 * 64 + 32], 1.0f);
  EXPECT_FLOAT_EQ(img[0], 0.0f);
}

// The measured-like spot (`shaped:`, laser_shapes.hpp), each term against what it must do:
// - a high-order round flat top is a top-hat: the sample's rms width r/2 of a uniform disc of radius r (order 50:
//   the edge is 1.4% of r wide; 0.5% tolerance, the quiet sample's own accuracy being 0.2% at N = 20000);
// - dx, dy move the centroid exactly (to the raster's half-pixel, 5 um);
// - ellipticity e stretches x by sqrt(e) and squeezes y by it (the rms ratio is e, 1%); angle 90 deg swaps them;
// - speckle = C makes the multiplicative field's contrast C inside the flat top (the field is unit-rms over the
//   raster: 15%);
// - the clip leaves nothing outside its radius; the same seed gives the same raster, another seed another.
TEST(ShapedLaser, EachTermDoesWhatItSays) {
  auto quiet = [](const LaserDensity& d, std::size_t n) {
    std::vector<double> xy(2 * n);
    for (std::size_t i = 0; i < n; ++i) {  // a rank-1 lattice: an even set of quantiles
      const double u1 = (i + 0.5) / n, u2 = std::fmod((i + 0.5) * 0.6180339887498949, 1.0);
      const auto p = d.position(u1, u2);
      xy[2 * i] = p[0];
      xy[2 * i + 1] = p[1];
    }
    return moments(xy);
  };
  const auto flat = LaserDensity::from_spec(LaserSpec::parse("shaped:r=1mm,order=50,pixel=5um"));
  const Moments m0 = quiet(flat, 20000);
  EXPECT_NEAR(m0.sx, 0.5e-3, 0.005 * 0.5e-3);
  EXPECT_NEAR(m0.sy, 0.5e-3, 0.005 * 0.5e-3);
  EXPECT_NEAR(m0.mx, 0.0, 5e-6);
  const auto moved = LaserDensity::from_spec(LaserSpec::parse("shaped:r=1mm,order=50,dx=200um,dy=-100um,pixel=5um"));
  const Moments m1 = quiet(moved, 20000);
  EXPECT_NEAR(m1.mx, 200e-6, 5e-6);
  EXPECT_NEAR(m1.my, -100e-6, 5e-6);
  const auto ell = LaserDensity::from_spec(LaserSpec::parse("shaped:r=1mm,order=50,ellipticity=1.44,pixel=5um"));
  const Moments m2 = quiet(ell, 20000);
  EXPECT_NEAR(m2.sx / m2.sy, 1.44, 0.01 * 1.44);
  EXPECT_NEAR(m2.sx * m2.sy, 0.25e-6, 0.01 * 0.25e-6);  // the area is kept
  const auto turned =
      LaserDensity::from_spec(LaserSpec::parse("shaped:r=1mm,order=50,ellipticity=1.44,angle=90,pixel=5um"));
  const Moments m3 = quiet(turned, 20000);
  EXPECT_NEAR(m3.sy / m3.sx, 1.44, 0.01 * 1.44);

  ShapedLaser s;
  s.radius_m = 1e-3;
  s.order = 50;
  s.speckle = 0.2;
  s.grain_m = 30e-6;
  s.seed = 5;
  int w = 0, h = 0;
  const auto sp = rasterize(s, w, h);
  double sum = 0, sum2 = 0;
  int n = 0;
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const double x = (c + 0.5 - 0.5 * w) * s.pixel_m, y = (0.5 * h - r - 0.5) * s.pixel_m;
      if (x * x + y * y > 0.8e-3 * 0.8e-3) continue;  // inside the flat top
      const double v = sp[static_cast<std::size_t>(r) * w + c];
      sum += v;
      sum2 += v * v;
      ++n;
    }
  const double mean = sum / n, contrast = std::sqrt(sum2 / n - mean * mean) / mean;
  EXPECT_NEAR(contrast, 0.2, 0.15 * 0.2) << "speckle contrast";
  ShapedLaser other = s;
  other.seed = 6;
  int w2 = 0, h2 = 0;
  EXPECT_EQ(rasterize(s, w2, h2), sp);
  EXPECT_NE(rasterize(other, w2, h2), sp);
  s.clip_m = 0.7e-3;
  const auto clipped = rasterize(s, w, h);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const double x = (c + 0.5 - 0.5 * w) * s.pixel_m, y = (0.5 * h - r - 0.5) * s.pixel_m;
      if (x * x + y * y > 0.7e-3 * 0.7e-3) {
        ASSERT_EQ(clipped[static_cast<std::size_t>(r) * w + c], 0.0);
      }
    }
}

// The spec text is the spot: spec() parses back to the same spec text (9 digits) and the same raster; bad options
// name the spec, the key and the reason.
TEST(ShapedLaser, SpecRoundTripsAndBadOptionsAreClear) {
  ShapedLaser s;
  s.radius_m = 1.23456789e-3;
  s.order = 6.5;
  s.ellipticity = 1.2;
  s.angle_rad = 0.5;
  s.dx_m = -1e-4;
  s.hotspots = 2;
  s.speckle = 0.1;
  s.halo = 0.02;
  s.clip_m = 2e-3;
  s.seed = 123456789012345ull;
  const std::string text = s.spec();
  const LaserSpec p = LaserSpec::parse(text);
  EXPECT_EQ(p.kind, LaserSpec::Kind::Shaped);
  EXPECT_EQ(p.shaped.spec(), text);
  EXPECT_EQ(p.shaped.seed, s.seed);
  EXPECT_EQ(p.shaped.hotspots, 2);
  for (const auto& [spec, part] :
       std::vector<std::pair<std::string, std::string>>{{"shaped:order=4", "needs r="},
                                                        {"shaped:r=1mm,order=0.5", "order = 0.5 is outside [1, 100]"},
                                                        {"shaped:r=1mm,hotspots=1.5", "(an integer)"},
                                                        {"shaped:r=1mm,dx=0.1", "no unit"},
                                                        {"shaped:r=1mm,sparkle=1", "unknown option 'sparkle'"},
                                                        {"shaped:r=1mm,seed=-3", "seed = -3"},
                                                        {"shaped:r=30mm,pixel=1um", "pixels a side"}}) {
    try {
      (void)LaserDensity::from_spec(LaserSpec::parse(spec));
      ADD_FAILURE() << spec;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << spec << ": " << e.what();
    }
  }
}

// The family: member k's parameters lie in the ranges, do not depend on how many members are drawn, and differ
// between members; a fixed value (min = max) is that value; an unknown or inverted range is an error.
TEST(LaserFamily, MembersAreSeededInTheirRanges) {
  LaserFamily f;
  f.count = 12;
  f.seed = 9;
  f.ranges = {{"r_mm", {0.8, 1.5}}, {"order", {4, 4}}, {"hotspots", {0, 3}}, {"offset_mm", {0, 0.2}}};
  const auto a = draw_family(f, "test");
  ASSERT_EQ(a.size(), 12u);
  f.count = 5;
  const auto b = draw_family(f, "test");
  for (std::size_t k = 0; k < 5; ++k) EXPECT_EQ(a[k].spec(), b[k].spec()) << k;
  std::set<std::string> distinct;
  for (const auto& s : a) {
    EXPECT_GE(s.radius_m, 0.8e-3);
    EXPECT_LE(s.radius_m, 1.5e-3);
    EXPECT_EQ(s.order, 4.0);
    EXPECT_GE(s.hotspots, 0);
    EXPECT_LE(s.hotspots, 3);
    EXPECT_LE(std::hypot(s.dx_m, s.dy_m), 0.2e-3 * (1 + 1e-12));
    EXPECT_NO_THROW((void)LaserDensity::from_spec(LaserSpec::parse(s.spec())));
    distinct.insert(s.spec());
  }
  EXPECT_EQ(distinct.size(), 12u);
  f.ranges["sparkle"] = {0, 1};
  EXPECT_THROW((void)draw_family(f, "test"), InputError);
  f.ranges.erase("sparkle");
  f.ranges["rings"] = {0.3, 0.1};
  EXPECT_THROW((void)draw_family(f, "test"), InputError);
}

// log_scale draws a key uniformly in its logarithm: for the coordinate u the order is min (max / min)^u exactly
// (the definition), so on [1, 16] the coordinates 0.25, 0.5, 0.75 give orders 2, 4, 8 where the linear map gives
// 4.75, 8.5, 12.25; the other keys keep the linear map; hotspots, a key without a range or min <= 0 is an error.
TEST(LaserFamily, LogScaleDrawsAKeyUniformlyInItsLogarithm) {
  LaserFamily f;
  f.count = 1;
  f.seed = 3;
  f.ranges = {{"r_mm", {1.0, 2.0}}, {"order", {1.0, 16.0}}};
  f.log_scale = {"order"};
  const auto& keys = family_keys();
  const auto at = [&](const char* key) {
    return static_cast<std::size_t>(std::find(keys.begin(), keys.end(), key) - keys.begin());
  };
  for (const auto& [u, expect] : {std::pair{0.25, 2.0}, std::pair{0.5, 4.0}, std::pair{0.75, 8.0}}) {
    std::array<double, kFamilyDimensions> c{};
    c[at("order")] = u;
    c[at("r_mm")] = u;
    const ShapedLaser s = family_member(f, 0, c);
    EXPECT_NEAR(s.order, expect, 1e-12 * expect) << u;
    EXPECT_NEAR(s.radius_m, (1.0 + u) * 1e-3, 1e-15) << u;  // linear
    LaserFamily lin = f;
    lin.log_scale.clear();
    EXPECT_NEAR(family_member(lin, 0, c).order, 1.0 + 15.0 * u, 1e-12) << u;
  }
  EXPECT_NO_THROW((void)draw_family(f, "test"));
  for (const auto& bad : {std::string("hotspots"), std::string("speckle"), std::string("sparkle")}) {
    LaserFamily g = f;
    g.ranges["hotspots"] = {0, 2};
    g.log_scale = {bad};
    EXPECT_THROW((void)draw_family(g, "test"), InputError) << bad;
  }
  LaserFamily z = f;
  z.ranges["order"] = {0.0, 16.0};
  EXPECT_THROW((void)draw_family(z, "test"), InputError);
}

// A camera frame: the spot on a pedestal with read noise, 16 bit, read without background= (auto, from the frame's
// border). Reference: the same spot without pedestal and noise. The quiet sample's rms sizes agree within 2% (the
// noise floor of 3 rms could cut the faint edge: measured 0.04%), and its centroid within 1% of the size.
// With center=CX/CY the cathode centre is that pixel position: a spot drawn 10 px right of and 6 px above the
// frame's centre is off the axis by (10, 6) px without it and on the axis with center= at the spot.
TEST(LaserDensity, CameraFramesWithPedestalNoiseAndCentre) {
  const auto dir = photoinj::testing::temp_dir("laser_frame");
  const int W = 160, H = 128;
  const double pixel = 25e-6, cx = 0.5 * W + 10, cy = 0.5 * H - 6;  // the spot's centre, px from the top-left
  cv::Mat clean(H, W, CV_16U), noisy(H, W, CV_16U);
  std::mt19937_64 rng(11);
  auto gauss = [&rng] {
    const double u1 = 1.0 - static_cast<double>(rng() >> 11) * 0x1.0p-53,
                 u2 = static_cast<double>(rng() >> 11) * 0x1.0p-53;
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  };
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) {
      const double x = c + 0.5 - cx, y = r + 0.5 - cy;
      const double spot = 40000.0 * std::exp(-std::pow((x * x + y * y) / (30.0 * 30.0), 4.0));  // flat top, 30 px
      clean.at<std::uint16_t>(r, c) = static_cast<std::uint16_t>(std::lround(spot));
      noisy.at<std::uint16_t>(r, c) =
          static_cast<std::uint16_t>(std::clamp(std::lround(2000.0 + spot + 300.0 * gauss()), 0L, 65535L));
    }
  const std::string fc = (dir / "clean.png").string(), fn = (dir / "frame.png").string();
  ASSERT_TRUE(cv::imwrite(fc, clean));
  ASSERT_TRUE(cv::imwrite(fn, noisy));
  auto quiet = [](const LaserDensity& d) {
    const std::size_t n = 20000;
    std::vector<double> xy(2 * n);
    for (std::size_t i = 0; i < n; ++i) {
      const auto p = d.position((i + 0.5) / n, std::fmod((i + 0.5) * 0.6180339887498949, 1.0));
      xy[2 * i] = p[0];
      xy[2 * i + 1] = p[1];
    }
    return moments(xy);
  };
  const std::string px = ",pixel=25um";
  const Moments a = quiet(LaserDensity::from_spec(LaserSpec::parse("image:" + fc + px)));
  const Moments b = quiet(LaserDensity::from_spec(LaserSpec::parse("image:" + fn + px)));
  std::printf("clean: sx %.4g m, frame: sx %.4g m (%.2f%%)\n", a.sx, b.sx, 100 * (b.sx / a.sx - 1));
  EXPECT_NEAR(b.sx, a.sx, 0.02 * a.sx);
  EXPECT_NEAR(b.sy, a.sy, 0.02 * a.sy);
  EXPECT_NEAR(b.mx, a.mx, 0.01 * a.sx);
  EXPECT_NEAR(a.mx, 10 * pixel, 0.01 * a.sx);  // off the axis as the spot is off the frame's centre
  EXPECT_NEAR(a.my, 6 * pixel, 0.01 * a.sx);   // row index down, y up
  // Without the auto background the pedestal is signal: the whole frame is emitted and the size is the frame's.
  const Moments raw = quiet(LaserDensity::from_spec(LaserSpec::parse("image:" + fn + px + ",background=0")));
  EXPECT_GT(raw.sx, 1.5 * a.sx);
  char centre[64];
  std::snprintf(centre, sizeof centre, ",center=%g/%g", cx, cy);
  const Moments c = quiet(LaserDensity::from_spec(LaserSpec::parse("image:" + fn + px + centre)));
  EXPECT_NEAR(c.mx, 0.0, 0.01 * a.sx);
  EXPECT_NEAR(c.my, 0.0, 0.01 * a.sx);
  EXPECT_THROW((void)LaserSpec::parse("image:" + fn + ",center=12"), InputError);
}
