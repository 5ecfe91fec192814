// SPDX-License-Identifier: GPL-3.0-or-later
// Model files (save/load round trip, bit for bit), corrupt files, and the training config (TOML).
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>

#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"
#include "photoinj/surrogate/evaluate.hpp"
#include "photoinj/surrogate/trainer.hpp"
#include "synthetic.hpp"
#include "test_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;
namespace h5 = photoinj::h5;

namespace {

Model trained_model(const std::filesystem::path& dir, std::string* data_path = nullptr) {
  const std::string path = (dir / "d.h5").string();
  pt::write_synthetic(path, pt::small_spec(3, 1, pt::range_inclusive(-30, 50, 10), pt::range_inclusive(0.6, 1.4, 0.2)));
  static Dataset d;
  d = Dataset::read(path, "gun_exit");
  TrainInputs in;
  in.data = &d;
  in.data_sha256 = sha256_file(path);
  in.config.epochs = 4;
  in.config.log_every = 0;
  in.config.model.net.conv_filters = {4, 4, 3};
  in.config.model.net.dense = {16, 12};
  if (data_path) *data_path = path;
  return train(in);
}

void expect_same_model(const Model& a, const Model& b) {
  EXPECT_EQ(a.architecture(), b.architecture());
  EXPECT_TRUE(a.network().params() == b.network().params()) << "weights differ";
  EXPECT_EQ(a.normalization(), b.normalization());
  EXPECT_EQ(a.fov_m, b.fov_m);
  EXPECT_EQ(a.energy_window, b.energy_window);
  const TrainingRecord &r = a.record, &s = b.record;
  EXPECT_EQ(r.data_file, s.data_file);
  EXPECT_EQ(r.data_sha256, s.data_sha256);
  EXPECT_EQ(r.screen, s.screen);
  EXPECT_EQ(r.seed, s.seed);
  EXPECT_EQ(r.config_toml, s.config_toml);
  EXPECT_EQ(r.photoinj_version, s.photoinj_version);
  EXPECT_EQ(r.transmission_min, s.transmission_min);
  EXPECT_EQ(r.particles_ref, s.particles_ref);
  EXPECT_EQ(r.lasers, s.lasers);
  EXPECT_EQ(r.train, s.train);
  EXPECT_EQ(r.validation, s.validation);
  EXPECT_EQ(r.test, s.test);
  EXPECT_EQ(r.test_lasers, s.test_lasers);
  EXPECT_EQ(r.log, s.log);
  EXPECT_EQ(r.best_epoch, s.best_epoch);
  EXPECT_EQ(r.best_validation_loss, s.best_validation_loss);
}

}  // namespace

TEST(ModelFile, SaveLoadRoundTripIsBitwise) {
  const auto dir = pt::temp_dir("surrogate_io");
  std::string data_path;
  const Model m = trained_model(dir, &data_path);
  const std::string p1 = (dir / "m1.h5").string(), p2 = (dir / "m2.h5").string();
  m.save(p1);
  const Model l = Model::load(p1);
  expect_same_model(m, l);
  // Predictions are bitwise identical, and saving the loaded model writes the same datasets.
  const Dataset d = Dataset::read(data_path, "gun_exit");
  for (std::size_t i : {0u, 17u, 40u}) {
    const auto a = m.predict(d.image(d.laser_index[i]), d.phase_deg[i], d.solenoid[i]);
    const auto b = l.predict(d.image(d.laser_index[i]), d.phase_deg[i], d.solenoid[i]);
    EXPECT_EQ(a, b);
  }
  l.save(p2);
  expect_same_model(l, Model::load(p2));
  // The file is readable with plain h5py-like access: the names the docs promise.
  h5::Handle f = h5::open_file(p1);
  EXPECT_EQ(h5::get_attr_string(f, "format"), "photoinj-surrogate-model");
  EXPECT_EQ(h5::read_strings(f, "/normalization/output_keys")[7], "energy_MeV");
  EXPECT_EQ(h5::read<double>(f, "/training/log/train_loss").size(), m.record.log.size());
  EXPECT_EQ(h5::shape(f, "/weights/layer00_conv/W"), (std::vector<hsize_t>{4, 1, 5, 5}));
  EXPECT_EQ(h5::get_attr_string(h5::group(f, "/training", false), "data_sha256"), sha256_file(data_path));
}

