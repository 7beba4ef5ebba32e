"""The fin's finite element model: assembly, root support, hinge pitch DOF -> FinModel.

The plate is meshed with 8-node Mindlin elements (structure/plate.py) on the trapezoidal
planform (structure/mesh.py). The root is carried by the shaft in one of three ways
(config.Support.kind), written as a constraint transformation u_full = T q:

* ``point``: ONE root node at x = hinge_x moves with the shaft: w = 0, theta_x = -alpha,
  theta_y = 0; the other root nodes are free (the paper's model; singular for a Mindlin plate,
  its frequencies fall under refinement).
* ``segment``: every root node with |x - hinge_x| <= segment_half_width moves rigidly with the
  shaft: w = -(x - hinge_x) alpha, theta_x = -alpha, theta_y = 0 (converges under refinement:
  like O(h) on the uniform mesh, as the shaft's ends are singular points of the plate field,
  faster with the mesh grading towards them, config.Mesh and structure/mesh.py).
* ``clamped``: all root DOFs are zero; there is no pitch DOF.

q = [free nodal DOFs in full order..., alpha]: alpha last when a pitch DOF exists. alpha is
the root pitch, nose up positive, so a rigid pitch is w = -(x - x_h) alpha (docs/architecture.md).
The hinge spring k_alpha is NOT in ``stiffness``: it acts on alpha and enters through
``stiffness_with_hinge`` or, in time simulation, as the nonlinearity f(alpha) (Eqs. 11-14).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from flutter_sim.config import FinConfig, memory_limit_bytes
from flutter_sim.structure.material import plate_constitutive
from flutter_sim.structure.mesh import PlateMesh, trapezoid_mesh
from flutter_sim.structure.plate import natural_coordinates, plate_element_matrices, shape_functions

__all__ = ["FinModel", "build_fin_model", "assemble_plate", "support_transform"]

#: relative tolerance (of the root chord) for matching nodes to the hinge line / shaft
_NODE_TOL = 1e-9

#: above this many DOFs the model keeps T, T^T K T and T^T M T sparse (CSR) instead of dense
DENSE_DOF_LIMIT = 4000


def structure_memory_estimate(nx: int, ny: int) -> float:
    """Bytes the FE model and its sparse eigensolution of an nx x ny mesh need, estimated.

    Element matrices and their COO triplets (about 64 bytes per element-matrix entry at peak),
    the CSR matrices, and the shift-invert LU factor of SuperLU, whose fill on a 2D plate mesh
    grows like n^1.5 (about 12 n^1.5 entries of 12 bytes, measured on 16x16 to 64x64 meshes
    here). Dense matrices are counted when n <= DENSE_DOF_LIMIT.
    """
    n_el = nx * ny
    n = 3 * ((2 * nx + 1) * (2 * ny + 1) - nx * ny)
    elements = 64.0 * n_el * 576
    sparse = 3 * 12.0 * n_el * 576
    lu = 12.0 * 12.0 * n ** 1.5
    dense = 3 * 8.0 * n * n if n <= DENSE_DOF_LIMIT else 0.0
    return elements + sparse + lu + dense


def check_structure_fits(nx: int, ny: int) -> None:
    """Refuse, before any work, a mesh whose estimated memory exceeds memory_limit_bytes()."""
    need, limit = structure_memory_estimate(nx, ny), memory_limit_bytes()
    if need > limit:
        raise ValueError(f"mesh.chordwise_elements x mesh.spanwise_elements = {nx}x{ny}: the FE "
                         f"model needs about {need / 2**30:.1f} GiB, above the limit of "
                         f"{limit / 2**30:.1f} GiB ($FLUTTER_SIM_MEMORY_LIMIT_GB); use a "
                         "coarser mesh")


def assemble_plate(mesh: PlateMesh, youngs_modulus: float, poisson_ratio: float, density: float,
                   shear_modulus: float | None = None, shear_points: int = 2,
                   in_plane_stiffness: np.ndarray | None = None,
                   shear_stiffness: np.ndarray | None = None
                   ) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Global stiffness and mass (sparse CSR, (3 n_nodes, 3 n_nodes)) of a plate mesh.

    Full DOF order: 3*node + [w, theta_x, theta_y]. Units as plate_element_matrices;
    in_plane_stiffness, shear_stiffness: an orthotropic material's Qbar (3, 3) and C_s (2, 2).
    """
    xy = mesh.nodes[mesh.elements]
    h = mesh.thickness_at_nodes[mesh.elements]
    ke, me = plate_element_matrices(xy, h, youngs_modulus, poisson_ratio, density,
                                    shear_modulus=shear_modulus, shear_points=shear_points,
                                    in_plane_stiffness=in_plane_stiffness,
                                    shear_stiffness=shear_stiffness)
    dofs = (3 * mesh.elements[:, :, None] + np.arange(3)).reshape(len(mesh.elements), 24)
    rows = np.repeat(dofs, 24, axis=1).ravel()
    cols = np.tile(dofs, (1, 24)).ravel()
    n = 3 * len(mesh.nodes)
    k = sp.coo_matrix((ke.ravel(), (rows, cols)), shape=(n, n)).tocsr()
    m = sp.coo_matrix((me.ravel(), (rows, cols)), shape=(n, n)).tocsr()
    # symmetrise away round-off so eigh sees exactly symmetric matrices
    return ((k + k.T) * 0.5).tocsr(), ((m + m.T) * 0.5).tocsr()


