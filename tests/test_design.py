"""Design maps: entries bit for bit equal to single ``qf.frf`` calls, metrics against
independent computations from the branch arrays, sensitivities against central differences,
bad input, executors, and the paper's slip-force study (Fig 13) as a slice of a map."""

from __future__ import annotations

import concurrent.futures as cf
import math

import numpy as np
import pytest
import qzsfric as qf

xr = pytest.importorskip("xarray")

ISO = qf.Isolator.paper()
WN = ISO.omega_n
WINDOW = (0.02 * WN, 0.4 * WN)
METRICS = list(qf._design.METRICS)


def _single(iso: qf.Isolator, z: float, window=WINDOW) -> dict[str, float]:
    return qf.frf(iso, z, window, warn=False).metrics()


@pytest.fixture(scope="module")
def small_map():
    return qf.design_map(
        ISO,
        vary={"slip_force": [5.0, 10.0, 20.0], "zeta": [0.001, 0.015]},
        Zhat=[0.035, 0.055],
        omega=WINDOW,
        progress=False,
    )


def test_map_entries_equal_single_frf_calls_bit_for_bit(small_map):
    ds = small_map
    assert list(ds["peak_T_abs"].dims) == ["slip_force", "zeta", "Zhat"]
    for sf in ds.slip_force.values:
        for ze in ds.zeta.values:
            for zh in ds.Zhat.values:
                iso = ISO.replace(slip_force=float(sf), zeta=float(ze))
                want = _single(iso, float(zh) * iso.a)
                got = ds.sel(slip_force=sf, zeta=ze, Zhat=zh)
                for m in METRICS:
                    a, b = float(got[m]), want[m]
                    # bit for bit (NaN where both have none)
                    assert a == b or (math.isnan(a) and math.isnan(b)), (m, sf, ze, zh, a, b)
                assert int(got["status"]) == 0


def test_metrics_against_the_branch_arrays():
    """Each metric recomputed independently in numpy from the FRF's arrays and special points
    (the refined special points may exceed the branch points by the refinement, never fall
    below them)."""
    iso = ISO.replace(slip_force=10.0)
    z = 0.055 * iso.a
    r = qf.frf(iso, z, WINDOW, warn=False)
    m = r.metrics()
    inw = r.in_window & r.stable
    assert m["peak_T_abs"] >= r.T_abs[inw].max()
    # the peak lies within the refinement of the best branch point: a stable stretch ends at the
    # jump-down fold, which the branch points approach to within one step (measured 2e-4)
    assert m["peak_T_abs"] <= r.T_abs[inw].max() * (1 + 1e-2)
    assert m["stroke"] >= r.U[inw].max()
    assert m["jump_down"] == r.jump_down[0]
    assert m["jump_up"] == r.jump_up[-1]
    lo = min(a for a, _ in r.slip_extents)
    hi = max(b for _, b in r.slip_extents)
    assert (m["slip_onset"], m["slip_end"]) == (lo, hi)
    assert m["slips"] == 1.0
    # isolation onset: every stable in-window point above it isolates; T_abs = 1 at the onset
    above = inw & (r.omega > m["isolation_onset"] * (1 + 1e-12))
    assert np.all(r.T_abs[above] < 1.0)
    below = inw & (r.omega < m["isolation_onset"]) & (r.T_abs >= 1.0)
    assert below.any()
    # the energy dissipated per cycle at the peak: viscous pi c w U^2 plus the area of the
    # element's steady loop, integrated from qf.hysteresis_loop (trapezoid on 20001 points,
    # relative error ~1e-8 for this smooth-but-cornered loop; 1e-6 allowed)
    pk = [s for s in r.special if abs(s.omega - m["omega_peak_T_abs"]) == 0.0]
    assert pk, "the peak is a refined special point"
    u_pk = pk[0].U
    u, f = qf.hysteresis_loop(iso, u_pk, n=20001)
    area = abs(np.trapezoid(f, u))
    e_ref = math.pi * iso.c * m["omega_peak_T_abs"] * u_pk**2 + area
    assert m["energy_at_peak"] == pytest.approx(e_ref, rel=1e-6)


