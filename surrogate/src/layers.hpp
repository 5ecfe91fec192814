#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// The CNN's layers, each one small value struct in one place: its reading of a LayerSpec (the form stored in model
// files), its output shape and checks, its parameter blocks, forward and backward passes and its ONNX node. They are
// held in a std::variant and dispatched with std::visit, as the beamline's field elements are. Adding a layer: one
// struct here, its LayerKind, and its place in the Layer variant. Private to surrogate/; network.hpp gives the
// activation layout (one sample a column, NCHW order) and the parameter layout ([F, C, k, k] and [out, in]).

#include <Eigen/Core>

#include <algorithm>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "photoinj/common/error.hpp"
#include "photoinj/surrogate/network.hpp"

namespace photoinj::surrogate::layers {

/// Where a layer sits in a network: its input and output shapes, its parameter offsets in the flat vector, and its
/// position (which selects its workspace buffers).
struct Placement {
  Shape in, out;
  Index w_offset = 0, b_offset = 0;
  std::size_t index = 0;
};

/// What shape inference knows besides the input: the network's scalar inputs, whether a concat has joined them
/// already, and the prefix of error messages ("architecture: layer i (kind)").
struct ShapeContext {
  int n_scalars = 0;
  bool concat_seen = false;
  std::string where;
};

/// The dimensions of a layer's weights and bias, and Glorot's fans of the weights.
struct ParamDims {
  std::vector<Index> weights, bias;
  Index fan_in = 0, fan_out = 0;
};

/// One attribute of an ONNX node: an INT (list = false, one value) or INTS.
struct OnnxAttribute {
  std::string name;
  std::vector<std::int64_t> values;
  bool list = true;
};

/// A layer's ONNX node: the operator on the previous output, then (with_params) the layer's ".W" and ".B"
/// initializers, or (with_scalars) the normalized scalar inputs, as further inputs; attributes in order.
struct OnnxNode {
  std::string op;
  bool with_params = false;
  bool with_scalars = false;
  std::vector<OnnxAttribute> attributes;
};

template <class T>
using CRef = Eigen::Ref<const Mat<T>>;
template <class T>
using Workspace = typename Network<T>::Workspace;

namespace detail {
/// floor(a / b) for b > 0.
inline int floor_div(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

inline void require_flat(const Shape& in, const ShapeContext& ctx) {
  if (!in.flat()) throw InputError(ctx.where + ": input " + in.str() + " must be flattened first");
}
}  // namespace detail

/// 2-D convolution, square kernel, zero padding on every side; weights [F, C, k, k] row-major, then a bias per filter.
struct Conv {
  static constexpr LayerKind kind = LayerKind::Conv;
  static constexpr const char* name = "conv";
  int filters = 0, kernel = 0, stride = 1, pad = 0;

  static Conv from_spec(const LayerSpec& l) { return {l.units, l.kernel, l.stride, l.pad}; }
  double n_weights(const Shape& in) const { return double(filters) * in.c * kernel * kernel; }
  Shape shape(const Shape& in, ShapeContext& ctx) const {
    if (filters < 1 || kernel < 1 || stride < 1 || pad < 0)
      throw InputError(ctx.where + ": filters, kernel and stride must be >= 1 and padding >= 0");
    const int hp = in.h + 2 * pad, wp = in.w + 2 * pad;
    if (hp < kernel || wp < kernel)
      throw InputError(ctx.where + ": kernel " + std::to_string(kernel) + " larger than the padded input " + in.str());
    return {filters, (hp - kernel) / stride + 1, (wp - kernel) / stride + 1};
  }
  std::string text() const {
    return std::to_string(filters) + "x" + std::to_string(kernel) + "x" + std::to_string(kernel) + "/s" +
           std::to_string(stride) + "/p" + std::to_string(pad);
  }
  std::optional<ParamDims> params(const Shape& in, const Shape& out) const {
    const Index k = kernel;
    return ParamDims{{out.c, in.c, k, k}, {out.c}, in.c * k * k, out.c * k * k};
  }
  OnnxNode onnx() const {
    return {"Conv",
            true,
            false,
            {{"kernel_shape", {kernel, kernel}},
             {"strides", {stride, stride}},
             {"pads", {pad, pad, pad, pad}},
             {"dilations", {1, 1}},
             {"group", {1}, false}}};
  }

