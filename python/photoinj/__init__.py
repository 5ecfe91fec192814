# SPDX-License-Identifier: GPL-3.0-or-later
"""photoinj from Python: the tracker, the fields, the virtual-cathode images and the trained surrogates.

The functions call photoinj's C++ libraries (the same code as the ``photoinj`` command line) with the GIL
released while they work. Units are SI unless a name says otherwise (``_deg``, ``_MeV``). Bad input raises
``ValueError`` (photoinj's InputError) with the command line's message; other failures raise ``RuntimeError``.

    import photoinj
    r = photoinj.track(phase=0.0, solenoid=1.0, laser="tophat:r=1.2mm", particles=2000, screens=["gun_exit"])
    r["screens"][0]["emit_nx_m"]
    from pmd_beamphysics import ParticleGroup        # if installed
    ParticleGroup(data=r["particles"]["gun_exit"])

Documentation: docs/python.md in the source tree.
"""
import json
import os

import numpy as np

from . import _photoinj
from ._photoinj import InputError, Error, __version__

__all__ = ["track", "field", "render", "scan", "Model", "evaluator", "output_keys", "trainable_output_keys",
           "InputError", "Error", "__version__"]

#: The paper's eight beam parameters: a model's outputs (Model.output_keys) unless its training named others.
output_keys = tuple(_photoinj.output_keys())
#: Every per-screen beam parameter a model can be trained to predict (``[targets] outputs`` of a training config),
#: the centroid (``mean_x_m``, ``mean_y_m``, ``mean_xp_rad``, ``mean_yp_rad``) among them.
trainable_output_keys = tuple(_photoinj.trainable_output_keys())


def track(phase=0.0, solenoid=1.0, laser="tophat:r=1.2mm", particles=5000, charge=1e-9, space_charge=True,
          seed=1, screens=None, beamline="fast", sampling=None, energy_window=0.0, beam=None,
          with_particles=True):
    """One tracker run, as ``photoinj track --json``.

    phase: gun phase from crest, deg; solenoid: relative strength (1 = nominal); laser: a laser spec
    (``tophat:r=1.2mm``, ``gaussian:sx=0.6mm,sy=1.2mm``, ``image:PATH``); particles: macroparticles; charge: bunch
    charge, C; space_charge: with the 3-D space charge and the cathode's image; seed: the emission's seed;
    screens: beamline screen names or ``NAME@Z`` (default: every screen); beamline: ``fast``, ``drift`` or a
    beamline file; sampling: ``quiet`` or ``random`` (default: the beamline's); energy_window: beam parameters of
    the particles within this fraction of the median energy (0: the whole beam); beam: an openPMD-beamphysics
    file to start from instead of the cathode.

    Returns the dict of ``track --json`` (keys ``settings``, ``reference``, ``screens``, ``lost``, ``wall_s``);
    with ``with_particles`` also ``particles``: per screen a dict of numpy arrays (x, y, z in m; px, py, pz in
    eV/c; t in s; status; weight in C; species) that openPMD-beamphysics' ``ParticleGroup(data=...)`` takes.
    """
    r = _photoinj.TrackRequest()
    r.phase_deg = float(phase)
    r.solenoid = float(solenoid)
    r.laser = str(laser)
    r.particles = int(particles)
    r.charge_C = float(charge)
    r.space_charge = bool(space_charge)
    r.seed = int(seed)
    r.screens = [] if screens is None else ([screens] if isinstance(screens, str) else list(screens))
    r.beamline = str(beamline)
    r.sampling = "" if sampling is None else str(sampling)
    r.energy_window = float(energy_window)
    r.beam_file = "" if beam is None else str(beam)
    r.with_particles = bool(with_particles)
    text, particles_at = _photoinj.track(r)
    out = json.loads(text)
    if with_particles:
        out["particles"] = dict(particles_at)
    return out