def test_isolation_onset_is_a_refined_crossing():
    """Where the onset is a T_abs = 1 crossing, the residual and |X|/Z = 1 hold there: checked
    with qf.continuation.residual (the separately exposed residual) at a point rebuilt from the
    onset: solve R = 0 at that omega by scipy from the nearest branch point."""
    from scipy.optimize import fsolve

    # a stiffer-than-QZS spring (k0 = kv/2) with damping: one smooth stable branch, T_abs
    # crossing 1 near sqrt(2) sqrt(k0/m), inside the window
    iso = ISO.without_friction().replace(zeta=0.1, kh=1e4)
    z = 0.02 * iso.a
    window = (0.02 * WN, 2.0 * WN)
    r = qf.frf(iso, z, window, warn=False)
    m = r.metrics()
    w = m["isolation_onset"]
    assert window[0] < w < window[1]
    assert w == pytest.approx(math.sqrt(2 * iso.k0 / iso.m), rel=0.05)
    k = int(np.argmin(np.abs(r.omega - w)))

    def res(v):
        return qf.continuation.residual(iso, z, v[0], v[1], w)[0] / (iso.kv * z)

    xs, xc = fsolve(res, [r.Xs[k], r.Xc[k]], xtol=1e-14)
    # |X|/Z at the located omega is 1 to the Newton tolerance (measured 1e-12; 1e-9 allowed)
    assert math.hypot(xs, xc) / z == pytest.approx(1.0, abs=1e-9)


def test_failed_and_zero_size_inputs_are_refused():
    with pytest.raises(ValueError, match="vary name 'mass' is invalid: allowed names are m, kv"):
        qf.design_map(ISO, vary={"mass": [1.0]}, Zhat=[0.05], omega=WINDOW)
    with pytest.raises(ValueError, match="slip_force = \\[\\] is invalid"):
        qf.design_map(ISO, vary={"slip_force": []}, Zhat=[0.05], omega=WINDOW)
    with pytest.raises(ValueError, match="strictly increasing"):
        qf.design_map(ISO, vary={"slip_force": [20.0, 10.0]}, Zhat=[0.05], omega=WINDOW)
    with pytest.raises(ValueError, match="finite"):
        qf.design_map(ISO, vary={"zeta": [0.01, math.nan]}, Zhat=[0.05], omega=WINDOW)
    with pytest.raises(ValueError, match="exactly one of Zhat"):
        qf.design_map(ISO, vary={"zeta": [0.01]}, Zhat=[0.05], Z=[0.004], omega=WINDOW)
    with pytest.raises(ValueError, match="omega"):
        qf.design_map(ISO, vary={"zeta": [0.01]}, Zhat=[0.05], omega=(10.0, 5.0))
    with pytest.raises(ValueError, match="zeta = -0.01 is invalid"):
        qf.design_map(ISO, vary={"zeta": [-0.01, 0.01]}, Zhat=[0.05], omega=WINDOW)
    with pytest.raises(ValueError, match="too large: it needs about"):
        big = np.linspace(1.0, 2.0, 10_000)
        qf.design_map(ISO, vary={"m": big, "kv": big + 2e4}, Zhat=[0.05], omega=WINDOW)
    with pytest.raises(ValueError, match="metric 'peak' is invalid"):
        qf.design_map(ISO, vary={"zeta": [0.01]}, Zhat=[0.05], omega=WINDOW, metrics=["peak"])
    with pytest.raises(ValueError, match="harmonics = 0 is invalid"):
        qf.design_map(ISO, vary={"zeta": [0.01]}, Zhat=[0.05], omega=WINDOW, harmonics=0)


def test_map_to_dataframe_and_Z_axis():
    ds = qf.design_map(
        ISO, vary={"zeta": [0.01, 0.02]}, Z=[0.002, 0.004], omega=WINDOW, progress=False
    )
    df = ds.to_dataframe()
    assert len(df) == 4 and "peak_T_abs" in df.columns
    want = _single(ISO.replace(zeta=0.02), 0.004)["jump_down"]
    got = float(ds["jump_down"].sel(zeta=0.02, Z=0.004))
    assert got == want or (math.isnan(got) and math.isnan(want))