// The labels' energy window travels with the model, and data made with another window is refused by name:
// whole-beam and windowed emittances differ by up to 5x at CC2 (docs/results.md), so scoring one against the other
// would give meaningless tables without any error.
TEST(ModelFile, EnergyWindowRoundTripsAndMismatchesAreRefused) {
  const auto dir = pt::temp_dir("surrogate_io_window");
  Model m = trained_model(dir, nullptr);
  EXPECT_EQ(m.energy_window, 0.0);  // the synthetic dataset's config has no energy_window
  m.energy_window = 0.05;
  const std::string p = (dir / "w.h5").string();
  m.save(p);
  const Model l = Model::load(p);
  EXPECT_EQ(l.energy_window, 0.05);
  EXPECT_NO_THROW(l.check_energy_window(0.05, p, "data.h5"));
  try {
    l.check_energy_window(0.0, p, "data.h5");
    ADD_FAILURE() << "a whole-beam dataset was accepted for a windowed model";
  } catch (const photoinj::InputError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("data.h5"), std::string::npos) << w;
    EXPECT_NE(w.find(p), std::string::npos) << w;
    EXPECT_NE(w.find("energy_window"), std::string::npos) << w;
  }
  std::filesystem::remove_all(dir);
}

TEST(ModelFile, CorruptOrForeignFilesAreClearErrors) {
  const auto dir = pt::temp_dir("surrogate_corrupt");
  const Model m = trained_model(dir);
  const std::string good = (dir / "m.h5").string();
  m.save(good);
  auto expect_error = [](const std::string& path, const std::string& fragment) {
    try {
      Model::load(path);
      ADD_FAILURE() << path << ": no error";
    } catch (const photoinj::InputError& e) {
      const std::string msg = e.what();
      std::printf("  %s\n", msg.c_str());
      EXPECT_NE(msg.find(path), std::string::npos) << msg;
      EXPECT_NE(msg.find(fragment), std::string::npos) << msg;
    }
  };
  // Not HDF5 at all.
  const std::string text = (dir / "text.h5").string();
  std::ofstream(text) << "not a model\n";
  expect_error(text, "not a readable HDF5 file");
  // Truncated: the first half of a real model file.
  const std::string cut = (dir / "cut.h5").string();
  {
    std::ifstream in(good, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(cut, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
  }
  try {
    Model::load(cut);
    ADD_FAILURE() << "truncated file loaded";
  } catch (const photoinj::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(cut), std::string::npos) << e.what();
  }
  // A dataset file instead of a model.
  expect_error((dir / "d.h5").string(), "not a photoinj surrogate model");
  // A model with a weight removed, and one with a weight of the wrong shape.
  const std::string broken = (dir / "broken.h5").string();
  m.save(broken);
  {
    h5::Handle f = h5::open_file(broken, true);
    H5Ldelete(f, "/weights/layer03_conv/b", H5P_DEFAULT);
  }
  expect_error(broken, "/weights/layer03_conv/b");
  m.save(broken);
  {
    h5::Handle f = h5::open_file(broken, true);
    std::vector<double> w(7, 0.0);
    h5::write(f, "/weights/layer00_conv/W", w);
  }
  expect_error(broken, "shape does not match");
  m.save(broken);
  {
    h5::Handle f = h5::open_file(broken, true);
    h5::write(f, "/normalization/output_std", std::vector<double>(8, 0.0));
  }
  expect_error(broken, "non-positive scale");
}

TEST(TrainConfigFile, DefaultsParseAndRoundTrip) {
  const TrainConfig d;
  EXPECT_EQ(d.model.net.conv_filters, (std::vector<int>{16, 16, 10}));
  EXPECT_EQ(d.model.net.dense, (std::vector<int>{150, 70}));
  EXPECT_EQ(d.optimizer.schedule, "adadelta+adam");
  const std::string text = R"(
seed = 7
epochs = 300
batch_size = 16
ensemble = 5
[data]
transmission_min = 0.25
[split]
train = 1395
validation = 200
test = "none"
[model]
input_pool = 2
conv_filters = [8, 8, 4]
pool = "avg"
padding = "valid"
dense = [64, 32]
[optimizer]
schedule = "adam"
[optimizer.adam]
lr = 3e-4
)";
  const TrainConfig c = TrainConfig::parse_string(text, "t.toml");
  EXPECT_EQ(c.seed, 7u);
  EXPECT_EQ(c.epochs, 300);
  EXPECT_EQ(c.batch_size, 16);
  EXPECT_EQ(c.ensemble, 5);
  EXPECT_EQ(d.ensemble, 1);
  EXPECT_DOUBLE_EQ(c.data.transmission_min, 0.25);
  EXPECT_EQ(c.split.train.kind, SplitSize::Kind::Count);
  EXPECT_EQ(c.split.train.value, 1395);
  EXPECT_EQ(c.split.validation.value, 200);
  EXPECT_EQ(c.split.test, "none");
  EXPECT_EQ(c.model.input_pool, 2);
  EXPECT_EQ(c.model.net.pool, LayerKind::AvgPool);
  EXPECT_FALSE(c.model.net.same_padding);
  EXPECT_EQ(c.optimizer.adam.lr, 3e-4);
  // to_toml writes what parse_string reads back to the same settings.
  const TrainConfig r = TrainConfig::parse_string(c.to_toml(), "roundtrip");
  EXPECT_EQ(r.to_toml(), c.to_toml());
  EXPECT_EQ(TrainConfig::parse_string(d.to_toml(), "defaults").to_toml(), d.to_toml());
  TrainConfig l = d;
  l.split.test = "list";
  l.split.test_laser_specs = {"tophat:r=0.6mm", "gaussian:sx=0.6mm,sy=1.2mm"};
  l.split.validation = SplitSize::fraction(0.3);
  EXPECT_EQ(TrainConfig::parse_string(l.to_toml(), "list").to_toml(), l.to_toml());
  // The loss: MSE by default (the paper's), Huber with its delta, both through to_toml and back.
  EXPECT_EQ(d.loss.kind, Loss::Kind::MeanSquared);
  const TrainConfig h = TrainConfig::parse_string("[loss]\nkind = \"huber\"\nhuber_delta = 0.1\n", "h.toml");
  EXPECT_EQ(h.loss.kind, Loss::Kind::Huber);
  EXPECT_DOUBLE_EQ(h.loss.huber_delta, 0.1);
  const TrainConfig hb = TrainConfig::parse_string(h.to_toml(), "again");
  EXPECT_EQ(hb.loss.kind, Loss::Kind::Huber);
  EXPECT_DOUBLE_EQ(hb.loss.huber_delta, 0.1);
  EXPECT_EQ(hb.to_toml(), h.to_toml());
}

