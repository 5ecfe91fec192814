// SPDX-License-Identifier: GPL-3.0-or-later
// Quarter turns (`[augment] quarter_turn`, TrainConfig::Augment): the beamline is axisymmetric, so turning the
// cathode image by 90 degrees about the axis exchanges the beam's x and y parameters at every screen. Tested: the
// image turn is a rotation (four turns are the identity, a pixel on the +x edge goes to the +y edge, the rms widths
// exchange), the output map exchanges exactly the x and y parameters by name, the config, that quarter_turn = 0
// changes nothing and > 0 is deterministic over thread counts, and that the symmetry is what the network learns:
// trained on Gaussians elongated in x only, it predicts the same Gaussians turned (elongated in y, held out) about
// as well as it predicts its validation points, and several times better than without the turns.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include "photoinj/common/error.hpp"
#include "photoinj/surrogate/dataset.hpp"
#include "photoinj/surrogate/evaluate.hpp"
#include "photoinj/surrogate/trainer.hpp"
#include "training_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;

TEST(QuarterTurn, TheImageTurnIsARotation) {
  // A 5x5 image with one bright pixel on the +x edge (row 2 = y 0, column 4) and a dimmer one at (row 0, column 1):
  // row 0 is +y, so counter-clockwise the first goes to the +y edge (row 0, column 2) and the second, at
  // (x, y) = (-1, +2) pixels from the centre, to (-2, -1): row 3, column 0.
  std::vector<float> img(25, 0.0f);
  img[2 * 5 + 4] = 1.0f;
  img[0 * 5 + 1] = 0.5f;
  const std::vector<float> t = quarter_turn(img.data(), 5, 5);
  EXPECT_EQ(t[0 * 5 + 2], 1.0f);
  EXPECT_EQ(t[3 * 5 + 0], 0.5f);
  float total = 0;
  for (float v : t) total += v;
  EXPECT_EQ(total, 1.5f);

  // An elongated Gaussian (the scans' renderer's convention): four turns give it back bit for bit, one turn
  // exchanges its rms widths (the moments are sums over the same pixels in another order: 1e-12 relative), and
  // one turn is the same Gaussian with sx and sy exchanged, rendered afresh (rendering is symmetric in x and y on
  // a centred square grid; float rounding of the sub-sampled sums: 1e-6).
  const pt::SyntheticLaser g{true, 0, 0.6e-3, 0.3e-3}, g_turned{true, 0, 0.3e-3, 0.6e-3};
  const std::vector<float> a = pt::render_synthetic(g, 16, 4e-3);
  std::vector<float> b = a;
  for (int k = 0; k < 4; ++k) b = quarter_turn(b.data(), 16, 16);
  EXPECT_TRUE(a == b);
  const std::vector<float> once = quarter_turn(a.data(), 16, 16);
  const auto w = image_rms_widths_px(a.data(), 16, 16), wt = image_rms_widths_px(once.data(), 16, 16);
  EXPECT_GT(w[0], 1.5 * w[1]);
  EXPECT_NEAR(wt[0], w[1], 1e-12 * w[1]);
  EXPECT_NEAR(wt[1], w[0], 1e-12 * w[0]);
  const std::vector<float> fresh = pt::render_synthetic(g_turned, 16, 4e-3);
  for (std::size_t i = 0; i < fresh.size(); ++i) EXPECT_NEAR(once[i], fresh[i], 1e-6) << i;

  try {
    quarter_turn(a.data(), 8, 32);
    ADD_FAILURE() << "no error for a non-square image";
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("square"), std::string::npos) << e.what();
  }
}

TEST(QuarterTurn, OutputsExchangeXAndYByName) {
  // Independent of the index table: the key output k takes under the turn is output k's key with its plane letter
  // exchanged (emit_nx_m <-> emit_ny_m, alpha_x <-> alpha_y, beta_x_m <-> beta_y_m); N_p and E stay.
  const auto& keys = default_output_keys();
  const auto turned = quarter_turn_outputs(keys);
  std::vector<std::size_t> from;
  for (const TurnedOutput& t : turned) {
    EXPECT_EQ(t.sign, 1.0) << "second moments and scalars keep their sign";
    from.push_back(t.from);
  }
  auto exchanged = [](std::string key) {
    for (const char* plane : {"_nx", "_ny", "_x", "_y"}) {
      const auto at = key.find(plane);
      if (at == std::string::npos) continue;
      const char other = key[at + std::string(plane).size() - 1] == 'x' ? 'y' : 'x';
      key[at + std::string(plane).size() - 1] = other;
      return key;
    }
    return key;
  };
  for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
    EXPECT_EQ(keys[from[k]], exchanged(keys[k])) << keys[k];
    EXPECT_EQ(from[from[k]], k) << "two turns of the labels (a half turn) leave them as they are";
  }
  EXPECT_EQ(from[0], 0u);
  EXPECT_EQ(from[7], 7u);
}

