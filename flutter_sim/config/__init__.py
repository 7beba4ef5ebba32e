"""Typed configuration of the fin model, loaded from YAML and validated at the edge.

Every section of ``config/fin.yaml`` maps onto a frozen dataclass below. Loading checks that
no key is missing or unknown and that every number lies in its stated range; the error names
the offending key by its dotted path (``planform.span_m``) and shows the bad value. Units are
SI and are part of each key's name.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import sys
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

__all__ = [
    "ConfigError",
    "Planform",
    "Thickness",
    "Material",
    "Mesh",
    "Support",
    "Hinge",
    "FictitiousMass",
    "Modes",
    "Damping",
    "Aero",
    "Rfa",
    "Sensor",
    "References",
    "Structure",
    "STRUCTURE_SOURCES",
    "FinConfig",
    "load_fin_config",
    "fin_config_from_mapping",
    "config_to_mapping",
    "config_digest",
    "default_fin_config_path",
]


#: a ROS 2 name token: letters, digits, underscores, not starting with a digit (REP 144 /
#: the ROS 2 topic name rules); sensor names become topic tokens and frame ids
_ROS_NAME_TOKEN = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


class ConfigError(ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range."""


def _range(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
           hi_open: bool = False) -> dict:
    return {"range": (lo, hi, lo_open, hi_open)}


def _choice(*options: str) -> dict:
    return {"choices": options}


@dataclass(frozen=True)
class Planform:
    """Trapezoidal planform, x chordwise from the root leading edge, y spanwise [m]."""

    root_chord_m: float = field(metadata=_range(0.0, None, lo_open=True))
    tip_chord_m: float = field(metadata=_range(0.0, None, lo_open=True))
    span_m: float = field(metadata=_range(0.0, None, lo_open=True))
    tip_leading_edge_x_m: float = field(metadata=_range())

    def leading_edge_x(self, y: Any) -> Any:
        """Leading-edge x [m] at span station y [m] (scalar or array)."""
        return self.tip_leading_edge_x_m * (y / self.span_m)

    def chord(self, y: Any) -> Any:
        """Local chord [m] at span station y [m]."""
        return self.root_chord_m + (self.tip_chord_m - self.root_chord_m) * (y / self.span_m)


@dataclass(frozen=True)
class Thickness:
    """Plate thickness t(x, y) [m] (structure/thickness.py evaluates it).

    ``kind``:
      * ``linear`` (default): linear in y from ``root_m`` to ``tip_m``;
      * ``airfoil``: chord(y) x the thickness distribution of ``airfoil`` at the chord fraction,
        ``naca4:XXXX`` (the NACA 4-digit formula) or ``naca65a00X`` (the NACA 65A004 table of
        AGARD R-765 scaled to X %), never thinner than ``minimum_m`` (the leading edge of an
        airfoil has t = 0, which a plate cannot carry);
      * ``table``: bilinear in (chord fraction, span fraction) over ``table_chord_fractions``,
        ``table_span_fractions`` and ``table_m`` (one row per span fraction).
    """

    root_m: float | None = field(default=None, metadata=_range(0.0, None, lo_open=True))
    tip_m: float | None = field(default=None, metadata=_range(0.0, None, lo_open=True))
    kind: str = field(default="linear", metadata=_choice("linear", "airfoil", "table"))
    airfoil: str | None = None
    minimum_m: float = field(default=0.0, metadata=_range(0.0, None))
    table_chord_fractions: tuple[float, ...] | None = field(default=None, metadata=_range(0.0, 1.0))
    table_span_fractions: tuple[float, ...] | None = field(default=None, metadata=_range(0.0, 1.0))
    table_m: tuple[tuple[float, ...], ...] | None = field(default=None, metadata=_range(0.0, None))

    def at(self, y: Any, span_m: float) -> Any:
        """Linear root-to-tip thickness [m] at span stations y [m] (kind ``linear`` only)."""
        if self.kind != "linear":
            raise ConfigError(f"thickness.kind {self.kind!r}: t depends on x too; use "
                              "structure.thickness.thickness_at")
        return self.root_m + (self.tip_m - self.root_m) * (y / span_m)


