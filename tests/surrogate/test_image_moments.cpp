// SPDX-License-Identifier: GPL-3.0-or-later
// Image-moment inputs (`[model] image_moments = true`): the image's rms widths, computed by image_rms_widths_px, join
// phase and solenoid as scalar inputs of the dense layers. Checked: the widths of sampled Gaussians against their
// sigma (exact but for the truncation at the image edge), orientation (x over columns, y over rows) and centring,
// refusal of empty or corrupt images, the normalization of the widths over the training points, the training,
// the model file and the config round trip, and transfer.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"
#include "photoinj/surrogate/trainer.hpp"
#include "training_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;
namespace h5 = photoinj::h5;

namespace {

/// exp(-(x-cx)^2 / 2 sx^2 - (y-cy)^2 / 2 sy^2) at the pixel centres of an h x w image, x = column - (w-1)/2,
/// y = row - (h-1)/2 (pixels).
std::vector<float> sampled_gaussian(int h, int w, double cx, double cy, double sx, double sy) {
  std::vector<float> img(static_cast<std::size_t>(h) * w);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const double x = c - 0.5 * (w - 1) - cx, y = r - 0.5 * (h - 1) - cy;
      img[static_cast<std::size_t>(r) * w + c] = float(std::exp(-0.5 * (x * x / (sx * sx) + y * y / (sy * sy))));
    }
  return img;
}

TrainConfig moments_config(int epochs) {
  TrainConfig c = pt::small_train_config(epochs);
  c.model.image_moments = true;
  return c;
}

}  // namespace

TEST(ImageMoments, RmsOfSampledGaussiansIsTheirSigma) {
  // A Gaussian sampled on an integer grid has the continuous second moment sigma^2 up to terms of order
  // exp(-2 pi^2 sigma^2) (Poisson summation; < 1e-30 for sigma >= 3 px); the image edge cuts the tails at >= 5.5
  // sigma here, which changes the second moment by < 1e-6 relative. Pixel values are float (7 digits). Tolerance
  // 1e-5 relative. Off-centre and of unequal widths on a non-square image: x is over the 64 columns, y over the
  // 48 rows, and the moments are central.
  const auto img = sampled_gaussian(48, 64, 3.3, -2.1, 3.0, 4.0);
  const auto rms = image_rms_widths_px(img.data(), 48, 64);
  EXPECT_NEAR(rms[0], 3.0, 3e-5);
  EXPECT_NEAR(rms[1], 4.0, 4e-5);
  // Scaling the intensity changes nothing (the widths are of the normalized distribution).
  std::vector<float> bright(img);
  for (float& v : bright) v *= 7.5f;
  const auto rms7 = image_rms_widths_px(bright.data(), 48, 64);
  EXPECT_NEAR(rms7[0], rms[0], 1e-6 * rms[0]);
  EXPECT_NEAR(rms7[1], rms[1], 1e-6 * rms[1]);
}

TEST(ImageMoments, EmptyOrCorruptImagesAreRefused) {
  std::vector<float> zero(16 * 16, 0.0f);
  EXPECT_THROW(image_rms_widths_px(zero.data(), 16, 16), photoinj::InputError);
  std::vector<float> nan(16 * 16, 1.0f);
  nan[37] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(image_rms_widths_px(nan.data(), 16, 16), photoinj::InputError);
}

