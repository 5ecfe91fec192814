// SPDX-License-Identifier: GPL-3.0-or-later
// The controller's search on an evaluator: a dense sweep, a bounded Nelder-Mead refinement, the Pareto front.
#include "photoinj/surrogate/optimize.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <memory>
#include <numeric>
#include <tuple>

#include "photoinj/common/error.hpp"

namespace photoinj::surrogate {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::string join(const std::vector<std::string>& keys) {
  std::string s;
  for (const std::string& k : keys) s += (s.empty() ? "" : ", ") + k;
  return s;
}
std::string known_keys_text() { return join(optimize_keys()); }

/// KEY[@SCREEN] -> (key, screen); InputError naming `where` for an unknown key.
std::pair<std::string, std::string> split_key(const std::string& text, const std::string& where) {
  const auto at = text.find('@');
  std::string key = text.substr(0, at), screen = at == std::string::npos ? "" : text.substr(at + 1);
  if (!is_optimize_key(key)) throw InputError(where + ": unknown key '" + key + "' (known: " + known_keys_text() + ")");
  if (at != std::string::npos && screen.empty()) throw InputError(where + ": empty screen after '@'");
  return {key, screen};
}

/// The value a constraint tests: the mean, moved against the bound by `sigmas` uncertainties (the calibrated one
/// where finite, else the members' spread) so that a constraint with sigmas > 0 holds with that margin.
double tested_value(const Constraint& c, const Prediction& p, double particles_ref, double sigmas) {
  const QuantityValue q = quantity(c.key, p, particles_ref);
  if (sigmas == 0.0) return q.mean;
  const double u = std::isfinite(q.uncertainty) ? q.uncertainty : q.spread;
  return c.relation == Relation::AtLeast ? q.mean - sigmas * u : q.mean + sigmas * u;
}

bool holds(const Constraint& c, double v) {
  return std::isfinite(v) && (c.relation == Relation::AtLeast ? v >= c.bound : v <= c.bound);
}

void check_key_usable(const std::string& key, double particles_ref, const std::string& where) {
  if (key == "transmission" && !(particles_ref > 0))
    throw InputError(where +
                     ": transmission needs the count of launched particles, and the model records none "
                     "(particles_ref)");
}

void check_range(const std::array<double, 2>& r, const std::string& name) {
  if (!std::isfinite(r[0]) || !std::isfinite(r[1]) || !(r[0] < r[1]))
    throw InputError(name + ": the range must be min < max, both finite (got " + std::to_string(r[0]) + ", " +
                     std::to_string(r[1]) + ")");
}

/// Counts the settings passed to the evaluator and checks that it answers one prediction per setting.
struct CountingEvaluator {
  const Evaluator& f;
  std::size_t count = 0;
  std::vector<Prediction> operator()(const std::vector<Setting>& s) {
    count += s.size();
    std::vector<Prediction> p = f(s);
    if (p.size() != s.size())
      throw Error("optimize: the evaluator returned " + std::to_string(p.size()) + " predictions for " +
                  std::to_string(s.size()) + " settings");
    return p;
  }
};

/// The search box in normalized coordinates (u, v) in [0, 1]^2: Nelder-Mead then works on one scale in both axes
/// (degrees and a relative strength would otherwise make its simplex badly conditioned).
struct Box {
  std::array<double, 2> lo, hi;
  Setting at(const std::array<double, 2>& u) const {
    return {lo[0] + u[0] * (hi[0] - lo[0]), lo[1] + u[1] * (hi[1] - lo[1])};
  }
  std::array<double, 2> of(const Setting& s) const {
    return {(s.phase_deg - lo[0]) / (hi[0] - lo[0]), (s.solenoid - lo[1]) / (hi[1] - lo[1])};
  }
};

using Point2 = std::array<double, 2>;

Point2 clamp01(Point2 x) {
  for (double& c : x) c = std::clamp(c, 0.0, 1.0);
  return x;
}

struct Vertex {
  Point2 x;
  double cost = kInf;
  EvaluatedSetting e;
};

/// Bounded Nelder-Mead (Nelder & Mead 1965; coefficients reflection 1, expansion 2, contraction 1/2, shrink 1/2,
/// as in Lagarias et al. 1998) on cost(x), x in [0, 1]^2. Bounds: every trial point is projected onto the box
/// before it is evaluated, so that every vertex is a setting inside the bounds. Constraints: an infeasible point
/// costs +inf (the extreme barrier), i.e. the same feasibility test as the sweep; the simplex then contracts onto
/// the feasible side of a constraint boundary. Stops when the simplex spans less than `xtol` on both axes or
/// after `max_evals` evaluations. The simplex can collapse against a boundary before reaching the optimum on it,
/// so the search restarts from its best vertex with a fresh simplex a quarter the size of the previous start,
/// until a restart no longer improves the cost.
template <class Cost>
Vertex nelder_mead(Cost&& cost, const Vertex& start, double h0, double xtol, std::size_t max_evals,
                   std::size_t& evals) {
  Vertex best = start;
  double h = h0;
  const std::size_t budget_end = evals + max_evals;
  for (int restart = 0; restart < 8 && evals < budget_end && h > xtol; ++restart, h *= 0.25) {
    std::array<Vertex, 3> s;
    s[0] = best;
    for (int axis = 0; axis < 2; ++axis) {
      Point2 x = best.x;
      // A step along the axis, inward when the start sits on (or next to) the upper bound.
      x[axis] += x[axis] + h <= 1.0 ? h : -h;
      s[axis + 1] = cost(clamp01(x));
      ++evals;
    }
    while (evals < budget_end) {
      std::sort(s.begin(), s.end(), [](const Vertex& a, const Vertex& b) { return a.cost < b.cost; });
      double span = 0;
      for (int i = 1; i < 3; ++i)
        for (int c = 0; c < 2; ++c) span = std::max(span, std::abs(s[i].x[c] - s[0].x[c]));
      if (span < xtol) break;
      Point2 centroid{(s[0].x[0] + s[1].x[0]) / 2, (s[0].x[1] + s[1].x[1]) / 2};
      auto along = [&](double t) {  // centroid + t (centroid - worst), projected onto the box
        return clamp01({centroid[0] + t * (centroid[0] - s[2].x[0]), centroid[1] + t * (centroid[1] - s[2].x[1])});
      };
      const Vertex r = cost(along(1.0));
      ++evals;
      if (r.cost < s[0].cost) {
        const Vertex e = cost(along(2.0));
        ++evals;
        s[2] = e.cost < r.cost ? e : r;
        continue;
      }
      if (r.cost < s[1].cost) {
        s[2] = r;
        continue;
      }
      // Contraction: outside (towards r) when r is better than the worst, inside otherwise.
      const bool outside = r.cost < s[2].cost;
      const Vertex c = cost(along(outside ? 0.5 : -0.5));
      ++evals;
      if (c.cost < (outside ? r.cost : s[2].cost)) {
        s[2] = c;
        continue;
      }
      // Shrink towards the best vertex.
      for (int i = 1; i < 3 && evals < budget_end; ++i) {
        s[i] = cost({(s[0].x[0] + s[i].x[0]) / 2, (s[0].x[1] + s[i].x[1]) / 2});
        ++evals;
      }
    }
    const Vertex& b = *std::min_element(s.begin(), s.end(), [](auto& a, auto& c) { return a.cost < c.cost; });
    const bool improved = b.cost < best.cost;
    if (b.cost <= best.cost) best = b;
    if (!improved && restart > 0) break;
  }
  return best;
}

}  // namespace