@dataclass(frozen=True)
class Material:
    """Plate material.

    ``kind: isotropic`` (default): ``youngs_modulus_pa``, ``shear_modulus_pa`` and
    ``poisson_ratio`` (None means nu = E / (2 G) - 1). ``kind: orthotropic``: a lamina with
    ``e1_pa`` along the 1-axis, ``e2_pa`` across it, in-plane shear ``g12_pa``, transverse
    shear ``g13_pa`` and ``g23_pa`` (default g12_pa), major Poisson ratio ``nu12`` and the 1-axis
    at ``axis_angle_deg`` from +x (chordwise) towards +y (spanwise). ``density_kg_m3`` always.
    """

    density_kg_m3: float = field(metadata=_range(0.0, None, lo_open=True))
    kind: str = field(default="isotropic", metadata=_choice("isotropic", "orthotropic"))
    youngs_modulus_pa: float | None = field(default=None, metadata=_range(0.0, None, lo_open=True))
    shear_modulus_pa: float | None = field(default=None, metadata=_range(0.0, None, lo_open=True))
    poisson_ratio: float | None = field(default=None, metadata=_range(-1.0, 0.5, lo_open=True,
                                                                       hi_open=True))
    e1_pa: float | None = field(default=None, metadata=_range(0.0, None, lo_open=True))
    e2_pa: float | None = field(default=None, metadata=_range(0.0, None, lo_open=True))
    g12_pa: float | None = field(default=None, metadata=_range(0.0, None, lo_open=True))
    g13_pa: float | None = field(default=None, metadata=_range(0.0, None, lo_open=True))
    g23_pa: float | None = field(default=None, metadata=_range(0.0, None, lo_open=True))
    nu12: float | None = field(default=None, metadata=_range(-1.0, None, lo_open=True))
    axis_angle_deg: float = field(default=0.0, metadata=_range(-180.0, 180.0))

    @property
    def nu(self) -> float:
        if self.kind != "isotropic":
            raise ConfigError("material.nu: an orthotropic material has nu12, not one nu")
        if self.poisson_ratio is not None:
            return self.poisson_ratio
        nu = self.youngs_modulus_pa / (2.0 * self.shear_modulus_pa) - 1.0
        if not -1.0 < nu < 0.5:
            raise ConfigError(f"material: E/(2G) - 1 = {nu!r} is not a valid Poisson ratio")
        return nu


@dataclass(frozen=True)
class Mesh:
    """Element counts and optional power-law grading (structure/mesh.py). ``spanwise_grading``
    p: element rows at y = span (j / ny)^p, towards the root. ``chordwise_grading`` p: the
    shaft's ends (support.kind segment) become element edges and the elements cluster towards
    them. 1.0 = uniform (the default)."""

    chordwise_elements: int = field(metadata=_range(1, 200))
    spanwise_elements: int = field(metadata=_range(1, 200))
    spanwise_grading: float = field(default=1.0, metadata=_range(1.0, 4.0))
    chordwise_grading: float = field(default=1.0, metadata=_range(1.0, 4.0))


@dataclass(frozen=True)
class Support:
    """How the root is carried: ``point`` (one node on the hinge line), ``segment`` (a shaft of
    half-width ``segment_half_width_m`` about the hinge line), ``clamped`` (cantilever)."""

    kind: str = field(metadata=_choice("point", "segment", "clamped"))
    hinge_x_m: float = field(metadata=_range())
    segment_half_width_m: float = field(default=0.0, metadata=_range(0.0, None))


@dataclass(frozen=True)
class Hinge:
    k_alpha_nm_per_rad: float = field(metadata=_range(0.0, None))


