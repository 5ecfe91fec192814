// SPDX-License-Identifier: GPL-3.0-or-later
// The controller's search (surrogate/optimize.hpp, `photoinj optimize`): the sweep + Nelder-Mead refinement on
// analytic evaluators with known optima (unconstrained, on a constraint's boundary, on a bound, infeasible), the
// Pareto front against a brute-force dominance check, a small trained model against a brute-force fine sweep of
// the same model, and the command line's answers and errors.
#include <gtest/gtest.h>
#include <cstdio>
#include <fstream>
#include <limits>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

#include "photoinj/common/error.hpp"
#include "photoinj/surrogate/optimize.hpp"
#include "synthetic.hpp"
#include "test_support.hpp"
#include "training_support.hpp"

using namespace photoinj::surrogate;
namespace pt = photoinj::testing;

namespace {

// An analytic "beam": a quadratic bowl in the normalized emittances with its minimum at (kP0, kS0), off the sweep's
// grid points; the energy linear in phase; the transmitted count a second bowl with its maximum at (kPA, kSA).
constexpr double kP0 = 7.3, kS0 = 1.037;   // emittance minimum, deg and relative strength
constexpr double kPA = -12.0, kSA = 0.83;  // transmission maximum
constexpr double kParticles = 1000.0;

Prediction bowl(const Setting& s, double p0 = kP0, double s0 = kS0) {
  Prediction p;
  const double dp = (s.phase_deg - p0) / 20.0, ds = (s.solenoid - s0) / 0.2;
  const double e = 1e-6 * (1.0 + dp * dp + ds * ds);
  const double tp = (s.phase_deg - kPA) / 60.0, ts = (s.solenoid - kSA) / 1.0;
  p.mean = {kParticles * (1.0 - tp * tp - ts * ts), e, 1.1 * e, -1.0, -1.0, 5.0, 5.0, 4.0 + 0.01 * s.phase_deg};
  p.spread.assign(p.mean.size(), 0.0);
  p.uncertainty.assign(p.mean.size(), std::nan(""));
  return p;
}

Evaluator bowl_evaluator(double p0 = kP0, double s0 = kS0) {
  return [p0, s0](const std::vector<Setting>& s) {
    std::vector<Prediction> out;
    for (const Setting& x : s) out.push_back(bowl(x, p0, s0));
    return out;
  };
}

OptimizeRequest bowl_request(const std::string& objective, int grid = 21) {
  OptimizeRequest r;
  r.objective = Objective::parse(objective, "--objective");
  r.phase_range_deg = {-30.0, 30.0};  // grid 21: steps 3 deg and 0.05
  r.solenoid_range = {0.5, 1.5};
  r.grid = grid;
  r.particles_ref = kParticles;
  return r;
}

}  // namespace

TEST(Optimize, FindsTheBowlMinimumFarBelowTheSweepStep) {
  // emit_n_m = 1.05e-6 (1 + ((p - 7.3)/20)^2 + ((s - 1.037)/0.2)^2): minimum at (7.3 deg, 1.037), which lies
  // between grid points of the 21 x 21 sweep (steps 3 deg, 0.05). The sweep alone is off by up to half a step
  // (here 0.3 deg, 0.013); Nelder-Mead on a quadratic converges to the refine tolerance (1e-4 of a step). Asked:
  // 1e-3 of a step on each axis (0.003 deg, 5e-5), well below the step and loose enough for the simplex's last
  // contraction.
  const OptimizeRequest r = bowl_request("min:emit_n_m");
  const OptimizeResult res = optimize(r, bowl_evaluator());
  ASSERT_EQ(res.status, OptimizeStatus::Optimal);
  EXPECT_NEAR(res.optimum.setting.phase_deg, kP0, 1e-3 * res.phase_step_deg);
  EXPECT_NEAR(res.optimum.setting.solenoid, kS0, 1e-3 * res.solenoid_step);
  EXPECT_NEAR(res.optimum.objective, 1.05e-6, 1e-6 * 1.05e-6);  // the bowl's floor (mean of 1 and 1.1) x 1e-6
  // The best sweep point is the nearest grid point: (6, 1.05).
  EXPECT_DOUBLE_EQ(res.best_sweep.setting.phase_deg, 6.0);
  EXPECT_NEAR(res.best_sweep.setting.solenoid, 1.05, 1e-12);
  EXPECT_LE(res.optimum.objective, res.best_sweep.objective);
  EXPECT_EQ(res.sweep_points, 441u);
  EXPECT_EQ(res.feasible_sweep_points, 441u);
  EXPECT_EQ(res.evaluations, res.sweep_points + res.refine_evaluations);
  EXPECT_GT(res.refine_evaluations, 0u);
  EXPECT_LE(res.refine_evaluations, 3u * r.refine_max_evaluations);
  EXPECT_FALSE(res.at_bound[0] || res.at_bound[1]);
  // The predicted beam at the optimum is the evaluator's there.
  EXPECT_DOUBLE_EQ(res.optimum.beam.mean[1], bowl(res.optimum.setting).mean[1]);
  // max of the same key is the bowl's rim: the corner of the box farthest from the minimum in the bowl's metric,
  // (-30, 0.5): |(-30 - 7.3)/20| = 1.87 > |(30 - 7.3)/20|, |(0.5 - 1.037)/0.2| = 2.69 > |(1.5 - 1.037)/0.2|.
  const OptimizeResult worst = optimize(bowl_request("max:emit_n_m"), bowl_evaluator());
  EXPECT_DOUBLE_EQ(worst.optimum.setting.phase_deg, -30.0);
  EXPECT_DOUBLE_EQ(worst.optimum.setting.solenoid, 0.5);
  EXPECT_TRUE(worst.at_bound[0] && worst.at_bound[1]);
}