TEST(TrainConfigFile, BadKeysAndValuesNameFileLineAndKey) {
  auto expect_error = [](const std::string& text, const std::string& fragment) {
    try {
      TrainConfig::parse_string(text, "train.toml");
      ADD_FAILURE() << "no error for: " << text;
    } catch (const photoinj::InputError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("train.toml:"), std::string::npos) << msg;
      EXPECT_NE(msg.find(fragment), std::string::npos) << msg;
    }
  };
  expect_error("epoch = 10\n", "unknown key 'epoch'");
  expect_error("[model]\nfilters = [1]\n", "unknown key 'model.filters'");
  expect_error("[optimizer.adam]\nrate = 1\n", "unknown key 'optimizer.adam.rate'");
  expect_error("epochs = 0\n", "'epochs'");
  expect_error("[split]\nvalidation = 1.5\n", "'split.validation'");
  expect_error("[split]\ntest = \"some\"\n", "'split.test'");
  expect_error("[model]\npool = \"median\"\n", "'model.pool'");
  expect_error("[optimizer]\nschedule = \"sgd\"\n", "'optimizer.schedule'");
  expect_error("[data]\ntransmission_min = 2\n", "'data.transmission_min'");
  expect_error("ensemble = 0\n", "'ensemble'");
  expect_error("ensemble = 65\n", "'ensemble'");
  expect_error("ensemble = \"five\"\n", "'ensemble'");
  expect_error("[loss]\nkind = \"l1\"\n", "'loss.kind'");
  expect_error("[loss]\nkind = \"huber\"\nhuber_delta = 0\n", "'loss.huber_delta'");
  expect_error("[loss]\nhuber_delta = 0.5\n", "'loss.huber_delta'");
  expect_error("[loss]\ndelta = 0.5\n", "unknown key 'loss.delta'");
  EXPECT_THROW(TrainConfig::parse_file("/nonexistent/train.toml"), photoinj::InputError);
}

