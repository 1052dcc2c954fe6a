"""Design maps at harmonics > 1: entries bit for bit equal to ``qf.frf(..., harmonics=H)
.metrics()`` (in process, over an executor, through a store), the multi-harmonic metrics
against independent computations (an event-located stepped sine; the closed-form
single-harmonic balance for the AFT path at H = 1), and the refusals (gradients, full set)."""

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
SF = [5.0, 10.0]
ZH = [0.035, 0.055]


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


@pytest.fixture(scope="module", params=[3, 5])
def mhb_map(request):
    h = request.param
    ds = qf.design_map(
        ISO, vary={"slip_force": SF}, Zhat=ZH, omega=WINDOW, harmonics=h, progress=False
    )
    return h, ds


def test_entries_equal_single_multi_harmonic_frf_calls_bit_for_bit(mhb_map):
    h, ds = mhb_map
    assert ds.attrs["harmonics"] == h
    assert (ds["status"].values == 0).all()
    for i, sf in enumerate(SF):
        d = ISO.replace(slip_force=sf)
        for j, zh in enumerate(ZH):
            r = qf.frf(d, zh * d.a, WINDOW, harmonics=h, warn=False)
            m = r.metrics()
            for k, v in m.items():
                got = float(ds[k].values[i, j])
                assert _same(got, v), (h, sf, zh, k, got, v)
            # the metrics read the first harmonic of the multi-harmonic branch
            st = r.stable & r.in_window
            assert m["peak_T_abs"] >= r.T_abs[st].max()
            assert m["stroke"] >= r.U[st].max()
            assert math.isnan(m["energy_at_peak"])  # single-harmonic formula: not defined
            assert m["slips"] == 1.0  # every design here slips before its fold


def test_executor_threads_and_store_give_the_in_process_result(mhb_map, tmp_path):
    h, ds = mhb_map
    kw = dict(vary={"slip_force": SF}, Zhat=ZH, omega=WINDOW, harmonics=h, progress=False)
    with cf.ThreadPoolExecutor(2) as ex:
        de = qf.design_map(ISO, executor=ex, chunk_size=1, **kw)
    assert de.equals(ds)
    assert qf.design_map(ISO, threads=1, **kw).equals(ds)
    st = qf.design_map(ISO, store=tmp_path / "s", chunk_size=2, **kw)
    assert st.equals(ds)
    # the store of another H is refused (its key holds the harmonics)
    other = 5 if h == 3 else 3
    with pytest.raises(ValueError, match="holds a map with other settings"):
        qf.design_map(ISO, store=tmp_path / "s", chunk_size=2, **{**kw, "harmonics": other})


def test_h5_peak_against_an_event_located_stepped_sine():
    """peak_T_abs of the H = 5 map against the first harmonic |X1|/Z of a stepped sine swept
    up to omega_peak_T_abs (event-located integration, rtol 1e-8, each step repeated until
    |X1| changes by < 1e-9): it follows the upper branch to the peak, which sits at the slip
    onset before the fold. Measured |H5/sweep - 1| = 1.8e-4 (slip force 5 N, Zhat 0.035) and
    1.6e-4 (10 N, 0.055), the harmonic truncation (H = 9: 1.0e-4, 3.7e-5); bound 5e-4.
    The single-harmonic balance misses by 3.6e-2 and 4.8e-2, so the check discriminates."""
    ds = qf.design_map(
        ISO, vary={"slip_force": SF}, Zhat=ZH, omega=WINDOW, harmonics=5, progress=False
    )
    for sf, zh in [(5.0, 0.035), (10.0, 0.055)]:
        e = ds.sel(slip_force=sf, Zhat=zh)
        d = ISO.replace(slip_force=sf)
        z = zh * d.a
        wp = float(e["omega_peak_T_abs"])
        sw = qf.stepped_sine(
            d,
            z,
            np.linspace(0.05 * WN, wp, 12),
            settle_cycles=20,
            record_cycles=5,
            until_converged=True,
            conv_tol=1e-9,
            max_cycles=400,
        )
        ta = float(sw.T_abs[-1])
        assert abs(float(e["peak_T_abs"]) / ta - 1) < 5e-4, (sf, zh, float(e["peak_T_abs"]), ta)
        h1 = qf.frf(d, z, WINDOW, warn=False).metrics()["peak_T_abs"]
        assert abs(h1 / ta - 1) > 2e-2