TEST(Optimize, AConstraintMovesTheOptimumOntoItsBoundary) {
  // energy_MeV = 4 + 0.01 p (linear in phase), so energy_MeV <= 4.05 is p <= 5 deg: the unconstrained minimum at
  // p = 7.3 is cut off, and since the bowl is separable the constrained minimum is (5 deg, 1.037) on the boundary
  // (the objective decreases towards p = 7.3 everywhere on p < 5). The barrier keeps every evaluated point
  // feasible, so the phase approaches 5 from below: asked to 1e-2 of a step (0.03 deg) and never above it.
  OptimizeRequest r = bowl_request("min:emit_n_m");
  r.constraints = {Constraint::parse("energy_MeV<=4.05", "--constraint")};
  const OptimizeResult res = optimize(r, bowl_evaluator());
  ASSERT_EQ(res.status, OptimizeStatus::Optimal);
  EXPECT_NEAR(res.optimum.setting.phase_deg, 5.0, 1e-2 * res.phase_step_deg);
  EXPECT_LE(res.optimum.beam.mean[7], 4.05);
  EXPECT_NEAR(res.optimum.setting.solenoid, kS0, 1e-2 * res.solenoid_step);
  EXPECT_TRUE(feasible(r, res.optimum.beam));
  // The sweep points with p <= 5 (-30..3 at 3 deg: 12 phases of 21; 5 is not on the grid) are the feasible ones.
  EXPECT_EQ(res.feasible_sweep_points, 12u * 21u);
  // The same boundary from a derived key: transmission = n/1000 >= 0.99 is the disc ((p+12)/60)^2 + (s-0.83)^2 <=
  // 0.01 around (-12, 0.83); the emittance minimum lies outside it, so the optimum sits on the circle at its point
  // closest to the bowl's centre in the bowl's metric: checked by feasibility, by being on the circle (to 1e-3
  // of the disc's radius, transmission 0.99 to 1e-5), and by being no worse than every feasible point of a
  // 2001-point scan of the circle.
  OptimizeRequest t = bowl_request("min:emit_n_m");
  t.constraints = {Constraint::parse("transmission>=0.99", "--constraint")};
  const OptimizeResult rt = optimize(t, bowl_evaluator());
  ASSERT_EQ(rt.status, OptimizeStatus::Optimal);
  const double tr = rt.optimum.beam.mean[0] / kParticles;
  EXPECT_GE(tr, 0.99);
  EXPECT_NEAR(tr, 0.99, 1e-5);
  double best_on_circle = 1e300;
  for (int k = 0; k < 2001; ++k) {
    const double a = 2 * std::numbers::pi * k / 2001.0;
    const Setting s{kPA + 60.0 * 0.1 * std::cos(a), kSA + 0.1 * std::sin(a)};
    best_on_circle = std::min(best_on_circle, quantity("emit_n_m", bowl(s), kParticles).mean);
  }
  // A 2001-point scan of the circle finds its minimum to about (2 pi / 2001)^2 / 2 relative curvature: 1e-6 here.
  EXPECT_LE(rt.optimum.objective, best_on_circle * (1 + 1e-5));
  EXPECT_GE(rt.optimum.objective, best_on_circle * (1 - 1e-5));
}