const std::vector<std::string>& optimize_keys() {
  static const std::vector<std::string> k = [] {
    std::vector<std::string> v = trainable_output_keys();
    v.push_back("emit_n_m");
    v.push_back("transmission");
    return v;
  }();
  return k;
}

bool is_optimize_key(const std::string& key) {
  const auto& k = optimize_keys();
  return std::find(k.begin(), k.end(), key) != k.end();
}

std::vector<std::string> available_keys(const std::vector<std::string>& outputs) {
  auto has = [&](const std::string& k) { return key_index(outputs, k) < outputs.size(); };
  std::vector<std::string> v;
  for (const std::string& k : optimize_keys())
    if (has(k) || (k == "emit_n_m" && has("emit_nx_m") && has("emit_ny_m")) ||
        (k == "transmission" && has("n_particles")))
      v.push_back(k);
  return v;
}

QuantityValue quantity(const std::string& key, const Prediction& p, double particles_ref) {
  const std::size_t n = p.keys->size();
  if (const std::size_t j = p.index(key); j < n) return {p.mean[j], p.spread[j], p.uncertainty[j]};
  if (key == "emit_n_m") {
    const std::size_t x = p.index("emit_nx_m"), y = p.index("emit_ny_m");
    if (x < n && y < n)
      return {(p.mean[x] + p.mean[y]) / 2, (p.spread[x] + p.spread[y]) / 2, (p.uncertainty[x] + p.uncertainty[y]) / 2};
  }
  if (const std::size_t j = p.index("n_particles"); key == "transmission" && j < n) {
    check_key_usable(key, particles_ref, "transmission");
    return {p.mean[j] / particles_ref, p.spread[j] / particles_ref, p.uncertainty[j] / particles_ref};
  }
  if (!is_optimize_key(key))
    throw InputError("unknown beam parameter '" + key + "' (known: " + known_keys_text() + ")");
  throw InputError("beam parameter '" + key + "' is not predicted (the prediction holds " +
                   join(available_keys(*p.keys)) + ")");
}

