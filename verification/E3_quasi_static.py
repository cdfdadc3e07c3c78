"""E3 — the shear runs are quasi-static (max E_kin/E_int ≤ 0.05 over the loading phase, the
criterion of :mod:`spgfem.quasistatic`) and their energy balance error is below 5 %."""
from __future__ import annotations

from verification import harness
from verification._shear_runs import resolution, shear_run

TITLE = "shear runs: quasi-static verdict and energy balance < 5 %"
QUICK = False
SOURCE = "VERIFICATION.md E3; CONTACT_AND_BOUNDARIES.md (quasi-static loading)"


def run(ctx):
    import os

    rows = []
    sites = ("soil-only", "II") if os.environ.get("SPGFEM_VERIFY_COMPOSITE") == "1" else ("soil-only",)
    for site in sites:
        s = shear_run(ctx, site)
        qs = s["quasi_static"]["energy_ratio"]
        rows.append(harness.compare("E3_quasi_static", f"max KE/IE, {site}", qs.get("ke_ie_max", float("nan")), 0.05, 0.0,
                                    source=SOURCE, mode="le", note=f"resolution {resolution()}, v_sim {s['inputs']['config']['speed']} m/s"))
        rows.append(harness.compare("E3_quasi_static", f"energy balance error, {site}", s["energies"]["balance_error"], 0.05,
                                    0.0, source=SOURCE, mode="le", note=f"resolution {resolution()}"))
    return rows