def test_aft_path_at_h1_matches_the_closed_form_metrics():
    """FRF.metrics() of the AFT branch at H = 1 (``aft=True``: the multi-harmonic residual,
    its Newton for the T_abs = 1 crossing) against the closed-form single-harmonic metrics.
    Stuck everywhere (zeta 0.03, Zhat 0.065; the isolation onset is a smooth crossing):
    measured relative differences <= 1.2e-15 (the AFT of a smooth loop converges
    exponentially in the samples); bound 1e-12. Slipping (5 N, Zhat 0.035): the AFT sampling
    error of the slip kink; measured <= 3e-7, except omega_peak_T_rel 3.1e-5 (a flat
    maximum: its frequency moves by the sampling error over the curvature); bound 1e-4."""
    cases = [
        (ISO.replace(zeta=0.03), 0.065, 1e-12),
        (ISO.replace(slip_force=5.0), 0.035, 1e-4),
    ]
    for d, zh, tol in cases:
        a = qf.frf(d, zh * d.a, WINDOW, warn=False).metrics()
        b = qf.frf(d, zh * d.a, WINDOW, harmonics=1, aft=True, warn=False).metrics()
        for k in a:
            if k == "energy_at_peak":
                assert math.isnan(b[k])
                continue
            if math.isnan(a[k]):
                assert math.isnan(b[k]), k
                continue
            assert abs(b[k] - a[k]) <= tol * abs(a[k]), (zh, k, a[k], b[k])
    assert a["isolation_onset"] > WINDOW[0]


def test_refusals_at_harmonics_above_one():
    kw = dict(vary={"slip_force": [10.0]}, Zhat=[0.05], omega=WINDOW, progress=False)
    with pytest.raises(ValueError, match="gradients = True is invalid with harmonics = 3"):
        qf.design_map(ISO, harmonics=3, gradients=True, **kw)
    for bad in (0, 201, 2.5, True):
        with pytest.raises(ValueError, match=f"harmonics = {bad!r} is invalid"):
            qf.design_map(ISO, harmonics=bad, **kw)
    r = qf.frf(ISO, 0.05 * ISO.a, WINDOW, harmonics=3, warn=False)
    with pytest.raises(ValueError, match="gradients = True is invalid for a multi-harmonic"):
        r.metrics(gradients=True)
    full = qf.frf(ISO, 0.05 * ISO.a, WINDOW, harmonics=2, full_harmonics=True, warn=False)
    with pytest.raises(ValueError, match="full_harmonics = True"):
        full.metrics()


def test_cancel_token_stops_a_running_multi_harmonic_map():
    """Ctrl-C at H = 5: the token stops the core within one continuation's poll (0.2 s of
    wall time plus one point), not after the 40 entries (about 2 s here on one thread)."""
    import threading
    import time

    from qzsfric import _core
    from qzsfric._design import _core_options

    rows = np.tile(np.array(ISO._params + (0.055 * ISO.a,)), (40, 1))
    opts = _core_options(None, WINDOW[1])
    opts.harmonics = 5
    token = _core.CancelToken()
    box = {}

    def work():
        try:
            box["out"] = _core.design_map(rows, WINDOW, opts, False, 1, token)
        except BaseException as exc:
            box["err"] = exc

    th = threading.Thread(target=work)
    th.start()
    time.sleep(0.1)
    t0 = time.perf_counter()
    token.cancel()
    th.join(30)
    assert not th.is_alive()
    assert isinstance(box.get("err"), KeyboardInterrupt)
    assert token.done() < 40
    assert time.perf_counter() - t0 < 5
