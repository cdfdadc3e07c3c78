"""E4 — resolution: the maximum soil-only blade force changes by < 10 % between the default and the
next finer resolution (VERIFICATION.md E4).

The fine resolution (≥ 100 000 soil particles) takes hours on a 2-core machine; it runs only when
``SPGFEM_VERIFY_FINE=1``. Otherwise the coarse → default change is measured and the default → fine
row is reported as not run.

Measured (soil only, 2026-12-14/15, 2 cores; README "Status"): coarse 183.6 N → default 224.7 N
(+22 %); fine (66 k particles) stopped at 86 mm with ≥ 269 N. Refining only the blade path
(``--cut-band-mm``, ±10 mm around the cutting plane, on the default mesh): 4 mm band 223.9 N
(18 808 particles), 2.5 mm band 161.8 N (47 090 particles, −28 %). The maximum force is not
converged under either refinement, and it depends on the SPG support relative to the 5 mm blade
(dilation 1.3 / 1.5 / 1.8: 352.2 / 224.7 / 89.4 N on the default mesh). With the contact thickness
held fixed (``--sst-mm 1.45``, the 2.5 mm band's median of the default 0.5 V^{1/3}) the 4 mm band
gives 192.2 N: 4 → 2.5 mm is still −16 % at a fixed contact model. Open.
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