@dataclass(frozen=True)
class FictitiousMass:
    """Karpel's fictitious mass on the pitch DOF: ``factor`` times the reference inertia."""

    factor: float = field(metadata=_range(0.0, None, lo_open=True))
    reference: str = field(metadata=_choice("pitch_dof_diagonal", "rigid_pitch_inertia"))


@dataclass(frozen=True)
class Modes:
    count: int = field(metadata=_range(1, 200))


@dataclass(frozen=True)
class Damping:
    modal_damping_ratio: float = field(metadata=_range(0.0, 1.0))


#: the ISA sea-level speed of sound sqrt(1.4 * 287.053 J/(kg K) * 288.15 K) [m/s]
SEA_LEVEL_SPEED_OF_SOUND = 340.294


@dataclass(frozen=True)
class Aero:
    """The doublet lattice (aero/lattice.py, dlm.py). ``mach``: a Mach number (the paper's 0),
    or ``matched``: M = U / ``speed_of_sound_m_s`` at every airspeed, from tables at the Mach
    numbers ``mach_table`` with the Roger fit interpolated between them (aero/mach.py)."""

    chordwise_boxes: int = field(metadata=_range(1, 100))
    spanwise_boxes: int = field(metadata=_range(1, 100))
    mach: float | str = field(metadata={**_range(0.0, 1.0, hi_open=True), "word": "matched"})
    reflection_plane: bool
    kernel: str = field(metadata=_choice("parabolic", "quartic"))
    reference_half_chord_m: float = field(metadata=_range(0.0, None, lo_open=True))
    reduced_frequencies: tuple[float, ...] = field(metadata=_range(0.0, 50.0))
    mach_table: tuple[float, ...] = field(default=(0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6),
                                          metadata=_range(0.0, 0.95))
    speed_of_sound_m_s: float = field(default=SEA_LEVEL_SPEED_OF_SOUND,
                                      metadata=_range(0.0, None, lo_open=True))

    @property
    def matched(self) -> bool:
        """True when the Mach number follows the airspeed (``mach: matched``)."""
        return self.mach == "matched"

    def at_mach(self, mach: float) -> "Aero":
        """This section with a fixed Mach number (what the doublet lattice is run with)."""
        return dataclasses.replace(self, mach=float(mach))


@dataclass(frozen=True)
class Rfa:
    """Roger's fit, Eq. (8) (aero/rfa.py): ``lag_count`` lags k_m inside ``lag_bounds``, fitted
    to the DLM table at k <= ``k_max``, A1 = Q(0) when ``match_steady``; neighbouring lags at
    least ``min_lag_ratio`` apart (coalescing lags give huge cancelling A_m)."""

    lag_count: int = field(metadata=_range(0, 12))
    lag_bounds: tuple[float, ...] = field(metadata=_range(0.0, None, lo_open=True))
    k_max: float = field(metadata=_range(0.0, None, lo_open=True))
    match_steady: bool
    min_lag_ratio: float = field(default=1.5, metadata=_range(1.0, 10.0))


@dataclass(frozen=True)
class Sensor:
    """A point of the planform where the node reports displacement, acceleration, rates."""

    x_m: float = field(metadata=_range())
    y_m: float = field(metadata=_range())


@dataclass(frozen=True)
class References:
    """What the reduced flutter results are referred to (flutter_sim/analysis/speed_index.py).

    Flutter speed index U_f / (b_s omega_alpha sqrt(mu)) and frequency ratio
    omega_f / omega_alpha: b_s = ``semi_root_chord_m``; omega_alpha = 2 pi f of mode
    ``reference_mode`` (1-based, the model's own) or ``reference_frequency_hz`` when given;
    mu = m / (rho V) with m the FE model's mass (or ``mass_kg``) and V the ``volume``:
    ``frustum`` (Yates 1987: the conical frustum with the streamwise root and tip chords as
    base diameters and the semispan as height) or ``given`` (``volume_m3``).
    """

    semi_root_chord_m: float = field(metadata=_range(0.0, None, lo_open=True))
    reference_mode: int = field(metadata=_range(1, 200))
    volume: str = field(default="frustum", metadata=_choice("frustum", "given"))
    volume_m3: float | None = field(default=None, metadata=_range(0.0, None, lo_open=True))
    mass_kg: float | None = field(default=None, metadata=_range(0.0, None, lo_open=True))
    reference_frequency_hz: float | None = field(default=None,
                                                 metadata=_range(0.0, None, lo_open=True))


