// SPDX-License-Identifier: GPL-3.0-or-later
// The laser image as the model sees it, and the tracker as an Evaluator of the search (optimize.hpp).
#include "photoinj/workflows/optimize.hpp"

#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>

#include "photoinj/common/error.hpp"
#include "photoinj/scans/scan.hpp"
#include "photoinj/surrogate/dataset.hpp"

namespace photoinj::workflows {

namespace sg = photoinj::surrogate;

std::vector<float> render_for_model(const sg::Model& model, const std::string& model_path, const std::string& spec) {
  if (model.image_height() != model.image_width())
    throw InputError(model_path + ": the model takes " + std::to_string(model.image_height()) + "x" +
                     std::to_string(model.image_width()) + " images; --laser renders square images only");
  if (!(model.fov_m > 0))
    throw InputError(
        model_path +
        ": the model records no image field of view (its dataset had none), so --laser "
        "cannot be rendered as in the scan (predict --data DATA.h5 --point I takes a dataset's image instead)");
  // Exactly as the scan renders the virtual-cathode image (physics::LaserDensity, the single source of both the
  // particles and the image), at the size and field of view of the model's training data.
  return scans::render_laser(spec, model.image_height(), model.fov_m);
}

TrackerSetup tracker_setup(const sg::Model& model) {
  const std::string& data = model.record.data_file;
  TrackerSetup t;
  bool from_data = false;
  if (!data.empty() && std::filesystem::exists(data)) {
    try {
      const sg::Dataset d = sg::Dataset::read(data, "");
      if (!d.config_text.empty()) {
        t.config = scans::parse_scan_text(d.config_text, data + " (config)",
                                          std::filesystem::path(data).parent_path().string());
        from_data = true;
      }
    } catch (const Error&) {
      from_data = false;  // a dataset that no longer reads: the defaults below, said in `source`
    }
  }
  std::string screen = model.record.screen;
  if (from_data) {
    // The scan's own entry for the model's screen (NAME@Z when the scan defined it at a position).
    for (std::size_t i = 0; i < t.config.screens.size(); ++i)
      if (t.config.screen_name(i) == model.record.screen) screen = t.config.screens[i];
    t.source = "the training dataset " + data;
  } else {
    t.config = scans::ScanConfig{};
    if (model.record.particles_ref > 0) t.config.particles = static_cast<std::int64_t>(model.record.particles_ref);
    t.config.energy_window = model.energy_window;
    t.source = "defaults (beamline fast, 1 nC, space charge on, quiet sampling, seed 1; " +
               std::string(data.empty() ? "the model names no training dataset"
                                        : "training dataset " + data + " not readable") +
               ")";
  }
  t.config.screens = {screen};
  return t;
}

sg::Evaluator tracker_evaluator(const TrackerSetup& setup, const std::string& spec,
                                const std::vector<std::string>& keys) {
  sg::check_output_keys(keys, "tracker_evaluator");
  const auto shared_keys = std::make_shared<const std::vector<std::string>>(keys);
  const scans::PointRunner run = scans::tracker_runner(setup.config);  // loads the beamline once, checks the screen
  physics::TrackSettings base;
  base.laser = spec;
  base.particles = static_cast<std::size_t>(setup.config.particles);
  base.charge_C = setup.config.charge_C;
  base.seed = setup.config.seed;
  base.sampling = setup.config.sampling;
  base.space_charge = setup.config.space_charge;
  base.screens = setup.config.screens;
  base.energy_window = setup.config.energy_window;
  const std::string screen = setup.config.screen_name(0);
  return [run, base, screen, shared_keys](const std::vector<sg::Setting>& settings) {
    std::vector<sg::Prediction> out(settings.size(), sg::Prediction(shared_keys));
    // Settings of a batch in parallel, one per thread; a run's own particle loops then run on that thread alone
    // (nested parallel regions are inactive by default). The tracker is deterministic for a seed whatever the
    // thread count, so the values do not depend on the batching.
#pragma omp parallel for schedule(dynamic, 1) if (settings.size() > 1)
    for (std::size_t i = 0; i < settings.size(); ++i) {
      sg::Prediction& p = out[i];
      std::fill(p.mean.begin(), p.mean.end(), std::numeric_limits<double>::quiet_NaN());
      std::fill(p.uncertainty.begin(), p.uncertainty.end(), std::numeric_limits<double>::quiet_NaN());
      physics::TrackSettings s = base;
      s.phase_deg = settings[i].phase_deg;
      s.solenoid = settings[i].solenoid;
      try {
        const physics::TrackResult r = run(s);
        for (const physics::BeamParameters& b : r.screens)
          if (b.name == screen)
            for (std::size_t k = 0; k < p.mean.size(); ++k) p.mean[k] = physics::parameter(b, (*p.keys)[k]);
      } catch (const std::exception&) {
        // A setting the tracker cannot run (e.g. no particle reaches the screen) is not feasible: NaN stays.
      }
    }
    return out;
  };
}

}  // namespace photoinj::workflows
