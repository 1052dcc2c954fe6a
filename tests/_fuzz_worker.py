"""Fuzz worker: calls every public function with random, hostile and extreme arguments
(hypothesis strategies) and checks that each call either returns or raises one of the documented
exceptions (ValueError, TypeError, qzsfric.SolverError, NotImplementedError). Run in a
subprocess by tests/test_fuzz.py, so that a crash (panic, abort, segfault) is a failure too.

Arguments that set the amount of work (durations, run counts, sweep lengths) are hostile or
small, never huge-and-valid: a valid request for a year of simulation legitimately takes long.

    python tests/_fuzz_worker.py CALLS SEED
"""

from __future__ import annotations

import math
import sys
import warnings

import qzsfric as qf
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

OK = (ValueError, TypeError, qf.SolverError, NotImplementedError)
COUNT = {"calls": 0, "errors": 0}
SEED = 0

hostile_float = st.sampled_from(
    [
        math.nan,
        math.inf,
        -math.inf,
        0.0,
        -0.0,
        -1.0,
        1e-300,
        -1e-300,
        1e300,
        -1e300,
        5e-324,
        1e-12,
        1e12,
        2.0**53,
        -7.5,
    ]
)
any_float = st.one_of(
    hostile_float, st.floats(allow_nan=True, allow_infinity=True), st.floats(-10, 10)
)
weird = st.sampled_from([None, "abc", [], [1.0, "x"], {}, object(), True, 1 + 2j, b"\x00"])
arg = st.one_of(any_float, weird, st.integers(-(2**70), 2**70))


def small_positive(hi):
    return st.one_of(hostile_float, st.floats(1e-6, hi), weird)


@st.composite
def isolators(draw):
    kw = {}
    for name, lo, hi in [
        ("m", 0.01, 100),
        ("kv", 1.0, 1e6),
        ("kh", 0.0, 1e6),
        ("a", 1e-3, 1.0),
        ("L0", 0.0, 1.0),
        ("slip_force", 1e-3, 1e4),
        ("zeta", 0.0, 0.5),
    ]:
        kw[name] = (
            draw(st.one_of(st.floats(lo, hi), hostile_float, weird))
            if draw(st.booleans())
            else draw(st.floats(lo, hi))
        )
    if draw(st.booleans()):
        kw["slip_force"] = math.inf
    return kw


SLOW = float(__import__("os").environ.get("QZSFRIC_FUZZ_SLOW", "inf"))


def call(fn, *a, **k):
    COUNT["calls"] += 1
    t0 = __import__("time").perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fn(*a, **k)
    except OK:
        COUNT["errors"] += 1
    except Exception as exc:  # anything else is a bug: report and fail
        print(
            f"UNEXPECTED {type(exc).__name__} from {getattr(fn, '__name__', fn)}"
            f"(args={a!r}, kwargs={k!r}): {exc}",
            flush=True,
        )
        raise SystemExit(3) from exc
    finally:
        dt = __import__("time").perf_counter() - t0
        if dt > SLOW:
            print(
                f"SLOW {dt:.1f} s {getattr(fn, '__name__', fn)}(args={a!r}, kwargs={k!r})",
                flush=True,
            )


def make_iso(kw):
    try:
        return qf.Isolator(**kw)
    except OK:
        COUNT["calls"] += 1
        COUNT["errors"] += 1
        return None


def S(n):
    return settings(
        max_examples=n,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
        phases=[__import__("hypothesis").Phase.generate],
    )