TEST(Optimize, AnOptimumOutsideTheBoundsSitsOnTheBound) {
  // The minimum moved to p0 = 40 deg, outside [-30, 30]: the constrained-by-box optimum is (30, 1.037), flagged as
  // on the phase bound (the solenoid stays interior, to 1e-3 of a step as the unconstrained case).
  const OptimizeResult res = optimize(bowl_request("min:emit_n_m"), bowl_evaluator(40.0, kS0));
  ASSERT_EQ(res.status, OptimizeStatus::Optimal);
  EXPECT_DOUBLE_EQ(res.optimum.setting.phase_deg, 30.0);
  EXPECT_NEAR(res.optimum.setting.solenoid, kS0, 1e-3 * res.solenoid_step);
  EXPECT_TRUE(res.at_bound[0]);
  EXPECT_FALSE(res.at_bound[1]);
}

TEST(Optimize, AnImpossibleBeamIsNeverTheOptimum) {
  // The bowl lowered by 1.25e-6 m (its minimum 1e-6): inside the ellipse dp^2 + ds^2 < 0.25 around (kP0, kS0) the "emittance" is
  // negative, as a network's linear output can be where it extrapolates. Minimizing it must not pick such a beam:
  // the optimum lies where the emittance is still positive, on the ellipse's edge (to the refinement's tolerance,
  // so within 1e-8 m of zero, 1% of the bowl's depth).
  const Evaluator lowered = [](const std::vector<Setting>& s) {
    std::vector<Prediction> out;
    for (const Setting& x : s) {
      Prediction p = bowl(x);
      p.mean[1] -= 1.25e-6;
      p.mean[2] -= 1.25e-6 * 1.1;
      out.push_back(p);
    }
    return out;
  };
  const OptimizeResult res = optimize(bowl_request("min:emit_n_m"), lowered);
  ASSERT_EQ(res.status, OptimizeStatus::Optimal);
  EXPECT_GT(res.optimum.beam.mean[1], 0.0);
  EXPECT_GT(res.optimum.beam.mean[2], 0.0);
  EXPECT_LT(res.optimum.objective, 1e-8);
  EXPECT_LT(res.feasible_sweep_points, res.sweep_points);  // the ellipse's grid points were refused
  Prediction negative = bowl({kP0, kS0});
  negative.mean[1] = -1e-7;
  EXPECT_FALSE(feasible(bowl_request("min:emit_n_m"), negative));
  Prediction above = bowl({kPA, kSA});
  above.mean[0] = 1.002 * kParticles;  // a few particles above the launched count: still a candidate
  EXPECT_TRUE(feasible(bowl_request("min:emit_n_m"), above));
}

TEST(Optimize, AnInfeasibleConstraintIsAResultNotAnException) {
  // energy_MeV = 4 + 0.01 p <= 4.3 over the box: energy_MeV >= 5 holds nowhere. The result says so, with the
  // sweep's largest energy (4.3 at p = 30, exact) and no refinement.
  OptimizeRequest r = bowl_request("min:emit_n_m");
  r.constraints = {Constraint::parse("energy_MeV>=5", "--constraint"),
                   Constraint::parse("transmission>=0.5", "--constraint")};
  const OptimizeResult res = optimize(r, bowl_evaluator());
  EXPECT_EQ(res.status, OptimizeStatus::Infeasible);
  EXPECT_STREQ(to_string(res.status), "infeasible");
  EXPECT_EQ(res.feasible_sweep_points, 0u);
  EXPECT_EQ(res.refine_evaluations, 0u);
  EXPECT_EQ(res.evaluations, 441u);
  ASSERT_EQ(res.reach.size(), 2u);
  EXPECT_NEAR(res.reach[0].best, 4.3, 1e-12);
  EXPECT_EQ(res.reach[0].satisfied, 0u);
  EXPECT_GT(res.reach[1].satisfied, 0u);  // the other constraint alone is satisfiable
}

