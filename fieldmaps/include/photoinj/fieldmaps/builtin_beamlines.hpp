#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// The built-in beamlines as embedded TOML text (the same text as beamlines/fast.toml and beamlines/drift.toml;
// tests/fieldmaps checks that the files and the built-ins give the same fields).

#include <string_view>

namespace photoinj::fieldmaps {
std::string_view builtin_fast_toml();
std::string_view builtin_drift_toml();
}  // namespace photoinj::fieldmaps
