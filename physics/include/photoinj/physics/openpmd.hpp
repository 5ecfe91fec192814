#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// openPMD 2.0 particle files with the BeamPhysics extension, as openPMD-beamphysics' ParticleGroup loads them:
//   /data/<iteration>/particles/electron/{position,momentum}/{x,y,z}, time, weight, particleStatus, id
// fixed-length string attributes, unitSI and unitDimension on every record (momenta stored in eV/c with unitSI = e/c,
// weight = macro-charge in C, particleStatus 1 = alive). photoinj's own extras (where and when lost particles were
// lost, the screen) live in /data/<iteration>/photoinj/, outside the particles path.

#include <cstdint>
#include <string>

#include "photoinj/physics/particles.hpp"

namespace photoinj::physics {

struct ParticleFileInfo {
  std::string screen;           ///< screen name ("" when not at a screen)
  double z_m = 0.0;             ///< screen position, m
  std::int64_t iteration = 1;   ///< /data/<iteration>
  std::string beamline_source;  ///< recorded as an attribute (the resolved beamline TOML), may be empty
};

/// Writes every particle (alive and lost, with its status) to `path` (truncating it).
void write_openpmd(const std::string& path, const Bunch& particles, const ParticleFileInfo& info);

/// Reads the particles of an openPMD-beamphysics file: the first iteration under basePath, its single species
/// (which must be electrons). Constant components (a group with 'value' and 'shape') and *Offset records are
/// understood. Any malformed or missing part is an InputError naming the file and the dataset.
Bunch read_openpmd(const std::string& path, ParticleFileInfo* info = nullptr);

}  // namespace photoinj::physics
