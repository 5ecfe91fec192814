// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/fieldmaps/astra_io.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "photoinj/common/error.hpp"
#include "photoinj/common/numbers.hpp"
#include "photoinj/common/output.hpp"

namespace photoinj::fieldmaps {

AxisSamples read_astra_1d(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open the ASTRA field file");
  AxisSamples s;
  std::string line;
  std::size_t lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#' || line[first] == '!') continue;
    std::istringstream ls(line);
    std::string tz, tf, extra;
    ls >> tz >> tf;
    const std::string where = path + ":" + std::to_string(lineno);
    if (tf.empty()) throw InputError(where + ": expected two columns 'z[m] field', found one ('" + tz + "')");
    if (ls >> extra) throw InputError(where + ": expected two columns 'z[m] field', found a third ('" + extra + "')");
    double z = 0.0, f = 0.0;
    if (!parse_finite_number(tz, z)) throw InputError(where + ": z '" + tz + "' is not a finite number");
    if (!parse_finite_number(tf, f)) throw InputError(where + ": field '" + tf + "' is not a finite number");
    if (!s.z_m.empty() && !(z > s.z_m.back())) {
      std::ostringstream os;
      os.precision(9);
      os << where << ": z = " << z << " m does not increase (previous row z = " << s.z_m.back()
         << " m); z must increase strictly";
      throw InputError(os.str());
    }
    s.z_m.push_back(z);
    s.value.push_back(f);
  }
  if (s.z_m.empty()) throw InputError(path + ": the ASTRA field file has no rows");
  return s;
}

void write_astra_1d(const std::string& path, const std::vector<double>& z_m, const std::vector<double>& value) {
  if (z_m.size() != value.size()) throw Error("write_astra_1d: z and value differ in length");
  std::string text;
  char line[64];
  for (std::size_t i = 0; i < z_m.size(); ++i) {
    std::snprintf(line, sizeof line, "%.17g\t%.17g\n", z_m[i], value[i]);
    text += line;
  }
  // Written beside and renamed, every write and the close checked (photoinj/common/output.hpp).
  write_text_atomically(path, text);
}

AxisProfile load_astra_profile(const std::string& path, double knot_spacing_m) {
  const AxisSamples s = read_astra_1d(path);
  if (s.z_m.size() < 8)
    throw InputError(path + ": an on-axis profile needs at least 8 rows, got " + std::to_string(s.z_m.size()));
  return AxisProfile::from_samples(s.z_m, s.value, path, knot_spacing_m);
}

}  // namespace photoinj::fieldmaps
