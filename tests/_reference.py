"""Independent high-precision references for the friction element (mpmath, 30 digits).

Nothing here calls qzsfric: the loop is rebuilt from its definition (Jenkins element with the QZS
spring under u = U sin psi) and integrated with mpmath's tanh-sinh quadrature, split at every
point where the integrand is not smooth (stick/slip transitions) and where the spring deflection
crosses zero (near the complex singularities s = +-i a).
"""

from __future__ import annotations

import mpmath as mp

DPS = 30


def _g(s, kv, kh, a, L0):
    return (kv + kh * (1 - L0 / mp.sqrt(s * s + a * a))) * s


def _k(s, kv, kh, a, L0):
    return kv + kh * (1 - L0 * a * a / (s * s + a * a) ** mp.mpf(1.5))


def slip_deflection(kv, kh, a, L0, slip_force):
    """d with g(d) = slip_force, by mpmath bisection-safe root finding (monotone g assumed)."""
    with mp.workdps(DPS + 10):
        kv, kh, a, L0, sf = map(mp.mpf, (kv, kh, a, L0, slip_force))
        hi = (sf + kh * L0) / (kv + kh) + a
        lo = mp.mpf(0)
        for _ in range(400):
            mid = (lo + hi) / 2
            if _g(mid, kv, kh, a, L0) < sf:
                lo = mid
            else:
                hi = mid
        return mp.findroot(lambda s: _g(s, kv, kh, a, L0) - sf, (lo + hi) / 2)


def coefficients(U, kv, kh, a, L0, slip_force):
    """(f_s, f_c) of the steady loop at the current mpmath precision (parameters may be mpf:
    central differences in them give the parameter derivatives)."""
    Uq = mp.mpf(U)
    kvq, khq, aq, L0q = map(mp.mpf, (kv, kh, a, L0))
    if slip_force == float("inf"):
        d = mp.inf
    else:
        d = slip_deflection(kv, kh, a, L0, slip_force)
    if Uq <= d:
        # F = g(U sin psi); f_s = (4/pi) int_0^{pi/2} g sin.
        psi_s0 = []
        f = lambda p: _g(Uq * mp.sin(p), kvq, khq, aq, L0q) * mp.sin(p)  # noqa: E731
        fs = 4 / mp.pi * mp.quad(f, [0] + psi_s0 + [mp.pi / 2])
        return fs, mp.mpf(0)
    sf = mp.mpf(slip_force)
    w0 = Uq - d
    psi1 = mp.pi - mp.asin(1 - 2 * d / Uq)
    psi0 = mp.pi - mp.asin(w0 / Uq)  # s = 0 on the stick arc

    def F(p):
        return _g(Uq * mp.sin(p) - w0, kvq, khq, aq, L0q)

    pts = [mp.pi / 2, psi0, psi1]
    fs = (
        2
        / mp.pi
        * (mp.quad(lambda p: F(p) * mp.sin(p), pts) - sf * mp.quad(mp.sin, [psi1, 3 * mp.pi / 2]))
    )
    fc = (
        2
        / mp.pi
        * (mp.quad(lambda p: F(p) * mp.cos(p), pts) - sf * mp.quad(mp.cos, [psi1, 3 * mp.pi / 2]))
    )
    return fs, fc


def fourier(U, kv, kh, a, L0, slip_force):
    """(f_s, f_c, df_s/dU, df_c/dU) of the steady loop, as mpf, from the defining integrals
    (1/pi) int_0^{2 pi} F(psi) {sin, cos} psi dpsi. Derivatives by high-precision central
    differences of the same integrals (step 1e-12 U at 40+ digits)."""

    def coeffs(U):
        with mp.workdps(DPS + 15):
            return coefficients(U, kv, kh, a, L0, slip_force)

    with mp.workdps(DPS + 15):
        fs, fc = coeffs(U)
        h = mp.mpf(U) * mp.mpf("1e-12")
        fp = coeffs(mp.mpf(U) + h)
        fm = coeffs(mp.mpf(U) - h)
        dfs = (fp[0] - fm[0]) / (2 * h)
        dfc = (fp[1] - fm[1]) / (2 * h)
        return fs, fc, dfs, dfc
