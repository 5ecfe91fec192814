// SPDX-License-Identifier: GPL-3.0-or-later
// Training the default network with the default recipe (only the epoch budget shortened) on a synthetic dataset
// whose beam parameters are known smooth functions of the image moments and the settings (synthetic.hpp) reaches
// a stated accuracy, as % of each parameter's range (the paper's Table 2 measure):
//   validation (random points of the training distributions): MAE <= 1.2% of range for every parameter;
//   test (two whole distributions never seen in training, one top-hat and one Gaussian): MAE <= 4%.
// Measured (the worst of the eight parameters), training seeds 1, 2, 3: validation 0.40%, 0.36%, 0.39%; test
// 1.82%, 2.15%, 2.87% (emit_ny_m each time). The validation bound is 3x its worst; the test bound, 1.4x its worst,
// is kept at 4% (the project's target "test MAE <= 2x validation" of the paper's 1.8%; the held-out distributions
// are interpolation in image space, harder and noisier across seeds than validation). Both still fail a network
// that learned only the mean (~25% of range) or ignored the image (the test distributions then miss by the spread
// between distributions, > 5%).
#include <gtest/gtest.h>

#include <cstdio>

#include "photoinj/surrogate/evaluate.hpp"
#include "photoinj/surrogate/trainer.hpp"
#include "synthetic.hpp"
#include "test_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;

TEST(Accuracy, SyntheticDatasetDefaultRecipe) {
  const auto dir = pt::temp_dir("surrogate_accuracy");
  const std::string path = (dir / "synthetic.h5").string();
  // 5 top-hats (0.4 to 1.0 mm) and 6 Gaussians; phases -60..80 deg by 20, solenoid 0.5..1.5 by 0.1; 16x16 images.
  pt::write_synthetic(path, pt::small_spec(5, 6, pt::range_inclusive(-60, 80, 20), pt::range_inclusive(0.5, 1.5, 0.1)));
  const Dataset d = Dataset::read(path, "gun_exit");
  TrainInputs in;
  in.data = &d;
  in.data_sha256 = sha256_file(path);
  in.config.epochs = 150;
  in.config.log_every = 0;
  in.on_info = [](const std::string& s) { std::printf("%s\n", s.c_str()); };
  const Model m = train(in);
  const Evaluation e = evaluate(m, d, in.data_sha256);
  std::printf("%s", format_tables(e).c_str());
  std::printf("trained %zu epochs in %.1f s (best %d)\n", m.record.log.size(), m.record.wall_s, m.record.best_epoch);
  ASSERT_EQ(e.splits.size(), 3u);
  ASSERT_EQ(e.splits[2].name, "test");
  EXPECT_EQ(m.record.test_lasers.size(), 2u);
  for (std::size_t k = 0; k < kDefaultOutputs; ++k) {
    EXPECT_LE(e.splits[1].params[k].mae_pct_of_range, 1.2) << "validation " << default_output_keys()[k];
    EXPECT_LE(e.splits[2].params[k].mae_pct_of_range, 4.0) << "test " << default_output_keys()[k];
  }
}
