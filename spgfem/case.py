"""Case files: TOML, SI units, validated into typed dataclasses before any work starts.

Layout (every section is a table; ``[run]``, ``[mesh]``, ``[materials]`` and ``[parts]`` are required)::

    [case]                       name, description
    [mesh]                       file = "soil.msh"  (meshio-readable, gmsh physical groups)
                                 or box = {size = [Lx, Ly, Lz], divisions = [nx, ny, nz], cell_type = "hexahedron"}
    [materials.NAME]             model = "elastic" | "fhwa_soil" | ...  plus the card's LS-DYNA fields (SI)
    [parts.NAME]                 kind = "spg" | "fem" | "rigid", material = "NAME", group = physical group
    [parts.NAME.spg]             SPG section options (dilation, stabilization_eta, ...)
    [[boundary]]                 type = "fixed" | "spc" | "velocity", set = node/face set name,
                                 components = ["x", "y", "z"], velocity = [vx, vy, vz], rise_time
    [run]                        end_time, tssfac, dt, damping, output_interval, allow_unstable_dt
    [output]                     dir, vtu, deformed

An unknown key is rejected naming the key and the closest valid one; a value out of range names the
field, the value and the allowed range (:class:`spgfem.errors.CaseError`).
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_args, get_origin, get_type_hints

from .errors import CaseError

INF = math.inf


def spec(default=dataclasses.MISSING, *, unit: str = "", lo: float = -INF, hi: float = INF,
         lo_inc: bool = True, hi_inc: bool = True, choices: tuple | None = None, doc: str = "",
         default_factory=dataclasses.MISSING):
    """A dataclass field with validation metadata (unit, range, choices, doc)."""
    md = {"unit": unit, "range": (lo, hi, lo_inc, hi_inc), "choices": choices, "doc": doc}
    if default_factory is not dataclasses.MISSING:
        return field(default_factory=default_factory, metadata=md)
    return field(default=default, metadata=md)


def _range_text(lo, hi, lo_inc, hi_inc) -> str:
    left = "[" if lo_inc and math.isfinite(lo) else "("
    right = "]" if hi_inc and math.isfinite(hi) else ")"
    return f"{left}{lo:g}, {hi:g}{right}"


def _coerce(value, tp, where: str):
    origin = get_origin(tp)
    if tp is Any:
        return value
    if origin is type(None) or tp is type(None):
        return value
    if origin in (list, tuple):
        args = get_args(tp)
        if not isinstance(value, list):
            raise CaseError(f"{where} = {value!r} must be a list")
        inner = args[0] if args else Any
        return [_coerce(v, inner, f"{where}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise CaseError(f"{where} = {value!r} must be a table")
        return dict(value)
    # Optional[X] / X | None
    args = get_args(tp)
    if args and type(None) in args:
        inner = [a for a in args if a is not type(None)][0]
        return None if value is None else _coerce(value, inner, where)
    if tp is bool:
        if not isinstance(value, bool):
            raise CaseError(f"{where} = {value!r} must be true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise CaseError(f"{where} = {value!r} must be an integer")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise CaseError(f"{where} = {value!r} must be a number")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise CaseError(f"{where} = {value!r} must be a string")
        return value
    if tp is Path:
        if not isinstance(value, str):
            raise CaseError(f"{where} = {value!r} must be a path string")
        return Path(value)
    if dataclasses.is_dataclass(tp):
        return build(tp, value, where)
    return value


def _check(value, f: dataclasses.Field, where: str):
    md = f.metadata
    if value is None:
        return
    choices = md.get("choices")
    vals = value if isinstance(value, list) else [value]
    for v in vals:
        if choices and v not in choices:
            close = difflib.get_close_matches(str(v), [str(c) for c in choices], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise CaseError(f"{where} = {v!r} is not one of {', '.join(map(str, choices))}{hint}")
        if isinstance(v, (int, float)) and not isinstance(v, bool) and "range" in md:
            lo, hi, lo_inc, hi_inc = md["range"]
            ok = math.isfinite(v) and (v >= lo if lo_inc else v > lo) and (v <= hi if hi_inc else v < hi)
            if not ok:
                unit = f" {md['unit']}" if md.get("unit") else ""
                raise CaseError(f"{where} = {v:g}{unit} is outside the allowed range "
                                f"{_range_text(lo, hi, lo_inc, hi_inc)}")


def build(cls, data: Any, where: str):
    """Instantiate dataclass ``cls`` from a TOML table with full validation."""
    if not isinstance(data, dict):
        raise CaseError(f"[{where}] must be a table, got {type(data).__name__}")
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for key in data:
        if key not in fields:
            close = difflib.get_close_matches(key, list(fields), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise CaseError(f"unknown key {where}.{key}{hint} (valid: {', '.join(fields)})")
    kwargs = {}
    for name, f in fields.items():
        w = f"{where}.{name}"
        if name in data:
            val = _coerce(data[name], hints[name], w)
            _check(val, f, w)
            kwargs[name] = val
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise CaseError(f"missing required key {w}")
    obj = cls(**kwargs)
    post = getattr(obj, "validate", None)
    if post is not None:
        post(where)
    return obj


# ---------------------------------------------------------------------- sections
@dataclass
class CaseInfo:
    name: str = spec("case", doc="case name (used for output file names)")
    description: str = spec("", doc="free text")


@dataclass
class BoxMesh:
    size: list[float] = spec(unit="m", lo=0.0, lo_inc=False, doc="edge lengths Lx, Ly, Lz")
    divisions: list[int] = spec(lo=1, hi=2000, doc="cells per edge nx, ny, nz")
    origin: list[float] = spec(default_factory=lambda: [0.0, 0.0, 0.0], unit="m", doc="lower corner")
    cell_type: str = spec("hexahedron", choices=("hexahedron", "tetra"), doc="cell type")

    def validate(self, where):
        for key in ("size", "divisions", "origin"):
            if len(getattr(self, key)) != 3:
                raise CaseError(f"{where}.{key} must have 3 entries, got {len(getattr(self, key))}")


@dataclass
class MeshSection:
    file: Path | None = spec(None, doc="meshio-readable mesh with gmsh physical groups")
    box: BoxMesh | None = spec(None, doc="structured box (node sets xmin..zmax)")
    scale: float = spec(1.0, lo=0.0, lo_inc=False, doc="coordinate factor to metres (0.001 for a mm mesh)")

    def validate(self, where):
        if (self.file is None) == (self.box is None):
            raise CaseError(f"[{where}] needs exactly one of 'file' or 'box'")


@dataclass
class PartSection:
    kind: str = spec(choices=("spg", "fem", "rigid"), doc="part kind")
    material: str = spec(doc="name of a [materials.NAME] table")
    group: str | None = spec(None, doc="gmsh physical group (default: the part name; box meshes: whole box)")
    spg: dict = spec(default_factory=dict, doc="SPG section options (SPG parts only)")

    def validate(self, where):
        if self.spg and self.kind != "spg":
            raise CaseError(f"{where}.spg is only allowed for kind = 'spg' (this part is {self.kind!r})")


@dataclass
class BoundarySection:
    type: str = spec(choices=("fixed", "spc", "velocity"), doc="fixed: all DOFs; spc: chosen components; velocity: prescribed")
    set: str = spec(doc="node set or face set name")
    components: list[str] = spec(default_factory=lambda: ["x", "y", "z"], choices=("x", "y", "z"), doc="constrained components")
    velocity: list[float] = spec(default_factory=list, unit="m/s", doc="prescribed velocity per listed component")
    rise_time: float = spec(0.0, unit="s", lo=0.0, doc="linear ramp of a prescribed velocity")

    def validate(self, where):
        if self.type == "velocity" and len(self.velocity) != len(self.components):
            raise CaseError(f"{where}.velocity needs one value per component {self.components}, "
                            f"got {len(self.velocity)}")
        if self.type != "velocity" and self.velocity:
            raise CaseError(f"{where}.velocity is only allowed with type = 'velocity'")
        if len(set(self.components)) != len(self.components) or not self.components:
            raise CaseError(f"{where}.components must list distinct components, got {self.components}")


@dataclass
class RunSection:
    end_time: float = spec(unit="s", lo=0.0, lo_inc=False, doc="simulated time")
    tssfac: float = spec(0.9, lo=0.0, hi=1.0, lo_inc=False, doc="time-step scale factor TSSFAC")
    dt: float | None = spec(None, unit="s", lo=0.0, lo_inc=False, doc="fixed time step (default: stable)")
    allow_unstable_dt: bool = spec(False, doc="accept dt above the stable bound")
    damping: float = spec(0.0, unit="1/s", lo=0.0, doc="mass-proportional damping α")
    output_interval: float | None = spec(None, unit="s", lo=0.0, lo_inc=False, doc="output every (default end_time/20)")
    max_steps: int | None = spec(None, lo=1, doc="stop after this many steps")


@dataclass
class OutputSection:
    dir: Path = spec(Path("results/run"), doc="output directory")
    vtu: bool = spec(True, doc="write the VTU/PVD series")
    deformed: bool = spec(True, doc="VTU points at current positions (else reference)")


@dataclass
class Case:
    run: RunSection
    mesh: MeshSection
    materials: dict[str, dict]
    parts: dict[str, PartSection]
    case: CaseInfo = field(default_factory=CaseInfo)
    boundary: list[BoundarySection] = field(default_factory=list)
    output: OutputSection = field(default_factory=OutputSection)
    source: Path | None = None

    def describe(self) -> str:
        """The parsed case with units, one field a line."""
        lines = [f"case {self.case.name!r}" + (f": {self.case.description}" if self.case.description else "")]
        lines += _describe(self.mesh, "mesh")
        for name, card in self.materials.items():
            lines.append(f"[materials.{name}]")
            for k, v in card.items():
                lines.append(f"  {k} = {v!r}{_card_unit(k)}")
        for name, p in self.parts.items():
            lines += _describe(p, f"parts.{name}")
        for i, b in enumerate(self.boundary):
            lines += _describe(b, f"boundary[{i}]")
        lines += _describe(self.run, "run")
        lines += _describe(self.output, "output")
        return "\n".join(lines)


_CARD_UNITS = {"RO": "kg/m³", "E": "Pa", "K": "Pa", "G": "Pa", "GMOD": "Pa", "BULK": "Pa", "SIGY": "Pa",
               "ETAN": "Pa", "COH": "Pa", "CVAL": "Pa", "TCUT": "Pa", "PHIMAX": "rad", "PHI": "rad",
               "PSI": "rad", "PHIRES": "rad", "AHYP": "Pa", "SRC": "1/s", "RHOWAT": "kg/m³", "VDFM": "J/m²"}


def _card_unit(key: str) -> str:
    u = _CARD_UNITS.get(key)
    return f" {u}" if u else ""


def _describe(obj, where: str) -> list[str]:
    lines = [f"[{where}]"]
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            lines += ["  " + s for s in _describe(v, f"{where}.{f.name}")]
            continue
        unit = f.metadata.get("unit", "")
        lines.append(f"  {f.name} = {v!s}{' ' + unit if unit and v is not None else ''}")
    return lines


SECTIONS = ("case", "mesh", "materials", "parts", "boundary", "run", "output")
REQUIRED = ("run", "mesh", "materials", "parts")


def parse(data: dict, source: Path | None = None) -> Case:
    """Validate a TOML document (already parsed) into a :class:`Case`."""
    for key in data:
        if key not in SECTIONS:
            close = difflib.get_close_matches(key, SECTIONS, n=1)
            hint = f"; did you mean [{close[0]}]?" if close else ""
            raise CaseError(f"unknown section [{key}]{hint} (valid: {', '.join(SECTIONS)})")
    for key in REQUIRED:
        if key not in data:
            raise CaseError(f"missing section [{key}]")
    import materials as mat

    cards = {}
    if not isinstance(data["materials"], dict) or not data["materials"]:
        raise CaseError("[materials] must contain at least one [materials.NAME] table")
    for name, card in data["materials"].items():
        if not isinstance(card, dict) or "model" not in card:
            raise CaseError(f"[materials.{name}] needs a 'model' key (one of {', '.join(mat.names())})")
        try:
            cards[name] = mat.get(str(card["model"])).validate(dict(card))
        except mat.MaterialCardError as exc:
            raise CaseError(f"[materials.{name}]: {exc}") from None
    parts = {}
    if not isinstance(data["parts"], dict) or not data["parts"]:
        raise CaseError("[parts] must contain at least one [parts.NAME] table")
    for name, table in data["parts"].items():
        p = build(PartSection, table, f"parts.{name}")
        if p.material not in cards:
            close = difflib.get_close_matches(p.material, list(cards), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise CaseError(f"parts.{name}.material = {p.material!r} is not a [materials.NAME] table{hint}")
        if p.kind == "spg" and p.spg:
            try:
                from .spg import SPGOptions  # validated here when the SPG core is installed
            except ImportError:
                SPGOptions = None
            if SPGOptions is not None:
                try:
                    SPGOptions.from_dict(p.spg)
                except Exception as exc:
                    raise CaseError(f"parts.{name}.spg: {exc}") from None
        parts[name] = p
    boundary = data.get("boundary", [])
    if not isinstance(boundary, list):
        raise CaseError("boundary must be an array of tables: write [[boundary]]")
    bcs = [build(BoundarySection, b, f"boundary[{i}]") for i, b in enumerate(boundary)]
    return Case(
        run=build(RunSection, data["run"], "run"),
        mesh=build(MeshSection, data["mesh"], "mesh"),
        materials=cards,
        parts=parts,
        case=build(CaseInfo, data.get("case", {}), "case"),
        boundary=bcs,
        output=build(OutputSection, data.get("output", {}), "output"),
        source=source,
    )


def load(path: Path | str) -> Case:
    """Read and validate a case file. Mesh file paths are resolved relative to the case file."""
    path = Path(path)
    if not path.is_file():
        raise CaseError(f"case file {str(path)!r} not found")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"{path}: TOML syntax error: {exc}") from None
    case = parse(data, source=path)
    if case.mesh.file is not None and not case.mesh.file.is_absolute():
        case.mesh.file = (path.parent / case.mesh.file)
    return case
