#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Scan files compiled into the executable (generated from scans/*.toml by tools/CMakeLists.txt), so that the
// default pipeline needs no file beside the binary.

#include <string>

namespace photoinj {
/// The text of the embedded scan `name` ("quick", "quick_compare"), or nullptr.
const char* embedded_scan(const std::string& name);
}  // namespace photoinj