TEST(Optimize, ParetoFrontIsNonDominatedAndEndsAtBothOptima) {
  // min emit_n_m against max n_particles: two bowls with different centres, so the front is the curve between
  // them. Checked against brute force on the same sweep points: every front point is non-dominated by any
  // feasible sweep point, every feasible sweep point off the front is dominated by (or equal to) a front point,
  // the front is ordered (emittance up, count up), and its end points are the sweep's best of each objective
  // alone (exact: the same evaluations).
  OptimizeRequest r = bowl_request("min:emit_n_m");
  r.front = Objective::parse("n_particles", "--front", /*allow_bare=*/true);
  EXPECT_EQ(r.front.sense, Sense::Maximize);                               // the natural sense of a count
  r.constraints = {Constraint::parse("energy_MeV<=4.2", "--constraint")};  // p <= 20: cuts part of the box
  const OptimizeResult res = optimize(r, bowl_evaluator());
  ASSERT_EQ(res.status, OptimizeStatus::Optimal);
  ASSERT_GE(res.front.size(), 3u);
  std::vector<std::pair<double, double>> sweep;  // (emit, n) of the feasible sweep points
  double best_emit = 1e300, best_n = -1e300;
  for (int i = 0; i < 21; ++i)
    for (int j = 0; j < 21; ++j) {
      // The sweep's own arithmetic (min + (i / (n - 1)) (max - min)), so that the values are the same bits.
      const Setting s{-30.0 + (double(i) / 20.0) * 60.0, 0.5 + (double(j) / 20.0) * 1.0};
      const Prediction p = bowl(s);
      if (!feasible(r, p)) continue;
      sweep.emplace_back(quantity("emit_n_m", p, kParticles).mean, p.mean[0]);
      best_emit = std::min(best_emit, sweep.back().first);
      best_n = std::max(best_n, sweep.back().second);
    }
  auto dominates = [](std::pair<double, double> a, std::pair<double, double> b) {  // min first, max second
    return a.first <= b.first && a.second >= b.second && (a.first < b.first || a.second > b.second);
  };
  for (const FrontPoint& f : res.front) {
    EXPECT_LE(f.setting.phase_deg, 20.0 + 1e-9);  // feasible
    for (const auto& s : sweep) EXPECT_FALSE(dominates(s, {f.objective, f.front}));
  }
  for (const auto& s : sweep) {
    bool covered = false;
    for (const FrontPoint& f : res.front)
      covered |= dominates({f.objective, f.front}, s) || (f.objective == s.first && f.front == s.second);
    EXPECT_TRUE(covered) << s.first << " " << s.second;
  }
  for (std::size_t k = 1; k < res.front.size(); ++k) {
    EXPECT_GT(res.front[k].objective, res.front[k - 1].objective);
    EXPECT_GT(res.front[k].front, res.front[k - 1].front);
  }
  EXPECT_EQ(res.front.front().objective, best_emit);
  EXPECT_EQ(res.front.back().front, best_n);
  // The end points are the single-objective sweep optima: the emittance's at the grid point nearest (7.3, 1.037)
  // and the count's at the one nearest (-12, 0.83), both inside p <= 20.
  EXPECT_DOUBLE_EQ(res.front.front().setting.phase_deg, 6.0);
  EXPECT_DOUBLE_EQ(res.front.back().setting.phase_deg, -12.0);
  EXPECT_NEAR(res.front.back().setting.solenoid, 0.85, 1e-12);
}

TEST(Optimize, ParetoFrontOfListedCosts) {
  // Minimizing both: (1,5) (2,3) (2,3) (3,4) (4,1) (2,2) (NaN,0): (3,4) is dominated by (2,3), (2,3) by (2,2);
  // the NaN point is left out; the front is (1,5), (2,2), (4,1) in increasing a.
  const std::vector<double> a{1, 2, 2, 3, 4, 2, std::nan("")}, b{5, 3, 3, 4, 1, 2, 0};
  EXPECT_EQ(pareto_front(a, b), (std::vector<std::size_t>{0, 5, 4}));
  // Exact ties keep the first index.
  EXPECT_EQ(pareto_front({1, 1}, {2, 2}), (std::vector<std::size_t>{0}));
}

