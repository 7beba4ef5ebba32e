"""Constitutive matrices of the plate: isotropic, or an orthotropic lamina at an angle.

Plane stress of an orthotropic lamina in its material axes (1 along the fibres), Jones,
*Mechanics of Composite Materials* (2nd ed., 1999), Eqs. 2.61-2.62:
    Q11 = E1 / (1 - nu12 nu21), Q22 = E2 / (1 - nu12 nu21), Q12 = nu12 E2 / (1 - nu12 nu21),
    Q66 = G12, with nu21 = nu12 E2 / E1,
rotated to the planform axes (1-axis at angle theta from +x towards +y) as Qbar = T^-1 Q T^-T
(Jones Eq. 2.84), in the engineering-strain order [eps_x, eps_y, gamma_xy] that matches the
plate curvatures [theta_x,x, theta_y,y, theta_x,y + theta_y,x] (structure/plate.py).
Transverse shear: C_s = R diag(G13, G23) R^T, R the rotation from material to planform axes,
acting on [gamma_xz, gamma_yz].
"""

from __future__ import annotations

import math

import numpy as np

from flutter_sim.config import Material

__all__ = ["lamina_stiffness", "rotate_plane_stiffness", "transverse_shear_stiffness",
           "plate_constitutive"]


def lamina_stiffness(e1: float, e2: float, g12: float, nu12: float, angle_rad: float = 0.0
                     ) -> np.ndarray:
    """Qbar (3, 3) [Pa]: plane-stress stiffness of the lamina in planform axes."""
    nu21 = nu12 * e2 / e1
    den = 1.0 - nu12 * nu21
    if not den > 0.0:
        raise ValueError(f"lamina: 1 - nu12 nu21 = {den!r} must be > 0")
    q11, q22, q12, q66 = e1 / den, e2 / den, nu12 * e2 / den, g12
    q = np.array([[q11, q12, 0.0], [q12, q22, 0.0], [0.0, 0.0, q66]])
    return rotate_plane_stiffness(q, angle_rad)


def rotate_plane_stiffness(q: np.ndarray, angle_rad: float) -> np.ndarray:
    """Qbar (3, 3) [Pa] in planform axes of a plane-stress stiffness q (3, 3) given in material
    axes whose 1-axis lies at angle_rad from +x towards +y (Jones Eq. 2.84)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    c2, s2, cs = c * c, s * s, c * s
    # stress transformation T (Jones Eq. 2.77) and Reuter's matrix for engineering shear
    t = np.array([[c2, s2, 2 * cs], [s2, c2, -2 * cs], [-cs, cs, c2 - s2]])
    r = np.diag([1.0, 1.0, 2.0])
    q = np.asarray(q, dtype=float)
    ti = np.linalg.inv(t)
    qbar = ti @ q @ r @ t @ np.linalg.inv(r)
    return 0.5 * (qbar + qbar.T)


def transverse_shear_stiffness(g13: float, g23: float, angle_rad: float = 0.0) -> np.ndarray:
    """C_s (2, 2) [Pa] on [gamma_xz, gamma_yz]: R diag(G13, G23) R^T."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    rot = np.array([[c, -s], [s, c]])
    return rot @ np.diag([g13, g23]) @ rot.T


def plate_constitutive(material: Material) -> tuple[np.ndarray, np.ndarray]:
    """(Qbar (3, 3), C_s (2, 2)) [Pa] of a config.Material of kind orthotropic."""
    if material.kind != "orthotropic":
        raise ValueError(f"plate_constitutive: material.kind {material.kind!r} is not orthotropic")
    a = math.radians(material.axis_angle_deg)
    g13 = material.g13_pa if material.g13_pa is not None else material.g12_pa
    g23 = material.g23_pa if material.g23_pa is not None else material.g12_pa
    return (lamina_stiffness(material.e1_pa, material.e2_pa, material.g12_pa, material.nu12, a),
            transverse_shear_stiffness(g13, g23, a))