TEST(TrainConfigFile, ShippedRecipesParseWithThePaperSplits) {
  // examples/training/ holds the recipes of docs/results.md; each must parse (unknown keys are errors) and carry the
  // paper's validation share: gun 200 points (its count, of 1595), CC2 40% (its 600 of 1494, as a ratio: our scan
  // has fewer points passing at cc2_exit). The recipes of the paper's own splits have no test set; the others hold
  // distributions out ("auto"). gun_small is the one exception to the share, for a dataset of a fifth of the
  // paper's size. Every file of the folder must be in this table, so that a new recipe states its split here.
  const std::map<std::string, std::string> test_split{{"gun_paper_recipe", "none"},
                                                      {"gun", "none"},
                                                      {"gun_heldout_distribution", "auto"},
                                                      {"gun_heldout_distribution_ensemble", "auto"},
                                                      {"gun_ensemble", "auto"},
                                                      {"gun_small", "auto"},
                                                      {"gun_sampled", "none"},
                                                      {"gun_centroid", "none"},
                                                      {"gun_wide", "none"},
                                                      {"gun_wide8", "none"},
                                                      {"gun_on_cc2_scan", "auto"},
                                                      {"cc2_paper_recipe", "none"},
                                                      {"cc2_heldout_distribution", "auto"},
                                                      {"cc2_ensemble", "none"},
                                                      {"cc2_ensemble_mixup", "none"},
                                                      {"cc2_ensemble_huber", "none"},
                                                      {"cc2_ensemble_capped", "none"},
                                                      {"cc2", "none"},
                                                      {"cc2_sampled", "none"}};
  const auto dir = pt::source_dir() / "examples" / "training";
  ASSERT_TRUE(std::filesystem::is_directory(dir)) << dir;
  std::size_t parsed = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".toml") continue;
    SCOPED_TRACE(e.path().string());
    const TrainConfig c = TrainConfig::parse_file(e.path().string());
    const std::string name = e.path().stem().string();
    if (name == "gun_small") {
      // The recipe for examples/scans/gun_small.toml (840 points pass): 20% validation, enough points (126) to
      // calibrate the ensemble's uncertainty on.
      EXPECT_EQ(c.split.validation.kind, SplitSize::Kind::Fraction);
      EXPECT_EQ(c.split.validation.value, 0.2);
    } else if (name == "gun_sampled" || name == "gun_centroid" || name == "gun_wide" || name == "gun_wide8") {
      // The recipes for data/gun_sampled.h5 and data/gun_wide*.h5 (4000 points of a spot family, tested on scans
      // apart): 400 random validation points, the paper's share of a dataset 2.5 times its size.
      EXPECT_EQ(c.split.validation.kind, SplitSize::Kind::Count);
      EXPECT_EQ(c.split.validation.value, 400);
    } else if (name == "cc2_sampled") {
      // The recipe for data/cc2_sampled.h5 (3000 points of a spot family, tested on scans apart): 300 random
      // validation points, the share of gun_sampled's.
      EXPECT_EQ(c.split.validation.kind, SplitSize::Kind::Count);
      EXPECT_EQ(c.split.validation.value, 300);
    } else if (name.rfind("gun", 0) == 0) {
      EXPECT_EQ(c.split.validation.kind, SplitSize::Kind::Count);
      EXPECT_EQ(c.split.validation.value, 200);
    } else {
      EXPECT_EQ(c.split.validation.kind, SplitSize::Kind::Fraction);
      EXPECT_NEAR(c.split.validation.value, 600.0 / 1494.0, 0.005);
    }
    ASSERT_TRUE(test_split.count(name)) << name << ": a recipe this test does not know; add its split above";
    EXPECT_EQ(c.split.test, test_split.at(name));
    ++parsed;
  }
  EXPECT_EQ(parsed, test_split.size());
}

