"""Imported modes: a fin whose modes come from outside (an FE model, a ground vibration test).

The mode table (CSV, docs/nastran.md) gives, at points (x, y, z) of the fin, each mode's normal
deflection T3 (or its six components T1 T2 T3 R1 R2 R3; the plate's DOFs are w = T3,
theta_x = dw/dx = -R2, theta_y = dw/dy = R1), with every mode's natural frequency [Hz] and
generalised mass [kg] (Phi^T M Phi, deflections in m per unit modal coordinate), and optionally
the root pitch alpha of each mode [rad] (a hinged fin: then ``k_alpha_nm_per_rad``, the hinge
spring the frequencies include, is stated too)::

    # flutter_sim mode table 1
    # units: SI (m, rad, Hz, kg)
    # dofs: t3                          (or 6dof)
    # k_alpha_nm_per_rad: 120.0         (with a pitch_rad row)
    # hinge_x_m: 0.078                  (optional, with a pitch_rad row)
    # total_mass_kg: 0.0761             (optional: the mass ratio of config references)
    point_id,x_m,y_m,z_m,mode1_t3,mode2_t3,...
    frequency_hz,,,,77.06,132.0,...
    generalized_mass_kg,,,,1.0,1.0,...
    pitch_rad,,,,0.83,-1.2,...
    1,0.0,0.0,0.0,0.0,0.0,...

The modal model: generalised mass M = diag(m_i); stiffness without the hinge spring
K0 = diag(m_i omega_i^2) - k_table p p^T, p the pitch row (Eqs. 11-14 add the config's hinge
law f(alpha) back, so a hinged table supports freeplay); without a pitch row the fin is clamped
(p = 0: linear flutter and linear simulation only).

The deflection is carried to any point of the planform (the lattice's control and load
points, the sensors) by the infinite plate spline of Harder & Desmarais (1972), which Nastran's
SPLINE1 uses: w(x) = a0 + a1 x + a2 y + sum_j c_j r_j^2 ln r_j, the thin-plate spline through
the points; scipy.interpolate.RBFInterpolator (kernel thin_plate_spline, degree 1) builds it.
Its slopes dw/dx, dw/dy are central differences of the spline (step 1e-6 of the fin's size:
the kernel is C^1, the difference error is round-off size).
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg as sl
from scipy.interpolate import RBFInterpolator

from flutter_sim import config

__all__ = ["ModeTable", "ModeTableError", "read_mode_table", "write_mode_table",
           "SplinedStructure", "imported_structure", "table_basis"]

_HEADER_RE = re.compile(r"^#\s*([A-Za-z_][A-Za-z0-9_]*)\s*:\s*(.*?)\s*$")
_SPECIAL = ("frequency_hz", "generalized_mass_kg", "pitch_rad")


class ModeTableError(ValueError):
    """A mode table the model cannot take: names the file, line and column or key."""


@dataclass(frozen=True, eq=False)
class ModeTable:
    """point_ids (P,) str; xyz (P, 3) [m]; t3 (P, N) [m]; rotations (P, N, 2) [rad] of
    (R1, R2) or None; frequencies_hz (N,); generalized_mass_kg (N,); pitch_rad (N,) or None;
    k_alpha_nm_per_rad, hinge_x_m, total_mass_kg (None when not stated); path."""

    point_ids: tuple[str, ...]
    xyz: np.ndarray
    t3: np.ndarray
    rotations: np.ndarray | None
    frequencies_hz: np.ndarray
    generalized_mass_kg: np.ndarray
    pitch_rad: np.ndarray | None
    k_alpha_nm_per_rad: float | None
    hinge_x_m: float | None
    total_mass_kg: float | None
    path: str = ""

    @property
    def n_modes(self) -> int:
        return int(self.t3.shape[1])


def _float(text: str, where: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ModeTableError(f"{where}: {text!r} is not a number") from None
    if not np.isfinite(v):
        raise ModeTableError(f"{where}: {text!r} is not finite")
    return v


def read_mode_table(path: str | Path) -> ModeTable:
    """Read and check a mode table (module docstring). Raises ModeTableError naming the line."""
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ModeTableError(f"{p}: cannot read the mode table ({exc})") from None
    meta: dict[str, tuple[str, int]] = {}
    body: list[tuple[int, list[str]]] = []
    for i, ln in enumerate(lines, start=1):
        s = ln.strip()
        if not s:
            continue
        if s.startswith("#"):
            m = _HEADER_RE.match(s)
            if m:
                meta[m.group(1).lower()] = (m.group(2), i)
            continue
        body.append((i, next(csv.reader([s]))))
    if "units" not in meta or not meta["units"][0].upper().startswith("SI"):
        got = meta.get("units", ("not stated", 0))[0]
        raise ModeTableError(f"{p}: units {got!r}: state '# units: SI (m, rad, Hz, kg)' in the "
                             f"header (the table's only unit system)")
    dofs = meta.get("dofs", ("t3", 0))[0].lower()
    if dofs not in ("t3", "6dof"):
        raise ModeTableError(f"{p}:{meta['dofs'][1]}: dofs {dofs!r} is not t3 or 6dof")
    if not body:
        raise ModeTableError(f"{p}: no header row and no points")
    hline, head = body[0]
    if [h.strip().lower() for h in head[:4]] != ["point_id", "x_m", "y_m", "z_m"]:
        raise ModeTableError(f"{p}:{hline}: the header row must start point_id,x_m,y_m,z_m")
    per = 1 if dofs == "t3" else 6
    n_val = len(head) - 4
    if n_val < per or n_val % per:
        raise ModeTableError(f"{p}:{hline}: {n_val} mode columns is not a multiple of {per} "
                             f"(dofs {dofs})")
    n = n_val // per
    special: dict[str, np.ndarray] = {}
    ids, xyz, vals = [], [], []
    for line, row in body[1:]:
        key = row[0].strip()
        if key.lower() in _SPECIAL:
            v = [x for x in row[4:] if x.strip() != ""]
            if len(v) != n:
                raise ModeTableError(f"{p}:{line}: {key} has {len(v)} values for {n} modes")
            special[key.lower()] = np.array([_float(x, f"{p}:{line}: {key}") for x in v])
            continue
        if len(row) != len(head):
            raise ModeTableError(f"{p}:{line}: point {key!r} has {len(row)} columns, the header "
                                 f"{len(head)}")
        if key in ids:
            raise ModeTableError(f"{p}:{line}: point {key!r} appears twice")
        ids.append(key)
        xyz.append([_float(x, f"{p}:{line}: {c}") for x, c in zip(row[1:4], head[1:4])])
        vals.append([_float(x, f"{p}:{line}: {c}") for x, c in zip(row[4:], head[4:])])
    for k in ("frequency_hz", "generalized_mass_kg"):
        if k not in special:
            raise ModeTableError(f"{p}: no {k} row")
    if np.any(special["frequency_hz"] < 0) or np.any(special["generalized_mass_kg"] <= 0):
        raise ModeTableError(f"{p}: frequencies must be >= 0 and generalised masses > 0")
    if len(ids) < 3:
        raise ModeTableError(f"{p}: {len(ids)} points: the spline needs at least 3")
    v = np.array(vals).reshape(len(ids), n, per)
    if per == 1:
        t3, rot = v[:, :, 0], None
    else:
        t3, rot = v[:, :, 2], v[:, :, 3:5]

    def num(key):
        if key not in meta:
            return None
        return _float(meta[key][0].split()[0], f"{p}:{meta[key][1]}: {key}")

    pitch = special.get("pitch_rad")
    ka = num("k_alpha_nm_per_rad")
    if pitch is not None and ka is None:
        raise ModeTableError(f"{p}: a pitch_rad row needs '# k_alpha_nm_per_rad: K' (the hinge "
                             f"spring its frequencies include; 0 for a free hinge)")
    return ModeTable(point_ids=tuple(ids), xyz=np.array(xyz, dtype=float), t3=t3, rotations=rot,
                     frequencies_hz=special["frequency_hz"],
                     generalized_mass_kg=special["generalized_mass_kg"], pitch_rad=pitch,
                     k_alpha_nm_per_rad=ka, hinge_x_m=num("hinge_x_m"),
                     total_mass_kg=num("total_mass_kg"), path=str(p))


def write_mode_table(path: str | Path, fin, basis, points_xy: np.ndarray | None = None,
                     dofs: str = "t3", frequencies_hz=None) -> Path:
    """Write a FinModel's modal basis as a mode table at points (default: the FE nodes).

    basis: a ModalBasis with a diagonal generalised mass (the direct basis); frequencies_hz:
    optional substitutes for the basis's own (e.g. measured ones). 6dof writes T1 = T2 = R3 = 0,
    R1 = dw/dy and R2 = -dw/dx from the element shape functions.
    """
    gm = np.asarray(basis.generalized_mass)
    if np.abs(gm - np.diag(np.diag(gm))).max() > 1e-9 * np.abs(gm).max():
        raise ValueError("write_mode_table: the basis's generalised mass is not diagonal (use "
                         "the direct basis)")
    pts = np.asarray(fin.nodes if points_xy is None else points_xy, dtype=float)
    w, wx, wy = fin.point_interpolation(pts)
    phi = basis.shapes_full
    t3, sx, sy = w @ phi, wx @ phi, wy @ phi
    n = phi.shape[1]
    f = np.asarray(basis.frequencies_hz if frequencies_hz is None else frequencies_hz, float)
    if f.shape != (n,):
        raise ValueError(f"write_mode_table: {f.size} frequencies for {n} modes")
    out = io.StringIO()
    out.write("# flutter_sim mode table 1\n# units: SI (m, rad, Hz, kg)\n")
    out.write(f"# dofs: {dofs}\n")
    hinged = getattr(fin, "pitch_index", None) is not None
    if hinged:
        out.write(f"# k_alpha_nm_per_rad: {basis.k_alpha!r}\n# hinge_x_m: {fin.hinge_x!r}\n")
    out.write(f"# total_mass_kg: {fin.total_mass!r}\n")
    cw = csv.writer(out, lineterminator="\n")
    if dofs == "t3":
        cols = [f"mode{j + 1}_t3" for j in range(n)]
    elif dofs == "6dof":
        cols = [f"mode{j + 1}_{c}" for j in range(n) for c in ("t1", "t2", "t3", "r1", "r2", "r3")]
    else:
        raise ValueError(f"write_mode_table: dofs {dofs!r} is not t3 or 6dof")
    cw.writerow(["point_id", "x_m", "y_m", "z_m"] + cols)
    cw.writerow(["frequency_hz", "", "", ""] + [repr(float(x)) for x in f])
    cw.writerow(["generalized_mass_kg", "", "", ""] + [repr(float(x)) for x in np.diag(gm)])
    if hinged:
        cw.writerow(["pitch_rad", "", "", ""] + [repr(float(x)) for x in basis.pitch_row])
    for i, (x, y) in enumerate(pts):
        if dofs == "t3":
            v = t3[i]
        else:
            v = np.column_stack([np.zeros(n), np.zeros(n), t3[i], sy[i], -sx[i], np.zeros(n)]).ravel()
        cw.writerow([str(i + 1), repr(float(x)), repr(float(y)), "0.0"] + [repr(float(a)) for a in v])
    p = Path(path)
    p.write_text(out.getvalue(), encoding="utf-8")
    return p


@dataclass(frozen=True, eq=False)
class SplinedStructure:
    """The structure of a mode table, as the aero chain and the sensors see a FinModel.

    nodes (P, 2) [m] the table's points; elements (0, 8): none; full vector 3 P:
    [w, theta_x, theta_y] per point; point_interpolation: the infinite plate spline through
    the points (module docstring). pitch_index None: the modal model is the table's
    (table_basis), the pitch DOF its pitch row. transform (identity) and mass: only for
    projecting an initial field on the modes (AeroelasticModel.rigid_pitch_coordinates):
    mass = pinv(Phi)^T diag(m) pinv(Phi), the one matrix with Phi^T mass Phi = diag(m) that
    lives in the modes' span, makes that projection the least-squares fit of the field at
    the points (a table has no mass matrix of its own).
    """

    nodes: np.ndarray
    elements: np.ndarray
    point_ids: tuple[str, ...]
    config: config.FinConfig | None
    hinge_x: float
    k_alpha: float
    total_mass: float
    support_kind: str
    support_nodes: np.ndarray | None = None
    pitch_index: None = None
    mesh: None = None
    transform: object = None
    mass: np.ndarray | None = None

    @property
    def n_full(self) -> int:
        return 3 * len(self.nodes)

    def rigid_field(self, alpha: float) -> np.ndarray:
        """Full vector (3 P,) of a rigid pitch alpha [rad] about the hinge line (w = -(x - x_h)
        alpha, theta_x = -alpha): the initial field of the simulations."""
        u = np.zeros((len(self.nodes), 3))
        u[:, 0] = -(self.nodes[:, 0] - self.hinge_x) * alpha
        u[:, 1] = -alpha
        return u.ravel()

    def rigid_pitch(self, alpha: float) -> np.ndarray:
        return self.rigid_field(alpha)

    def _spline(self):
        return RBFInterpolator(self.nodes, np.eye(len(self.nodes)), kernel="thin_plate_spline",
                               degree=1)

    def point_interpolation(self, points_xy: np.ndarray):
        """W, Wx, Wy (Q, 3 P): w, dw/dx, dw/dy at points from the points' w (the spline).

        Raises ValueError for a point off the config's planform (beyond 1e-9 of its size)."""
        pts = np.atleast_2d(np.asarray(points_xy, dtype=float))
        if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
            raise ValueError(f"points_xy must be finite (P, 2), got {np.shape(points_xy)}")
        if self.config is not None:
            pf = self.config.planform
            tol = 1e-9 * max(pf.root_chord_m, pf.span_m)
            le = pf.leading_edge_x(pts[:, 1])
            te = le + pf.chord(pts[:, 1])
            bad = ((pts[:, 1] < -tol) | (pts[:, 1] > pf.span_m + tol) | (pts[:, 0] < le - tol)
                   | (pts[:, 0] > te + tol))
            if bad.any():
                q = pts[np.flatnonzero(bad)[0]]
                raise ValueError(f"point (x={float(q[0])!r}, y={float(q[1])!r}) m lies off the "
                                 f"fin planform")
        s = self._spline()
        size = float(np.ptp(self.nodes, axis=0).max())
        h = 1e-6 * size
        ex, ey = np.array([h, 0.0]), np.array([0.0, h])
        w = s(pts)
        wx = (s(pts + ex) - s(pts - ex)) / (2 * h)
        wy = (s(pts + ey) - s(pts - ey)) / (2 * h)
        out = []
        for m in (w, wx, wy):
            full = np.zeros((len(pts), self.n_full))
            full[:, 0::3] = m
            out.append(full)
        return out[0], out[1], out[2]