#: where the fin's structure comes from when a ``structure`` section is given
STRUCTURE_SOURCES = ("bdf", "mode_table")


@dataclass(frozen=True)
class Structure:
    """A structure from outside (docs/nastran.md): ``source: bdf`` (a Nastran bulk data deck,
    structure/bdf.py) or ``mode_table`` (a CSV table of modes, structure/imported_modes.py) at
    ``path`` (relative to the YAML file). ``planar_tolerance``: the largest out-of-plane offset
    of a point, relative to the fin's size. ``sha256``: the file's digest, filled in at loading
    (part of every cache key, so a changed file never reuses a stale model); when the YAML gives
    it, the file must match it. Without this section the fin is the plate of ``thickness``,
    ``material`` and ``mesh``."""

    source: str = field(metadata=_choice(*STRUCTURE_SOURCES))
    path: str
    planar_tolerance: float = field(default=1e-6, metadata=_range(0.0, 0.1))
    sha256: str | None = None


@dataclass(frozen=True, kw_only=True)
class FinConfig:
    """The whole fin model: structure, hinge, fictitious mass, aerodynamics, sensors.

    thickness, material, mesh: the plate fin's (required without ``structure``, absent with
    one: the deck or the mode table gives the structure)."""

    planform: Planform
    thickness: Thickness | None = None
    material: Material | None = None
    mesh: Mesh | None = None
    support: Support
    hinge: Hinge
    fictitious_mass: FictitiousMass
    modes: Modes
    damping: Damping
    aero: Aero
    rfa: Rfa
    sensors: dict[str, Sensor]
    references: References | None = None
    # omitted from config_to_mapping when None, so the plate configs' digests (cache keys) and
    # recorded mappings stay what they were before the section existed
    structure: Structure | None = field(default=None, metadata={"omit_none": True})

    @property
    def structure_source(self) -> str:
        """'plate' (thickness, material, mesh), 'bdf' or 'mode_table'."""
        return "plate" if self.structure is None else self.structure.source

    def replace(self, **changes: Any) -> "FinConfig":
        """A copy with some sections or dotted keys changed: ``cfg.replace(**{"hinge.k_alpha_nm_per_rad": 0})``."""
        mapping = config_to_mapping(self)
        for dotted, value in changes.items():
            node = mapping
            *parents, leaf = dotted.split(".")
            for p in parents:
                if not isinstance(node.get(p), dict):
                    raise ConfigError(f"{dotted}: no such section {p!r}")
                node = node[p]
            if leaf not in node:
                raise ConfigError(f"{dotted}: unknown key")
            node[leaf] = config_to_mapping(value) if dataclasses.is_dataclass(value) else value
        return fin_config_from_mapping(mapping)


def memory_limit_bytes() -> float:
    """The memory one model may take: $FLUTTER_SIM_MEMORY_LIMIT_GB (default 4) GiB. Meshes and
    box counts estimated above it are refused up front (structure/fin.py, aero/dlm.py)."""
    raw = os.environ.get("FLUTTER_SIM_MEMORY_LIMIT_GB", "4")
    try:
        gb = float(raw)
    except ValueError:
        raise ConfigError(f"FLUTTER_SIM_MEMORY_LIMIT_GB={raw!r} is not a number") from None
    return gb * 2**30


