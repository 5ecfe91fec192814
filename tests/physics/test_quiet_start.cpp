// SPDX-License-Identifier: GPL-3.0-or-later
// The quiet start: the scrambled Sobol' points keep the net property of the unscrambled sequence, the inverse
// distributions are exact, and a quiet cathode sample of 5000 particles has the moments of its distribution to a few
// parts in 10^4, where a pseudo-random sample of the same size is off by ~1%.
#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <vector>

#include "photoinj/common/h5.hpp"
#include "photoinj/common/units.hpp"
#include "photoinj/physics/emission.hpp"
#include "photoinj/physics/quasirandom.hpp"
#include "test_support.hpp"

using namespace photoinj;
using namespace photoinj::physics;

namespace {

struct Stats {
  double mean = 0, rms = 0;
};
template <class Get>
Stats stats(const Bunch& b, Get get) {
  Stats s;
  for (const auto& p : b) s.mean += get(p);
  s.mean /= static_cast<double>(b.size());
  for (const auto& p : b) s.rms += (get(p) - s.mean) * (get(p) - s.mean);
  s.rms = std::sqrt(s.rms / static_cast<double>(b.size()));
  return s;
}

EmissionConfig config(Sampling sampling) {
  EmissionConfig c;
  c.sampling = sampling;
  return c;
}

/// rms of the standard normal truncated to [-c, c]: sqrt(1 - 2 c phi(c) / (2 Phi(c) - 1)).
double truncated_normal_rms(double c) {
  const double phi = std::exp(-0.5 * c * c) / std::sqrt(2 * constants::pi);
  const double Phi = 0.5 * std::erfc(-c / std::sqrt(2.0));
  return std::sqrt(1 - 2 * c * phi / (2 * Phi - 1));
}

}  // namespace

// Invariant: the first 2^m points of Sobol' dimensions 0 and 1 form a (0, m, 2)-net in base 2: every box
// [a/2^k, (a+1)/2^k) x [b/2^(m-k), (b+1)/2^(m-k)) holds exactly one point, for every k = 0..m (Sobol' 1967; the
// first two Joe-Kuo dimensions have t = 0). Owen's scrambling permutes such boxes among themselves, so the scrambled
// points keep the property for any seed. Each dimension alone is a (0, m, 1)-net: one point per interval of 2^-m.
// Exact (a count), so the tolerance is zero.
TEST(QuietStart, ScrambledSobolKeepsTheNetProperty) {
  constexpr int m = 10;
  constexpr std::uint32_t n = 1u << m;
  for (std::uint64_t seed : {1ull, 2ull, 12345678901ull}) {
    const ScrambledSobol s(5, seed);
    for (int k = 0; k <= m; ++k) {
      std::set<std::pair<std::uint32_t, std::uint32_t>> boxes;
      for (std::uint32_t i = 0; i < n; ++i)
        boxes.insert({k == 0 ? 0u : s.bits(i, 0) >> (32 - k), k == m ? 0u : s.bits(i, 1) >> (32 - (m - k))});
      EXPECT_EQ(boxes.size(), n) << "seed " << seed << ", k = " << k;
    }
    for (int d = 0; d < 5; ++d) {
      std::set<std::uint32_t> cells;
      for (std::uint32_t i = 0; i < n; ++i) cells.insert(s.bits(i, d) >> (32 - m));
      EXPECT_EQ(cells.size(), n) << "seed " << seed << ", dimension " << d;
    }
  }
}

// Different seeds are different scrambles; the same seed the same points; every coordinate in the open (0, 1).
TEST(QuietStart, SeedsSelectTheScramble) {
  const ScrambledSobol a(5, 7), b(5, 7), c(5, 8);
  int same = 0;
  for (std::uint32_t i = 0; i < 1000; ++i)
    for (int d = 0; d < 5; ++d) {
      EXPECT_EQ(a(i, d), b(i, d));
      EXPECT_GT(a(i, d), 0.0);
      EXPECT_LT(a(i, d), 1.0);
      same += a(i, d) == c(i, d);
    }
  EXPECT_EQ(same, 0);
  EXPECT_THROW(ScrambledSobol(0, 1), Error);
  EXPECT_THROW(ScrambledSobol(ScrambledSobol::max_dimensions + 1, 1), Error);
}

