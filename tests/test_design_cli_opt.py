"""The design command line and the design optimiser: the CLI's NetCDF equals the map computed
in Python, and optima checked against dense brute-force grids of the same objective."""

from __future__ import annotations

import math

import numpy as np
import pytest
import qzsfric as qf
from _exact_csv import read_csv
from qzsfric.cli import main

xr = pytest.importorskip("xarray")

ISO = qf.Isolator.paper()
WN = ISO.omega_n
G = 9.80665


def test_design_example_is_printed_and_runs(tmp_path, capsys):
    assert main(["design", "--example"]) == 0
    text = capsys.readouterr().out
    assert "[vary]" in text and "[constraints]" in text
    cfg = tmp_path / "study.toml"
    # the shipped example on a coarser grid (3 x 2 x 3) so that the test stays short
    text = text.replace("num = 11 }", "num = 3 }")
    cfg.write_text(text)
    out = tmp_path / "out"
    assert main(["design", "--config", str(cfg), "--out", str(out), "--quiet"]) == 0
    ds = xr.open_dataset(out / "design_map.nc", engine="scipy")
    want = qf.design_map(
        ISO.replace(zeta=0.001),
        vary={"slip_force": np.linspace(5, 30, 3), "zeta": [0.001, 0.005]},
        Zhat=np.linspace(0.015, 0.065, 3),
        omega=(0.02 * WN, 0.4 * WN),
        progress=False,
    )
    for m in ("peak_T_abs", "isolation_onset", "stroke", "jump_down"):
        np.testing.assert_array_equal(ds[m].values, want[m].values)
    summary = (out / "summary.md").read_text()
    assert "Grid optimum" in summary
    for m in ("peak_T_abs", "isolation_onset", "stroke"):
        assert (out / f"contour_{m}.png").stat().st_size > 5000
    # the example asks for two objectives: the front's rows are exactly the admissible designs
    # (worst case over Zhat) that no other admissible design beats in both, by brute force
    assert "Pareto front" in summary
    assert (out / "pareto_front.png").stat().st_size > 5000
    # round-trip parsing: the CSV holds shortest-repr floats, which the default parser of
    # pandas 2.x may read one ulp off (pandas 3 reads them exactly)
    front = read_csv(out / "pareto_front.csv")
    worst = want[["peak_T_abs", "stroke"]].max(dim="Zhat")
    ok = (
        (want["isolation_onset"] <= 60.0).all(dim="Zhat")
        & (want["stroke"] <= 0.025).all(dim="Zhat")
        & (want["slip_force"] >= 1.05 * ISO.m * G)
        & want["peak_T_abs"].notnull().all(dim="Zhat")
    )
    pts = [
        (
            float(sf),
            float(z),
            float(worst["peak_T_abs"].sel(slip_force=sf, zeta=z)),
            float(worst["stroke"].sel(slip_force=sf, zeta=z)),
        )
        for sf in want["slip_force"].values
        for z in want["zeta"].values
        if bool(ok.sel(slip_force=sf, zeta=z))
    ]
    brute = sorted(
        p
        for p in pts
        if not any(q[2] <= p[2] and q[3] <= p[3] and (q[2] < p[2] or q[3] < p[3]) for q in pts)
    )
    got = sorted(map(tuple, front[["slip_force", "zeta", "peak_T_abs", "stroke"]].to_numpy()))
    assert len(got) >= 1 and got == brute


