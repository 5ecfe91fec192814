#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""The controller's targets on laser images the models never saw: the surrogate's optimum and the neural
controller's setting, each verified by the tracker, against the tracker's own best, and what each search costs.

    /usr/bin/python3 tools/analysis/controller_targets.py --model MODEL.h5 [--controller C.h5] \\
        --family SCAN.toml [--images 20] [--objective min:emit_n_m] [--constraint transmission>=0.95 ...] \\
        [--constraint-sigmas S] [--tracker-search K] [--jobs 2] --out-dir DIR [--photoinj EXE]

For each of the first N members of the family of SCAN.toml (`photoinj render --family SCAN.toml --member K`: a
family seed the model was not trained on):
1. `photoinj optimize` on the surrogate (the sweep and refinement of docs/optimize.md), with its `--landscape`
   (and `--constraint-sigmas S`: each constraint held at the mean less S calibrated uncertainties).
2. The tracker at that optimum, then the tracker's own best near it: a sweep on a 2.5 deg x 0.025 lattice through
   the optimum, first its 3 x 3 block, then while the best tracked point lies on the edge of what was tracked,
   the 3 x 3 block around that best (a pattern search on the lattice, inside the search bounds). The tracker's
   best is the best feasible objective of every point tracked for that image (the lattice, the surrogate's optimum,
   the controller's setting, with --tracker-search the tracker-only search's optimum, and every track of that image
   already in DIR's tracks.jsonl, e.g. from a run with other search settings).
3. With --controller: `photoinj control` (its setting and its wall time per image), tracked.
4. For the first K images (--tracker-search K): `photoinj optimize --on tracker`, the search a user without a
   surrogate has, for its wall time against the surrogate's.
Every track uses the tracker settings that `optimize` reports for the model's training scan (its beamline,
particles, charge, space charge and one emission seed), so the tracked objective varies with the knobs alone.

Targets: the tracker's objective at the surrogate's optimum within 5% of the tracker's best and feasible on the
tracker, the controller's within 10% and feasible; the surrogate's search at least 1000x faster than the tracker's; the controller under 1 ms per image.
DIR gets summary.json, tracks.jsonl (every track, read back by a rerun so that an interrupted run loses nothing) and
per image the optimize / control JSON, the landscape CSV and its figure (tools/plots/optimize_landscape.py).

