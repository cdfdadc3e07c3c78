"""Material cards: validation errors, library, moduli of the paper's soil."""
import math

import numpy as np
import pytest

import materials
from materials import MaterialCardError, library

SOIL = dict(RO=2640.0, SPGRAV=2.64, K=7.96e6, G=1.34e6, PHIMAX=0.435, COH=68500.0, ECCEN=0.7)


def test_every_model_registered_with_api():
    for name in ("elastic", "fhwa_soil", "mohr_coulomb", "plastic_kinematic", "isotropic_plastic", "rigid"):
        m = materials.get(name)
        for attr in ("validate", "pack", "density", "bulk_modulus", "shear_modulus", "kernel"):
            assert callable(getattr(m, attr))
    for name in ("fhwa_soil", "mohr_coulomb", "plastic_kinematic", "isotropic_plastic"):
        assert "eps_p" in materials.get(name).history


@pytest.mark.parametrize("field,value,needle", [
    ("ECCEN", 0.5, "ECCEN = 0.5 is outside the allowed range (0.5, 1]"),
    ("ECCEN", 1.2, "ECCEN = 1.2 is outside"),
    ("K", -1.0, "K = -1 is outside the allowed range (0, inf)"),
    ("G", 0.0, "G = 0 is outside"),
    ("PHIMAX", 2.0, "PHIMAX = 2 is outside"),
    ("PWKSK", 1.0, "pore-water law is not implemented"),
    ("INTRMX", 2.5, "INTRMX = 2.5 must be an integer"),
])
def test_fhwa_card_errors_name_field_value_range(field, value, needle):
    with pytest.raises(MaterialCardError, match=None) as exc:
        materials.get("fhwa_soil").validate(dict(SOIL, **{field: value}))
    assert needle in str(exc.value)


def test_unknown_field_suggests_and_missing_field_named():
    with pytest.raises(MaterialCardError, match="did you mean 'ECCEN'"):
        materials.get("fhwa_soil").validate(dict(SOIL, ECENN=0.7))
    card = dict(SOIL)
    card.pop("COH")
    with pytest.raises(MaterialCardError, match="'COH' is missing"):
        materials.get("fhwa_soil").validate(card)
    with pytest.raises(MaterialCardError, match="LCHAR"):
        materials.get("fhwa_soil").validate(dict(SOIL, DINT=0.01, VDFM=10.0))


def test_poisson_and_mc_ranges():
    with pytest.raises(MaterialCardError, match=r"PR = 0.5 is outside the allowed range \(-1, 0.5\)"):
        materials.get("plastic_kinematic").validate(dict(RO=1.0, E=1e6, PR=0.5, SIGY=1.0))
    with pytest.raises(MaterialCardError, match="ETAN"):
        materials.get("plastic_kinematic").validate(dict(RO=1.0, E=1e6, PR=0.3, SIGY=1.0, ETAN=2e6))
    mc = dict(RO=1.0, GMOD=1e6, RNU=0.3, PHI=0.5, CVAL=1e3)
    with pytest.raises(MaterialCardError, match="PSI"):
        materials.get("mohr_coulomb").validate(dict(mc, PSI=0.6))
    with pytest.raises(MaterialCardError, match="TCUT"):
        materials.get("mohr_coulomb").validate(dict(mc, TCUT=1e9))
    v = materials.get("mohr_coulomb").validate(mc)
    assert v["TCUT"] == pytest.approx(1e3 / math.tan(0.5))  # default: apex, cut-off off
    assert materials.get("mohr_coulomb").pack(v)[8] == 0.0


def test_library_cards_load_and_sources():
    names = library.names()
    for n in ["maize_inner_soil", "maize_outer_soil", "maize_stem", "blade_65Mn"] + [
            f"maize_root_level_{k}" for k in range(1, 9)]:
        assert n in names
        card = library.load(n)
        assert card["source"]
        materials.get(card["model"]).pack(card)
    assert library.load("maize_root_level_4")["SIGY"] == 14.3e6
    assert library.load("maize_outer_soil")["COH"] == 49860.0  # Table 3, not Table 1's "4.5 MPa"
    with pytest.raises(MaterialCardError, match="did you mean 'maize_stem'"):
        library.load("maize_stme")


@pytest.mark.parametrize("name,E_paper,nu_paper", [("maize_inner_soil", 3.82e6, 0.42),
                                                   ("maize_outer_soil", 3.5e6, 0.41)])
def test_soil_E_and_nu_from_K_and_G(name, E_paper, nu_paper):
    """Table 3: E and ν follow from K and G. E = 9KG/(3K+G), ν = (3K−2G)/(2(3K+G)).

    From the listed K = 7.96, G = 1.34 MPa the inner soil gives E = 3.807 MPa (−0.35 % from 3.82):
    3.82 lies at the edge of what K and G, rounded to 3 significant figures, allow — the check is
    that the paper's rounded E and ν are reachable within that rounding box.
    """
    c = library.load(name)
    K, G = c["K"], c["G"]
    E = 9 * K * G / (3 * K + G)
    nu = (3 * K - 2 * G) / (2 * (3 * K + G))
    assert round(nu, 2) == nu_paper
    dK, dG = 0.005e6, 0.005e6
    Es = [9 * k * g / (3 * k + g) for k in (K - dK, K + dK) for g in (G - dG, G + dG)]
    e_lo, e_hi = (E_paper - 0.005e6, E_paper + 0.005e6) if name.endswith("inner_soil") else (E_paper - 0.05e6, E_paper + 0.05e6)
    assert min(Es) <= e_hi and max(Es) >= e_lo
    assert abs(E - E_paper) / E_paper < 0.005
    assert materials.get("fhwa_soil").bulk_modulus(c) == K


def test_air_void_strain_and_finding():
    from materials.fhwa import air_void_strain

    c = library.load("maize_inner_soil")
    eps = air_void_strain(c)
    w = 0.2134
    assert eps == pytest.approx(1 - 2640 / (1000 * (1 + w)) * (w + 1 / 2.64))
    assert eps < 0  # the paper's RO = 1000·SPGRAV leaves no void space (documented finding)
    dry = dict(c, RO=1500.0, MCONT=0.1)
    assert 0 < air_void_strain(dry) < 1


def test_erosion_table_validation():
    card = dict(library.load("maize_root_level_1"), erosion={"FAIL": 0.3, "MXEPS": 0.5})
    v = materials.get("isotropic_plastic").validate(card)
    assert v["erosion"] == {"FAIL": 0.3, "MXEPS": 0.5}
    with pytest.raises(MaterialCardError, match="did you mean 'MXEPS'"):
        materials.get("isotropic_plastic").validate(dict(card, erosion={"MXEPSS": 0.5}))
    with pytest.raises(MaterialCardError, match="MNEPS"):
        materials.get("isotropic_plastic").validate(dict(card, erosion={"MNEPS": 0.5}))


def test_elastic_alias_moduli():
    m = materials.get("elastic")
    c = m.validate(dict(RO=1000.0, E=3.0e6, PR=0.25))
    assert m.bulk_modulus(c) == pytest.approx(2.0e6)
    assert m.shear_modulus(c) == pytest.approx(1.2e6)
    assert np.allclose(m.pack(c), [1000.0, 2.0e6, 1.2e6])


def test_materials_imports_neither_spgfem_nor_geometry():
    import subprocess
    import sys

    code = ("import sys, materials, materials.library, materials.point_driver, materials.erosion; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('spgfem', 'geometry')]; "
            "sys.exit(1 if bad else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
