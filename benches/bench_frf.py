"""Benchmark (not a test): the Table 1 frequency response at Zhat = 0.055 with friction, from
Omega = 0.02 along the whole branch through both folds to the far end (~400 points), special
points refined.

Times ``qf.frf`` (continuation loop in Rust) against a straightforward numpy/scipy
implementation of the SAME algorithm written below: its own Fourier coefficients (eq 22 with
scipy.special.ellipk/ellipe when stuck, scipy quad on the stick arc in stick-slip), numpy Newton
on the arc-length-augmented system, the same tangent, step control, kink location, Illinois
refinement of special points and Hill's method by numpy.roots. Both are checked to agree.

Run: python benches/bench_frf.py [--repeat N]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
import qzsfric as qf
from scipy import integrate, optimize, special

TOL_STEP = 1e-10
TOL_RES = 1e-10
FAR_END_COS = -0.7


class NumpyHB:
    """Single-harmonic balance and continuation in plain numpy/scipy (baseline)."""

    def __init__(self, iso: qf.Isolator, Z: float):
        self.iso, self.Z = iso, Z
        self.m, self.c = iso.m, iso.c
        self.kv, self.kh, self.a, self.L0, self.sf = iso.kv, iso.kh, iso.a, iso.L0, iso.slip_force
        self.k0 = self.kv + self.kh * (1 - self.L0 / self.a)
        if math.isfinite(self.sf):
            hi = (self.sf + self.kh * self.L0) / (self.kv + self.kh) + self.a
            self.d = optimize.brentq(lambda s: self.g(s) - self.sf, 0.0, hi, xtol=1e-16)
        else:
            self.d = math.inf

    def g(self, s):
        return (self.kv + self.kh * (1 - self.L0 / math.sqrt(s * s + self.a**2))) * s

    def k(self, s):
        return self.kv + self.kh * (1 - self.L0 * self.a**2 / (s * s + self.a**2) ** 1.5)

    def fourier(self, U):
        if U == 0.0:
            return 0.0, 0.0, self.k0, 0.0
        if U <= self.d:
            r = math.hypot(U, self.a)
            mm = (U / r) ** 2  # scipy takes the parameter m = k^2 (ERRATA 8)
            fs = (self.kv + self.kh) * U + 4 * self.L0 * self.kh / (U * math.pi) * (
                self.a**2 / r * special.ellipk(mm) - r * special.ellipe(mm)
            )
            dfs = (
                4
                / math.pi
                * integrate.quad(
                    lambda p: self.k(U * math.sin(p)) * math.sin(p) ** 2, 0, math.pi / 2
                )[0]
            )
            return fs, 0.0, dfs, 0.0
        w0 = U - self.d
        psi1 = 1.5 * math.pi - 2 * math.asin(math.sqrt(w0 / U))
        cos1 = -2 * math.sqrt(w0 * self.d) / U
        i1 = integrate.quad(
            lambda p: self.g(U * math.sin(p) - w0) * math.sin(p), math.pi / 2, psi1
        )[0]
        di = integrate.quad(
            lambda p: self.k(U * math.sin(p) - w0) * (math.sin(p) - 1) * math.sin(p),
            math.pi / 2,
            psi1,
        )[0]
        fs = 2 / math.pi * (i1 - self.sf * cos1)
        fc = 4 * self.sf / math.pi * (1 - self.d / U)
        return fs, fc, 2 / math.pi * di, 4 * self.sf / math.pi * self.d / U**2

    def eval(self, xs, xc, w, side="auto"):
        m, c, Z = self.m, self.c, self.Z
        p, q = xs - Z, xc
        U = math.hypot(p, q)
        cp, sq = (p / U, q / U) if U > 0 else (1.0, 0.0)
        fs, fc, dfs, dfc = self.fourier(U)
        if side == "stuck":
            dfc = 0.0
            fc = 0.0 if fc < 1e-12 * self.sf else fc
        elif side == "slip" and U > 0:
            dfc = 4 * self.sf / math.pi * self.d / U**2
        hs, hc = (fs / U, fc / U) if U > 0 else (dfs, 0.0)
        es, ec = (dfs - hs, dfc - hc) if U > 0 else (0.0, 0.0)
        R = np.array(
            [
                -m * w * w * xs - c * w * xc + fs * cp - fc * sq,
                -m * w * w * xc + c * w * p + fc * cp + fs * sq,
            ]
        )
        J = np.array(
            [
                [
                    -m * w * w + hs + es * cp * cp - ec * cp * sq,
                    -c * w + es * cp * sq - hc - ec * sq * sq,
                    -2 * m * w * xs - c * xc,
                ],
                [
                    c * w + hc + ec * cp * cp + es * cp * sq,
                    -m * w * w + ec * cp * sq + hs + es * sq * sq,
                    -2 * m * w * xc + c * p,
                ],
            ]
        )
        return R, J, U, np.array([cp, sq])

    # -- scaled problem ---------------------------------------------------------------------
    def phys(self, y):
        return np.array([y[0] * self.Z, y[1] * self.Z, y[2] * self.ws])

    def seval(self, y, side):
        x = self.phys(y)
        R, J, U, dr = self.eval(x[0], x[1], x[2], side)
        rs = self.kv * self.Z
        S = np.array([self.Z, self.Z, self.ws]) / rs
        return R / rs, J * S, U, dr, J

    def tangent(self, js):
        t = np.cross(js[0], js[1])
        return self.orient * t / np.linalg.norm(t)

    def correct(self, y0, t, ypred, side, max_iter, kink=False):
        y = np.array(y0, dtype=float)
        last = math.inf
        for it in range(max_iter + 1):
            try:
                r, js, U, dr, J = self.seval(y, side)
            except ValueError:
                return None
            if kink:
                gcon, row = (U - self.d) / self.Z, np.array([dr[0], dr[1], 0.0])
            else:
                gcon, row = t @ (y - ypred), t
            rn = max(abs(r[0]), abs(r[1]), abs(gcon))
            if it > 0 and last <= TOL_STEP * max(1, np.abs(y).max()) and rn <= TOL_RES:
                return y, it, js, J, U
            if it == max_iter:
                return None
            try:
                dy = np.linalg.solve(np.vstack([js, row]), -np.array([r[0], r[1], gcon]))
            except np.linalg.LinAlgError:
                return None
            y = y + dy
            last = np.abs(dy).max()
            if not np.isfinite(last) or y[2] <= 0:
                return None
        return None

    def floquet_max_re(self, w, J):
        m, c = self.m, self.c
        a = J[:, :2]
        tr, det = a[0, 0] + a[1, 1], np.linalg.det(a)
        roots = np.roots(
            [
                m * m,
                2 * c * m,
                4 * m * m * w * w + m * tr + c * c,
                2 * w * m * (a[1, 0] - a[0, 1]) + c * tr,
                det,
            ]
        )
        return roots[np.argsort(np.abs(roots.imag))][:2].real.max()

    def start(self, w):
        m, Z = self.m, self.Z
        mw2 = m * w * w

        def h(A):
            return math.copysign(self.fourier(abs(A))[0], A) - mw2 * A - mw2 * Z

        A0 = 0.0
        for sign in (1.0, -1.0):
            u, lo = 1e-6 * Z, 0.0
            found = False
            while u < 1e4 * max(Z, self.a):
                if h(sign * u) > 0:
                    A0 = sign * optimize.brentq(lambda v, sg=sign: h(sg * v), lo, u, xtol=1e-15 * u)
                    found = True
                    break
                lo, u = u, u * 1.5
            if found:
                break
        x = np.array([Z + A0, 0.0])
        for _ in range(100):
            R, J, _, _ = self.eval(x[0], x[1], w)
            dx = -np.linalg.solve(J[:, :2], R)
            lam = 1.0
            while lam > 1e-10:
                xn = x + lam * dx
                if np.linalg.norm(self.eval(xn[0], xn[1], w)[0]) < np.linalg.norm(R):
                    break
                lam *= 0.5
            x = x + lam * dx
            if np.abs(lam * dx).max() <= 1e-13 * max(Z, np.abs(x).max()):
                return x
        raise RuntimeError("no start")

    def run(
        self,
        w_min,
        w_max,
        ds0=0.02,
        ds_min=1e-9,
        ds_max=0.06,
        max_angle=0.035,
        max_points=20000,
        max_iter=12,
        target_iter=4,
    ):
        self.ws = (w_max - w_min) / 10
        self.orient = 1.0
        x0 = self.start(w_min)
        y0 = np.array([x0[0] / self.Z, x0[1] / self.Z, w_min / self.ws])
        slip0 = math.hypot(x0[0] - self.Z, x0[1]) > self.d
        side0 = "slip" if slip0 else "stuck"
        y, it, js, J, U = self.correct(y0, np.array([0, 0, 1.0]), y0, side0, max_iter)
        t0 = self.tangent(js)
        if t0[2] < 0:
            self.orient, t0 = -1.0, -t0
        P = [dict(y=y, U=U, t_in=t0, t_out=t0, J_in=J, J_out=J, kink=False, slip=slip0)]
        ds = ds0
        friction = math.isfinite(self.d)
        linear = self.kh == 0 and not friction
        while len(P) < max_points:
            p = P[-1]
            t = p["t_out"]
            pred = p["y"] + ds * t
            side = "slip" if p["slip"] else "stuck"
            if friction:
                xp = self.phys(pred)
                up = math.hypot(xp[0] - self.Z, xp[1])
                if (up > self.d) != p["slip"]:
                    frac = min(max((self.d - p["U"]) / (up - p["U"]), 0.0), 1.0)
                    k = self.find_kink(p, p["y"] + frac * ds * t, max_iter)
                    if k is not None:
                        P.append(k)
                        continue
                    ds *= 0.5
                    if ds < ds_min:
                        break
                    continue
            res = self.correct(pred, t, pred, side, max_iter)
            if res is not None and friction and (res[4] > self.d) != p["slip"]:
                frac = min(max((self.d - p["U"]) / (res[4] - p["U"]), 0.0), 1.0)
                k = self.find_kink(p, p["y"] + frac * (res[0] - p["y"]), max_iter)
                if k is not None:
                    P.append(k)
                else:
                    ds *= 0.5
                if ds < ds_min:
                    break
                continue
            ok = False
            if res is not None:
                yn, it, js, J, U = res
                tn = self.tangent(js)
                ang = math.acos(min(max(tn @ t, -1.0), 1.0))
                if ang <= max_angle or ds <= 4 * ds_min:
                    P.append(
                        dict(
                            y=yn,
                            U=U,
                            t_in=tn,
                            t_out=tn,
                            J_in=J,
                            J_out=J,
                            kink=False,
                            slip=p["slip"],
                        )
                    )
                    fi = min(max(target_iter / max(it, 1), 0.5), 2.0)
                    fa = min(max(0.8 * max_angle / ang, 0.5), 2.0) if ang > 0 else 2.0
                    ds = min(ds * min(fi, fa), ds_max)
                    ok = True
            if not ok:
                ds *= 0.5
                if ds < ds_min:
                    break
                continue
            q = P[-1]
            w = q["y"][2] * self.ws
            if w > 50 * w_max or w < 0.5 * w_min:
                break
            if w > w_max and q["t_out"][2] > 0 and not q["slip"]:
                if linear:
                    break
                fs = self.fourier(q["U"])[0]
                mw2 = self.m * w * w
                if (fs - mw2 * q["U"]) / (mw2 * self.Z) < FAR_END_COS:
                    break
        self.points = P
        self.special = self.special_points(P)
        return P

    def find_kink(self, p, guess, max_iter):
        side_in = "slip" if p["slip"] else "stuck"
        side_out = "stuck" if p["slip"] else "slip"
        res = self.correct(guess, None, None, side_in, 2 * max_iter, kink=True)
        if res is None:
            return None
        y = res[0]
        if p["t_out"] @ (y - p["y"]) <= 0:
            return None
        _, js_in, _, _, J_in = self.seval(y, side_in)
        _, js_out, _, _, J_out = self.seval(y, side_out)
        t_in, t_out = self.tangent(js_in), self.tangent(js_out)
        if t_in @ p["t_out"] < 0.5:
            return None
        return dict(
            y=y,
            U=res[4],
            t_in=t_in,
            t_out=t_out,
            J_in=J_in,
            J_out=J_out,
            kink=True,
            slip=not p["slip"],
        )

    def special_points(self, P):
        tests = [
            ("fold", lambda y, t, J, w: t[2], False),
            ("stab", lambda y, t, J, w: self.floquet_max_re(w, J) / w, False),
            ("peak_abs", lambda y, t, J, w: y[0] * t[0] + y[1] * t[1], True),
            ("peak_rel", lambda y, t, J, w: (y[0] - 1) * t[0] + y[1] * t[1], True),
        ]
        out = []
        for i, p in enumerate(P):
            wp = p["y"][2] * self.ws
            if p["kink"]:
                out.append(("slip_onset" if p["slip"] else "slip_end", wp))
                for name, f, mx in tests:
                    a, b = (
                        f(p["y"], p["t_in"], p["J_in"], wp),
                        f(p["y"], p["t_out"], p["J_out"], wp),
                    )
                    if a * b < 0 and (not mx or a > 0):
                        out.append((name, wp))
            if i + 1 == len(P):
                break
            q = P[i + 1]
            wq = q["y"][2] * self.ws
            for name, f, mx in tests:
                a, b = f(p["y"], p["t_out"], p["J_out"], wp), f(q["y"], q["t_in"], q["J_in"], wq)
                if a * b < 0 and (not mx or a > 0):
                    out.append((name, self.refine(p, q, f, a, b)))
        return out

    def refine(self, p, q, f, fa, fb):
        t = p["t_out"]
        dq = q["y"] - p["y"]
        s_end = t @ dq
        side = "slip" if p["slip"] else "stuck"

        def at(s):
            res = self.correct(p["y"] + s / s_end * dq, t, p["y"] + s * t, side, 20)
            y, _, js, J, _ = res
            w = y[2] * self.ws
            return f(y, self.tangent(js), J, w), w

        s0, f0, s1, f1 = 0.0, fa, s_end, fb
        wbest = q["y"][2] * self.ws
        wp = [2 * s_end, 2 * s_end]
        for _ in range(100):
            width = abs(s1 - s0)
            s = s1 - f1 * (s1 - s0) / (f1 - f0)
            if not (min(s0, s1) < s < max(s0, s1)) or width > 0.5 * wp[0]:
                s = 0.5 * (s0 + s1)
            wp = [wp[1], width]
            fs_, wbest = at(s)
            if fs_ == 0:
                break
            if fs_ * f1 < 0:
                s0, f0 = s1, f1
            else:
                f0 *= 0.5
            s1, f1 = s, fs_
            if abs(s1 - s0) <= 1e-11 * max(s_end, 1.0):
                break
        return wbest


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=50, help="runs of qf.frf (median reported)")
    ap.add_argument("--repeat-baseline", type=int, default=3, help="runs of the numpy baseline")
    args = ap.parse_args()

    iso = qf.Isolator.paper()
    wn = iso.omega_n
    Z = 0.055 * iso.a
    window = (0.02 * wn, 0.6 * wn)

    # the baseline's Fourier coefficients agree with the core's
    base = NumpyHB(iso, Z)
    for U in (0.3 * base.d, 0.9 * base.d, 1.5 * base.d, 4 * base.d):
        ref = qf.fourier_coefficients(iso, U, derivatives=True)
        got = base.fourier(U)
        assert np.allclose(got, ref, rtol=1e-8, atol=1e-9), (U, got, ref)

    # the baseline implements the angle step control: compare like with like
    angle = qf.ContinuationOptions(step_control="angle")
    qf.frf(iso, Z, omega=window, options=angle)  # warm-up
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        r = qf.frf(iso, Z, omega=window, options=angle)
        times.append(time.perf_counter() - t0)
    t_qf = statistics.median(times)

    tb = []
    for _ in range(args.repeat_baseline):
        base = NumpyHB(iso, Z)
        t0 = time.perf_counter()
        P = base.run(*window)
        tb.append(time.perf_counter() - t0)
    t_np = statistics.median(tb)

    folds_b = sorted(w for name, w in base.special if name == "fold")
    folds_q = sorted(r.folds)
    # same algorithm; step decisions may differ by rounding (eq 22 cancels at small U)
    assert abs(len(P) - len(r.omega)) <= 0.05 * len(r.omega), (len(P), len(r.omega))
    assert np.allclose(folds_b, folds_q, rtol=1e-7), (folds_b, folds_q)

    print(f"Table 1 isolator, Zhat = 0.055, window Omega = [0.02, 0.6], status {r.status}")
    print(
        f"  branch points: {len(r.omega)}, special points: {len(r.special)}, "
        f"folds at Omega = {[round(w / wn, 6) for w in r.folds]}"
    )
    print(
        "  stick-slip Omega ranges:",
        [(round(a / wn, 4), round(b / wn, 4)) for a, b in r.slip_extents],
    )
    print(f"  qzsfric qf.frf        median of {args.repeat}: {1e3 * t_qf:8.3f} ms")
    print(
        f"  numpy/scipy baseline  median of {args.repeat_baseline}: {1e3 * t_np:8.1f} ms "
        f"({len(P)} points, same folds to 1e-7)"
    )
    print(f"  speed-up: {t_np / t_qf:.0f}x")


if __name__ == "__main__":
    main()