Sense natural_sense(const std::string& key) {
  return key == "n_particles" || key == "transmission" || key == "energy_MeV" ? Sense::Maximize : Sense::Minimize;
}

Objective Objective::parse(const std::string& text, const std::string& option, bool allow_bare) {
  const std::string where = option + " '" + text + "'";
  Objective o;
  const auto colon = text.find(':');
  std::string rest;
  if (colon == std::string::npos) {
    if (!allow_bare) throw InputError(where + ": expected min:KEY or max:KEY");
    rest = text;
  } else {
    const std::string sense = text.substr(0, colon);
    if (sense == "min")
      o.sense = Sense::Minimize;
    else if (sense == "max")
      o.sense = Sense::Maximize;
    else
      throw InputError(where + ": unknown sense '" + sense + "'; expected min:KEY or max:KEY");
    rest = text.substr(colon + 1);
  }
  std::tie(o.key, o.screen) = split_key(rest, where);
  if (colon == std::string::npos) o.sense = natural_sense(o.key);
  return o;
}

std::string Objective::text() const {
  return std::string(sense == Sense::Minimize ? "min:" : "max:") + key + (screen.empty() ? "" : "@" + screen);
}

double Objective::cost(const Prediction& p, double particles_ref) const {
  const double v = quantity(key, p, particles_ref).mean;
  return sense == Sense::Minimize ? v : -v;
}

Constraint Constraint::parse(const std::string& text, const std::string& option) {
  const std::string where = option + " '" + text + "'";
  Constraint c;
  auto pos = text.find(">=");
  c.relation = Relation::AtLeast;
  if (pos == std::string::npos) {
    pos = text.find("<=");
    c.relation = Relation::AtMost;
  }
  if (pos == std::string::npos) throw InputError(where + ": expected KEY>=VALUE or KEY<=VALUE");
  std::tie(c.key, c.screen) = split_key(text.substr(0, pos), where);
  const std::string value = text.substr(pos + 2);
  char* end = nullptr;
  c.bound = std::strtod(value.c_str(), &end);
  if (value.empty() || end != value.c_str() + value.size() || !std::isfinite(c.bound))
    throw InputError(where + ": the bound '" + value + "' is not a finite number");
  return c;
}