def default_fin_config_path() -> Path:
    """``config/fin.yaml`` of the source tree, or its installed copy under share/."""
    here = Path(__file__).resolve().parent
    candidates = [here.parents[1] / "config" / "fin.yaml"]
    # colcon installs into an ament prefix (share/<pkg>; a sourced workspace comes first in
    # AMENT_PREFIX_PATH), pip installs data_files under sys.prefix.
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    candidates += [Path(p) / "share" / "flutter_sim" / "config" / "fin.yaml" for p in prefixes]
    for c in candidates:
        if c.is_file():
            return c
    raise ConfigError("cannot find the default config/fin.yaml; pass --config")


def load_fin_config(path: str | Path | None = None) -> FinConfig:
    """Load and validate a fin YAML file (default: the package's ``config/fin.yaml``)."""
    from flutter_sim.config.yaml_file import YamlFileError, load_yaml_file

    p = Path(path) if path is not None else default_fin_config_path()
    if p.is_dir():
        raise ConfigError(f"fin config {str(p)!r} is a directory, not a YAML file")
    try:
        data = load_yaml_file(p)   # duplicate keys, binary files: errors naming the file
    except YamlFileError as exc:
        raise ConfigError(str(exc)) from exc
    if isinstance(data, Mapping) and isinstance(data.get("structure"), Mapping):
        st = dict(data["structure"])
        if isinstance(st.get("path"), str) and not Path(st["path"]).expanduser().is_absolute():
            st["path"] = str((p.parent / Path(st["path"]).expanduser()).resolve())
        data = {**data, "structure": st}
    try:
        return fin_config_from_mapping(data)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from exc


def fin_config_from_mapping(data: Any) -> FinConfig:
    """Build a validated FinConfig from plain data (as parsed from YAML). A relative
    ``structure.path`` is taken from the working directory (load_fin_config: from the YAML's)."""
    cfg = _build(FinConfig, data, "")
    cfg = _check_structure(cfg)
    _cross_checks(cfg)
    return cfg


def file_sha256(path: str | Path) -> str:
    """SHA-256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _check_structure(cfg: FinConfig) -> FinConfig:
    """The plate sections against the structure section; the structure file's digest."""
    st = cfg.structure
    plate = ("thickness", "material", "mesh")
    if st is None:
        for k in plate:
            if getattr(cfg, k) is None:
                raise ConfigError(f"{k}: missing (the plate fin; or give a structure section "
                                  f"naming a deck or a mode table)")
        return cfg
    for k in plate:
        if getattr(cfg, k) is not None:
            raise ConfigError(f"{k}: does not apply with structure.source {st.source!r} (the "
                              f"{'deck' if st.source == 'bdf' else 'mode table'} gives the "
                              f"structure): remove it")
    p = Path(st.path).expanduser()
    if not p.is_file():
        raise ConfigError(f"structure.path: {st.path!r} is not a file")
    digest = file_sha256(p)
    if st.sha256 is not None and st.sha256 != digest:
        raise ConfigError(f"structure.sha256: {st.sha256!r} but {st.path} has {digest!r} (the "
                          f"file changed)")
    return dataclasses.replace(cfg, structure=dataclasses.replace(st, path=str(p), sha256=digest))