// Reference: Phi(x) = erfc(-x/sqrt 2)/2 evaluated by the standard library; Phi(Phi^{-1}(p)) = p to rounding (the
// Halley step makes the inverse accurate to a few ulp; 1e-13 relative leaves room for erfc's own error). The
// truncated quantile is odd in u - 1/2 exactly (to the last bit) and ends at +-cut.
TEST(QuietStart, InverseNormalDistribution) {
  for (double p : {1e-300, 1e-100, 1e-20, 1e-8, 0.001, 0.02425, 0.1, 0.3, 0.5, 0.7, 0.97575, 0.999, 1 - 1e-12}) {
    const double x = inverse_normal_cdf(p);
    const double back = p < 0.5 ? 0.5 * std::erfc(-x / std::sqrt(2.0)) : 1.0 - 0.5 * std::erfc(x / std::sqrt(2.0));
    EXPECT_NEAR(back, p, 1e-13 * std::min(p, 1 - p) + 1e-16) << "p = " << p;
  }
  EXPECT_EQ(inverse_normal_cdf(0.5), 0.0);
  // Dyadic quantiles (as the Sobol' points are), for which 1 - u is exact.
  for (double u : {0x1.0p-30, 0x1.0p-7, 0.25 + 0x1.0p-20, 0.5 - 0x1.0p-33})
    EXPECT_EQ(truncated_normal_quantile(u, 3.0), -truncated_normal_quantile(1 - u, 3.0));
  EXPECT_NEAR(truncated_normal_quantile(1e-15, 3.0), -3.0, 1e-9);
  EXPECT_NEAR(truncated_normal_quantile(1 - 1e-15, 3.0), 3.0, 1e-9);
  EXPECT_THROW(inverse_normal_cdf(0.0), Error);
  EXPECT_THROW(inverse_normal_cdf(1.0), Error);
}

// Physics: the sample's rms sizes and emission-time spread against the exact moments of the distributions it stands
// for: top-hat of radius R: sigma_x = R/2; Gaussian truncated at the normalized radius c: <x^2> = sx^2 (2 - (c^2 + 2)
// e^{-c^2/2}) / (2 (1 - e^{-c^2/2})); time: the truncated normal's rms. Tolerance 0.2% at N = 5000 (the target a
// quiet start must meet), for five seeds. A pseudo-random sample has a relative standard error of the rms of
// ~1/sqrt(2N) = 1% here, so the test fails if the sample is not quiet; the random sample is checked to be worse on
// average over the seeds, so that the test shows what the quiet start buys.
TEST(QuietStart, MomentsOfA5000ParticleSample) {
  constexpr std::size_t n = 5000;
  const double R = 1.2e-3, sx = 0.6e-3, sy = 1.1e-3, c = 3.0, sigma_t = 3e-12;
  const auto top = LaserDensity::from_spec(LaserSpec::parse("tophat:r=1.2mm"));
  const auto gau = LaserDensity::from_spec(LaserSpec::parse("gaussian:sx=0.6mm,sy=1.1mm,cut=3"));
  const double e = std::exp(-0.5 * c * c), gfac = std::sqrt((2 - (c * c + 2) * e) / (2 * (1 - e)));
  const double rms_t = sigma_t * truncated_normal_rms(c);
  double worst_quiet = 0, mean_random = 0;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    for (Sampling sampling : {Sampling::Quiet, Sampling::Random}) {
      const Bunch bt = emit_from_cathode(top, n, 1e-9, config(sampling), seed);
      const Bunch bg = emit_from_cathode(gau, n, 1e-9, config(sampling), seed);
      const double errs[] = {
          stats(bt, [](const Particle& p) { return p.x; }).rms / (R / 2) - 1,
          stats(bt, [](const Particle& p) { return p.y; }).rms / (R / 2) - 1,
          stats(bg, [](const Particle& p) { return p.x; }).rms / (sx * gfac) - 1,
          stats(bg, [](const Particle& p) { return p.y; }).rms / (sy * gfac) - 1,
          stats(bt, [](const Particle& p) { return p.t; }).rms / rms_t - 1,
      };
      for (double err : errs) {
        if (sampling == Sampling::Quiet) {
          EXPECT_LT(std::abs(err), 2e-3) << "seed " << seed;
          worst_quiet = std::max(worst_quiet, std::abs(err));
        } else {
          mean_random += std::abs(err) / 25.0;
        }
      }
      // The centroid: 0 by symmetry; a quiet sample's mean is within 1e-3 of the rms (random: ~1/sqrt(N) = 1.4e-2).
      if (sampling == Sampling::Quiet) {
        EXPECT_LT(std::abs(stats(bt, [](const Particle& p) { return p.x; }).mean), 1e-3 * R / 2);
        EXPECT_LT(std::abs(stats(bt, [](const Particle& p) { return p.t; }).mean), 1e-3 * rms_t);
      }
    }
  }
  EXPECT_LT(worst_quiet, mean_random / 3) << "the quiet sample should be much closer than a random one";
  // The hemisphere: <cos theta> = 1/2, <cos^2 theta> = 1/3, <ux> = 0, and the kinetic energy exact.
  const Bunch b = emit_from_cathode(top, n, 1e-9, config(Sampling::Quiet), 3);
  double mc = 0, mc2 = 0, mux = 0;
  for (const auto& p : b) {
    const double u = std::sqrt(p.ux * p.ux + p.uy * p.uy + p.uz * p.uz);
    mc += p.uz / u / n;
    mc2 += p.uz * p.uz / (u * u) / n;
    mux += p.ux / u / n;
    EXPECT_NEAR(p.kinetic_eV(), 0.55, 1e-9);
    EXPECT_GT(p.uz, 0.0);
  }
  EXPECT_NEAR(mc, 0.5, 1e-3);
  EXPECT_NEAR(mc2, 1.0 / 3.0, 1e-3);
  EXPECT_NEAR(mux, 0.0, 1e-3);
}

