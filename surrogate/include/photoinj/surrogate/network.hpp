#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// The CNN of Edelen et al. (IPAC 2017 / NAPAC 2016, "First steps toward incorporating image based diagnostics into
// particle accelerator control systems using CNNs"), written on Eigen: a sequence of layers (Conv2D, Tanh, max and
// average pooling, Flatten, Concat, Dense) whose image branch is joined by Concat with scalar inputs (gun phase and
// solenoid strength) that bypass the convolutions, as in the paper's Figure 3.
//
// Layout. One sample's activation of shape (c, h, w) is a column of c*h*w numbers, channel slowest and x fastest
// (index c*h*w + y*w + x): exactly ONNX's NCHW order, so Flatten is the identity on the data and a dataset image
// [H, W] (row-major) is already a one-channel column. A batch is a matrix with one column per sample.
//
// Parameters live in one flat vector. Conv weights are [F, C, k, k] and Dense weights [out, in], both row-major
// (the layouts of ONNX Conv and of Gemm with transB = 1), each followed by its bias.
//
// Threads and determinism. A batch is cut into slices of a fixed number of samples (never a function of the
// thread count); OpenMP threads take whole slices; each slice's gradient goes to its own buffer and the buffers
// are summed in slice order. The result is therefore bitwise identical for any number of threads. Eigen's own
// matrix products run single-threaded inside these regions.

#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace photoinj::surrogate {

using Index = Eigen::Index;
template <class T>
using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
template <class T>
using Vec = Eigen::Matrix<T, Eigen::Dynamic, 1>;
template <class T>
using RowMat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Shape of one sample's activation: channels x height x width; a flat vector of n is (n, 1, 1).
struct Shape {
  int c = 0, h = 0, w = 0;
  Index size() const { return Index(c) * h * w; }
  bool flat() const { return h == 1 && w == 1; }
  bool operator==(const Shape&) const = default;
  std::string str() const;
};

enum class LayerKind { Conv, Tanh, MaxPool, AvgPool, Flatten, Concat, Dense };
std::string to_string(LayerKind kind);
/// "conv", "tanh", "maxpool", "avgpool", "flatten", "concat", "dense"; throws InputError otherwise.
LayerKind layer_kind_from_string(const std::string& name);

/// One layer of an architecture; only the fields that its kind uses are meaningful.
struct LayerSpec {
  LayerKind kind = LayerKind::Tanh;
  int units = 0;   ///< Conv: filters; Dense: neurons; Concat: number of scalar inputs appended after the image part
  int kernel = 0;  ///< Conv: kernel size (square); MaxPool/AvgPool: window, equal to the stride (floor at edges)
  int stride = 1;  ///< Conv stride
  int pad = 0;     ///< Conv zero padding on every side

  static LayerSpec conv(int filters, int kernel, int stride = 1, int pad = 0) {
    return {LayerKind::Conv, filters, kernel, stride, pad};
  }
  static LayerSpec tanh() { return {LayerKind::Tanh}; }
  static LayerSpec max_pool(int size) { return {LayerKind::MaxPool, 0, size}; }
  static LayerSpec avg_pool(int size) { return {LayerKind::AvgPool, 0, size}; }
  static LayerSpec flatten() { return {LayerKind::Flatten}; }
  static LayerSpec concat(int scalars) { return {LayerKind::Concat, scalars}; }
  static LayerSpec dense(int units) { return {LayerKind::Dense, units}; }
  bool operator==(const LayerSpec&) const = default;
};

/// The network's input shape and layer sequence.
struct Architecture {
  Shape input{1, 0, 0};  ///< the image (one channel, H x W, as stored in a dataset's /images)
  int n_scalars = 0;     ///< scalar inputs, joined by the Concat layer (0 when there is none)
  std::vector<LayerSpec> layers;

  /// Shape after each layer (shapes()[0] is the input, shapes()[i+1] the output of layer i). Throws InputError for
  /// an inconsistent sequence (a kernel larger than its input, Dense or Concat on an unflattened input, ...).
  std::vector<Shape> shapes() const;
  Index n_outputs() const { return shapes().back().size(); }
  /// A compact text form, e.g. "avgpool2 conv16x5x5/s1/p2 tanh maxpool2 ... dense8".
  std::string str() const;
  bool operator==(const Architecture&) const = default;
};

