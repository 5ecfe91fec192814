#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// ONNX export of a surrogate (docs/formats.md, "ONNX"): opset 13, a dynamic batch axis (dim_param "batch"),
// inputs `scalars` [batch, 2] (raw phase_deg and solenoid) and `image` [batch, 1, H, W] (as stored in a dataset's
// /images), the input normalization and the output de-standardization inside the graph, output `params`
// [batch, K] in physical units in the order of the model's output keys (metadata output_keys; the paper's eight by
// default); an ensemble adds `params_std`. A model with
// image-moment inputs computes the image's rms widths inside the graph from `image`, so the inputs are the same.
// Only operators that OpenCV 4.6's ONNX importer supports are used: Sub, Div, Conv, Tanh, MaxPool, AveragePool,
// Flatten, Concat, Gemm, Mul, Add, Exp, Sqrt, Relu. Written through the ONNX project's own protobuf messages
// (Debian's libonnx-dev).

#include <string>

#include "photoinj/surrogate/model.hpp"

namespace photoinj::surrogate {

/// Writes `model` as an ONNX file. Throws InputError if the file cannot be written.
void write_onnx(const Model& model, const std::string& path);

}  // namespace photoinj::surrogate