def _build(cls: type, data: Any, path: str) -> Any:
    where = path or "fin config"
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__} {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{_join(path, unknown[0])}: unknown key (known: {', '.join(fields)})")
    values = {}
    for name, f in fields.items():
        key = _join(path, name)
        if name not in data:
            if f.default is not dataclasses.MISSING:
                values[name] = f.default
                continue
            raise ConfigError(f"{key}: missing")
        values[name] = _convert(hints[name], data[name], key, f.metadata)
    return cls(**values)


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _convert(hint: Any, value: Any, key: str, meta: Mapping) -> Any:
    word = meta.get("word")
    if word is not None and isinstance(value, str):  # a number or one keyword (aero.mach)
        if value != word:
            raise ConfigError(f"{key}: {value!r} is neither a number nor {word!r}")
        return value
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if dataclasses.is_dataclass(hint):
        return _build(hint, value, key)
    if origin is dict:
        if not isinstance(value, Mapping) or not value:
            raise ConfigError(f"{key}: expected a non-empty mapping, got {value!r}")
        return {str(k): _convert(args[1], v, _join(key, str(k)), meta) for k, v in value.items()}
    if origin is tuple and args and typing.get_origin(args[0]) is tuple:
        if not isinstance(value, (list, tuple)) or not value:
            raise ConfigError(f"{key}: expected a non-empty list of lists of numbers, got {value!r}")
        return tuple(_convert(args[0], v, f"{key}[{i}]", meta) for i, v in enumerate(value))
    if origin is tuple:
        if not isinstance(value, (list, tuple)) or not value:
            raise ConfigError(f"{key}: expected a non-empty list of numbers, got {value!r}")
        return tuple(_number(float, v, f"{key}[{i}]", meta) for i, v in enumerate(value))
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)][0]
        return _convert(inner, value, key, meta)
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        choices = meta.get("choices")
        if choices and value not in choices:
            raise ConfigError(f"{key}: {value!r} is not one of {', '.join(choices)}")
        return value
    if hint in (int, float):
        return _number(hint, value, key, meta)
    raise TypeError(f"{key}: unsupported config type {hint!r}")  # pragma: no cover


def _number(kind: type, value: Any, key: str, meta: Mapping) -> Any:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        hint = ""
        if isinstance(value, str) and re.fullmatch(r"[-+]?[0-9.]+e[0-9]+", value.strip()):
            hint = " (YAML 1.1 reads 1.5e9 as text: write 1.5e+9)"
        raise ConfigError(f"{key}: expected a number, got {value!r}{hint}")
    if kind is int:
        if isinstance(value, float) and not value.is_integer():
            raise ConfigError(f"{key}: expected a whole number, got {value!r}")
        value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{key}: {value!r} is not finite")
    lo, hi, lo_open, hi_open = meta.get("range", (None, None, False, False))
    if lo is not None and (value < lo or (lo_open and value == lo)):
        raise ConfigError(f"{key}: {value!r} is below its range ({'>' if lo_open else '>='} {lo})")
    if hi is not None and (value > hi or (hi_open and value == hi)):
        raise ConfigError(f"{key}: {value!r} is above its range ({'<' if hi_open else '<='} {hi})")
    return value


