"""Hill's method for single-harmonic solutions (paper eqs 31-36; see errata item 12).

``(J + lambda D1 + lambda^2 D2) phi = 0`` with ``J = dR/d(Xs, Xc)``,
``D1 = [[c, -2 omega m], [2 omega m, c]]``, ``D2 = m I``; its determinant is the quartic
``m^2 l^4 + 2 c m l^3 + (4 m^2 w^2 + m (a11 + a22) + c^2) l^2``
``+ (2 w m (a21 - a12) + c (a11 + a22)) l + det J``. The Floquet exponents are the two roots
with the smallest |Im|; stable iff both have negative real part. Fully stuck points with
c = 0 have Re = 0 exactly: marginal.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from .isolator import Isolator

__all__ = ["MARGINAL_TOL", "floquet_exponents", "hill_quartic"]

#: |Re lambda| / omega at or below which a point is reported marginal (quartic roots are
#: accurate to ~1e-15 for simple roots, ~1e-8 at double roots).
MARGINAL_TOL = 1e-9


def hill_quartic(iso: Isolator, omega: float, jacobian: ArrayLike) -> NDArray[np.float64]:
    """Coefficients (highest power first) of the Hill quartic in lambda [1/s]."""
    a = np.asarray(jacobian, dtype=float)[:2, :2]
    m, c, w = iso.m, iso.c, float(omega)
    tr = a[0, 0] + a[1, 1]
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    return np.array(
        [
            m * m,
            2 * c * m,
            4 * m * m * w * w + m * tr + c * c,
            2 * w * m * (a[1, 0] - a[0, 1]) + c * tr,
            det,
        ]
    )


def floquet_exponents(
    iso: Isolator, omega: float, jacobian: ArrayLike
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """Floquet exponents [1/s] (two, largest real part first) and all four quartic roots.

    ``jacobian`` is dR/d(Xs, Xc) [N/m] (2x2, or the 2x3 harmonic-balance Jacobian)."""
    w = float(omega)
    if not (np.isfinite(w) and w > 0):
        raise ValueError(f"omega = {omega!r} is invalid: allowed range is 0 < omega < inf [rad/s]")
    a = np.asarray(jacobian, dtype=float)
    if a.shape not in ((2, 2), (2, 3)) or not np.isfinite(a).all():
        raise ValueError(f"jacobian must be a finite 2x2 or 2x3 array, got shape {a.shape}")
    ex, roots = _core.floquet_exponents(iso.m, iso.c, w, [[a[0, 0], a[0, 1]], [a[1, 0], a[1, 1]]])
    return (np.array([complex(*z) for z in ex]), np.array([complex(*z) for z in roots]))