def table_basis(table: ModeTable, structure: SplinedStructure, k_alpha: float,
                n_modes: int | None = None):
    """The ModalBasis (name 'direct') of a mode table: M = diag(m), K0 = diag(m omega^2) -
    k_table p p^T, the config's hinge spring k_alpha on the pitch row (0 without one)."""
    from flutter_sim.structure.modes import ModalBasis, _frequencies_hz

    n = table.n_modes if n_modes is None else int(n_modes)
    if not 1 <= n <= table.n_modes:
        raise ModeTableError(f"{table.path}: modes.count {n} but the table has {table.n_modes} "
                             f"modes")
    m = table.generalized_mass_kg[:n]
    om2 = (2 * np.pi * table.frequencies_hz[:n]) ** 2
    p = np.zeros(n) if table.pitch_rad is None else table.pitch_rad[:n].copy()
    kt = 0.0 if table.pitch_rad is None else float(table.k_alpha_nm_per_rad)
    ka = float(k_alpha) if table.pitch_rad is not None else 0.0
    gm = np.diag(m)
    gk = np.diag(m * om2) - kt * np.outer(p, p)
    # the shapes on the full vector: w from the table, slopes from R1/R2 when given, else the
    # spline's own slopes at the points
    w = table.t3[:, :n]
    if table.rotations is not None:
        sx, sy = -table.rotations[:, :n, 1], table.rotations[:, :n, 0]
    else:
        _, wx, wy = structure.point_interpolation(structure.nodes)
        sx, sy = wx[:, 0::3] @ w, wy[:, 0::3] @ w
    phi = np.zeros((structure.n_full, n))
    phi[0::3], phi[1::3], phi[2::3] = w, sx, sy
    lam = sl.eigh(gk + ka * np.outer(p, p), gm, eigvals_only=True)
    return ModalBasis(name="direct", shapes_full=phi, shapes_reduced=phi, generalized_mass=gm,
                      generalized_stiffness=gk, pitch_row=p, k_alpha=ka,
                      frequencies_hz=_frequencies_hz(lam),
                      source_frequencies_hz=table.frequencies_hz[:n].copy())


