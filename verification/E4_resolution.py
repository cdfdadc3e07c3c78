"""E4 — resolution: the maximum soil-only blade force changes by < 10 % between the default and the
next finer resolution (VERIFICATION.md E4).

The fine resolution (≥ 100 000 soil particles) takes hours on a 2-core machine; it runs only when
``SPGFEM_VERIFY_FINE=1``. Otherwise the coarse → default change is measured and the default → fine
row is reported as not run.
"""
from __future__ import annotations

import os

from verification import harness
from verification._shear_runs import shear_run

TITLE = "soil-only max force: change between resolutions < 10 %"
QUICK = False
SOURCE = "VERIFICATION.md E4"


def run(ctx):
    rows = []
    coarse = shear_run(ctx, "soil-only", "coarse")["results"]["max_force_N"]
    default = shear_run(ctx, "soil-only", "default")["results"]["max_force_N"]
    rows.append(harness.compare("E4_resolution", "max force coarse → default (informative)", default, coarse, 0.10,
                                unit="N", source=SOURCE, note="the bar itself is default → fine"))
    if os.environ.get("SPGFEM_VERIFY_FINE") == "1":
        fine = shear_run(ctx, "soil-only", "fine")["results"]["max_force_N"]
        rows.append(harness.compare("E4_resolution", "max force default → fine", fine, default, 0.10, unit="N", source=SOURCE))
    else:
        rows.append(harness.not_run("E4_resolution", "fine resolution not run (set SPGFEM_VERIFY_FINE=1; hours on 2 cores)",
                                    "max force default → fine"))
    return rows
