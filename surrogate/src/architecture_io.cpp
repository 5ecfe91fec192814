// SPDX-License-Identifier: GPL-3.0-or-later
#include "architecture_io.hpp"

#include <cstdint>
#include <string>
#include <vector>

#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"

namespace photoinj::surrogate {

void write_architecture(hid_t f, const Architecture& a) {
  {
    h5::Handle g = h5::group(f, "/architecture");
    h5::set_attr(g, "input_c", static_cast<std::int64_t>(a.input.c));
    h5::set_attr(g, "input_h", static_cast<std::int64_t>(a.input.h));
    h5::set_attr(g, "input_w", static_cast<std::int64_t>(a.input.w));
    h5::set_attr(g, "n_scalars", static_cast<std::int64_t>(a.n_scalars));
  }
  std::vector<std::string> kinds;
  std::vector<std::int32_t> units, kernel, stride, pad;
  for (const LayerSpec& l : a.layers) {
    kinds.push_back(to_string(l.kind));
    units.push_back(l.units);
    kernel.push_back(l.kernel);
    stride.push_back(l.stride);
    pad.push_back(l.pad);
  }
  h5::write_strings(f, "/architecture/kind", kinds);
  h5::write(f, "/architecture/units", units);
  h5::write(f, "/architecture/kernel", kernel);
  h5::write(f, "/architecture/stride", stride);
  h5::write(f, "/architecture/pad", pad);
}

Architecture read_architecture(hid_t f) {
  Architecture a;
  {
    h5::Handle g = h5::group(f, "/architecture", false);
    a.input = {static_cast<int>(h5::get_attr_int(g, "input_c")), static_cast<int>(h5::get_attr_int(g, "input_h")),
               static_cast<int>(h5::get_attr_int(g, "input_w"))};
    a.n_scalars = static_cast<int>(h5::get_attr_int(g, "n_scalars"));
  }
  const auto kinds = h5::read_strings(f, "/architecture/kind");
  const auto units = h5::read<std::int32_t>(f, "/architecture/units");
  const auto kernel = h5::read<std::int32_t>(f, "/architecture/kernel");
  const auto stride = h5::read<std::int32_t>(f, "/architecture/stride");
  const auto pad = h5::read<std::int32_t>(f, "/architecture/pad");
  if (units.size() != kinds.size() || kernel.size() != kinds.size() || stride.size() != kinds.size() ||
      pad.size() != kinds.size())
    throw InputError("/architecture: kind, units, kernel, stride and pad differ in length");
  for (std::size_t i = 0; i < kinds.size(); ++i)
    a.layers.push_back({layer_kind_from_string(kinds[i]), units[i], kernel[i], stride[i], pad[i]});
  a.shapes();  // validates
  return a;
}

}  // namespace photoinj::surrogate