TEST(Optimize, ParsesKeysAndRefusesBadOnesByName) {
  const Objective o = Objective::parse("max:transmission@gun_exit", "--objective");
  EXPECT_EQ(o.sense, Sense::Maximize);
  EXPECT_EQ(o.key, "transmission");
  EXPECT_EQ(o.screen, "gun_exit");
  const Constraint c = Constraint::parse("energy_MeV>=4.2", "--constraint");
  EXPECT_EQ(c.relation, Relation::AtLeast);
  EXPECT_DOUBLE_EQ(c.bound, 4.2);
  EXPECT_EQ(c.text(), "energy_MeV>=4.2");
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const photoinj::InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([] { Objective::parse("min:emit_q", "--objective"); }).find("unknown key 'emit_q'"),
            std::string::npos);
  EXPECT_NE(message([] { Objective::parse("lowest:emit_n_m", "--objective"); }).find("unknown sense 'lowest'"),
            std::string::npos);
  EXPECT_NE(message([] { Objective::parse("emit_n_m", "--objective"); }).find("expected min:KEY"), std::string::npos);
  EXPECT_NE(message([] { Constraint::parse("transmission>0.9", "--constraint"); }).find("expected KEY>=VALUE"),
            std::string::npos);
  EXPECT_NE(message([] { Constraint::parse("transmission>=high", "--constraint"); }).find("not a finite number"),
            std::string::npos);
  // Derived quantities: emit_n_m is the planes' mean; transmission n / particles_ref, refused without the count.
  Prediction p = bowl({kP0, kS0});
  EXPECT_DOUBLE_EQ(quantity("emit_n_m", p, kParticles).mean, 1.05e-6);
  EXPECT_DOUBLE_EQ(quantity("transmission", p, kParticles).mean, p.mean[0] / kParticles);
  EXPECT_NE(message([&] { quantity("transmission", p, 0.0); }).find("particles_ref"), std::string::npos);
  OptimizeRequest bad = bowl_request("min:emit_n_m");
  bad.phase_range_deg = {10.0, 10.0};
  EXPECT_NE(message([&] { optimize(bad, bowl_evaluator()); }).find("phase range"), std::string::npos);
}

namespace {

/// A small network trained on the synthetic gun dataset (tests/surrogate/synthetic.hpp), shared by the tests below.
struct TrainedModel {
  pt::SyntheticGunData data{"optimize_model"};
  Model model;
  std::string path;
  TrainedModel() : model(pt::train_with_threads(data.data, pt::small_train_config(40), 2)) {
    path = (data.dir / "m.h5").string();
    model.save(path);
  }
};
const TrainedModel& trained() {
  static TrainedModel t;
  return t;
}

}  // namespace

TEST(Optimize, OnATrainedModelAgreesWithABruteForceFineSweep) {
  // The search on a real (small) network: min emit_n_m subject to transmission >= 0.5, 41 x 41 sweep plus
  // refinement, against a brute-force 401 x 401 sweep of the same model and image (10x finer). The refined
  // optimum must be as good as the fine sweep's best (to 1e-6 relative: the refinement converges to a local
  // minimum the fine grid can only approach within its step) and lie within one coarse step of it on each axis
  // (the statement of agreement "to the sweep step"; a network's minimum is unique here, one basin).
  const TrainedModel& t = trained();
  const Model& m = t.model;
  const std::vector<float> image = pt::render_synthetic({false, 0.7e-3}, m.image_height(), m.fov_m);
  const Evaluator f = model_evaluator(m, image);
  OptimizeRequest r;
  r.objective = Objective::parse("min:emit_n_m", "--objective");
  r.constraints = {Constraint::parse("transmission>=0.5", "--constraint")};
  r.phase_range_deg = {m.record.domain.range[0].min, m.record.domain.range[0].max};
  r.solenoid_range = {m.record.domain.range[1].min, m.record.domain.range[1].max};
  r.particles_ref = m.record.particles_ref;
  r.grid = 41;
  const OptimizeResult res = optimize(r, f);
  ASSERT_EQ(res.status, OptimizeStatus::Optimal);

  const int fine = 401;
  std::vector<Setting> s;
  for (int i = 0; i < fine; ++i)
    for (int j = 0; j < fine; ++j)
      s.push_back({r.phase_range_deg[0] + (r.phase_range_deg[1] - r.phase_range_deg[0]) * i / (fine - 1.0),
                   r.solenoid_range[0] + (r.solenoid_range[1] - r.solenoid_range[0]) * j / (fine - 1.0)});
  const std::vector<Prediction> p = f(s);
  std::size_t best = s.size();
  for (std::size_t k = 0; k < s.size(); ++k)
    if (feasible(r, p[k]) && (best == s.size() || quantity("emit_n_m", p[k], r.particles_ref).mean <
                                                      quantity("emit_n_m", p[best], r.particles_ref).mean))
      best = k;
  ASSERT_LT(best, s.size());
  const double fine_best = quantity("emit_n_m", p[best], r.particles_ref).mean;
  EXPECT_LE(res.optimum.objective, fine_best * (1 + 1e-6));
  EXPECT_NEAR(res.optimum.setting.phase_deg, s[best].phase_deg, res.phase_step_deg);
  EXPECT_NEAR(res.optimum.setting.solenoid, s[best].solenoid, res.solenoid_step);
  EXPECT_TRUE(feasible(r, res.optimum.beam));
  // The optimum's beam is the model's prediction there.
  const Prediction again = f({res.optimum.setting})[0];
  EXPECT_EQ(again.mean, res.optimum.beam.mean);
  std::printf(
      "trained model: optimum (%.4f deg, %.5f) emit_n_m %.6g, fine sweep (%.4f, %.5f) %.6g; %zu evaluations "
      "(%zu refinement), %.3f s\n",
      res.optimum.setting.phase_deg, res.optimum.setting.solenoid, res.optimum.objective, s[best].phase_deg,
      s[best].solenoid, fine_best, res.evaluations, res.refine_evaluations, res.wall_s);
}