TEST(ImageMoments, NormalizedOverTheTrainingPoints) {
  // The fitted moment_mean / moment_std are the mean and population sd of the points' image widths (each point
  // counts its laser's widths once): the normalized inputs 3 and 4 then have mean 0 and sd 1 over those points.
  pt::SyntheticGunData f("moments_norm");
  std::vector<std::size_t> pts(f.data.n_points());
  for (std::size_t i = 0; i < pts.size(); ++i) pts[i] = i;
  const Normalization n = fit_normalization(f.data, pts, {}, true);
  EXPECT_TRUE(n.image_moments);
  EXPECT_EQ(n.n_scalar_inputs(), 4);
  PaperNetOptions o;
  o.n_scalars = 4;
  Model m(paper_architecture(f.data.height, f.data.width, o), n);
  double s[4] = {}, q[4] = {};
  for (std::size_t i : pts) {
    float z[4];
    m.normalize_scalars(f.data.image(static_cast<std::size_t>(f.data.laser_index[i])), f.data.phase_deg[i],
                        f.data.solenoid[i], z);
    for (int k = 0; k < 4; ++k) {
      s[k] += z[k];
      q[k] += double(z[k]) * z[k];
    }
  }
  const double N = double(pts.size());
  for (int k = 0; k < 4; ++k) {  // float inputs: 1e-6
    EXPECT_NEAR(s[k] / N, 0.0, 1e-6) << k;
    EXPECT_NEAR(q[k] / N, 1.0, 1e-6) << k;
  }
  // The synthetic dataset's lasers differ in size, so the widths are not constant (a unit scale would hide that).
  EXPECT_GT(n.moment_std[0], 0.1);
  EXPECT_NE(n.moment_std[0], 1.0);
  // An architecture and a normalization that disagree on the inputs are refused.
  EXPECT_THROW(Model(paper_architecture(f.data.height, f.data.width), n), photoinj::Error);
}

TEST(ImageMoments, TrainSaveLoadAndConfigRoundTrip) {
  pt::SyntheticGunData f("moments_train");
  const Model m = pt::train_with_threads(f.data, moments_config(4), 2);
  EXPECT_EQ(m.architecture().n_scalars, 4);
  EXPECT_TRUE(m.normalization().image_moments);
  const std::string p = (f.dir / "m.h5").string();
  m.save(p);
  {
    h5::Handle h = h5::open_file(p);
    EXPECT_EQ(h5::get_attr_int(h, "format_version"), 2);
  }
  const Model l = Model::load(p);
  EXPECT_EQ(l.normalization(), m.normalization());
  EXPECT_EQ(l.architecture().n_scalars, 4);
  // The widths reach the network: two images at the same setting give different predictions, and the loaded
  // model gives bitwise the same as the trained one.
  const auto a0 = m.predict(f.data.image(0), 10.0, 1.0), a1 = m.predict(f.data.image(1), 10.0, 1.0);
  EXPECT_NE(a0, a1);
  EXPECT_EQ(l.predict(f.data.image(0), 10.0, 1.0), a0);
  // The resolved config says it, and parses back.
  EXPECT_NE(m.record.config_toml.find("image_moments = true"), std::string::npos);
  EXPECT_TRUE(TrainConfig::parse_string(m.record.config_toml, "again").model.image_moments);
  EXPECT_FALSE(TrainConfig{}.model.image_moments);
  try {
    TrainConfig::parse_string("[model]\nimage_moments = 3\n", "t.toml");
    ADD_FAILURE() << "no error";
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("t.toml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("image_moments"), std::string::npos) << e.what();
  }
  // A file whose normalization lost the widths is a clear error.
  {
    h5::Handle h = h5::open_file(p, true);
    H5Ldelete(h, "/normalization/moment_std", H5P_DEFAULT);
  }
  try {
    Model::load(p);
    ADD_FAILURE() << "no error";
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("moment"), std::string::npos) << e.what();
  }
}

TEST(ImageMoments, TransferKeepsTheStartingModelsInputs) {
  pt::SyntheticGunData f("moments_transfer");
  const Model plain = pt::train_with_threads(f.data, pt::small_train_config(2), 2);
  // Asking for image moments while starting from a model without them: refused, by name.
  try {
    pt::train_with_threads(f.data, moments_config(2), 2, &plain);
    ADD_FAILURE() << "no error";
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("image_moments"), std::string::npos) << e.what();
  }
  // Starting from a model with them keeps them (the architecture is the starting model's).
  const Model with = pt::train_with_threads(f.data, moments_config(2), 2);
  const Model next = pt::train_with_threads(f.data, pt::small_train_config(2), 2, &with);
  EXPECT_TRUE(next.normalization().image_moments);
  EXPECT_EQ(next.architecture().n_scalars, 4);
}
