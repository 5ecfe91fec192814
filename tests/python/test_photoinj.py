# SPDX-License-Identifier: GPL-3.0-or-later
"""The Python package against the command line (the independent path: the same libraries reached through a
separate program, its text output parsed back) and against the physics of what it returns.

Run by ctest (tests/CMakeLists.txt) with PYTHONPATH at build/<preset>/python and PHOTOINJ_EXE the executable.
"""
import json
import math
import os
import subprocess
import threading

import numpy as np
import pytest

import photoinj

EXE = os.environ.get("PHOTOINJ_EXE", "photoinj")
MC2_EV = 510998.95  # electron rest energy, eV (CODATA 2018)

# A small fast case: no space charge, 400 particles, to the gun exit (~0.3 s).
SMALL = dict(phase=-5.0, solenoid=1.1, laser="tophat:r=1.0mm", particles=400, space_charge=False, seed=7,
             screens=["gun_exit"])


def cli_json(*args):
    r = subprocess.run([EXE, *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_track_equals_the_command_line():
    # Same settings through `photoinj track --json`: the same numbers, bit for bit (one code path, deterministic
    # for any thread count), apart from the wall time.
    py = photoinj.track(**SMALL)
    cli = cli_json("track", "--json", "--phase", "-5", "--solenoid", "1.1", "--laser", "tophat:r=1.0mm",
                   "--particles", "400", "--space-charge", "off", "--seed", "7", "--screens", "gun_exit")
    for key in ("settings", "reference", "screens", "lost"):
        assert py[key] == cli[key], key


def test_particles_reproduce_the_screen_parameters():
    # The particle arrays are the screen's particles in openPMD-beamphysics units (p in eV/c): the count of alive
    # particles, the rms size and the normalized emittance sqrt(det cov(x, px)) / (m c) computed here from the
    # arrays equal the tracker's screen parameters to rounding (1e-9: different summation order only).
    r = photoinj.track(**SMALL)
    s = r["screens"][0]
    p = r["particles"]["gun_exit"]
    assert set(p) >= {"x", "px", "y", "py", "z", "pz", "t", "status", "weight", "species"}
    alive = p["status"] == 1
    assert alive.sum() == s["n_particles"]
    x, px = p["x"][alive], p["px"][alive]
    assert math.isclose(x.std(), s["sigma_x_m"], rel_tol=1e-9)
    cov = np.cov(np.vstack([x, px]), bias=True)
    emit = math.sqrt(np.linalg.det(cov)) / MC2_EV
    assert math.isclose(emit, s["emit_nx_m"], rel_tol=1e-9)
    assert math.isclose(p["weight"][alive].sum(), s["charge_C"], rel_tol=1e-12)


def test_field_equals_the_command_line_and_broadcasts():
    # photoinj.field against `photoinj field` (printed with 17 significant digits) at points in the gun, the
    # solenoid and the first cavity, on and off axis; and numpy broadcasting of a scalar time.
    pts = np.array([[1e-3, 0.0, 0.05, 1e-10], [0.0, 2e-3, 0.25, 3e-10], [1e-3, 1e-3, 3.7, 2e-9]])
    E, B = photoinj.field(pts[:, 0], pts[:, 1], pts[:, 2], pts[:, 3], phase=3.0, solenoid=0.9)
    text = "\n".join(" ".join(f"{v:.17g}" for v in row) for row in pts) + "\n"
    r = subprocess.run([EXE, "field", "--phase", "3", "--solenoid", "0.9"], input=text, capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    ref = np.array([[float(v) for v in line.split()] for line in r.stdout.splitlines()])
    np.testing.assert_allclose(np.hstack([E, B]), ref, rtol=1e-15, atol=0)
    E2, B2 = photoinj.field(pts[:, 0], pts[:, 1], pts[:, 2], 1e-10)
    assert E2.shape == (3, 3) and B2.shape == (3, 3)


def test_render_top_hat_has_the_disc_moments():
    # A uniform disc of radius R has rms extent R / 2 along x and y and its centroid on the axis. 128 px over 4 mm
    # (31 um pixels): the pixelized edge moves the rms by well under 1% (measured 0.1%); tolerance 1%.
    img = photoinj.render("tophat:r=1.2mm", size=128, fov=4e-3)
    assert img.shape == (128, 128) and img.dtype == np.float32
    c = (np.arange(128) + 0.5) / 128 * 4e-3 - 2e-3
    X, Y = np.meshgrid(c, c)
    w = img / img.sum()
    assert abs((w * X).sum()) < 1e-6 and abs((w * Y).sum()) < 1e-6
    assert math.isclose(math.sqrt((w * X * X).sum()), 0.6e-3, rel_tol=0.01)
    assert math.isclose(math.sqrt((w * Y * Y).sum()), 0.6e-3, rel_tol=0.01)


def test_bad_input_raises_value_error_with_the_message():
    with pytest.raises(ValueError, match="donut"):
        photoinj.track(laser="donut:r=1mm", particles=10, space_charge=False, screens=["gun_exit"])
    with pytest.raises(ValueError, match="no screen 'nowhere'"):
        photoinj.track(screens=["nowhere"], particles=10, space_charge=False)


def test_tracking_releases_the_gil():
    # While one thread tracks (C++, GIL released), the interpreter keeps running Python in another: the counter
    # below advances during the call. With the GIL held for the call's duration it would stay at its start.
    done = threading.Event()
    counter = [0]

    def work():
        photoinj.track(laser="tophat:r=1.0mm", particles=2000, space_charge=False, screens=["gun_exit"])
        done.set()

    t = threading.Thread(target=work)
    t.start()
    while not done.is_set():
        counter[0] += 1
    t.join()
    assert counter[0] > 1000


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    # A tiny scan (3 phases x 3 solenoids, one top-hat, 200 particles, no space charge) and a network trained on it
    # for a few epochs: enough to compare the binding's predictions with the command line's.
    d = tmp_path_factory.mktemp("model")
    (d / "scan.toml").write_text(
        'beamline = "fast"\nscreens = ["gun_exit"]\nlasers = ["tophat:r=1.0mm", "tophat:r=1.2mm"]\n'
        'particles = 200\ncharge_C = 1e-9\nspace_charge = false\nseed = 3\n'
        'phase_deg = { values = [-10.0, 0.0, 10.0] }\nsolenoid = { values = [0.9, 1.0, 1.1] }\n'
        '[image]\nsize_px = 32\nfov_m = 4e-3\n')
    for args in (["scan", str(d / "scan.toml"), "--out", str(d / "data.h5"), "--progress", "off"],
                 ["train", "--data", str(d / "data.h5"), "--screen", "gun_exit", "--out", str(d / "model.h5"),
                  "--epochs", "5", "--ensemble", "2", "--seed", "1"]):
        r = subprocess.run([EXE, *args], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
    return d / "model.h5"


def test_model_predict_equals_the_command_line(tiny_model):
    # Model.predict on the rendered image equals `photoinj predict --json` (same rendering, same network; printed
    # with 17 digits), and a batch gives what its points give one at a time.
    m = photoinj.Model(tiny_model)
    assert m.image_shape == (32, 32) and m.members == 2
    img = photoinj.render("tophat:r=1.1mm", size=32, fov=m.fov_m)
    one = m.predict(img, 5.0, 1.05)
    cli = cli_json("predict", "--model", str(tiny_model), "--laser", "tophat:r=1.1mm", "--phase", "5",
                   "--solenoid", "1.05", "--json")
    for j, key in enumerate(photoinj.output_keys):
        assert math.isclose(one["mean"][0, j], cli[key], rel_tol=1e-12, abs_tol=1e-300), key
        assert math.isclose(one["spread"][0, j], cli["spread"][key], rel_tol=1e-12, abs_tol=1e-300), key
    # The guardrails agree too: the same query is or is not outside the training ranges, in both.
    assert bool(one["outside_training"][0]) == bool(cli["outside_training_range"])
    assert not one["impossible"][0].any() and not cli["impossible"]
    ranges = m.training_ranges
    assert ranges["phase_deg"][0] <= 5.0 <= ranges["phase_deg"][1]
    far = m.predict(img, ranges["phase_deg"][1] + 30.0, 1.05)
    assert far["outside_training"][0]
    imgs = np.stack([img, photoinj.render("tophat:r=0.9mm", size=32, fov=m.fov_m)])
    batch = m.predict(imgs, [5.0, -3.0], [1.05, 0.95])
    second = m.predict(imgs[1], -3.0, 0.95)
    np.testing.assert_array_equal(batch["mean"][0], one["mean"][0])
    np.testing.assert_array_equal(batch["mean"][1], second["mean"][0])
    with pytest.raises(ValueError, match="32x32"):
        m.predict(np.zeros((1, 16, 16), dtype=np.float32), [0.0], [1.0])


def test_a_model_of_the_centroid_names_its_columns(tiny_model):
    # A model trained on other outputs ([targets] outputs) predicts those, in that order, as the command line does.
    d = tiny_model.parent
    (d / "centroid.toml").write_text('epochs = 3\nlog_every = 0\n[split]\ntest = "none"\n'
                                     '[targets]\noutputs = ["mean_x_m", "mean_y_m", "emit_nx_m"]\n')
    r = subprocess.run([EXE, "train", "--data", str(d / "data.h5"), "--screen", "gun_exit", "--out",
                        str(d / "centroid.h5"), "--config", str(d / "centroid.toml")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    m = photoinj.Model(d / "centroid.h5")
    assert m.output_keys == ("mean_x_m", "mean_y_m", "emit_nx_m")
    assert set(m.output_keys) <= set(photoinj.trainable_output_keys)
    p = m.predict(photoinj.render("tophat:r=1.1mm", size=32, fov=m.fov_m), 5.0, 1.05)
    assert p["mean"].shape == (1, 3) and p["impossible"].shape == (1, 3) and p["keys"] == m.output_keys
    cli = cli_json("predict", "--model", str(d / "centroid.h5"), "--laser", "tophat:r=1.1mm", "--phase", "5",
                   "--solenoid", "1.05", "--json")
    for j, key in enumerate(m.output_keys):
        assert math.isclose(p["mean"][0, j], cli[key], rel_tol=1e-12, abs_tol=1e-300), key
    assert "n_particles" not in cli
    with pytest.raises(photoinj.InputError, match="not predicted"):
        m.optimize("tophat:r=1.1mm", "min:beta_x_m", grid=5)


def test_evaluator_is_a_function_of_the_settings(tiny_model):
    # The optimizer's view: a dict of variables in, a dict of outputs out, equal to Model.predict on the image.
    f = photoinj.evaluator(tiny_model, "tophat:r=1.1mm")
    out = f({"phase": 5.0, "solenoid": 1.05})
    m = photoinj.Model(tiny_model)
    p = m.predict(photoinj.render("tophat:r=1.1mm", size=32, fov=m.fov_m), 5.0, 1.05)
    for j, key in enumerate(photoinj.output_keys):
        assert out[key] == p["mean"][0, j]
        assert key + "_uncertainty" in out


def test_model_optimize_equals_the_command_line(tiny_model):
    # Model.optimize is `photoinj optimize --json` (the same request, image and search): the same optimum and beam,
    # to the 17 digits the JSON prints; an infeasible constraint is a status, not an exception; a bad key raises.
    m = photoinj.Model(tiny_model)
    r = m.optimize("tophat:r=1.1mm", "min:emit_n_m", ["transmission>=0.5"], grid=21)
    cli = cli_json("optimize", "--model", str(tiny_model), "--laser", "tophat:r=1.1mm", "--objective",
                   "min:emit_n_m", "--constraint", "transmission>=0.5", "--grid", "21", "--json")
    assert r["status"] == cli["status"] == "optimal"
    assert math.isclose(r["phase_deg"], cli["optimum"]["phase_deg"], rel_tol=1e-12, abs_tol=1e-12)
    assert math.isclose(r["solenoid"], cli["optimum"]["solenoid"], rel_tol=1e-12)
    assert math.isclose(r["objective"], cli["optimum"]["objective"], rel_tol=1e-12)
    assert math.isclose(r["beam"]["emit_n_m"][0], r["objective"], rel_tol=0, abs_tol=0)
    assert r["evaluations"] == cli["evaluations"]["total"]
    assert m.optimize("tophat:r=1.1mm", "min:emit_n_m", ["transmission>=2"], grid=11)["status"] == "infeasible"
    with pytest.raises(ValueError, match="emit_q"):
        m.optimize("tophat:r=1.1mm", "min:emit_q")


TINY_SCAN = {
    "beamline": "fast", "screens": ["gun_exit"], "lasers": ["tophat:r=1.0mm"], "particles": 100,
    "charge_C": 1e-9, "space_charge": False, "seed": 11,
    "phase_deg": {"values": [-10.0, 0.0, 10.0]}, "solenoid": {"values": [0.9, 1.1]},
    "image": {"size_px": 16, "fov_m": 4e-3},
}


def outputs(path):
    h5py = pytest.importorskip("h5py")
    with h5py.File(path, "r") as f:
        return {k: f["outputs/gun_exit"][k][()] for k in f["outputs/gun_exit"]}


def test_scan_from_a_dict_equals_the_command_line(tmp_path):
    # photoinj.scan on a dict writes the dataset `photoinj scan` writes from the same keys in a file (the points
    # are seeded by their index: the same numbers); the callback sees every point once, in order of completion.
    seen = []
    s = photoinj.scan(TINY_SCAN, tmp_path / "py.h5", jobs=2, progress=lambda d, f, t: seen.append((d, f, t)))
    assert s["done"] == 6 and s["failed"] == 0
    assert [d for d, _, _ in seen] == [1, 2, 3, 4, 5, 6] and all(t == 6 for _, _, t in seen)
    (tmp_path / "scan.toml").write_text(photoinj._toml(TINY_SCAN))
    r = subprocess.run([EXE, "scan", str(tmp_path / "scan.toml"), "--out", str(tmp_path / "cli.h5"), "--progress",
                        "off"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    a, b = outputs(tmp_path / "py.h5"), outputs(tmp_path / "cli.h5")
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_scan_stopped_by_its_callback_resumes_to_the_same_dataset(tmp_path):
    # An exception from the progress callback stops the scan after 2 points; they are kept, and resume=True
    # finishes the rest: the dataset equals an uninterrupted scan's.
    class Stop(Exception):
        pass

    def stop_at_two(done, failed, total):
        if done == 2:
            raise Stop()

    with pytest.raises(Stop):
        photoinj.scan(TINY_SCAN, tmp_path / "a.h5", jobs=1, progress=stop_at_two)
    assert os.path.exists(str(tmp_path / "a.h5") + ".journal")
    s = photoinj.scan(TINY_SCAN, tmp_path / "a.h5", resume=True, jobs=1)
    assert s["ran"] == 4 and s["done"] == 6
    photoinj.scan(TINY_SCAN, tmp_path / "b.h5", jobs=1)
    a, b = outputs(tmp_path / "a.h5"), outputs(tmp_path / "b.h5")
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