std::string Constraint::text() const {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", bound);
  return key + (screen.empty() ? "" : "@" + screen) + (relation == Relation::AtLeast ? ">=" : "<=") + buf;
}

const char* to_string(OptimizeStatus s) { return s == OptimizeStatus::Optimal ? "optimal" : "infeasible"; }

Evaluator model_evaluator(const Model& model, std::vector<float> image) {
  const std::size_t n = static_cast<std::size_t>(model.image_height()) * model.image_width();
  if (image.size() != n)
    throw Error("model_evaluator: the image has " + std::to_string(image.size()) + " pixels, the model takes " +
                std::to_string(n));
  // One image for the whole search: the laser is fixed, only the two knobs vary, so each member's image layers run
  // once (Model::ImageSweep) and every evaluation runs only the layers that see the settings.
  auto sweep = std::make_shared<const Model::ImageSweep>(model, image.data());
  return [sweep](const std::vector<Setting>& settings) {
    std::vector<double> phase(settings.size()), solenoid(settings.size());
    for (std::size_t i = 0; i < settings.size(); ++i) {
      phase[i] = settings[i].phase_deg;
      solenoid[i] = settings[i].solenoid;
    }
    return sweep->predict_with_spread(phase, solenoid);
  };
}

bool feasible(const OptimizeRequest& r, const Prediction& p) {
  if (!std::isfinite(r.objective.cost(p, r.particles_ref))) return false;
  // A beam no beam can be (an emittance, beta, size or energy <= 0, a negative count: a network's linear output
  // extrapolating) is never an optimum, however good its objective looks. The count's upper bound is left out
  // (particles 0): near full transmission a prediction a few particles above the launched count is a regression
  // error of the best settings, not an impossible beam.
  if (!impossible_outputs(*p.keys, p.mean, 0.0).empty()) return false;
  for (const Constraint& c : r.constraints)
    if (!holds(c, tested_value(c, p, r.particles_ref, r.constraint_sigmas))) return false;
  return true;
}

std::vector<std::size_t> pareto_front(const std::vector<double>& a, const std::vector<double>& b) {
  std::vector<std::size_t> idx;
  for (std::size_t i = 0; i < a.size() && i < b.size(); ++i)
    if (std::isfinite(a[i]) && std::isfinite(b[i])) idx.push_back(i);
  // Sorted by a (then b, then index), a point is non-dominated exactly when its b is below every b before it:
  // those before it are no worse in a, so one of them with b no larger would dominate it (or tie it exactly and
  // come first).
  std::sort(idx.begin(), idx.end(), [&](std::size_t i, std::size_t j) {
    if (a[i] != a[j]) return a[i] < a[j];
    if (b[i] != b[j]) return b[i] < b[j];
    return i < j;
  });
  std::vector<std::size_t> front;
  double best_b = kInf;
  for (std::size_t i : idx)
    if (b[i] < best_b) {
      front.push_back(i);
      best_b = b[i];
    }
  return front;
}

OptimizeRequest model_request(const Model& model, const std::string& model_path, const RequestText& text) {
  OptimizeRequest r;
  r.output_keys = model.output_keys();
  r.particles_ref = model.record.particles_ref;
  const std::string& screen = model.record.screen;
  auto check = [&](const std::string& key, const std::string& at, const std::string& what) {
    if (!at.empty() && at != screen)
      throw InputError(what + ": the model predicts at screen '" + screen + "', not '" + at + "'");
    if (key == "transmission" && !(r.particles_ref > 0))
      throw InputError(what + ": transmission needs the count of launched particles, and " + model_path +
                       " records none (particles_ref)");
  };
  r.objective = Objective::parse(text.objective, text.objective_option, text.bare_objective);
  check(r.objective.key, r.objective.screen, text.objective_option + " '" + text.objective + "'");
  for (const std::string& c : text.constraints) {
    r.constraints.push_back(Constraint::parse(c, text.constraint_option));
    check(r.constraints.back().key, r.constraints.back().screen, text.constraint_option + " '" + c + "'");
  }
  if (!text.front.empty()) {
    r.front = Objective::parse(text.front, text.front_option, /*allow_bare=*/true);
    check(r.front.key, r.front.screen, text.front_option + " '" + text.front + "'");
  }
  return r;
}

