// SPDX-License-Identifier: GPL-3.0-or-later
// `photoinj control --controller C.h5 (--laser SPEC | --family SCAN.toml) [--model M.h5] [--check] [--json]`: the
// neural controller's gun phase and solenoid for a laser spot, the surrogate's beam there with its uncertainty, and
// whether the choice is to be trusted (docs/optimize.md, "The neural controller").
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/surrogate/controller.hpp"
#include "photoinj/surrogate/model.hpp"
#include "photoinj/surrogate/optimize.hpp"
#include "photoinj/workflows/controller.hpp"
#include "photoinj/workflows/optimize.hpp"

namespace {

namespace sg = photoinj::surrogate;
using photoinj::InputError;

struct ControlArgs {
  std::string controller, model, laser, family;
  std::size_t images = 0;
  std::uint64_t family_seed = 0;
  bool check = false, json = false;
  int check_grid = 101;
  double uncertainty_fraction = 0.25;
};

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

nlohmann::ordered_json beam_json(const sg::Prediction& p, double particles_ref, bool ensemble, bool calibrated) {
  nlohmann::ordered_json mean = nlohmann::ordered_json::object(), spread = mean, u = mean;
  for (const std::string& key : sg::available_keys(*p.keys)) {
    if (key == "transmission" && !(particles_ref > 0)) continue;
    const sg::QuantityValue q = sg::quantity(key, p, particles_ref);
    mean[key] = q.mean;
    spread[key] = q.spread;
    u[key] = q.uncertainty;
  }
  nlohmann::ordered_json j = {{"mean", mean}};
  if (ensemble) j["spread"] = spread;
  if (calibrated) j["uncertainty"] = u;
  return j;
}

void run(const ControlArgs& a, const CLI::App& cmd) {
  using namespace photoinj;
  if (cmd.count("--laser") == cmd.count("--family"))
    throw InputError("control: give either --laser SPEC or --family SCAN.toml");
  if (cmd.count("--laser") && (cmd.count("--images") || cmd.count("--family-seed")))
    throw InputError("control: --images and --family-seed go with --family, not --laser");
  const sg::Controller c = sg::Controller::load(a.controller);
  const std::string model_path = a.model.empty() ? c.record.model_file : a.model;
  if (model_path.empty() || !std::filesystem::is_regular_file(model_path))
    throw InputError((a.model.empty() ? "--controller " + a.controller + ": its surrogate '" + model_path +
                                            "' is not a readable file (give --model M.h5)"
                                      : "--model " + model_path + ": file not found"));
  const sg::Model model = sg::Model::load(model_path);
  if (!c.record.model_sha256.empty() && sg::sha256_file(model_path) != c.record.model_sha256)
    std::fprintf(stderr,
                 "control: note: %s is not the surrogate the controller was trained on (SHA-256 differs from %s's "
                 "record); its labels came from another model\n",
                 model_path.c_str(), a.controller.c_str());
  if (c.image_height() != model.image_height() || c.image_width() != model.image_width() ||
      std::abs(c.fov_m - model.fov_m) > 1e-12 * std::max(1.0, std::abs(model.fov_m)))
    throw InputError("--model " + model_path + ": takes " + std::to_string(model.image_height()) + "x" +
                     std::to_string(model.image_width()) + " images of field of view " + std::to_string(model.fov_m) +
                     " m, the controller " + std::to_string(c.image_height()) + "x" + std::to_string(c.image_width()) +
                     " of " + std::to_string(c.fov_m) + " m");

  std::vector<std::string> specs;
  if (!a.laser.empty()) {
    specs = {a.laser};
  } else {
    const std::optional<std::uint64_t> fseed =
        cmd.count("--family-seed") ? std::optional<std::uint64_t>(a.family_seed) : std::nullopt;
    specs = workflows::family_members(a.family, a.images, fseed).specs;
  }
  const std::vector<std::vector<float>> images = workflows::render_all_for_model(model, model_path, specs);

  sg::ControlOptions opt;
  opt.check = a.check;
  opt.check_grid = a.check_grid;
  opt.uncertainty_fraction = a.uncertainty_fraction;
  std::vector<sg::ControlResult> res;
  for (const auto& img : images) res.push_back(sg::apply_controller(c, model, img, opt));
  // The controller alone on the whole batch at once (one Network::predict), per image.
  std::vector<const float*> ptrs;
  for (const auto& img : images) ptrs.push_back(img.data());
  // The median of five runs (the first pays for the network's workspaces).
  std::vector<double> batch_s;
  for (int k = 0; k < 5; ++k) {
    const auto tb = std::chrono::steady_clock::now();
    (void)c.predict(ptrs);
    batch_s.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - tb).count());
  }
  const double batch_per_image_s = median(batch_s) / double(images.size());

  const sg::OptimizeRequest req = sg::controller_request(c, model, a.check_grid);
  const double pref = req.particles_ref;
  const bool ensemble = model.n_members() > 1, calibrated = model.calibrated();
  std::vector<double> ctl_s, dp, ds, gap, search_s;
  std::size_t unsure = 0;
  for (const auto& r : res) {
    ctl_s.push_back(r.controller_wall_s);
    unsure += r.unsure ? 1 : 0;
    if (r.checked && r.search.status == sg::OptimizeStatus::Optimal) {
      dp.push_back(std::abs(r.setting.phase_deg - r.search.optimum.setting.phase_deg));
      ds.push_back(std::abs(r.setting.solenoid - r.search.optimum.setting.solenoid));
      gap.push_back(r.objective_gap);
      search_s.push_back(r.search.wall_s);
    }
  }
  auto stats = [](const std::vector<double>& v) {
    double mean = 0, mx = v.empty() ? std::nan("") : -INFINITY;
    for (double x : v) {
      mean += x;
      mx = std::max(mx, x);
    }
    return std::array<double, 3>{v.empty() ? std::nan("") : mean / double(v.size()), median(v), mx};
  };

  if (a.json) {
    nlohmann::ordered_json out = nlohmann::ordered_json::array();
    for (std::size_t i = 0; i < res.size(); ++i) {
      const auto& r = res[i];
      nlohmann::ordered_json j;
      j["laser"] = specs[i];
      j["phase_deg"] = r.setting.phase_deg;
      j["solenoid"] = r.setting.solenoid;
      j["objective"] = {
          {"key", req.objective.key}, {"value", r.objective.mean}, {"uncertainty", r.objective_uncertainty}};
      j["beam"] = beam_json(r.beam, pref, ensemble, calibrated);
      j["unsure"] = r.unsure;
      nlohmann::ordered_json why = nlohmann::ordered_json::array();
      for (auto w : r.reasons) why.push_back(sg::to_string(w));
      j["reasons"] = why;
      j["messages"] = r.messages;
      j["controller_wall_s"] = r.controller_wall_s;
      j["surrogate_wall_s"] = r.surrogate_wall_s;
      if (r.checked) {
        nlohmann::ordered_json s = {{"status", sg::to_string(r.search.status)}, {"wall_s", r.search.wall_s}};
        if (r.search.status == sg::OptimizeStatus::Optimal) {
          s["phase_deg"] = r.search.optimum.setting.phase_deg;
          s["solenoid"] = r.search.optimum.setting.solenoid;
          s["objective"] = r.search.optimum.objective;
          s["objective_gap"] = r.objective_gap;
        }
        j["check"] = s;
      }
      out.push_back(j);
    }
    nlohmann::ordered_json top;
    top["controller"] = a.controller;
    top["model"] = model_path;
    top["objective"] = req.objective.text();
    top["constraints"] = c.record.constraints;
    top["bounds"] = {{"phase_deg", c.phase_range_deg}, {"solenoid", c.solenoid_range}};
    top["uncertainty_fraction"] = a.uncertainty_fraction;
    top["images"] = out;
    top["summary"] = {{"images", res.size()},
                      {"unsure", unsure},
                      {"controller_wall_s_median", median(ctl_s)},
                      {"controller_batch_wall_s_per_image", batch_per_image_s}};
    if (a.check) {
      const auto p = stats(dp), s = stats(ds), g = stats(gap);
      top["summary"]["checked"] = gap.size();
      top["summary"]["phase_abs_diff_deg"] = {{"mean", p[0]}, {"median", p[1]}, {"max", p[2]}};
      top["summary"]["solenoid_abs_diff"] = {{"mean", s[0]}, {"median", s[1]}, {"max", s[2]}};
      top["summary"]["objective_gap"] = {{"mean", g[0]}, {"median", g[1]}, {"max", g[2]}};
      top["summary"]["search_wall_s_median"] = median(search_s);
    }
    std::cout << top.dump(2) << "\n";
    return;
  }
  std::printf("control at %s: %s%s", model.record.screen.c_str(), req.objective.text().c_str(),
              c.record.constraints.empty() ? "" : " subject to ");
  for (std::size_t i = 0; i < c.record.constraints.size(); ++i)
    std::printf("%s%s", i ? ", " : "", c.record.constraints[i].c_str());
  std::printf("; bounds phase [%g, %g] deg, solenoid [%g, %g]; surrogate %s\n", c.phase_range_deg[0],
              c.phase_range_deg[1], c.solenoid_range[0], c.solenoid_range[1], model_path.c_str());
  if (res.size() == 1) {
    const auto& r = res[0];
    std::printf("laser %s\nsetting: phase %.4f deg, solenoid %.5f (controller %.3f ms)\n", specs[0].c_str(),
                r.setting.phase_deg, r.setting.solenoid, 1e3 * r.controller_wall_s);
    std::printf("%-13s %14s%s%s\n", "param", "surrogate", ensemble ? "         spread" : "",
                calibrated ? "    uncertainty" : "");
    for (const std::string& key : sg::available_keys(*r.beam.keys)) {
      if (key == "transmission" && !(pref > 0)) continue;
      const sg::QuantityValue q = sg::quantity(key, r.beam, pref);
      std::printf("%-13s %14.6g", key.c_str(), q.mean);
      if (ensemble) std::printf(" %14.3g", q.spread);
      if (calibrated) std::printf(" %14.3g", q.uncertainty);
      std::printf("\n");
    }
    std::printf("unsure: %s\n", r.unsure ? "yes" : "no");
    for (const auto& m : r.messages) std::printf("  %s\n", m.c_str());
    if (r.checked) {
      if (r.search.status == sg::OptimizeStatus::Optimal)
        std::printf(
            "check: the search (%d x %d + refinement, %.3f s) finds phase %.4f deg, solenoid %.5f: %s = %.6g; the "
            "controller's choice is %+.2f%% %s\n",
            a.check_grid, a.check_grid, r.search.wall_s, r.search.optimum.setting.phase_deg,
            r.search.optimum.setting.solenoid, req.objective.key.c_str(), r.search.optimum.objective,
            100.0 * r.objective_gap, r.objective_gap >= 0 ? "worse" : "better (the search ended in another basin)");
      else
        std::printf("check: the search finds no feasible setting\n");
    }
    std::fflush(stdout);
    return;
  }
  std::printf("%4s %10s %10s %12s %9s %10s %10s %9s  %s\n", "#", "phase_deg", "solenoid", req.objective.key.c_str(),
              "u/value", "opt_phase", "opt_sol", "gap", "unsure");
  for (std::size_t i = 0; i < res.size(); ++i) {
    const auto& r = res[i];
    std::printf("%4zu %10.4f %10.5f %12.5g %9.3g", i, r.setting.phase_deg, r.setting.solenoid, r.objective.mean,
                r.objective_uncertainty / std::abs(r.objective.mean));
    if (r.checked && r.search.status == sg::OptimizeStatus::Optimal)
      std::printf(" %10.4f %10.5f %+8.2f%%", r.search.optimum.setting.phase_deg, r.search.optimum.setting.solenoid,
                  100.0 * r.objective_gap);
    else
      std::printf(" %10s %10s %9s", "-", "-", "-");
    std::string why;
    for (auto w : r.reasons) why += (why.empty() ? "" : ",") + std::string(sg::to_string(w));
    std::printf("  %s\n", r.unsure ? why.c_str() : "no");
  }
  std::printf("images %zu, unsure %zu; controller %.3f ms per image (median, one at a time), %.3f ms in one batch\n",
              res.size(), unsure, 1e3 * median(ctl_s), 1e3 * batch_per_image_s);
  if (a.check) {
    const auto p = stats(dp), s = stats(ds), g = stats(gap);
    std::printf(
        "against the search (%zu optimal): |phase difference| mean %.3g, median %.3g, max %.3g deg; |solenoid "
        "difference| mean %.3g, median %.3g, max %.3g; objective gap mean %+.2f%%, median %+.2f%%, max %+.2f%%; "
        "search %.3f s per image (median)\n",
        gap.size(), p[0], p[1], p[2], s[0], s[1], s[2], 100 * g[0], 100 * g[1], 100 * g[2], median(search_s));
  }
  std::fflush(stdout);
}