def support_transform(mesh: PlateMesh, kind: str, hinge_x: float, segment_half_width: float = 0.0
                      ) -> tuple[np.ndarray, int | None, np.ndarray]:
    """Constraint transformation of the root support.

    Returns T (3 n_nodes, n_red) with u_full = T q (dense; CSR above DENSE_DOF_LIMIT DOFs), the
    index of alpha in q (None when clamped), and the indices of the root nodes that move with
    the shaft (or are clamped).
    """
    root = mesh.root_nodes
    xr = mesh.nodes[root, 0]
    chord = float(xr.max() - xr.min())
    tol = _NODE_TOL * chord
    if kind == "point":
        j = int(np.argmin(np.abs(xr - hinge_x)))
        if abs(xr[j] - hinge_x) > tol:
            raise ValueError(f"support.hinge_x_m: {hinge_x!r} is not at a root node of the "
                             f"{mesh.shape[0]}x{mesh.shape[1]} mesh (nearest node x = {float(xr[j])!r}); "
                             "a point support needs a node on the hinge line")
        carried = root[[j]]
    elif kind == "segment":
        if not segment_half_width > 0.0:
            raise ValueError(f"support.segment_half_width_m: {segment_half_width!r} must be > 0")
        carried = root[np.abs(xr - hinge_x) <= segment_half_width + tol]
        if carried.size == 0:
            raise ValueError(f"support.segment_half_width_m: {segment_half_width!r} covers no root "
                             f"node around x = {hinge_x!r}")
    elif kind == "clamped":
        carried = root
    else:
        raise ValueError(f"support.kind: {kind!r} is not one of point, segment, clamped")

    n_full = 3 * len(mesh.nodes)
    constrained = np.zeros(n_full, dtype=bool)
    constrained[(3 * carried[:, None] + np.arange(3)).ravel()] = True
    free = np.flatnonzero(~constrained)
    has_pitch = kind != "clamped"
    n_red = free.size + (1 if has_pitch else 0)
    rows, cols, vals = [free], [np.arange(free.size)], [np.ones(free.size)]
    pitch = None
    if has_pitch:
        pitch = n_red - 1
        rows += [3 * carried, 3 * carried + 1]
        cols += [np.full(carried.size, pitch)] * 2
        vals += [-(mesh.nodes[carried, 0] - hinge_x),  # w = -(x - x_h) alpha
                 -np.ones(carried.size)]               # theta_x = dw/dx = -alpha
    t = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n_full, n_red))
    if n_full <= DENSE_DOF_LIMIT:
        t = t.toarray()
    return t, pitch, carried


