#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Checks a `photoinj scan` dataset against docs/formats.md ("Dataset file") and docs/dataset.md with plain h5py.

usage: check_dataset.py DATA.h5 N_LASERS N_POINTS SCREEN[,SCREEN...]
Exit 0 when the layout is right; otherwise prints every problem and exits 1.
"""
import sys

import h5py
import numpy as np

KEYS = ["n_particles", "emit_nx_m", "emit_ny_m", "alpha_x", "alpha_y", "beta_x_m", "beta_y_m", "energy_MeV",
        "sigma_x_m", "sigma_y_m", "sigma_t_s", "charge_C", "mean_x_m", "mean_y_m", "mean_xp_rad", "mean_yp_rad"]


def main():
    path, n_lasers, n_points, screens = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4].split(",")
    problems = []

    def need(cond, what):
        if not cond:
            problems.append(what)

    with h5py.File(path, "r") as f:
        for attr in ("photoinj_version", "config", "seed"):
            need(attr in f.attrs, f"root attribute {attr}")
        cfg = f.attrs.get("config", b"")
        cfg = cfg.decode() if isinstance(cfg, bytes) else str(cfg)
        need("phase_deg" in cfg and ("lasers" in cfg or "laser_family" in cfg), "config attribute holds the scan TOML")
        need(f["/lasers"].shape == (n_lasers,) and f["/lasers"].dtype.kind == "S", "/lasers [L] strings")
        img = f["/images"]
        need(img.ndim == 3 and img.shape[0] == n_lasers and img.dtype == np.float32, "/images [L,H,W] float32")
        need(abs(float(np.max(img[...])) - 1.0) < 1e-6, "/images normalized to max 1")
        for name, dtype in (("laser_index", np.int32), ("phase_deg", np.float64), ("solenoid", np.float64),
                            ("status", np.int8), ("seed", np.uint64), ("wall_s", np.float64)):
            d = f["/points/" + name]
            need(d.shape == (n_points,) and d.dtype == dtype, f"/points/{name} [N] {np.dtype(dtype).name}")
        need(f["/points/error"].shape == (n_points,) and f["/points/error"].dtype.kind == "S", "/points/error")
        status = f["/points/status"][...]
        need(set(np.unique(status)).issubset({0, 1, 2}), "status values in {0, 1, 2}")
        need(np.all(status == 1), "every point done")
        li = f["/points/laser_index"][...]
        need(li.min() == 0 and li.max() == n_lasers - 1 and np.all(np.diff(li) >= 0), "laser slowest")
        for s in screens:
            for k in KEYS:
                d = f[f"/outputs/{s}/{k}"]
                need(d.shape == (n_points,) and d.dtype == np.float64, f"/outputs/{s}/{k} [N] float64")
            need(np.all(np.isfinite(f[f"/outputs/{s}/emit_nx_m"][...])), f"{s}: finite emittances")
            need("z_m" in f[f"/outputs/{s}"].attrs, f"/outputs/{s} attribute z_m")
            need(f[f"/reference/{s}/energy_MeV"].shape == (n_points,), f"/reference/{s}/energy_MeV")
        need(f["/reference/crest_phase_deg"].shape == (n_points,), "/reference/crest_phase_deg")
        need([x.decode() for x in f["/screens"][...]] == screens, "/screens")
        # Self-describing: the energy window and a description at the root, and every dataset's unit (the key's
        # suffix where it has one) and description as attributes, so that h5py alone says how to read the file.
        for attr in ("energy_window", "min_transmission", "description"):
            need(attr in f.attrs, f"root attribute {attr}")
        units = {"_m": "m", "_MeV": "MeV", "_s": "s", "_C": "C", "_deg": "deg"}

        def check_described(name, obj):
            if not isinstance(obj, h5py.Dataset):
                return
            need("unit" in obj.attrs and "description" in obj.attrs, f"/{name}: attributes unit and description")
            unit = obj.attrs.get("unit", b"")
            unit = unit.decode() if isinstance(unit, bytes) else str(unit)
            for suffix, u in units.items():
                if name.endswith(suffix):
                    need(unit == u, f"/{name}: unit {unit!r}, the key says {u!r}")

        f.visititems(check_described)
        # The status codes by name (CF conventions: flag_values and flag_meanings).
        st = f["/points/status"].attrs
        need(list(st.get("flag_values", [])) == [0, 1, 2], "/points/status attribute flag_values [0, 1, 2]")
        meanings = st.get("flag_meanings", b"")
        meanings = meanings.decode() if isinstance(meanings, bytes) else str(meanings)
        need(meanings == "not_run done failed", f"/points/status flag_meanings {meanings!r}")
    for p in problems:
        print("layout problem:", p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
