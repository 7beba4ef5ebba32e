"""A fin given as a Nastran bulk data deck (BDF) -> FinModel, and a FinModel -> a SOL 145 deck.

Reading goes through pyNastran's BDF reader (structure/nastran.py); this module maps its cards
onto the package's FE model (structure/fin.py, the 8-node Mindlin element of structure/plate.py):

* GRID: the plate's nodes, in the basic system (CP = CD = 0), all in one plane z = const within
  ``planar_tolerance`` x the fin's size. The deck is shifted so that the root leading edge
  (CAERO1's P1, else the foremost root grid) is the origin: x chordwise, y spanwise, z up.
* CQUAD8: one 8-node element (the same serendipity order as the package; a blank mid-side grid
  becomes the edge's midpoint). CQUAD4: the same quadrilateral, given the quadratic element's
  mid-side nodes at its edge midpoints (shared by neighbours), so a CQUAD4 mesh is solved with
  the package's 8-node element on the user's geometry: more accurate than Nastran's bilinear
  CQUAD4 on the same mesh, not the same numbers. CTRIA3: the 8-node quadrilateral collapsed on
  its third corner (nodes 3, 4 and mid-side 7 on G3), the classical degenerate quadratic element.
  Corner thicknesses T1..T4 (else the property's T); a mid-side node gets the mean of its edge.
* PSHELL: MID2 (bending, times 12I/T^3), MID3 (transverse shear, factor TS/T; blank MID3, which
  is Kirchhoff in Nastran, takes MID2's shear moduli with 5/6), density of MID1 (else MID2),
  NSM as translational mass. MID1 (membrane) does not enter: a flat fin's in-plane motion is
  uncoupled from its bending. PCOMP: symmetric laminates (B = 0, checked), D = sum Qbar_k
  (z_k^3 - z_(k-1)^3) / 3, thickness-averaged transverse shear and density.
* MAT1 (E, G, nu), MAT8 (E1, E2, NU12, G12, G1Z, G2Z), MAT2 (G11..G33): the material axis of an
  anisotropic card is the x-axis of the element's MCID (0 or a CORD2R with z along +z), or the
  element's G1->G2 direction turned by THETA (exact for rectangular elements).
* CONM2 (on a plate grid, no offset): mass on w, I11 on the rotation about x (theta_y), I22 on
  the rotation about y (theta_x).
* SPC1 and GRID PS: components 3 (w), 4 (R1 = dw/dy = theta_y), 5 (R2 = -dw/dx = -theta_x) are
  held; 1, 2, 6 are the in-plane DOFs the plate model does not carry.
* RBE2 (one): the root hinge. GN is the shaft grid, held in 3 and 4; its R2 is the pitch alpha
  (nose up: w = -(x - x_h) alpha), which the dependent grids follow rigidly with CM >= 345 (the
  support of structure/fin.py: one dependent grid is the ``point`` support, several a
  ``segment``). GN held in 5 too: a clamped root. CELAS2 on (GN, 5): the hinge spring k_alpha.
* CAERO1 (one), PAERO1, SPLINE1, SET1, AERO, MKAERO1, FLFACT, FLUTTER, EIGRL, PARAM, CORD2R,
  ENDDATA: read (CAERO1 gives the lattice planform) or passed over.

Any other card is refused with its line: DeckError names the file, line and card. The deck must
state its units in a comment, ``$ UNITS: SI`` (m, kg, s, N, Pa) or ``$ UNITS: MM-T-S`` (mm,
tonne, s, N, MPa); everything inside is SI.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from flutter_sim import config
from flutter_sim.structure.fin import DENSE_DOF_LIMIT, FinModel, build_fin_model
from flutter_sim.structure.material import (lamina_stiffness, rotate_plane_stiffness,
                                            transverse_shear_stiffness)
from flutter_sim.structure.nastran import bdf_module, case_control_deck
from flutter_sim.structure.plate import plate_element_matrices

__all__ = ["DeckError", "FinDeck", "SUPPORTED_CARDS", "UNIT_SYSTEMS", "scan_deck",
           "read_fin_deck", "fin_model_from_config", "write_fin_deck"]

#: the cards this reader maps onto the fin model (or reads for the aerodynamics)
SUPPORTED_CARDS = ("GRID", "CQUAD4", "CQUAD8", "CTRIA3", "PSHELL", "PCOMP", "MAT1", "MAT2", "MAT8",
                   "CONM2", "SPC1", "RBE2", "CELAS2", "CORD2R", "CAERO1", "PAERO1", "SPLINE1",
                   "SET1", "AERO", "MKAERO1", "FLFACT", "FLUTTER", "EIGRL", "PARAM", "ENDDATA")

#: unit systems of the ``$ UNITS:`` statement: SI factor of length, mass, stress, density
UNIT_SYSTEMS = {"SI": (1.0, 1.0, 1.0, 1.0), "MM-T-S": (1e-3, 1e3, 1e6, 1e12)}

_UNITS_RE = re.compile(r"^\$\s*UNITS\s*[:=]\s*([A-Za-z-]+)", re.IGNORECASE)

#: first ids of the cards the writer adds around the fin's grids and elements
_HINGE_GRID_OFFSET = 1
_CAERO_ID = 100001


class DeckError(ValueError):
    """A deck the fin model cannot take: the message names the file, line and card."""


@dataclass(frozen=True)
class CardLine:
    """A bulk-data card of the deck: its name, first field (its id) and 1-based line."""

    name: str
    ident: str
    line: int


def scan_deck(path: str | Path) -> tuple[list[CardLine], str | None, bool]:
    """Cards of the bulk data (name, id, line), the stated unit system (None: not stated) and
    whether the file has a BEGIN BULK line (else it is bulk data only). Free field (commas),
    small field (8 columns) and large field (``NAME*``, 16 columns) are recognised; comments
    ($) and continuation lines (+, *, or a blank first field) carry no card."""
    p = Path(path)
    try:
        text = p.read_text(encoding="latin-1")
    except OSError as exc:
        raise DeckError(f"{p}: cannot read the deck ({exc.strerror})") from None
    lines = text.splitlines()
    has_bulk = any(ln.strip().upper().startswith("BEGIN BULK") or
                   ln.strip().upper().startswith("BEGIN,BULK") for ln in lines)
    in_bulk = not has_bulk
    units = None
    cards: list[CardLine] = []
    for i, raw in enumerate(lines, start=1):
        m = _UNITS_RE.match(raw.strip())
        if m and units is None:
            units = m.group(1).upper()
        line = raw.split("$", 1)[0].rstrip()
        if not line.strip():
            continue
        head = line.strip().upper()
        if not in_bulk:
            if head.startswith("BEGIN BULK") or head.startswith("BEGIN,BULK"):
                in_bulk = True
            continue
        if line[0] in "+*," or (not line[:8].strip() and "," not in line[:8]):
            continue  # a continuation
        if "," in line[:10]:
            fields = [f.strip() for f in line.split(",")]
            name, ident = fields[0].upper(), fields[1] if len(fields) > 1 else ""
        else:
            name = line[:8].strip().upper()
            ident = line[8:24].strip() if name.endswith("*") else line[8:16].strip()
        name = name.rstrip("*")
        if name == "INCLUDE":
            raise DeckError(f"{p}:{i}: INCLUDE is not supported: give the fin in one file")
        cards.append(CardLine(name, ident, i))
    return cards, units, has_bulk


@dataclass(frozen=True, eq=False)
class FinDeck:
    """A fin read from a deck.

    fin: the FinModel (config None, k_alpha the deck's CELAS2 or 0); units: the stated unit
    system; origin: (x, y) [m] of the deck point that became the root leading edge;
    planform: the lattice planform of the CAERO1 (None without one), caero_line its line,
    caero_boxes (chordwise, spanwise) or None; structure_planform: the trapezoid through the
    structure's root and tip edges; hinge_spring_nm_per_rad: the CELAS2 on the hinge (None
    without one) and hinge_spring_line.
    """

    fin: FinModel
    units: str
    origin: tuple[float, float]
    planform: config.Planform | None
    caero_line: int | None
    caero_boxes: tuple[int, int] | None
    structure_planform: config.Planform
    hinge_spring_nm_per_rad: float | None
    hinge_spring_line: int | None
    path: str


class _Where:
    """Line lookup: 'file:line: CARD id' for error messages."""

    def __init__(self, path, cards):
        self.path = str(path)
        self.lines = {}
        for c in cards:
            self.lines.setdefault((c.name, c.ident), c.line)

    def __call__(self, name, ident=None) -> str:
        line = self.lines.get((name, str(ident)) if ident is not None else None)
        if line is None and ident is not None:
            line = next((v for (n, i), v in self.lines.items() if n == name and i.split(".")[0]
                         == str(ident)), None)
        where = f"{self.path}:{line}" if line else self.path
        return f"{where}: {name} {ident}" if ident is not None else f"{where}: {name}"

    def line(self, name, ident):
        return self.lines.get((name, str(ident)))


def _components(spec) -> set[int]:
    s = "" if spec in (None, 0, "0") else str(spec)
    return {int(ch) for ch in s if ch.isdigit()}


#: Nastran component -> the package's nodal DOF index (w, theta_x, theta_y); R2 = -theta_x
_PLATE_DOF = {3: 0, 5: 1, 4: 2}


def read_fin_deck(path: str | Path, planar_tolerance: float = 1e-6) -> FinDeck:
    """The fin FE model of a bulk data deck (see the module docstring for the card mapping).

    planar_tolerance: the largest |z - z_mean| of a GRID, relative to the fin's in-plane size.
    Raises DeckError naming the file, line and card of the first problem.
    """
    path = Path(path)
    cards, units, has_bulk = scan_deck(path)
    where = _Where(path, cards)
    if units is None:
        raise DeckError(f"{path}: the deck states no units: add the comment line "
                        f"'$ UNITS: SI' (m, kg, s, N, Pa) or '$ UNITS: MM-T-S' (mm, t, s, N, MPa)")
    if units not in UNIT_SYSTEMS:
        raise DeckError(f"{path}: units {units!r} are not one of {', '.join(UNIT_SYSTEMS)}")
    for c in cards:
        if c.name not in SUPPORTED_CARDS:
            raise DeckError(f"{path}:{c.line}: card {c.name} is not supported by the fin model "
                            f"(supported: {', '.join(SUPPORTED_CARDS)})")
    length, mass_f, stress, density_f = UNIT_SYSTEMS[units]
    bdf = bdf_module()
    model = bdf.BDF(debug=None)
    model.log.level = "error"
    import tempfile

    # pyNastran reads the bulk data on its own (punch mode), whatever the executive and case
    # control above BEGIN BULK look like: the fin model needs only the bulk data
    text = path.read_text(encoding="latin-1").splitlines(keepends=True)
    if has_bulk:
        k = next(i for i, ln in enumerate(text) if ln.strip().upper().replace(",", " ")
                 .startswith("BEGIN BULK"))
        text = text[k + 1:]
    with tempfile.TemporaryDirectory() as tmp:
        bulk = Path(tmp) / "bulk.pch"
        bulk.write_text("".join(text), encoding="latin-1")
        try:
            model.read_bdf(str(bulk), xref=False, punch=True)
        except Exception as exc:  # pyNastran raises many types; its message names the card
            raise DeckError(f"{path}: pyNastran cannot read the deck: {exc}") from None

    # --- grids -------------------------------------------------------------------------
    if not model.nodes:
        raise DeckError(f"{path}: the deck has no GRID")
    gids = sorted(model.nodes)
    for g in gids:
        n = model.nodes[g]
        if n.cp not in (0, None) or n.cd not in (0, None):
            raise DeckError(f"{where('GRID', g)}: CP = {n.cp}, CD = {n.cd}: only the basic "
                            f"system (0) is supported")
    xyz = np.array([model.nodes[g].xyz for g in gids], dtype=float) * length
    size = float(np.ptp(xyz[:, :2], axis=0).max())
    z0 = float(np.mean(xyz[:, 2]))
    off = np.abs(xyz[:, 2] - z0)
    tol = planar_tolerance * size
    if off.max() > tol:
        j = int(np.argmax(off))
        raise DeckError(f"{where('GRID', gids[j])}: z = {float(xyz[j, 2])!r} m is {off[j]:.3g} m off "
                        f"the fin's plane z = {z0:.6g} m (tolerance {tol:.3g} m): the plate "
                        f"model is flat")

    # --- aerodynamic planform (CAERO1) -------------------------------------------------
    caeros = sorted(model.caeros)
    planform = caero_line = caero_boxes = None
    origin = None
    if len(caeros) > 1:
        raise DeckError(f"{where('CAERO1', caeros[1])}: a second CAERO1: the lattice is one "
                        f"trapezoidal panel")
    if caeros:
        ca = model.caeros[caeros[0]]
        if ca.cp not in (0, None):
            raise DeckError(f"{where('CAERO1', caeros[0])}: CP = {ca.cp}: only the basic system")
        p1, p4 = np.asarray(ca.p1, float) * length, np.asarray(ca.p4, float) * length
        if abs(p4[2] - p1[2]) > tol or abs(p1[2] - z0) > tol:
            raise DeckError(f"{where('CAERO1', caeros[0])}: the panel is not in the fin's "
                            f"plane z = {z0:.6g} m")
        if not p4[1] > p1[1]:
            raise DeckError(f"{where('CAERO1', caeros[0])}: P4 must lie outboard of P1 (+y)")
        try:
            planform = config.Planform(root_chord_m=float(ca.x12) * length,
                                       tip_chord_m=float(ca.x43) * length,
                                       span_m=float(p4[1] - p1[1]),
                                       tip_leading_edge_x_m=float(p4[0] - p1[0]))
        except TypeError:
            raise DeckError(f"{where('CAERO1', caeros[0])}: X12 and X43 must be given") from None
        caero_line = where.line("CAERO1", caeros[0])
        if ca.nspan and ca.nchord:
            caero_boxes = (int(ca.nchord), int(ca.nspan))
        origin = (float(p1[0]), float(p1[1]))
    y_root = origin[1] if origin is not None else float(xyz[:, 1].min())
    root_mask = np.abs(xyz[:, 1] - y_root) <= tol
    if origin is None:
        origin = (float(xyz[root_mask, 0].min()) if root_mask.any() else float(xyz[:, 0].min()),
                  y_root)
    nodes = xyz[:, :2] - np.asarray(origin)
    if nodes[:, 1].min() < -tol:
        g = gids[int(np.argmin(nodes[:, 1]))]
        raise DeckError(f"{where('GRID', g)}: y = {nodes[:, 1].min():.6g} m lies inboard of the "
                        f"root (the CAERO1's P1 or the lowest y): the fin must start at its root")
    index = {g: i for i, g in enumerate(gids)}

    # --- elements ----------------------------------------------------------------------
    plates, springs = [], []
    for eid in sorted(model.elements):
        e = model.elements[eid]
        if e.type in ("CQUAD4", "CQUAD8", "CTRIA3"):
            plates.append(e)
        elif e.type == "CELAS2":
            springs.append(e)
        else:  # pragma: no cover - the scan refuses other cards first
            raise DeckError(f"{where(e.type, eid)}: element {e.type} is not supported")
    if not plates:
        raise DeckError(f"{path}: the deck has no CQUAD4, CQUAD8 or CTRIA3")
    extra_nodes: list[np.ndarray] = []
    midside: dict[tuple[int, int], int] = {}

    def coord(i: int) -> np.ndarray:
        return nodes[i] if i < len(gids) else extra_nodes[i - len(gids)]

    def mid(a: int, b: int) -> int:
        key = (min(a, b), max(a, b))
        if key not in midside:
            midside[key] = len(gids) + len(extra_nodes)
            extra_nodes.append(0.5 * (coord(a) + coord(b)))
        return midside[key]

    def node_of(e, g) -> int:
        if g not in index:
            raise DeckError(f"{where(e.type, e.eid)}: GRID {g} is not in the deck")
        return index[g]

    # a deck with triangles: every element is cut into quadrilaterals through its edge midpoints
    # and centroid (3 per CTRIA3, 4 per CQUAD4), so that all edges are halved alike and the mesh
    # stays conforming; a collapsed 8-node quadrilateral locks (56 % stiff on a plate, measured)
    split = any(e.type == "CTRIA3" for e in plates)
    if split and any(e.type == "CQUAD8" for e in plates):
        e = next(e for e in plates if e.type == "CTRIA3")
        raise DeckError(f"{where(e.type, e.eid)}: CTRIA3 with CQUAD8 in one deck is not "
                        f"supported (use CQUAD8 throughout, or CQUAD4 with CTRIA3)")
    conn, corner_t, pids, angles_spec, owners, directions = [], [], [], [], [], []

    def add(el, ts, k, e, direction):
        conn.append(el)
        corner_t.append(ts)
        pids.append(e.pid)
        angles_spec.append(e.theta_mcid)
        owners.append(k)
        directions.append(direction)

    for k, e in enumerate(plates):
        nids = list(e.nodes)
        if e.pid not in model.properties:
            raise DeckError(f"{where(e.type, e.eid)}: property {e.pid} is not in the deck")
        nc = 3 if e.type == "CTRIA3" else 4
        c = [node_of(e, g) for g in nids[:nc]]
        ts = [e.T1, e.T2, e.T3] + ([e.T4] if nc == 4 else [])
        direction = (c[0], c[1])
        if split:
            t_prop = getattr(model.properties[e.pid], "t", None)
            tv = [float(t if t not in (None, -1.0) and (t is None or t >= 0) else
                        (t_prop if t_prop is not None else float("nan"))) for t in ts]
            centre = len(gids) + len(extra_nodes)
            extra_nodes.append(np.mean([coord(i) for i in c], axis=0))
            tc = float(np.mean(tv))
            for i in range(nc):
                a_, b_, z_ = c[i], c[(i + 1) % nc], c[i - 1]
                q = [a_, mid(a_, b_), centre, mid(z_, a_)]
                el = q + [mid(q[0], q[1]), mid(q[1], q[2]), mid(q[2], q[3]), mid(q[3], q[0])]
                add(el, [tv[i], 0.5 * (tv[i] + tv[(i + 1) % nc]), tc, 0.5 * (tv[i] + tv[i - 1])],
                    k, e, direction)
            continue
        if e.type == "CQUAD8":
            ms = [node_of(e, g) if g not in (None, 0) else None for g in nids[4:8]]
        else:
            ms = [None] * 4
        edges = [(c[0], c[1]), (c[1], c[2]), (c[2], c[3]), (c[3], c[0])]
        ms = [m if m is not None else mid(*ed) for m, ed in zip(ms, edges)]
        add(c + ms, ts, k, e, direction)
    all_nodes = np.vstack([nodes] + ([np.array(extra_nodes)] if extra_nodes else []))
    conn = np.array(conn, dtype=int)
    # counter-clockwise seen from +z: a clockwise element is renumbered (1,4,3,2 | 8,7,6,5)
    xy = all_nodes[conn[:, :4]]
    area = 0.5 * np.sum(xy[:, :, 0] * np.roll(xy[:, :, 1], -1, axis=1)
                        - np.roll(xy[:, :, 0], -1, axis=1) * xy[:, :, 1], axis=1)
    flip = area < 0
    conn[flip] = conn[flip][:, [0, 3, 2, 1, 7, 6, 5, 4]]
    corner_t = [list(t) for t in corner_t]
    for i in np.flatnonzero(flip):
        t = corner_t[i]
        corner_t[i] = [t[0], t[3], t[2], t[1]]

    # --- properties and materials --------------------------------------------------------
    def material(mid_, e_where) -> object:
        if mid_ in (None, 0):
            return None
        if mid_ not in model.materials:
            raise DeckError(f"{e_where}: material {mid_} is not in the deck")
        return model.materials[mid_]

    def axis_angle(spec, el) -> float:
        if isinstance(spec, (int, np.integer)) and not isinstance(spec, bool):
            if spec == 0:
                return 0.0
            if spec not in model.coords:
                raise DeckError(f"{where(plates[owners[el]].type, plates[owners[el]].eid)}: MCID {spec} is not "
                                f"in the deck")
            cs = model.coords[spec]
            if cs.type != "CORD2R":
                raise DeckError(f"{where(plates[owners[el]].type, plates[owners[el]].eid)}: MCID {spec} is a "
                                f"{cs.type}; only CORD2R is supported")
            o, zp, xz = (np.asarray(v, float) for v in (cs.e1, cs.e2, cs.e3))
            k = (zp - o) / np.linalg.norm(zp - o)
            if abs(abs(k[2]) - 1.0) > 1e-9:
                raise DeckError(f"{where('CORD2R', spec)}: its z-axis is not normal to the fin")
            ax = (xz - o) - k * float(np.dot(xz - o, k))
            return math.atan2(ax[1], ax[0])
        corners = all_nodes[list(directions[el])]
        d = corners[1] - corners[0]
        return math.atan2(d[1], d[0]) + math.radians(float(spec or 0.0))

    def plane_stiffness(mat, angle, e_where) -> np.ndarray:
        if mat.type == "MAT1":
            e_, nu = float(mat.e), float(mat.nu)
            q = e_ / (1 - nu * nu) * np.array([[1, nu, 0], [nu, 1, 0], [0, 0, 0.5 * (1 - nu)]])
            return q * stress
        if mat.type == "MAT8":
            return lamina_stiffness(mat.e11, mat.e22, mat.g12, mat.nu12, angle) * stress
        if mat.type == "MAT2":
            q = np.array([[mat.G11, mat.G12, mat.G13], [mat.G12, mat.G22, mat.G23],
                          [mat.G13, mat.G23, mat.G33]], dtype=float)
            return rotate_plane_stiffness(q, angle) * stress
        raise DeckError(f"{e_where}: material {mat.type} {mat.mid} is not supported")

    def shear_stiffness(mat, angle, e_where) -> np.ndarray:
        if mat.type == "MAT1":
            return float(mat.g) * stress * np.eye(2)
        if mat.type == "MAT8":
            g1z = mat.g1z if mat.g1z else mat.g12
            g2z = mat.g2z if mat.g2z else mat.g12
            return transverse_shear_stiffness(g1z, g2z, angle) * stress
        if mat.type == "MAT2":
            c, s = math.cos(angle), math.sin(angle)
            rot = np.array([[c, -s], [s, c]])
            cs = np.array([[mat.G11, mat.G12], [mat.G12, mat.G22]], dtype=float)
            return rot @ cs @ rot.T * stress
        raise DeckError(f"{e_where}: material {mat.type} {mat.mid} is not supported")

    def rho(mat) -> float:
        return float(mat.rho or 0.0) * density_f

    n_el = len(conn)
    dmat = np.empty((n_el, 3, 3))
    cmat = np.empty((n_el, 2, 2))
    dens = np.empty(n_el)
    kshear = np.empty(n_el)
    nsm = np.zeros(n_el)
    h_el = np.empty((n_el, 8))
    for i in range(n_el):
        e = plates[owners[i]]
        prop = model.properties[e.pid]
        pw = where(prop.type, prop.pid)
        ew = where(e.type, e.eid)
        if prop.type == "PSHELL":
            m2 = material(prop.mid2, pw)
            if m2 is None:
                raise DeckError(f"{pw}: MID2 is blank: a membrane has no bending stiffness")
            m3 = material(prop.mid3, pw) or m2
            m1 = material(prop.mid1, pw) or m2
            angle = 0.0 if all(m.type == "MAT1" for m in (m1, m2, m3)) else \
                axis_angle(angles_spec[i], i)
            dmat[i] = plane_stiffness(m2, angle, pw) * float(prop.twelveIt3)
            cmat[i] = shear_stiffness(m3, angle, pw)
            kshear[i] = float(prop.tst) if prop.mid3 not in (None, 0) else 5.0 / 6.0
            dens[i] = rho(m1)
            nsm[i] = float(prop.nsm or 0.0) * mass_f / length**2
            t_prop = prop.t
            t = []
            for tc in corner_t[i]:
                tc = t_prop if tc in (None, -1.0) or (tc is not None and tc < 0) else tc
                if tc is None or not tc > 0:
                    raise DeckError(f"{ew}: no thickness (T of {prop.type} {prop.pid} and the "
                                    f"corner thicknesses are blank)")
                t.append(float(tc) * length)
            t4 = np.array(t)
        elif prop.type == "PCOMP":
            angle0 = axis_angle(angles_spec[i], i)
            mids, ts, thetas = list(prop.mids), list(prop.thicknesses), list(prop.thetas)
            if prop.lam in ("SYM",):
                mids, ts, thetas = mids + mids[::-1], ts + ts[::-1], thetas + thetas[::-1]
            elif prop.lam not in (None, "", "BLANK"):
                raise DeckError(f"{pw}: LAM = {prop.lam!r} is not supported (blank or SYM)")
            ts = np.array(ts, dtype=float) * length
            h = float(ts.sum())
            z = (float(prop.z0) * length if prop.z0 is not None else -0.5 * h) + \
                np.concatenate([[0.0], np.cumsum(ts)])
            a_, b_, d_ = np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3))
            cs_, m_ = np.zeros((2, 2)), 0.0
            for k, (mk, tk, th) in enumerate(zip(mids, ts, thetas)):
                mat = material(mk, pw)
                if mat is None:
                    raise DeckError(f"{pw}: ply {k + 1} has no material")
                qk = plane_stiffness(mat, angle0 + math.radians(float(th)), pw)
                a_ += qk * tk
                b_ += qk * (z[k + 1] ** 2 - z[k] ** 2) / 2.0
                d_ += qk * (z[k + 1] ** 3 - z[k] ** 3) / 3.0
                cs_ += shear_stiffness(mat, angle0 + math.radians(float(th)), pw) * tk
                m_ += rho(mat) * tk
            if np.abs(b_).max() > 1e-6 * np.abs(a_).max() * h:
                raise DeckError(f"{pw}: the laminate is not symmetric about its mid-plane "
                                f"(B != 0): membrane-bending coupling is not in the plate model")
            dmat[i] = 12.0 * d_ / h**3
            cmat[i] = cs_ / h
            kshear[i] = 5.0 / 6.0
            dens[i] = m_ / h
            nsm[i] = float(prop.nsm or 0.0) * mass_f / length**2
            t4 = np.full(4, h)
        else:  # pragma: no cover - the scan refuses other cards first
            raise DeckError(f"{pw}: property {prop.type} is not supported")
        # mid-sides: the mean of their edge's corners
        h_el[i, :4] = t4
        h_el[i, 4:] = 0.5 * (t4 + np.roll(t4, -1))

    # --- assembly: one call per group of elements with the same constitutive data ----------
    n_nodes = len(all_nodes)
    n_full = 3 * n_nodes
    keys = np.round(np.column_stack([dmat.reshape(n_el, 9), cmat.reshape(n_el, 4), dens,
                                     kshear, nsm]), 12)
    _, group = np.unique(keys, axis=0, return_inverse=True)
    group = np.asarray(group).reshape(-1)
    rows_k, cols_k, vk, vm = [], [], [], []
    dofs = (3 * conn[:, :, None] + np.arange(3)).reshape(n_el, 24)
    for gi in np.unique(group):
        sel = np.flatnonzero(group == gi)
        i0 = sel[0]
        try:
            ke, me = plate_element_matrices(
                all_nodes[conn[sel]], h_el[sel], 1.0, 0.0, max(dens[i0], 1e-300),
                shear_modulus=1.0, shear_factor=kshear[i0], in_plane_stiffness=dmat[i0],
                shear_stiffness=cmat[i0])
        except ValueError as exc:
            m = re.match(r"plate element (\d+)", str(exc))
            e = plates[owners[sel[int(m.group(1))]]] if m else plates[owners[i0]]
            raise DeckError(f"{where(e.type, e.eid)}: {exc}") from None
        if dens[i0] <= 0.0:
            me = np.zeros_like(me)
        if nsm[i0] > 0.0:  # non-structural mass: translation only, per unit area
            _, mn = plate_element_matrices(all_nodes[conn[sel]], np.ones((len(sel), 8)), 1.0, 0.0,
                                           nsm[i0], shear_modulus=1.0)
            keep = np.zeros(24, dtype=bool)
            keep[0::3] = True
            me = me + mn * np.outer(keep, keep)
        d = dofs[sel]
        rows_k.append(np.repeat(d, 24, axis=1).ravel())
        cols_k.append(np.tile(d, (1, 24)).ravel())
        vk.append(ke.ravel())
        vm.append(me.ravel())
    r, c = np.concatenate(rows_k), np.concatenate(cols_k)
    k_full = sp.coo_matrix((np.concatenate(vk), (r, c)), shape=(n_full, n_full)).tocsr()
    m_full = sp.coo_matrix((np.concatenate(vm), (r, c)), shape=(n_full, n_full)).tocsr()

    # --- lumped masses -------------------------------------------------------------------
    element_nodes = set(np.unique(conn).tolist())
    extra_m = sp.lil_matrix((n_full, n_full))
    for mid_ in sorted(model.masses):
        cm = model.masses[mid_]
        mw = where(cm.type, mid_)
        if cm.type != "CONM2":  # pragma: no cover - the scan refuses other cards first
            raise DeckError(f"{mw}: {cm.type} is not supported")
        if cm.nid not in index or index[cm.nid] not in element_nodes:
            raise DeckError(f"{mw}: GRID {cm.nid} is not a plate grid")
        x = np.asarray(cm.X, float)
        if cm.cid == -1:
            x = x - np.asarray(model.nodes[cm.nid].xyz, float)
        elif cm.cid not in (0, None):
            raise DeckError(f"{mw}: CID = {cm.cid}: only 0 or -1 is supported")
        if np.abs(x).max() * length > tol:
            raise DeckError(f"{mw}: offset {x.tolist()} is not supported: put the mass on a grid")
        j = 3 * index[cm.nid]
        i11, i21, i22 = (float(v) * mass_f * length**2 for v in cm.I[:3])
        extra_m[j, j] += float(cm.mass) * mass_f
        extra_m[j + 1, j + 1] += i22      # rotation about y: theta_x = -R2
        extra_m[j + 2, j + 2] += i11      # rotation about x: theta_y = R1
        extra_m[j + 1, j + 2] += -i21     # R1 R2 = -theta_y theta_x
        extra_m[j + 2, j + 1] += -i21
    m_full = (m_full + extra_m.tocsr()).tocsr()
    k_full = ((k_full + k_full.T) * 0.5).tocsr()
    m_full = ((m_full + m_full.T) * 0.5).tocsr()

    # --- constraints: SPC1, GRID PS, RBE2 hinge, CELAS2 ---------------------------------------
    held: dict[int, set[int]] = {}
    for g in gids:
        ps = _components(model.nodes[g].ps)
        if ps:
            held.setdefault(g, set()).update(ps)
    for sid, spcs in sorted(model.spcs.items()):
        for s in spcs:
            if s.type != "SPC1":  # pragma: no cover - the scan refuses other cards first
                raise DeckError(f"{where(s.type, sid)}: only SPC1 is supported")
            for g in s.nodes:
                if g not in index:
                    raise DeckError(f"{where('SPC1', sid)}: GRID {g} is not in the deck")
                held.setdefault(g, set()).update(_components(s.components))
    rigid = sorted(model.rigid_elements)
    hinge_grid = None
    carried: list[int] = []
    pitch_free = False
    if len(rigid) > 1:
        raise DeckError(f"{where('RBE2', rigid[1])}: a second RBE2: one hinge is supported")
    if rigid:
        rb = model.rigid_elements[rigid[0]]
        rw = where(rb.type, rigid[0])
        if rb.type != "RBE2":  # pragma: no cover
            raise DeckError(f"{rw}: only RBE2 is supported")
        hinge_grid = rb.gn
        if hinge_grid not in index:
            raise DeckError(f"{rw}: GN {hinge_grid} is not in the deck")
        if index[hinge_grid] in element_nodes:
            raise DeckError(f"{rw}: GN {hinge_grid} is a plate grid: the hinge grid must be "
                            f"a grid of its own on the hinge line")
        if not {3, 4, 5} <= _components(rb.cm):
            raise DeckError(f"{rw}: CM = {rb.cm}: the hinge must carry 3, 4 and 5 (w and both "
                            f"rotations)")
        hh = held.get(hinge_grid, set())
        if not {3, 4} <= hh:
            raise DeckError(f"{rw}: the hinge grid {hinge_grid} must be held in 3 and 4 "
                            f"(SPC1 or GRID PS): only its pitch R2 may move")
        pitch_free = 5 not in hh
        for g in rb.Gmi:
            if g not in index or index[g] not in element_nodes:
                raise DeckError(f"{rw}: dependent GRID {g} is not a plate grid")
            if held.get(g, set()) & {3, 4, 5}:
                raise DeckError(f"{rw}: dependent GRID {g} is also held by an SPC")
            carried.append(index[g])
    spring, spring_line = None, None
    for e in springs:
        ew = where("CELAS2", e.eid)
        n1, n2 = (list(e.nodes) + [None, None])[:2]
        if n1 != hinge_grid or hinge_grid is None or int(e.c1) != 5 or n2 not in (None, 0):
            raise DeckError(f"{ew}: only a spring on the hinge grid's R2 (the pitch: CELAS2 with "
                            f"G1 = the RBE2's GN, C1 = 5, G2 blank) is supported")
        if spring is not None:
            raise DeckError(f"{ew}: a second hinge spring")
        spring, spring_line = float(e.k) * stress * length**3, where.line("CELAS2", e.eid)

    plate_gid_index = sorted(element_nodes)
    constrained = np.zeros(n_full, dtype=bool)
    for g, comps in held.items():
        if g == hinge_grid:
            continue
        for cpt in comps:
            if cpt in _PLATE_DOF:
                constrained[3 * index[g] + _PLATE_DOF[cpt]] = True
    carried_arr = np.array(sorted(carried), dtype=int)
    for n in carried_arr:
        constrained[3 * n:3 * n + 3] = True
    hinge_x = float(nodes[index[hinge_grid], 0]) if hinge_grid is not None else 0.0
    free_nodes = np.zeros(n_full, dtype=bool)
    free_nodes[(3 * np.array(plate_gid_index)[:, None] + np.arange(3)).ravel()] = True
    if hinge_grid is None and not constrained.any():
        raise DeckError(f"{path}: the fin is not supported: no SPC1 and no RBE2 hinge hold it")
    # DOFs of grids outside the plate (the hinge grid) carry nothing: they go too
    free = np.flatnonzero(~constrained & free_nodes)
    has_pitch = hinge_grid is not None and pitch_free
    n_red = free.size + (1 if has_pitch else 0)
    rows, cols, vals = [free], [np.arange(free.size)], [np.ones(free.size)]
    pitch = None
    if has_pitch:
        pitch = n_red - 1
        rows += [3 * carried_arr, 3 * carried_arr + 1]
        cols += [np.full(carried_arr.size, pitch)] * 2
        vals += [-(all_nodes[carried_arr, 0] - hinge_x), -np.ones(carried_arr.size)]
    t = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n_full, n_red))
    k_sp = (t.T @ k_full @ t).tocsr()
    m_sp = (t.T @ m_full @ t).tocsr()
    k_sp, m_sp = ((k_sp + k_sp.T) * 0.5).tocsr(), ((m_sp + m_sp.T) * 0.5).tocsr()
    if not has_pitch:
        kind = "clamped"
        support_nodes = np.flatnonzero(constrained.reshape(-1, 3).any(axis=1))
    else:
        kind = "point" if carried_arr.size == 1 else "segment"
        support_nodes = carried_arr
    # thickness per node: the mean over the elements that share it
    tsum = np.bincount(conn.ravel(), weights=h_el.ravel(), minlength=n_nodes)
    tcnt = np.bincount(conn.ravel(), minlength=n_nodes)
    thick = np.where(tcnt > 0, tsum / np.maximum(tcnt, 1), 0.0)
    dense = n_full <= DENSE_DOF_LIMIT
    fin = FinModel(
        nodes=all_nodes, elements=conn, thickness_at_nodes=thick, stiffness_full=k_full,
        mass_full=m_full, transform=t.toarray() if dense else t, pitch_index=pitch,
        k_alpha=float(spring or 0.0), hinge_x=hinge_x,
        stiffness=k_sp.toarray() if dense else k_sp, mass=m_sp.toarray() if dense else m_sp,
        support_kind=kind, support_nodes=support_nodes, mesh=None, config=None,
        stiffness_sparse=k_sp, mass_sparse=m_sp)
    root = all_nodes[np.abs(all_nodes[:, 1]) <= tol]
    ymax = float(all_nodes[:, 1].max())
    tip = all_nodes[np.abs(all_nodes[:, 1] - ymax) <= tol]
    structure_planform = config.Planform(
        root_chord_m=float(np.ptp(root[:, 0])) if len(root) > 1 else 1.0,
        tip_chord_m=float(np.ptp(tip[:, 0])) if len(tip) > 1 else 1.0,
        span_m=ymax if ymax > 0 else 1.0, tip_leading_edge_x_m=float(tip[:, 0].min()))
    return FinDeck(fin=fin, units=units, origin=origin, planform=planform, caero_line=caero_line,
                   caero_boxes=caero_boxes, structure_planform=structure_planform,
                   hinge_spring_nm_per_rad=spring, hinge_spring_line=spring_line, path=str(path))


def _close(a: float, b: float, scale: float, rel: float = 1e-6) -> bool:
    return abs(a - b) <= rel * scale


def fin_model_from_config(cfg: config.FinConfig) -> FinModel:
    """The FinModel of a config whose ``structure.source`` is ``bdf``: the deck's structure,
    checked against the config: ``support.kind`` clamped exactly when the deck has no pitch
    DOF, ``support.hinge_x_m`` on the RBE2's hinge grid, ``hinge.k_alpha_nm_per_rad`` equal to
    the deck's hinge CELAS2 when it has one, and ``planform`` equal to the deck's CAERO1 when it
    has one. Raises config.ConfigError naming the key, or DeckError naming the card and line."""
    st = cfg.structure
    if st is None or st.source != "bdf":
        raise config.ConfigError("structure.source: fin_model_from_config needs 'bdf'")
    deck = read_fin_deck(st.path, planar_tolerance=st.planar_tolerance)
    fin = deck.fin
    chord = float(np.ptp(fin.nodes[:, 0]))
    if (fin.pitch_index is None) != (cfg.support.kind == "clamped"):
        raise config.ConfigError(
            f"support.kind: {cfg.support.kind!r} but the deck {st.path} "
            f"{'has no pitch DOF (a clamped root)' if fin.pitch_index is None else 'has a free pitch hinge (RBE2)'}"
            f": use {'clamped' if fin.pitch_index is None else 'point or segment'}")
    if fin.pitch_index is not None and not _close(cfg.support.hinge_x_m, fin.hinge_x, chord, 1e-9):
        raise config.ConfigError(f"support.hinge_x_m: {cfg.support.hinge_x_m!r} but the deck's "
                                 f"hinge grid (RBE2 GN) is at x = {fin.hinge_x!r} m")
    ka = cfg.hinge.k_alpha_nm_per_rad
    if deck.hinge_spring_nm_per_rad is not None and not _close(
            ka, deck.hinge_spring_nm_per_rad, max(abs(ka), 1e-300), 1e-9):
        raise config.ConfigError(f"hinge.k_alpha_nm_per_rad: {ka!r} but the deck's CELAS2 "
                                 f"(line {deck.hinge_spring_line}) has {deck.hinge_spring_nm_per_rad!r}")
    if deck.planform is not None:
        for key in ("root_chord_m", "tip_chord_m", "span_m", "tip_leading_edge_x_m"):
            a, b = getattr(cfg.planform, key), getattr(deck.planform, key)
            if not _close(a, b, chord):
                raise config.ConfigError(f"planform.{key}: {a!r} but the deck's CAERO1 (line "
                                         f"{deck.caero_line}) has {b!r}")
    return dataclasses.replace(fin, config=cfg, k_alpha=float(ka) if fin.pitch_index is not None
                               else 0.0)


def write_fin_deck(cfg: config.FinConfig, path: str | Path, fin: FinModel | None = None,
                   velocities_m_s=None, air_density_kg_m3: float = 1.225,
                   title: str = "flutter_sim fin") -> Path:
    """Write the fin of ``cfg`` as a SOL 145 deck (SI units) with pyNastran; returns the path.

    Structure: GRID (PS 126: the in-plane DOFs the plate model does not carry), CQUAD8 with the
    corner thicknesses, PSHELL (MID1 = MID2 = MID3, 12I/T^3 = 1, TS/T = 5/6), MAT1 or MAT8 (its
    axis through a CORD2R as the elements' MCID), the root as the RBE2 hinge (+ CELAS2 k_alpha)
    or SPC1 345 (clamped). Aerodynamics: CAERO1 (the config's lattice), PAERO1, SET1 of every
    grid and SPLINE1 (infinite plate spline), AERO (reference chord 2 b, SYMXZ = 1 with the
    reflection plane), MKAERO1 (the config's Mach, k > 0), FLFACT (density ratio 1, Mach, the
    velocities), FLUTTER (PK), EIGRL (modes.count). A thickness that is not linear over an
    element (airfoil, table) keeps only its corner values (the mid-side gets their mean).
    """
    bdf = bdf_module()
    if fin is None:
        fin = build_fin_model(cfg)
    if fin.mesh is None and (cfg.structure is not None):
        raise config.ConfigError("structure.source: export writes a plate fin (no structure "
                                 "section); a deck fin is already a deck")
    model = bdf.BDF(debug=None)
    model.log.level = "error"
    model.sol = 145
    model.executive_control_lines = ["SOL 145", "CEND"]
    model.case_control_deck = case_control_deck([
        f"TITLE = {title}", "ECHO = NONE", "SPC = 1", "METHOD = 1", "FMETHOD = 10",
        "DISPLACEMENT(PLOT) = ALL", "BEGIN BULK"])
    n_nodes = len(fin.nodes)
    for i, (x, y) in enumerate(fin.nodes):
        model.add_grid(i + 1, [float(x), float(y), 0.0], ps="126")
    mat = cfg.material
    mcid = 0
    if mat.kind == "isotropic":
        model.add_mat1(1, mat.youngs_modulus_pa, mat.shear_modulus_pa, mat.nu,
                       rho=mat.density_kg_m3)
    else:
        g13 = mat.g13_pa if mat.g13_pa is not None else mat.g12_pa
        g23 = mat.g23_pa if mat.g23_pa is not None else mat.g12_pa
        model.add_mat8(1, mat.e1_pa, mat.e2_pa, mat.nu12, g12=mat.g12_pa, g1z=g13, g2z=g23,
                       rho=mat.density_kg_m3)
        a = math.radians(mat.axis_angle_deg)
        mcid = 1
        model.add_cord2r(1, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [math.cos(a), math.sin(a), 0.0],
                         comment="material 1-axis (MAT8) of every element")
    t_mean = float(np.mean(fin.thickness_at_nodes))
    model.add_pshell(1, mid1=1, t=t_mean, mid2=1, twelveIt3=1.0, mid3=1, tst=5.0 / 6.0)
    for e, el in enumerate(fin.elements):
        tc = [float(fin.thickness_at_nodes[j]) for j in el[:4]]
        model.add_cquad8(e + 1, 1, [int(j) + 1 for j in el], theta_mcid=mcid,
                         T1=tc[0], T2=tc[1], T3=tc[2], T4=tc[3])
    hinge = n_nodes + _HINGE_GRID_OFFSET
    if fin.pitch_index is not None:
        model.add_grid(hinge, [float(fin.hinge_x), 0.0, 0.0], ps="126",
                       comment="hinge (shaft) grid: its R2 is the root pitch alpha")
        model.add_spc1(1, "34", [hinge])
        model.add_rbe2(1, hinge, "345", [int(j) + 1 for j in fin.support_nodes])
        if cfg.hinge.k_alpha_nm_per_rad > 0:
            model.add_celas2(n_nodes + 1, cfg.hinge.k_alpha_nm_per_rad, [hinge, 0], c1=5, c2=0,
                             comment="hinge spring k_alpha [N m/rad]")
    else:
        model.add_spc1(1, "345", [int(j) + 1 for j in fin.support_nodes])
    pf, aero = cfg.planform, cfg.aero
    model.add_paero1(1)
    model.add_caero1(_CAERO_ID, 1, 1, [0.0, 0.0, 0.0], pf.root_chord_m,
                     [pf.tip_leading_edge_x_m, pf.span_m, 0.0], pf.tip_chord_m,
                     nspan=aero.spanwise_boxes, nchord=aero.chordwise_boxes)
    model.add_set1(1, list(range(1, n_nodes + 1)))
    n_box = aero.spanwise_boxes * aero.chordwise_boxes
    model.add_spline1(_CAERO_ID + n_box, _CAERO_ID, _CAERO_ID, _CAERO_ID + n_box - 1, 1)
    b = aero.reference_half_chord_m
    model.add_aero(velocity=None, cref=2.0 * b, rho_ref=air_density_kg_m3, acsid=0,
                   sym_xz=1 if aero.reflection_plane else 0)
    machs = [float(m) for m in (aero.mach_table if aero.matched else [aero.mach])][:8]
    ks = [float(k) for k in aero.reduced_frequencies if k > 0]
    for i in range(0, len(ks), 8):
        model.add_mkaero1(machs, ks[i:i + 8])
    v = (np.arange(5.0, 150.0 + 1e-9, 5.0) if velocities_m_s is None
         else np.asarray(velocities_m_s, dtype=float))
    model.add_flfact(1, [1.0], comment="density ratio to AERO RHOREF")
    model.add_flfact(2, machs[:1])
    model.add_flfact(3, [float(x) for x in v], comment="velocities [m/s]")
    model.add_flutter(10, "PK", 1, 2, 3, imethod="L", nvalue=cfg.modes.count)
    model.add_eigrl(1, nd=max(cfg.modes.count, 1))
    model.add_param("LMODES", cfg.modes.count)
    out = Path(path)
    model.write_bdf(str(out), size=16, is_double=False, write_header=True)
    # the units statement the reader requires goes first (pyNastran writes no free comment there)
    text = out.read_text(encoding="latin-1")
    out.write_text("$ UNITS: SI (m, kg, s, N, Pa)\n$ written by flutter_sim bdf export\n" + text,
                   encoding="latin-1")
    return out