def _cross_checks(cfg: FinConfig) -> None:
    pf = cfg.planform
    tip_te = pf.tip_leading_edge_x_m + pf.tip_chord_m
    if cfg.support.kind != "clamped" and not 0.0 <= cfg.support.hinge_x_m <= pf.root_chord_m:
        raise ConfigError(f"support.hinge_x_m: {cfg.support.hinge_x_m!r} is outside the root chord "
                          f"[0, {pf.root_chord_m}]")
    if cfg.support.kind == "segment":
        w = cfg.support.segment_half_width_m
        if not 0.0 < w or cfg.support.hinge_x_m - w < 0.0 or cfg.support.hinge_x_m + w > pf.root_chord_m:
            raise ConfigError(f"support.segment_half_width_m: {w!r} must be > 0 and keep the shaft "
                              f"inside the root chord")
    if cfg.mesh is not None and cfg.mesh.chordwise_grading != 1.0:
        if cfg.support.kind != "segment":
            raise ConfigError(f"mesh.chordwise_grading: {cfg.mesh.chordwise_grading!r} grades "
                              f"towards the shaft's ends, which needs support.kind segment "
                              f"(not {cfg.support.kind!r}); use 1.0")
        xa = cfg.support.hinge_x_m - cfg.support.segment_half_width_m
        xb = cfg.support.hinge_x_m + cfg.support.segment_half_width_m
        need = 1 + (xa > 0.0) + (xb < pf.root_chord_m)  # one element per interval
        if cfg.mesh.chordwise_elements < need:
            raise ConfigError(f"mesh.chordwise_elements: {cfg.mesh.chordwise_elements!r} is too "
                              f"few for mesh.chordwise_grading (needs >= {need})")
    if cfg.material is not None:
        _check_material(cfg.material)
    if cfg.thickness is not None:
        _check_thickness(cfg.thickness)
    ref = cfg.references
    if ref is not None:
        if (ref.volume == "given") != (ref.volume_m3 is not None):
            raise ConfigError(f"references.volume_m3: {ref.volume_m3!r} goes with "
                              f"references.volume given (not {ref.volume!r})")
        if ref.reference_mode > cfg.modes.count:
            raise ConfigError(f"references.reference_mode: {ref.reference_mode!r} exceeds "
                              f"modes.count ({cfg.modes.count})")
    lb = cfg.rfa.lag_bounds
    if len(lb) != 2 or not lb[0] < lb[1]:
        raise ConfigError(f"rfa.lag_bounds: {list(lb)!r} must be [low, high] with low < high")
    mt = cfg.aero.mach_table
    if len(mt) < 2 or any(b <= a for a, b in zip(mt, mt[1:])):
        raise ConfigError(f"aero.mach_table: {list(mt)!r} must hold >= 2 strictly increasing "
                          f"Mach numbers")
    ks = cfg.aero.reduced_frequencies
    if any(b <= a for a, b in zip(ks, ks[1:])):
        raise ConfigError(f"aero.reduced_frequencies: {list(ks)!r} must be strictly increasing")
    if cfg.rfa.match_steady and 0.0 not in ks:
        raise ConfigError(f"aero.reduced_frequencies: {list(ks)!r} has no k = 0, which "
                          f"rfa.match_steady: true needs (add 0.0, or set match_steady false)")
    if cfg.mesh is not None and cfg.modes.count > 3 * (2 * cfg.mesh.chordwise_elements + 1) * (2 * cfg.mesh.spanwise_elements + 1):
        raise ConfigError(f"modes.count: {cfg.modes.count!r} exceeds the mesh's DOF count")
    for name, s in cfg.sensors.items():
        if not _ROS_NAME_TOKEN.fullmatch(str(name)) or "__" in str(name):
            raise ConfigError(f"sensors: {name!r} is not a valid ROS name token (the topic "
                              f"tip_accel/<sensor> and the frame_id): use letters, digits and "
                              f"single underscores, starting with a letter")
        if not 0.0 <= s.y_m <= pf.span_m * (1 + 1e-12):
            raise ConfigError(f"sensors.{name}.y_m: {s.y_m!r} is outside the span [0, {pf.span_m}]")
        le = float(pf.leading_edge_x(s.y_m))
        te = le + float(pf.chord(s.y_m))
        tol = 1e-9
        if not le - tol <= s.x_m <= te + tol:
            raise ConfigError(f"sensors.{name}.x_m: {s.x_m!r} is off the planform at y = {s.y_m} "
                              f"(chord from {le:.6g} to {te:.6g})")
    del tip_te


#: airfoil names of thickness.airfoil: NACA 4-digit (camber digits ignored) and NACA 65A00X
AIRFOIL_NAMES = {"naca4": re.compile(r"naca4:\d\d(\d\d)"), "naca65a": re.compile(r"naca65a0(\d\d)")}


def airfoil_thickness_ratio(name: str) -> float:
    """Thickness over chord of an airfoil name ('naca4:0012' -> 0.12); ConfigError if unknown."""
    for pattern in AIRFOIL_NAMES.values():
        m = pattern.fullmatch(name.strip().lower())
        if m:
            return int(m.group(1)) / 100.0
    raise ConfigError(f"thickness.airfoil: {name!r} is not a known airfoil (naca4:XXXX, e.g. "
                      "naca4:0012, or naca65a00X, e.g. naca65a004)")


