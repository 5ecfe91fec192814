#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Conversions at the edges of the program. Inside, everything is SI.

#include <string_view>

namespace photoinj {

namespace constants {
inline constexpr double c_m_per_s = 299792458.0;              ///< speed of light, m/s (exact)
inline constexpr double e_C = 1.602176634e-19;                ///< elementary charge, C (exact)
inline constexpr double m_e_kg = 9.1093837015e-31;            ///< electron mass, kg (CODATA 2018)
inline constexpr double m_e_c2_eV = 510998.95000;             ///< electron rest energy, eV (CODATA 2018)
inline constexpr double epsilon0_F_per_m = 8.8541878128e-12;  ///< vacuum permittivity, F/m (CODATA 2018)
inline constexpr double mu0_H_per_m = 1.25663706212e-6;       ///< vacuum permeability, H/m (CODATA 2018)
inline constexpr double pi = 3.14159265358979323846;
}  // namespace constants

/// Parses a length with a unit suffix: "0.6mm", "600um", "6e-4m", "6e-4" (bare number = metres).
/// Throws InputError naming `context` and the text when the number or the unit is malformed.
double parse_length_m(std::string_view text, std::string_view context);

/// The same with the unit required: a bare number ("1.2") is an InputError naming `context` (a laser spec, where a
/// forgotten "mm" would otherwise mean metres).
double parse_length_with_unit_m(std::string_view text, std::string_view context);
/// True when `text` ends in one of the length units um, mm, cm, m after a number.
bool has_length_unit(std::string_view text);

/// Parses a finite double; throws InputError naming `context` otherwise (NaN and inf are rejected).
double parse_finite(std::string_view text, std::string_view context);

inline constexpr double deg_to_rad(double deg) { return deg * constants::pi / 180.0; }
inline constexpr double rad_to_deg(double rad) { return rad * 180.0 / constants::pi; }

}  // namespace photoinj