@dataclass(frozen=True, eq=False)
class FinModel:
    """Finite element model of the fin (shared interface, docs/architecture.md).

    nodes (n_nodes, 2) [m]; elements (n_el, 8) int; thickness_at_nodes (n_nodes,) [m];
    stiffness_full, mass_full: sparse CSR (n_full, n_full), n_full = 3 n_nodes, no hinge spring;
    transform: dense (n_full, n_red), u_full = T q; pitch_index: index of alpha in q (None when
    clamped); k_alpha [N m/rad] from the config; hinge_x [m];
    stiffness = T^T K T, mass = T^T M T: dense (n_red, n_red), no hinge spring.
    Extras: support_kind, support_nodes (root nodes carried by the shaft), mesh (PlateMesh),
    config (the FinConfig it was built from, None when built by hand), stiffness_sparse and
    mass_sparse (the reduced matrices as CSR, for large meshes).
    """

    nodes: np.ndarray
    elements: np.ndarray
    thickness_at_nodes: np.ndarray
    stiffness_full: sp.csr_matrix
    mass_full: sp.csr_matrix
    transform: np.ndarray
    pitch_index: int | None
    k_alpha: float
    hinge_x: float
    stiffness: np.ndarray
    mass: np.ndarray
    support_kind: str = "point"
    support_nodes: np.ndarray | None = None
    mesh: PlateMesh | None = None
    config: FinConfig | None = None
    stiffness_sparse: sp.csr_matrix | None = None
    mass_sparse: sp.csr_matrix | None = None

    @property
    def n_full(self) -> int:
        return 3 * len(self.nodes)

    @property
    def n_reduced(self) -> int:
        return self.transform.shape[1]

    def expand(self, q: np.ndarray) -> np.ndarray:
        """Full nodal vector u_full = T q; q (n_red,) or (n_red, N) -> (n_full,) or (n_full, N)."""
        q = np.asarray(q)
        if q.shape[0] != self.n_reduced:
            raise ValueError(f"expand: q has {q.shape[0]} rows, the model has {self.n_reduced} DOFs")
        return self.transform @ q

    def stiffness_with_hinge(self, k_alpha: float) -> np.ndarray:
        """Reduced stiffness (n_red, n_red) with the hinge spring k_alpha [N m/rad] on alpha."""
        if not k_alpha >= 0.0:
            raise ValueError(f"stiffness_with_hinge: k_alpha = {k_alpha!r} must be >= 0")
        k = self.stiffness.copy()
        if self.pitch_index is None:
            if k_alpha != 0.0:
                raise ValueError(f"stiffness_with_hinge: k_alpha = {k_alpha!r} but the clamped "
                                 "model has no pitch DOF")
            return k
        k[self.pitch_index, self.pitch_index] += k_alpha
        return k

    def rigid_field(self, alpha: float) -> np.ndarray:
        """Full nodal vector (n_full,) of a rigid pitch alpha [rad] about the hinge line."""
        u = np.zeros((len(self.nodes), 3))
        u[:, 0] = -(self.nodes[:, 0] - self.hinge_x) * alpha
        u[:, 1] = -alpha
        return u.ravel()

    def rigid_pitch(self, alpha: float) -> np.ndarray:
        """Reduced vector q (n_red,) of a rigid pitch alpha [rad]: T q is the rigid field."""
        if self.pitch_index is None:
            raise ValueError("rigid_pitch: the clamped model has no pitch DOF")
        t = self.transform
        u = self.rigid_field(alpha)
        # every column of T but alpha's selects one full DOF: pick the rigid field's value there
        q = t.T @ u
        q[self.pitch_index] = alpha
        return q

    @property
    def total_mass(self) -> float:
        """Mass of the fin [kg] (a unit translation w = 1 through the full mass matrix)."""
        e = np.zeros(self.n_full)
        e[0::3] = 1.0
        return float(e @ (self.mass_full @ e))

    @property
    def rigid_pitch_inertia(self) -> float:
        """Rigid pitch inertia about the hinge line [kg m^2], rotary inertia included."""
        r = self.rigid_field(1.0)
        return float(r @ (self.mass_full @ r))

    @property
    def pitch_dof_diagonal(self) -> float:
        """Diagonal entry of the reduced mass matrix at alpha [kg m^2]."""
        if self.pitch_index is None:
            raise ValueError("pitch_dof_diagonal: the clamped model has no pitch DOF")
        return float(self.mass[self.pitch_index, self.pitch_index])

    def locate(self, points_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Element index (P,) and natural coordinates (P, 2) of each point (x, y) [m].

        Raises ValueError naming the first point that lies on no element.
        """
        pts = np.atleast_2d(np.asarray(points_xy, dtype=float))
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"points_xy must have shape (P, 2), got {np.shape(points_xy)}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("points_xy contains non-finite coordinates")
        xy = self.nodes[self.elements]  # (E, 8, 2)
        lo, hi = xy.min(axis=1), xy.max(axis=1)
        span = float(np.ptp(self.nodes, axis=0).max())
        pad = 1e-9 * span
        cand = np.all((pts[:, None, :] >= lo[None] - pad) & (pts[:, None, :] <= hi[None] + pad),
                      axis=2)  # (P, E) bounding-box candidates
        p_idx, e_idx = np.nonzero(cand)
        s = natural_coordinates(xy[e_idx], pts[p_idx])
        inside = np.all(np.abs(s) <= 1.0 + 1e-9, axis=1)
        element = -np.ones(len(pts), dtype=int)
        natural = np.zeros((len(pts), 2))
        # the first containing element wins (points on shared edges belong to either)
        for p, e, si in zip(p_idx[inside][::-1], e_idx[inside][::-1], s[inside][::-1]):
            element[p] = e
            natural[p] = si
        missing = np.flatnonzero(element < 0)
        if missing.size:
            p = pts[missing[0]]
            raise ValueError(f"point (x={float(p[0])!r}, y={float(p[1])!r}) m lies off the fin planform")
        return element, np.clip(natural, -1.0, 1.0)

    def point_interpolation(self, points_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows that evaluate w, dw/dx, dw/dy at points from the full nodal vector.

        points_xy: (P, 2) [m]. Returns W, Wx, Wy, each dense (P, n_full), so that
        w(points) = W @ u_full [m] and dw/dx = Wx @ u_full [rad]. The slopes are derivatives of
        the element's w interpolation (shape functions of the element containing the point),
        not the interpolated Mindlin rotations. Raises ValueError for a point off the planform.
        """
        element, natural = self.locate(points_xy)
        n, dn = shape_functions(natural)  # (P, 8), (P, 8, 2)
        xy = self.nodes[self.elements[element]]  # (P, 8, 2)
        jac = np.einsum("pia,pib->pab", dn, xy)
        dndx = np.linalg.solve(jac, dn.transpose(0, 2, 1)).transpose(0, 2, 1)  # (P, 8, 2)
        p = len(element)
        cols = 3 * self.elements[element]  # w DOF of each element node
        rows = np.repeat(np.arange(p), 8)
        out = []
        for vals in (n, dndx[..., 0], dndx[..., 1]):
            m = np.zeros((p, self.n_full))
            np.add.at(m, (rows, cols.ravel()), vals.ravel())
            out.append(m)
        return out[0], out[1], out[2]


def build_fin_model(cfg: FinConfig, shear_points: int = 2) -> FinModel:
    """The fin's FE model from its config (pure function).

    cfg: validated FinConfig (planform, thickness, material, mesh, support, hinge). A
    chordwise mesh grading (cfg.mesh.chordwise_grading != 1) grades towards the segment
    support's ends hinge_x -+ segment_half_width, which then lie on element edges.
    shear_points: Gauss points per direction for transverse shear (2: selective, the default;
    3: full integration, only for locking studies). Transverse shear uses material G.
    A config with a ``structure`` section (a Nastran deck) is built by structure/source.py.
    """
    if cfg.structure is not None:
        from flutter_sim.structure.source import structure_fin_model

        return structure_fin_model(cfg)
    check_structure_fits(cfg.mesh.chordwise_elements, cfg.mesh.spanwise_elements)
    sup = cfg.support
    shaft = (sup.hinge_x_m - sup.segment_half_width_m, sup.hinge_x_m + sup.segment_half_width_m)
    mesh = trapezoid_mesh(cfg.planform, cfg.thickness, cfg.mesh.chordwise_elements,
                          cfg.mesh.spanwise_elements, spanwise_grading=cfg.mesh.spanwise_grading,
                          chordwise_grading=cfg.mesh.chordwise_grading,
                          shaft=shaft if sup.kind == "segment" else None)
    mat = cfg.material
    if mat.kind == "isotropic":
        k_full, m_full = assemble_plate(mesh, mat.youngs_modulus_pa, mat.nu, mat.density_kg_m3,
                                        shear_modulus=mat.shear_modulus_pa,
                                        shear_points=shear_points)
    else:
        qbar, cs = plate_constitutive(mat)
        k_full, m_full = assemble_plate(mesh, mat.e1_pa, 0.0, mat.density_kg_m3,
                                        shear_modulus=float(cs[0, 0]), shear_points=shear_points,
                                        in_plane_stiffness=qbar, shear_stiffness=cs)
    t, pitch, carried = support_transform(mesh, sup.kind, sup.hinge_x_m, sup.segment_half_width_m)
    ts = sp.csr_matrix(t)
    k_sp = (ts.T @ k_full @ ts).tocsr()
    m_sp = (ts.T @ m_full @ ts).tocsr()
    k_sp = ((k_sp + k_sp.T) * 0.5).tocsr()
    m_sp = ((m_sp + m_sp.T) * 0.5).tocsr()
    if t.shape[0] > DENSE_DOF_LIMIT:  # large meshes stay sparse: dense would not fit
        return FinModel(
            nodes=mesh.nodes, elements=mesh.elements, thickness_at_nodes=mesh.thickness_at_nodes,
            stiffness_full=k_full, mass_full=m_full, transform=ts, pitch_index=pitch,
            k_alpha=float(cfg.hinge.k_alpha_nm_per_rad), hinge_x=float(sup.hinge_x_m),
            stiffness=k_sp, mass=m_sp, support_kind=sup.kind, support_nodes=carried, mesh=mesh,
            config=cfg, stiffness_sparse=k_sp, mass_sparse=m_sp)
    return FinModel(
        nodes=mesh.nodes, elements=mesh.elements, thickness_at_nodes=mesh.thickness_at_nodes,
        stiffness_full=k_full, mass_full=m_full, transform=t, pitch_index=pitch,
        k_alpha=float(cfg.hinge.k_alpha_nm_per_rad), hinge_x=float(sup.hinge_x_m),
        stiffness=k_sp.toarray(), mass=m_sp.toarray(), support_kind=sup.kind,
        support_nodes=carried, mesh=mesh, config=cfg, stiffness_sparse=k_sp, mass_sparse=m_sp,
    )