/// Options of the paper's network that the paper leaves open.
struct PaperNetOptions {
  int input_pool = 1;  ///< average-pooling factor applied to the image first (1: none)
  std::vector<int> conv_filters{16, 16, 10};
  std::vector<int> conv_kernels{5, 3, 3};
  std::vector<int> conv_strides{1, 1, 1};
  bool same_padding = true;             ///< pad = kernel/2 ("same" for odd kernels and stride 1); else none
  LayerKind pool = LayerKind::MaxPool;  ///< 2x2 pooling after each conv+tanh: MaxPool, AvgPool, or Flatten = none
  std::vector<int> dense{150, 70};      ///< hidden dense layers (tanh); the linear output layer is added
  int n_outputs = 8;
  int n_scalars = 2;
};
/// conv-tanh-pool x3, flatten, concat(scalars), dense-tanh x2, dense (linear): the paper's network by default.
Architecture paper_architecture(int image_h, int image_w, const PaperNetOptions& options = {});

/// Where one layer's parameters are in the flat vector.
struct ParamBlock {
  int layer = 0;                  ///< index into Architecture::layers
  bool bias = false;              ///< weights or bias
  Index offset = 0, size = 0;     ///< in the flat parameter vector
  std::vector<Index> dims;        ///< [F, C, k, k] for conv weights, [out, in] for dense weights, [n] for biases
  Index fan_in = 0, fan_out = 0;  ///< Glorot's fans (weights only): C*k*k and F*k*k for a conv, in and out for dense
};

/// The training loss on standardized outputs, per output element r = y - t (network output minus target).
/// MeanSquared (the paper's): r^2. Huber (Huber 1964, Ann. Math. Statist. 35, 73, eq. of rho): r^2 for
/// |r| <= delta and 2 delta |r| - delta^2 beyond, i.e. the squared error near the target and a slope of constant
/// size (as the absolute error) in the tails, continuous with its first derivative at |r| = delta. Scaled so that
/// it equals the squared error inside delta. A mean-squared fit follows the conditional mean of noisy labels and
/// gives the largest residuals the most weight; beyond delta Huber's weighs them as the mean absolute error does,
/// the measure of the paper's Tables 2 and 3.
struct Loss {
  enum class Kind { MeanSquared, Huber };
  Kind kind = Kind::MeanSquared;
  double huber_delta = 1.0;  ///< in standardized output units (training-set standard deviations), > 0
};

template <class T>
class Network {
 public:
  /// Samples per slice in training (loss_gradient) and in inference (predict): fixed, for determinism.
  static constexpr Index kTrainSlice = 4;
  static constexpr Index kPredictSlice = 16;

  explicit Network(Architecture arch);
  ~Network();
  Network(const Network&);
  Network& operator=(const Network&);
  Network(Network&&) noexcept;
  Network& operator=(Network&&) noexcept;

  const Architecture& architecture() const { return arch_; }
  const std::vector<Shape>& shapes() const { return shapes_; }
  Index input_size() const { return arch_.input.size(); }
  Index n_scalars() const { return arch_.n_scalars; }
  Index n_outputs() const { return shapes_.back().size(); }
  Index n_params() const { return params_.size(); }
  Vec<T>& params() { return params_; }
  const Vec<T>& params() const { return params_; }
  const std::vector<ParamBlock>& blocks() const { return blocks_; }

  /// Glorot/Xavier uniform weights (limit sqrt(6 / (fan_in + fan_out)), Glorot and Bengio, AISTATS 2010) and
  /// biases from N(0, bias_sigma^2), as the paper.
  void initialize(std::uint64_t seed, double bias_sigma = 0.01);