def field(x, y, z, t, beamline="fast", phase=0.0, solenoid=1.0):
    """E [V/m] and B [T] at points (x, y, z [m], t [s]; z = 0 on the cathode), broadcast like numpy.

    The beamline is set up as ``photoinj field`` sets it: auto-phased with the gun at ``phase`` from crest, the
    solenoid at ``solenoid``. Returns (E, B), each of shape ``broadcast(x, y, z, t).shape + (3,)``.
    """
    bx, by, bz, bt = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, z, t)))
    shape = bx.shape
    E, B = _photoinj.field(str(beamline), float(phase), float(solenoid), np.ascontiguousarray(bx.ravel()),
                           np.ascontiguousarray(by.ravel()), np.ascontiguousarray(bz.ravel()),
                           np.ascontiguousarray(bt.ravel()))
    return E.reshape(shape + (3,)), B.reshape(shape + (3,))


def render(laser, size=64, fov=4e-3):
    """The virtual-cathode image of a laser spec: a float32 array size x size over a field of view ``fov`` [m]."""
    return _photoinj.render(str(laser), int(size), float(fov))


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise ValueError(f"scan: cannot write {v!r} ({type(v).__name__}) as TOML")


def _toml(config):
    """A scan given as a dict, as TOML text: top-level keys first, then one [table] per dict value whose values are
    not all scalars-of-a-range (``phase_deg = {start=...}`` stays inline)."""
    top, tables = [], []
    for k, v in config.items():
        if isinstance(v, dict) and k in ("image", "space_charge", "tracking", "family"):
            tables.append(f"[{k}]\n" + "".join(f"{kk} = {_toml_value(vv)}\n" for kk, vv in v.items()))
        else:
            top.append(f"{k} = {_toml_value(v)}\n")
    return "".join(top) + "\n".join(tables)


def scan(config, out, resume=False, jobs=0, progress=None):
    """``photoinj scan`` in this process: the dataset file ``out`` (layout: docs/dataset.md).

    config: a scan file's path, or a dict of its keys (docs/formats.md, "Scan file"; relative paths in it are
    relative to the working directory). resume: continue an interrupted ``out``. jobs: points at once (0: all
    cores). progress: None (quiet), ``"lines"`` (a line per 5% on stderr) or a callable ``f(done, failed, total)``
    called after every point, e.g. to move a notebook's progress bar; an exception from it stops the scan, and
    every point finished before it is kept for ``resume=True``.

    Returns the summary: points, ran, done, failed, first_error, jobs, wall_s.
    """
    callback = progress if callable(progress) else None
    mode = "lines" if progress == "lines" else "off"
    if isinstance(config, dict):
        return _photoinj.scan("", _toml(config), os.getcwd(), str(out), bool(resume), int(jobs), mode, callback)
    return _photoinj.scan(str(config), "", "", str(out), bool(resume), int(jobs), mode, callback)