// Physics: an image's quiet sample reproduces the image's own first and second moments (centroid, rms sizes and the
// x-y correlation of a tilted, off-centre elliptical spot), computed exactly from the piecewise-constant density
// (each pixel uniform: its second moment adds p^2/12 per axis). Tolerance 1% of the rms size (the target asked; a
// quiet sample measures ~0.1%). The sample lies only on lit pixels.
TEST(QuietStart, ImageSampleHasTheImagesMoments) {
  auto dir = photoinj::testing::temp_dir("quiet_image");
  const std::string file = (dir / "spot.h5").string();
  constexpr int H = 48, W = 64;
  const double p = 25e-6;
  std::vector<double> px(H * W, 0.0);
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) {
      const double x = c - 38.0, y = r - 20.0;                     // off centre
      const double u = 0.8 * x + 0.6 * y, v = -0.6 * x + 0.8 * y;  // tilted
      const double val = std::exp(-0.5 * (u * u / 64.0 + v * v / 16.0));
      px[r * W + c] = val > 0.02 ? val : 0.0;
    }
  {
    auto f = h5::create_file(file);
    h5::write(f, "/img", px.data(), {H, W});
  }
  const auto d = LaserDensity::from_spec(LaserSpec::parse("image:" + file + ":/img,pixel=25um"));
  // Exact moments of the density: pixel (r, c) is uniform over x in [(c - W/2) p, (c + 1 - W/2) p],
  // y in [(H/2 - r - 1) p, (H/2 - r) p].
  double w = 0, mx = 0, my = 0, mxx = 0, myy = 0, mxy = 0;
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) {
      const double v = px[r * W + c], x = (c + 0.5 - W / 2.0) * p, y = (H / 2.0 - r - 0.5) * p;
      w += v;
      mx += v * x;
      my += v * y;
      mxx += v * (x * x + p * p / 12);
      myy += v * (y * y + p * p / 12);
      mxy += v * x * y;
    }
  mx /= w;
  my /= w;
  const double sxx = mxx / w - mx * mx, syy = myy / w - my * my, sxy = mxy / w - mx * my;
  EmissionConfig cfg;
  const Bunch b = emit_from_cathode(d, 5000, 1e-9, cfg, 11);
  const Stats x = stats(b, [](const Particle& q) { return q.x; });
  const Stats y = stats(b, [](const Particle& q) { return q.y; });
  double cxy = 0;
  for (const auto& q : b) {
    cxy += (q.x - x.mean) * (q.y - y.mean) / b.size();
    EXPECT_GT(d.density(q.x, q.y), 0.0);
  }
  EXPECT_NEAR(x.mean, mx, 0.01 * std::sqrt(sxx));
  EXPECT_NEAR(y.mean, my, 0.01 * std::sqrt(syy));
  EXPECT_NEAR(x.rms, std::sqrt(sxx), 0.01 * std::sqrt(sxx));
  EXPECT_NEAR(y.rms, std::sqrt(syy), 0.01 * std::sqrt(syy));
  EXPECT_NEAR(cxy, sxy, 0.01 * std::sqrt(sxx * syy));
  EXPECT_GT(std::abs(sxy), 0.3 * std::sqrt(sxx * syy));  // the spot really is tilted
  std::filesystem::remove_all(dir);
}

// The inverse transform of an image is continuous inside each pixel: quantiles just inside a pixel's share land just
// inside its edges, and a single lit pixel is filled uniformly (the mean of a 1-D quiet sample is its centre).
TEST(QuietStart, ImageInverseTransformIsSubPixel) {
  auto dir = photoinj::testing::temp_dir("quiet_pixel");
  const std::string file = (dir / "one.h5").string();
  std::vector<double> px(4 * 4, 0.0);
  px[1 * 4 + 2] = 5.0;  // row 1 (y in [0, p]), column 2 (x in [0, p])
  {
    auto f = h5::create_file(file);
    h5::write(f, "/img", px.data(), {4, 4});
  }
  const auto d = LaserDensity::from_spec(LaserSpec::parse("image:" + file + ":/img,pixel=10um"));
  const double p = 10e-6;
  const auto lo = d.position(1e-9, 1e-9), hi = d.position(1 - 1e-9, 1 - 1e-9), mid = d.position(0.5, 0.25);
  EXPECT_NEAR(lo[0], 0.0, 1e-6 * p);
  EXPECT_NEAR(lo[1], p, 1e-6 * p);  // the first quantile starts at the top of the row
  EXPECT_NEAR(hi[0], p, 1e-6 * p);
  EXPECT_NEAR(hi[1], 0.0, 1e-6 * p);
  EXPECT_NEAR(mid[0], 0.25 * p, 1e-12 * p);
  EXPECT_NEAR(mid[1], 0.5 * p, 1e-12 * p);
  std::filesystem::remove_all(dir);
}