namespace {

nlohmann::json run_json(const std::string& cmd) {
  const auto r = pt::run(cmd, /*merge_stderr=*/false);
  EXPECT_EQ(r.status, 0) << cmd << "\n" << r.output;
  try {
    return nlohmann::json::parse(r.output);
  } catch (const std::exception&) {
    ADD_FAILURE() << cmd << ": not JSON: " << r.output;
    return {};
  }
}

}  // namespace

TEST(OptimizeCli, JsonReportsTheLibrarysOptimumAndFront) {
  // `photoinj optimize --json` on the trained model file: the counts add up, the optimum satisfies the constraint
  // and its objective is its beam's emit_n_m, the front starts at the best feasible sweep point (the objective's own
  // optimum over the sweep), and the beam at the optimum is what `predict` says at that setting (the same model and
  // the same rendering of --laser: equal to 1e-9 relative, the JSON's 17 digits of the setting).
  const TrainedModel& t = trained();
  const std::string base = pt::exe() + " optimize --model " + t.path + " --laser tophat:r=0.7mm";
  const auto j = run_json(base +
                          " --objective min:emit_n_m --constraint 'transmission>=0.5' --grid 41 --front "
                          "transmission --json");
  ASSERT_EQ(j["status"], "optimal");
  EXPECT_EQ(j["screen"], "gun_exit");
  EXPECT_EQ(j["evaluations"]["sweep"].get<int>(), 41 * 41);
  EXPECT_EQ(j["evaluations"]["total"].get<int>(),
            j["evaluations"]["sweep"].get<int>() + j["evaluations"]["refine"].get<int>());
  EXPECT_GT(j["wall_s"].get<double>(), 0.0);
  const auto& o = j["optimum"];
  EXPECT_GE(o["beam"]["mean"]["transmission"].get<double>(), 0.5);
  EXPECT_NEAR(o["objective"].get<double>(), o["beam"]["mean"]["emit_n_m"].get<double>(), 0.0);
  const auto& front = j["front"]["points"];
  ASSERT_GE(front.size(), 1u);
  EXPECT_DOUBLE_EQ(front[0]["emit_n_m"].get<double>(), j["best_sweep"]["objective"].get<double>());
  // The optimum agrees with `predict` at the same setting (the same image path and model).
  char setting[128];
  std::snprintf(setting, sizeof setting, " --phase %.17g --solenoid %.17g", o["phase_deg"].get<double>(),
                o["solenoid"].get<double>());
  const auto pj = run_json(pt::exe() + " predict --model " + t.path + " --laser tophat:r=0.7mm" + setting + " --json");
  EXPECT_NEAR(pj["emit_nx_m"].get<double>(), o["beam"]["mean"]["emit_nx_m"].get<double>(),
              1e-9 * std::abs(pj["emit_nx_m"].get<double>()));
  // --landscape: every sweep point once, phase slowest, with the feasibility the search used; the smallest feasible
  // value is the best sweep point's objective (the same numbers, 17 digits).
  const std::string land = (std::filesystem::temp_directory_path() / "optimize_landscape_test.csv").string();
  const auto jl = run_json(base + " --objective min:emit_n_m --constraint 'transmission>=0.5' --grid 41 --landscape " +
                           land + " --json");
  std::ifstream lf(land);
  std::string line;
  std::getline(lf, line);
  EXPECT_EQ(line, "phase_deg,solenoid,emit_n_m,emit_n_m_uncertainty,feasible");
  std::size_t rows = 0, feasible = 0;
  double best = std::numeric_limits<double>::infinity(), last_phase = -1e300;
  while (std::getline(lf, line)) {
    double ph = 0, so = 0, v = 0, u = 0;
    int ok = 0;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%d", &ph, &so, &v, &u, &ok), 5) << line;
    EXPECT_GE(ph, last_phase);
    last_phase = ph;
    ++rows;
    if (ok) {
      ++feasible;
      best = std::min(best, v);
    }
  }
  EXPECT_EQ(rows, 41u * 41u);
  EXPECT_EQ(feasible, jl["feasible_sweep_points"].get<std::size_t>());
  EXPECT_DOUBLE_EQ(best, jl["best_sweep"]["objective"].get<double>());
  std::filesystem::remove(land);
  // Text output names the status, the optimum and the evaluations.
  const auto txt = pt::run(base + " --objective min:emit_n_m --grid 21");
  EXPECT_EQ(txt.status, 0) << txt.output;
  for (const char* s : {"status: optimal", "optimum: phase", "evaluations: 441 sweep"})
    EXPECT_NE(txt.output.find(s), std::string::npos) << s << "\n" << txt.output;
}

