#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// What `photoinj optimize` needs beyond the surrogate library's search (surrogate/optimize.hpp): the laser image
// of a spec as the model sees it (the one rendering `predict --laser` uses too), and the tracker as an Evaluator
// with the settings of the model's training scan, for `--verify` and for the tracker-only baseline `--on tracker`.

#include <string>
#include <vector>

#include "photoinj/scans/config.hpp"
#include "photoinj/surrogate/model.hpp"
#include "photoinj/surrogate/optimize.hpp"

namespace photoinj::workflows {

/// The virtual-cathode image of laser `spec` exactly as a scan renders it (scans::render_laser: the density the
/// tracker samples its particles from), at the model's image size and the field of view of its training data.
/// Throws InputError naming `model_path` when the model takes non-square images or records no field of view, and
/// naming the spec when it does not parse.
std::vector<float> render_for_model(const surrogate::Model& model, const std::string& model_path,
                                    const std::string& spec);

/// The tracker settings that stand for the model's training data: the scan config stored in its training dataset
/// (beamline, particles, charge, space charge, sampling, energy window, seed) with the model's screen alone, or,
/// when that file is gone or unreadable, the scan defaults (the FAST beamline, 1 nC, space charge on, quiet
/// sampling, seed 1) with the model's particles_ref and energy window.
struct TrackerSetup {
  scans::ScanConfig config;  ///< lasers, phase_deg and solenoid unused; screens = {the model's screen}
  std::string source;        ///< "the training dataset FILE" or "defaults (training dataset FILE unreadable)"
};
TrackerSetup tracker_setup(const surrogate::Model& model);

/// The tracker as an Evaluator for laser `spec`: every setting is physics::simulate with setup.config's settings
/// and seed (the same emission sample for every setting, so that the beam varies only with the knobs), the beam
/// at the model's screen as the prediction of the beam parameters `keys` (spread 0, uncertainty NaN). A run that fails
/// gives a NaN prediction (never feasible). The settings of one batch run in parallel, one per OpenMP thread (as a scan
/// runs its points). Loads the beamline once; throws InputError for a beamline or screen that does not load.
surrogate::Evaluator tracker_evaluator(const TrackerSetup& setup, const std::string& spec,
                                       const std::vector<std::string>& keys = surrogate::default_output_keys());

}  // namespace photoinj::workflows