TEST(Sha256, KnownVectors) {
  // FIPS 180-4 examples.
  EXPECT_EQ(sha256_hex("abc", 3), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex("", 0), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  const std::string m = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
  EXPECT_EQ(sha256_hex(m.data(), m.size()), "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  const std::string million(1000000, 'a');
  EXPECT_EQ(sha256_hex(million.data(), million.size()),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

// The training domain (domain.hpp): a trained model records the ranges of its training split's inputs, exactly
// the min and max over those points (reference: recomputed here from the dataset and the split); the file keeps
// them bit for bit; a model file without them (written before they were recorded) loads with an unknown domain.
TEST(ModelFile, RecordsTheTrainingDomain) {
  const auto dir = pt::temp_dir("model_domain");
  std::string data_path;
  const Model m = trained_model(dir, &data_path);
  const Dataset d = Dataset::read(data_path, "gun_exit");
  ASSERT_TRUE(m.record.domain.known());
  double lo = 1e9, hi = -1e9, wlo = 1e9, whi = -1e9;
  for (auto i : m.record.train) {
    lo = std::min(lo, d.phase_deg[static_cast<std::size_t>(i)]);
    hi = std::max(hi, d.phase_deg[static_cast<std::size_t>(i)]);
    const auto w = image_rms_widths_px(d.image(d.laser_index[static_cast<std::size_t>(i)]), d.height, d.width);
    wlo = std::min(wlo, w[0]);
    whi = std::max(whi, w[0]);
  }
  EXPECT_EQ(m.record.domain.range[0].min, lo);
  EXPECT_EQ(m.record.domain.range[0].max, hi);
  EXPECT_EQ(m.record.domain.range[4].min, wlo);
  EXPECT_EQ(m.record.domain.range[4].max, whi);
  const std::string p = (dir / "m.h5").string();
  m.save(p);
  const Model l = Model::load(p);
  for (std::size_t k = 0; k < kDomainInputs; ++k) {
    EXPECT_EQ(l.record.domain.range[k].min, m.record.domain.range[k].min) << domain_keys()[k];
    EXPECT_EQ(l.record.domain.range[k].max, m.record.domain.range[k].max) << domain_keys()[k];
  }
  // Inside: a training point's own inputs. Outside: a phase beyond the range, and a much wider image.
  const std::size_t i0 = static_cast<std::size_t>(m.record.train.front());
  const float* img = d.image(d.laser_index[i0]);
  EXPECT_TRUE(outside_domain(l.record.domain, img, d.height, d.width, d.phase_deg[i0], d.solenoid[i0]).empty());
  const auto far = outside_domain(l.record.domain, img, d.height, d.width, hi + 20.0, d.solenoid[i0]);
  ASSERT_EQ(far.size(), 1u);
  EXPECT_EQ(far[0].key, "phase_deg");
  EXPECT_NE(far[0].message().find("outside the training range"), std::string::npos) << far[0].message();
  std::vector<float> flat(static_cast<std::size_t>(d.height * d.width), 1.0f);  // rms width of a uniform frame
  const auto wide = outside_domain(l.record.domain, flat.data(), d.height, d.width, d.phase_deg[i0], d.solenoid[i0]);
  EXPECT_FALSE(wide.empty());
  {
    h5::Handle f = h5::open_file(p, true);
    H5Ldelete(f, "/training/domain", H5P_DEFAULT);
  }
  const Model old = Model::load(p);
  EXPECT_FALSE(old.record.domain.known());
  EXPECT_TRUE(outside_domain(old.record.domain, img, d.height, d.width, hi + 20.0, 1.0).empty());
}

// Impossible predictions (domain.hpp), on the values a surrogate far outside its range gave: 2119 of 2000
// particles transmitted and beta = -2.57 m; a possible beam (alpha may have either sign) is not flagged.
TEST(Guardrails, ImpossiblePredictionsAreNamed) {
  const std::vector<double> bad{2119, 3e-6, 3e-6, -1.0, 2.0, -2.57, 4.0, 4.5};
  const auto f = impossible_outputs(default_output_keys(), bad, 2000);
  ASSERT_EQ(f.size(), 2u);
  EXPECT_EQ(f[0].first, "n_particles");
  EXPECT_NE(f[0].second.find("2000 launched"), std::string::npos) << f[0].second;
  EXPECT_EQ(f[1].first, "beta_x_m");
  const std::vector<double> good{1990, 3e-6, 3e-6, -1.0, 2.0, 2.57, 4.0, 4.5};
  EXPECT_TRUE(impossible_outputs(default_output_keys(), good, 2000).empty());
  const std::vector<double> nan{1990, std::nan(""), 3e-6, -1.0, 2.0, 2.57, 4.0, -0.1};
  EXPECT_EQ(impossible_outputs(default_output_keys(), nan, 0).size(),
            2u);  // the NaN and a negative energy; no launched count: no N check
}
