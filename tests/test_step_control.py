"""Step control of the continuation engine and the per-point options of the multi-harmonic
balance: the accuracy control (default) takes far fewer points than a dense angle-controlled run
and finds the same refined special points; the AFT check and the Newton tolerances are options
that do what they say."""

import math

import numpy as np
import pytest
import qzsfric as qf
from qzsfric.mhb import mhb_residual

PAPER = qf.Isolator.paper()

# (isolator, Z [m], window in Omega, harmonics): the special points each case exercises
CASES = {
    # frictionless QZS spring: two smooth folds with stability changes, two peaks
    "qzs": (PAPER.without_friction(), 0.055 * PAPER.a, (0.05, 1.0), 7),
    # Table 1: slip onset and end (corners), smooth jump-down fold next to the slip end
    "table1-0.055": (PAPER, 0.055 * PAPER.a, (0.02, 0.6), 7),
    # Table 1: the jump-down fold ON the slip end (non-smooth)
    "table1-0.035": (PAPER, 0.035 * PAPER.a, (0.02, 0.4), 5),
    # linear-spring Jenkins element: slip onset corner, peaks
    "jenkins-0.8mm": (PAPER.replace(kh=0.0), 0.8e-3, (0.5, 2.0), 7),
    # the closed-form single-harmonic branch (same engine, kinks located exactly on U = d)
    "hb-table1-0.035": (PAPER, 0.035 * PAPER.a, (0.02, 0.6), 1),
    "hb-2N-0.065": (PAPER.replace(slip_force=2.0), 0.065 * PAPER.a, (0.02, 0.6), 1),
    "hb-qzs": (PAPER.without_friction(), 0.055 * PAPER.a, (0.02, 1.0), 1),
    # peak T_rel and the jump-down fold 2.3e-5 apart in Omega, in one interval of the fast run:
    # listed in branch order (peak first), not in the order of the tests
    "hb-qzs-0.035": (PAPER.without_friction(), 0.035 * PAPER.a, (0.05, 0.6), 1),
}

DENSE = qf.ContinuationOptions(step_control="angle", ds_max=0.02, ds_initial=0.02)


def _special(r):
    return [(s.kind, s.smooth, s.Omega, s.T_abs, s.T_rel) for s in r.special]


@pytest.mark.parametrize("name", list(CASES))
def test_accuracy_step_control_finds_the_dense_runs_special_points(name):
    """Default (accuracy) step control against a dense angle-controlled run (ds_max = 0.02, a
    third of the old default cap) of the same problem: the same special points in the same
    order with the same smoothness, at the same Omega, T_abs and T_rel to 1e-8 relative. Both
    refine each point on the arc parameter to 1e-11 of the bracket (longer brackets with longer
    steps) and converge the corrector, from different brackets: measured <= 2.5e-13 in Omega and
    <= 8e-10 relative in T (a T at a fold, where T moves along the arc and Omega does not); 1e-8
    leaves a factor 12 and is the accuracy the folds were verified to against independent
    computations. The accuracy run takes fewer than half the points."""
    iso, z, (a, b), h = CASES[name]
    wn = iso.omega_n
    window = (a * wn, b * wn)
    dense = qf.frf(iso, z, omega=window, harmonics=h, options=DENSE)
    fast = qf.frf(iso, z, omega=window, harmonics=h)
    assert dense.status == fast.status == "complete"
    sd, sf = _special(dense), _special(fast)
    assert [s[:2] for s in sf] == [s[:2] for s in sd]
    for x, y in zip(sd, sf, strict=True):
        for u, v in zip(x[2:], y[2:], strict=True):
            assert abs(u - v) <= 1e-8 * abs(u), (name, x, y)
    assert len(fast.omega) < 0.5 * len(dense.omega), (len(fast.omega), len(dense.omega))


