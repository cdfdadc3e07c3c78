"""Stubble traits table: stem and branching-root levels (primary paper, Table 4).

The table is a CSV with the columns of ``geometry/data/maize_stubble_traits.csv`` (the primary
paper's Table 4, packaged as the default). Lengths in the table are in **mm** and angles in
**degrees**; :class:`Traits` holds them converted to **metres** and **radians** (SI inside).

Columns used by the geometry (others — density, moduli — are carried through untouched in
``Level.extra`` for the material layer):

============== ======================================================================
level          0 = stem, 1..8 = branching-root levels
part           ``stem`` or ``root``
mean_diameter  stem / root diameter d [mm]
count          roots in the level, evenly spaced around the stem (stem row: 1)
depth_mm       depth h below the ground where the level leaves the stem [mm]
               (negative = above ground; the stem row gives the stem top, −84 mm)
distance_mm    horizontal distance s from the stem axis to the root's lowest point [mm]
angle_deg      angle θ between root and stem axis [deg], 0 = straight down
============== ======================================================================

Validation errors are :class:`TraitsError` (a ``ValueError``) naming the file, the row (1-based
data row and level) and the column, the value and the allowed range.
"""
from __future__ import annotations

import csv
import io
import math
import warnings
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

MM = 1e-3
REQUIRED_COLUMNS = ("level", "part", "mean_diameter_mm", "count", "depth_mm", "distance_mm", "angle_deg")
#: Roots of a diameter ≤ this are capillary roots, ignored by the paper (Section 2.3.1 (1)) [m].
CAPILLARY_DIAMETER = 0.3 * MM


class TraitsError(ValueError):
    """A traits table is missing a column, or a value is out of range (message names row/column)."""


@dataclass(frozen=True)
class Level:
    """One branching-root level (SI: metres, radians)."""

    level: int
    diameter: float          # d [m] (Table 4 "mean diameter")
    count: int               # roots in the circular array
    depth: float             # h [m], depth below ground where the roots leave the stem (z = −h)
    distance: float          # s [m], horizontal distance of the lowest point from the stem axis
    angle: float             # θ [rad] between root and stem axis (0 = straight down)
    azimuth0: float = 0.0    # azimuth of the first root of the array [rad]
    extra: dict = field(default_factory=dict, compare=False, hash=False)


@dataclass(frozen=True)
class Traits:
    """Stem (diameter, top height) and the branching-root levels."""

    stem_diameter: float     # [m]
    stem_top: float          # height of the stem top above ground [m] (Table 4: depth −84 mm)
    levels: tuple[Level, ...]
    source: str = "default"
    stem_extra: dict = field(default_factory=dict, compare=False, hash=False)

    def key(self) -> tuple:
        """Hashable geometric content (for the mesh cache)."""
        return (round(self.stem_diameter, 12), round(self.stem_top, 12),
                tuple((l.level, round(l.diameter, 12), l.count, round(l.depth, 12), round(l.distance, 12),
                       round(l.angle, 12), round(l.azimuth0, 12)) for l in self.levels))

    @property
    def n_roots(self) -> int:
        return sum(l.count for l in self.levels)


def default_traits_path() -> Path:
    return Path(str(resources.files("geometry") / "data" / "maize_stubble_traits.csv"))


def _num(raw: str, col: str, where: str, *, integer: bool = False, allow_blank: bool = False):
    s = (raw or "").strip()
    if s == "":
        if allow_blank:
            return None
        raise TraitsError(f"{where}: column {col!r} is blank; a number is required")
    try:
        v = float(s)
    except ValueError:
        raise TraitsError(f"{where}: column {col!r} = {s!r} is not a number") from None
    if not math.isfinite(v):
        raise TraitsError(f"{where}: column {col!r} = {s!r} is not finite")
    if integer:
        if v != int(v):
            raise TraitsError(f"{where}: column {col!r} = {s!r} must be a whole number")
        return int(v)
    return v