def test_process_pool_gives_the_local_result(small_map):
    with cf.ProcessPoolExecutor(max_workers=2) as ex:
        ds = qf.design_map(
            ISO,
            vary={"slip_force": [5.0, 10.0, 20.0], "zeta": [0.001, 0.015]},
            Zhat=[0.035, 0.055],
            omega=WINDOW,
            progress=False,
            executor=ex,
            chunk_size=5,
        )
    assert ds.equals(small_map)


def test_dask_local_cluster_gives_the_local_result(small_map):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        ds = qf.design_map(
            ISO,
            vary={"slip_force": [5.0, 10.0, 20.0], "zeta": [0.001, 0.015]},
            Zhat=[0.035, 0.055],
            omega=WINDOW,
            progress=False,
            executor=client.get_executor(),
            chunk_size=4,
        )
    assert ds.equals(small_map)


def test_fig13_is_a_slice_of_a_map():
    """The paper's Fig 13 (zeta = 0.001, Zhat = 0.045, slip forces 5..30 N) as one slice of a
    map over (slip_force, zeta, Zhat), entry for entry the single qf.frf calls; and its
    statement "smaller slip force, smaller peak, identical isolation": the peak rises strictly
    with the slip force, and above the resonance (where every design is stuck) the designs
    isolate identically."""
    forces = [5.0, 10.0, 15.0, 20.0, 30.0]
    ds = qf.design_map(
        ISO,
        vary={"slip_force": forces, "zeta": [0.001, 0.015]},
        Zhat=[0.035, 0.045],
        omega=WINDOW,
        progress=False,
    )
    sl = ds.sel(zeta=0.001, Zhat=0.045)
    for sf in forces:
        iso = ISO.replace(zeta=0.001, slip_force=sf)
        r = qf.frf(iso, 0.045 * iso.a, WINDOW, warn=False)
        assert float(sl["peak_T_abs"].sel(slip_force=sf)) == r.metrics()["peak_T_abs"]
    peaks = sl["peak_T_abs"].values
    assert np.all(np.diff(peaks) > 0), peaks
    assert np.all(sl["slips"].values == 1)
    # identical isolation, as a map over the isolation region (Omega 0.27 .. 0.4, above every
    # resonance of the slice): there the contact never slips, and the worst transmissibility
    # and the stroke do not depend on the slip force (the stuck element has no slip force in
    # it); equal to 1e-12 relative (measured: bit for bit)
    iso_ds = qf.design_map(
        ISO.replace(zeta=0.001),
        vary={"slip_force": forces},
        Zhat=[0.045],
        omega=(0.27 * WN, 0.4 * WN),
        progress=False,
    )
    assert np.all(iso_ds["slips"].values == 0)
    for m in ("peak_T_abs", "stroke"):
        v = iso_ds[m].values
        assert np.ptp(v) <= 1e-12 * v.max(), (m, v)
    assert np.all(iso_ds["peak_T_abs"].values < 0.05)


def _richardson(iso: qf.Isolator, z: float, name: str, metrics, rel: float = 1e-5, window=WINDOW):
    """Richardson-extrapolated central differences (steps h and h/2, h = rel |p|) of metrics
    of single qf.frf calls: O(h^4), where the plain central difference is O(h^2)."""
    p = z if name == "Z" else getattr(iso, name)
    h = rel * abs(p)

    def at(v: float) -> dict[str, float]:
        if name == "Z":
            return _single(iso, v, window)
        return _single(iso.replace(**{name: v}), z, window)

    r = {s: at(p + s * h) for s in (-1.0, -0.5, 0.5, 1.0)}
    out = {}
    for metric in metrics:
        d1 = (r[1.0][metric] - r[-1.0][metric]) / (2 * h)
        d2 = (r[0.5][metric] - r[-0.5][metric]) / h
        out[metric] = (4 * d2 - d1) / 3
    return out


SENS_METRICS = [
    "peak_T_abs",
    "omega_peak_T_abs",
    "jump_down",
    "jump_up",
    "isolation_onset",
    "stroke",
    "slip_onset",
    "slip_end",
    "energy_at_peak",
]


