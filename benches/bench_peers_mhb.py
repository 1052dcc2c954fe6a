"""Benchmark (not a test): multi-harmonic FRFs at H = 7, qzsfric against pyHarm, side by side.

Cases (Table 1 isolator otherwise; relative coordinates m u'' + c u' + F(u) = m w^2 Z sin wt):

* ``jenkins-2mm`` / ``jenkins-0.8mm``: the linear-spring Jenkins element (kh = 0: kv = 2e4 N/m in
  series with a 10 N slider), Z = 2 mm and 0.8 mm, omega / omega_n in [0.5, 2].
* ``qzs``: the QZS spring g(s) without friction, Z = 0.055 a, omega / omega_n in [0.05, 1].

qzsfric: ``qf.frf(iso, Z, omega=..., harmonics=7)`` (odd orders 1..7, default samples, Hill
stability per point, the default accuracy step control), also without Hill, and with the older
angle step control (``ContinuationOptions(step_control="angle")``).

pyHarm (``pip install pyHarm-os``; not a project dependency): odd harmonics [1, 3, 5, 7] without
the mean, nti = 512 time samples, arc-length corrector with the "acceptance" step sizer,
non-dimensionalised (lc, wc = omega_n); its built-in ``Jenkins`` connector (spring kv in series
with the slider; ds0 = 1e-2, ds_max = 5e-2, ds_min = 1e-7, lc = 1e-3 m) and a ``GOForcing`` base
load m w^2 Z (dto = 2); for the QZS case a user AFT element for g(s) registered with
``pyHarm_plugin`` (pyHarm's documented extension path; ds0 = 5e-2, ds_max = 0.1, lc = 1e-2 m).
Also run at a finer setting (nti = 2048, half the steps) to see what matching qzsfric's accuracy
costs.

Accuracy, for every tool against the same reference: the H = 7 (odd) balance converged in the
samples (qzsfric with 4096 samples per period, AFT error ~1e-11 of kv Z), solved by Newton EXACTLY
at every frequency a tool reports, from qzsfric's own solution there, for pyHarm from the nearest
point of a dense reference curve (max relative error of T_rel over the curve: the AFT/solver
error at equal truncation), and its peak (Jenkins: max T_rel, golden section on the reference) or
fold (QZS: the jump-down frequency, the largest omega of the resonance branch). The peak of a
pyHarm curve is the parabola through its three highest points (it refines none); qzsfric refines
its special points.

Timings: medians of alternated repeats in one run (a shared 2-vCPU machine: read the ratios).

Run: python benches/bench_peers_mhb.py [--repeat 3] [--qf-inner 5]
     [--cases jenkins-2mm,jenkins-0.8mm,qzs]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
import warnings

import numpy as np
import qzsfric as qf
from qzsfric.mhb import mhb_residual

H = 7
PAPER = qf.Isolator.paper()
# the step control before the accuracy control (denser points), for comparison
ANGLE = qf.ContinuationOptions(step_control="angle")


def case(name: str):
    if name.startswith("jenkins"):
        z = float(name.split("-")[1].removesuffix("mm")) * 1e-3
        iso = PAPER.replace(kh=0.0)
        wn = iso.omega_n
        return dict(iso=iso, Z=z, window=(0.5 * wn, 2.0 * wn), lc=1e-3, ds0=1e-2, ds_max=5e-2)
    if name == "qzs":
        iso = PAPER.without_friction()
        wn = iso.omega_n
        return dict(
            iso=iso, Z=0.055 * iso.a, window=(0.05 * wn, 1.0 * wn), lc=1e-2, ds0=5e-2, ds_max=0.1
        )
    raise SystemExit(f"unknown case {name!r}")


class Reference:
    """The H = 7 (odd) balance converged in the samples, solvable at any omega by Newton."""

    def __init__(self, c, samples=4096):
        self.c, self.samples = c, samples
        # dense (the angle step control with a small cap): the branch matching of t_rel picks
        # the nearest reference point, which must lie on the right branch near the folds
        self.curve = qf.frf(
            c["iso"], c["Z"], omega=c["window"], harmonics=H, samples=samples, stability=False,
            options=qf.ContinuationOptions(step_control="angle", ds_max=0.02),
        )  # fmt: skip
        self.w, self.q = self.curve.omega, self.curve.coefficients

    def solve(self, w, q0=None):
        iso, z = self.c["iso"], self.c["Z"]
        if q0 is None:
            # nearest reference point in omega and response (branches overlap near folds)
            i = int(np.argmin(np.abs(self.w - w)))
            q0 = self.q[i]
        q = np.array(q0, dtype=float)
        for _ in range(60):
            r, j, _ = mhb_residual(iso, z, q, w, H, samples=self.samples)
            dq = np.linalg.solve(j[:, :-1], -r)
            q = q + dq
            if np.abs(dq).max() < 1e-14 * z:
                break
        return q

    def t_rel(self, w, t_guess):
        """T_rel of the reference solution at omega = w on the branch nearest t_guess."""
        z = self.c["Z"]
        tr_ref = np.hypot(self.q[:, 0] - z, self.q[:, 1]) / z
        cand = np.argsort(np.abs(self.w - w) / np.ptp(self.w) + np.abs(tr_ref - t_guess) / 50.0)
        q = self.solve(w, self.q[cand[0]])
        return math.hypot(q[0] - z, q[1]) / z

    def peak(self):
        z = self.c["Z"]
        tr = np.hypot(self.q[:, 0] - z, self.q[:, 1]) / z
        i = int(np.argmax(tr))
        lo, hi = self.w[max(i - 2, 0)], self.w[min(i + 2, len(self.w) - 1)]
        lo, hi = min(lo, hi), max(lo, hi)
        g = (math.sqrt(5) - 1) / 2
        q0 = self.q[i]

        def f(w):
            q = self.solve(w, q0)
            return -math.hypot(q[0] - z, q[1]) / z

        a, b = lo, hi
        x1, x2 = b - g * (b - a), a + g * (b - a)
        f1, f2 = f(x1), f(x2)
        while b - a > 1e-10 * b:
            if f1 < f2:
                b, x2, f2 = x2, x1, f1
                x1 = b - g * (b - a)
                f1 = f(x1)
            else:
                a, x1, f1 = x1, x2, f2
                x2 = a + g * (b - a)
                f2 = f(x2)
        w = 0.5 * (a + b)
        return w, -f(w)


def pyharm_run(c, nti, ds_scale=1.0):
    import pyHarm
    from pyHarm.BaseUtilFuncs import pyHarm_plugin

    iso, z = c["iso"], c["Z"]
    wn = iso.omega_n
    one = {"connect": {"sub": [0]}, "dirs": [0]}
    conn = {
        "mass": {"type": "GOElement", **one, "dto": 2, "xo": 1, "k": iso.m},
        "damp": {"type": "LinearDamper", **one, "k": iso.c},
        # GOForcing: R -= omega^dto nabla^dto amp (sin); nabla^2 = -1 on order 1
        "base": {
            "type": "GOForcing",
            **one,
            "dto": 2,
            "ho": 1,
            "phi": math.pi / 2,
            "amp": -iso.m * z,
        },
    }
    if iso.slip_force < math.inf:
        conn["jenkins"] = {"type": "Jenkins", **one, "mu": 1.0, "N0": iso.slip_force, "k": iso.kv}
    else:
        pyHarm_plugin(qzs_element_class())
        conn["qzs"] = {
            "type": "QZSSpring",
            **one,
            "kv": iso.kv,
            "kh": iso.kh,
            "a": iso.a,
            "L0": iso.L0,
        }
    d = {
        "system": {
            "type": "Base",
            "nh": [1, 3, 5, 7],
            "nti": nti,
            "adim": {"status": True, "lc": c["lc"], "wc": wn},
        },
        "substructures": {"sub": {"type": "onlydofs", "nnodes": 1, "ndofs": 1}},
        "connectors": conn,
        "analysis": {
            "FRF": {
                "study": "frf",
                "puls_inf": c["window"][0],
                "puls_sup": c["window"][1],
                "corrector": "arc_length",
                "stepsizer": "acceptance",
                "ds0": c["ds0"] * ds_scale,
                "ds_max": c["ds_max"] * ds_scale,
                "ds_min": 1e-7,
                "verbose": False,
            }
        },
    }
    m = pyHarm.Maestro(d)
    m.operate()
    x = np.array([s.x for s in m.nls["FRF"].SolList if s.flag_accepted])
    # unknowns: [c1, s1, c3, s3, ..., omega / wc], displacements over lc
    w = x[:, -1] * wn
    t_rel = np.hypot(x[:, 0], x[:, 1]) * c["lc"] / z
    return w, t_rel


_QZS_CLASS = None


def qzs_element_class():
    """A pyHarm node-to-node AFT element for the QZS spring force g(s), written like pyHarm's
    own polynomial element (GeneralOrderElement with dto = 0): displacements to time samples by
    its DFT operator, g and g' per sample, back by its inverse."""
    global _QZS_CLASS
    if _QZS_CLASS is not None:
        return _QZS_CLASS
    from numba import njit
    from pyHarm.Elements.NodeToNodeElements.GeneralOrderElement import GeneralOrderElement

    @njit(cache=True)
    def residual(x, pdir, ps, pm, kv, kh, a, l0, lc, dft, dtf):
        r = np.zeros((len(x),))
        for k in range(pdir.shape[0]):
            p = pdir[k, :, :] @ (ps - pm)
            s = lc * ((p @ x) @ dft)
            f = (kv + kh * (1.0 - l0 / np.sqrt(s * s + a * a))) * s
            r += p.T @ (f @ dtf)
        return r

    @njit(cache=True)
    def jacobian(x, pdir, ps, pm, kv, kh, a, l0, lc, dft, dtf):
        j = np.zeros((len(x), len(x)))
        for k in range(pdir.shape[0]):
            p = pdir[k, :, :] @ (ps - pm)
            s = lc * ((p @ x) @ dft)
            r = np.sqrt(s * s + a * a)
            kt = kv + kh * (1.0 - l0 * a * a / (r * r * r))
            j += p.T @ (dft @ ((lc * kt).reshape(-1, 1) * dtf)).T @ p
        return j

    class QZSSpring(GeneralOrderElement):
        """g(s) = (kv + kh (1 - L0 / sqrt(s^2 + a^2))) s in SI units, s = lc * x."""

        factory_keyword: str = "QZSSpring"

        def __post_init__(self):
            self.dto, self.xo, self.k = 0, 3, 1.0
            self.kv, self.kh = self.data["kv"], self.data["kh"]
            self.a, self.l0 = self.data["a"], self.data["L0"]
            self.lc = 1.0
            self.nabo = np.linalg.matrix_power(self.nabla, 0)
            self.flag_elemtype = -1

        def adim(self, lc, wc):
            self.lc = lc
            self.flag_adim = True

        def _evalResidual(self, x, om):
            return residual(
                x, self.Pdir, self.Pslave, self.Pmaster, self.kv, self.kh, self.a, self.l0,
                self.lc, self.D["ft"], self.D["tf"],
            )  # fmt: skip

        def _evalJacobian(self, x, om):
            j = jacobian(
                x, self.Pdir, self.Pslave, self.Pmaster, self.kv, self.kh, self.a, self.l0,
                self.lc, self.D["ft"], self.D["tf"],
            )  # fmt: skip
            return j, np.zeros(len(x))

    _QZS_CLASS = QZSSpring
    return QZSSpring


