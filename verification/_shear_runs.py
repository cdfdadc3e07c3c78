"""Shared in-situ shear runs of the E cases (one run per configuration per process, cached on disk).

The runs are the packaged default case (:mod:`spgfem.shear`) at the resolution named by
``SPGFEM_VERIFY_SHEAR_RESOLUTION`` (default ``default``; ``coarse`` for a cheaper report). Each
run's directory ``<out>/shear/<site>_<resolution>[_<field><value>...]/`` keeps its outputs (the
suffix names the ShearConfig fields given, e.g. ``_stroke0.06``, and the speed when it is not
0.5 m/s, given or the case's default: site I's default run is ``I_default_speed0.25``, as its
0.25 m/s run was before the per-case default speeds); a finished run (summary with
status ``completed`` and the same configuration) is reused instead of being run again; its
``results`` are recomputed from its ``force_displacement.csv`` with the current
:func:`spgfem.shear.analyse`, so that a run made before a new result key still reports it (a
record without the part split gives NaN for the stem-dependent keys).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

_MEMO: dict = {}


def resolution() -> str:
    return os.environ.get("SPGFEM_VERIFY_SHEAR_RESOLUTION", "default")


def shear_run(ctx, site: str, res: str | None = None, **kw) -> dict:
    from spgfem.shear import ShearConfig, ShearRecord, analyse, run

    res = res or resolution()
    cfg = ShearConfig(site=site, resolution=res, vtu=False, **kw)
    key = json.dumps(cfg.fingerprint_inputs(), sort_keys=True, default=str)
    if key in _MEMO:
        return _MEMO[key]
    # the speed is named when it is not 0.5 m/s, given or the case's default (spgfem.shear.default_speed),
    # as before the per-case defaults of 2026-12-25: a directory keeps meaning one speed
    named = {k: v for k, v in kw.items() if k != "speed"}
    if cfg.speed != 0.5:
        named["speed"] = cfg.speed
    tag = "".join(_tag(k, v) for k, v in sorted(named.items()))
    out = Path(ctx.out_dir) / "shear" / f"{site}_{res}{tag}"
    summ = out / "summary.json"
    if summ.is_file() and (out / "config.json").is_file():
        old = json.loads(summ.read_text())
        cfg_old = json.loads((out / "config.json").read_text())
        if old.get("status") == "completed" and json.dumps(cfg_old, sort_keys=True, default=str) == key:
            old["out_dir"] = str(out)
            # a run from before energy_every (2026-12-24, late) sampled its energies with the force
            old["energies_sampled_every_m"] = old.get("inputs", {}).get("config", {}).get(
                "energy_every", old.get("inputs", {}).get("config", {}).get("output_every", cfg.output_every))
            record = out / "force_displacement.csv"
            if record.is_file():
                old["results"] = analyse(ShearRecord.read_csv(record), cfg.tau_min_depth)
            _MEMO[key] = old
            return old
    if summ.is_file():  # an older run of another configuration: never reuse its summary after a crash
        summ.unlink()
    s = run(cfg, out, progress=False)
    s["out_dir"] = str(out)
    s["energies_sampled_every_m"] = cfg.energy_every
    _MEMO[key] = s
    return s


def _tag(key: str, value) -> str:
    """The directory suffix of one ShearConfig field: ``_speed0.25``, ``_soil-COH34250``."""
    if isinstance(value, dict):
        return "".join(_tag(f"{key}-{k}", v) for k, v in sorted(value.items()))
    return f"_{key}{value:g}" if isinstance(value, float) else f"_{key}{value}"
