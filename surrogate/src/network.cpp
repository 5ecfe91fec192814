// SPDX-License-Identifier: GPL-3.0-or-later
// Layers, shape inference, forward and backward passes of the CNN (see network.hpp for the layout and threading).
#include "photoinj/surrogate/network.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>
#include <utility>
#include <variant>

#include "layers.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/surrogate/rng.hpp"

namespace photoinj::surrogate {

std::string Shape::str() const {
  std::ostringstream os;
  os << c << "x" << h << "x" << w;
  return os.str();
}

namespace layers {
namespace {
template <std::size_t I = 0>
Layer from_spec_at(const LayerSpec& spec) {
  if constexpr (I == std::variant_size_v<Layer>) {
    throw Error("layer kind " + std::to_string(static_cast<int>(spec.kind)) + " is no layer type");
  } else {
    using L = std::variant_alternative_t<I, Layer>;
    if (spec.kind == L::kind) return L::from_spec(spec);
    return from_spec_at<I + 1>(spec);
  }
}
}  // namespace

Layer from_spec(const LayerSpec& spec) { return from_spec_at(spec); }
}  // namespace layers

namespace {
/// The name of each layer type, in the variant's order.
template <std::size_t... I>
std::vector<std::pair<LayerKind, const char*>> layer_names(std::index_sequence<I...>) {
  return {{std::variant_alternative_t<I, layers::Layer>::kind, std::variant_alternative_t<I, layers::Layer>::name}...};
}
const std::vector<std::pair<LayerKind, const char*>>& layer_names() {
  static const auto names = layer_names(std::make_index_sequence<std::variant_size_v<layers::Layer>>{});
  return names;
}
}  // namespace

std::string to_string(LayerKind kind) {
  for (const auto& [k, name] : layer_names())
    if (k == kind) return name;
  return "?";
}

LayerKind layer_kind_from_string(const std::string& name) {
  std::string known;
  for (const auto& [k, n] : layer_names()) {
    if (n == name) return k;
    known += (known.empty() ? "" : ", ") + std::string(n);
  }
  throw InputError("unknown layer type '" + name + "' (" + known + ")");
}

std::vector<Shape> Architecture::shapes() const {
  // Bounds before any arithmetic (an architecture may come from a damaged file): every size stays far below the
  // range of int, and no layer holds more than kMaxValues values or weights.
  constexpr double kMaxValues = double(1 << 28);
  constexpr int kMaxParameter = 1 << 16;
  std::vector<Shape> s{input};
  if (input.c < 1 || input.h < 1 || input.w < 1 || input.c > kMaxParameter || input.h > kMaxParameter ||
      input.w > kMaxParameter || double(input.c) * input.h * input.w > kMaxValues)
    throw InputError("architecture: input shape " + input.str() + " is empty or too large");
  if (layers.size() > 1024)
    throw InputError("architecture: " + std::to_string(layers.size()) + " layers (at most 1024)");
  layers::ShapeContext ctx;
  ctx.n_scalars = n_scalars;
  for (std::size_t i = 0; i < layers.size(); ++i) {
    const LayerSpec& l = layers[i];
    const Shape in = s.back();
    const std::string where = "architecture: layer " + std::to_string(i) + " (" + to_string(l.kind) + ")";
    if (l.units > kMaxParameter || l.kernel > kMaxParameter || l.stride > kMaxParameter || l.pad > kMaxParameter)
      throw InputError(where + ": units, kernel, stride or padding above " + std::to_string(kMaxParameter));
    const layers::Layer layer = layers::from_spec(l);
    const double weights = std::visit([&](const auto& x) { return x.n_weights(in); }, layer);
    if (weights > kMaxValues) throw InputError(where + ": more than 2^28 weights");
    ctx.where = where;
    const Shape out = std::visit([&](const auto& x) { return x.shape(in, ctx); }, layer);
    if (out.c < 1 || out.h < 1 || out.w < 1 || double(out.c) * out.h * out.w > kMaxValues)
      throw InputError(where + ": output shape " + out.str() + " is empty or holds more than 2^28 values");
    s.push_back(out);
  }
  if (n_scalars > 0 && !ctx.concat_seen)
    throw InputError("architecture: " + std::to_string(n_scalars) + " scalar inputs but no concat layer");
  return s;
}

std::string Architecture::str() const {
  std::ostringstream os;
  os << "input " << input.str();
  if (n_scalars) os << " + " << n_scalars << " scalars";
  os << ":";
  for (const auto& l : layers)
    std::visit([&](const auto& x) { os << ' ' << x.name << x.text(); }, layers::from_spec(l));
  return os.str();
}

Architecture paper_architecture(int image_h, int image_w, const PaperNetOptions& o) {
  Architecture a;
  a.input = {1, image_h, image_w};
  a.n_scalars = o.n_scalars;
  if (o.conv_filters.size() != o.conv_kernels.size() || o.conv_filters.size() != o.conv_strides.size())
    throw InputError("architecture: conv_filters, conv_kernels and conv_strides must have the same length");
  if (o.input_pool > 1) a.layers.push_back(LayerSpec::avg_pool(o.input_pool));
  for (std::size_t i = 0; i < o.conv_filters.size(); ++i) {
    const int k = o.conv_kernels[i];
    a.layers.push_back(LayerSpec::conv(o.conv_filters[i], k, o.conv_strides[i], o.same_padding ? k / 2 : 0));
    a.layers.push_back(LayerSpec::tanh());
    if (o.pool == LayerKind::MaxPool) a.layers.push_back(LayerSpec::max_pool(2));
    if (o.pool == LayerKind::AvgPool) a.layers.push_back(LayerSpec::avg_pool(2));
  }
  a.layers.push_back(LayerSpec::flatten());
  if (o.n_scalars > 0) a.layers.push_back(LayerSpec::concat(o.n_scalars));
  for (int units : o.dense) {
    a.layers.push_back(LayerSpec::dense(units));
    a.layers.push_back(LayerSpec::tanh());
  }
  a.layers.push_back(LayerSpec::dense(o.n_outputs));
  a.shapes();  // validate
  return a;
}

// ---------------------------------------------------------------------------------------------------------------
// Layers (layers.hpp): each pass resizes the output, then the layer's own type does the work.

template <class T>
struct Network<T>::LayerImpl {
  using CRef = Eigen::Ref<const Mat<T>>;
  layers::Layer layer;
  layers::Placement at;

