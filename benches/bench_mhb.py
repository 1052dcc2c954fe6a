"""Benchmark (not a test): the linear-spring Jenkins oscillator at H = 7, qzsfric vs pyHarm.

System: m = 1 kg, kv = 2e4 N/m in series with a Coulomb slider (slip force 10 N), viscous damping
zeta = 0.015, base amplitude Z = 2 mm, omega / omega_n in [0.5, 2] (kh = 0: the QZS spring
reduces to the linear spring, the only friction element pyHarm has). Solved in relative
coordinates, ``m u'' + c u' + F_jenkins(u) = m omega^2 Z sin(omega t)``.

* qzsfric: ``qf.frf(iso, Z, omega=..., harmonics=7)`` (odd orders 1..7, AFT with N = 128 samples,
  Hill stability per point, special points refined); also timed with the full set 0..7 and
  without Hill (pyHarm computes no stability).
* pyHarm (``pip install pyHarm-os``, not a project dependency): nh = 7 (orders 0..7), its Jenkins
  element (sample-level return mapping, three passes), scipy root, arc-length continuation,
  adimensionalised (lc = Z, wc = omega_n). Its harmonic-0 column is singular in stick-slip (the
  free slider offset), so a spring of 1e-6 kv to ground is added (changes T by ~1e-6 relative).
  Run at several nti (time samples per period), since its AFT error falls only like nti^-2.

Accuracy: both are compared against the same H = 7 curve converged in the samples (qzsfric
with N = 4096, AFT error ~1e-11), evaluated EXACTLY at each pyHarm / qzsfric frequency by Newton,
so the numbers measure the AFT/solver error at equal harmonic truncation. "Same accuracy"
pairs the qzsfric run with the cheapest pyHarm run whose error is no larger (or pyHarm's most
accurate run if none is). Peaks: refined local maximum of T_rel (qzsfric), parabola through the
three highest points (pyHarm).

Times are medians of --repeat calls (pyHarm: of repeat // 2). The ratios use the like-for-like
qzsfric run: orders 0..7 (pyHarm's nh = 7 set) without Hill stability (pyHarm has none).

Run: python benches/bench_mhb.py [--repeat N] [--nti 128,512,2048]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
import qzsfric as qf
from qzsfric.mhb import mhb_residual

M, KV, SF, ZETA = 1.0, 2e4, 10.0, 0.015
Z = 2e-3
ISO = qf.Isolator(m=M, kv=KV, kh=0.0, a=0.08, L0=0.16, slip_force=SF, zeta=ZETA)
WN = ISO.omega_n
WINDOW = (0.5 * WN, 2.0 * WN)
H = 7
# the step control before the accuracy control (denser points), for comparison
ANGLE = qf.ContinuationOptions(step_control="angle")


def median_of(f, repeat):
    """Median wall time of ``repeat`` calls (and the last result)."""
    ts, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


class Reference:
    """The H = 7 (odd) curve converged in the samples, solvable at any omega by Newton."""

    def __init__(self, samples=4096):
        self.samples = samples
        self.curve = qf.frf(ISO, Z, omega=WINDOW, harmonics=H, samples=samples, stability=False)
        o = np.argsort(self.curve.omega)
        self.w, self.q = self.curve.omega[o], self.curve.coefficients[o]

    def t_rel(self, w):
        q = np.array([np.interp(w, self.w, self.q[:, j]) for j in range(self.q.shape[1])])
        for _ in range(50):
            r, j, _ = mhb_residual(ISO, Z, q, w, H, samples=self.samples)
            dq = np.linalg.solve(j[:, :-1], -r)
            q = q + dq
            if np.abs(dq).max() < 1e-14 * Z:
                break
        return math.hypot(q[0] - Z, q[1]) / Z


def pyharm_run(nh, nti, ds=0.02):
    import pyHarm

    c = 2 * ZETA * math.sqrt(KV * M)
    one = {"connect": {"sub": [0]}, "dirs": [0]}
    d = {
        "system": {
            "type": "Base",
            "nh": nh,
            "nti": nti,
            "adim": {"status": True, "lc": Z, "wc": WN},
        },
        "substructures": {"sub": {"type": "onlydofs", "nnodes": 1, "ndofs": 1}},
        "connectors": {
            "mass": {"type": "GOElement", **one, "dto": 2, "xo": 1, "k": M},
            "eps": {"type": "LinearSpring", **one, "k": 1e-6 * KV},
            "damp": {"type": "LinearDamper", **one, "k": c},
            "jenkins": {"type": "Jenkins", **one, "mu": 1.0, "N0": SF, "k": KV},
            # GOForcing: R -= omega^dto nabla^dto amp (sin); nabla^2 = -1 on order 1
            "base": {
                "type": "GOForcing",
                **one,
                "dto": 2,
                "ho": 1,
                "phi": math.pi / 2,
                "amp": -M * Z,
            },
        },
        "analysis": {
            "FRF": {
                "study": "frf",
                "puls_inf": WINDOW[0],
                "puls_sup": WINDOW[1],
                "ds0": ds,
                "ds_max": ds,
                "verbose": False,
            }
        },
    }
    m = pyHarm.Maestro(d)
    m.operate()
    x = np.array([s.x for s in m.nls["FRF"].SolList if s.flag_accepted])
    w = x[:, -1] * WN
    t_rel = np.hypot(x[:, 1], x[:, 2])  # adim: coefficients over lc = Z
    return w, t_rel


def parabola_peak(w, y):
    i = int(np.clip(np.argmax(y), 1, len(y) - 2))
    a, b, c = np.polyfit(w[i - 1 : i + 2], y[i - 1 : i + 2], 2)
    wp = -b / (2 * a)
    return wp, np.polyval([a, b, c], wp)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--nti", default="128,512,2048")
    args = ap.parse_args()
    ref = Reference()

    def ours(**kw):
        return qf.frf(ISO, Z, omega=WINDOW, harmonics=H, **kw)

    rows = []
    for name, kw in [
        ("qzsfric odd 1..7, Hill", {}),
        ("qzsfric odd 1..7, no Hill", {"stability": False}),
        ("qzsfric full 0..7, Hill", {"full_harmonics": True}),
        # like for like with pyHarm nh = 7: orders 0..7, no stability
        ("qzsfric full 0..7, no Hill", {"full_harmonics": True, "stability": False}),
        ("qzsfric odd 1..7, Hill, angle", {"options": ANGLE}),
    ]:
        ours(**kw)  # warm-up
        t, r = median_of(lambda kw=kw: ours(**kw), args.repeat)
        err = max(abs(tr / ref.t_rel(w) - 1) for w, tr in zip(r.omega, r.T_rel, strict=True))
        pk = r.peak("rel")
        rows.append((name, t, len(r.omega), err, pk.Omega, pk.T_rel))
    print(
        f"reference (N = {ref.samples}) peak T_rel: "
        f"Omega = {ref.curve.peak('rel').Omega:.7f}, T_rel = {ref.curve.peak('rel').T_rel:.7f}"
    )
    try:
        import pyHarm  # noqa: F401
    except Exception as exc:  # pragma: no cover - depends on the environment
        print(f"pyHarm not available ({exc!r}): pip install pyHarm-os to compare; skipped")
        pyharm_ok = False
    else:
        pyharm_ok = True
    if pyharm_ok:
        try:
            t0 = time.perf_counter()
            pyharm_run(H, 128)
            t_jit = time.perf_counter() - t0
            print(f"pyHarm first run (numba/jax compilation + run): {t_jit:.2f} s")
            for nti in [int(v) for v in args.nti.split(",")]:
                t, (w, tr) = median_of(lambda nti=nti: pyharm_run(H, nti), max(1, args.repeat // 2))
                err = max(abs(y / ref.t_rel(x) - 1) for x, y in zip(w, tr, strict=True))
                wp, yp = parabola_peak(w, tr)
                rows.append((f"pyHarm nh=7 nti={nti}", t, len(w), err, wp / WN, yp))
        except Exception as exc:  # pragma: no cover
            print(f"pyHarm failed to run ({exc!r}); skipped")
    print(
        f"\n{'run':32s} {'median time':>11s} {'points':>7s} {'max rel err T_rel':>18s} "
        f"{'peak Omega':>11s} {'peak T_rel':>11s}"
    )
    for name, t, n, err, po, pt in rows:
        print(f"{name:32s} {t * 1e3:9.1f} ms {n:7d} {err:18.2e} {po:11.6f} {pt:11.6f}")
    # the ratios compare like with like: the same harmonic orders 0..7 as pyHarm's nh = 7, and
    # no stability (pyHarm computes none)
    base = rows[3]
    ph = [r for r in rows if r[0].startswith("pyHarm")]
    if ph:
        same = [r for r in ph if r[3] <= base[3]]
        pick = min(same, key=lambda r: r[1]) if same else min(ph, key=lambda r: r[3])
        print(
            f"\nsame accuracy: {pick[0]} (err {pick[3]:.1e}) vs {base[0]} (err {base[3]:.1e}): "
            f"{pick[1] / base[1]:.0f}x faster"
            + ("" if same else " (pyHarm never reached qzsfric's accuracy; its best run)")
        )
        fastest = min(ph, key=lambda r: r[1])
        print(
            f"fastest pyHarm run at any accuracy ({fastest[0]}, err {fastest[3]:.1e}): "
            f"{fastest[1] / base[1]:.0f}x"
        )


if __name__ == "__main__":
    main()
