#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Reading one number of a text file (particle files, field maps): the whole token, finite, in range.

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <string>

namespace photoinj {

/// Whether a token may use Fortran's double-precision exponent letter (1.0D+00, as some field-map codes write).
enum class FortranExponent { Refuse, Accept };

/// Parses the whole token as a finite double into `out`; false for an empty token, trailing characters, an
/// overflow or a non-finite value. strtod reads 1.0E+00; with FortranExponent::Accept also 1.0D+00 / 1.0d+00.
inline bool parse_finite_number(std::string token, double& out, FortranExponent exponent = FortranExponent::Refuse) {
  if (exponent == FortranExponent::Accept)
    for (char& c : token)
      if (c == 'D' || c == 'd') c = (c == 'D') ? 'E' : 'e';
  const char* b = token.c_str();
  char* e = nullptr;
  errno = 0;
  out = std::strtod(b, &e);
  return e != b && *e == '\0' && errno != ERANGE && std::isfinite(out);
}

}  // namespace photoinj