def parabola_peak(w, y):
    i = int(np.clip(np.argmax(y), 1, len(y) - 2))
    a, b, c = np.polyfit(w[i - 1 : i + 2], y[i - 1 : i + 2], 2)
    wp = -b / (2 * a)
    return wp, float(np.polyval([a, b, c], wp))


def fold_of(w, y):
    """The largest omega of the resonance branch (the jump-down fold): the parabola
    omega(arc index) through the three points around the largest omega among those with T_rel
    above the median."""
    big = y > np.median(y)
    idx = np.flatnonzero(big)
    i = idx[np.argmax(w[idx])]
    i = int(np.clip(i, 1, len(w) - 2))
    a, b, c = np.polyfit([-1.0, 0.0, 1.0], w[i - 1 : i + 2], 2)
    return float(c - b * b / (4 * a)) if a < 0 else float(w[i])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cases", default="jenkins-2mm,jenkins-0.8mm,qzs")
    ap.add_argument("--fine", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--qf-inner", type=int, default=5, help="qzsfric calls per round")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    print(f"cpus: {os.cpu_count()}, load average: {os.getloadavg()}")
    for name in args.cases.split(","):
        c = case(name)
        iso, z = c["iso"], c["Z"]
        wn = iso.omega_n
        ref = Reference(c)
        is_qzs = iso.slip_force == math.inf
        if is_qzs:
            ref_key = max(ref.curve.folds) if len(ref.curve.folds) else float("nan")
            ref_val = float("nan")
        else:
            ref_key, ref_val = ref.peak()

        runs = {
            "qzsfric H=7 odd, Hill": lambda iso=iso, z=z, c=c: qf.frf(
                iso, z, omega=c["window"], harmonics=H
            ),
            "qzsfric H=7 odd, no Hill": lambda iso=iso, z=z, c=c: qf.frf(
                iso, z, omega=c["window"], harmonics=H, stability=False
            ),
            "qzsfric Hill, angle ctrl": lambda iso=iso, z=z, c=c: qf.frf(
                iso, z, omega=c["window"], harmonics=H, options=ANGLE
            ),
            "pyHarm nti=512": lambda c=c: pyharm_run(c, 512),
        }
        if args.fine:
            runs["pyHarm nti=2048, ds/2"] = lambda c=c: pyharm_run(c, 2048, 0.5)
        for k, f in runs.items():  # warm-up (numba compilation; the fine run compiles nothing)
            if not k.startswith("pyHarm nti=2048"):
                f()
        times = {k: [] for k in runs}
        outs = {}
        for _ in range(args.repeat):
            for k, f in runs.items():
                # the cheap qzsfric runs several times per round (medians of more samples)
                for _ in range(args.qf_inner if k.startswith("qzsfric") else 1):
                    t0 = time.perf_counter()
                    outs[k] = f()
                    times[k].append(time.perf_counter() - t0)
        print(f"\n== {name}: Z = {z:g} m, omega/omega_n in "
              f"[{c['window'][0] / wn:g}, {c['window'][1] / wn:g}] ==")  # fmt: skip
        if is_qzs:
            print(f"reference (N = {ref.samples}) jump-down fold: Omega = {ref_key / wn:.8f}")
        else:
            print(
                f"reference (N = {ref.samples}) peak: Omega = {ref_key / wn:.8f}, "
                f"T_rel = {ref_val:.8f}"
            )
        rows = []
        for k, out in outs.items():
            if k.startswith("qzsfric"):
                w, tr = out.omega, out.T_rel
                if is_qzs:
                    key = max(out.folds) if len(out.folds) else float("nan")
                    val = float("nan")
                else:
                    pk = out.peak("rel")
                    key, val = pk.Omega * wn, pk.T_rel
            else:
                w, tr = out
                if is_qzs:
                    key, val = fold_of(w, tr), float("nan")
                else:
                    key, val = parabola_peak(w, tr)
            if k.startswith("qzsfric"):
                # Newton from the tool's own solution (no branch matching near the folds)
                zz = c["Z"]
                err = max(
                    abs(y / math.hypot(q[0] - zz, q[1]) * zz - 1)
                    for q, y in (
                        (ref.solve(x, q0), y)
                        for x, y, q0 in zip(w, tr, out.coefficients, strict=True)
                    )
                )
            else:
                err = max(abs(y / ref.t_rel(x, y) - 1) for x, y in zip(w, tr, strict=True))
            rows.append((k, statistics.median(times[k]), len(w), err, key, val))
        base = rows[0][1]
        print(
            f"{'run':26s} {'median':>9s} {'ratio':>7s} {'points':>6s} {'max rel err T_rel':>17s} "
            f"{'d Omega (peak/fold)':>19s} {'d T_rel peak':>12s}"
        )
        for k, t, n, err, key, val in rows:
            dv = abs(val / ref_val - 1) if not is_qzs else float("nan")
            print(
                f"{k:26s} {t * 1e3:7.1f}ms {t / base:7.1f} {n:6d} {err:17.1e} "
                f"{abs(key / ref_key - 1):19.1e} {dv:12.1e}"
            )
        print("spread (min-max, ms): " + ", ".join(
            f"{k}: {min(v) * 1e3:.0f}-{max(v) * 1e3:.0f}" for k, v in times.items()
        ))  # fmt: skip
        print(f"load average: {os.getloadavg()}")


if __name__ == "__main__":
    main()
