// SPDX-License-Identifier: GPL-3.0-or-later
// Speed of the CNN surrogate: training throughput (samples/s through forward + backward + optimizer
// step, mini-batches of 32) and inference (predictions/s, batched 256 at a time and one at a time), for the
// default network at the scan's default 64x64 images (input average pool 2, so the convolutions see 32x32) and,
// for comparison, without the input pool (convolutions on 64x64) and on 32x32 images. Threads: OMP_NUM_THREADS
// (the figures in docs/perf/surrogate.md use 2). Weights random (speed does not depend on their values).
//
//   OMP_NUM_THREADS=2 bench_surrogate --benchmark_repetitions=3 --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>
#include <omp.h>

#include <vector>

#include "photoinj/surrogate/model.hpp"
#include "photoinj/surrogate/optimizer.hpp"
#include "photoinj/surrogate/rng.hpp"

namespace {

using namespace photoinj::surrogate;

struct Setup {
  Network<float> net;
  Mat<float> images, scalars, targets;
  Setup(int size, int input_pool, Index batch) : net(make_arch(size, input_pool)) {
    net.initialize(1);
    Rng rng(2);
    images.resize(Index(size) * size, batch);
    scalars.resize(2, batch);
    targets.resize(8, batch);
    for (Index i = 0; i < images.size(); ++i) images.data()[i] = float(rng.uniform(-1, 1));
    for (Index i = 0; i < scalars.size(); ++i) scalars.data()[i] = float(rng.uniform(-1, 1));
    for (Index i = 0; i < targets.size(); ++i) targets.data()[i] = float(rng.normal());
  }
  static Architecture make_arch(int size, int input_pool) {
    PaperNetOptions o;
    o.input_pool = input_pool;
    return paper_architecture(size, size, o);
  }
};

void train_with(benchmark::State& state, const Loss& kind) {
  const int size = int(state.range(0)), pool = int(state.range(1));
  const Index batch = 32;
  Setup s(size, pool, batch);
  Adam<float> opt(s.net.n_params());
  Vec<float> grad;
  for (auto _ : state) {
    const float loss = s.net.loss_gradient(s.images, s.scalars, s.targets, grad, kind);
    opt.step(s.net.params(), grad);
    benchmark::DoNotOptimize(loss);
  }
  state.counters["samples_per_s"] = benchmark::Counter(double(state.iterations() * batch), benchmark::Counter::kIsRate);
  state.counters["threads"] = omp_get_max_threads();
}

void Train(benchmark::State& state) { train_with(state, Loss{}); }

// Huber's loss with the CC2 recipe's delta (examples/training/cc2_ensemble_huber*.toml): its
// per-element loop runs on the 8 x 32 outputs of a batch, next to the convolutions' ~1e8 multiply-adds.
void TrainHuber(benchmark::State& state) { train_with(state, Loss{Loss::Kind::Huber, 0.1}); }

void PredictBatched(benchmark::State& state) {
  const int size = int(state.range(0)), pool = int(state.range(1));
  const Index batch = 256;
  Setup s(size, pool, batch);
  Mat<float> out;
  for (auto _ : state) {
    s.net.predict(s.images, s.scalars, out);
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["predictions_per_s"] =
      benchmark::Counter(double(state.iterations() * batch), benchmark::Counter::kIsRate);
  state.counters["threads"] = omp_get_max_threads();
}

void PredictOneAtATime(benchmark::State& state) {
  // The control-room use: Model::predict of one image and setting (normalization and de-standardization
  // included), as `photoinj predict` and `photoinj compare` call it.
  const int size = int(state.range(0)), pool = int(state.range(1));
  const Normalization n;  // the paper's eight outputs, unit scales
  Model m(Setup::make_arch(size, pool), n);
  m.network().initialize(1);
  std::vector<float> img(std::size_t(size) * size, 0.5f);
  double phase = -10;
  for (auto _ : state) {
    auto p = m.predict(img.data(), phase, 1.0);
    benchmark::DoNotOptimize(p);
    phase += 1e-3;
  }
  state.counters["predictions_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}

void PredictEnsembleBatched(benchmark::State& state) {
  // A deep ensemble of K networks through Model::predict_with_spread (mean and spread), batches of 256: the cost
  // of the uncertainty, about K times one network.
  const int members = int(state.range(0));
  const Index batch = 256;
  const Normalization n;
  Model m(Setup::make_arch(64, 2), n);
  m.network().initialize(1);
  for (int k = 1; k < members; ++k) m.add_member().initialize(static_cast<std::uint64_t>(k + 1));
  std::vector<float> img(64 * 64, 0.5f);
  std::vector<const float*> images(batch, img.data());
  std::vector<double> phase(batch, -10.0), sol(batch, 1.0);
  for (auto _ : state) {
    auto p = m.predict_with_spread(images, phase, sol);
    benchmark::DoNotOptimize(p.data());
  }
  state.counters["predictions_per_s"] =
      benchmark::Counter(double(state.iterations() * batch), benchmark::Counter::kIsRate);
  state.counters["threads"] = omp_get_max_threads();
}

// {image size, input pool}: the default for 64 px images, convolutions at full 64 px, 32 px images.
#define SURROGATE_SIZES ->Args({64, 2})->Args({64, 1})->Args({32, 1})->Unit(benchmark::kMillisecond)->UseRealTime()
BENCHMARK(Train) SURROGATE_SIZES;
BENCHMARK(TrainHuber)->Args({64, 2})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(PredictBatched) SURROGATE_SIZES;
BENCHMARK(PredictOneAtATime) SURROGATE_SIZES;
BENCHMARK(PredictEnsembleBatched)->Arg(1)->Arg(5)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