TEST(OptimizeCli, BadInputAndInfeasibleAreClearErrors) {
  const TrainedModel& t = trained();
  const std::string base = pt::exe() + " optimize --model " + t.path + " --laser tophat:r=0.7mm --grid 11 ";
  auto expect_error = [&](const std::string& args, const std::string& fragment) {
    const auto r = pt::run(base + args);
    EXPECT_NE(r.status, 0) << args << "\n" << r.output;
    EXPECT_NE(r.output.find(fragment), std::string::npos) << args << "\n" << r.output;
  };
  expect_error("--objective min:emit_q", "--objective 'min:emit_q': unknown key 'emit_q'");
  expect_error("--objective min:emit_n_m@cc2_exit", "the model predicts at screen 'gun_exit', not 'cc2_exit'");
  expect_error("--objective min:emit_n_m --constraint 'transmission>0.9'", "expected KEY>=VALUE or KEY<=VALUE");
  expect_error("--objective min:emit_n_m --constraint 'energy_MeV@end>=1'", "not 'end'");
  expect_error("--objective min:emit_n_m --phase-range -200,10", "--phase-range '-200,10'");
  expect_error("--objective min:emit_n_m --phase-range -200,10", "outside [-180, 180]");
  expect_error("--objective min:emit_n_m --phase-range 10,10", "the range is empty");
  expect_error("--objective min:emit_n_m --solenoid-range 0,1", "outside (0, 1000]");
  expect_error("--objective min:emit_n_m --front emit_q", "--front 'emit_q': unknown key");
  // Infeasible: a transmission above 1 is never predicted. The report is printed (status infeasible, the
  // constraint's best over the sweep) and the exit status is 1 with a one-line error.
  const auto r = pt::run(base + "--objective min:emit_n_m --constraint 'transmission>=1.5'");
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("status: infeasible"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("optimize: infeasible: no setting of the 11 x 11 sweep satisfies transmission>=1.5"),
            std::string::npos)
      << r.output;
  const auto rj = pt::run(base + "--objective min:emit_n_m --constraint 'transmission>=1.5' --json", false);
  EXPECT_EQ(rj.status, 1);
  const auto j = nlohmann::json::parse(rj.output);
  EXPECT_EQ(j["status"], "infeasible");
  EXPECT_FALSE(j.contains("optimum"));
  EXPECT_EQ(j["constraint_reach"][0]["satisfied"].get<int>(), 0);
}
