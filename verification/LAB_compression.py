"""LAB_compression — unconfined (and triaxial) compression of an SPG cylinder vs the material point.

Rig: :mod:`spgfem.lab.compression` (39.1 mm × 80 mm cylinder, frictionless platens as SPC in z,
follower cell pressure on the side for σ₃ > 0). Card: ``mohr_coulomb`` c = 10 kPa, φ = ψ = 30°.
Reference: the peak deviator of the material-point driver (:mod:`materials.point_driver`) on the
same card and path (= the closed form 2c√N_φ = 34.641 kPa unconfined, σ₃(N_φ − 1) + 2c√N_φ =
234.641 kPa at σ₃ = 100 kPa; VERIFICATION.md B3).

Rows: unconfined peak q within 3 % of the material-point value; triaxial (σ₃ = 100 kPa) peak q
within 3 %. Quick: 6 × 12 cells; full: the rig's default 10 × 20.
"""
from __future__ import annotations

from verification.harness import compare

TITLE = "Compression rig: unconfined / triaxial peak q vs the material-point driver (3 %)"
QUICK = True
SOURCE = "materials.point_driver on the same card (closed forms: VERIFICATION.md B3)"


def run(ctx):
    from spgfem.lab import compression as cm

    kw = dict(n_across=6, n_z=12) if ctx.quick else {}
    cfg = cm.Config(confinements=(0.0, 100e3), vtu=False, **kw).validate()
    out = ctx.plot_path("LAB_compression")
    s = cm.run(cfg, out, progress=False)
    plots = [str(out / "compression.png")]
    rows = []
    for p in s["per_confinement"]:
        s3 = p["confinement_Pa"]
        what = "unconfined" if s3 == 0 else f"triaxial σ3 = {s3 / 1e3:g} kPa"
        rows.append(compare("LAB_compression", f"{what}: peak q vs material point", p["peak_q_Pa"],
                            p["point_driver_peak_q_Pa"], 0.03, unit="Pa", source=SOURCE, plots=plots,
                            note=f"{p['counts']['particles']} particles, peak at ε_a = {p['peak_axial_strain'] * 100:.2f} %; "
                                 f"q with A0/(1−ε) {p['peak_q_const_volume_area_Pa'] / 1e3:.2f} kPa; KE/IE max "
                                 f"{p['quasi_static'].get('ke_ie_max', float('nan')):.3f}; frictionless platens"))
    return rows