OptimizeResult optimize(const OptimizeRequest& r, const Evaluator& evaluate) {
  const auto t0 = std::chrono::steady_clock::now();
  auto seconds_since = [](auto t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  };
  // The request, checked before anything is evaluated.
  const std::vector<std::string> available = available_keys(r.output_keys);
  auto check_key = [&](const std::string& key, const std::string& what) {
    if (!is_optimize_key(key))
      throw InputError(what + ": unknown key '" + key + "' (known: " + known_keys_text() + ")");
    if (key_index(available, key) == available.size())
      throw InputError(what + ": '" + key + "' is not predicted by the model (it predicts " + join(r.output_keys) +
                       "; the search can use " + join(available) + ")");
    check_key_usable(key, r.particles_ref, what);
  };
  check_key(r.objective.key, "objective " + r.objective.text());
  for (const Constraint& c : r.constraints) check_key(c.key, "constraint " + c.text());
  const bool with_front = !r.front.key.empty();
  if (with_front) check_key(r.front.key, "front " + r.front.text());
  check_range(r.phase_range_deg, "phase range");
  check_range(r.solenoid_range, "solenoid range");
  if (r.grid < 2) throw InputError("grid: needs at least 2 points per axis, got " + std::to_string(r.grid));
  if (!(r.constraint_sigmas >= 0) || !std::isfinite(r.constraint_sigmas))
    throw InputError("constraint sigmas: must be a finite number >= 0");

  OptimizeResult res;
  CountingEvaluator f{evaluate};
  const Box box{{r.phase_range_deg[0], r.solenoid_range[0]}, {r.phase_range_deg[1], r.solenoid_range[1]}};
  const std::size_t n = static_cast<std::size_t>(r.grid);
  res.phase_step_deg = (box.hi[0] - box.lo[0]) / double(n - 1);
  res.solenoid_step = (box.hi[1] - box.lo[1]) / double(n - 1);

  // 1. The sweep: n x n settings including the bounds, phase slowest, solenoid fastest (as a scan), evaluated in
  // batches. In two dimensions a grid of 101 x 101 is 10^4 evaluations, a few seconds of batched inference: an
  // exhaustive search that finds the global basin whatever the landscape (several local minima, flat regions,
  // feasible islands), to within one grid step.
  std::vector<Setting> grid(n * n);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j)
      grid[i * n + j] = box.at({double(i) / double(n - 1), double(j) / double(n - 1)});
  std::vector<Prediction> pred;
  pred.reserve(grid.size());
  const std::size_t batch = std::max<std::size_t>(1, r.batch);
  for (std::size_t k = 0; k < grid.size(); k += batch) {
    const std::vector<Setting> chunk(grid.begin() + k, grid.begin() + std::min(grid.size(), k + batch));
    for (Prediction& p : f(chunk)) pred.push_back(p);
  }
  res.sweep_points = grid.size();
  res.sweep_wall_s = seconds_since(t0);

  std::vector<double> cost(grid.size(), kInf);
  std::vector<std::size_t> feasible_idx;
  for (std::size_t i = 0; i < grid.size(); ++i)
    if (feasible(r, pred[i])) {
      cost[i] = r.objective.cost(pred[i], r.particles_ref);
      feasible_idx.push_back(i);
    }
  res.feasible_sweep_points = feasible_idx.size();
  if (r.keep_sweep) {
    res.sweep.reserve(grid.size());
    res.sweep_feasible.assign(grid.size(), false);
    for (std::size_t i = 0; i < grid.size(); ++i) {
      res.sweep.push_back({grid[i], pred[i], quantity(r.objective.key, pred[i], r.particles_ref).mean});
      res.sweep_feasible[i] = std::isfinite(cost[i]);
    }
  }
  for (const Constraint& c : r.constraints) {
    ConstraintReach reach{c, c.relation == Relation::AtLeast ? -kInf : kInf, 0};
    for (const Prediction& p : pred) {
      const double v = tested_value(c, p, r.particles_ref, r.constraint_sigmas);
      if (!std::isfinite(v)) continue;
      reach.best = c.relation == Relation::AtLeast ? std::max(reach.best, v) : std::min(reach.best, v);
      reach.satisfied += holds(c, v);
    }
    res.reach.push_back(reach);
  }
  auto evaluated = [&](const Setting& s, const Prediction& p) {
    return EvaluatedSetting{s, p, quantity(r.objective.key, p, r.particles_ref).mean};
  };
  if (feasible_idx.empty()) {
    res.status = OptimizeStatus::Infeasible;
    res.evaluations = f.count;
    res.wall_s = seconds_since(t0);
    return res;
  }

  // 2. The Pareto front of the feasible sweep points (both objectives as costs to minimize).
  if (with_front) {
    std::vector<double> a(grid.size(), kInf), b(grid.size(), kInf);
    for (std::size_t i : feasible_idx) {
      a[i] = cost[i];
      b[i] = r.front.cost(pred[i], r.particles_ref);
    }
    for (std::size_t i : pareto_front(a, b))
      res.front.push_back({grid[i], pred[i], quantity(r.objective.key, pred[i], r.particles_ref).mean,
                           quantity(r.front.key, pred[i], r.particles_ref).mean});
  }

  // 3. The refinement: Nelder-Mead from the best feasible sweep points, each at least two grid steps (Chebyshev,
  // in grid indices) from the starts chosen before it, so that the starts lie in different places (near-ties of
  // separate basins) rather than on neighbouring points of one basin. The sweep's answer is good to half a step;
  // the refinement converges to a fraction refine_tolerance of a step in the smooth interior of a basin and onto
  // a constraint's boundary.
  std::vector<std::size_t> order = feasible_idx;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t i, std::size_t j) { return cost[i] < cost[j]; });
  std::vector<std::size_t> starts;
  for (std::size_t i : order) {
    if (static_cast<int>(starts.size()) >= std::max(0, r.refine_starts)) break;
    const bool apart = std::all_of(starts.begin(), starts.end(), [&](std::size_t s) {
      const long di = long(i / n) - long(s / n), dj = long(i % n) - long(s % n);
      return std::max(std::abs(di), std::abs(dj)) >= 2;
    });
    if (apart) starts.push_back(i);
  }
  res.best_sweep = evaluated(grid[order.front()], pred[order.front()]);
  Vertex best{box.of(grid[order.front()]), cost[order.front()], res.best_sweep};
  auto vertex_cost = [&](const Point2& x) {
    const Setting s = box.at(x);
    const Prediction p = f({s})[0];
    const double c = feasible(r, p) ? r.objective.cost(p, r.particles_ref) : kInf;
    return Vertex{x, c, evaluated(s, p)};
  };
  const double h = 1.0 / double(n - 1);  // the grid step in normalized coordinates
  std::size_t refine_evals = 0;
  for (std::size_t s : starts) {
    const Vertex start{box.of(grid[s]), cost[s], evaluated(grid[s], pred[s])};
    const Vertex v = nelder_mead(vertex_cost, start, h, r.refine_tolerance * h, r.refine_max_evaluations, refine_evals);
    if (v.cost < best.cost) best = v;
  }
  res.optimum = best.e;
  res.status = OptimizeStatus::Optimal;
  const Point2 u = box.of(best.e.setting);
  for (int c = 0; c < 2; ++c) res.at_bound[c] = u[c] <= 1e-6 || u[c] >= 1.0 - 1e-6;
  res.refine_evaluations = f.count - res.sweep_points;
  res.evaluations = f.count;
  res.wall_s = seconds_since(t0);
  return res;
}

}  // namespace photoinj::surrogate
