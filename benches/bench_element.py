"""Side-by-side benchmark of the friction element's Fourier coefficients (not a test).

qzsfric (Rust, default method) against the plain alternatives a user would write:
scipy.integrate.quad on the loop's defining integrals, and the paper's eq (22) with
scipy.special.ellipk/ellipe for the fully stuck case. Same amplitudes, same run; medians of
repeated timings, and the accuracy of each against the 30-digit mpmath reference.

    python benches/bench_element.py
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import qzsfric as qf
from scipy import integrate, special

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _reference import fourier as mp_fourier  # noqa: E402

ISO = qf.Isolator.paper()
D = ISO.slip_deflection


def g(s):
    return (ISO.kv + ISO.kh * (1 - ISO.L0 / math.sqrt(s * s + ISO.a**2))) * s


def scipy_quad(U):
    """f_s, f_c by scipy.integrate.quad of the loop (1/pi) int F sin, F cos."""
    if U <= D:
        fs = (
            4
            / math.pi
            * integrate.quad(
                lambda p: g(U * math.sin(p)) * math.sin(p), 0, math.pi / 2, epsabs=0, epsrel=1e-13
            )[0]
        )
        return fs, 0.0
    w0 = U - D
    psi1 = math.pi - math.asin(1 - 2 * D / U)
    sf = ISO.slip_force
    fs = (
        2
        / math.pi
        * (
            integrate.quad(
                lambda p: g(U * math.sin(p) - w0) * math.sin(p),
                math.pi / 2,
                psi1,
                epsabs=0,
                epsrel=1e-13,
            )[0]
            - sf * math.cos(psi1)
        )
    )
    fc = 4 * sf / math.pi * (1 - D / U)
    return fs, fc


def scipy_eq22(U):
    """The paper's eq (22) with scipy's complete elliptic integrals (parameter m = k^2)."""
    r = math.hypot(U, ISO.a)
    m = (U / r) ** 2
    return (ISO.kv + ISO.kh) * U + 4 * ISO.L0 * ISO.kh / (U * math.pi) * (
        ISO.a**2 / r * special.ellipk(m) - r * special.ellipe(m)
    )


def median_time(fn, repeat=7):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def main():
    n = 2000
    U_stuck = np.geomspace(1e-3 * ISO.a, 0.999 * D, n)
    U_slip = np.geomspace(1.001 * D, 10 * ISO.a, n)
    print(f"machine: {sys.platform}, Python {sys.version.split()[0]}, numpy {np.__version__}")
    print(f"{n} amplitudes each, median of 7 runs\n")
    rows = []
    for name, U in [("stuck", U_stuck), ("stick-slip", U_slip)]:
        t_q = median_time(lambda U=U: qf.fourier_coefficients(ISO, U, derivatives=True))
        t_s = median_time(lambda U=U: [scipy_quad(u) for u in U[:200]], repeat=3) * (n / 200)
        rows.append((name, "qzsfric (Rust, f_s f_c + derivatives)", t_q / n))
        rows.append((name, "scipy.integrate.quad (f_s f_c only)", t_s / n))
        if name == "stuck":
            t_e = median_time(lambda U=U: [scipy_eq22(u) for u in U])
            rows.append((name, "eq (22) with scipy.special.ellipk/ellipe", t_e / n))
    for name, what, t in rows:
        print(f"{name:10s} {what:45s} {t * 1e9:12.0f} ns per amplitude")
    base = {r[0]: r[2] for r in rows if r[1].startswith("qzsfric")}
    print()
    for name, what, t in rows:
        if not what.startswith("qzsfric"):
            print(f"{name:10s} qzsfric is {t / base[name]:8.0f} x faster than {what}")

    # accuracy against 30-digit mpmath on a few amplitudes
    print("\nmax relative error of f_s against 30-digit mpmath (12 amplitudes):")
    Us = np.concatenate(
        [np.geomspace(1e-3 * ISO.a, 0.99 * D, 6), np.geomspace(1.01 * D, 10 * ISO.a, 6)]
    )
    ref = np.array(
        [float(mp_fourier(u, ISO.kv, ISO.kh, ISO.a, ISO.L0, ISO.slip_force)[0]) for u in Us]
    )
    ours = qf.fourier_coefficients(ISO, Us)[0]
    quad = np.array([scipy_quad(u)[0] for u in Us])
    eq22 = np.array([scipy_eq22(u) for u in Us[:6]])
    print(f"  qzsfric            {np.max(np.abs(ours / ref - 1)):.1e}")
    print(f"  scipy quad         {np.max(np.abs(quad / ref - 1)):.1e}")
    print(
        f"  eq (22) + scipy    {np.max(np.abs(eq22 / ref[:6] - 1)):.1e}"
        "  (stuck only; cancels at small U)"
    )


if __name__ == "__main__":
    main()