@pytest.mark.parametrize(
    ("slip", "zhat"),
    [(10.0, 0.055), (math.inf, 0.03)],
    ids=["friction", "frictionless"],
)
def test_sensitivities_against_central_differences(slip, zhat):
    """d metric / d p by the implicit-function theorem (exact derivatives: dual numbers and
    the element's analytic parameter derivatives) against Richardson-extrapolated central
    differences of single FRFs (steps 1e-5 and 5e-6 relative). Measured: the plain central
    differences at 1e-5 differ by up to 2.6e-7 (jump-up fold vs a: their O(h^2) truncation),
    the extrapolated ones by <= 2.5e-10 with friction and 2.9e-10 without (before, with
    five-point differences of 1e-4 inside the sensitivities: 2.1e-9, stroke vs L0).
    Tolerance: 1e-8 of max(|derivative|, |metric| / |p|) (the latter is the natural scale, for
    the exact zeros: every metric vs m at fixed zeta; the jump-up fold, which is stuck, vs
    slip_force). The metrics here are pinned by smooth folds, smooth peaks, the slip kink
    U = d and the T_abs = 1 crossing; a metric whose defining point changes kind between the
    two sides of a difference (e.g. the peak moving from the slip kink to a smooth peak) has
    only one-sided derivatives there, and none of the designs here sits on such a switch."""
    # slightly stiffer than exact QZS (k0 = 500 N/m), so that kh can be perturbed both ways
    # (exact QZS with kh + h is bistable, which the friction element refuses)
    iso = ISO.replace(slip_force=slip, kh=1.975e4)
    z = zhat * iso.a
    m = qf.frf(iso, z, WINDOW, warn=False).metrics(gradients=True)
    checked = 0
    for name in ["kh", "kv", "a", "L0", "zeta", "slip_force", "Z", "m"]:
        if name == "slip_force" and math.isinf(slip):
            continue
        mets = [k for k in SENS_METRICS if math.isfinite(m[k])]
        ref = _richardson(iso, z, name, mets)
        p = abs(z if name == "Z" else getattr(iso, name))
        for metric in mets:
            g = m[f"d_{metric}_d_{name}"]
            assert math.isfinite(g), (metric, name)
            scale = max(abs(ref[metric]), abs(m[metric]) / p)
            assert abs(g - ref[metric]) <= 1e-8 * scale, (metric, name, g, ref[metric])
            checked += 1
    assert checked >= 30


def test_sensitivity_at_a_fold_next_to_the_kink():
    """Exact QZS, slip force 5 N, Zhat = 0.0483: the jump-down fold is smooth and sits just
    above the slip kink (U / d - 1 = 4e-5, the slip end 1e-6 rad/s below it). Differences of
    the slip-side residual with parameter steps of 1e-4 crossed the kink (the sensitivity to
    the slip force came out 1.175 instead of 1.105); the analytic derivatives do not difference
    anything. Against Richardson-extrapolated central differences of single FRFs in the
    parameters exact QZS allows to perturb both ways (kv, kh, a, L0 would make the spring
    bistable on one side). Measured: <= 1.2e-10; tolerance 1e-8 of max(|derivative|,
    |metric| / |p|)."""
    iso = ISO.replace(slip_force=5.0)
    z = (0.015 + 10 * 0.05 / 15) * iso.a
    m = qf.frf(iso, z, WINDOW, warn=False).metrics(gradients=True)
    mets = ["jump_down", "slip_end", "peak_T_abs", "energy_at_peak"]
    for name in ["slip_force", "zeta", "Z", "m"]:
        ref = _richardson(iso, z, name, mets)
        p = abs(z if name == "Z" else getattr(iso, name))
        for metric in mets:
            g = m[f"d_{metric}_d_{name}"]
            scale = max(abs(ref[metric]), abs(m[metric]) / p)
            assert abs(g - ref[metric]) <= 1e-8 * scale, (metric, name, g, ref[metric])


