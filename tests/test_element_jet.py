"""The element's analytic parameter derivatives (what the design sensitivities are built on)
against central differences of 30-digit mpmath quadratures of the defining integrals
(``_reference.coefficients``, which does not call qzsfric).

Checked: d/dp of (f_s, f_c) and of (df_s/dU, df_c/dU) for p = kv, kh, a, L0, slip_force, and
d2/dU2 of (f_s, f_c), at stuck points, on the stuck side of the kink U = d, just above the kink,
in stick-slip and on the plateau U >> d (where f_c tends to 4 slip_force / pi), for a design
slightly stiffer than exact QZS and at exact QZS itself (mpmath does not mind the bistable side
of a perturbation that the element refuses).
"""

from __future__ import annotations

import mpmath as mp
import pytest
import qzsfric as qf
from _reference import coefficients
from qzsfric import _core

NAMES = ("kv", "kh", "a", "L0", "slip_force")
# steps: 1e-9 relative at 36 digits. The mixed difference
# [c(U+h, p+k) - c(U-h, p+k) - c(U+h, p-k) + c(U-h, p-k)] / (4hk) has truncation
# O(h^2 + k^2) = 1e-18 relative, times (U / (U - d))^2 = 1e4 at U = 1.01 d (measured there:
# 7e-11 with steps of 1e-8, 7e-13 with 1e-9), and rounding 1e-36 / 1e-18 = 1e-18; the same
# points give d/dp (f_s, f_c) to O(h^2 + k^2) as well.
REL = mp.mpf("1e-9")
DPS = 36


def _reference_jet(iso: qf.Isolator, U: float, stuck: bool):
    p0 = [mp.mpf(getattr(iso, n)) for n in NAMES]
    if stuck:
        p0[4] = mp.inf

    def c(u, p):
        return coefficients(u, *p)

    Uq = mp.mpf(U)
    h = REL * Uq
    out = {}
    with mp.workdps(DPS):
        cu = [c(Uq + s * h, p0) for s in (-1, 0, 1)]
        out["d2fs"] = (cu[0][0] - 2 * cu[1][0] + cu[2][0]) / h**2
        out["d2fc"] = (cu[0][1] - 2 * cu[1][1] + cu[2][1]) / h**2
        for j, name in enumerate(NAMES):
            if stuck and name == "slip_force":
                continue
            k = REL * p0[j]
            v = {}
            for sp in (-1, 1):
                p = list(p0)
                p[j] = p0[j] + sp * k
                for su in (-1, 1):
                    v[sp, su] = c(Uq + su * h, p)
            for i, key in ((0, "fs"), (1, "fc")):
                out[f"{key}_{name}"] = (v[1, 1][i] + v[1, -1][i] - v[-1, 1][i] - v[-1, -1][i]) / (
                    4 * k
                )
                out[f"d{key}_{name}"] = (v[1, 1][i] - v[1, -1][i] - v[-1, 1][i] + v[-1, -1][i]) / (
                    4 * h * k
                )
    return out, cu[1]


CASES = [
    # (design, U / d, stuck side)
    ("near_qzs", 0.5, False),
    ("near_qzs", 1.0, True),
    ("near_qzs", 1.01, False),
    ("near_qzs", 2.5, False),
    ("near_qzs", 30.0, False),
    ("exact_qzs", 0.2, False),
    ("exact_qzs", 1.5, False),
]


@pytest.mark.parametrize(("design", "ratio", "stuck"), CASES)
def test_jet_against_mpmath_central_differences(design, ratio, stuck):
    """Every derivative to 1e-11 of its natural scale (|f|/|p| for d/dp f, |f'|/|p| for
    d/dp f', |f'|/U for f''; f = max(|f_s|, |f_c|), f' likewise). Measured: 7.4e-13 at
    U = 1.01 d (the mpmath differences' truncation, see REL), <= 1e-14 elsewhere (the
    element's quadrature is accurate to ~1e-15); a margin of 10 over the largest."""
    iso = qf.Isolator.paper()
    if design == "near_qzs":
        iso = iso.replace(kh=1.975e4)
    d = _core.slip_deflection(iso)
    U = ratio * d
    vals, fs_p, fc_p, dfs_p, dfc_p = _core.fourier_jet(iso, U, stuck)
    fs, fc, dfs, dfc, d2fs, d2fc = vals
    ref, c0 = _reference_jet(iso, U, stuck)
    # the values themselves (a sanity check of the reference's side of the kink)
    assert fs == pytest.approx(float(c0[0]), rel=1e-12)
    assert fc == pytest.approx(float(c0[1]), rel=1e-12, abs=1e-12 * abs(fs))
    fscale = max(abs(fs), abs(fc))
    kscale = max(abs(dfs), abs(dfc), 1e-3 * iso.kv)
    worst = 0.0
    got = {"d2fs": d2fs, "d2fc": d2fc}
    for j, name in enumerate(NAMES):
        got[f"fs_{name}"] = fs_p[j]
        got[f"fc_{name}"] = fc_p[j]
        got[f"dfs_{name}"] = dfs_p[j]
        got[f"dfc_{name}"] = dfc_p[j]
    for key, r in ref.items():
        name = key.split("_", 1)[1] if "_" in key else None
        p = abs(getattr(iso, name)) if name else None
        if key.startswith("d2"):
            scale = kscale / U
        elif key.startswith("d"):
            scale = kscale / p
        else:
            scale = fscale / p
        err = abs(got[key] - float(r)) / max(scale, abs(float(r)))
        worst = max(worst, err)
        assert err < 1e-11, (key, got[key], float(r))
    assert len(ref) >= 18
    print(f"{design} U/d={ratio} stuck={stuck}: worst {worst:.1e}")
