"""Experimental designs for calibration studies, in coded units, with coded ↔ actual conversion.

Coding (every design here): a factor with range [low, high] has centre m = (low + high)/2 and
half-range h = (high − low)/2; the coded level is

    x = (ξ − m) / h        ξ = m + h·x                                   (eq. D1)

so low ↔ −1 and high ↔ +1. Central-composite axial points may lie at |x| = α > 1 (outside the box).

Designs (``kind``):

* ``full_factorial``  — all level combinations (pyDOE3 ``fullfact``), levels evenly spaced in [−1, 1].
* ``two_level``       — 2^k factorial (pyDOE3 ``ff2n``).
* ``fractional``      — 2^(k−p) from generators, e.g. ``"a b c ab ac"`` (pyDOE3 ``fracfact``).
* ``plackett_burman`` — N runs, N a multiple of 4 and N > k (pyDOE3 ``pbdesign``; the textbook
  cyclic generators of Plackett & Burman (1946) for N = 8, 12, 16, 20, 24 via ``method="cyclic"``).
* ``box_behnken``     — 3–7 factors. k = 3, 4, 5: pyDOE3 ``bbdesign`` (±1 on every pair of factors,
  others at 0) — identical to Box & Behnken (1960). k = 6, 7: pyDOE3 also uses all pairs
  (60 and 84 runs) which is *not* the Box–Behnken design; the textbook designs combine a 2³
  factorial on the blocks of an incomplete block design (48 and 56 runs), built here (``_BB_BLOCKS``).
* ``central_composite`` — 2^k factorial + 2k axial points at ±α + centre (pyDOE3 ``ccdesign``);
  α = ``"rotatable"`` ((2^k)^{1/4}), ``"face"`` (α = 1) or a number.
* ``latin_hypercube`` — n points, one per stratum of each factor (pyDOE3 ``lhs``, seeded), coded in
  [−1, 1].

Centre points are appended as coded zeros; the run order is a seeded random permutation.
"""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field

import numpy as np

from spgfem.errors import UserError

KINDS = ("full_factorial", "two_level", "fractional", "plackett_burman", "box_behnken",
         "central_composite", "latin_hypercube")


@dataclass(frozen=True)
class Factor:
    """One factor: a dotted parameter name (``card.CVAL``) and its range [low, high] in SI units."""

    name: str
    low: float
    high: float
    unit: str = ""
    label: str = ""

    def __post_init__(self):
        for attr in ("low", "high"):
            v = getattr(self, attr)
            if not isinstance(v, (int, float)) or not math.isfinite(float(v)):
                raise UserError(f"factor {self.name!r}: {attr} = {v!r} must be a finite number")
        if not float(self.low) < float(self.high):
            raise UserError(f"factor {self.name!r}: low = {self.low:g} must be < high = {self.high:g}")

    @property
    def centre(self) -> float:
        return 0.5 * (float(self.low) + float(self.high))

    @property
    def half_range(self) -> float:
        return 0.5 * (float(self.high) - float(self.low))


def to_actual(coded, factors) -> np.ndarray:
    """Coded levels (n, k) → actual values (n, k), eq. D1: ξ = m + h·x."""
    x = np.atleast_2d(np.asarray(coded, dtype=float))
    m = np.array([f.centre for f in factors])
    h = np.array([f.half_range for f in factors])
    if x.shape[1] != len(factors):
        raise ValueError(f"to_actual: {x.shape[1]} columns for {len(factors)} factors")
    return m + h * x


def to_coded(actual, factors) -> np.ndarray:
    """Actual values (n, k) → coded levels (n, k), eq. D1: x = (ξ − m)/h."""
    a = np.atleast_2d(np.asarray(actual, dtype=float))
    m = np.array([f.centre for f in factors])
    h = np.array([f.half_range for f in factors])
    if a.shape[1] != len(factors):
        raise ValueError(f"to_coded: {a.shape[1]} columns for {len(factors)} factors")
    return (a - m) / h


@dataclass
class Design:
    """A design: coded matrix (rows in standard order), the run order, and which rows are centre points."""

    kind: str
    factors: list[Factor]
    coded: np.ndarray
    centre: np.ndarray  # bool (n,)
    run_order: np.ndarray  # permutation: run i is standard row run_order[i]
    info: dict = field(default_factory=dict)

    @property
    def actual(self) -> np.ndarray:
        return to_actual(self.coded, self.factors)

    @property
    def n_runs(self) -> int:
        return int(self.coded.shape[0])

    def points(self) -> list[dict[str, float]]:
        """Design points in run order, as {dotted name: actual value}."""
        act = self.actual
        names = [f.name for f in self.factors]
        return [dict(zip(names, map(float, act[i]))) for i in self.run_order]