void setup(CLI::App& root) {
  auto a = std::make_shared<ControlArgs>();
  CLI::App* cmd = root.add_subcommand(
      "control",
      "Apply a neural controller (train-controller) to a laser spot: its gun phase and solenoid, the surrogate's "
      "beam there with its uncertainty, and an 'unsure' flag with the reasons (the image outside the surrogate's "
      "training domain, the setting outside the controller's bounds, a constraint broken, the objective's "
      "uncertainty above a fraction of it); --check compares with the surrogate's search.");
  cmd->add_option("--controller", a->controller, "Controller file (photoinj train-controller --out)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--laser", a->laser, "Laser spec, rendered as predict --laser renders it");
  cmd->add_option("--family", a->family, "Or: every member of this scan file's [laser_family]");
  cmd->add_option("--images", a->images, "With --family: the first N members (default: the file's count)")
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--family-seed", a->family_seed, "With --family: draw it with this seed instead of the file's")
      ->check(photoinj::cli::unsigned_integer(std::numeric_limits<std::int64_t>::max()));
  cmd->add_option("--model", a->model, "Surrogate model file (default: the one the controller records)");
  cmd->add_flag("--check", a->check, "Also run the surrogate's search (optimize) and report the objective's gap");
  cmd->add_option("--check-grid", a->check_grid, "Sweep points per axis of --check's search (default 101)")
      ->check(CLI::Range(2, 2001));
  cmd->add_option("--uncertainty-fraction", a->uncertainty_fraction,
                  "Unsure when the objective's calibrated uncertainty at the choice exceeds this fraction of its "
                  "value (default 0.25)")
      ->check(CLI::PositiveNumber);
  cmd->add_flag("--json", a->json, "Print one JSON object");
  cmd->callback([a, cmd] { run(*a, *cmd); });
}

static photoinj::cli::Registration reg(86, &setup);

}  // namespace
