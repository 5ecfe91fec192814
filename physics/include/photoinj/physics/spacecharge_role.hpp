#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// A particle's part in the space-charge field of one solve interval, shared by the tracker, which assigns it, and
// the solver, which reads it as SpaceChargeInput::active (one unsigned char per particle, these values).

#include <type_traits>

namespace photoinj::physics {

enum class SpaceChargeRole : unsigned char {
  None = 0,    ///< lost, or emitted after the interval: neither a source nor subject to the field
  Source = 1,  ///< emitted and not lost: carries its charge and feels the field
  Probe = 2,   ///< still to be emitted: feels the field at its emission point once emitted, carries no charge yet
};

static_assert(sizeof(SpaceChargeRole) == sizeof(unsigned char) &&
                  std::is_same_v<std::underlying_type_t<SpaceChargeRole>, unsigned char>,
              "SpaceChargeInput::active reads the roles as unsigned char");

/// The roles as SpaceChargeInput::active reads them: the same bytes (unsigned char may alias any object).
inline const unsigned char* active_codes(const SpaceChargeRole* roles) {
  return reinterpret_cast<const unsigned char*>(roles);
}

}  // namespace photoinj::physics