# ---------------------------------------------------------------------------------------------
# Textbook generators
# ---------------------------------------------------------------------------------------------
# Plackett & Burman (1946), first rows of the cyclic designs (Montgomery, Design and Analysis of
# Experiments, Table "Plackett–Burman generators"): rows 2..N−1 are cyclic shifts, the last row is
# all minus.
PB_CYCLIC = {
    8: "+++-+--",
    12: "++-+++---+-",
    16: "++++-+-++--+---",
    20: "++--++++-+-+----++-",
    24: "+++++-+-++--++--+-+----",
}

# Box & Behnken (1960): factors combined three at a time on an incomplete block design
# (1-based factor numbers). k = 6: partially balanced, each factor in 3 blocks; k = 7: the
# balanced (7, 3, 1) design (Fano plane), each pair once.
_BB_BLOCKS = {
    6: ((1, 2, 4), (2, 3, 5), (3, 4, 6), (1, 4, 5), (2, 5, 6), (1, 3, 6)),
    7: ((4, 5, 6), (1, 6, 7), (2, 5, 7), (1, 2, 4), (3, 4, 7), (1, 3, 5), (2, 3, 6)),
}


def pb_cyclic(n_runs: int) -> np.ndarray:
    """Textbook cyclic Plackett–Burman matrix (n_runs × n_runs−1) for N in :data:`PB_CYCLIC`."""
    if n_runs not in PB_CYCLIC:
        raise UserError(f"plackett_burman: method 'cyclic' has N in {sorted(PB_CYCLIC)}; got runs = {n_runs}")
    g = np.array([1.0 if c == "+" else -1.0 for c in PB_CYCLIC[n_runs]])
    rows = [np.roll(g, i) for i in range(n_runs - 1)]
    rows.append(-np.ones(n_runs - 1))
    return np.array(rows)


def _check_k(kind: str, k: int, lo: int, hi: int | None = None):
    if not isinstance(k, (int, np.integer)) or k < lo or (hi is not None and k > hi):
        rng = f"[{lo}, {hi}]" if hi is not None else f">= {lo}"
        raise UserError(f"{kind}: number of factors = {k} is outside the allowed range {rng}")


