#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// The /architecture group of a model or controller file (docs/surrogate.md, "Model file"): the input shape, the
// scalar inputs and the layer table, which a reader rebuilds the network from before it reads any weight.

#include <hdf5.h>

#include "photoinj/surrogate/network.hpp"

namespace photoinj::surrogate {

/// Writes /architecture: attrs input_c, input_h, input_w, n_scalars; datasets kind, units, kernel, stride, pad.
void write_architecture(hid_t file, const Architecture& a);
/// Reads and validates it (Architecture::shapes); throws InputError naming the object for a damaged table.
Architecture read_architecture(hid_t file);

}  // namespace photoinj::surrogate