def imported_structure(cfg: config.FinConfig, n_modes: int | None = None):
    """(SplinedStructure, ModalBasis) of a config whose ``structure.source`` is mode_table.

    Checks: the points lie in one plane (structure.planar_tolerance of the fin's size), a
    hinged table (pitch_rad row) goes with support.kind point or segment and a table without
    one with clamped, hinge_x_m (when stated) equals support.hinge_x_m.
    Raises ModeTableError naming the line, or config.ConfigError naming the key."""
    st = cfg.structure
    table = read_mode_table(st.path)
    xyz = table.xyz
    size = float(np.ptp(xyz[:, :2], axis=0).max())
    z0 = float(np.mean(xyz[:, 2]))
    off = np.abs(xyz[:, 2] - z0)
    if off.max() > st.planar_tolerance * size:
        j = int(np.argmax(off))
        raise ModeTableError(f"{table.path}: point {table.point_ids[j]}: z = {float(xyz[j, 2])!r} m is "
                             f"{off[j]:.3g} m off the plane z = {z0:.6g} m (tolerance "
                             f"{st.planar_tolerance * size:.3g} m)")
    hinged = table.pitch_rad is not None
    if hinged != (cfg.support.kind != "clamped"):
        raise config.ConfigError(
            f"support.kind: {cfg.support.kind!r} but the mode table "
            f"{'has a pitch_rad row (a hinged fin)' if hinged else 'has no pitch_rad row (a clamped fin)'}")
    if hinged and table.hinge_x_m is not None and abs(table.hinge_x_m - cfg.support.hinge_x_m) > \
            1e-9 * size:
        raise config.ConfigError(f"support.hinge_x_m: {cfg.support.hinge_x_m!r} but the mode "
                                 f"table states hinge_x_m {table.hinge_x_m!r}")
    structure = SplinedStructure(
        nodes=xyz[:, :2].copy(), elements=np.zeros((0, 8), dtype=int), point_ids=table.point_ids,
        config=cfg, hinge_x=float(cfg.support.hinge_x_m),
        k_alpha=float(cfg.hinge.k_alpha_nm_per_rad) if hinged else 0.0,
        total_mass=float("nan") if table.total_mass_kg is None else table.total_mass_kg,
        support_kind=cfg.support.kind)
    basis = table_basis(table, structure, structure.k_alpha,
                        cfg.modes.count if n_modes is None else n_modes)
    import dataclasses
    import scipy.sparse as sp

    pinv = np.linalg.pinv(basis.shapes_full)  # (N, 3P)
    structure = dataclasses.replace(structure, transform=sp.identity(structure.n_full, format="csr"),
                                    mass=pinv.T @ basis.generalized_mass @ pinv)
    return structure, basis