Exit status: 0 whatever the targets (the table says which are met); 1 with a one-line error on bad input.
"""
import argparse
import concurrent.futures
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
PLOT = os.path.join(HERE, "..", "plots", "optimize_landscape.py")
PHASE_STEP_DEG, SOLENOID_STEP = 2.5, 0.025


class InputError(Exception):
    pass


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        last = r.stderr.strip().splitlines()[-1:] or [""]
        raise InputError(f"{' '.join(cmd[:2])} ...: exit {r.returncode}: {last[0]}")
    return r.stdout


def run_json(cmd):
    return json.loads(run(cmd))


def parse_constraint(text):
    for op in (">=", "<="):
        if op in text:
            k, v = text.split(op, 1)
            return k.strip(), op, float(v)
    raise InputError(f"--constraint {text}: expected KEY>=VALUE or KEY<=VALUE")


def beam_values(track, screen, particles):
    """The optimize keys of one tracked screen: the eight outputs, emit_n_m and transmission."""
    for s in track["screens"]:
        if s["name"] == screen:
            v = dict(s)
            v["emit_n_m"] = 0.5 * (s["emit_nx_m"] + s["emit_ny_m"])
            v["transmission"] = s["n_particles"] / particles
            return v
    raise InputError(f"the track has no screen '{screen}'")


class Tracker:
    """Tracks settings of one laser with fixed tracker settings, cached in tracks.jsonl."""

    def __init__(self, exe, settings, screen, cache_path, jobs):
        self.exe, self.t, self.screen, self.jobs = exe, settings, screen, jobs
        self.cache_path, self.cache = cache_path, {}
        if os.path.exists(cache_path):
            with open(cache_path) as f:
                for line in f:
                    if line.strip():
                        r = json.loads(line)
                        self.cache[(r["laser"], r["phase_deg"], r["solenoid"])] = r
        self.wall_s = 0.0

    @staticmethod
    def key(laser, p, s):
        return (laser, round(p, 6), round(s, 6))

    def _track(self, laser, p, s):
        cmd = [self.exe, "track", "--beamline", self.t["beamline"], "--phase", f"{p:.6f}", "--solenoid", f"{s:.6f}",
               "--laser", laser, "--particles", str(self.t["particles"]), "--charge", str(self.t["charge_C"]),
               "--seed", str(self.t["seed"]), "--space-charge", "on" if self.t["space_charge"] else "off",
               "--screens", self.screen, "--json"]
        if self.t.get("sampling"):
            cmd += ["--sampling", self.t["sampling"]]
        if self.t.get("energy_window"):
            cmd += ["--energy-window", str(self.t["energy_window"])]
        j = run_json(cmd)
        v = beam_values(j, self.screen, self.t["particles"])
        return {"laser": laser, "phase_deg": round(p, 6), "solenoid": round(s, 6), "beam": v, "wall_s": j["wall_s"]}

    def of_laser(self, laser):
        """Every cached track of one laser."""
        return [r for (l, _, _), r in self.cache.items() if l == laser]

    def many(self, laser, settings):
        todo = [(p, s) for p, s in settings if self.key(laser, p, s) not in self.cache]
        with concurrent.futures.ThreadPoolExecutor(self.jobs) as ex:
            for r in ex.map(lambda ps: self._track(laser, *ps), todo):
                self.cache[(r["laser"], r["phase_deg"], r["solenoid"])] = r
                self.wall_s += r["wall_s"]
                with open(self.cache_path, "a") as f:
                    f.write(json.dumps(r) + "\n")
        return [self.cache[self.key(laser, p, s)] for p, s in settings]


def objective_of(beam, objective, constraints):
    """(value to minimize, feasible) of a tracked beam."""
    sense, key = objective
    v = beam[key]
    feasible = all((beam[k] >= c) if op == ">=" else (beam[k] <= c) for k, op, c in constraints)
    return (v if sense == "min" else -v), feasible


def feasible_costs(items, objective, constraints):
    """[(value to minimize, key)] of the (key, tracked row) pairs whose beam is feasible."""
    out = []
    for key, r in items:
        cost, feasible = objective_of(r["beam"], objective, constraints)
        if feasible:
            out.append((cost, key))
    return out


def lattice_search(tracker, laser, start, bounds, objective, constraints, max_rounds=6):
    """The tracker's best on the 2.5 deg x 0.025 lattice through start (a pattern search; module doc)."""
    p0, s0 = start
    (pmin, pmax), (smin, smax) = bounds

    def block(i0, j0):
        pts = []
        for i in (i0 - 1, i0, i0 + 1):
            for j in (j0 - 1, j0, j0 + 1):
                p, s = p0 + i * PHASE_STEP_DEG, s0 + j * SOLENOID_STEP
                if pmin - 1e-9 <= p <= pmax + 1e-9 and smin - 1e-9 <= s <= smax + 1e-9:
                    pts.append((i, j))
        return pts

    tracked = {}
    centre = (0, 0)
    for _ in range(max_rounds):
        new = [ij for ij in block(*centre) if ij not in tracked]
        rows = tracker.many(laser, [(p0 + i * PHASE_STEP_DEG, s0 + j * SOLENOID_STEP) for i, j in new])
        for ij, r in zip(new, rows):
            tracked[ij] = r
        feas = feasible_costs(tracked.items(), objective, constraints)
        if not feas:
            break
        best = min(feas)[1]
        if best == centre or not [ij for ij in block(*best) if ij not in tracked]:
            break
        centre = best
    return list(tracked.values())


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--controller")
    ap.add_argument("--family", required=True, help="scan file whose [laser_family] members are the images")
    ap.add_argument("--images", type=int, default=20)
    ap.add_argument("--objective", default="min:emit_n_m")
    ap.add_argument("--constraint", action="append", default=None)
    ap.add_argument("--constraint-sigmas", type=float, default=0.0, metavar="S")
    ap.add_argument("--tracker-search", type=int, default=1, metavar="K")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out-dir", required=True)
    ap.add_argument("--photoinj", default="build/release/bin/photoinj")
    a = ap.parse_args()
    constraints_text = a.constraint if a.constraint is not None else ["transmission>=0.95"]
    constraints = [parse_constraint(c) for c in constraints_text]
    sense, _, key = a.objective.partition(":")
    if sense not in ("min", "max") or not key:
        raise InputError(f"--objective {a.objective}: expected min:KEY or max:KEY")
    objective = (sense, key.split("@")[0])
    for path in [a.model, a.family, a.photoinj] + ([a.controller] if a.controller else []):
        if not os.path.exists(path):
            raise InputError(f"{path}: not found")
    os.makedirs(a.out_dir, exist_ok=True)
    req = ["--objective", a.objective] + sum((["--constraint", c] for c in constraints_text), [])

    rows, tracker = [], None
    for k in range(a.images):
        png = os.path.join(a.out_dir, f"member{k:03d}.png")
        laser = run([a.photoinj, "render", "--family", a.family, "--member", str(k), "--out", png]).strip()
        base = os.path.join(a.out_dir, f"member{k:03d}")
        # --verify (five tracks) once, for the tracker settings of the model's training scan.
        sigmas = ["--constraint-sigmas", str(a.constraint_sigmas)] if a.constraint_sigmas else []
        opt = run_json([a.photoinj, "optimize", "--model", a.model, "--laser", laser, *req, *sigmas, "--json",
                        "--landscape", base + "_landscape.csv"] + (["--verify"] if tracker is None else []))
        with open(base + "_optimize.json", "w") as f:
            json.dump(opt, f, indent=1)
        if opt["status"] != "optimal":
            rows.append({"member": k, "laser": laser, "status": opt["status"]})
            continue
        if tracker is None:
            tracker = Tracker(a.photoinj, opt["tracker_settings"], opt["screen"],
                              os.path.join(a.out_dir, "tracks.jsonl"), a.jobs)
        bounds = (opt["bounds"]["phase_deg"], opt["bounds"]["solenoid"])
        sp, ss = opt["optimum"]["phase_deg"], opt["optimum"]["solenoid"]
        tracked = [tracker.many(laser, [(sp, ss)])[0]]
        surrogate_at_opt = tracked[0]
        tracked += lattice_search(tracker, laser, (sp, ss), bounds, objective, constraints)
        row = {"member": k, "laser": laser, "status": "optimal",
               "surrogate": {"phase_deg": sp, "solenoid": ss, "predicted": opt["optimum"]["objective"],
                             "wall_s": opt["wall_s"]}}
        if a.controller:
            c = run_json([a.photoinj, "control", "--controller", a.controller, "--model", a.model, "--laser", laser,
                          "--json"])
            with open(base + "_control.json", "w") as f:
                json.dump(c, f, indent=1)
            img = c["images"][0]
            ct = tracker.many(laser, [(img["phase_deg"], img["solenoid"])])[0]
            tracked.append(ct)
            row["controller"] = {"phase_deg": img["phase_deg"], "solenoid": img["solenoid"],
                                 "wall_s": img["controller_wall_s"], "unsure": img["unsure"], "track": ct}
        if k < a.tracker_search:
            if os.path.exists(base + "_tracker_search.json"):  # a rerun keeps the search already made
                with open(base + "_tracker_search.json") as f:
                    t = json.load(f)
            else:
                t = run_json([a.photoinj, "optimize", "--model", a.model, "--laser", laser, *req, "--on", "tracker",
                              "--json"])
                with open(base + "_tracker_search.json", "w") as f:
                    json.dump(t, f, indent=1)
            row["tracker_search"] = {"wall_s": t["wall_s"], "evaluations": t["evaluations"]["total"]}
            if t["status"] == "optimal":
                tp, ts = t["optimum"]["phase_deg"], t["optimum"]["solenoid"]
                tracked.append(tracker.many(laser, [(tp, ts)])[0])
                row["tracker_search"].update(phase_deg=tp, solenoid=ts)
        seen = {(r["phase_deg"], r["solenoid"]) for r in tracked}
        tracked += [r for r in tracker.of_laser(laser) if (r["phase_deg"], r["solenoid"]) not in seen]
        feas = feasible_costs(enumerate(tracked), objective, constraints)
        sv, sfeas = objective_of(surrogate_at_opt["beam"], objective, constraints)
        row["surrogate"].update(tracked=sv if sense == "min" else -sv, tracked_feasible=sfeas)
        row["tracks"] = len({(r["phase_deg"], r["solenoid"]) for r in tracked})
        if feas:
            bv, bi = min(feas)
            best = tracked[bi]
            row["tracker_best"] = {"phase_deg": best["phase_deg"], "solenoid": best["solenoid"],
                                   "objective": bv if sense == "min" else -bv}
            row["surrogate"]["ratio"] = sv / bv if sense == "min" else bv / sv
            if a.controller:
                cv, cfeas = objective_of(row["controller"]["track"]["beam"], objective, constraints)
                row["controller"].update(tracked=cv if sense == "min" else -cv, tracked_feasible=cfeas,
                                         ratio=cv / bv if sense == "min" else bv / cv)
                del row["controller"]["track"]
            with open(base + "_tracker_best.json", "w") as f:
                json.dump({"optimum": row["tracker_best"]}, f)
            fig = [sys.executable, PLOT, base + "_landscape.csv", base + "_landscape.png", "--surrogate",
                   base + "_optimize.json", "--tracker", base + "_tracker_best.json",
                   "--title", f"member {k} of {os.path.basename(a.family)}: {a.objective}"]
            if a.controller:
                fig += ["--controller", base + "_control_settings.json"]
                with open(base + "_control_settings.json", "w") as f:
                    json.dump({"settings": {"phase_deg": row["controller"]["phase_deg"],
                                            "solenoid": row["controller"]["solenoid"]}}, f)
            run(fig)
        rows.append(row)
        s = row["surrogate"]
        print(f"member {k:3d}: surrogate {s['phase_deg']:7.2f} deg {s['solenoid']:.4f}: tracked {s['tracked']:.4g}"
              + ("" if s["tracked_feasible"] else " INFEASIBLE on the tracker") +
              f" (x{s.get('ratio', float('nan')):.3f} of the tracker's best"
              f" {row.get('tracker_best', {}).get('objective', float('nan')):.4g}, {row['tracks']} tracks)"
              + (f"; controller x{row['controller'].get('ratio', float('nan')):.3f}" if a.controller else ""),
              flush=True)

    ok = [r for r in rows if "tracker_best" in r]
    summary = {"model": a.model, "controller": a.controller, "family": a.family, "objective": a.objective,
               "constraints": constraints_text, "constraint_sigmas": a.constraint_sigmas, "lattice_steps": [PHASE_STEP_DEG, SOLENOID_STEP],
               "tracker_settings": tracker.t if tracker else None, "images": rows}
    if ok:
        sr = sorted(r["surrogate"]["ratio"] for r in ok)
        # A setting counts as within the target only where the tracker finds it feasible too.
        summary["surrogate"] = {"images": len(ok),
                                "within_5pct": sum(r["surrogate"]["ratio"] <= 1.05 and r["surrogate"]["tracked_feasible"]
                                                   for r in ok),
                                "feasible_on_tracker": sum(r["surrogate"]["tracked_feasible"] for r in ok),
                                "ratio_median": sr[len(sr) // 2], "ratio_max": sr[-1],
                                "search_wall_s_median": sorted(r["surrogate"]["wall_s"] for r in ok)[len(ok) // 2]}
        ts = [r["tracker_search"]["wall_s"] for r in ok if "tracker_search" in r]
        if ts:
            summary["tracker_search_wall_s"] = ts
            summary["speedup"] = min(ts) / summary["surrogate"]["search_wall_s_median"]
        if a.controller:
            cr = sorted(r["controller"]["ratio"] for r in ok)
            cw = sorted(r["controller"]["wall_s"] for r in ok)
            summary["controller"] = {"within_10pct": sum(r["controller"]["ratio"] <= 1.10 and
                                                         r["controller"]["tracked_feasible"] for r in ok),
                                     "ratio_median": cr[len(cr) // 2],
                                     "ratio_max": cr[-1], "wall_s_median": cw[len(cw) // 2], "wall_s_max": cw[-1],
                                     "feasible_on_tracker": sum(r["controller"]["tracked_feasible"] for r in ok),
                                     "unsure": sum(bool(r["controller"]["unsure"]) for r in ok)}
        print(json.dumps({k: v for k, v in summary.items() if k not in ("images", "tracker_settings")}, indent=1))
    with open(os.path.join(a.out_dir, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1)


if __name__ == "__main__":
    try:
        main()
    except InputError as e:
        print(f"controller_targets.py: {e}", file=sys.stderr)
        sys.exit(1)