def run(n):
    per = max(1, n // 11)

    @S(per)
    @given(
        kw=isolators(),
        U=st.one_of(any_float, st.lists(any_float, max_size=5), weird),
        method=st.sampled_from(["analytic", "quadrature", "closed", "x", None]),
    )
    def element(kw, U, method):
        iso = make_iso(kw)
        call(qf.fourier_coefficients, iso if iso else kw, U, method or "analytic", derivatives=True)
        if iso:
            call(qf.hysteresis_loop, iso, U, 17)
            call(qf.slip_offset, iso, U)
            call(qf.transition_angle, iso, U)
            call(iso.spring_force, U)
            call(iso.stiffness, U)

    @S(per)
    @given(
        kw=isolators(),
        Z=any_float,
        w0=any_float,
        w1=any_float,
        h=st.one_of(st.integers(-3, 3), weird),
    )
    def frf(kw, Z, w0, w1, h):
        iso = make_iso(kw)
        if iso:
            call(qf.frf, iso, Z, (w0, w1), h if h is not None else 1)
            call(qf.frf, iso, 0.05 * iso.a, (0.02 * iso.omega_n, 0.4 * iso.omega_n))

    @S(per)
    @given(
        kw=isolators(),
        Z=any_float,
        om=any_float,
        t_end=small_positive(0.05),
        fs_out=st.one_of(any_float, st.none()),
        rtol=st.one_of(st.just(1e-8), any_float),
        summary=st.booleans(),
        method=st.sampled_from(["auto", "dopri5", "dop853", "rk4", None]),
    )
    def simulate(kw, Z, om, t_end, fs_out, rtol, summary, method):
        iso = make_iso(kw)
        if iso:
            exc = None
            try:
                exc = qf.harmonic_base(Z, om)
            except OK:
                COUNT["errors"] += 1
            COUNT["calls"] += 1
            if exc is not None and isinstance(om, float) and math.isfinite(om) and abs(om) > 1e4:
                return  # a valid request of > 1e4 rad/s for t_end is much work; skip
            if exc is not None:
                call(
                    qf.simulate,
                    iso,
                    exc,
                    t_end,
                    fs_out
                    if fs_out is None or not (isinstance(fs_out, float) and fs_out > 1e5)
                    else None,
                    rtol=rtol,
                    summary=summary,
                    method=method,
                )

    @S(per)
    @given(
        acc=st.one_of(st.lists(any_float, max_size=20), weird, any_float),
        fs=any_float,
        kw=isolators(),
        t_end=small_positive(0.01),
    )
    def sampled(acc, fs, kw, t_end):
        call(qf.sampled_base, acc, fs)
        iso = make_iso(kw)
        try:
            exc = qf.sampled_base(acc, fs)
        except OK:
            return
        if iso and isinstance(fs, float) and fs < 1e6:
            call(qf.simulate, iso, exc, t_end)
            call(qf.simulate, iso, exc, t_end, method="dop853")
            # two copies interleaved, hostile lane and thread counts
            lanes = COUNT["calls"] % 10
            call(qf.simulate_many, iso, [exc, exc], t_end, lanes=lanes, threads=1 + lanes % 3)
            call(qf.simulate_many, iso, [exc, None], t_end)

    @S(per)
    @given(
        S0=any_float,
        b0=any_float,
        b1=any_float,
        dur=small_positive(0.02),
        fs=any_float,
        seed=st.one_of(st.integers(-5, 2**65), weird),
    )
    def noise(S0, b0, b1, dur, fs, seed):
        if (
            isinstance(fs, float)
            and isinstance(dur, float)
            and math.isfinite(fs)
            and math.isfinite(dur)
            and fs * dur > 1e6
        ):
            return
        call(qf.white_noise, S0, (b0, b1), dur, fs, seed)

    @S(per)
    @given(
        x=st.one_of(st.lists(any_float, max_size=40), weird, any_float),
        fs=any_float,
        nps=st.one_of(st.none(), st.integers(-3, 50), weird),
        nov=st.one_of(st.none(), st.integers(-3, 50), weird),
    )
    def psd(x, fs, nps, nov):
        call(qf.psd, x, fs, nps, nov)
        call(qf.rms, x)

    @S(per)
    @given(
        kw=isolators(),
        Z=any_float,
        om=st.one_of(st.lists(any_float, min_size=1, max_size=3), weird, any_float),
        sc=st.one_of(st.integers(-2, 2), weird),
        rc=st.one_of(st.integers(-2, 2), weird),
    )
    def sweep(kw, Z, om, sc, rc):
        iso = make_iso(kw)
        if iso and not (
            isinstance(om, list)
            and any(isinstance(v, float) and math.isfinite(v) and abs(v) > 1e4 for v in om)
        ):
            call(qf.stepped_sine, iso, Z, om, sc, rc)

    @S(per)
    @given(
        kw=isolators(),
        n=st.one_of(st.integers(-2, 2), weird),
        S0=any_float,
        dur=small_positive(0.5),
        fs=st.one_of(st.just(2000.0), any_float),
        nps=st.one_of(st.none(), st.integers(-2, 600), weird),
    )
    def mc(kw, n, S0, dur, fs, nps):
        iso = make_iso(kw)
        if iso and not (isinstance(fs, float) and math.isfinite(fs) and fs > 1e5):
            call(
                qf.monte_carlo,
                iso,
                n,
                S0,
                band=(1.0, 400.0),
                duration=dur,
                fs=fs,
                nperseg=nps,
                progress=False,
            )

    @S(per)
    @given(
        kw=isolators(),
        om=any_float,
        jac=st.one_of(
            st.lists(st.lists(any_float, min_size=2, max_size=2), min_size=2, max_size=2), weird
        ),
    )
    def floquet(kw, om, jac):
        iso = make_iso(kw)
        if iso:
            call(qf.floquet_exponents, iso, om, jac)

    @S(per)
    @given(kw=isolators())
    def iso_ops(kw):
        iso = make_iso(kw)
        if iso:
            call(lambda: (iso.slip_deflection, iso.c, iso.omega_n, iso.f_n, iso.delta, iso.gamma))
            call(iso.replace, zeta=kw.get("zeta"), m=kw.get("m"))
            call(iso.without_friction)
            call(iso.linear)

    @S(per)
    @given(a=arg, b=arg, c=arg)
    def garbage(a, b, c):
        for fn in (
            qf.frf,
            qf.simulate,
            qf.simulate_many,
            qf.stepped_sine,
            qf.monte_carlo,
            qf.fourier_coefficients,
            qf.hysteresis_loop,
            qf.white_noise,
            qf.psd,
            qf.harmonic_base,
            qf.sampled_base,
        ):
            call(fn, a, b, c)

    import time

    from hypothesis import seed as hseed

    for t in (element, frf, simulate, sampled, noise, psd, sweep, mc, floquet, iso_ops, garbage):
        t0 = time.perf_counter()
        hseed(SEED)(t)()
        if SLOW < float("inf"):
            dt = time.perf_counter() - t0
            print(f"{t.__name__}: {dt:.1f} s, calls so far {COUNT['calls']}", flush=True)


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
    SEED = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    run(n)
    print(f"calls {COUNT['calls']} refused {COUNT['errors']}", flush=True)
