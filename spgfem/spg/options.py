"""SPG part options (SPG.md §7): our names for the fields of LS-DYNA's ``*SECTION_SOLID_SPG``.

==================  =====================  ===========================================================
ours                LS-DYNA                meaning, default, allowed
==================  =====================  ===========================================================
dilation            DX = DY = DZ           support size a_{I,k} = dilation · h_{I,k}; 1.5; [1.0, 2.0]
kernel_shape        ISPLINE 0 / 2          ``cubic_box`` (tensor product, default) | ``cubic_sphere``
stabilization_eta   (ours)                 η of the displacement-smoothing penalty W = diag(V η C / h²);
                                           default 0.05 (evidence: verification A3/A5); [0, 10]
integration         (ours)                 ``dni`` (direct nodal integration) | ``vci`` (variationally
                                           consistent, Chen–Hillman–Rüter 2013, first order)
kernel_update       KERNEL 0 (ours)        ``lagrangian`` (operators on the initial reference, default) |
                                           ``updated`` (reference reset every ``update_interval`` steps)
update_interval     SMSTEP                 steps between reference updates; 15 (SMSTEP default for
                                           KERNEL 0); integer ≥ 1. With ``updated`` the stabilisation
                                           then acts like a viscosity ∝ update_interval·Δt (measured:
                                           SPGPart.update_reference)
carry_stabilization (ours)                 keep the stabilisation force of each reset as a constant
                                           nodal force afterwards; default False: the stabilisation acts
                                           on the displacement since the last reset (SPG.md §4) — see
                                           SPGPart.update_reference for the measured reason
bond_failure        IDAM                   ``0`` off, ``1`` effective plastic strain (mean of the pair ≥ FS)
fs                  FS                     critical effective plastic strain; 1e10 (off); > 0
fs_length           (ours)                 L_ref, m: length-scaled FS. 0 (off, default): IDAM 1 as LS-DYNA.
                                           > 0: particle N's strain counts as ε̄p_N·h_N/L_ref, h_N =
                                           V⁰_N^{1/3}, so the bond breaks at ½(ε̄p_N h_N + ε̄p_J h_J) ≥
                                           FS·L_ref — a plastic displacement across a particle, not a
                                           strain; FS is then the strain at spacing L_ref (SPGPart.
                                           check_bonds; measured reason: docs/shear.md); [0, 1] m
stretch             STRETCH                critical stretch λ ≥ STRETCH or ≤ 1/STRETCH; 1e10 (off); > 1
volume_fail         (ours; cf. PSFAIL)     a particle whose volume det F·V⁰ falls to ≤ volume_fail ×
                                           its initial volume becomes free (mass kept, no internal
                                           force: SPGPart.check_volumes); 0 (off); [0, 1); the blade
                                           shear sets 0.1 (ShearConfig.volume_fail)
==================  =====================  ===========================================================

``kernel_update = "eulerian"`` (KERNEL 1) is named in SPG.md but not implemented: it is refused with
a clear error rather than silently treated as another option.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass

from spgfem.errors import UserError

_CHOICES = {
    "kernel_shape": ("cubic_box", "cubic_sphere"),
    "integration": ("dni", "vci"),
    "kernel_update": ("lagrangian", "updated"),
}


@dataclass
class SPGOptions:
    """Options of one SPG part; see the module docstring for the LS-DYNA names and ranges."""

    dilation: float = 1.5
    kernel_shape: str = "cubic_box"
    stabilization_eta: float = 0.05
    integration: str = "dni"
    kernel_update: str = "lagrangian"
    update_interval: int = 15
    carry_stabilization: bool = False
    bond_failure: int = 1
    fs: float = 1e10
    fs_length: float = 0.0
    stretch: float = 1e10
    volume_fail: float = 0.0

    def __post_init__(self) -> None:
        self.validate()

    # ------------------------------------------------------------------ validation
    def validate(self) -> "SPGOptions":
        """Raise :class:`UserError` naming field, value and allowed range for any bad value."""
        self.dilation = _num("dilation", self.dilation, 1.0, 2.0, True, True)
        self.stabilization_eta = _num("stabilization_eta", self.stabilization_eta, 0.0, 10.0, True, True)
        self.fs = _num("fs", self.fs, 0.0, math.inf, False, True)
        self.fs_length = _num("fs_length", self.fs_length, 0.0, 1.0, True, True)
        self.stretch = _num("stretch", self.stretch, 1.0, math.inf, False, True)
        self.volume_fail = _num("volume_fail", self.volume_fail, 0.0, 1.0, True, False)
        for key, allowed in _CHOICES.items():
            val = getattr(self, key)
            if key == "kernel_update" and val == "eulerian":
                raise UserError("spg.kernel_update = 'eulerian' (KERNEL 1) is not implemented; "
                                "allowed: 'lagrangian', 'updated'")
            if val not in allowed:
                raise UserError(f"spg.{key} = {val!r} is not allowed; choose one of "
                                f"{', '.join(repr(a) for a in allowed)}")
        ui = self.update_interval
        if isinstance(ui, bool) or not isinstance(ui, (int, float)) or ui != int(ui) or int(ui) < 1:
            raise UserError(f"spg.update_interval = {ui!r} must be an integer in [1, inf)")
        self.update_interval = int(ui)
        if not isinstance(self.carry_stabilization, bool):
            raise UserError(f"spg.carry_stabilization = {self.carry_stabilization!r} must be true or false")
        bf = self.bond_failure
        if isinstance(bf, bool) or bf not in (0, 1):
            raise UserError(f"spg.bond_failure = {bf!r} must be 0 (off) or 1 (IDAM 1: effective plastic strain)")
        self.bond_failure = int(bf)
        return self

    @classmethod
    def from_dict(cls, d: dict | None) -> "SPGOptions":
        """Options from a mapping (a TOML ``[parts.NAME.spg]`` table); unknown keys are refused
        with the closest valid key named."""
        d = dict(d or {})
        valid = [f.name for f in dataclasses.fields(cls)]
        for key in d:
            if key not in valid:
                close = difflib.get_close_matches(key, valid, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise UserError(f"spg: unknown option {key!r}{hint} (valid: {', '.join(valid)})")
        return cls(**d)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @property
    def box(self) -> bool:
        return self.kernel_shape == "cubic_box"


def _num(name, value, lo, hi, lo_inc, hi_inc) -> float:
    try:
        if isinstance(value, bool):
            raise TypeError
        v = float(value)
    except (TypeError, ValueError):
        raise UserError(f"spg.{name} = {value!r} is not a number") from None
    ok = math.isfinite(v) or (hi == math.inf and v == math.inf)
    ok = ok and (v >= lo if lo_inc else v > lo) and (v <= hi if hi_inc else v < hi)
    if not ok:
        lb = "[" if lo_inc else "("
        rb = "]" if hi_inc else ")"
        raise UserError(f"spg.{name} = {v:g} is outside the allowed range {lb}{lo:g}, {hi:g}{rb}")
    return v
