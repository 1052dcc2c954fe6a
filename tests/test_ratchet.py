"""The steady ratchet under a static load: multi-harmonic balance with the drift per cycle
against a separately written event-located integrator, the symmetric limit against the
odd-harmonic branch, the single-harmonic marking, and the ratchet-free amplitude against a
multi-harmonic balance of the stuck (frictionless) oscillator."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
import qzsfric as qf
from _ratchetint import harmonic_drift

ISO = qf.Isolator.paper()
DEAD = ISO.with_deadweight()  # static_load = m g = 9.81 N against slip_force = 10 N
WN = ISO.omega_n
Z = 0.055 * ISO.a
WINDOW = (0.02 * WN, 0.6 * WN)


@pytest.fixture(scope="module")
def ratchet_h7():
    return qf.frf(DEAD, Z, omega=WINDOW, harmonics=7, full_harmonics=True)


@pytest.mark.parametrize("Om", [0.065, 0.1, 0.3])
def test_drift_per_cycle_matches_long_time_integration(ratchet_h7, Om):
    """H = 7 drift per cycle against 60 cycles of the event-located integrator (the last 10
    averaged; the transient decays like exp(-c t / 2m), e^-13 after 50 cycles at Omega = 0.1).
    Measured relative differences 1.1e-4 (Omega 0.065, the deepest sink), 1.4e-4 (0.1) and
    2.7e-5 (0.3), also 8.8e-5 at 0.05 and 2.6e-6 at 0.5; the cycle-to-cycle spread of the
    integrated drift is below 1e-10: bound 1e-3, the target of the harmonic truncation at
    H = 7. Started on the branch the integration stays on it: the points are stable, as Hill
    with the drift-velocity damping says (without it, 0.058..0.087 came out unstable)."""
    r = ratchet_h7
    assert r.status == "complete"
    i = int(np.argmin(np.abs(r.Omega - Om) + 10 * (~r.stable)))
    assert r.stable[i] and not r.stuck[i]
    om = float(r.omega[i])
    c = r.coefficients[i]
    u0 = c[2::2].sum()  # u(0) = x_p(0) - z(0): the cosine coefficients
    ud0 = om * sum(k * c[2 * k - 1] for k in range(1, 8)) - Z * om
    ud0 += r.drift_per_cycle[i] * om / (2 * math.pi)
    d, per, _ = harmonic_drift(DEAD, Z, om, 60, 10, initial=(u0, ud0, u0))
    assert np.std(per) < 1e-6 * abs(d)  # steady
    assert d < 0  # sinking
    assert abs(r.drift_per_cycle[i] - d) < 1e-3 * abs(d), (r.drift_per_cycle[i], d)


def test_drift_zero_where_stuck_and_sinking_elsewhere(ratchet_h7):
    r = ratchet_h7
    assert r.stuck.any() and (~r.stuck).any()
    assert np.all(r.drift_per_cycle[r.stuck] == 0.0)
    # the lower threshold is 0.19 N away, the upper 19.8 N: only downward slips
    assert np.all(r.drift_per_cycle[~r.stuck] < 0)


def test_symmetric_limit_agrees_with_the_odd_branch():
    """L = 0: the ratchet balance with the full set 0..5 against the odd-harmonic branch 1, 3, 5.
    By symmetry the drift, the mean and the even harmonics vanish (measured <= 1.3e-17 m and
    3e-18 m: rounding); the special points (folds, slip onset/end, peaks) coincide to the
    refinement tolerance (measured <= 4.2e-16 in Omega; bound 1e-7). The stability changes
    too, except where the ratchet branch takes them from the exact multipliers of the slipping
    motion and the odd branch from Hill: the loss at the upper fold, next to the slip end, lies
    2.4e-7 before the fold (the balance's fold is that of the truncated system, the multiplier
    1 that of the true one along the truncated motion: the H = 5 truncation; bound 1e-6)."""
    rf = qf.frf(ISO, Z, omega=WINDOW, harmonics=5, full_harmonics=True)
    ro = qf.frf(ISO, Z, omega=WINDOW, harmonics=5)
    assert np.abs(rf.drift_per_cycle).max() < 1e-12 * ISO.a
    even = rf.coefficients[:, 3::4]  # a_2, a_4 (b_k next to them)
    even_b = rf.coefficients[:, 4::4]
    assert max(np.abs(even).max(), np.abs(even_b).max()) < 1e-12 * ISO.a
    kf = sorted((s.kind, s.Omega) for s in rf.special)
    ko = sorted((s.kind, s.Omega) for s in ro.special)
    assert [k for k, _ in kf] == [k for k, _ in ko]
    for (k, a), (_, b) in zip(kf, ko, strict=True):
        assert abs(a - b) < (1e-6 if k.startswith("stability") else 1e-7), (k, a, b)


def test_h_convergence_of_the_drift(ratchet_h7):
    """Drift per cycle at Omega = 0.3 (stable ratchet) for H = 1, 3, 5, 7: converges, each
    step changing it less than the previous; H = 5 is within 1e-3 of H = 7 (measured table in
    the printout)."""
    om = float(ratchet_h7.omega[np.argmin(np.abs(ratchet_h7.Omega - 0.3))])
    vals = []
    for h in (1, 3, 5, 7):
        r = qf.frf(DEAD, Z, omega=(0.28 * WN, 0.32 * WN), harmonics=h, full_harmonics=True)
        i = int(np.argmin(np.abs(r.omega - om)))
        # linear interpolation to om on the (monotone here) branch
        j = i + 1 if r.omega[i] < om else i - 1
        t = (om - r.omega[i]) / (r.omega[j] - r.omega[i])
        vals.append(r.drift_per_cycle[i] + t * (r.drift_per_cycle[j] - r.drift_per_cycle[i]))
    print("H, drift per cycle [m]:", list(zip((1, 3, 5, 7), vals, strict=True)))
    steps = np.abs(np.diff(vals))
    assert steps[2] < steps[0]
    assert abs(vals[2] - vals[3]) < 1e-3 * abs(vals[3])


def test_single_harmonic_marks_the_ratchet_and_warns_once():
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        r = qf.frf(DEAD, Z, omega=WINDOW)
    msgs = [str(x.message) for x in w if issubclass(x.category, qf.FRFWarning)]
    assert len(msgs) == 1 and "full_harmonics=True" in msgs[0] and "\n" not in msgs[0]
    s_dn, _ = DEAD.slip_thresholds
    # exactly the points whose relative amplitude exceeds the nearer threshold
    assert np.array_equal(r.ratchets, r.U > -s_dn)
    assert r.ratchets.any() and (~r.ratchets).any()
    lo, hi = r.ratchet_ranges[0]
    assert lo <= hi and lo == pytest.approx(r.omega[r.ratchets].min())
    # without a static load: nothing marked, no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r0 = qf.frf(ISO, Z, omega=WINDOW)
    assert not r0.ratchets.any() and r0.ratchet_ranges == []


def test_static_load_at_or_above_the_slip_force_is_refused():
    for bad in (10.0, 12.0):
        with pytest.raises(ValueError, match=r"^static_load = .* slip_force") as e:
            qf.frf(ISO.replace(static_load=bad), Z, omega=WINDOW)
        assert "\n" not in str(e.value)


def _max_stable_stretch(Z_, om, H):
    """Largest half peak-to-peak relative motion over the stable states at om of the stuck
    (frictionless) oscillator, by multi-harmonic continuation in omega through its folds."""
    r = qf.frf(DEAD.without_friction(), Z_, omega=(0.02 * WN, 0.7 * WN), harmonics=H, warn=False)
    best = 0.0
    w, u, st = r.omega, r.u_pp, r.stable
    for i in range(len(w) - 1):
        if (w[i] - om) * (w[i + 1] - om) <= 0 and st[i] and st[i + 1] and w[i + 1] != w[i]:
            t = (om - w[i]) / (w[i + 1] - w[i])
            best = max(best, u[i] + t * (u[i + 1] - u[i]))
    return best


@pytest.mark.parametrize("Om", [0.05, 0.2, 0.4])
def test_ratchet_free_amplitude_against_multi_harmonic_stuck_oscillator(Om):
    """2 % below the boundary every stable state of the stuck oscillator (H = 5, all folds
    followed) keeps the stretch inside the threshold, 2 % above one leaves it. Measured
    max stretch / S_near at 0.98 and 1.02 Z*: Omega 0.05: 0.87, 1.14 (the non-resonant branch
    reaches the threshold); 0.2: 0.71, 4.9 and 0.4: 0.74, 10.4 (the resonant branch appears at
    its fold in Z, far beyond the threshold). The 2 % margin covers the single-harmonic
    shift of the boundary (H = 5 stretches 3-6 % above H = 1 at Omega 0.05)."""
    om = Om * WN
    zs = float(qf.ratchet_free_amplitude(DEAD, om))
    s_near = -DEAD.slip_thresholds[0]
    assert _max_stable_stretch(0.98 * zs, om, 5) < s_near
    assert _max_stable_stretch(1.02 * zs, om, 5) > s_near


def test_ratchet_free_amplitude_bad_input():
    with pytest.raises(ValueError, match="^omega = "):
        qf.ratchet_free_amplitude(DEAD, [1.0, -2.0])
    with pytest.raises(ValueError, match="^slip_force = "):
        qf.ratchet_free_amplitude(DEAD.without_friction(), 10.0)
    with pytest.raises(ValueError, match="^payload_mismatch = "):
        qf.ratchet_free_amplitude(DEAD.replace(payload_mismatch=0.5), 10.0)
    z = qf.ratchet_free_amplitude(DEAD, np.array([[0.1, 0.2]]) * WN)
    assert z.shape == (1, 2)


def start_drift_error(iso, z, om, r, h, i=0):
    """Relative error of the drift per cycle of point ``i`` (the start by default) of ``r``
    (H = ``h``, at ``om``) against 60 cycles of the separately written integrator started on it
    (the last 10 averaged; their cycle-to-cycle spread must be below 1e-6 of the drift)."""
    c = r.coefficients[i]
    u0 = c[2::2].sum()
    ud0 = om * sum(k * c[2 * k - 1] for k in range(1, h + 1)) - z * om
    ud0 += r.drift_per_cycle[i] * om / (2 * math.pi)
    d, per, _ = harmonic_drift(iso, z, om, 60, 10, initial=(u0, ud0, u0))
    assert np.std(per) < 1e-6 * abs(d)
    return abs(r.drift_per_cycle[i] / d - 1)


def test_start_near_a_superharmonic_resonance_comes_from_fewer_orders():
    """At 12.3 rad/s (Omega 0.087, Zhat 0.055) Newton on the H = 7 ratchet balance does not
    converge from the single-harmonic guess, while H = 6 does; the start then comes from the
    H = 6 solution. The start point's drift per cycle against 60 cycles of the separately
    written integrator started on it: the bound 1e-3 of the harmonic truncation at H = 7, as
    above (measured 5.3e-5)."""
    om = 12.3
    opt = qf.ContinuationOptions(refine=False)
    r = qf.frf(DEAD, Z, omega=(om, om * (1 + 1e-9)), harmonics=7, full_harmonics=True, options=opt)
    assert r.omega[0] == om and r.stable[0] and not r.stuck[0]
    rel = start_drift_error(DEAD, Z, om, r, 7)
    print(f"start at {om} rad/s: drift {r.drift_per_cycle[0]:.6e} m, {rel:.1e} from the TI")
    assert rel < 1e-3


def test_slip_corners_where_single_frequency_solves_switch(ratchet_h7):
    """The slip onset of the ratchet branch is a corner inserted exactly where the slider level
    reaches the end of its stuck interval: a kink point with zero drift that is the slip_onset
    special point, and its Omega is where the single-frequency solutions (the converged start
    of a branch begun there, as ``hb_drift_at`` reads it, without Hill or further points)
    switch from stuck (drift exactly 0) to ratcheting, found by bisection on Omega down to a
    bracket of 1e-12 relative. The corner and the fixed-frequency solves are converged to the
    same Newton tolerance, quadratically (the margin at the corner is ~1e-16 Z), so the corner
    lies in the final bracket: measured 2.2e-13 from its midpoint (where 10/27 of the first
    bracket falls in the last one), bound 1e-12 (its width)."""
    opt = qf.ContinuationOptions(refine=False, max_points=2)

    def stuck(w: float) -> bool:
        s = qf.frf(
            DEAD,
            Z,
            omega=(w, w * (1 + 1e-9)),
            harmonics=7,
            full_harmonics=True,
            options=opt,
            stability=False,
            warn=False,
        )
        assert s.omega[0] == w
        return bool(s.drift_per_cycle[0] == 0.0)

    r = ratchet_h7
    onsets = r.special_of("slip_onset")
    assert len(onsets) == 1 and r.kink.sum() == len(r.special_of("slip_onset", "slip_end"))
    s = onsets[0]
    k = int(np.flatnonzero(r.kink)[0])
    assert r.omega[k] == s.omega and r.drift_per_cycle[k] == pytest.approx(0.0, abs=1e-15)
    assert r.stuck[k] and not r.stuck[k + 1] and r.drift_per_cycle[k + 1] < 0

    # asymmetric, so that no midpoint falls on the corner itself
    lo, hi = s.omega * (1 - 1e-3), s.omega * (1 + 1.7e-3)
    # the branch rises in omega through the onset: stuck below it, ratcheting above
    assert stuck(lo) and not stuck(hi)
    while hi - lo > 1e-12 * s.omega:
        mid = 0.5 * (lo + hi)
        if stuck(mid):
            lo = mid
        else:
            hi = mid
    rel = abs(0.5 * (lo + hi) - s.omega) / s.omega
    assert rel <= 1e-12, rel


def test_narrow_window_passes_a_corner_that_lies_just_beyond_a_fold():
    """12 N slip force carrying the payload, Zhat 0.07, H = 3: the slip end at Omega 0.152110 lies
    4e-5 rad/s beyond the upper fold of the overhang, on the returning part of the branch. On
    the window Omega 0.147-0.153 the corner finder reached it from a point below the fold
    (the two pieces are nearly parallel there) and no step could leave it: the branch ended
    with step_underflow. The corner is dropped and the branch goes on with smaller steps, over
    the fold first. Its special points against the branch of a wider window, which passes the
    fold first by itself: the same kinds in the same order, Omega within 1e-11 relative
    (measured 1.7e-14 at the fold, 1e-16 at the corner)."""
    iso = dataclasses.replace(DEAD, slip_force=12.0)
    z = 0.07 * iso.a

    def special(lo, hi):
        r = qf.frf(iso, z, omega=(lo * WN, hi * WN), harmonics=3, full_harmonics=True, warn=False)
        assert r.status == "complete", r.message
        keep = {"fold_jump_down", "slip_end", "fold_jump_up"}
        return [(s.kind, s.omega) for s in r.special if s.kind in keep and 0.147 < s.Omega < 0.153]

    narrow, wide = special(0.147, 0.153), special(0.14, 0.16)
    assert [k for k, _ in narrow] == ["fold_jump_down", "slip_end", "fold_jump_up"]
    assert [k for k, _ in wide] == [k for k, _ in narrow]
    for (_, a), (_, b) in zip(narrow, wide, strict=True):
        assert abs(a / b - 1) < 1e-11, (a, b)


def test_branch_passes_the_onset_of_a_second_slip_per_cycle():
    """A design carrying the payload (kv 39.5 kN/m, kh 2.43 kN/m, L0 0.133 m, zeta 0.003, slip
    force 23.3 N) at Zhat 0.0366 ratchets down near Omega 0.36, and there the stretch reached
    in stick comes to touch the upper threshold as well: a second, upward slip per cycle
    begins (the integrator shows it between Omega 0.3614 and 0.362). The branch has a corner
    there that no kink hook locates, and its leaving piece turns back by more than 90 degrees
    in the scaled unknowns, so the corrector could not leave it along the arriving tangent
    (Newton alternated between the two pieces at every step): the branch ended with
    step_underflow at Omega 0.3613 (H = 5) and 0.3616 (H = 9). It now crosses the corner along
    the null direction of the Jacobian just beyond it, locates it by bisection on the slip
    phases per cycle (one before it, two after) and reports it as a refined "corner" special
    point (at H = 9 inside the integrator's bracket of the onset). Points on both sides against the
    separately written integrator started on them: the drift per cycle converges with H, as
    the harmonic truncation does (measured at Omega 0.355 / 0.365 / 0.369: 3.3e-3 / 5.0e-3 /
    6.9e-3 at H = 5 and 6.0e-4 / 5.1e-5 / 3.9e-4 at H = 9; bounds 1e-2 and 1e-3 and at least a
    factor 5 between them past the corner)."""
    iso = qf.Isolator(
        m=1.0, kv=39482.29, kh=2432.27, a=0.08, L0=0.13293, slip_force=23.3, zeta=0.00295
    ).with_deadweight()
    wn, z = iso.omega_n, 0.0366 * iso.a
    # the integrator's bracket of the second slip's onset: none at Omega 0.3614, some at 0.362
    f_up = iso.static_load + iso.slip_force
    phases = {}
    for om, up in ((0.3614, False), (0.362, True)):
        w = om * wn
        tr = qf.simulate(
            iso, qf.harmonic_base(z, w), 300 * 2 * math.pi / w, fs_out=2048 * w / 2 / math.pi
        )
        last = slice(-2048, None)
        assert (tr.slipping[last] & (tr.force[last] > iso.static_load)).any() == up, om
        s = tr.slipping[last]
        phases[om] = int(np.sum(s & ~np.roll(s, 1)))  # stick -> slip per period
    assert phases == {0.3614: 1, 0.362: 2}, phases
    assert np.abs(tr.force).max() <= f_up * (1 + 1e-12)
    err, corner = {}, {}
    for h in (5, 9):
        r = qf.frf(iso, z, omega=(0.05 * wn, 3 * wn), harmonics=h, full_harmonics=True)
        assert r.status == "complete", r.message
        assert r.Omega.max() > 3.0
        (corner[h],) = [s for s in r.special if s.kind == "corner"]
        assert not corner[h].smooth and corner[h].refined
        k = corner[h].index
        assert r.slip_phases[k] == 1 and r.slip_phases[k + 1] == 2, r.slip_phases[k - 1 : k + 3]
        # the integrator's count at the bracket's ends (at H = 5 the corner lies below the
        # bracket, at 0.36127: both ends have two slips there)
        for om, n in phases.items():
            expect = 2 if h == 5 else n
            assert r.slip_phases[int(np.argmin(abs(r.Omega - om)))] == expect, (h, om)
        for target in (0.355, 0.365, 0.369):
            i = int(np.argmin(abs(r.Omega - target)))
            assert abs(r.Omega[i] - target) < 2e-3 and r.drift_per_cycle[i] < 0
            err[h, target] = start_drift_error(iso, z, r.omega[i], r, h, i)
    print(
        "drift against the integrator",
        err,
        "corner at Omega",
        {h: c.Omega for h, c in corner.items()},
    )
    # the reported corner: inside the integrator's bracket at H = 9 (measured 0.36161), the
    # truncation's shift at H = 5 (measured 0.36127)
    assert 0.3614 < corner[9].Omega < 0.362 and abs(corner[5].Omega - corner[9].Omega) < 1e-3
    for target in (0.355, 0.365, 0.369):
        assert err[5, target] < 1e-2 and err[9, target] < 1e-3
    for target in (0.365, 0.369):
        assert err[9, target] < err[5, target] / 5


def test_start_in_a_band_below_the_overhang_comes_from_a_lower_frequency():
    """12 N slip force carrying the payload, Zhat 0.07: at Omega 0.1495 (inside a band
    0.1478-0.1513 below the resonance's overhang) Newton does not converge from the
    single-harmonic guess at H = 3, 5 or 7, nor from fewer orders. The start then comes from
    the branch traced up from 2 % lower. Its drift per cycle against 60 cycles of the
    separately written integrator started on it converges with H: measured 1.0e-3 at H = 7
    and 3.0e-5 at H = 11 (the harmonic truncation; bounds 2e-3 and 2e-4, and at least a
    factor 5 between them: a wrong solution would not approach the integrator)."""
    iso = dataclasses.replace(DEAD, slip_force=12.0)
    z, om = 0.07 * iso.a, 0.1495 * WN
    opt = qf.ContinuationOptions(refine=False)
    rel = {}
    for h in (7, 11):
        r = qf.frf(
            iso, z, omega=(om, om * (1 + 1e-9)), harmonics=h, full_harmonics=True, options=opt
        )
        assert r.omega[0] == om and r.stable[0] and not r.stuck[0]
        rel[h] = start_drift_error(iso, z, om, r, h)
    print(f"start at Omega 0.1495: drift against the integrator {rel}")
    assert rel[7] < 2e-3 and rel[11] < 2e-4 and rel[11] < rel[7] / 5


def _integrator_multipliers(iso, z, w, s0, n_newton=8):
    """Multipliers of the integrator's own periodic orbit near the state ``s0 = (u, v, w)`` at
    t = 0: Newton on the period map (u fixed, the drift per period an unknown), then its
    monodromy by central differences; the neutral one (mass and slider translated together,
    multiplier 1) removed. Independent of the balance and of its stability code."""
    T = 2 * math.pi / w
    s_dn, s_up = iso.slip_thresholds

    def pmap(s):
        # A perturbed start beyond a slip threshold: the massless slider moves onto it at once
        # (simulate refuses a start outside the stuck band below the slip force).
        s = np.array(s, dtype=float)
        s[2] = min(max(s[2], s[0] - s_up), s[0] - s_dn)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            tr = qf.simulate(
                iso,
                qf.harmonic_base(z, w),
                T,
                fs_out=1 / T,
                rtol=1e-13,
                atol=1e-16,
                initial=tuple(s),
            )
        return np.array([tr.u[-1], tr.v[-1], tr.w[-1]])

    scale = np.array([abs(s0[0]) + 1e-4, (abs(s0[0]) + 1e-4) * w, abs(s0[0]) + 1e-4])

    def dmap(x, j):  # d pmap / d x_j by a central difference
        h = 1e-7 * scale[j]
        sp, sm = x.copy(), x.copy()
        sp[j] += h
        sm[j] -= h
        return (pmap(sp) - pmap(sm)) / (2 * h)

    x = np.array(s0, dtype=float)
    delta = pmap(x)[0] - x[0]
    e = np.array([1.0, 0.0, 1.0])
    for _ in range(n_newton):
        g = pmap(x) - x - delta * e
        if np.max(np.abs(g / scale)) < 1e-11:
            break
        jac = np.column_stack([dmap(x, 1) - np.eye(3)[1], dmap(x, 2) - np.eye(3)[2], -e])
        step = np.linalg.solve(jac, -g)
        x[1] += step[0]
        x[2] += step[1]
        delta += step[2]
    m = np.column_stack([dmap(x, j) for j in range(3)])
    mu = np.linalg.eigvals(m)
    return np.delete(mu, int(np.argmin(np.abs(mu - 1))))


def test_floquet_multipliers_of_the_ratchet_against_the_integrators_monodromy():
    """A payload design (kv 12.7 kN/m, kh 21.9 kN/m, L0 0.1245 m, zeta 0.0025, slip force
    24.7 N, Zhat 0.18) whose ratchet branch at H = 7 has a period-doubling band near Omega 0.43
    that Hill's method on the balance's Jacobian does not see (it reports the points stable,
    with a complex multiplier of modulus 0.91, for a real one of -1.24), and a band near Omega
    1.05 that it calls unstable where the motion is stable. ``floquet_multipliers`` (the
    variational equation of the stick and slip phases along the balance's motion) against the
    monodromy of the separately written integrator's own periodic orbit (Newton on its period
    map, central differences): measured -1.23804 / -1.23835 and -0.15920 / -0.15915; the two
    orbits differ by the H = 7 truncation (6e-4 of the amplitude): bound 2e-3. The second
    multiplier is 0 (one slip phase per cycle): to rounding here, 5e-6 for the central
    differences across the switches (bound 1e-4)."""
    iso = qf.Isolator(
        m=1.0,
        kv=12709.674838173803,
        kh=21946.408610798055,
        a=0.08,
        L0=0.12451592742205239,
        slip_force=24.691074948406275,
        zeta=0.002474149653035505,
    ).with_deadweight(g=9.81)
    z, wn = 0.014683847060168445, iso.omega_n
    r = qf.frf(iso, z, omega=(0.05 * wn, 3 * wn), harmonics=7, full_harmonics=True, warn=False)
    assert r.status == "complete", r.message
    # the branch's own verdicts at its slipping points are these multipliers' (1024 steps)
    slipping = np.nonzero(~r.stuck)[0]
    mu_all = r.floquet_multipliers(slipping, steps=1024)
    assert np.array_equal(np.abs(mu_all[:, 0]) <= 1, r.stable[slipping])
    # converged in the grid: short slip phases (where a second one per cycle begins, near
    # Omega 0.350) are resolved at the turning points; measured 8e-10 against 16384 steps
    fine = r.floquet_multipliers(slipping, steps=16384)
    assert np.max(np.abs(mu_all - fine)) < 1e-8
    for target, unstable in ((0.4278, True), (1.0499, False)):
        i = int(np.argmin(abs(r.Omega - target)))
        assert abs(r.Omega[i] - target) < 1e-3 and not r.stuck[i] and r.slip_phases[i] == 1
        mu = r.floquet_multipliers(i)
        w = float(r.omega[i])
        th, _, u = r.time_signal(i, 4096)
        drift = float(r.drift_per_cycle[i])
        # the slider at t = 0: the return mapping of the balance's motion over two periods
        s_dn, s_up = iso.slip_thresholds
        uu = np.concatenate([u, u + drift]) + drift * np.concatenate([th, th]) / (2 * math.pi)
        ws = 0.0
        for v in uu:
            ws = min(max(ws, v - s_up), v - s_dn)
        u1 = float(np.dot(u, np.sin(th)) * 2 / len(th)), float(np.dot(u, np.cos(th)) * 2 / len(th))
        s0 = (float(u[0]), w * (u1[0] + drift / (2 * math.pi)), ws - 2 * drift)
        ref = _integrator_multipliers(iso, z, w, s0)
        ref = ref[np.argsort(-np.abs(ref))]
        print(target, mu, ref, "branch stable", r.stable[i])
        assert abs(mu[0] - ref[0]) < 2e-3 and abs(ref[1]) < 1e-4 and abs(mu[1]) < 1e-12
        assert (abs(mu[0]) > 1) == unstable


def test_floquet_multipliers_agree_with_hill_where_the_element_is_stuck():
    """Where the element sticks the motion is smooth and Hill's method applies: the variational
    multipliers agree with Hill's (largest modulus) at every stuck point of the paper's H = 7
    branch (measured 1.9e-8; bound 1e-6, RK4 on 4096 steps per period and Hill's own
    accuracy), and every slipping point has a multiplier 0."""
    iso = qf.Isolator.paper()
    r = qf.frf(
        iso, 0.055 * iso.a, omega=(0.05 * iso.omega_n, 1.5 * iso.omega_n), harmonics=7, warn=False
    )
    mu = r.floquet_multipliers()
    hill = np.abs(np.exp(r.floquet * (2 * np.pi / r.omega)[:, None])).max(axis=1)
    stuck = r.stuck & ~r.kink
    assert stuck.sum() > 20 and (~r.stuck).sum() > 5
    assert np.max(np.abs(np.abs(mu[stuck, 0]) - hill[stuck])) < 1e-6
    assert np.all(np.abs(mu[~r.stuck, 1]) < 1e-12)
    with pytest.raises(ValueError, match="steps"):
        r.floquet_multipliers(0, steps=8)


def test_drift_follows_the_true_global_maximum_where_two_maxima_exchange():
    """A design of the random robustness scan whose two largest maxima of u exchange on the
    sinking branch near Omega = 30.4864 rad/s (H = 5, the payload on the contact). There the
    stuck interval is empty and the drift is delta = ((u_max - s_up) + (u_min - s_dn)) / 2 -
    level. The balance once took u_max from the refined best of its 128 samples, which
    jumps between the two maxima by up to the sampling error where they exchange: the branch
    stopped short of it and was carried across as an unlocated `corner`, its nearest points
    with the maxima 4e-7 m apart. Now it runs through the kink of the true maximum (points
    with the maxima 1.2e-11 m apart). Checked against u_max and u_min of each point's own
    polynomial (every local extreme of a 2048-point grid refined by scipy's bounded
    minimisation, xatol 1e-12 rad, so a value error below 1e-20 m): 3.5e-18 m within
    0.02 rad/s of the exchange, bound 1e-12 m."""
    from scipy.optimize import brentq, minimize_scalar

    iso = qf.Isolator(
        m=1.0, kv=10253.024466501976, kh=5613.172067548444, a=0.08, L0=0.12762111818232755,
        slip_force=16.041749543985173, zeta=0.004132464416956756, static_load=9.81,
    )  # fmt: skip
    wn = iso.omega_n
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = qf.frf(iso, 0.1400810131566893 * iso.a, omega=(0.05 * wn, 3 * wn), harmonics=5,
                   full_harmonics=True)  # fmt: skip
    assert r.status == "complete"
    assert not [sp for sp in r.special if sp.kind == "corner"]

    def g(s):
        return (iso.kv + iso.kh * (1 - iso.L0 / math.sqrt(s * s + iso.a**2))) * s

    L, sf = iso.static_load, iso.slip_force
    s_up = brentq(lambda s: g(s) - (L + sf), 0.0, 1.0, xtol=1e-16)
    s_dn = brentq(lambda s: g(s) - (L - sf), -1.0, 1.0, xtol=1e-16)
    n = 2048
    grid = 2 * np.pi * np.arange(n) / n
    near = np.flatnonzero(np.abs(r.omega - 30.4864) < 0.02)
    assert near.size > 10
    worst, gaps = 0.0, []
    for i in near:
        c = r.coefficients[i]

        def u(th, c=c):
            x = c[0] - r.Z * np.sin(th)
            for j, k in enumerate(r.orders):
                x = x + c[1 + 2 * j] * np.sin(k * th) + c[2 + 2 * j] * np.cos(k * th)
            return x

        v = u(grid)
        ext = {1.0: [], -1.0: []}
        for j in range(n):
            for sign in (1.0, -1.0):
                if sign * v[j] > sign * v[j - 1] and sign * v[j] >= sign * v[(j + 1) % n]:
                    res = minimize_scalar(
                        lambda t, s=sign: -s * u(t),
                        bounds=(grid[j] - 2 * np.pi / n, grid[j] + 2 * np.pi / n),
                        method="bounded", options={"xatol": 1e-12},
                    )  # fmt: skip
                    ext[sign].append(-sign * res.fun)
        mx, mn = sorted(ext[1.0])[::-1], sorted(ext[-1.0])
        assert mx[0] - s_up > mn[0] - s_dn  # no stuck interval
        gaps.append(mx[0] - mx[1])
        want = 0.5 * ((mx[0] - s_up) + (mn[0] - s_dn)) - r.drift_per_cycle[i]
        worst = max(worst, abs(r.level[i] - want))
    assert min(gaps) < 1e-9  # the exchange lies among these points
    assert worst < 1e-12, worst
