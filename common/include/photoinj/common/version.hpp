#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later

namespace photoinj {
/// The code version recorded in every output file: "MAJOR.MINOR.PATCH+<git describe>".
const char* version();
}  // namespace photoinj