def parse_traits(text: str, source: str = "<string>", *, min_diameter: float = CAPILLARY_DIAMETER,
                 warn: bool = True) -> Traits:
    """Parse and validate a traits CSV (``#`` lines are comments).

    Ranges: diameter > 0 (levels with d ≤ ``min_diameter`` [m] are dropped with a warning);
    count integer ≥ 1 (≤ 200); −1000 mm < depth < 1000 mm; distance ≥ 0; 0 ≤ angle ≤ 90°; levels
    1.. unique; exactly one stem row (level 0, part "stem").
    """
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise TraitsError(f"{source}: no data rows")
    reader = csv.DictReader(io.StringIO("\n".join(lines)))
    cols = [c.strip() for c in (reader.fieldnames or [])]
    missing = [c for c in REQUIRED_COLUMNS if c not in cols]
    if missing:
        raise TraitsError(f"{source}: missing column(s) {', '.join(missing)}; required: {', '.join(REQUIRED_COLUMNS)}")
    stem = None
    levels: list[Level] = []
    seen = set()
    for i, row in enumerate(reader, start=1):
        row = {k.strip(): (v or "") for k, v in row.items() if k is not None}
        part = row["part"].strip().lower()
        lev = _num(row["level"], "level", f"{source} row {i}", integer=True)
        where = f"{source} row {i} (level {lev})"
        d = _num(row["mean_diameter_mm"], "mean_diameter_mm", where)
        if d <= 0:
            raise TraitsError(f"{where}: mean_diameter_mm = {d:g} must be > 0")
        if part == "stem" or lev == 0:
            if part != "stem" or lev != 0:
                raise TraitsError(f"{where}: the stem row must have level 0 and part 'stem' (got part {part!r})")
            if stem is not None:
                raise TraitsError(f"{where}: a second stem row; exactly one is allowed")
            top = _num(row["depth_mm"], "depth_mm", where)
            if not (-1000.0 < top < 0.0):
                raise TraitsError(f"{where}: stem depth_mm = {top:g} (the stem top, negative = above ground) "
                                  "must lie in (-1000, 0)")
            extra = {k: v for k, v in row.items() if k not in REQUIRED_COLUMNS}
            stem = (d * MM, -top * MM, extra)
            continue
        if part != "root":
            raise TraitsError(f"{where}: part = {part!r} must be 'stem' or 'root'")
        if lev < 1 or lev in seen:
            raise TraitsError(f"{where}: level = {lev} must be a unique integer >= 1")
        seen.add(lev)
        n = _num(row["count"], "count", where, integer=True)
        if not (1 <= n <= 200):
            raise TraitsError(f"{where}: count = {n} must lie in [1, 200]")
        h = _num(row["depth_mm"], "depth_mm", where)
        if not (-1000.0 < h < 1000.0):
            raise TraitsError(f"{where}: depth_mm = {h:g} must lie in (-1000, 1000)")
        s = _num(row["distance_mm"], "distance_mm", where)
        if s < 0:
            raise TraitsError(f"{where}: distance_mm = {s:g} must be >= 0")
        a = _num(row["angle_deg"], "angle_deg", where)
        if not (0.0 <= a <= 90.0):
            raise TraitsError(f"{where}: angle_deg = {a:g} must lie in [0, 90]")
        extra = {k: v for k, v in row.items() if k not in REQUIRED_COLUMNS}
        if d * MM <= min_diameter:
            if warn:
                warnings.warn(f"{where}: root diameter {d:g} mm <= {min_diameter / MM:g} mm "
                              "(capillary roots are ignored): level dropped", stacklevel=2)
            continue
        levels.append(Level(level=lev, diameter=d * MM, count=n, depth=h * MM, distance=s * MM,
                            angle=math.radians(a), extra=extra))
    if stem is None:
        raise TraitsError(f"{source}: no stem row (level 0, part 'stem')")
    levels.sort(key=lambda l: l.level)
    for l in levels:
        if l.depth <= -stem[1]:
            raise TraitsError(f"{source} level {l.level}: depth_mm = {l.depth / MM:g} lies above the stem top "
                              f"({-stem[1] / MM:g} mm)")
    return Traits(stem_diameter=stem[0], stem_top=stem[1], levels=tuple(levels), source=source,
                  stem_extra=stem[2])


def load_traits(path: str | Path | None = None, **kw) -> Traits:
    """Load a traits CSV (default: the packaged Table 4 of the primary paper)."""
    p = default_traits_path() if path is None else Path(path)
    if not p.is_file():
        raise TraitsError(f"traits table {str(p)!r} does not exist")
    return parse_traits(p.read_text(), source=str(p) if path is not None else "default (Table 4)", **kw)


def perturbed(traits: Traits, seed: int, *, angle_sd_deg: float = 5.0, diameter_cv: float = 0.1,
              count_sd: float = 1.0, azimuth: bool = True) -> Traits:
    """A seeded random variant of ``traits`` for ensembles.

    Per level: θ ← clip(θ + N(0, angle_sd), 0, 90°); d ← d·max(0.2, 1 + N(0, cv));
    count ← max(1, round(count + N(0, count_sd))); azimuth of the first root uniform in
    [0, 2π/count) when ``azimuth``. Same seed → same result (numpy ``default_rng``).
    """
    import numpy as np

    if angle_sd_deg < 0 or diameter_cv < 0 or count_sd < 0:
        raise TraitsError(f"perturbed: angle_sd_deg={angle_sd_deg}, diameter_cv={diameter_cv}, "
                          f"count_sd={count_sd} must all be >= 0")
    rng = np.random.default_rng(seed)
    out = []
    for l in traits.levels:
        ang = float(np.clip(l.angle + math.radians(angle_sd_deg) * rng.standard_normal(), 0.0, math.pi / 2))
        d = l.diameter * max(0.2, 1.0 + diameter_cv * rng.standard_normal())
        n = l.count if l.count == 1 and count_sd == 0 else max(1, int(round(l.count + count_sd * rng.standard_normal())))
        az = float(rng.uniform(0.0, 2 * math.pi / n)) if azimuth else l.azimuth0
        out.append(replace(l, angle=ang, diameter=d, count=n, azimuth0=az))
    return replace(traits, levels=tuple(out), source=f"{traits.source} perturbed(seed={seed})")