class Model:
    """A trained surrogate (``photoinj train --out MODEL.h5``): a network or a deep ensemble."""

    def __init__(self, path):
        self._m = _photoinj.Model(str(path))
        self.path = str(path)

    @property
    def image_shape(self):
        """(height, width) of the images the model takes."""
        return (self._m.image_height, self._m.image_width)

    @property
    def members(self):
        """Networks in the ensemble (1 for a single network)."""
        return self._m.members

    @property
    def calibrated(self):
        """True when the ensemble carries a calibrated uncertainty (``photoinj calibrate``)."""
        return self._m.calibrated

    @property
    def fov_m(self):
        """Field of view of the training images, m (0 if the dataset did not record it)."""
        return self._m.fov_m

    @property
    def screen(self):
        """The screen the model predicts."""
        return self._m.screen

    @property
    def output_keys(self):
        """The beam parameters the model predicts, in the order of ``predict``'s columns."""
        return tuple(self._m.output_keys)

    @property
    def training_ranges(self):
        """``{key: (min, max)}`` of the inputs the model was trained on: ``phase_deg``, ``solenoid`` and the
        images' ``image_centroid_x_px``, ``image_centroid_y_px``, ``image_rms_x_px``, ``image_rms_y_px`` (px from
        the image centre); empty for a model that records none."""
        return dict(self._m.training_ranges)

    def predict(self, images, phase, solenoid):
        """Predictions for a batch: images [B, H, W] (or one image [H, W]), phase [B] deg from crest, solenoid [B].

        Returns a dict: ``mean``, ``spread`` (the members' standard deviation) and ``uncertainty`` (the calibrated
        one; NaN when the model is not calibrated), each [B, K] in the order of the model's ``output_keys``, and
        ``keys``; and the guardrails: ``outside_training`` [B] (an input of the row lies outside the ranges the
        model was trained on, ``training_ranges``: the network extrapolates there) and ``impossible`` [B, K] (a
        value no beam can have: more particles than launched, an emittance, beta or energy <= 0, not finite).
        """
        images = np.asarray(images, dtype=np.float32)
        single = images.ndim == 2
        if single:
            images = images[None]
        phase = np.atleast_1d(np.asarray(phase, dtype=float))
        solenoid = np.atleast_1d(np.asarray(solenoid, dtype=float))
        if phase.size == 1 and images.shape[0] > 1:
            phase = np.full(images.shape[0], phase[0])
        if solenoid.size == 1 and images.shape[0] > 1:
            solenoid = np.full(images.shape[0], solenoid[0])
        out = self._m.predict(np.ascontiguousarray(images), phase, solenoid)
        out = {k: np.asarray(v) for k, v in out.items()}
        out["keys"] = self.output_keys
        return out

    def optimize(self, laser, objective="min:emit_n_m", constraints=(), grid=101, phase_range=None,
                 solenoid_range=None):
        """The best gun phase and solenoid for a laser spec on this surrogate, as ``photoinj optimize`` finds them
        (docs/optimize.md): a ``grid`` x ``grid`` sweep over the bounds (the model's training domain unless
        ``phase_range`` / ``solenoid_range`` = (min, max) are given), then a bounded Nelder-Mead refinement.

        ``objective`` is ``"min:KEY"`` or ``"max:KEY"`` and each constraint ``"KEY>=V"`` or ``"KEY<=V"``, KEY one of
        the model's outputs, ``emit_n_m`` (the mean of the two planes) or ``transmission``. Returns a dict:
        ``status`` (``"optimal"`` or ``"infeasible"``), ``evaluations``, ``wall_s`` and, when optimal,
        ``phase_deg``, ``solenoid``, ``objective`` and ``beam`` = ``{key: (mean, calibrated uncertainty)}``.
        """
        return dict(self._m.optimize(str(laser), str(objective), [str(c) for c in constraints], int(grid),
                                     None if phase_range is None else tuple(map(float, phase_range)),
                                     None if solenoid_range is None else tuple(map(float, solenoid_range))))


def evaluator(model, laser, size=None, fov=None):
    """A function of the shape optimizers such as Xopt expect: ``f({"phase": deg, "solenoid": s}) -> dict`` of the
    surrogate's outputs (and ``<key>_uncertainty``) for the virtual-cathode image of ``laser``.

    ``model`` is a Model or a path; the image is rendered once at the model's size and field of view (``size``,
    ``fov`` override them).
    """
    m = model if isinstance(model, Model) else Model(model)
    h, w = m.image_shape
    if h != w and size is None:
        raise ValueError(f"{m.path}: the model takes {h}x{w} images; give size= for a square render")
    image = render(laser, size or h, fov or (m.fov_m if m.fov_m > 0 else 4e-3))

    def f(variables):
        p = m.predict(image, float(variables["phase"]), float(variables["solenoid"]))
        out = {k: float(p["mean"][0, j]) for j, k in enumerate(m.output_keys)}
        out.update({k + "_uncertainty": float(p["uncertainty"][0, j]) for j, k in enumerate(m.output_keys)})
        return out

    return f