def plackett_burman(k: int, runs: int | None = None, method: str = "pydoe3") -> np.ndarray:
    """Plackett–Burman screening matrix, N runs × k factors, N a multiple of 4, N > k.

    ``runs`` defaults to the smallest multiple of 4 above k. ``method="pydoe3"`` uses
    ``pyDOE3.pbdesign`` (Hadamard construction), ``"cyclic"`` the 1946 generators.
    """
    _check_k("plackett_burman", k, 1)
    n = runs if runs is not None else 4 * (k // 4 + 1)
    if n % 4 or n <= k:
        raise UserError(f"plackett_burman: runs = {n} must be a multiple of 4 and > number of factors {k}")
    if method == "cyclic":
        return pb_cyclic(n)[:, :k]
    if method != "pydoe3":
        raise UserError(f"plackett_burman: method = {method!r}; allowed: 'pydoe3', 'cyclic'")
    import pyDOE3

    m = pyDOE3.pbdesign(n - 1)
    if m.shape[0] != n:  # pbdesign picks its own N; never silently change the run count
        raise UserError(f"plackett_burman: pyDOE3 has no {n}-run design (it gives {m.shape[0]}); "
                        f"use method = 'cyclic' (N in {sorted(PB_CYCLIC)})")
    return m[:, :k].astype(float)


def box_behnken(k: int) -> np.ndarray:
    """Box–Behnken matrix without centre points, 3 ≤ k ≤ 7 (module docstring)."""
    _check_k("box_behnken", k, 3, 7)
    if k <= 5:
        import pyDOE3

        return pyDOE3.bbdesign(k, center=0).astype(float)
    import pyDOE3

    f3 = pyDOE3.ff2n(3)
    rows = []
    for blk in _BB_BLOCKS[k]:
        block = np.zeros((8, k))
        block[:, [b - 1 for b in blk]] = f3
        rows.append(block)
    return np.vstack(rows)


def central_composite(k: int, alpha="face") -> tuple[np.ndarray, float]:
    """Central composite matrix (2^k factorial + 2k axial) without centre points, and α.

    ``alpha``: ``"face"`` (α = 1, pyDOE3 ``ccdesign(face="ccf")``), ``"rotatable"``
    (α = (2^k)^{1/4}, pyDOE3 ``ccdesign(face="ccc")``) or a number > 0 (axial points at ±α).
    """
    _check_k("central_composite", k, 2, 10)
    import pyDOE3

    if alpha in ("face", "rotatable"):
        face = "ccf" if alpha == "face" else "ccc"
        m = pyDOE3.ccdesign(k, center=(0, 0), alpha="rotatable", face=face).astype(float)
        return m, float(np.abs(m[2 ** k:]).max())
    try:
        a = float(alpha)
    except (TypeError, ValueError):
        raise UserError(f"central_composite: alpha = {alpha!r}; allowed: 'face', 'rotatable' "
                        "or a number > 0") from None
    if not (math.isfinite(a) and a > 0):
        raise UserError(f"central_composite: alpha = {a:g} must be > 0")
    fact = pyDOE3.ff2n(k).astype(float)
    axial = np.zeros((2 * k, k))
    for i in range(k):
        axial[2 * i, i] = -a
        axial[2 * i + 1, i] = a
    return np.vstack([fact, axial]), a


def full_factorial(levels) -> np.ndarray:
    """All combinations; ``levels`` = list of level counts (≥ 2) per factor; coded in [−1, 1]."""
    import pyDOE3

    lv = [int(v) for v in levels]
    for i, v in enumerate(lv):
        if v < 2:
            raise UserError(f"full_factorial: levels[{i}] = {v} must be >= 2")
    idx = pyDOE3.fullfact(lv)
    return 2.0 * idx / (np.array(lv, dtype=float) - 1.0) - 1.0


def fractional(generators: str, k: int) -> np.ndarray:
    """2^(k−p) fractional factorial from a generator string (pyDOE3 ``fracfact``)."""
    import pyDOE3

    words = generators.split()
    if len(words) != k:
        raise UserError(f"fractional: generators {generators!r} define {len(words)} columns for {k} factors")
    return pyDOE3.fracfact(generators).astype(float)


def latin_hypercube(k: int, n: int, seed: int = 0, criterion: str | None = "maximin") -> np.ndarray:
    """n-point Latin hypercube in coded [−1, 1]^k (pyDOE3 ``lhs``, seeded)."""
    _check_k("latin_hypercube", k, 1)
    if n < 2:
        raise UserError(f"latin_hypercube: runs = {n} must be >= 2")
    import pyDOE3

    u = pyDOE3.lhs(k, samples=n, criterion=criterion, seed=int(seed))
    return 2.0 * u - 1.0


def make_design(kind: str, factors: list[Factor], *, centre: int = 0, runs: int | None = None,
                seed: int = 0, randomise: bool = True, alpha="face", levels=None,
                generators: str | None = None, method: str = "pydoe3") -> Design:
    """Build a design of ``kind`` (:data:`KINDS`) over ``factors`` with ``centre`` centre points.

    The run order is a permutation drawn from ``numpy.random.default_rng(seed)`` (identity when
    ``randomise`` is False).
    """
    if kind not in KINDS:
        close = difflib.get_close_matches(str(kind), KINDS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise UserError(f"design = {kind!r} is unknown{hint}; allowed: {', '.join(KINDS)}")
    k = len(factors)
    if k == 0:
        raise UserError("design: no factors")
    names = [f.name for f in factors]
    if len(set(names)) != k:
        raise UserError(f"design: duplicate factor names in {names}")
    if not isinstance(centre, (int, np.integer)) or centre < 0:
        raise UserError(f"design: centre = {centre!r} must be an integer >= 0")
    info: dict = {}
    if kind == "full_factorial":
        m = full_factorial(levels if levels is not None else [3] * k)
    elif kind == "two_level":
        import pyDOE3

        m = pyDOE3.ff2n(k).astype(float)
    elif kind == "fractional":
        if not generators:
            raise UserError("fractional: 'generators' is required (e.g. \"a b c ab ac\")")
        m = fractional(generators, k)
    elif kind == "plackett_burman":
        m = plackett_burman(k, runs, method)
    elif kind == "box_behnken":
        m = box_behnken(k)
    elif kind == "central_composite":
        m, a = central_composite(k, alpha)
        info["alpha"] = a
    else:
        m = latin_hypercube(k, runs if runs is not None else 10 * k, seed)
    coded = np.vstack([m, np.zeros((centre, k))]) if centre else np.asarray(m, dtype=float)
    is_c = np.zeros(coded.shape[0], dtype=bool)
    if centre:
        is_c[-centre:] = True
    n = coded.shape[0]
    order = np.random.default_rng(seed).permutation(n) if randomise else np.arange(n)
    return Design(kind=kind, factors=list(factors), coded=coded, centre=is_c, run_order=order, info=info)
