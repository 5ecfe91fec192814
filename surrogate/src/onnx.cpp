// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/surrogate/onnx.hpp"

#include <onnx/onnx_pb.h>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <variant>

#include "layers.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/output.hpp"
#include "photoinj/common/version.hpp"
#include "photoinj/surrogate/controller.hpp"

namespace photoinj::surrogate {

namespace {

constexpr std::int64_t kOpset = 13;
constexpr std::int64_t kIrVersion = 7;  // the IR version that goes with opset 13 (ONNX 1.8)

void add_initializer(onnx::GraphProto* g, const std::string& name, const std::vector<std::int64_t>& dims,
                     const float* data, std::size_t n) {
  onnx::TensorProto* t = g->add_initializer();
  t->set_name(name);
  t->set_data_type(onnx::TensorProto::FLOAT);
  for (std::int64_t d : dims) t->add_dims(d);
  for (std::size_t i = 0; i < n; ++i) t->add_float_data(data[i]);
}

void add_initializer(onnx::GraphProto* g, const std::string& name, const std::vector<std::int64_t>& dims,
                     const std::vector<double>& values) {
  std::vector<float> f(values.begin(), values.end());
  add_initializer(g, name, dims, f.data(), f.size());
}

onnx::NodeProto* add_node(onnx::GraphProto* g, const std::string& op, const std::vector<std::string>& inputs,
                          const std::string& output) {
  onnx::NodeProto* n = g->add_node();
  n->set_op_type(op);
  n->set_name(output);
  for (const auto& i : inputs) n->add_input(i);
  n->add_output(output);
  return n;
}

void attr_ints(onnx::NodeProto* n, const std::string& name, const std::vector<std::int64_t>& v) {
  onnx::AttributeProto* a = n->add_attribute();
  a->set_name(name);
  a->set_type(onnx::AttributeProto::INTS);
  for (std::int64_t x : v) a->add_ints(x);
}

void attr_int(onnx::NodeProto* n, const std::string& name, std::int64_t v) {
  onnx::AttributeProto* a = n->add_attribute();
  a->set_name(name);
  a->set_type(onnx::AttributeProto::INT);
  a->set_i(v);
}

/// A graph input or output of shape [batch, dims...]: its first axis symbolic (dim_param "batch"), so that one file
/// runs any number of points at once (row b of every output from row b of every input).
void batched_value_info(onnx::ValueInfoProto* v, const std::string& name, const std::vector<std::int64_t>& dims,
                        const std::string& doc) {
  v->set_name(name);
  v->set_doc_string(doc);
  onnx::TypeProto_Tensor* t = v->mutable_type()->mutable_tensor_type();
  t->set_elem_type(onnx::TensorProto::FLOAT);
  t->mutable_shape()->add_dim()->set_dim_param("batch");
  for (std::int64_t d : dims) t->mutable_shape()->add_dim()->set_dim_value(d);
}

void metadata(onnx::ModelProto& m, const std::string& key, const std::string& value) {
  onnx::StringStringEntryProto* p = m.add_metadata_props();
  p->set_key(key);
  p->set_value(value);
}

/// `stem` followed by k and `suffix` (appended piecewise: GCC 12 warns falsely, -Wrestrict, on literal + string).
std::string numbered(const char* stem, std::size_t k, const char* suffix = "") {
  std::string s(stem);
  s += std::to_string(k);
  s += suffix;
  return s;
}

/// One network on "image_normalized" and "scalars_normalized"; names (nodes, weights) start with `prefix`.
/// Returns the name of its standardized output.
/// A model proto with photoinj's header: IR version, producer, `domain` ("photoinj.surrogate", ...), the doc
/// string and the one operator set (opset 13, the default domain).
onnx::ModelProto model_proto(const std::string& domain, const std::string& doc) {
  onnx::ModelProto m;
  m.set_ir_version(kIrVersion);
  m.set_producer_name("photoinj");
  m.set_producer_version(photoinj::version());
  m.set_domain(domain);
  m.set_model_version(1);
  m.set_doc_string(doc);
  onnx::OperatorSetIdProto* op = m.add_opset_import();
  op->set_domain("");
  op->set_version(kOpset);
  return m;
}

/// Serializes `m` to `path`, written beside and renamed, every write and the close checked
/// (photoinj/common/output.hpp).
void save_proto(const onnx::ModelProto& m, const std::string& path) {
  std::string bytes;
  if (!m.SerializeToString(&bytes)) throw Error(path + ": cannot serialize the ONNX model");
  write_atomically(path, [&](const std::string& tmp) { write_text_file(tmp, bytes); });
}

std::string add_network(onnx::GraphProto* g, const Network<float>& net, const std::string& prefix) {
  const Architecture& a = net.architecture();
  const Vec<float>& p = net.params();
  std::string x = "image_normalized";
  std::size_t block = 0;
  const auto& blocks = net.blocks();
  for (std::size_t i = 0; i < a.layers.size(); ++i) {
    std::visit(
        [&](const auto& l) {
          const std::string y = prefix + "layer" + std::to_string(i) + "_" + l.name;
          const layers::OnnxNode node = l.onnx();
          std::vector<std::string> inputs{x};
          if (node.with_params) {
            const ParamBlock& w = blocks[block++];
            const ParamBlock& b = blocks[block++];
            add_initializer(g, y + ".W", w.dims, p.data() + w.offset, static_cast<std::size_t>(w.size));
            add_initializer(g, y + ".B", b.dims, p.data() + b.offset, static_cast<std::size_t>(b.size));
            inputs.push_back(y + ".W");
            inputs.push_back(y + ".B");
          }
          if (node.with_scalars) inputs.push_back("scalars_normalized");
          onnx::NodeProto* n = add_node(g, node.op, inputs, y);
          for (const layers::OnnxAttribute& at : node.attributes) {
            if (at.list)
              attr_ints(n, at.name, at.values);
            else
              attr_int(n, at.name, at.values.at(0));
          }
          x = y;
        },
        layers::from_spec(a.layers[i]));
  }
  return x;
}

}  // namespace

void write_onnx(const Model& model, const std::string& path) {
  const Architecture& a = model.architecture();
  const Normalization& nm = model.normalization();

  onnx::ModelProto m =
      model_proto("photoinj.surrogate",
                  "photoinj CNN surrogate of screen '" + model.record.screen + "' (" + a.str() +
                      "): inputs image [batch,1,H,W] as in the dataset's /images and scalars [batch,2] = phase_deg, "
                      "solenoid (raw); output params [batch," +
                      std::to_string(model.n_outputs()) + "] in physical units, row b from the inputs' row b" +
                      (model.n_members() > 1 ? ", the mean of an ensemble of " + std::to_string(model.n_members()) +
                                                   " networks, and params_std [batch," +
                                                   std::to_string(model.n_outputs()) + "], their standard deviation"
                                             : std::string()));
  std::string keys;
  for (const auto& k : model.output_keys()) keys += (keys.empty() ? "" : ",") + k;
  metadata(m, "output_keys", keys);
  metadata(m, "scalar_keys", "phase_deg,solenoid");
  metadata(m, "screen", model.record.screen);
  const auto exact = [](double v) {  // 17 significant digits: the double round-trips
    std::ostringstream os;
    os.precision(17);
    os << v;
    return os.str();
  };
  metadata(m, "fov_m", exact(model.fov_m));
  metadata(m, "energy_window", exact(model.energy_window));  // the labels' energy acceptance (0: the whole beam)
  metadata(m, "data_sha256", model.record.data_sha256);
  metadata(m, "ensemble_members", std::to_string(model.n_members()));
  std::string logs;  // the outputs learned as ln(value) (exponentiated inside the graph)
  for (std::size_t k = 0; k < nm.n_outputs(); ++k)
    if (nm.log_output[k]) logs += (logs.empty() ? "" : ",") + nm.output_keys[k];
  metadata(m, "log_outputs", logs);
  metadata(m, "image_moments", nm.image_moments ? "image_rms_x_px,image_rms_y_px" : "");

  onnx::GraphProto* g = m.mutable_graph();
  g->set_name("photoinj_surrogate");
  // The batch axis is dynamic. Two choices below are what OpenCV 4.6's importer (ONNXImporter::populateNet,
  // parseBias) needs to import such a graph; other runtimes read it the same either way:
  // - `scalars` is the first graph input. The importer gives a symbolic dimension the size 0, then sets an input's
  //   batch to 1 unless it has met a symbolic dimension other than the batch axis of a 3-D or larger input, in that
  //   input or an earlier one (the batch axis of the 2-D `scalars` is one). Listed after `image`, `scalars` was
  //   [0, 2] beside an image [1, 1, H, W], and the Concat of their features failed ("Inconsistent shape for
  //   ConcatLayer"); listed first, every tensor's batch is 0 while importing, and the inputs set the real one at run
  //   time. Runtimes feed inputs by name.
  // - Every per-column constant (means, scales, masks) is a 1-D initializer [N], broadcast over [batch, N] as ONNX
  //   (numpy) broadcasting says. The importer turns an Add or Sub of a constant of its input's import-time shape
  //   ([1, N] against [1, N]) into an element-wise layer that wants the same batch at run time, and one of [1, N]
  //   against [0, N] into a Scale layer along axis 0, which fails; [N] becomes a Scale layer along axis 1 that
  //   takes any batch. Mul and Div take [N] the same way.
  batched_value_info(g->add_input(), "scalars", {2}, "phase_deg, solenoid (raw)");
  batched_value_info(g->add_input(), "image", {1, a.input.h, a.input.w}, "virtual-cathode image as in /images");
  batched_value_info(g->add_output(), "params", {static_cast<std::int64_t>(nm.n_outputs())}, keys);

  // Input normalization, as Model::normalize_image / normalize_scalars.
  add_initializer(g, "image_mean", {1}, std::vector<double>{nm.image_mean});
  add_initializer(g, "image_std", {1}, std::vector<double>{nm.image_std});
  add_initializer(g, "scalar_mean", {2}, std::vector<double>(nm.scalar_mean.begin(), nm.scalar_mean.end()));
  add_initializer(g, "scalar_std", {2}, std::vector<double>(nm.scalar_std.begin(), nm.scalar_std.end()));
  add_node(g, "Sub", {"image", "image_mean"}, "image_centred");
  add_node(g, "Div", {"image_centred", "image_std"}, "image_normalized");
  add_node(g, "Sub", {"scalars", "scalar_mean"}, "scalars_centred");
  const bool moments = nm.image_moments;
  add_node(g, "Div", {"scalars_centred", "scalar_std"}, moments ? "settings_normalized" : "scalars_normalized");
  if (moments) {
    // The image's rms widths (image_rms_widths_px) from its intensity sums: three Gemms against constant rows (1, x,
    // x^2 for x over columns; 1, y, y^2 over rows; coordinates from the image centre), then sqrt(max(0, S2 / S0 - (S1 /
    // S0)^2)), normalized and appended to the two settings.
    const int H = a.input.h, W = a.input.w;
    const std::size_t HW = static_cast<std::size_t>(H) * W;
    std::vector<double> ones(2 * HW), first(2 * HW), second(2 * HW);
    for (int r = 0; r < H; ++r)
      for (int c = 0; c < W; ++c) {
        const std::size_t i = static_cast<std::size_t>(r) * W + c;
        const double x = c - 0.5 * (W - 1), y = r - 0.5 * (H - 1);
        ones[i] = ones[HW + i] = 1.0;
        first[i] = x;
        first[HW + i] = y;
        second[i] = x * x;
        second[HW + i] = y * y;
      }
    const std::vector<std::int64_t> dims{2, static_cast<std::int64_t>(HW)};
    add_initializer(g, "moment_rows_ones", dims, ones);
    add_initializer(g, "moment_rows_first", dims, first);
    add_initializer(g, "moment_rows_second", dims, second);
    add_initializer(g, "moment_zero_bias", {2}, std::vector<double>{0.0, 0.0});
    add_initializer(g, "moment_mean", {2}, std::vector<double>(nm.moment_mean.begin(), nm.moment_mean.end()));
    add_initializer(g, "moment_std", {2}, std::vector<double>(nm.moment_std.begin(), nm.moment_std.end()));
    add_node(g, "Relu", {"image"}, "image_nonnegative");  // negative pixels count as 0, as in image_rms_widths_px
    attr_int(add_node(g, "Flatten", {"image_nonnegative"}, "image_flat"), "axis", 1);
    for (const char* k : {"ones", "first", "second"})
      attr_int(add_node(g, "Gemm", {"image_flat", std::string("moment_rows_") + k, "moment_zero_bias"},
                        std::string("image_sum_") + k),
               "transB", 1);
    add_node(g, "Div", {"image_sum_first", "image_sum_ones"}, "image_centroid_px");
    add_node(g, "Div", {"image_sum_second", "image_sum_ones"}, "image_mean_square_px2");
    add_node(g, "Mul", {"image_centroid_px", "image_centroid_px"}, "image_centroid_square_px2");
    add_node(g, "Sub", {"image_mean_square_px2", "image_centroid_square_px2"}, "image_variance_raw_px2");
    add_node(g, "Relu", {"image_variance_raw_px2"}, "image_variance_px2");
    add_node(g, "Sqrt", {"image_variance_px2"}, "image_rms_px");
    add_node(g, "Sub", {"image_rms_px", "moment_mean"}, "image_rms_centred");
    add_node(g, "Div", {"image_rms_centred", "moment_std"}, "moments_normalized");
    attr_int(add_node(g, "Concat", {"settings_normalized", "moments_normalized"}, "scalars_normalized"), "axis", 1);
  }

  // Each member's network on the normalized inputs; a single network keeps the unprefixed names.
  const std::size_t K = model.n_members();
  std::vector<std::string> outs;
  for (std::size_t k = 0; k < K; ++k)
    outs.push_back(add_network(g, model.member(k), K == 1 ? std::string() : numbered("m", k, "_")));

  // Each member's output in physical units, as Normalization::physical_output: z = y * std + mean, and for the
  // ln-learned outputs exp(z), selected by a 0/1 mask as mask * exp(mask * z) + (1 - mask) * z (the linear columns
  // see exp(0), so no overflow; both terms are exact for a mask of 0 or 1).
  const std::size_t J = nm.n_outputs();
  const std::vector<std::int64_t> row{static_cast<std::int64_t>(J)};  // per output, over the batch
  add_initializer(g, "output_std", row, std::vector<double>(nm.output_std.begin(), nm.output_std.end()));
  add_initializer(g, "output_mean", row, std::vector<double>(nm.output_mean.begin(), nm.output_mean.end()));
  const bool any_log = std::find(nm.log_output.begin(), nm.log_output.end(), true) != nm.log_output.end();
  if (any_log) {
    std::vector<double> mask(J), linear(J);
    for (std::size_t j = 0; j < J; ++j) {
      mask[j] = nm.log_output[j] ? 1.0 : 0.0;
      linear[j] = 1.0 - mask[j];
    }
    add_initializer(g, "log_mask", row, mask);
    add_initializer(g, "linear_mask", row, linear);
  }
  auto physical = [&](const std::string& y, const std::string& prefix, const std::string& out) {
    add_node(g, "Mul", {y, "output_std"}, prefix + "params_scaled");
    if (!any_log) {
      add_node(g, "Add", {prefix + "params_scaled", "output_mean"}, out);
      return;
    }
    add_node(g, "Add", {prefix + "params_scaled", "output_mean"}, prefix + "params_z");
    add_node(g, "Mul", {prefix + "params_z", "log_mask"}, prefix + "params_logz");
    add_node(g, "Exp", {prefix + "params_logz"}, prefix + "params_exp");
    add_node(g, "Mul", {prefix + "params_exp", "log_mask"}, prefix + "params_exp_part");
    add_node(g, "Mul", {prefix + "params_z", "linear_mask"}, prefix + "params_linear_part");
    add_node(g, "Add", {prefix + "params_exp_part", prefix + "params_linear_part"}, out);
  };
  if (K == 1) {
    physical(outs[0], "", "params");
  } else {
    std::vector<std::string> phys;
    for (std::size_t k = 0; k < K; ++k) {
      phys.push_back(numbered("m", k, "_params"));
      physical(outs[k], numbered("m", k, "_"), phys.back());
    }
    // The mean (pairwise Add nodes rather than one variadic Sum, for the widest support among runtimes, then
    // Mul by 1/K) and the sample standard deviation sqrt(sum_k (p_k - mean)^2 / (K - 1)), as
    // Model::predict_with_spread.
    std::string sum = phys[0];
    for (std::size_t k = 1; k < K; ++k) {
      const std::string next = numbered("members_sum", k);
      add_node(g, "Add", {sum, phys[k]}, next);
      sum = next;
    }
    add_initializer(g, "inv_members", {1}, std::vector<double>{1.0 / double(K)});
    add_node(g, "Mul", {sum, "inv_members"}, "params");
    std::string ss;
    for (std::size_t k = 0; k < K; ++k) {
      const std::string dev = numbered("m", k, "_deviation");
      add_node(g, "Sub", {phys[k], "params"}, dev);
      add_node(g, "Mul", {dev, dev}, dev + "2");
      if (k == 0) {
        ss = dev + "2";
      } else {
        const std::string next = numbered("deviation2_sum", k);
        add_node(g, "Add", {ss, dev + "2"}, next);
        ss = next;
      }
    }
    add_initializer(g, "inv_members_minus_1", {1}, std::vector<double>{1.0 / double(K - 1)});
    add_node(g, "Mul", {ss, "inv_members_minus_1"}, "members_variance");
    add_node(g, "Sqrt", {"members_variance"}, "params_std");
    batched_value_info(g->add_output(), "params_std", row,
                       "the ensemble members' standard deviation (ddof 1) of " + keys);
    if (model.calibrated()) {  // calibration.hpp: u = c * spread, per parameter
      const SpreadCalibration& c = model.calibration;
      add_initializer(g, "calibration_spread_scale", row, std::vector<double>(c.scale.begin(), c.scale.end()));
      add_node(g, "Mul", {"params_std", "calibration_spread_scale"}, "params_uncertainty");
      batched_value_info(g->add_output(), "params_uncertainty", row,
                         "the calibrated uncertainty (split conformal, mean +- 2u covering " +
                             std::to_string(100.0 * c.coverage) + "% of the " + std::to_string(c.points) + " " +
                             c.split + " points) of " + keys);
    }
  }

  save_proto(m, path);
}

void write_controller_onnx(const Controller& c, const std::string& path) {
  const Architecture& a = c.architecture();
  const ControllerNormalization& nm = c.normalization();
  onnx::ModelProto m = model_proto(
      "photoinj.controller", "photoinj neural controller (" + a.str() + ") for " + c.record.objective +
                                 ": input image [batch,1,H,W] as in a dataset's /images; output settings "
                                 "[batch,2] = phase_deg, solenoid in physical units, row b from the image's row b");
  metadata(m, "setting_keys", "phase_deg,solenoid");
  metadata(m, "objective", c.record.objective);
  std::string cons;
  for (const std::string& k : c.record.constraints) cons += (cons.empty() ? "" : ";") + k;
  metadata(m, "constraints", cons);
  metadata(m, "model_sha256", c.record.model_sha256);
  const auto exact = [](double v) {  // 17 significant digits: the double round-trips
    std::ostringstream os;
    os.precision(17);
    os << v;
    return os.str();
  };
  metadata(m, "fov_m", exact(c.fov_m));

  onnx::GraphProto* g = m.mutable_graph();
  g->set_name("photoinj_controller");
  batched_value_info(g->add_input(), "image", {1, a.input.h, a.input.w}, "virtual-cathode image as in /images");
  batched_value_info(g->add_output(), "settings", {2}, "phase_deg, solenoid");
  // Image normalization as Controller::predict: (image - mean) / std, one scalar each.
  add_initializer(g, "image_mean", {1}, std::vector<double>{nm.image_mean});
  add_initializer(g, "image_std", {1}, std::vector<double>{nm.image_std});
  add_node(g, "Sub", {"image", "image_mean"}, "image_centred");
  add_node(g, "Div", {"image_centred", "image_std"}, "image_normalized");
  const std::string y = add_network(g, c.network(), "");
  // De-standardization x = mean + std * z per setting (1-D constants [2], broadcast over the batch: see write_onnx).
  add_initializer(g, "setting_std", {2}, std::vector<double>(nm.setting_std.begin(), nm.setting_std.end()));
  add_initializer(g, "setting_mean", {2}, std::vector<double>(nm.setting_mean.begin(), nm.setting_mean.end()));
  add_node(g, "Mul", {y, "setting_std"}, "settings_scaled");
  add_node(g, "Add", {"settings_scaled", "setting_mean"}, "settings");
  save_proto(m, path);
}

}  // namespace photoinj::surrogate
