#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Small trainings for the surrogate's tests: a tiny network and a few epochs on a synthetic dataset, with the
// OpenMP thread count chosen per call (for the determinism checks).
#include <gtest/gtest.h>
#include <omp.h>

#include <filesystem>
#include <string>

#include "photoinj/surrogate/trainer.hpp"
#include "synthetic.hpp"
#include "test_support.hpp"

namespace photoinj::testing {

/// A few epochs of a small network (conv 4, 4, 3 filters, dense 16, 12), batches of 16, no progress lines.
inline surrogate::TrainConfig small_train_config(int epochs, int ensemble = 1) {
  surrogate::TrainConfig c;
  c.epochs = epochs;
  c.log_every = 0;
  c.batch_size = 16;
  c.ensemble = ensemble;
  c.model.net.conv_filters = {4, 4, 3};
  c.model.net.dense = {16, 12};
  return c;
}

/// surrogate::train on `threads` OpenMP threads (restored afterwards); `init` starts from another model.
inline surrogate::Model train_with_threads(const surrogate::Dataset& d, const surrogate::TrainConfig& c, int threads,
                                           const surrogate::Model* init = nullptr,
                                           const std::string& data_sha256 = "") {
  const int saved = omp_get_max_threads();
  omp_set_num_threads(threads);
  surrogate::TrainInputs in;
  in.data = &d;
  in.config = c;
  in.init = init;
  in.init_path = init ? "init.h5" : "";
  in.data_sha256 = data_sha256;
  surrogate::Model m = surrogate::train(in);
  omp_set_num_threads(saved);
  return m;
}

/// The contract of a training augmentation (mixup, quarter turns): `off` (the augmentation's key given, its
/// probability 0) trains bit for bit as `plain` (the key absent); `on` gives the same network on 1 and 2 threads,
/// another network than `plain`, and the same validation split. Returns the `on` model (for its config record).
inline surrogate::Model expect_augmentation_contract(const surrogate::Dataset& d, const surrogate::TrainConfig& plain,
                                                     const surrogate::TrainConfig& off,
                                                     const surrogate::TrainConfig& on) {
  const surrogate::Model a = train_with_threads(d, plain, 2), b = train_with_threads(d, off, 2);
  EXPECT_TRUE(a.network().params() == b.network().params()) << "off is not bit for bit the plain training";
  surrogate::Model c1 = train_with_threads(d, on, 1);
  const surrogate::Model c2 = train_with_threads(d, on, 2);
  EXPECT_TRUE(c1.network().params() == c2.network().params()) << "1 and 2 threads differ";
  EXPECT_FALSE(c1.network().params() == a.network().params()) << "on changes nothing";
  EXPECT_EQ(c1.record.validation, a.record.validation);  // validation points are never augmented
  return c1;
}

/// A synthetic gun_exit dataset of 3 top-hats and 1 Gaussian, phase -30..50 / 10 deg, solenoid 0.6..1.4 / 0.2, in
/// its own temporary directory.
struct SyntheticGunData {
  std::filesystem::path dir;
  std::string path;
  surrogate::Dataset data;
  explicit SyntheticGunData(const std::string& name) : dir(temp_dir(name)), path((dir / "d.h5").string()) {
    write_synthetic(path, small_spec(3, 1, range_inclusive(-30, 50, 10), range_inclusive(0.6, 1.4, 0.2)));
    data = surrogate::Dataset::read(path, "gun_exit");
  }
};

}  // namespace photoinj::testing
