// SPDX-License-Identifier: GPL-3.0-or-later
// photoinj._photoinj: the binding of the C++ libraries (pybind11). The Python package photoinj (python/photoinj)
// wraps it with keyword arguments and docstrings; every function here calls the same library code as the command
// line, with the GIL released while the work runs. photoinj::InputError becomes ValueError, any other
// photoinj::Error RuntimeError, with the same message.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"
#include "photoinj/common/version.hpp"
#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/physics/autophase.hpp"
#include "photoinj/physics/simulation.hpp"
#include "photoinj/physics/simulation_detail.hpp"
#include "photoinj/physics/tracking_config.hpp"
#include "photoinj/scans/communicator.hpp"
#include "photoinj/scans/config.hpp"
#include "photoinj/scans/scan.hpp"
#include "photoinj/surrogate/dataset.hpp"
#include "photoinj/surrogate/model.hpp"
#include "photoinj/surrogate/optimize.hpp"
#include "photoinj/workflows/optimize.hpp"
#include "photoinj/workflows/track_report.hpp"

namespace py = pybind11;
using namespace photoinj;

namespace {

/// One tracker run's request, as the Python wrapper passes it (its keyword arguments, resolved).
struct TrackRequest {
  physics::TrackSettings settings;
  std::string beamline = "fast";
  std::string sampling;  ///< "" = the beamline's
  bool with_particles = false;
};

/// A screen's particles in the layout openPMD-beamphysics' ParticleGroup(data=...) takes: x, y, z [m], px, py, pz
/// [eV/c], t [s], status (1 alive, else the loss code), weight [C], species.
py::dict particle_arrays(const physics::Bunch& bunch) {
  const std::size_t n = bunch.size();
  py::array_t<double> x(n), y(n), z(n), px(n), py_(n), pz(n), t(n), w(n);
  py::array_t<std::int32_t> status(n);
  auto X = x.mutable_unchecked<1>(), Y = y.mutable_unchecked<1>(), Z = z.mutable_unchecked<1>();
  auto PX = px.mutable_unchecked<1>(), PY = py_.mutable_unchecked<1>(), PZ = pz.mutable_unchecked<1>();
  auto T = t.mutable_unchecked<1>(), W = w.mutable_unchecked<1>();
  auto S = status.mutable_unchecked<1>();
  const double mc_eV = constants::m_e_c2_eV;  // p = u m c, in eV/c
  for (std::size_t i = 0; i < n; ++i) {
    const auto k = static_cast<py::ssize_t>(i);
    const physics::Particle& p = bunch[i];
    X(k) = p.x;
    Y(k) = p.y;
    Z(k) = p.z;
    PX(k) = p.ux * mc_eV;
    PY(k) = p.uy * mc_eV;
    PZ(k) = p.uz * mc_eV;
    T(k) = p.t;
    W(k) = p.weight_C;
    S(k) = static_cast<std::int32_t>(p.status);
  }
  py::dict d;
  d["x"] = x;
  d["px"] = px;
  d["y"] = y;
  d["py"] = py_;
  d["z"] = z;
  d["pz"] = pz;
  d["t"] = t;
  d["status"] = status;
  d["weight"] = w;
  d["species"] = "electron";
  return d;
}

/// track(): the JSON text of `photoinj track --json` and, when asked, each screen's particles.
py::tuple track(TrackRequest request) {
  physics::DetailedTrackResult out;
  std::string name;
  {
    py::gil_scoped_release release;
    if (!request.sampling.empty()) request.settings.sampling = physics::parse_sampling(request.sampling, "sampling");
    const fieldmaps::Beamline beamline = fieldmaps::load_beamline(request.beamline);
    name = beamline.name;
    out = physics::simulate_detailed(beamline, request.settings);
  }
  const std::string text = workflows::track_json(request.settings, out.result, name).dump();
  py::dict particles;
  if (request.with_particles)
    for (std::size_t k = 0; k < out.track.screens.size(); ++k)
      particles[py::str(out.track.screens[k].name)] = particle_arrays(out.track.at_screen[k]);
  return py::make_tuple(text, particles);
}

/// field(): E [V/m] and B [T] at n points (x, y, z [m], t [s]; z = 0 on the cathode) of a beamline set to
/// (phase from crest, solenoid), as `photoinj field` evaluates them.
py::tuple field(const std::string& beamline_name, double phase_deg, double solenoid, py::array_t<double> x,
                py::array_t<double> y, py::array_t<double> z, py::array_t<double> t) {
  const auto X = x.unchecked<1>(), Y = y.unchecked<1>(), Z = z.unchecked<1>(), T = t.unchecked<1>();
  const py::ssize_t n = X.shape(0);
  if (Y.shape(0) != n || Z.shape(0) != n || T.shape(0) != n)
    throw InputError("field: x, y, z and t must have the same length");
  py::array_t<double> E({n, py::ssize_t{3}}), B({n, py::ssize_t{3}});
  auto e = E.mutable_unchecked<2>(), b = B.mutable_unchecked<2>();
  {
    py::gil_scoped_release release;
    fieldmaps::Beamline bl = fieldmaps::load_beamline(beamline_name);
    bl.set_solenoid_scale(solenoid);
    if (!(phase_deg >= -180.0 && phase_deg <= 180.0))
      throw InputError("phase_deg " + std::to_string(phase_deg) + ": must be a finite number in [-180, 180]");
    physics::autophase(bl, phase_deg);
    for (py::ssize_t i = 0; i < n; ++i) {
      const fieldmaps::FieldEB f = bl.field(X(i), Y(i), Z(i), T(i));
      for (py::ssize_t c = 0; c < 3; ++c) {
        e(i, c) = f.E[c];
        b(i, c) = f.B[c];
      }
    }
  }
  return py::make_tuple(E, B);
}

/// render(): the virtual-cathode image of a laser spec, size_px x size_px, field of view fov_m [m] (float32,
/// normalized as the datasets' images are).
py::array_t<float> render(const std::string& laser, int size_px, double fov_m) {
  std::vector<float> image;
  {
    py::gil_scoped_release release;
    image = scans::render_laser(laser, size_px, fov_m);
  }
  py::array_t<float> out({size_px, size_px});
  std::copy(image.begin(), image.end(), out.mutable_data());
  return out;
}

/// scan(): `photoinj scan` in this process (serial: one Communicator, the points over `jobs` threads). The scan is
/// a file, or TOML text with relative paths resolved against base_dir. progress: "off" or "lines" (stderr);
/// callback(done, failed, total) after every point, with the GIL held; an exception from it stops the scan and
/// keeps every finished point (resume=True continues). Returns the summary.
py::dict scan(const std::string& path, const std::string& text, const std::string& base_dir, const std::string& out,
              bool resume, int jobs, const std::string& progress, py::object callback) {
  scans::ScanSummary sum;
  {
    py::gil_scoped_release release;
    const scans::ScanConfig config =
        text.empty() ? scans::parse_scan_file(path) : scans::parse_scan_text(text, "scan (dict)", base_dir);
    scans::ScanOptions o;
    o.out = out;
    o.resume = resume;
    o.jobs = jobs;
    o.progress = progress == "lines" ? scans::Progress::Mode::Lines : scans::Progress::Mode::Off;
    if (!callback.is_none())
      o.on_progress = [&callback](std::size_t done, std::size_t failed, std::size_t total) {
        py::gil_scoped_acquire gil;
        callback(done, failed, total);
      };
    scans::Communicator serial;
    sum = scans::run_scan(config, o, serial);
  }
  py::dict d;
  d["points"] = sum.points;
  d["ran"] = sum.ran;
  d["done"] = sum.done;
  d["failed"] = sum.failed;
  d["first_error"] = sum.first_error;
  d["jobs"] = sum.jobs;
  d["wall_s"] = sum.wall_s;
  return d;
}

/// A trained model (photoinj train --out): batched predictions with the ensemble's spread and the calibrated
/// uncertainty.
class PyModel {
 public:
  explicit PyModel(const std::string& path) : model_(surrogate::Model::load(path)), path_(path) {}
  /// images [B, H, W] (float32, the model's size), phase_deg [B], solenoid [B] -> mean, spread, uncertainty [B, 8].
  py::dict predict(py::array_t<float, py::array::c_style | py::array::forcecast> images,
                   py::array_t<double, py::array::c_style | py::array::forcecast> phase_deg,
                   py::array_t<double, py::array::c_style | py::array::forcecast> solenoid) const {
    if (images.ndim() != 3)
      throw InputError(path_ + ": predict takes images of shape [batch, height, width], got " +
                       std::to_string(images.ndim()) + " dimensions");
    const py::ssize_t nb = images.shape(0), h = images.shape(1), w = images.shape(2);
    if (h != model_.image_height() || w != model_.image_width())
      throw InputError(path_ + ": the model takes " + std::to_string(model_.image_height()) + "x" +
                       std::to_string(model_.image_width()) + " images, got " + std::to_string(h) + "x" +
                       std::to_string(w));
    if (phase_deg.ndim() != 1 || solenoid.ndim() != 1 || phase_deg.shape(0) != nb || solenoid.shape(0) != nb)
      throw InputError(path_ + ": phase_deg and solenoid must be 1-D with one value per image (" + std::to_string(nb) +
                       ")");
    std::vector<const float*> ptr(static_cast<std::size_t>(nb));
    for (py::ssize_t i = 0; i < nb; ++i) ptr[static_cast<std::size_t>(i)] = images.data() + i * h * w;
    const std::vector<double> ph(phase_deg.data(), phase_deg.data() + nb), so(solenoid.data(), solenoid.data() + nb);
    std::vector<surrogate::Prediction> pr;
    {
      py::gil_scoped_release release;
      pr = model_.predict_with_spread(ptr, ph, so);
    }
    const auto k = static_cast<py::ssize_t>(model_.n_outputs());
    py::array_t<double> mean({nb, k}), spread({nb, k}), unc({nb, k});
    auto m = mean.mutable_unchecked<2>(), s = spread.mutable_unchecked<2>(), u = unc.mutable_unchecked<2>();
    for (py::ssize_t i = 0; i < nb; ++i)
      for (py::ssize_t j = 0; j < k; ++j) {
        m(i, j) = pr[static_cast<std::size_t>(i)].mean[static_cast<std::size_t>(j)];
        s(i, j) = pr[static_cast<std::size_t>(i)].spread[static_cast<std::size_t>(j)];
        u(i, j) = pr[static_cast<std::size_t>(i)].uncertainty[static_cast<std::size_t>(j)];
      }
    // Guardrails (domain.hpp): per row, whether an input lies outside the training ranges, and per row and output,
    // whether the value is one no beam can have.
    py::array_t<bool> outside(nb), impossible({nb, k});
    auto o = outside.mutable_unchecked<1>();
    auto im = impossible.mutable_unchecked<2>();
    for (py::ssize_t i = 0; i < nb; ++i) {
      const auto si = static_cast<std::size_t>(i);
      o(i) = !surrogate::outside_domain(model_.record.domain, ptr[si], static_cast<int>(h), static_cast<int>(w), ph[si],
                                        so[si])
                  .empty();
      for (py::ssize_t j = 0; j < k; ++j) im(i, j) = false;
      for (const auto& [key, why] :
           surrogate::impossible_outputs(model_.output_keys(), pr[si].mean, model_.record.particles_ref))
        im(i, static_cast<py::ssize_t>(model_.output_index(key))) = true;
    }
    py::dict d;
    d["mean"] = mean;
    d["spread"] = spread;
    d["uncertainty"] = unc;
    d["outside_training"] = outside;
    d["impossible"] = impossible;
    return d;
  }
  /// The controller's search on this model (surrogate/optimize.hpp, `photoinj optimize`) for a laser spec:
  /// objective "min:KEY" / "max:KEY", constraints "KEY>=V" / "KEY<=V"; bounds default to the training domain.
  /// Returns {status, phase_deg, solenoid, objective, beam: {key: (mean, uncertainty)}, evaluations, wall_s}.
  py::dict optimize(const std::string& laser, const std::string& objective, const std::vector<std::string>& constraints,
                    int grid, std::optional<std::array<double, 2>> phase_range,
                    std::optional<std::array<double, 2>> solenoid_range) const {
    surrogate::RequestText text;
    text.objective = objective;
    text.constraints = constraints;
    text.bare_objective = true;
    text.objective_option = "objective";
    text.constraint_option = "constraints";
    surrogate::OptimizeRequest req = surrogate::model_request(model_, path_, text);
    req.grid = grid;
    const auto& d = model_.record.domain;
    req.phase_range_deg = phase_range ? *phase_range
                          : d.known() ? std::array<double, 2>{d.range[0].min, d.range[0].max}
                                      : req.phase_range_deg;
    req.solenoid_range = solenoid_range ? *solenoid_range
                         : d.known()    ? std::array<double, 2>{d.range[1].min, d.range[1].max}
                                        : req.solenoid_range;
    const std::vector<float> image = workflows::render_for_model(model_, path_, laser);
    surrogate::OptimizeResult r;
    {
      py::gil_scoped_release release;
      r = surrogate::optimize(req, surrogate::model_evaluator(model_, image));
    }
    py::dict out;
    out["status"] = surrogate::to_string(r.status);
    out["evaluations"] = r.evaluations;
    out["wall_s"] = r.wall_s;
    if (r.status != surrogate::OptimizeStatus::Optimal) return out;
    out["phase_deg"] = r.optimum.setting.phase_deg;
    out["solenoid"] = r.optimum.setting.solenoid;
    out["objective"] = r.optimum.objective;
    py::dict beam;
    for (const std::string& key : surrogate::available_keys(model_.output_keys())) {
      if (key == "transmission" && !(req.particles_ref > 0)) continue;
      const auto q = surrogate::quantity(key, r.optimum.beam, req.particles_ref);
      beam[key.c_str()] = py::make_tuple(q.mean, q.uncertainty);
    }
    out["beam"] = beam;
    return out;
  }
  /// {key: (min, max)} of the training inputs (domain.hpp); empty when the model records none.
  py::dict training_ranges() const {
    py::dict d;
    if (!model_.record.domain.known()) return d;
    for (std::size_t k = 0; k < surrogate::kDomainInputs; ++k)
      d[py::str(surrogate::domain_keys()[k])] =
          py::make_tuple(model_.record.domain.range[k].min, model_.record.domain.range[k].max);
    return d;
  }
  std::vector<std::string> output_keys() const { return model_.output_keys(); }
  int image_height() const { return model_.image_height(); }
  int image_width() const { return model_.image_width(); }
  std::size_t members() const { return model_.n_members(); }
  bool calibrated() const { return model_.calibrated(); }
  double fov_m() const { return model_.fov_m; }
  std::string screen() const { return model_.record.screen; }