def test_cancel_token_stops_a_running_map():
    """Ctrl-C in design_map cancels the core through its token: a cancelled map raises
    KeyboardInterrupt instead of returning (the remaining entries are skipped)."""
    import threading
    import time

    from qzsfric import _core
    from qzsfric._design import _core_options

    rows = np.tile(np.array(ISO._params + (0.055 * ISO.a,)), (400, 1))
    token = _core.CancelToken()
    box = {}

    def work():
        try:
            box["out"] = _core.design_map(
                rows, WINDOW, _core_options(None, WINDOW[1]), False, 1, token
            )
        except BaseException as exc:
            box["err"] = exc

    th = threading.Thread(target=work)
    t0 = time.perf_counter()
    th.start()
    time.sleep(0.05)
    token.cancel()
    th.join(30)
    assert not th.is_alive()
    assert isinstance(box.get("err"), KeyboardInterrupt)
    assert token.done() < 400
    assert time.perf_counter() - t0 < 30


def test_store_checkpoints_and_resumes(tmp_path, small_map):
    """A map with store= writes one checkpoint per chunk; after losing a chunk and damaging
    another, the rerun recomputes those and gives the uninterrupted result; a store of other
    settings is refused."""
    kw = dict(
        vary={"slip_force": [5.0, 10.0, 20.0], "zeta": [0.001, 0.015]},
        Zhat=[0.035, 0.055],
        omega=WINDOW,
        progress=False,
        chunk_size=5,
    )
    ds = qf.design_map(ISO, store=tmp_path, **kw)
    assert ds.equals(small_map)
    chunks = sorted(tmp_path.glob("chunk_*.npz"))
    assert len(chunks) == 3
    chunks[0].unlink()
    chunks[1].write_bytes(b"damaged")
    again = qf.design_map(ISO, store=tmp_path, **kw)
    assert again.equals(small_map)
    assert len(sorted(tmp_path.glob("chunk_*.npz"))) == 3
    with pytest.raises(ValueError, match="holds a map with other settings"):
        qf.design_map(ISO.replace(m=2.0), store=tmp_path, **kw)


def test_a_peak_at_the_window_start_is_the_edge_value_whichever_side_of_w_min_the_start_rounds():
    """The branch's first point is w_min up to the rounding of the continuation's omega
    scaling (w_min / ws * ws): on about a tenth of random windows it lies one ulp below or
    above. Two designs of a random scan of the sensitivities, whose largest stable T_abs is
    the window start. One ulp below, the point used to drop out of the window (the peak came
    from the second point, 8e-5 lower, with NaN sensitivities); one ulp above, it lost its
    edge condition (NaN sensitivities). Now both are the edge value with the edge derivative:
    against the same design with w_min moved down one ulp (where the start is exact) to
    1e-12 relative (measured 4e-16), and against a central difference of T_abs at the start
    (step 1e-5 zeta, truncation ~1e-10 relative: bound 1e-7; measured 7e-10)."""
    iso = qf.Isolator(
        m=2.606663080998625, kv=51051.561671414456, kh=26061.394499535087, a=0.10402457180497895,
        L0=0.30726858123826445, slip_force=71.07687258614119, zeta=0.017564513501355603,
    )  # fmt: skip
    z, win = 0.0011025480888316693, (6.724033009562194, 59.58827596811368)
    r = qf.frf(iso, z, win, warn=False)
    assert r.omega[0] < win[0]  # the start rounded one ulp below w_min
    m = r.metrics(gradients=True)
    assert m["peak_T_abs"] == r.T_abs[0]
    exact = qf.frf(iso, z, (np.nextafter(win[0], 0.0), win[1]), warn=False)
    assert exact.omega[0] == np.nextafter(win[0], 0.0)
    me = exact.metrics(gradients=True)
    for k in ("d_peak_T_abs_d_zeta", "d_peak_T_abs_d_kv", "d_peak_T_abs_d_Z"):
        assert m[k] == pytest.approx(me[k], rel=1e-12), k

    iso = qf.Isolator(
        m=4.339458047526886, kv=2571.989362401526, kh=2043.5462528050978, a=0.09718957689879204,
        L0=0.21897885359385347, slip_force=24.405728691577448, zeta=0.27401397579623843,
    )  # fmt: skip
    z, win = 0.001202412390670057, (0.6671952422540093, 25.206097655060034)
    r = qf.frf(iso, z, win, warn=False)
    assert r.omega[0] > win[0]  # one ulp above
    m = r.metrics(gradients=True)
    assert m["omega_peak_T_abs"] == r.omega[0]
    h = 1e-5 * iso.zeta
    fd = (
        qf.frf(iso.replace(zeta=iso.zeta + h), z, win, warn=False).T_abs[0]
        - qf.frf(iso.replace(zeta=iso.zeta - h), z, win, warn=False).T_abs[0]
    ) / (2 * h)
    assert m["d_peak_T_abs_d_zeta"] == pytest.approx(fd, rel=1e-7)