def test_design_cli_bad_config_is_one_line(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(
        "[vary]\nslip_force = { min = 30.0, max = 5.0, num = 3 }\n[excitation]\nZhat = [0.05]\n"
    )
    assert main(["design", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "empty or reversed" in err[0]


def test_optimum_against_a_brute_force_grid():
    """Least worst-case peak over Zhat in [0.035, 0.055] with slip_force >= 1.05 m g: SLSQP with
    the implicit-function gradients and the global search, against a grid of 0.25 N steps of
    the same objective (worst case over the same 3 amplitudes): both within one grid step of the
    grid's optimum, and no worse than it (the grid's value at its own best point, 1e-9 slack)."""
    exc = {"Zhat": (0.035, 0.055)}
    cons = {"slip_force_over_deadweight": 1.05}
    bounds = {"slip_force": (5.0, 30.0)}
    grid = np.arange(5.0, 30.0 + 1e-9, 0.25)
    ds = qf.design_map(
        ISO,
        vary={"slip_force": grid},
        Zhat=np.linspace(0.035, 0.055, 3),
        omega=(0.02 * WN, 0.4 * WN),
        progress=False,
    )
    worst = ds["peak_T_abs"].max(dim="Zhat").values
    ok = grid >= 1.05 * ISO.m * G
    k = int(np.argmin(np.where(ok, worst, np.inf)))
    for method in ("slsqp", "global"):
        res = qf.optimize_design(
            ISO, bounds=bounds, excitation=exc, constraints=cons, n_amplitudes=3, method=method
        )
        assert abs(res.x["slip_force"] - grid[k]) <= 0.25, (method, res.x, grid[k])
        assert res.fun <= worst[k] + 1e-9 * worst[k]
        assert res.x["slip_force"] >= 1.05 * ISO.m * G * (1 - 1e-9)
        assert res.isolator.slip_force == res.x["slip_force"]
        assert len(res.history) >= 2
    assert "slip_force_over_deadweight" in res.active or method == "global"


def test_infeasible_deadweight_constraint_says_by_how_much():
    with pytest.raises(
        ValueError,
        match="infeasible: the largest slip force 8 N is 2.297 N below 1.05 x the deadweight",
    ):
        qf.optimize_design(
            ISO,
            bounds={"slip_force": (5.0, 8.0)},
            excitation={"Zhat": (0.035, 0.055)},
            constraints={"slip_force_over_deadweight": 1.05},
        )


def test_pareto_front_is_non_dominated():
    pf = qf.pareto_front(
        ISO,
        vary={"slip_force": np.linspace(5, 30, 6), "zeta": [0.001, 0.015, 0.05]},
        excitation={"Zhat": (0.035, 0.055)},
        objectives=("peak_T_abs", "stroke"),
        n_amplitudes=2,
    )
    a, b = pf["peak_T_abs"].to_numpy(), pf["stroke"].to_numpy()
    assert len(pf) >= 1 and np.all(np.diff(a) >= 0)
    for i in range(len(pf)):
        assert not np.any((a <= a[i]) & (b <= b[i]) & ((a < a[i]) | (b < b[i])))
    assert math.isfinite(a[0])


def test_plot_pareto_draws_the_fronts_points():
    """plot_pareto draws exactly the front's points (the designs no other design of an
    independently computed map beats in worst-case peak and worst-case stroke, by brute force),
    in the order of the x objective, over every design of the map (grey)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from qzsfric._optimize import front_of_map

    vary = {"slip_force": np.linspace(5, 30, 6), "zeta": [0.001, 0.015, 0.05]}
    pf = qf.pareto_front(
        ISO,
        vary=vary,
        excitation={"Zhat": (0.035, 0.055)},
        objectives=("peak_T_abs", "stroke"),
        n_amplitudes=2,
    )
    assert pf.attrs["objectives"] == ["peak_T_abs", "stroke"]
    ds = qf.design_map(
        ISO, vary=vary, Zhat=[0.035, 0.055], omega=(0.02 * WN, 0.4 * WN), progress=False
    )
    a = ds["peak_T_abs"].max(dim="Zhat").values.ravel()
    b = ds["stroke"].max(dim="Zhat").values.ravel()
    dom = [
        bool(np.any((a <= a[i]) & (b <= b[i]) & ((a < a[i]) | (b < b[i])))) for i in range(a.size)
    ]
    brute = sorted((a[i], b[i]) for i in range(a.size) if not dom[i])
    assert len(brute) >= 2  # the two objectives compete on this grid
    _, every = front_of_map(ds, ("peak_T_abs", "stroke"), "Zhat")
    fig, ax = plt.subplots()
    assert qf.plot_pareto(pf, ax=ax, designs=every) is ax
    grey, line = ax.lines
    np.testing.assert_array_equal(line.get_xydata(), np.array(brute))
    np.testing.assert_array_equal(np.sort(grey.get_xydata()[:, 0]), np.sort(a))
    assert ax.get_xlabel() == "peak_T_abs" and ax.get_ylabel() == "stroke [m]"
    # other columns on the axes, and a bad one refused in one line naming it
    ax2 = qf.plot_pareto(pf, x="slip_force", y="peak_T_abs")
    np.testing.assert_array_equal(
        ax2.lines[0].get_xydata(), pf.sort_values("slip_force")[["slip_force", "peak_T_abs"]]
    )
    with pytest.raises(ValueError, match="x = 'nope' is invalid"):
        qf.plot_pareto(pf, x="nope")
    plt.close("all")


def test_static_load_can_be_varied_and_enters_the_deadweight_constraint():
    """static_load (from the deadweight model) is a map dimension; the single-harmonic balance
    does not read it, so every metric is constant along it (bit for bit, as qf.frf), and the
    deadweight constraint uses it: with a static load of 12 N the least admissible slip force
    is 1.05 x 12 N = 12.6 N instead of 1.05 m g."""
    ds = qf.design_map(
        ISO,
        vary={"static_load": [0.0, 5.0, 12.0]},
        Zhat=[0.045],
        omega=(0.02 * WN, 0.4 * WN),
        progress=False,
    )
    v = ds["peak_T_abs"].values.ravel()
    assert (
        v[0]
        == v[1]
        == v[2]
        == qf.frf(ISO, 0.045 * ISO.a, (0.02 * WN, 0.4 * WN)).metrics()["peak_T_abs"]
    )
    res = qf.optimize_design(
        ISO.replace(static_load=12.0),
        bounds={"slip_force": (5.0, 30.0)},
        excitation={"Zhat": (0.035, 0.055)},
        n_amplitudes=3,
        constraints={"slip_force_over_deadweight": 1.05},
    )
    assert res.x["slip_force"] == pytest.approx(12.6, rel=1e-6)
    assert "slip_force_over_deadweight" in res.active


def test_infeasible_stroke_limit_is_reported_with_the_miss():
    """A stroke limit no design within the bounds meets: the result says so, naming the
    constraint and by how much the best design found misses it (its worst-case stroke minus
    the limit, recomputed here from the map of that design)."""
    res = qf.optimize_design(
        ISO,
        bounds={"slip_force": (10.5, 30.0)},
        excitation={"Zhat": (0.035, 0.055)},
        n_amplitudes=2,
        constraints={"stroke_max": 1e-4},
        n_start=3,
        maxiter=5,
    )
    assert not res.success
    ds = qf.design_map(
        res.isolator,
        vary={"slip_force": [res.isolator.slip_force]},
        Zhat=[0.035, 0.055],
        omega=(0.02 * WN, 0.4 * WN),
        progress=False,
    )
    miss = float(ds["stroke"].max()) - 1e-4
    assert res.message.startswith("infeasible: at the best design found stroke_max = 0.0001 missed")
    assert f"{miss:.4g} m" in res.message


def _ratchets_brute_force(design, zhats, window):
    """True when some stable point in the window of the single-harmonic FRF (qf.frf's
    continuation through the folds, marks from the stretch against the static load's slip
    thresholds) ratchets at one of the amplitudes: an independent path from the stuck
    oscillator's amplitude equation that ratchet_free_amplitude solves."""
    for zh in zhats:
        r = qf.frf(design, float(zh) * design.a, window, warn=False)
        inside = (r.omega >= window[0]) & (r.omega <= window[1])  # the branch may run past
        if bool(np.any(r.ratchets & r.stable & inside)):
            return True
    return False


def test_ratchet_free_margin_against_brute_force_frf_marks():
    """Where ratchet_margin >= 0 no FRF at any amplitude of the range ratchets on a stable
    point in the window (brute force on a small grid of slip forces x largest amplitude; the
    weight-carrying Table 1 isolator, zeta = 0.015, Omega 0.02..0.4). The converse is not
    asserted: the margin counts every stable state of the stuck oscillator, the FRF only the
    branch continued from w_min. Measured on this grid (margins -0.32 .. 1.14, none within
    3 %): the 7 designs with margin >= 0 are ratchet-free by the FRF; of the 5 with margin < 0,
    4 ratchet by the FRF, one does not (slip force 185 N, Zhat up to 0.05: margin -0.13, the
    FRF's stable U stays at 0.0396 m, below the threshold 0.0405 m, in the window). Designs
    within 3 % of the boundary are skipped: the FRF marks only its discrete points (steps of
    about 1 % in U near the resonance)."""
    from qzsfric._optimize import ratchet_margin

    iso = ISO.with_deadweight()
    window = (0.02 * WN, 0.4 * WN)
    free, agree_neg, neg = 0, 0, 0
    for sf in (10.5, 150.0, 185.0, 200.0):
        for zmax in (0.03, 0.04, 0.05):
            d = iso.replace(slip_force=sf)
            m = ratchet_margin(d, window, zmax * d.a)
            if abs(m) < 0.03:
                continue
            brute = _ratchets_brute_force(d, np.linspace(0.01, zmax, 4), window)
            if m >= 0:
                assert not brute, (sf, zmax, m)
                free += 1
            else:
                neg += 1
                agree_neg += brute
    assert free == 7 and neg == 5 and agree_neg == 4


def test_optimize_design_ratchet_free_against_a_grid():
    """With ratchet_free the optimum is a design that ratchets at no amplitude of the range
    (brute force, FRF marks) while the unconstrained optimum ratchets; its worst-case peak is
    no worse than the best ratchet-free design of a grid of slip forces (1e-9 slack). A
    ratchet-free design never slips, so its peak does not depend on the slip force: the
    objective is flat over the admissible region and the check is the grid's value."""
    from qzsfric._optimize import ratchet_margin

    iso = ISO.with_deadweight()
    window = (0.02 * WN, 0.4 * WN)
    zs = np.linspace(0.01, 0.04, 3)
    kw = dict(
        bounds={"slip_force": (10.5, 200.0)}, excitation={"Zhat": (0.01, 0.04)}, n_amplitudes=3
    )
    free = qf.optimize_design(iso, constraints={"ratchet_free": True}, n_start=5, **kw)
    assert not _ratchets_brute_force(free.isolator, zs, window)
    assert ratchet_margin(free.isolator, window, 0.04 * iso.a) >= 0
    plain = qf.optimize_design(iso, n_start=5, **kw)
    assert _ratchets_brute_force(plain.isolator, zs, window)
    assert plain.fun < free.fun
    grid = [190.0, 195.0, 200.0]
    best = min(
        float(
            qf.design_map(iso, vary={"slip_force": [sf]}, Zhat=zs, omega=window, progress=False)[
                "peak_T_abs"
            ].max()
        )
        for sf in grid
        if not _ratchets_brute_force(iso.replace(slip_force=sf), zs, window)
    )
    assert free.fun <= best + 1e-9


def test_ratchet_free_bad_input_is_one_line():
    kw = dict(bounds={"slip_force": (10.5, 30.0)}, excitation={"Zhat": (0.01, 0.04)})
    with pytest.raises(ValueError, match="ratchet_free needs a static load: static_load = 0.0"):
        qf.optimize_design(ISO, constraints={"ratchet_free": True}, **kw)
    with pytest.raises(ValueError, match="ratchet_free = 0.5 is invalid"):
        qf.optimize_design(ISO.with_deadweight(), constraints={"ratchet_free": 0.5}, **kw)


def test_white_noise_rms_objective_with_common_random_numbers():
    """Mean RMS absolute acceleration under white noise (S0 = 1 (m/s^2)^2/Hz, 1..100 Hz, 8
    runs of 4 s at 1 kHz, seed 0), minimised over slip force 5..20 N with slip_force >=
    1.05 m g: against a brute-force grid of Monte Carlo campaigns with the same seed (0.5 N
    steps from the bound 1.05 m g = 10.297 N), the optimum is within one step of the grid's
    best admissible point and no worse than it (1e-9 slack); fun_error is the standard error of
    the runs' RMS (the same campaign recomputed independently). Common random numbers make
    the objective smooth: moving the slip force by 0.01 N changes the mean by far less than
    its sampling error (measured: 0.0028 against 0.126 m/s^2, while another seed moves it by
    0.17; asserted below 0.2 of the error)."""
    wn = {"S0": 1.0, "band": (1.0, 100.0), "duration": 4.0, "fs": 1000.0, "seed": 0}
    res = qf.optimize_design(
        ISO,
        bounds={"slip_force": (5.0, 20.0)},
        excitation={"white_noise": {**wn, "n_runs": 8}},
        objective="rms_acc",
        constraints={"slip_force_over_deadweight": 1.05},
    )
    sf_min = 1.05 * ISO.m * G

    def campaign(sf):
        return qf.monte_carlo(ISO.replace(slip_force=sf), 8, progress=False, **wn).rms

    grid = sf_min + 0.5 * np.arange(5)
    vals = [float(np.mean(campaign(sf))) for sf in grid]
    best = int(np.argmin(vals))
    assert abs(res.x["slip_force"] - grid[best]) <= 0.5 + 1e-9
    assert res.fun <= vals[best] + 1e-9
    assert "slip_force_over_deadweight" in res.active and res.success
    rms = campaign(res.x["slip_force"])
    assert res.fun == pytest.approx(float(np.mean(rms)), rel=1e-12)
    assert res.fun_error == pytest.approx(float(np.std(rms, ddof=1) / np.sqrt(8)), rel=1e-12)
    step = abs(float(np.mean(campaign(res.x["slip_force"] + 0.01))) - res.fun)
    assert step < 0.2 * res.fun_error


def test_white_noise_objective_bad_input_is_one_line():
    wn = {"white_noise": {"S0": 1.0, "n_runs": 4}}
    with pytest.raises(ValueError, match="objective = 'peak_T_abs' is invalid with white-noise"):
        qf.optimize_design(ISO, bounds={"slip_force": (5.0, 20.0)}, excitation=wn)
    with pytest.raises(ValueError, match="constraint 'stroke_max' is invalid with white-noise"):
        qf.optimize_design(
            ISO,
            bounds={"slip_force": (5.0, 20.0)},
            excitation=wn,
            objective="rms_acc",
            constraints={"stroke_max": 0.01},
        )
    with pytest.raises(ValueError, match="white_noise key 'S1' is invalid"):
        qf.optimize_design(
            ISO,
            bounds={"slip_force": (5.0, 20.0)},
            excitation={"white_noise": {"S1": 1.0}},
            objective="rms_acc",
        )


_STUDY = """
[isolator]
static_load = 5.0
[vary]
slip_force = [8.0, 20.0, 30.0]
[excitation]
Zhat = [0.02, 0.035]
[constraints]
ratchet_free = true
[white_noise]
S0 = 1.0
band = [1.0, 100.0]
duration = 2.0
fs = 500.0
n_runs = 3
seed = 0
[plot]
metrics = ["peak_T_abs"]
x = "slip_force"
y = "Zhat"
objective = "rms_acc"
objectives = ["peak_T_abs", "rms_acc"]
"""


def test_design_cli_ratchet_free_and_white_noise_objective(tmp_path):
    """The CLI's ratchet-free constraint and white-noise objective on a tiny study (3 slip
    forces x 2 amplitudes, static load 5 N, 3 runs of 2 s): rms_acc and its sampling error
    equal Monte Carlo campaigns recomputed with the same seed for each design (rel 1e-12: the
    same runs), the ratchet-free amplitude equals ratchet_free_over_window, and the reported
    optimum is the brute-force least rms_acc among the designs ratchet-free up to the largest
    amplitude."""
    from qzsfric._ratchet import ratchet_free_over_window

    cfg = tmp_path / "study.toml"
    cfg.write_text(_STUDY)
    out = tmp_path / "out"
    assert main(["design", "--config", str(cfg), "--out", str(out), "--quiet"]) == 0
    ds = xr.open_dataset(out / "design_map.nc", engine="scipy")
    base = ISO.replace(static_load=5.0)
    window = (0.02 * WN, 0.4 * WN)
    wn = {"S0": 1.0, "band": (1.0, 100.0), "duration": 2.0, "fs": 500.0, "seed": 0}
    ok = []
    for i, sf in enumerate([8.0, 20.0, 30.0]):
        d = base.replace(slip_force=sf)
        rms = np.asarray(qf.monte_carlo(d, 3, progress=False, **wn).rms)
        assert float(ds["rms_acc"][i]) == pytest.approx(rms.mean(), rel=1e-12)
        err = rms.std(ddof=1) / np.sqrt(3)
        assert float(ds["rms_acc_error"][i]) == pytest.approx(err, rel=1e-12)
        zf = ratchet_free_over_window(d, window)[0]
        assert float(ds["ratchet_free_Z"][i]) == pytest.approx(zf, rel=1e-12)
        assert float(ds["Z_max"][i]) == pytest.approx(0.035 * d.a, rel=1e-15)
        if zf >= 0.035 * d.a:
            ok.append((float(rms.mean()), sf, float(err)))
    summary = (out / "summary.md").read_text()
    assert "rms_acc_error is its sampling error" in summary
    assert ok, "the study should have an admissible design"
    val, sf, err = min(ok)
    assert f"slip_force = {sf:g}, rms_acc = {val:.4g}." in summary
    assert f"rms_acc = {val:.5g} +- {err:.2g} m/s^2" in summary
    assert "- ratchet_free (factor 1): ratchet-free up to" in summary
    assert (out / "pareto_front.png").stat().st_size > 5000


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("n_runs = 3", "runs = 3"), "unknown key 'runs' in [white_noise]; allowed: S0, band"),
        (("n_runs = 3", "n_runs = 1"), "[white_noise] n_runs = 1 is invalid"),
        (("S0 = 1.0\n", ""), "[white_noise] needs S0"),
        (("static_load = 5.0", "static_load = 0.0"), "ratchet_free needs a static load"),
        (("ratchet_free = true", "ratchet_free = 0.5"), "ratchet_free = 0.5 is invalid"),
        (("ratchet_free = true", "ratchet_fre = true"), "unknown key 'ratchet_fre'"),
        (('objective = "rms_acc"', 'objective = "rms"'), "objective = 'rms' is invalid"),
        (("Zhat = [0.02, 0.035]", "Zhat = [0.02, 0.035]\nharmonics = 0"), "harmonics = 0 is"),
    ],
)
def test_design_cli_new_keys_bad_input_is_one_line(tmp_path, capsys, edit, message):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(_STUDY.replace(*edit))
    assert main(["design", "--config", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_design_cli_harmonics_gives_the_multi_harmonic_map(tmp_path):
    """``harmonics = 3`` in [excitation]: the CLI's NetCDF holds design_map(..., harmonics=3)
    exactly (energy_at_peak NaN, as documented)."""
    cfg = tmp_path / "h3.toml"
    cfg.write_text(
        "[vary]\nslip_force = [5.0, 10.0]\n[excitation]\nZhat = [0.035]\nharmonics = 3\n"
        '[plot]\nmetrics = ["peak_T_abs"]\n'
    )
    out = tmp_path / "out"
    assert main(["design", "--config", str(cfg), "--out", str(out), "--quiet"]) == 0
    ds = xr.open_dataset(out / "design_map.nc", engine="scipy")
    want = qf.design_map(
        ISO,
        vary={"slip_force": [5.0, 10.0]},
        Zhat=[0.035],
        omega=(0.02 * WN, 0.4 * WN),
        harmonics=3,
        progress=False,
    )
    for m in ("peak_T_abs", "jump_down", "isolation_onset", "stroke", "energy_at_peak"):
        np.testing.assert_array_equal(ds[m].values, want[m].values)
    assert np.isnan(ds["energy_at_peak"].values).all()
    summary = (out / "summary.md").read_text()
    assert "harmonics = 3" in summary
    # one amplitude: no contour over (slip_force, Zhat), said in the summary instead of failing
    assert "no contour plots: slip_force or Zhat has a single value" in summary


def test_design_example_shows_the_optional_keys_commented(capsys):
    """--example prints ratchet_free, static_load, harmonics and the [white_noise] table as
    comments, each uncommented key valid in the table the comment sits in."""
    from qzsfric import _design_cli

    assert main(["design", "--example"]) == 0
    text = capsys.readouterr().out
    for key in ("ratchet_free", "static_load", "harmonics", "S0", "band", "n_runs", "seed"):
        assert f"# {key} = " in text, key
    assert "# [white_noise]" in text
    import re

    table, seen = None, 0
    for line in text.splitlines():
        t = re.match(r"^#? ?\[(\w+)\]", line)
        k = re.match(r"^#? ?([A-Za-z_]\w*) *=", line)
        if t:
            table = t.group(1)
        elif k and table is not None and _design_cli._TABLES[table] is not None:
            assert k.group(1) in _design_cli._TABLES[table], (table, line)
            seen += 1
    assert seen >= 20
