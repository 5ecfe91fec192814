// SPDX-License-Identifier: GPL-3.0-or-later
// Layers, shape inference, forward and backward passes of the CNN (see network.hpp for the layout and threading).
#include "photoinj/surrogate/network.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "photoinj/common/error.hpp"
#include "photoinj/surrogate/rng.hpp"

namespace photoinj::surrogate {

std::string Shape::str() const {
  std::ostringstream os;
  os << c << "x" << h << "x" << w;
  return os.str();
}

std::string to_string(LayerKind kind) {
  switch (kind) {
    case LayerKind::Conv: return "conv";
    case LayerKind::Tanh: return "tanh";
    case LayerKind::MaxPool: return "maxpool";
    case LayerKind::AvgPool: return "avgpool";
    case LayerKind::Flatten: return "flatten";
    case LayerKind::Concat: return "concat";
    case LayerKind::Dense: return "dense";
  }
  return "?";
}

LayerKind layer_kind_from_string(const std::string& name) {
  for (LayerKind k : {LayerKind::Conv, LayerKind::Tanh, LayerKind::MaxPool, LayerKind::AvgPool, LayerKind::Flatten,
                      LayerKind::Concat, LayerKind::Dense})
    if (to_string(k) == name) return k;
  throw InputError("unknown layer type '" + name + "' (conv, tanh, maxpool, avgpool, flatten, concat, dense)");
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
  if (layers.size() > 1024) throw InputError("architecture: " + std::to_string(layers.size()) + " layers (at most 1024)");
  bool concat_seen = false;
  for (std::size_t i = 0; i < layers.size(); ++i) {
    const LayerSpec& l = layers[i];
    const Shape in = s.back();
    const std::string where = "architecture: layer " + std::to_string(i) + " (" + to_string(l.kind) + ")";
    if (l.units > kMaxParameter || l.kernel > kMaxParameter || l.stride > kMaxParameter || l.pad > kMaxParameter)
      throw InputError(where + ": units, kernel, stride or padding above " + std::to_string(kMaxParameter));
    const double weights = l.kind == LayerKind::Conv    ? double(l.units) * in.c * l.kernel * l.kernel
                           : l.kind == LayerKind::Dense ? double(l.units) * double(in.size())
                                                        : 0.0;
    if (weights > kMaxValues) throw InputError(where + ": more than 2^28 weights");
    Shape out = in;
    switch (l.kind) {
      case LayerKind::Conv: {
        if (l.units < 1 || l.kernel < 1 || l.stride < 1 || l.pad < 0)
          throw InputError(where + ": filters, kernel and stride must be >= 1 and padding >= 0");
        const int hp = in.h + 2 * l.pad, wp = in.w + 2 * l.pad;
        if (hp < l.kernel || wp < l.kernel)
          throw InputError(where + ": kernel " + std::to_string(l.kernel) + " larger than the padded input " +
                           in.str());
        out = {l.units, (hp - l.kernel) / l.stride + 1, (wp - l.kernel) / l.stride + 1};
        break;
      }
      case LayerKind::Tanh: break;
      case LayerKind::MaxPool:
      case LayerKind::AvgPool:
        if (l.kernel < 1) throw InputError(where + ": pool size must be >= 1");
        if (in.h < l.kernel || in.w < l.kernel)
          throw InputError(where + ": pool " + std::to_string(l.kernel) + " larger than its input " + in.str());
        out = {in.c, in.h / l.kernel, in.w / l.kernel};
        break;
      case LayerKind::Flatten: out = {static_cast<int>(in.size()), 1, 1}; break;
      case LayerKind::Concat:
        if (!in.flat()) throw InputError(where + ": input " + in.str() + " must be flattened first");
        if (concat_seen) throw InputError(where + ": only one concat layer is supported");
        if (l.units != n_scalars)
          throw InputError(where + ": joins " + std::to_string(l.units) + " scalars but the network has " +
                           std::to_string(n_scalars));
        concat_seen = true;
        out = {in.c + l.units, 1, 1};
        break;
      case LayerKind::Dense:
        if (!in.flat()) throw InputError(where + ": input " + in.str() + " must be flattened first");
        if (l.units < 1) throw InputError(where + ": units must be >= 1");
        out = {l.units, 1, 1};
        break;
    }
    if (out.c < 1 || out.h < 1 || out.w < 1 || double(out.c) * out.h * out.w > kMaxValues)
      throw InputError(where + ": output shape " + out.str() + " is empty or holds more than 2^28 values");
    s.push_back(out);
  }
  if (n_scalars > 0 && !concat_seen)
    throw InputError("architecture: " + std::to_string(n_scalars) + " scalar inputs but no concat layer");
  return s;
}

std::string Architecture::str() const {
  std::ostringstream os;
  os << "input " << input.str();
  if (n_scalars) os << " + " << n_scalars << " scalars";
  os << ":";
  for (const auto& l : layers) {
    os << ' ' << to_string(l.kind);
    switch (l.kind) {
      case LayerKind::Conv:
        os << l.units << "x" << l.kernel << "x" << l.kernel << "/s" << l.stride << "/p" << l.pad;
        break;
      case LayerKind::MaxPool:
      case LayerKind::AvgPool: os << l.kernel; break;
      case LayerKind::Concat:
      case LayerKind::Dense: os << l.units; break;
      default: break;
    }
  }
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
// Layers

namespace {
/// floor(a / b) for b > 0.
inline int floor_div(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }
}  // namespace

template <class T>
struct Network<T>::LayerImpl {
  using CRef = Eigen::Ref<const Mat<T>>;
  LayerSpec spec;
  Shape in, out;
  Index w_offset = 0, b_offset = 0;
  std::size_t index = 0;  // position in the network (selects this layer's workspace buffers)

  // Conv helpers: im2col of one sample x [H*W x C] (column-major) into col [Ho*Wo x C*k*k], the column of
  // (c, ky, kx) at (c*k + ky)*k + kx, matching the row-major [F, C, k, k] weights.
  void im2col(const T* x, Mat<T>& col) const {
    const int k = spec.kernel, s = spec.stride, p = spec.pad;
    const Index P = Index(out.h) * out.w;
    col.resize(P, Index(in.c) * k * k);
    for (int c = 0; c < in.c; ++c) {
      const T* src = x + Index(c) * in.h * in.w;
      for (int ky = 0; ky < k; ++ky)
        for (int kx = 0; kx < k; ++kx) {
          T* dst = col.col((Index(c) * k + ky) * k + kx).data();
          // Output columns ox whose input column ix = ox*s - p + kx lies inside the image: [ox0, ox1).
          const int ox0 = std::min(out.w, std::max(0, -floor_div(kx - p, s)));
          const int ox1 = std::max(ox0, std::min(out.w, floor_div(in.w - 1 + p - kx, s) + 1));
          for (int oy = 0; oy < out.h; ++oy) {
            const int iy = oy * s - p + ky;
            T* row = dst + Index(oy) * out.w;
            if (iy < 0 || iy >= in.h) {
              std::fill(row, row + out.w, T(0));
              continue;
            }
            const T* srow = src + Index(iy) * in.w + (ox0 * s - p + kx);
            std::fill(row, row + ox0, T(0));
            if (s == 1)
              std::copy(srow, srow + (ox1 - ox0), row + ox0);
            else
              for (int ox = ox0; ox < ox1; ++ox) row[ox] = srow[Index(ox - ox0) * s];
            std::fill(row + ox1, row + out.w, T(0));
          }
        }
    }
  }
  // The adjoint of im2col: accumulates dcol into dx (which the caller zeroes).
  void col2im(const Mat<T>& dcol, T* dx) const {
    const int k = spec.kernel, s = spec.stride, p = spec.pad;
    for (int c = 0; c < in.c; ++c) {
      T* dst = dx + Index(c) * in.h * in.w;
      for (int ky = 0; ky < k; ++ky)
        for (int kx = 0; kx < k; ++kx) {
          const T* src = dcol.col((Index(c) * k + ky) * k + kx).data();
          const int ox0 = std::min(out.w, std::max(0, -floor_div(kx - p, s)));
          const int ox1 = std::max(ox0, std::min(out.w, floor_div(in.w - 1 + p - kx, s) + 1));
          for (int oy = 0; oy < out.h; ++oy) {
            const int iy = oy * s - p + ky;
            if (iy < 0 || iy >= in.h) continue;
            const T* row = src + Index(oy) * out.w;
            T* drow = dst + Index(iy) * in.w + (ox0 * s - p + kx);
            for (int ox = ox0; ox < ox1; ++ox) drow[Index(ox - ox0) * s] += row[ox];
          }
        }
    }
  }

  void forward(const T* prm, const CRef& x, Mat<T>& y, Workspace& ws) const {
    const Index n = x.cols();
    y.resize(out.size(), n);
    switch (spec.kind) {
      case LayerKind::Conv: {
        const Index P = Index(out.h) * out.w, K = Index(in.c) * spec.kernel * spec.kernel, F = out.c;
        Eigen::Map<const RowMat<T>> W(prm + w_offset, F, K);
        Eigen::Map<const Vec<T>> b(prm + b_offset, F);
        for (Index i = 0; i < n; ++i) {
          Mat<T>& col = ws.col[index];
          im2col(x.col(i).data(), col);
          Eigen::Map<Mat<T>> Y(y.col(i).data(), P, F);
          Y.noalias() = col * W.transpose();
          Y.rowwise() += b.transpose();
        }
        break;
      }
      case LayerKind::Tanh: y.array() = x.array().tanh(); break;
      case LayerKind::MaxPool:
      case LayerKind::AvgPool: {
        const int k = spec.kernel;
        const bool is_max = spec.kind == LayerKind::MaxPool;
        const T inv = T(1) / T(k * k);
        for (Index i = 0; i < n; ++i)
          for (int c = 0; c < in.c; ++c) {
            const T* src = x.col(i).data() + Index(c) * in.h * in.w;
            T* dst = y.col(i).data() + Index(c) * out.h * out.w;
            for (int oy = 0; oy < out.h; ++oy) {
              T* drow = dst + Index(oy) * out.w;
              if (k == 2) {  // the common case, unrolled
                const T* r0 = src + Index(2 * oy) * in.w;
                const T* r1 = r0 + in.w;
                for (int ox = 0; ox < out.w; ++ox) {
                  const T a = r0[2 * ox], b = r0[2 * ox + 1], c2 = r1[2 * ox], d = r1[2 * ox + 1];
                  drow[ox] = is_max ? std::max(std::max(a, b), std::max(c2, d)) : ((a + b) + (c2 + d)) * inv;
                }
                continue;
              }
              for (int ox = 0; ox < out.w; ++ox) {
                T acc = is_max ? src[Index(oy * k) * in.w + ox * k] : T(0);
                for (int dy = 0; dy < k; ++dy)
                  for (int dx = 0; dx < k; ++dx) {
                    const T v = src[Index(oy * k + dy) * in.w + ox * k + dx];
                    acc = is_max ? std::max(acc, v) : acc + v;
                  }
                drow[ox] = is_max ? acc : acc * inv;
              }
            }
          }
        break;
      }
      case LayerKind::Flatten: y = x; break;
      case LayerKind::Concat:
        y.topRows(in.size()) = x;
        y.bottomRows(spec.units) = Eigen::Map<const Mat<T>>(ws.scalars, spec.units, n);
        break;
      case LayerKind::Dense: {
        Eigen::Map<const RowMat<T>> W(prm + w_offset, out.c, in.c);
        Eigen::Map<const Vec<T>> b(prm + b_offset, out.c);
        // One matrix-vector product per sample, through aligned copies: a sample's output then does not depend on
        // the batch it is in (its slice size or its column's address), so predicting a point alone or in any
        // batch gives the same bits. Conv layers are per sample already.
        Vec<T>& xi = ws.vin[index];
        Vec<T>& yi = ws.vout[index];
        for (Index i = 0; i < n; ++i) {
          xi = x.col(i);
          yi.noalias() = W * xi;
          y.col(i) = yi + b;
        }
        break;
      }
    }
  }

  // dy: gradient of the output; dx (may be null): gradient of the input, overwritten; g: parameter gradient, added.
  void backward(const T* prm, const CRef& x, const Mat<T>& y, const CRef& dy, Mat<T>* dx, T* g, Workspace& ws,
                T* dscalars) const {
    const Index n = x.cols();
    if (dx) dx->resize(in.size(), n);
    switch (spec.kind) {
      case LayerKind::Conv: {
        const Index P = Index(out.h) * out.w, K = Index(in.c) * spec.kernel * spec.kernel, F = out.c;
        Eigen::Map<const RowMat<T>> W(prm + w_offset, F, K);
        Eigen::Map<RowMat<T>> gW(g + w_offset, F, K);
        Eigen::Map<Vec<T>> gb(g + b_offset, F);
        for (Index i = 0; i < n; ++i) {
          Mat<T>& col = ws.col[index];
          im2col(x.col(i).data(), col);
          Eigen::Map<const Mat<T>> dY(dy.col(i).data(), P, F);
          gW.noalias() += dY.transpose() * col;
          gb += dY.colwise().sum().transpose();
          if (dx) {
            Mat<T>& dcol = ws.dcol[index];
            dcol.noalias() = dY * W;
            dx->col(i).setZero();
            col2im(dcol, dx->col(i).data());
          }
        }
        break;
      }
      case LayerKind::Tanh:
        if (dx) dx->array() = dy.array() * (T(1) - y.array().square());
        break;
      case LayerKind::MaxPool:
      case LayerKind::AvgPool: {
        if (!dx) break;
        dx->setZero();
        const int k = spec.kernel;
        const bool is_max = spec.kind == LayerKind::MaxPool;
        const T inv = T(1) / T(k * k);
        for (Index i = 0; i < n; ++i)
          for (int c = 0; c < in.c; ++c) {
            const Index in_off = Index(c) * in.h * in.w, out_off = Index(c) * out.h * out.w;
            const T* src = x.col(i).data() + in_off;
            const T* gout = dy.col(i).data() + out_off;
            T* gin = dx->col(i).data() + in_off;
            for (int oy = 0; oy < out.h; ++oy)
              for (int ox = 0; ox < out.w; ++ox) {
                const T go = gout[Index(oy) * out.w + ox];
                if (is_max) {
                  // The gradient goes to the first maximum in window order, the element forward() selected.
                  Index best = Index(oy * k) * in.w + ox * k;
                  for (int ddy = 0; ddy < k; ++ddy)
                    for (int ddx = 0; ddx < k; ++ddx) {
                      const Index j = Index(oy * k + ddy) * in.w + ox * k + ddx;
                      if (src[j] > src[best]) best = j;
                    }
                  gin[best] += go;
                } else {
                  for (int ddy = 0; ddy < k; ++ddy)
                    for (int ddx = 0; ddx < k; ++ddx) gin[Index(oy * k + ddy) * in.w + ox * k + ddx] += go * inv;
                }
              }
          }
        break;
      }
      case LayerKind::Flatten:
        if (dx) *dx = dy;
        break;
      case LayerKind::Concat:
        if (dx) *dx = dy.topRows(in.size());
        if (dscalars) Eigen::Map<Mat<T>>(dscalars, spec.units, n) = dy.bottomRows(spec.units);
        break;
      case LayerKind::Dense: {
        Eigen::Map<const RowMat<T>> W(prm + w_offset, out.c, in.c);
        Eigen::Map<RowMat<T>> gW(g + w_offset, out.c, in.c);
        Eigen::Map<Vec<T>> gb(g + b_offset, out.c);
        gW.noalias() += dy * x.transpose();
        gb += dy.rowwise().sum();
        if (dx) dx->noalias() = W.transpose() * dy;
        break;
      }
    }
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
    impl->spec = arch_.layers[i];
    impl->index = i;
    impl->in = shapes_[i];
    impl->out = shapes_[i + 1];
    const LayerSpec& l = impl->spec;
    if (l.kind == LayerKind::Conv || l.kind == LayerKind::Dense) {
      ParamBlock w, b;
      w.layer = b.layer = static_cast<int>(i);
      b.bias = true;
      if (l.kind == LayerKind::Conv) {
        const Index k = l.kernel;
        w.dims = {impl->out.c, impl->in.c, k, k};
        w.fan_in = impl->in.c * k * k;
        w.fan_out = impl->out.c * k * k;
        b.dims = {impl->out.c};
      } else {
        w.dims = {impl->out.c, impl->in.c};
        w.fan_in = impl->in.c;
        w.fan_out = impl->out.c;
        b.dims = {impl->out.c};
      }
      w.size = 1;
      for (Index d : w.dims) w.size *= d;
      b.size = b.dims[0];
      w.offset = offset;
      offset += w.size;
      b.offset = offset;
      offset += b.size;
      impl->w_offset = w.offset;
      impl->b_offset = b.offset;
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
  if (!parallel) {
    auto ws = acquire();
    for (Index s = 0; s < n_slices; ++s) run(s, *ws);
    release(std::move(ws));
  } else {
#pragma omp parallel
    {
      auto ws = acquire();
#pragma omp for schedule(dynamic, 1)
      for (Index s = 0; s < n_slices; ++s) run(s, *ws);
      release(std::move(ws));
    }
  }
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
