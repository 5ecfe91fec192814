#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// simulate() with everything it computed (phases, particles at every screen, solver statistics), and the pieces
// of it that the command line and tests use on their own.

#include <string>
#include <vector>

#include "photoinj/physics/autophase.hpp"
#include "photoinj/physics/simulation.hpp"
#include "photoinj/physics/tracker.hpp"

namespace photoinj::physics {

struct DetailedTrackResult {
  TrackResult result;
  AutophaseResult autophase;
  TrackOutput track;
};

/// simulate(), keeping the particles and the statistics.
DetailedTrackResult simulate_detailed(const fieldmaps::Beamline& beamline, const TrackSettings& settings);

/// The screens of `specs` ("NAME" of a beamline screen or "NAME@Z", z in m or with a unit); all of the beamline's
/// screens when empty. Unknown names, duplicates, z <= 0 (behind the cathode) or beyond z_end are InputErrors.
std::vector<Plane> resolve_screens(const fieldmaps::Beamline& beamline, const std::vector<std::string>& specs);

/// Throws InputError naming the setting for NaN/inf values, a phase outside [-180, 180], solenoid <= 0, zero
/// particles or more than max_particles, or a non-positive charge. The one check of a setting shared by `track`,
/// the scan points and `predict` (which uses its phase and solenoid).
void validate_settings(const TrackSettings& settings);

}  // namespace photoinj::physics