def _check_material(m: Material) -> None:
    iso = ("youngs_modulus_pa", "shear_modulus_pa", "poisson_ratio")
    ortho = ("e1_pa", "e2_pa", "g12_pa", "g13_pa", "g23_pa", "nu12")
    mine, other = (iso, ortho) if m.kind == "isotropic" else (ortho, iso)
    for k in other:
        if getattr(m, k) is not None:
            raise ConfigError(f"material.{k}: {getattr(m, k)!r} does not apply to material.kind "
                              f"{m.kind!r} (its keys: {', '.join(mine)})")
    if m.kind == "isotropic":
        for k in ("youngs_modulus_pa", "shear_modulus_pa"):
            if getattr(m, k) is None:
                raise ConfigError(f"material.{k}: missing (material.kind isotropic)")
        m.nu  # raises when E/2G - 1 is not a Poisson ratio
        return
    for k in ("e1_pa", "e2_pa", "g12_pa", "nu12"):
        if getattr(m, k) is None:
            raise ConfigError(f"material.{k}: missing (material.kind orthotropic)")
    # positive definite lamina: 1 - nu12 nu21 > 0 with nu21 = nu12 E2 / E1
    if not m.nu12 ** 2 * m.e2_pa / m.e1_pa < 1.0:
        raise ConfigError(f"material.nu12: {m.nu12!r} makes the lamina indefinite "
                          f"(needs nu12^2 < E1/E2 = {m.e1_pa / m.e2_pa:.6g})")


def _check_thickness(t: Thickness) -> None:
    if t.kind == "linear":
        for k in ("root_m", "tip_m"):
            if getattr(t, k) is None:
                raise ConfigError(f"thickness.{k}: missing (thickness.kind linear)")
        return
    if t.kind == "airfoil":
        if t.airfoil is None:
            raise ConfigError("thickness.airfoil: missing (thickness.kind airfoil), e.g. "
                              "naca4:0012 or naca65a004")
        ratio = airfoil_thickness_ratio(t.airfoil)
        if not 0.0 < ratio <= 0.3:
            raise ConfigError(f"thickness.airfoil: {t.airfoil!r} has thickness ratio {ratio!r}, "
                              "outside (0, 0.3]")
        if not t.minimum_m > 0.0:
            raise ConfigError(f"thickness.minimum_m: {t.minimum_m!r} must be > 0 for an airfoil "
                              "(its leading edge has zero thickness)")
        return
    xs, ys, tab = t.table_chord_fractions, t.table_span_fractions, t.table_m
    for k, v in (("table_chord_fractions", xs), ("table_span_fractions", ys), ("table_m", tab)):
        if v is None:
            raise ConfigError(f"thickness.{k}: missing (thickness.kind table)")
    for k, v in (("table_chord_fractions", xs), ("table_span_fractions", ys)):
        if len(v) < 2 or any(b <= a for a, b in zip(v, v[1:])) or v[0] != 0.0 or v[-1] != 1.0:
            raise ConfigError(f"thickness.{k}: {list(v)!r} must rise strictly from 0 to 1")
    if len(tab) != len(ys) or any(len(row) != len(xs) for row in tab):
        raise ConfigError(f"thickness.table_m: needs {len(ys)} rows (one per span fraction) of "
                          f"{len(xs)} values (one per chord fraction)")
    if min(min(r) for r in tab) <= 0.0:
        raise ConfigError("thickness.table_m: every thickness must be > 0")


def config_to_mapping(obj: Any) -> Any:
    """Plain data (dicts, lists, numbers) of a config dataclass: the inverse of loading."""
    if dataclasses.is_dataclass(obj):
        return {f.name: config_to_mapping(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if not (f.metadata.get("omit_none") and getattr(obj, f.name) is None)}
    if isinstance(obj, dict):
        return {k: config_to_mapping(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [config_to_mapping(v) for v in obj]
    return obj


def config_digest(obj: Any, *extra: Any) -> str:
    """A stable SHA-256 hex digest of a config (and any extra plain data), for cache keys."""
    payload = json.dumps([config_to_mapping(obj), [config_to_mapping(e) for e in extra]],
                         sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(payload.encode()).hexdigest()
