#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// The controller's search (docs/surrogate.md, "optimize"): for one laser image, the gun phase and solenoid
// strength that minimize or maximize a beam parameter under constraints on others, and the Pareto front of two
// parameters.
//
// The space is two-dimensional and a surrogate evaluates thousands of settings per second in batches, so the search
// is first an exhaustive sweep of a dense grid over the bounds (global: no basin is missed, and no start point or
// gradient is assumed), then a bounded Nelder-Mead refinement from the best few feasible sweep points that gets
// below the grid step. The search sees the model only through an Evaluator (a batch of settings in, predictions
// out), so that the same code runs on a Model, on the tracker or on an analytic function in a test.

#include <array>
#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "photoinj/surrogate/dataset.hpp"
#include "photoinj/surrogate/model.hpp"

namespace photoinj::surrogate {

/// One setting of the two knobs: gun phase from crest (deg) and relative solenoid strength (1 = nominal).
struct Setting {
  double phase_deg = 0.0;
  double solenoid = 1.0;
};

/// Predictions (physical units, each naming its keys) for a batch of settings, one per setting, in order. A
/// prediction may be non-finite (a failed tracker run): such a setting is never feasible.
using Evaluator = std::function<std::vector<Prediction>(const std::vector<Setting>&)>;

/// A Model as an Evaluator for one image (image_height x image_width floats, as the model takes them): every
/// batch is one call of Model::predict_with_spread with the same image. `model` must outlive the evaluator.
Evaluator model_evaluator(const Model& model, std::vector<float> image);

/// The quantities the search can name: trainable_output_keys() and the derived
///   emit_n_m     = (emit_nx_m + emit_ny_m) / 2 (m rad), the mean normalized emittance of the two planes;
///   transmission = n_particles / particles_ref (dimensionless), the share of the launched macroparticles.
const std::vector<std::string>& optimize_keys();
/// Whether `key` is one of optimize_keys().
bool is_optimize_key(const std::string& key);
/// The quantities a prediction of the beam parameters `outputs` holds: those parameters, emit_n_m when it has both
/// emittances and transmission when it has n_particles (in the order of optimize_keys()).
std::vector<std::string> available_keys(const std::vector<std::string>& outputs);

/// The value of a quantity in a prediction: its mean, and a 1-sigma-like measure of its uncertainty.
/// For emit_n_m the spread and uncertainty are (s_x + s_y) / 2, the value for fully correlated planes and an upper
/// bound otherwise (the standard deviation of a sum is at most the sum of theirs); for transmission they are those
/// of n_particles over particles_ref (exact: a linear map).
struct QuantityValue {
  double mean = 0.0, spread = 0.0, uncertainty = 0.0;
};
/// Throws InputError for an unknown key, one the prediction does not hold (available_keys of its keys), or for
/// transmission when particles_ref <= 0.
QuantityValue quantity(const std::string& key, const Prediction& p, double particles_ref);

enum class Sense { Minimize, Maximize };

/// What to optimize: "min:KEY" or "max:KEY". KEY@SCREEN names the screen too (checked by the caller: see
/// `screen`).
struct Objective {
  Sense sense = Sense::Minimize;
  std::string key;
  std::string screen;  ///< the @SCREEN part, "" if not given
  /// Parses "min:KEY[@SCREEN]" / "max:KEY[@SCREEN]"; a bare "KEY" takes natural_sense(KEY). Throws InputError
  /// naming `option` and the reason for an unknown key or sense.
  static Objective parse(const std::string& text, const std::string& option, bool allow_bare = false);
  std::string text() const;  ///< "min:emit_n_m"
  /// The value to minimize: the quantity's mean, negated for Maximize.
  double cost(const Prediction& p, double particles_ref) const;
};
/// Maximize for the quantities a beam wants more of (n_particles, transmission, energy_MeV), Minimize otherwise.
Sense natural_sense(const std::string& key);

enum class Relation { AtLeast, AtMost };

/// A constraint KEY>=V or KEY<=V on a quantity's mean (or on mean -/+ sigmas * uncertainty: OptimizeRequest).
struct Constraint {
  std::string key;
  std::string screen;  ///< the @SCREEN part, "" if not given
  Relation relation = Relation::AtLeast;
  double bound = 0.0;
  /// Parses "KEY>=V" or "KEY<=V" (KEY may be KEY@SCREEN). Throws InputError naming `option` for a missing
  /// relation, an unknown key or a bound that is not a finite number.
  static Constraint parse(const std::string& text, const std::string& option);
  std::string text() const;  ///< "transmission>=0.95"
};

/// Which way the search ended.
enum class OptimizeStatus {
  Optimal,     ///< a feasible optimum was found
  Infeasible,  ///< no sweep point satisfies every constraint: there is no optimum to report
};
const char* to_string(OptimizeStatus s);

/// What to search and how densely.
struct OptimizeRequest {
  /// The beam parameters the evaluator predicts (Model::output_keys): the objective, constraints and front must
  /// be among their available_keys.
  std::vector<std::string> output_keys = default_output_keys();
  Objective objective;
  std::vector<Constraint> constraints;
  /// Search bounds [min, max] of phase (deg) and solenoid; the caller resolves them (the model's training domain
  /// by default: a surrogate is only trusted inside it). min < max, both finite.
  std::array<double, 2> phase_range_deg{-30.0, 30.0};
  std::array<double, 2> solenoid_range{0.5, 1.5};
  int grid = 101;            ///< sweep points per axis (>= 2): grid x grid settings including the bounds
  std::size_t batch = 1024;  ///< settings per Evaluator call during the sweep
  int refine_starts = 3;     ///< Nelder-Mead runs from the best feasible sweep points, at least 2 steps apart
  /// Refinement ends when the simplex spans less than this fraction of the grid step on both axes, or after
  /// refine_max_evaluations evaluations per start.
  double refine_tolerance = 1e-4;
  std::size_t refine_max_evaluations = 300;
  /// The count launched per point (Model::record.particles_ref): transmission's denominator; <= 0 makes
  /// transmission an error.
  double particles_ref = 0.0;
  /// A constraint holds when mean - sigmas * u >= V (KEY>=V) or mean + sigmas * u <= V (KEY<=V), u the calibrated
  /// uncertainty where finite, else the spread. 0 (default): on the mean alone.
  double constraint_sigmas = 0.0;
  /// Second objective of the Pareto front (with `objective`); key "" = no front.
  Objective front;
  /// Keep every sweep point in OptimizeResult::sweep (the objective's landscape over the bounds).
  bool keep_sweep = false;
};

/// A setting and what the evaluator predicts there.
struct EvaluatedSetting {
  Setting setting;
  Prediction beam;
  double objective = 0.0;  ///< the objective's quantity (mean, physical units; not negated)
};

/// One point of the Pareto front: the objective's and the front key's quantities.
struct FrontPoint {
  Setting setting;
  Prediction beam;
  double objective = 0.0, front = 0.0;
};

/// For an infeasible search: how close the sweep came to each constraint.
struct ConstraintReach {
  Constraint constraint;
  double best = 0.0;          ///< the largest (KEY>=V) or smallest (KEY<=V) tested value over the sweep
  std::size_t satisfied = 0;  ///< sweep points satisfying this constraint alone
};

struct OptimizeResult {
  OptimizeStatus status = OptimizeStatus::Infeasible;
  EvaluatedSetting optimum;     ///< after refinement (meaningful when Optimal)
  EvaluatedSetting best_sweep;  ///< the best feasible sweep point
  /// Whether the optimum lies on a bound (within 1e-6 of the range) of phase, of solenoid: the unconstrained
  /// optimum may then lie outside the bounds (outside the model's training domain by default).
  std::array<bool, 2> at_bound{false, false};
  double phase_step_deg = 0.0, solenoid_step = 0.0;  ///< the sweep's grid steps
  std::size_t sweep_points = 0, feasible_sweep_points = 0;
  std::size_t evaluations = 0;         ///< settings evaluated in all (sweep + refinement)
  std::size_t refine_evaluations = 0;  ///< of them, in the refinement
  double wall_s = 0.0;                 ///< the whole search, s
  double sweep_wall_s = 0.0;           ///< of it, the sweep, s
  std::vector<ConstraintReach> reach;  ///< per constraint, over the sweep
  /// The non-dominated feasible sweep points of (objective, front), ordered from the objective's best to its
  /// worst (so the front key from its worst to its best); empty without request.front.
  std::vector<FrontPoint> front;
  /// With request.keep_sweep: every sweep point (phase slowest, solenoid fastest) and whether it is feasible.
  std::vector<EvaluatedSetting> sweep;
  std::vector<bool> sweep_feasible;
};

/// What a user asks of the search on a model, as text: the objective "min:KEY[@SCREEN]" (a bare KEY too with
/// bare_objective), the constraints "KEY>=V", the Pareto front's objective ("" for none); and the option names
/// that errors cite.
struct RequestText {
  std::string objective, front;
  std::vector<std::string> constraints;
  bool bare_objective = false;
  std::string objective_option = "--objective", constraint_option = "--constraint", front_option = "--front";
};
/// The request on `model` (named `model_path` in errors): the text parsed, every @SCREEN checked against the model's
/// screen, transmission refused where the model records no launched count; output_keys and particles_ref are the
/// model's. Bounds, grid and constraint_sigmas stay the defaults: the caller sets them.
OptimizeRequest model_request(const Model& model, const std::string& model_path, const RequestText& text);

/// Runs the search. Throws InputError for a bad request (an unknown key, transmission without particles_ref,
/// bounds that are not min < max, grid < 2); an infeasible problem is a result, not an exception.
OptimizeResult optimize(const OptimizeRequest& request, const Evaluator& evaluate);

/// Whether a prediction satisfies every constraint of the request (the one feasibility test of the sweep, the
/// refinement and the front): every constraint's tested value on its side of the bound, the objective finite, and
/// no output impossible for a beam (impossible_outputs without the launched count: a non-finite value, a negative
/// count, an emittance, beta, size, duration or energy <= 0).
bool feasible(const OptimizeRequest& request, const Prediction& p);

/// The non-dominated subset of `points` for minimizing both costs a[i] and b[i] (indices, ordered by a ascending,
/// so b descending). A point is dominated when another is no worse in both and better in one; of exact ties the
/// first index is kept. Non-finite costs are left out.
std::vector<std::size_t> pareto_front(const std::vector<double>& a, const std::vector<double>& b);

}  // namespace photoinj::surrogate