  // im2col of one sample x [H*W x C] (column-major) into col [Ho*Wo x C*k*k], the column of (c, ky, kx) at
  // (c*k + ky)*k + kx, matching the row-major [F, C, k, k] weights.
  template <class T>
  void im2col(const Placement& at, const T* x, Mat<T>& col) const {
    const Shape &in = at.in, &out = at.out;
    const int k = kernel, s = stride, p = pad;
    const Index P = Index(out.h) * out.w;
    col.resize(P, Index(in.c) * k * k);
    for (int c = 0; c < in.c; ++c) {
      const T* src = x + Index(c) * in.h * in.w;
      for (int ky = 0; ky < k; ++ky)
        for (int kx = 0; kx < k; ++kx) {
          T* dst = col.col((Index(c) * k + ky) * k + kx).data();
          // Output columns ox whose input column ix = ox*s - p + kx lies inside the image: [ox0, ox1).
          const int ox0 = std::min(out.w, std::max(0, -detail::floor_div(kx - p, s)));
          const int ox1 = std::max(ox0, std::min(out.w, detail::floor_div(in.w - 1 + p - kx, s) + 1));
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
  template <class T>
  void col2im(const Placement& at, const Mat<T>& dcol, T* dx) const {
    const Shape &in = at.in, &out = at.out;
    const int k = kernel, s = stride, p = pad;
    for (int c = 0; c < in.c; ++c) {
      T* dst = dx + Index(c) * in.h * in.w;
      for (int ky = 0; ky < k; ++ky)
        for (int kx = 0; kx < k; ++kx) {
          const T* src = dcol.col((Index(c) * k + ky) * k + kx).data();
          const int ox0 = std::min(out.w, std::max(0, -detail::floor_div(kx - p, s)));
          const int ox1 = std::max(ox0, std::min(out.w, detail::floor_div(in.w - 1 + p - kx, s) + 1));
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

  template <class T>
  void forward(const Placement& at, const T* prm, const CRef<T>& x, Mat<T>& y, Workspace<T>& ws) const {
    const Index n = x.cols();
    const Index P = Index(at.out.h) * at.out.w, K = Index(at.in.c) * kernel * kernel, F = at.out.c;
    Eigen::Map<const RowMat<T>> W(prm + at.w_offset, F, K);
    Eigen::Map<const Vec<T>> b(prm + at.b_offset, F);
    for (Index i = 0; i < n; ++i) {
      Mat<T>& col = ws.col[at.index];
      im2col(at, x.col(i).data(), col);
      Eigen::Map<Mat<T>> Y(y.col(i).data(), P, F);
      Y.noalias() = col * W.transpose();
      Y.rowwise() += b.transpose();
    }
  }
  template <class T>
  void backward(const Placement& at, const T* prm, const CRef<T>& x, const Mat<T>&, const CRef<T>& dy, Mat<T>* dx, T* g,
                Workspace<T>& ws, T*) const {
    const Index n = x.cols();
    const Index P = Index(at.out.h) * at.out.w, K = Index(at.in.c) * kernel * kernel, F = at.out.c;
    Eigen::Map<const RowMat<T>> W(prm + at.w_offset, F, K);
    Eigen::Map<RowMat<T>> gW(g + at.w_offset, F, K);
    Eigen::Map<Vec<T>> gb(g + at.b_offset, F);
    for (Index i = 0; i < n; ++i) {
      Mat<T>& col = ws.col[at.index];
      im2col(at, x.col(i).data(), col);
      Eigen::Map<const Mat<T>> dY(dy.col(i).data(), P, F);
      gW.noalias() += dY.transpose() * col;
      gb += dY.colwise().sum().transpose();
      if (dx) {
        Mat<T>& dcol = ws.dcol[at.index];
        dcol.noalias() = dY * W;
        dx->col(i).setZero();
        col2im(at, dcol, dx->col(i).data());
      }
    }
  }
};

/// Element-wise tanh.
struct Tanh {
  static constexpr LayerKind kind = LayerKind::Tanh;
  static constexpr const char* name = "tanh";

  static Tanh from_spec(const LayerSpec&) { return {}; }
  double n_weights(const Shape&) const { return 0.0; }
  Shape shape(const Shape& in, ShapeContext&) const { return in; }
  std::string text() const { return {}; }
  std::optional<ParamDims> params(const Shape&, const Shape&) const { return std::nullopt; }
  OnnxNode onnx() const { return {"Tanh", false, false, {}}; }

  template <class T>
  void forward(const Placement&, const T*, const CRef<T>& x, Mat<T>& y, Workspace<T>&) const {
    y.array() = x.array().tanh();
  }
  template <class T>
  void backward(const Placement&, const T*, const CRef<T>&, const Mat<T>& y, const CRef<T>& dy, Mat<T>* dx, T*,
                Workspace<T>&, T*) const {
    if (dx) dx->array() = dy.array() * (T(1) - y.array().square());
  }
};

/// Pooling over k x k windows with stride k (floor at the edges): the maximum (Max) or the mean of each window.
template <bool Max>
struct Pool {
  static constexpr LayerKind kind = Max ? LayerKind::MaxPool : LayerKind::AvgPool;
  static constexpr const char* name = Max ? "maxpool" : "avgpool";
  int size = 0;

  static Pool from_spec(const LayerSpec& l) { return {l.kernel}; }
  double n_weights(const Shape&) const { return 0.0; }
  Shape shape(const Shape& in, ShapeContext& ctx) const {
    if (size < 1) throw InputError(ctx.where + ": pool size must be >= 1");
    if (in.h < size || in.w < size)
      throw InputError(ctx.where + ": pool " + std::to_string(size) + " larger than its input " + in.str());
    return {in.c, in.h / size, in.w / size};
  }
  std::string text() const { return std::to_string(size); }
  std::optional<ParamDims> params(const Shape&, const Shape&) const { return std::nullopt; }
  OnnxNode onnx() const {
    return {Max ? "MaxPool" : "AveragePool", false, false, {{"kernel_shape", {size, size}}, {"strides", {size, size}}}};
  }

  template <class T>
  void forward(const Placement& at, const T*, const CRef<T>& x, Mat<T>& y, Workspace<T>&) const {
    const Shape &in = at.in, &out = at.out;
    const Index n = x.cols();
    const int k = size;
    const bool is_max = Max;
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
  }
  template <class T>
  void backward(const Placement& at, const T*, const CRef<T>& x, const Mat<T>&, const CRef<T>& dy, Mat<T>* dx, T*,
                Workspace<T>&, T*) const {
    if (!dx) return;
    const Shape &in = at.in, &out = at.out;
    const Index n = x.cols();
    dx->setZero();
    const int k = size;
    const bool is_max = Max;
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
  }
};
using MaxPool = Pool<true>;
using AvgPool = Pool<false>;

/// (c, h, w) to a flat vector: the identity on the data (NCHW order).
struct Flatten {
  static constexpr LayerKind kind = LayerKind::Flatten;
  static constexpr const char* name = "flatten";

  static Flatten from_spec(const LayerSpec&) { return {}; }
  double n_weights(const Shape&) const { return 0.0; }
  Shape shape(const Shape& in, ShapeContext&) const { return {static_cast<int>(in.size()), 1, 1}; }
  std::string text() const { return {}; }
  std::optional<ParamDims> params(const Shape&, const Shape&) const { return std::nullopt; }
  OnnxNode onnx() const { return {"Flatten", false, false, {{"axis", {1}, false}}}; }

  template <class T>
  void forward(const Placement&, const T*, const CRef<T>& x, Mat<T>& y, Workspace<T>&) const {
    y = x;
  }
  template <class T>
  void backward(const Placement&, const T*, const CRef<T>&, const Mat<T>&, const CRef<T>& dy, Mat<T>* dx, T*,
                Workspace<T>&, T*) const {
    if (dx) *dx = dy;
  }
};

/// Appends the network's scalar inputs (gun phase, solenoid strength, ...) to the flattened image features.
struct Concat {
  static constexpr LayerKind kind = LayerKind::Concat;
  static constexpr const char* name = "concat";
  int scalars = 0;

  static Concat from_spec(const LayerSpec& l) { return {l.units}; }
  double n_weights(const Shape&) const { return 0.0; }
  Shape shape(const Shape& in, ShapeContext& ctx) const {
    detail::require_flat(in, ctx);
    if (ctx.concat_seen) throw InputError(ctx.where + ": only one concat layer is supported");
    if (scalars != ctx.n_scalars)
      throw InputError(ctx.where + ": joins " + std::to_string(scalars) + " scalars but the network has " +
                       std::to_string(ctx.n_scalars));
    ctx.concat_seen = true;
    return {in.c + scalars, 1, 1};
  }
  std::string text() const { return std::to_string(scalars); }
  std::optional<ParamDims> params(const Shape&, const Shape&) const { return std::nullopt; }
  OnnxNode onnx() const { return {"Concat", false, true, {{"axis", {1}, false}}}; }

  template <class T>
  void forward(const Placement& at, const T*, const CRef<T>& x, Mat<T>& y, Workspace<T>& ws) const {
    const Index n = x.cols();
    y.topRows(at.in.size()) = x;
    y.bottomRows(scalars) = Eigen::Map<const Mat<T>>(ws.scalars, scalars, n);
  }
  template <class T>
  void backward(const Placement& at, const T*, const CRef<T>& x, const Mat<T>&, const CRef<T>& dy, Mat<T>* dx, T*,
                Workspace<T>&, T* dscalars) const {
    const Index n = x.cols();
    if (dx) *dx = dy.topRows(at.in.size());
    if (dscalars) Eigen::Map<Mat<T>>(dscalars, scalars, n) = dy.bottomRows(scalars);
  }
};

/// Fully connected: y = W x + b, weights [out, in] row-major (ONNX Gemm with transB = 1).
struct Dense {
  static constexpr LayerKind kind = LayerKind::Dense;
  static constexpr const char* name = "dense";
  int units = 0;

  static Dense from_spec(const LayerSpec& l) { return {l.units}; }
  double n_weights(const Shape& in) const { return double(units) * double(in.size()); }
  Shape shape(const Shape& in, ShapeContext& ctx) const {
    detail::require_flat(in, ctx);
    if (units < 1) throw InputError(ctx.where + ": units must be >= 1");
    return {units, 1, 1};
  }
  std::string text() const { return std::to_string(units); }
  std::optional<ParamDims> params(const Shape& in, const Shape& out) const {
    return ParamDims{{out.c, in.c}, {out.c}, in.c, out.c};
  }
  OnnxNode onnx() const { return {"Gemm", true, false, {{"transB", {1}, false}}}; }

  template <class T>
  void forward(const Placement& at, const T* prm, const CRef<T>& x, Mat<T>& y, Workspace<T>& ws) const {
    const Index n = x.cols();
    Eigen::Map<const RowMat<T>> W(prm + at.w_offset, at.out.c, at.in.c);
    Eigen::Map<const Vec<T>> b(prm + at.b_offset, at.out.c);
    // One matrix-vector product per sample, through aligned copies: a sample's output then does not depend on the
    // batch it is in (its slice size or its column's address), so predicting a point alone or in any batch gives
    // the same bits. Conv layers are per sample already.
    Vec<T>& xi = ws.vin[at.index];
    Vec<T>& yi = ws.vout[at.index];
    for (Index i = 0; i < n; ++i) {
      xi = x.col(i);
      yi.noalias() = W * xi;
      y.col(i) = yi + b;
    }
  }
  template <class T>
  void backward(const Placement& at, const T* prm, const CRef<T>& x, const Mat<T>&, const CRef<T>& dy, Mat<T>* dx, T* g,
                Workspace<T>&, T*) const {
    Eigen::Map<const RowMat<T>> W(prm + at.w_offset, at.out.c, at.in.c);
    Eigen::Map<RowMat<T>> gW(g + at.w_offset, at.out.c, at.in.c);
    Eigen::Map<Vec<T>> gb(g + at.b_offset, at.out.c);
    gW.noalias() += dy * x.transpose();
    gb += dy.rowwise().sum();
    if (dx) dx->noalias() = W.transpose() * dy;
  }
};

/// Every layer type, in LayerKind order.
using Layer = std::variant<Conv, Tanh, MaxPool, AvgPool, Flatten, Concat, Dense>;

/// The layer a spec describes (the fields its kind uses).
Layer from_spec(const LayerSpec& spec);

}  // namespace photoinj::surrogate::layers