 private:
  surrogate::Model model_;
  std::string path_;
};

}  // namespace

PYBIND11_MODULE(_photoinj, m) {
  m.doc() = "photoinj's C++ libraries (use the package photoinj)";
  // pybind11 tries the translator registered last first: the derived InputError after its base Error.
  py::register_exception<Error>(m, "Error", PyExc_RuntimeError);
  py::register_exception<InputError>(m, "InputError", PyExc_ValueError);
  m.attr("__version__") = std::string(version());

  py::class_<TrackRequest>(m, "TrackRequest")
      .def(py::init<>())
      .def_property(
          "phase_deg", [](const TrackRequest& r) { return r.settings.phase_deg; },
          [](TrackRequest& r, double v) { r.settings.phase_deg = v; })
      .def_property(
          "solenoid", [](const TrackRequest& r) { return r.settings.solenoid; },
          [](TrackRequest& r, double v) { r.settings.solenoid = v; })
      .def_property(
          "laser", [](const TrackRequest& r) { return r.settings.laser; },
          [](TrackRequest& r, const std::string& v) { r.settings.laser = v; })
      .def_property(
          "particles", [](const TrackRequest& r) { return r.settings.particles; },
          [](TrackRequest& r, std::size_t v) { r.settings.particles = v; })
      .def_property(
          "charge_C", [](const TrackRequest& r) { return r.settings.charge_C; },
          [](TrackRequest& r, double v) { r.settings.charge_C = v; })
      .def_property(
          "seed", [](const TrackRequest& r) { return r.settings.seed; },
          [](TrackRequest& r, std::uint64_t v) { r.settings.seed = v; })
      .def_property(
          "space_charge", [](const TrackRequest& r) { return r.settings.space_charge; },
          [](TrackRequest& r, bool v) { r.settings.space_charge = v; })
      .def_property(
          "screens", [](const TrackRequest& r) { return r.settings.screens; },
          [](TrackRequest& r, const std::vector<std::string>& v) { r.settings.screens = v; })
      .def_property(
          "energy_window", [](const TrackRequest& r) { return r.settings.energy_window; },
          [](TrackRequest& r, double v) { r.settings.energy_window = v; })
      .def_property(
          "beam_file", [](const TrackRequest& r) { return r.settings.beam_file; },
          [](TrackRequest& r, const std::string& v) { r.settings.beam_file = v; })
      .def_readwrite("beamline", &TrackRequest::beamline)
      .def_readwrite("sampling", &TrackRequest::sampling)
      .def_readwrite("with_particles", &TrackRequest::with_particles);

  m.def("track", &track, py::arg("request"));
  m.def("field", &field, py::arg("beamline"), py::arg("phase_deg"), py::arg("solenoid"), py::arg("x"), py::arg("y"),
        py::arg("z"), py::arg("t"));
  m.def("scan", &scan, py::arg("path"), py::arg("text"), py::arg("base_dir"), py::arg("out"), py::arg("resume"),
        py::arg("jobs"), py::arg("progress"), py::arg("callback"));
  m.def("render", &render, py::arg("laser"), py::arg("size_px"), py::arg("fov_m"));
  m.def("output_keys", [] { return surrogate::default_output_keys(); });
  m.def("trainable_output_keys", [] { return surrogate::trainable_output_keys(); });

  py::class_<PyModel>(m, "Model")
      .def(py::init<const std::string&>(), py::arg("path"))
      .def("predict", &PyModel::predict, py::arg("images"), py::arg("phase_deg"), py::arg("solenoid"))
      .def("optimize", &PyModel::optimize, py::arg("laser"), py::arg("objective"),
           py::arg("constraints") = std::vector<std::string>{}, py::arg("grid") = 101,
           py::arg("phase_range") = py::none(), py::arg("solenoid_range") = py::none())
      .def_property_readonly("training_ranges", &PyModel::training_ranges)
      .def_property_readonly("output_keys", &PyModel::output_keys)
      .def_property_readonly("image_height", &PyModel::image_height)
      .def_property_readonly("image_width", &PyModel::image_width)
      .def_property_readonly("members", &PyModel::members)
      .def_property_readonly("calibrated", &PyModel::calibrated)
      .def_property_readonly("fov_m", &PyModel::fov_m)
      .def_property_readonly("screen", &PyModel::screen);
}
