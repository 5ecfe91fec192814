// SPDX-License-Identifier: GPL-3.0-or-later
// The tracker as a scan's point runner (kept in its own translation unit so that tests with a fake runner do not
// pull the tracker in).
#include "photoinj/common/error.hpp"
#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/scans/scan.hpp"

#include <memory>

namespace photoinj::scans {

PointRunner tracker_runner(const ScanConfig& config) {
  std::shared_ptr<const fieldmaps::Beamline> beamline;
  try {
    beamline = std::make_shared<const fieldmaps::Beamline>(fieldmaps::load_beamline(config.beamline));
  } catch (const InputError& e) {
    throw InputError(config.where("beamline") + ": " + e.what());
  }
  for (const std::string& screen : config.screens) {
    if (screen.find('@') != std::string::npos) continue;  // NAME@Z defines a new screen
    try {
      (void)beamline->screen(screen);
    } catch (const InputError& e) {
      throw InputError(config.where("screens") + ": " + e.what());
    }
  }
  // simulate() takes the beamline by const reference and applies the settings' solenoid scale to its own copy, so
  // one beamline serves every worker thread.
  return [beamline](const physics::TrackSettings& settings) { return physics::simulate(*beamline, settings); };
}

}  // namespace photoinj::scans