def test_isolation_onset_on_a_fold_reported_twice_takes_the_fold_condition():
    """A design of the random sensitivity scan whose isolation onset is the jump-down fold,
    which the branch also reports as a stability loss 6e-13 rad/s away (the two refinements
    round differently). The onset took the larger omega, the stability-loss copy, which has
    no defining condition: NaN sensitivities (in 198 of about 500 onsets at a smooth fold).
    Of candidates equal to rounding the one with a condition wins: the onset is the fold,
    with d jump_down / d m, against a central difference (step 1e-5 m) to 1e-7 relative
    (measured 1.7e-9)."""
    iso = qf.Isolator(
        m=0.5419707372829592, kv=6102.050003445344, kh=1256.1509115802853, a=0.0657451072450419,
        L0=0.3832894294397919, slip_force=18.648691942783433, zeta=0.006771988248997385,
    )  # fmt: skip
    z, win = 0.0012991423732533042, (0.6387127119635513, 158.03913744336134)
    r = qf.frf(iso, z, win, warn=False)
    m = r.metrics(gradients=True)
    kinds = {s.kind for s in r.special if abs(s.omega - m["jump_down"]) < 1e-9 * s.omega}
    assert kinds == {"fold_jump_down", "stability_loss"}
    assert m["isolation_onset"] == m["jump_down"]
    assert m["d_isolation_onset_d_m"] == m["d_jump_down_d_m"]
    h = 1e-5 * iso.m
    fd = (
        qf.frf(iso.replace(m=iso.m + h), z, win, warn=False).metrics()["isolation_onset"]
        - qf.frf(iso.replace(m=iso.m - h), z, win, warn=False).metrics()["isolation_onset"]
    ) / (2 * h)
    assert m["d_isolation_onset_d_m"] == pytest.approx(fd, rel=1e-7)


def test_isolation_onset_at_a_flat_crossing_does_not_flicker():
    """A heavily damped near-QZS design of the random sensitivity scan whose T_abs stays within
    1e-3 of 1 at low frequency: the crossing of T_abs = 1 is flat, so its omega is
    ill-conditioned and the Newton steps of the crossing stayed above their 1e-14 tolerance
    for some parameter values; the crossing was dropped and the onset fell back to the branch
    point before it (1.961 instead of 2.111 rad/s, NaN sensitivity) under changes of L0 of
    1e-12 relative. Now an iterate whose scaled residual is at rounding level (< 1e-12) is the
    crossing. Checked: at L0 (1 + e), e in -1e-9 .. 1e-9, the onset moves by its own reported
    derivative times the change (measured to 3.1e-12 rad/s; bound 1e-9 rad/s)."""
    iso = qf.Isolator(
        m=3.2016665762735004, kv=18393.316443626427, kh=4836.861765976535, a=0.08682619827890105,
        L0=0.4168757890585349, slip_force=math.inf, zeta=0.2854652058608022,
    )  # fmt: skip
    z, win = 0.00287231644011848, (1.0481158638913222, 67.01725416565249)
    m0 = qf.frf(iso, z, win, warn=False).metrics(gradients=True)
    d = m0["d_isolation_onset_d_L0"]
    assert 2.11 < m0["isolation_onset"] < 2.112 and math.isfinite(d)
    for e in (-1e-9, -1e-12, 1e-12, 1e-9):
        m = qf.frf(iso.replace(L0=iso.L0 * (1 + e)), z, win, warn=False).metrics(gradients=True)
        assert m["isolation_onset"] == pytest.approx(
            m0["isolation_onset"] + d * iso.L0 * e, rel=0, abs=1e-9
        ), e
        assert m["d_isolation_onset_d_L0"] == pytest.approx(d, rel=1e-4), e
