// SPDX-License-Identifier: GPL-3.0-or-later
// `photoinj optimize --model M.h5 --laser SPEC --objective min:KEY [--constraint KEY>=V]... [--front KEY]
// [--verify] [--json]`: the gun phase and solenoid strength that optimize a beam parameter for a laser spot, on
// the surrogate (or, as the baseline, on the tracker), with docs/surrogate.md, "optimize", as the reference.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/output.hpp"
#include "photoinj/physics/tracking_config.hpp"
#include "photoinj/surrogate/domain.hpp"
#include "photoinj/surrogate/model.hpp"
#include "photoinj/surrogate/optimize.hpp"
#include "photoinj/workflows/optimize.hpp"

namespace {

namespace sg = photoinj::surrogate;
using photoinj::InputError;

struct OptimizeArgs {
  std::string model, laser, objective, front, on = "surrogate";
  std::vector<std::string> constraints;
  std::string phase_range, solenoid_range;
  int grid = 0;  ///< 0: 101 on the surrogate, 11 on the tracker
  double constraint_sigmas = 0.0;
  long long particles = 0;  ///< tracker runs: 0 = the training scan's
  bool verify = false, json = false;
  std::string landscape;  ///< --landscape FILE.csv: every sweep point
};

/// "A,B" -> {A, B}: two finite numbers, A < B, inside [lo, hi] (lo_open: strictly above lo).
std::array<double, 2> parse_range(const std::string& text, const std::string& option, double lo, double hi,
                                  bool lo_open) {
  const std::string where = option + " '" + text + "'";
  const auto comma = text.find(',');
  if (comma == std::string::npos) throw InputError(where + ": expected MIN,MAX (two numbers)");
  std::array<double, 2> r{};
  const std::string parts[2] = {text.substr(0, comma), text.substr(comma + 1)};
  for (int k = 0; k < 2; ++k) {
    char* end = nullptr;
    r[k] = std::strtod(parts[k].c_str(), &end);
    if (parts[k].empty() || end != parts[k].c_str() + parts[k].size() || !std::isfinite(r[k]))
      throw InputError(where + ": '" + parts[k] + "' is not a finite number");
  }
  char bounds[96];
  std::snprintf(bounds, sizeof bounds, "%s%g, %g]", lo_open ? "(" : "[", lo, hi);
  for (double v : r)
    if ((lo_open ? !(v > lo) : v < lo) || v > hi)
      throw InputError(where + ": " + std::to_string(v) + " is outside " + bounds);
  if (!(r[0] < r[1])) throw InputError(where + ": the range is empty (MIN must be below MAX)");
  return r;
}

/// The quantities shown for a beam of the outputs `outputs`: those, then the derived ones the model can give.
std::vector<std::string> shown_keys(const std::vector<std::string>& outputs, double particles_ref) {
  std::vector<std::string> k;
  for (const std::string& key : sg::available_keys(outputs))
    if (key != "transmission" || particles_ref > 0) k.push_back(key);
  return k;
}

nlohmann::ordered_json beam_json(const sg::Prediction& p, double particles_ref, bool ensemble, bool calibrated) {
  nlohmann::ordered_json mean = nlohmann::ordered_json::object(), spread = mean, u = mean;
  for (const std::string& key : shown_keys(*p.keys, particles_ref)) {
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

/// The keys the request names (objective, constraints, front), each once, in that order.
std::vector<std::string> request_keys(const sg::OptimizeRequest& r) {
  std::vector<std::string> k{r.objective.key};
  auto add = [&k](const std::string& key) {
    if (!key.empty() && std::find(k.begin(), k.end(), key) == k.end()) k.push_back(key);
  };
  for (const auto& c : r.constraints) add(c.key);
  add(r.front.key);
  return k;
}

struct VerifyPoint {
  std::string label;
  sg::Setting setting;
  sg::Prediction surrogate, tracker;
  bool tracker_feasible = false;
};

void run(const OptimizeArgs& a, const CLI::App& cmd) {
  // Before any work: --landscape is not the model and is a regular file or absent.
  photoinj::refuse_overwriting_inputs({"--landscape", a.landscape}, {{"--model", a.model}});
  using namespace photoinj;
  const sg::Model model = sg::Model::load(a.model);
  const std::string& screen = model.record.screen;
  const bool on_tracker = a.on == "tracker";

  sg::RequestText text;
  text.objective = a.objective;
  text.constraints = a.constraints;
  text.front = a.front;
  sg::OptimizeRequest req = sg::model_request(model, a.model, text);

  // Bounds: the model's training domain unless overridden (outside it the surrogate extrapolates).
  const sg::TrainingDomain& dom = model.record.domain;
  std::string bounds_source = "the model's training domain";
  if (cmd.count("--phase-range"))
    req.phase_range_deg = parse_range(a.phase_range, "--phase-range", -180.0, 180.0, false);
  else if (dom.range[0].known())
    req.phase_range_deg = {dom.range[0].min, dom.range[0].max};
  else
    throw InputError("--phase-range: " + a.model + " records no training ranges; give --phase-range MIN,MAX");
  if (cmd.count("--solenoid-range"))
    req.solenoid_range = parse_range(a.solenoid_range, "--solenoid-range", 0.0, 1e3, true);
  else if (dom.range[1].known())
    req.solenoid_range = {dom.range[1].min, dom.range[1].max};
  else
    throw InputError("--solenoid-range: " + a.model + " records no training ranges; give --solenoid-range MIN,MAX");
  if (cmd.count("--phase-range") && cmd.count("--solenoid-range"))
    bounds_source = "as given";
  else if (cmd.count("--phase-range") || cmd.count("--solenoid-range"))
    bounds_source = "as given, and the model's training domain for the other";
  req.grid = a.grid > 0 ? a.grid : (on_tracker ? 11 : 101);
  req.constraint_sigmas = a.constraint_sigmas;

  const std::vector<float> image = workflows::render_for_model(model, a.model, a.laser);
  // Tracker runs (the baseline, --verify): the training scan's settings where its dataset still reads.
  workflows::TrackerSetup setup;
  if (on_tracker || a.verify) {
    setup = workflows::tracker_setup(model);
    if (a.particles > 0) setup.config.particles = a.particles;
  }
  sg::Evaluator evaluate;
  if (on_tracker) {
    // A track costs about a second, so the baseline evaluates the whole coarse sweep as one parallel batch and
    // refines once, to a hundredth of its (coarse) step.
    evaluate = workflows::tracker_evaluator(setup, a.laser, model.output_keys());
    req.batch = static_cast<std::size_t>(req.grid) * static_cast<std::size_t>(req.grid);
    req.refine_starts = 1;
    req.refine_tolerance = 1e-2;
    req.refine_max_evaluations = 60;
  } else {
    evaluate = sg::model_evaluator(model, image);
  }
  req.keep_sweep = !a.landscape.empty();
  const sg::OptimizeResult res = sg::optimize(req, evaluate);
  if (!a.landscape.empty()) {
    // The objective's landscape over the bounds (tools/plots/optimize_landscape.py draws it), with the optimum.
    std::string csv = "phase_deg,solenoid," + req.objective.key + "," + req.objective.key + "_uncertainty,feasible\n";
    char line[256];
    for (std::size_t i = 0; i < res.sweep.size(); ++i) {
      const auto& e = res.sweep[i];
      const sg::QuantityValue q = sg::quantity(req.objective.key, e.beam, req.particles_ref);
      std::snprintf(line, sizeof line, "%.17g,%.17g,%.17g,%.17g,%d\n", e.setting.phase_deg, e.setting.solenoid, q.mean,
                    q.uncertainty, res.sweep_feasible[i] ? 1 : 0);
      csv += line;
    }
    photoinj::write_text_atomically(a.landscape, csv, "--landscape");
  }
  const bool optimal = res.status == sg::OptimizeStatus::Optimal;
  const bool ensemble = !on_tracker && model.n_members() > 1, calibrated = !on_tracker && model.calibrated();

  // Guardrails (domain.hpp), as predict gives them: the image outside the training images' statistics, and an
  // impossible beam at the optimum.
  const sg::Setting at = optimal ? res.optimum.setting : sg::Setting{req.phase_range_deg[0], req.solenoid_range[0]};
  for (const auto& o : sg::outside_domain(model.record.domain, image.data(), model.image_height(), model.image_width(),
                                          at.phase_deg, at.solenoid))
    std::fprintf(stderr, "optimize: warning: %s: the surrogate extrapolates\n", o.message().c_str());
  if (optimal && !on_tracker)
    for (const auto& [key, why] :
         sg::impossible_outputs(*res.optimum.beam.keys, res.optimum.beam.mean, req.particles_ref))
      std::fprintf(stderr, "optimize: warning: at the optimum %s = %s is impossible for a beam\n", key.c_str(),
                   why.c_str());

  // --verify: the optimum and its four neighbours one sweep step away, on the surrogate and on the tracker.
  std::vector<VerifyPoint> verify;
  double verify_wall_s = 0;
  if (a.verify && optimal) {
    const sg::Setting o = res.optimum.setting;
    const double dp = res.phase_step_deg, ds = res.solenoid_step;
    auto add = [&verify](const char* label, sg::Setting s) {
      VerifyPoint v;
      v.label = label;
      v.setting = s;
      verify.push_back(v);
    };
    // Neighbours outside the search bounds (an optimum on a bound) are left out: the bounds are the model's
    // training domain by default, where the comparison means something.
    const auto inside = [&req](sg::Setting t) {
      const double ep = 1e-9 * (req.phase_range_deg[1] - req.phase_range_deg[0]);
      const double es = 1e-9 * (req.solenoid_range[1] - req.solenoid_range[0]);
      return t.phase_deg >= req.phase_range_deg[0] - ep && t.phase_deg <= req.phase_range_deg[1] + ep &&
             t.solenoid >= req.solenoid_range[0] - es && t.solenoid <= req.solenoid_range[1] + es;
    };
    add("optimum", o);
    for (const auto& [label, t] : {std::pair<const char*, sg::Setting>{"phase-step", {o.phase_deg - dp, o.solenoid}},
                                   {"phase+step", {o.phase_deg + dp, o.solenoid}},
                                   {"solenoid-step", {o.phase_deg, o.solenoid - ds}},
                                   {"solenoid+step", {o.phase_deg, o.solenoid + ds}}})
      if (inside(t)) add(label, t);
    std::vector<sg::Setting> s;
    for (const auto& v : verify) s.push_back(v.setting);
    const auto surrogate = sg::model_evaluator(model, image)(s);
    const auto t0 = std::chrono::steady_clock::now();
    const auto tracker = workflows::tracker_evaluator(setup, a.laser, model.output_keys())(s);
    verify_wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (std::size_t i = 0; i < verify.size(); ++i) {
      verify[i].surrogate = surrogate[i];
      verify[i].tracker = tracker[i];
      verify[i].tracker_feasible = sg::feasible(req, tracker[i]);
    }
  }
  const std::vector<std::string> keys = request_keys(req);
  auto cost_on_tracker = [&](const VerifyPoint& v) {
    return v.tracker_feasible ? req.objective.cost(v.tracker, req.particles_ref) : INFINITY;
  };
  bool tracker_agrees = !verify.empty() && verify[0].tracker_feasible;
  for (std::size_t i = 1; i < verify.size(); ++i)
    tracker_agrees &= cost_on_tracker(verify[0]) <= cost_on_tracker(verify[i]);

  if (a.json) {
    nlohmann::ordered_json j;
    j["status"] = sg::to_string(res.status);
    j["on"] = on_tracker ? "tracker" : "surrogate";
    j["model"] = a.model;
    j["screen"] = screen;
    j["laser"] = a.laser;
    j["objective"] = req.objective.text();
    nlohmann::ordered_json cons = nlohmann::ordered_json::array();
    for (const auto& c : req.constraints) cons.push_back(c.text());
    j["constraints"] = cons;
    j["constraint_sigmas"] = req.constraint_sigmas;
    j["bounds"] = {{"phase_deg", req.phase_range_deg}, {"solenoid", req.solenoid_range}, {"source", bounds_source}};
    j["grid"] = req.grid;
    j["steps"] = {{"phase_deg", res.phase_step_deg}, {"solenoid", res.solenoid_step}};
    if (on_tracker || a.verify)
      j["tracker_settings"] = {{"source", setup.source},
                               {"beamline", setup.config.beamline},
                               {"particles", setup.config.particles},
                               {"charge_C", setup.config.charge_C},
                               {"space_charge", setup.config.space_charge},
                               {"sampling", physics::sampling_name(setup.config.sampling)},
                               {"energy_window", setup.config.energy_window},
                               {"seed", setup.config.seed}};
    if (optimal) {
      auto point = [&](const sg::EvaluatedSetting& e) {
        nlohmann::ordered_json p = {
            {"phase_deg", e.setting.phase_deg}, {"solenoid", e.setting.solenoid}, {"objective", e.objective}};
        p["beam"] = beam_json(e.beam, req.particles_ref, ensemble, calibrated);
        return p;
      };
      j["optimum"] = point(res.optimum);
      j["optimum"]["at_bound"] = {{"phase_deg", res.at_bound[0]}, {"solenoid", res.at_bound[1]}};
      j["best_sweep"] = point(res.best_sweep);
    }
    j["evaluations"] = {{"total", res.evaluations}, {"sweep", res.sweep_points}, {"refine", res.refine_evaluations}};
    j["feasible_sweep_points"] = res.feasible_sweep_points;
    j["wall_s"] = res.wall_s;
    j["sweep_wall_s"] = res.sweep_wall_s;
    nlohmann::ordered_json reach = nlohmann::ordered_json::array();
    for (const auto& r : res.reach)
      reach.push_back({{"constraint", r.constraint.text()}, {"best", r.best}, {"satisfied", r.satisfied}});
    j["constraint_reach"] = reach;
    if (!req.front.key.empty()) {
      nlohmann::ordered_json f = nlohmann::ordered_json::array();
      for (const auto& p : res.front)
        f.push_back({{"phase_deg", p.setting.phase_deg},
                     {"solenoid", p.setting.solenoid},
                     {req.objective.key, p.objective},
                     {req.front.key, p.front}});
      j["front"] = {{"objective", req.objective.text()}, {"front", req.front.text()}, {"points", f}};
    }
    if (!verify.empty()) {
      nlohmann::ordered_json pts = nlohmann::ordered_json::array();
      for (const auto& v : verify) {
        nlohmann::ordered_json s = nlohmann::ordered_json::object(), t = s;
        for (const std::string& key : shown_keys(req.output_keys, req.particles_ref)) {
          s[key] = sg::quantity(key, v.surrogate, req.particles_ref).mean;
          t[key] = sg::quantity(key, v.tracker, req.particles_ref).mean;
        }
        pts.push_back({{"label", v.label},
                       {"phase_deg", v.setting.phase_deg},
                       {"solenoid", v.setting.solenoid},
                       {"surrogate", s},
                       {"tracker", t},
                       {"tracker_feasible", v.tracker_feasible}});
      }
      j["verify"] = {
          {"points", pts}, {"tracker_optimum_best_of_neighbours", tracker_agrees}, {"wall_s", verify_wall_s}};
    }
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("optimize on the %s at %s: laser %s, %s", on_tracker ? "tracker" : "surrogate", screen.c_str(),
                a.laser.c_str(), req.objective.text().c_str());
    for (std::size_t i = 0; i < req.constraints.size(); ++i)
      std::printf("%s%s", i == 0 ? " subject to " : ", ", req.constraints[i].text().c_str());
    if (req.constraint_sigmas > 0) std::printf(" (with a margin of %g uncertainties)", req.constraint_sigmas);
    std::printf("\nbounds: phase [%g, %g] deg, solenoid [%g, %g] (%s); sweep %d x %d (steps %.4g deg, %.4g)\n",
                req.phase_range_deg[0], req.phase_range_deg[1], req.solenoid_range[0], req.solenoid_range[1],
                bounds_source.c_str(), req.grid, req.grid, res.phase_step_deg, res.solenoid_step);
    if (on_tracker || a.verify)
      std::printf("tracker: %s, %lld particles, %g C, space charge %s, seed %llu (%s)\n", setup.config.beamline.c_str(),
                  static_cast<long long>(setup.config.particles), setup.config.charge_C,
                  setup.config.space_charge ? "on" : "off", static_cast<unsigned long long>(setup.config.seed),
                  setup.source.c_str());
    std::printf("status: %s (%zu of %zu sweep points feasible)\n", sg::to_string(res.status), res.feasible_sweep_points,
                res.sweep_points);
    if (optimal) {
      const auto& o = res.optimum;
      std::printf(
          "optimum: phase %.4f deg, solenoid %.5f: %s = %.6g%s%s   (best sweep point: phase %.4g deg, "
          "solenoid %.4g: %.6g)\n",
          o.setting.phase_deg, o.setting.solenoid, req.objective.key.c_str(), o.objective,
          res.at_bound[0] ? "  [phase on a bound]" : "", res.at_bound[1] ? "  [solenoid on a bound]" : "",
          res.best_sweep.setting.phase_deg, res.best_sweep.setting.solenoid, res.best_sweep.objective);
      std::printf("%-13s %14s%s%s\n", "param", on_tracker ? "tracker" : "surrogate", ensemble ? "         spread" : "",
                  calibrated ? "    uncertainty" : "");
      for (const std::string& key : shown_keys(req.output_keys, req.particles_ref)) {
        const sg::QuantityValue q = sg::quantity(key, o.beam, req.particles_ref);
        std::printf("%-13s %14.6g", key.c_str(), q.mean);
        if (ensemble) std::printf(" %14.3g", q.spread);
        if (calibrated) std::printf(" %14.3g", q.uncertainty);
        std::printf("\n");
      }
    } else {
      std::printf("no sweep setting satisfies every constraint; over the sweep:\n");
      for (const auto& r : res.reach)
        std::printf("  %-28s %s %.6g, satisfied at %zu of %zu points\n", r.constraint.text().c_str(),
                    r.constraint.relation == sg::Relation::AtLeast ? "largest" : "smallest", r.best, r.satisfied,
                    res.sweep_points);
    }
    std::printf("evaluations: %zu sweep + %zu refinement = %zu; wall %.3f s (sweep %.3f s)\n", res.sweep_points,
                res.refine_evaluations, res.evaluations, res.wall_s, res.sweep_wall_s);
    if (!req.front.key.empty()) {
      std::printf("Pareto front of %s and %s over the feasible sweep points (%zu points):\n",
                  req.objective.text().c_str(), req.front.text().c_str(), res.front.size());
      std::printf("  %10s %10s %14s %14s\n", "phase_deg", "solenoid", req.objective.key.c_str(), req.front.key.c_str());
      for (const auto& p : res.front)
        std::printf("  %10.4g %10.4g %14.6g %14.6g\n", p.setting.phase_deg, p.setting.solenoid, p.objective, p.front);
    }
    if (!verify.empty()) {
      std::printf("verify (tracker %.1f s): surrogate | tracker\n  %-14s %10s %10s", verify_wall_s, "point",
                  "phase_deg", "solenoid");
      for (const std::string& key : keys) std::printf(" %27s", key.c_str());
      std::printf("  feasible\n");
      for (const auto& v : verify) {
        std::printf("  %-14s %10.4f %10.5f", v.label.c_str(), v.setting.phase_deg, v.setting.solenoid);
        for (const std::string& key : keys)
          std::printf(" %13.5g|%-13.5g", sg::quantity(key, v.surrogate, req.particles_ref).mean,
                      sg::quantity(key, v.tracker, req.particles_ref).mean);
        std::printf("  %s\n", v.tracker_feasible ? "yes" : "no");
      }
      std::printf("on the tracker the optimum is feasible and no worse than its neighbours: %s\n",
                  tracker_agrees ? "yes" : "no");
    }
  }
  std::fflush(stdout);
  if (!optimal) {
    std::string cons;
    for (const auto& c : req.constraints) cons += (cons.empty() ? "" : ", ") + c.text();
    throw InputError("optimize: infeasible: no setting of the " + std::to_string(req.grid) + " x " +
                     std::to_string(req.grid) + " sweep satisfies " + cons);
  }
}

void setup(CLI::App& root) {
  auto a = std::make_shared<OptimizeArgs>();
  CLI::App* cmd = root.add_subcommand(
      "optimize",
      "Find the gun phase and solenoid strength that minimize or maximize a beam parameter for a laser spot, "
      "under constraints, on the surrogate: a dense batched sweep of the bounds, then a bounded Nelder-Mead "
      "refinement from the best feasible sweep points (docs/surrogate.md, \"optimize\").");
  cmd->add_option("--model", a->model, "Model file (photoinj train --out)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--laser", a->laser, "Laser spec, e.g. tophat:r=1.2mm (rendered as predict --laser renders it)")
      ->required();
  cmd->add_option("--objective", a->objective,
                  "min:KEY or max:KEY[@SCREEN]; KEY one of n_particles, emit_nx_m, emit_ny_m, alpha_x, alpha_y, "
                  "beta_x_m, beta_y_m, energy_MeV, emit_n_m (mean of x and y), transmission (n_particles over "
                  "the particles launched)")
      ->required();
  cmd->add_option("--constraint", a->constraints, "KEY>=V or KEY<=V (repeatable), e.g. transmission>=0.95");
  cmd->add_option("--phase-range", a->phase_range,
                  "MIN,MAX of the gun phase, deg, inside [-180, 180] (default: the model's training range)");
  cmd->add_option("--solenoid-range", a->solenoid_range,
                  "MIN,MAX of the relative solenoid strength, > 0 (default: the model's training range)");
  cmd->add_option("--grid", a->grid, "Sweep points per axis, >= 2 (default 101; 11 with --on tracker)")
      ->check(CLI::Range(2, 2001));
  cmd->add_option("--landscape", a->landscape,
                  "Also write every sweep point (phase_deg, solenoid, the objective's value and uncertainty, "
                  "feasible 0/1) as CSV to this file (written beside and renamed; never --model)");
  cmd->add_option("--front", a->front,
                  "Second objective KEY (or min:KEY, max:KEY; bare: max for n_particles, transmission, energy_MeV, "
                  "min otherwise): print the Pareto front of the objective and KEY over the feasible sweep points");
  cmd->add_option("--constraint-sigmas", a->constraint_sigmas,
                  "Test constraints on mean -/+ K x the calibrated uncertainty (the spread when uncalibrated), "
                  "K >= 0 (default 0: on the mean)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--on", a->on,
                  "surrogate (default), or tracker: the same search with the tracker as the evaluator (the "
                  "baseline; seconds per evaluation)")
      ->check(CLI::IsMember({"surrogate", "tracker"}));
  cmd->add_option("--particles", a->particles,
                  "Macroparticles per tracker run (--verify, --on tracker); default: the training scan's")
      ->check(CLI::PositiveNumber);
  cmd->add_flag("--verify", a->verify,
                "Track the optimum and its four neighbours one sweep step away with the tracker (the training "
                "scan's settings) and print surrogate and tracker side by side");
  cmd->add_flag("--json", a->json, "Print one JSON object (docs/surrogate.md, \"optimize\")");
  cmd->callback([a, cmd] { run(*a, *cmd); });
}

static photoinj::cli::Registration reg(84, &setup);

}  // namespace