TEST(QuarterTurn, ConfigOffChangesNothingOnIsDeterministic) {
  for (const char* bad :
       {"[augment]\nquarter_turn = 1.5\n", "[augment]\nquarter_turn = -0.5\n", "[augment]\nquarter_turns = 0.5\n"}) {
    try {
      TrainConfig::parse_string(bad, "q.toml");
      ADD_FAILURE() << "no error for " << bad;
    } catch (const photoinj::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("q.toml"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("augment.quarter_turn"), std::string::npos) << e.what();
    }
  }
  pt::SyntheticGunData f("quarter_turn_train");
  const TrainConfig plain = pt::small_train_config(3);
  TrainConfig off = plain;
  off.augment.quarter_turn = 0.0;
  TrainConfig on = plain;
  on.augment.quarter_turn = 0.5;
  on.augment.mixup = 0.3;  // with mixup too: the partner is turned with its sample
  const Model c1 = pt::expect_augmentation_contract(f.data, plain, off, on);
  const TrainConfig back = TrainConfig::parse_string(c1.record.config_toml, "again");
  EXPECT_DOUBLE_EQ(back.augment.quarter_turn, 0.5);
  EXPECT_DOUBLE_EQ(back.augment.mixup, 0.3);
}

namespace {

/// Validation and test MAE of the emittances, alphas and betas as % of range (the mean over the six).
struct PlaneErrors {
  double validation = 0, test = 0;
};
PlaneErrors plane_errors(const Model& m, const Dataset& d) {
  const Evaluation e = evaluate(m, d, "sha-of-data");
  PlaneErrors r;
  for (const SplitStats& s : e.splits) {
    double sum = 0;
    for (std::size_t k = 1; k <= 6; ++k) sum += s.params[k].mae_pct_of_range / 6;
    if (s.name == "validation") r.validation = sum;
    if (s.name == "test") r.test = sum;
  }
  return r;
}

}  // namespace

TEST(QuarterTurn, TheNetworkLearnsTheSymmetry) {
  // The synthetic labels are equivariant like the physics: emittance, alpha and beta in x depend on the image's rms
  // width in x as those in y do on the width in y (synthetic_outputs). Training sees top-hats and three Gaussians
  // elongated in x (sx > sy); the test split is the same three turned (sy > sx): widths in y that no training image
  // has. Without turns the network must extrapolate in sy - sx; with them the test images are, to float rounding,
  // turned training images, and their labels the exchanged training labels. So with turns the test error must be
  // near the validation error (< 2.5x: the turned images are seen half the time, with other batch neighbours) and
  // well below the test error without turns (< 0.5x). Measured at this seed: validation 0.63 / test 6.05% without
  // turns, 0.80 / 0.85% with them.
  const auto dir = pt::temp_dir("quarter_turn_symmetry");
  const std::string path = (dir / "d.h5").string();
  pt::SyntheticSpec s = pt::small_spec(2, 0, pt::range_inclusive(-30, 50, 10), pt::range_inclusive(0.6, 1.4, 0.1));
  const double along[] = {0.45, 0.6, 0.55}, across[] = {0.3, 0.35, 0.3};
  for (int i = 0; i < 3; ++i) s.lasers.push_back({true, 0, along[i] * 1e-3, across[i] * 1e-3});
  for (int i = 0; i < 3; ++i) s.lasers.push_back({true, 0, across[i] * 1e-3, along[i] * 1e-3});
  pt::write_synthetic(path, s);
  const Dataset d = Dataset::read(path, "gun_exit");

  TrainConfig c = pt::small_train_config(150);
  c.split.validation = SplitSize::fraction(0.15);
  c.split.test = "list";
  for (int i = 0; i < 3; ++i) c.split.test_laser_specs.push_back(s.lasers[5 + i].spec());
  c.optimizer.schedule = "adam";
  c.optimizer.adam.lr = 3e-3;
  TrainConfig turned = c;
  turned.augment.quarter_turn = 0.5;
  const PlaneErrors without = plane_errors(pt::train_with_threads(d, c, 2, nullptr, "sha-of-data"), d);
  const PlaneErrors with = plane_errors(pt::train_with_threads(d, turned, 2, nullptr, "sha-of-data"), d);
  RecordProperty("test_without", std::to_string(without.test));
  RecordProperty("test_with", std::to_string(with.test));
  std::cout << "x/y parameters, MAE % of range: without turns validation " << without.validation << " test "
            << without.test << "; with turns validation " << with.validation << " test " << with.test << "\n";
  EXPECT_LT(with.test, 2.5 * with.validation);
  EXPECT_LT(with.test, 0.5 * without.test);
}