  /// Per-slice state: activations and gradients of each layer, im2col buffers. One per thread.
  struct Workspace {
    std::vector<Mat<T>> act;        ///< act[i]: output of layer i, [size x n]
    std::vector<Mat<T>> grad;       ///< grad[i]: dL/d(input of layer i); grad[L] is dL/d(outputs)
    std::vector<Mat<T>> col, dcol;  ///< per conv layer: im2col of one sample and its gradient
    std::vector<Vec<T>> vin, vout;  ///< per dense layer: one sample's input and output (aligned copies)
    const T* images = nullptr;
    const T* scalars = nullptr;
    Index n = 0;
  };
  // Every buffer belongs to one layer, so that repeated calls reuse it at the same size and never reallocate.
  std::unique_ptr<Workspace> make_workspace() const;

  /// Forward pass of n samples: images [input_size x n], scalars [n_scalars x n]; returns the outputs
  /// [n_outputs x n], owned by `ws`.
  const Mat<T>& forward(const T* images, const T* scalars, Index n, Workspace& ws) const;
  /// Backward pass after forward() on the same workspace: dout [n_outputs x n]. Adds dL/dparams to `grad`
  /// (n_params) and, when not null, writes dL/dimages and dL/dscalars.
  void backward(const T* dout, Workspace& ws, T* grad, T* dimages = nullptr, T* dscalars = nullptr) const;

  /// Batch inference in parallel over slices: images [input_size x B], scalars [n_scalars x B] -> out [n_outputs x B].
  void predict(const Mat<T>& images, const Mat<T>& scalars, Mat<T>& out) const;
  /// Batch inference of B samples that share one image (a sweep over the scalars, the optimizer's case): the layers
  /// before the Concat, which see the image alone, run once; the rest run per sample. Every layer computes each
  /// sample on its own, so the outputs are bit for bit those of predict() on B copies of the image.
  /// image [input_size], scalars [n_scalars x B] -> out [n_outputs x B].
  void predict_shared_image(const T* image, const Mat<T>& scalars, Mat<T>& out) const;
  /// The two halves of predict_shared_image: the output of the layers before the Concat for one image
  /// ([size x 1]; the image itself when the Concat is first), and the outputs of B samples from those features and
  /// their scalars (bit for bit predict()'s). Features from another network are an Error.
  Mat<T> image_features(const T* image) const;
  void predict_from_features(const Mat<T>& features, const Mat<T>& scalars, Mat<T>& out) const;
  /// The mean of the per-element loss over samples and outputs, L = sum rho(y - t) / (B * n_outputs) (rho = r^2
  /// by default: the mean squared error), and dL/dparams in `grad`.
  T loss_gradient(const Mat<T>& images, const Mat<T>& scalars, const Mat<T>& targets, Vec<T>& grad,
                  const Loss& kind = {}) const;
  /// The same loss without the gradient.
  T loss(const Mat<T>& images, const Mat<T>& scalars, const Mat<T>& targets, const Loss& kind = {}) const;

 private:
  struct LayerImpl;
  struct WorkspacePool;
  /// A workspace from the pool (kept between calls, so that repeated calls do not allocate); thread-safe.
  std::unique_ptr<Workspace> acquire() const;
  /// The index of the Concat layer (the first that sees the scalars), or the number of layers without one.
  std::size_t head_layer() const;
  /// Layers [first, last) on x in ws; the last one's output, owned by ws.
  const Mat<T>& run_layers(std::size_t first, std::size_t last, const Eigen::Ref<const Mat<T>>& x, Workspace& ws) const;
  void release(std::unique_ptr<Workspace> ws) const;
  /// run(s, workspace) for the slices s = 0..n_slices-1 of a batch: in parallel over the slices, one pooled
  /// workspace per thread, or serially (one workspace) for a single slice, one thread or inside a parallel region.
  /// Each slice's result depends on that slice alone, so the output does not depend on the thread count.
  template <class Run>
  void for_each_slice(Index n_slices, const Run& run) const;
  Architecture arch_;
  std::vector<Shape> shapes_;
  std::vector<ParamBlock> blocks_;
  std::vector<std::shared_ptr<const LayerImpl>> layers_;
  Vec<T> params_;
  std::shared_ptr<WorkspacePool> pool_;
};

extern template class Network<float>;
extern template class Network<double>;

}  // namespace photoinj::surrogate
