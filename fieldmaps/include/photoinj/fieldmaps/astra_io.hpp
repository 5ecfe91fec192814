#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// The ASTRA 1D on-axis field-map format: one sample per line, two whitespace-separated columns, z in m and the
// field in arbitrary units (ASTRA scales max |field| to the element's MaxE / MaxB). Blank lines and lines starting
// with '#' or '!' are skipped (ASTRA files have none, but hand-edited ones may).

#include <string>
#include <vector>

#include "photoinj/fieldmaps/axis_profile.hpp"

namespace photoinj::fieldmaps {

struct AxisSamples {
  std::vector<double> z_m;    ///< strictly increasing, m
  std::vector<double> value;  ///< field, arbitrary units
};

/// Reads an ASTRA 1D file. Throws InputError "FILE:LINE: reason" for a missing or extra column, a value that is
/// not a finite number, non-increasing z, or a file with no rows.
AxisSamples read_astra_1d(const std::string& path);
/// Writes z and value in the ASTRA 1D format (17 significant digits). Throws Error if the file cannot be written.
void write_astra_1d(const std::string& path, const std::vector<double>& z_m, const std::vector<double>& value);
/// read_astra_1d + AxisProfile::from_samples (knot_spacing_m 0: automatic).
AxisProfile load_astra_profile(const std::string& path, double knot_spacing_m = 0.0);

}  // namespace photoinj::fieldmaps