def test_angle_step_control_is_the_old_control():
    """``step_control="angle"`` with its defaults is the control before the accuracy one: the
    cap 0.06 and angle 0.035, and on the QZS case the 1119 points it took then (a count, not a
    timing: the same points as before the accuracy control existed)."""
    o = qf.ContinuationOptions(step_control="angle")
    assert (o.ds_max_used, o.max_angle_used) == (0.06, 0.035)
    o = qf.ContinuationOptions()
    assert (o.ds_max_used, o.max_angle_used) == (2.0, 0.2)
    iso, z, (a, b), h = CASES["qzs"]
    wn = iso.omega_n
    r = qf.frf(iso, z, omega=(a * wn, b * wn), harmonics=h, options=qf.ContinuationOptions(
        step_control="angle"))  # fmt: skip
    assert len(r.omega) == 1119


def test_aft_check_off_leaves_the_curve_and_the_check_is_the_2n_residual():
    """``aft_check=False``: every column of the curve is bitwise the default run's, aft_error is
    NaN. With the check on, aft_error is max |R| / (kv Z) with twice the samples, recomputed here
    by ``mhb_residual`` (the residual-and-Jacobian evaluation; the check evaluates the residual
    alone): equal to 1e-12 relative (measured: bitwise equal)."""
    iso, z = PAPER, 0.055 * PAPER.a
    wn = iso.omega_n
    window = (0.02 * wn, 0.6 * wn)
    on = qf.frf(iso, z, omega=window, harmonics=5)
    off = qf.frf(iso, z, omega=window, harmonics=5, options=qf.ContinuationOptions(aft_check=False))
    assert np.isnan(off.aft_error).all()
    assert np.isfinite(on.aft_error).all()
    for col in ("omega", "coefficients", "T_abs", "T_rel", "T_abs_pp", "stable", "stuck"):
        assert np.array_equal(getattr(on, col), getattr(off, col)), col
    n2 = 2 * on.samples
    for i in range(0, len(on.omega), max(1, len(on.omega) // 12)):
        r, _, _ = mhb_residual(iso, z, on.coefficients[i], on.omega[i], 5, samples=n2)
        ref = np.abs(r).max() / (iso.kv * z)
        assert math.isclose(on.aft_error[i], ref, rel_tol=1e-12, abs_tol=1e-300), (i, ref)


@pytest.mark.parametrize("tol_res", [1e-9, 1e-6])
def test_tol_res_bounds_the_residual_of_every_point(tol_res):
    """``tol_res`` is the corrector's convergence test: every branch point's residual, recomputed
    by ``mhb_residual`` at the same samples, is at most tol_res kv Z (the default 1e-9 and a
    looser 1e-6). The looser run needs no more Newton iterations."""
    iso, z = PAPER.without_friction(), 0.055 * PAPER.a
    wn = iso.omega_n
    window = (0.05 * wn, 1.0 * wn)
    o = qf.ContinuationOptions(tol_res=tol_res, tol_step=1.0)
    r = qf.frf(iso, z, omega=window, harmonics=3, options=o)
    assert r.status == "complete"
    worst = 0.0
    for q, w in zip(r.coefficients, r.omega, strict=True):
        res, _, _ = mhb_residual(iso, z, q, w, 3, samples=r.samples)
        worst = max(worst, np.abs(res).max() / (iso.kv * z))
    assert worst <= tol_res, worst
    default = qf.frf(iso, z, omega=window, harmonics=3)
    if tol_res > 1e-9:
        assert r.stats["newton_iterations"] <= default.stats["newton_iterations"]


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        (dict(step_control="fast"), "step_control"),
        (dict(step_tol=0.0), "step_tol"),
        (dict(step_tol=math.inf), "step_tol"),
        (dict(tol_res=-1e-9), "tol_res"),
        (dict(tol_step=math.nan), "tol_step"),
        (dict(aft_check=1), "aft_check"),
        (dict(ds_initial=1.0, step_control="angle"), "ds_initial"),
        (dict(max_angle=2.0), "max_angle"),
    ],
)
def test_bad_options_name_the_parameter(kw, name):
    with pytest.raises(ValueError, match=rf"^{name} = "):
        qf.ContinuationOptions(**kw)