  void forward(const T* prm, const CRef& x, Mat<T>& y, Workspace& ws) const {
    y.resize(at.out.size(), x.cols());
    std::visit([&](const auto& l) { l.template forward<T>(at, prm, x, y, ws); }, layer);
  }
  // dy: gradient of the output; dx (may be null): gradient of the input, overwritten; g: parameter gradient, added.
  void backward(const T* prm, const CRef& x, const Mat<T>& y, const CRef& dy, Mat<T>* dx, T* g, Workspace& ws,
                T* dscalars) const {
    if (dx) dx->resize(at.in.size(), x.cols());
    std::visit([&](const auto& l) { l.template backward<T>(at, prm, x, y, dy, dx, g, ws, dscalars); }, layer);
  }
};

// ---------------------------------------------------------------------------------------------------------------
// Network

template <class T>
struct Network<T>::WorkspacePool {
  std::mutex mutex;
  std::vector<std::unique_ptr<Workspace>> free;
  std::vector<std::unique_ptr<Mat<T>>> free_grads;  // per-slice gradient buffers of loss_gradient
};

template <class T>
std::unique_ptr<typename Network<T>::Workspace> Network<T>::acquire() const {
  std::lock_guard<std::mutex> lock(pool_->mutex);
  if (pool_->free.empty()) return std::make_unique<Workspace>();
  auto ws = std::move(pool_->free.back());
  pool_->free.pop_back();
  return ws;
}

template <class T>
void Network<T>::release(std::unique_ptr<Workspace> ws) const {
  std::lock_guard<std::mutex> lock(pool_->mutex);
  pool_->free.push_back(std::move(ws));
}

template <class T>
Network<T>::Network(Architecture arch) : arch_(std::move(arch)), pool_(std::make_shared<WorkspacePool>()) {
  shapes_ = arch_.shapes();
  Index offset = 0;
  for (std::size_t i = 0; i < arch_.layers.size(); ++i) {
    auto impl = std::make_shared<LayerImpl>();
    impl->layer = layers::from_spec(arch_.layers[i]);
    impl->at.index = i;
    impl->at.in = shapes_[i];
    impl->at.out = shapes_[i + 1];
    const std::optional<layers::ParamDims> dims =
        std::visit([&](const auto& l) { return l.params(impl->at.in, impl->at.out); }, impl->layer);
    if (dims) {
      ParamBlock w, b;
      w.layer = b.layer = static_cast<int>(i);
      b.bias = true;
      w.dims = dims->weights;
      w.fan_in = dims->fan_in;
      w.fan_out = dims->fan_out;
      b.dims = dims->bias;
      w.size = 1;
      for (Index d : w.dims) w.size *= d;
      b.size = b.dims[0];
      w.offset = offset;
      offset += w.size;
      b.offset = offset;
      offset += b.size;
      impl->at.w_offset = w.offset;
      impl->at.b_offset = b.offset;
      blocks_.push_back(w);
      blocks_.push_back(b);
    }
    layers_.push_back(std::move(impl));
  }
  params_ = Vec<T>::Zero(offset);
}

template <class T>
Network<T>::~Network() = default;
// A copy gets its own (empty) workspace pool.
template <class T>
Network<T>::Network(const Network& o)
    : arch_(o.arch_),
      shapes_(o.shapes_),
      blocks_(o.blocks_),
      layers_(o.layers_),
      params_(o.params_),
      pool_(std::make_shared<WorkspacePool>()) {}
template <class T>
Network<T>& Network<T>::operator=(const Network& o) {
  if (this != &o) *this = Network(o);
  return *this;
}
template <class T>
Network<T>::Network(Network&&) noexcept = default;
template <class T>
Network<T>& Network<T>::operator=(Network&&) noexcept = default;

template <class T>
void Network<T>::initialize(std::uint64_t seed, double bias_sigma) {
  Rng rng(seed, /*stream=*/1);
  for (const ParamBlock& b : blocks_) {
    if (b.bias) {
      for (Index j = 0; j < b.size; ++j) params_[b.offset + j] = static_cast<T>(bias_sigma * rng.normal());
    } else {
      const double limit = std::sqrt(6.0 / static_cast<double>(b.fan_in + b.fan_out));
      for (Index j = 0; j < b.size; ++j) params_[b.offset + j] = static_cast<T>(rng.uniform(-limit, limit));
    }
  }
}

template <class T>
std::unique_ptr<typename Network<T>::Workspace> Network<T>::make_workspace() const {
  return std::make_unique<Workspace>();
}

template <class T>
const Mat<T>& Network<T>::forward(const T* images, const T* scalars, Index n, Workspace& ws) const {
  ws.images = images;
  ws.scalars = scalars;
  ws.n = n;
  ws.act.resize(layers_.size());
  ws.col.resize(layers_.size());
  ws.dcol.resize(layers_.size());
  ws.vin.resize(layers_.size());
  ws.vout.resize(layers_.size());
  Eigen::Map<const Mat<T>> x0(images, input_size(), n);
  const T* p = params_.data();
  for (std::size_t i = 0; i < layers_.size(); ++i) {
    if (i == 0)
      layers_[i]->forward(p, x0, ws.act[i], ws);
    else
      layers_[i]->forward(p, ws.act[i - 1], ws.act[i], ws);
  }
  return ws.act.back();
}

template <class T>
void Network<T>::backward(const T* dout, Workspace& ws, T* grad, T* dimages, T* dscalars) const {
  const Index n = ws.n;
  const T* p = params_.data();
  Eigen::Map<const Mat<T>> x0(ws.images, input_size(), n);
  const std::size_t L = layers_.size();
  ws.grad.resize(L + 1);
  ws.grad[L] = Eigen::Map<const Mat<T>>(dout, n_outputs(), n);
  for (std::size_t ii = L; ii-- > 0;) {
    const bool need_dx = ii > 0 || dimages != nullptr;
    Mat<T>* dx = need_dx ? &ws.grad[ii] : nullptr;
    if (ii == 0)
      layers_[ii]->backward(p, x0, ws.act[ii], ws.grad[ii + 1], dx, grad, ws, dscalars);
    else
      layers_[ii]->backward(p, ws.act[ii - 1], ws.act[ii], ws.grad[ii + 1], dx, grad, ws, dscalars);
  }
  if (dimages) Eigen::Map<Mat<T>>(dimages, input_size(), n) = ws.grad[0];
}

namespace {
Index n_slices_of(Index total, Index slice) { return (total + slice - 1) / slice; }
}  // namespace

template <class T>
template <class Run>
void Network<T>::for_each_slice(Index n_slices, const Run& run) const {
  if (n_slices <= 1 || omp_get_max_threads() == 1 || omp_in_parallel()) {
    auto ws = acquire();
    for (Index s = 0; s < n_slices; ++s) run(s, *ws);
    release(std::move(ws));
    return;
  }
#pragma omp parallel
  {
    auto ws = acquire();
#pragma omp for schedule(dynamic, 1)
    for (Index s = 0; s < n_slices; ++s) run(s, *ws);
    release(std::move(ws));
  }
}

template <class T>
void Network<T>::predict(const Mat<T>& images, const Mat<T>& scalars, Mat<T>& out) const {
  const Index B = images.cols();
  if (images.rows() != input_size() || (n_scalars() > 0 && (scalars.rows() != n_scalars() || scalars.cols() != B)))
    throw Error("Network::predict: input shapes do not match the architecture");
  out.resize(n_outputs(), B);
  const Index S = kPredictSlice, n_slices = n_slices_of(B, S);
  auto run = [&](Index s, Workspace& ws) {
    const Index i0 = s * S, n = std::min(S, B - i0);
    const T* sc = n_scalars() > 0 ? scalars.data() + i0 * n_scalars() : nullptr;
    out.middleCols(i0, n) = forward(images.data() + i0 * input_size(), sc, n, ws);
  };
  for_each_slice(n_slices, run);
}

template <class T>
std::size_t Network<T>::head_layer() const {
  for (std::size_t i = 0; i < layers_.size(); ++i)
    if (std::holds_alternative<layers::Concat>(layers_[i]->layer)) return i;
  return layers_.size();
}

template <class T>
const Mat<T>& Network<T>::run_layers(std::size_t first, std::size_t last, const Eigen::Ref<const Mat<T>>& x,
                                     Workspace& ws) const {
  ws.act.resize(layers_.size());
  ws.col.resize(layers_.size());
  ws.dcol.resize(layers_.size());
  ws.vin.resize(layers_.size());
  ws.vout.resize(layers_.size());
  const T* p = params_.data();
  for (std::size_t i = first; i < last; ++i) {
    if (i == first)
      layers_[i]->forward(p, x, ws.act[i], ws);
    else
      layers_[i]->forward(p, ws.act[i - 1], ws.act[i], ws);
  }
  return ws.act[last - 1];
}

template <class T>
Mat<T> Network<T>::image_features(const T* image) const {
  Mat<T> features = Eigen::Map<const Mat<T>>(image, input_size(), 1);
  const std::size_t head = head_layer();
  if (head == 0) return features;
  auto ws = acquire();
  ws->n = 1;
  ws->images = image;
  ws->scalars = nullptr;
  features = run_layers(0, head, features, *ws);
  release(std::move(ws));
  return features;
}

template <class T>
void Network<T>::predict_from_features(const Mat<T>& features, const Mat<T>& scalars, Mat<T>& out) const {
  const Index B = scalars.cols();
  const std::size_t head = head_layer();
  if (n_scalars() > 0 && scalars.rows() != n_scalars())
    throw Error("Network::predict_from_features: scalar shapes do not match the architecture");
  if (features.cols() != 1 || features.rows() != shapes_[head].size())
    throw Error("Network::predict_from_features: the features are not this network's image features");
  out.resize(n_outputs(), B);
  if (B == 0) return;
  if (head == layers_.size()) {  // no scalars: one output for all
    for (Index b = 0; b < B; ++b) out.col(b) = features;
    return;
  }
  const Index S = kPredictSlice, n_slices = n_slices_of(B, S);
  auto run = [&](Index s, Workspace& ws) {
    const Index i0 = s * S, n = std::min(S, B - i0);
    ws.n = n;
    ws.scalars = scalars.data() + i0 * n_scalars();
    const Mat<T> x = features.replicate(1, n);
    out.middleCols(i0, n) = run_layers(head, layers_.size(), x, ws);
  };
  for_each_slice(n_slices, run);
}

template <class T>
void Network<T>::predict_shared_image(const T* image, const Mat<T>& scalars, Mat<T>& out) const {
  predict_from_features(image_features(image), scalars, out);
}

namespace {
// Sum of Huber's rho over the elements of r (Loss): r^2 inside delta, 2 delta |r| - delta^2 outside.
template <class T>
T huber_sum(const Mat<T>& r, T delta) {
  T s = 0;
  for (Index k = 0; k < r.size(); ++k) {
    const T a = std::abs(r.data()[k]);
    s += a <= delta ? a * a : T(2) * delta * a - delta * delta;
  }
  return s;
}
// d rho / d r, scaled: 2 r inside delta, 2 delta sign(r) outside, times `scale`; in place.
template <class T>
void huber_derivative(Mat<T>& r, T delta, T scale) {
  for (Index k = 0; k < r.size(); ++k) {
    T& v = r.data()[k];
    v = scale * (std::abs(v) <= delta ? T(2) * v : T(2) * delta * (v > 0 ? T(1) : T(-1)));
  }
}
template <class T>
T loss_sum(const Mat<T>& r, const Loss& kind) {
  return kind.kind == Loss::Kind::Huber ? huber_sum(r, T(kind.huber_delta)) : r.squaredNorm();
}
}  // namespace

template <class T>
T Network<T>::loss_gradient(const Mat<T>& images, const Mat<T>& scalars, const Mat<T>& targets, Vec<T>& grad,
                            const Loss& kind) const {
  const Index B = images.cols(), K = n_outputs();
  if (images.rows() != input_size() || targets.rows() != K || targets.cols() != B ||
      (n_scalars() > 0 && (scalars.rows() != n_scalars() || scalars.cols() != B)))
    throw Error("Network::loss_gradient: input shapes do not match the architecture");
  const Index S = kTrainSlice, n_slices = n_slices_of(B, S), P = n_params();
  // One gradient column and one loss sum per slice; summed below in slice order, so the result does not depend on
  // which thread computed which slice.
  std::unique_ptr<Mat<T>> G_owner;
  {
    std::lock_guard<std::mutex> lock(pool_->mutex);
    if (!pool_->free_grads.empty()) {
      G_owner = std::move(pool_->free_grads.back());
      pool_->free_grads.pop_back();
    }
  }
  if (!G_owner) G_owner = std::make_unique<Mat<T>>();
  Mat<T>& G = *G_owner;
  G.resize(P, n_slices);
  std::vector<T> sums(static_cast<std::size_t>(n_slices));
  const T scale = T(2) / T(B * K);
  auto run = [&](Index s, Workspace& ws) {
    const Index i0 = s * S, n = std::min(S, B - i0);
    const T* sc = n_scalars() > 0 ? scalars.data() + i0 * n_scalars() : nullptr;
    const Mat<T>& y = forward(images.data() + i0 * input_size(), sc, n, ws);
    Mat<T> diff = y - targets.middleCols(i0, n);
    sums[static_cast<std::size_t>(s)] = loss_sum(diff, kind);
    if (kind.kind == Loss::Kind::Huber)
      huber_derivative(diff, T(kind.huber_delta), T(1) / T(B * K));
    else
      diff *= scale;
    G.col(s).setZero();
    backward(diff.data(), ws, G.col(s).data());
  };
  const bool parallel = n_slices > 1 && omp_get_max_threads() > 1 && !omp_in_parallel();
  for_each_slice(n_slices, run);
  grad.resize(P);
  // Fixed-order reduction over slices; parallel over parameter blocks, which does not change any element's sum.
  const Index chunk = 4096, n_chunks = n_slices_of(P, chunk);
#pragma omp parallel for schedule(static) if (parallel && P > 4 * chunk)
  for (Index c = 0; c < n_chunks; ++c) {
    const Index r0 = c * chunk, nr = std::min(chunk, P - r0);
    grad.segment(r0, nr) = G.col(0).segment(r0, nr);
    for (Index s = 1; s < n_slices; ++s) grad.segment(r0, nr) += G.col(s).segment(r0, nr);
  }
  {
    std::lock_guard<std::mutex> lock(pool_->mutex);
    pool_->free_grads.push_back(std::move(G_owner));
  }
  T total = 0;
  for (T v : sums) total += v;
  return total / T(B * K);
}

template <class T>
T Network<T>::loss(const Mat<T>& images, const Mat<T>& scalars, const Mat<T>& targets, const Loss& kind) const {
  Mat<T> out;
  predict(images, scalars, out);
  // Column by column in order: the same sum for any thread count.
  T total = 0;
  for (Index j = 0; j < out.cols(); ++j) total += loss_sum(Mat<T>(out.col(j) - targets.col(j)), kind);
  return total / T(out.size());
}

template class Network<float>;
template class Network<double>;

}  // namespace photoinj::surrogate
