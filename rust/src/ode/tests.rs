//! Integration tests of the stick-slip driver against closed-form solutions.

use super::*;
use crate::error::QzsError;
use crate::model::params::Isolator;

/// Linear spring k, no damping, slip force sf: every phase has a closed form.
fn linear_friction(sf: f64) -> Isolator {
    Isolator {
        m: 2.0,
        kv: 8e3,
        kh: 0.0,
        a: 0.08,
        l0: 0.16,
        slip_force: sf,
        zeta: 0.0,
        static_load: 0.0,
        payload_mismatch: 0.0,
    }
}

thread_local! {
    /// Method of the options made by `tight()` and `with_method()` in this test thread.
    static METHOD: std::cell::Cell<Method> = const { std::cell::Cell::new(Method::Auto) };
}

/// Runs a test body once with DOPRI5 throughout and once with DOP853 (which hands every step
/// that may hold an event to DOPRI5), so that each event trap is checked on both paths.
fn both_methods(body: impl Fn()) {
    for m in [Method::Dopri5, Method::Dop853] {
        METHOD.with(|c| c.set(m));
        eprintln!("method {m:?}");
        body();
    }
    METHOD.with(|c| c.set(Method::Auto));
}

/// `o` with the method of the current `both_methods` pass.
fn with_method(o: Options) -> Options {
    Options {
        method: METHOD.with(|c| c.get()),
        ..o
    }
}

fn tight() -> Options {
    with_method(Options {
        rtol: 1e-12,
        atol: 1e-16,
        log_events: true,
        ..Options::default()
    })
}

/// Options at rtol, atol with the method of the current `both_methods` pass.
fn tol(rtol: f64, atol: f64) -> Options {
    with_method(Options {
        rtol,
        atol,
        ..Options::default()
    })
}

/// [`tight`] at rtol, atol.
fn tight_at(rtol: f64, atol: f64) -> Options {
    Options {
        rtol,
        atol,
        ..tight()
    }
}

/// The initial state u [m], v [m/s] with no slip offset (w = 0).
fn state_at(u: f64, v: f64) -> InitialState {
    InitialState { u, v, w: 0.0 }
}

fn run(
    iso: &Isolator,
    exc: Excitation,
    t_end: f64,
    opts: Options,
    init: InitialState,
) -> Integrator {
    let mut it = Integrator::new(iso, exc, opts, init).unwrap();
    it.advance(t_end, &mut driver::NoObserver).unwrap();
    it
}

/// `run` from rest.
fn run_at_rest(iso: &Isolator, exc: Excitation, t_end: f64, opts: Options) -> Integrator {
    run(iso, exc, t_end, opts, InitialState::default())
}

/// The summary of a run from rest up to t_end, statistics from t = 0, harmonic bases averaged
/// over their last `cycles` cycles.
fn summary_at_rest(
    iso: &Isolator,
    exc: Excitation,
    t_end: f64,
    cycles: f64,
    opts: Options,
) -> crate::Result<(Summary, Stats)> {
    let init = InitialState::default();
    simulate_summary(iso, exc, t_end, None, 0.0, cycles, opts, init, || Ok(()))
}

/// Input work = viscous + friction dissipation + change of stored energy, to `rel` of the work.
fn assert_energy_closes(s: &Summary, rel: f64, what: &str) {
    let rhs = s.dissipated_viscous + s.dissipated_friction + s.energy_end - s.energy_start;
    let lhs = s.work_in;
    assert!(
        (lhs - rhs).abs() <= rel * lhs.abs(),
        "{what}: {lhs} vs {rhs}"
    );
}

#[test]
fn free_stick_slip_stick_matches_closed_form() {
    both_methods(|| {
        // Stick: u = A sin(wn t), A = v0/wn > d = sf/k. Slip+ when u = d at t1 = asin(d/A)/wn with
        // v1 = wn sqrt(A^2 - d^2); then u'' = -sf/m until v = 0 at t2 = t1 + m v1/sf, where
        // u2 = d + m v1^2/(2 sf). Then stuck for ever with s = d cos(wn (t - t2)), which only
        // touches -d (grazing: must not slip).
        let iso = linear_friction(10.0);
        let (m, k, sf) = (iso.m, iso.kv, iso.slip_force);
        let wn = (k / m).sqrt();
        let d = sf / k;
        let a_amp = 3.0 * d;
        let v0 = a_amp * wn;
        let t1 = (d / a_amp).asin() / wn;
        let v1 = wn * (a_amp * a_amp - d * d).sqrt();
        let t2 = t1 + m * v1 / sf;
        let u2 = d + m * v1 * v1 / (2.0 * sf);
        let exc = Excitation::harmonic(0.0, 1.0).unwrap();
        let t_end = t2 + 50.0 * 2.0 * std::f64::consts::PI / wn;
        let init = state_at(0.0, v0);
        for rtol in [1e-12, 1e-6, 1e-3] {
            let opts = tight_at(rtol, rtol * 1e-4);
            let it = run(&iso, exc.clone(), t_end, opts, init);
            let st = it.stats();
            if rtol <= 1e-6 {
                assert_eq!(st.stick_to_slip, 1, "rtol {rtol}: {st:?}");
                assert_eq!(st.slip_to_stick, 1, "rtol {rtol}: {st:?}");
            }
            // At rtol 1e-3 the final stuck oscillation (amplitude exactly d: it grazes +-d) may
            // slip by the integration error at each graze; the slip stays at that level.
            let ev = it.events();
            let switches: Vec<_> = ev.iter().filter(|e| e.from != e.to).collect();
            // Event times: the root is located on the dense output to ~ulps; what remains is the
            // integration error, ~rtol relative (global error grows slowly over 1.5 cycles).
            let tol = 50.0 * rtol.max(1e-14);
            assert!(
                (switches[0].t - t1).abs() <= tol * t1,
                "rtol {rtol}: t1 {} vs {t1}",
                switches[0].t
            );
            assert!(
                (switches[1].t - t2).abs() <= tol * t2,
                "rtol {rtol}: t2 {} vs {t2}",
                switches[1].t
            );
            assert!((switches[1].u - u2).abs() <= tol * u2);
            assert_eq!(switches[1].v, 0.0);
            // Final state: stuck oscillation about w = u2 - d with amplitude d.
            let t = it.t();
            let u_ex = (u2 - d) + d * (wn * (t - t2)).cos();
            // 50 undamped cycles: phase error accumulates ~ rtol * (cycles) at most.
            assert!(
                (it.state()[0] - u_ex).abs() <= 1e3 * rtol.max(1e-13) * d,
                "rtol {rtol}"
            );
            assert!(
                (it.w() - (u2 - d)).abs() <= 1e3 * rtol.max(1e-13) * u2,
                "rtol {rtol}"
            );
        }
    });
}

/// Collects the segment boundaries.
struct Steps(Vec<(f64, f64)>);
impl driver::Observer for Steps {
    fn segment(&mut self, seg: &Segment<'_>) -> crate::Result<()> {
        self.0.push((seg.t0, seg.t1));
        Ok(())
    }
}

#[test]
fn double_crossing_inside_one_step_is_found_and_grazing_below_is_not() {
    both_methods(|| {
        // u = A sin(wn t) with A = d (1 + eps): u exceeds d only on (t_in, t_out),
        // t_in = asin(1/(1+eps))/wn, t_out = pi/wn - t_in. We check on the frictionless run (same
        // steps up to the first event) that one step contains the whole excursion, so end-point
        // sign checks would miss it, then that the friction run finds t_in. Just below d nothing
        // may happen even though the dense output is probed only at monotone-piece ends.
        let iso = linear_friction(10.0);
        let wn = (iso.kv / iso.m).sqrt();
        let d = iso.slip_force / iso.kv;
        let exc = Excitation::harmonic(0.0, 1.0).unwrap();
        let per = 2.0 * std::f64::consts::PI / wn;
        for (eps, rtol, slips) in [
            (1e-3, 1e-6, true),
            (1e-7, 1e-10, true),
            (1e-9, 1e-12, true),
            (-1e-9, 1e-12, false),
            (-1e-4, 1e-7, false),
        ] {
            let a_amp = d * (1.0 + eps);
            let opts = tight_at(rtol, rtol * 1e-6);
            // Start at phase 0.3 so that the excursion does not sit on a step boundary.
            let ph: f64 = 0.3;
            let init = state_at(a_amp * ph.sin(), a_amp * wn * ph.cos());
            let t_in = ((1.0 / (1.0 + eps)).asin() - ph) / wn;
            let t_out = (std::f64::consts::PI - (1.0 / (1.0 + eps)).asin() - ph) / wn;
            if slips && eps <= 1e-7 {
                let mut steps = Steps(Vec::new());
                let free = iso.frictionless();
                let mut it = Integrator::new(&free, exc.clone(), opts, init).unwrap();
                it.advance(per, &mut steps).unwrap();
                assert!(
                    steps.0.iter().any(|&(a, b)| a < t_in && b > t_out),
                    "eps {eps}: no single step spans the excursion ({t_in}, {t_out}): {:?}",
                    steps
                        .0
                        .iter()
                        .filter(|s| s.1 > t_in - 0.003 && s.0 < t_out + 0.003)
                        .collect::<Vec<_>>()
                );
            }
            let it = run(&iso, exc.clone(), 3.0 * per, opts, init);
            let st = it.stats();
            assert_eq!(st.stick_to_slip > 0, slips, "eps {eps}: {st:?}");
            if slips {
                let e = it.events().iter().find(|e| e.from == Mode::Stick).unwrap();
                // The crossing time near the maximum is ill-conditioned: dt ~ du / u' with
                // u' = wn d sqrt(2 eps) and du ~ 10 rtol d (dense-output error).
                let dt_tol = 10.0 * rtol / (wn * (2.0 * eps).sqrt());
                assert!((e.t - t_in).abs() < dt_tol, "eps {eps}: {} vs {t_in}", e.t);
            }
        }
    });
}

#[test]
fn restart_exactly_on_the_threshold_neither_chatters_nor_stalls() {
    both_methods(|| {
        let iso = linear_friction(10.0);
        let (m, sf) = (iso.m, iso.slip_force);
        let d = sf / iso.kv;
        let wn = (iso.kv / iso.m).sqrt();
        let per = 2.0 * std::f64::consts::PI / wn;
        let at_d = state_at(d, 0.0);
        // (a) No forcing: the spring pulls back inside, s = d cos(wn t) grazes +-d every half
        // period for ever; no slip, no Zeno error.
        let it = run(
            &iso,
            Excitation::harmonic(0.0, 1.0).unwrap(),
            100.0 * per,
            tight(),
            at_d,
        );
        assert_eq!(it.stats().stick_to_slip, 0, "{:?}", it.stats());
        assert!(it.stats().kept <= 202, "{:?}", it.stats());
        let u_ex = d * (wn * it.t()).cos();
        assert!((it.state()[0] - u_ex).abs() < 1e-9 * d);
        // (b) Constant base acceleration -2 sf/m pushes outward: slip+ at once with
        // u'' = 2 sf/m - sf/m = sf/m, so u = d + (sf/m) t^2 / 2 exactly, and it never sticks.
        let n = 1001;
        let exc = Excitation::sampled(vec![-2.0 * sf / m; n], 1000.0).unwrap();
        let it = run(&iso, exc, 1.0, tight(), at_d);
        assert_eq!(it.stats().stick_to_slip, 1);
        assert_eq!(it.stats().slip_to_stick, 0);
        assert_eq!(it.mode(), Mode::SlipPos);
        assert!((it.state()[0] - (d + 0.5 * sf / m)).abs() < 1e-12);
        // (c) Base acceleration -sf/m: equilibrium exactly on the threshold (u'' = 0 in both
        // modes). It must stay put without chattering.
        let exc = Excitation::sampled(vec![-sf / m; n], 1000.0).unwrap();
        let it = run(&iso, exc, 1.0, tight(), at_d);
        assert!(it.stats().events() <= 2, "{:?}", it.stats());
        assert!((it.state()[0] - d).abs() < 1e-15 && it.state()[1].abs() < 1e-15);
    });
}

#[test]
fn micro_stick_inside_one_step() {
    // Start slipping (u = d, u' = v0 > 0) under F(t) = m Z w^2 sin(w t) with no damping:
    // v(t) = v0 + Z w (1 - cos w t) - (sf/m) t has its minimum at w t1 = asin(sf/(m Z w^2));
    // v0 is chosen so that v(t1) = -delta: u' touches zero and comes back within ~1e-4 s,
    // far inside one step (~3e-3 s). The contact must stick at the first root t_a of v (exact:
    // the slip solution is closed form until then) and slip again shortly after, at t_b.
    let iso = linear_friction(10.0);
    let (m, sf) = (iso.m, iso.slip_force);
    let d = sf / iso.kv;
    let w = 40.0;
    let famp = 2.0 * sf / m;
    let z = famp / (w * w);
    let t1 = (sf / (m * famp)).asin() / w;
    let vslip = |t: f64, v0: f64| v0 + z * w * (1.0 - (w * t).cos()) - sf / m * t;
    let delta = 1e-6;
    let v0 = -delta - vslip(t1, 0.0);
    // First root of v on (0, t1) by bisection (v decreasing there).
    let (mut lo, mut hi) = (0.0, t1);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if vslip(mid, v0) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let t_a = 0.5 * (lo + hi);
    let init = state_at(d, v0);
    let exc = Excitation::harmonic(z, w).unwrap();
    let loose = tight_at(1e-7, 1e-13);
    let fine = Options {
        max_step: 1e-6,
        ..tight()
    };
    let b = run(&iso, exc.clone(), 0.03, fine, init);
    let eb = b.events();
    assert!(eb.len() >= 2, "{eb:?}");
    let stick = eb[1].t - eb[0].t;
    assert!(stick > 0.0 && stick < 3e-4, "stick interval {stick}");
    // Both methods: DOPRI5 throughout, and DOP853 handing the step with the velocity zero
    // to DOPRI5.
    for method in [driver::Method::Dopri5, driver::Method::Dop853] {
        let o = Options { method, ..loose };
        let a = run(&iso, exc.clone(), 0.03, o, init);
        let ea = a.events();
        assert!(ea.len() >= 2, "{method:?} {ea:?}");
        assert_eq!((ea[0].from, ea[0].to), (Mode::SlipPos, Mode::Stick));
        assert_eq!((ea[1].from, ea[1].to), (Mode::Stick, Mode::SlipPos));
        // t_a: the root is located to ulps; what remains is the integration error of v at
        // rtol 1e-7 divided by |v'(t_a)| = sqrt(2 delta v''(t1)) = 0.037 m/s^2: up to 1e-7 s
        // for an error of 4e-9 m/s (observed 1e-8 s with DOPRI5, 2.4e-8 s with DOP853), three
        // orders below the stick interval and the steps (~3e-3 s), so the first root is the
        // one found.
        assert!(
            (ea[0].t - t_a).abs() < 1e-7,
            "{method:?} {} vs {t_a}",
            ea[0].t
        );
        // t_b is ill-conditioned: u returns to the threshold with the small velocity v_b, so
        // an error du ~ 10 rtol |u| of the loose run moves it by du / v_b.
        let dt_b = 10.0 * loose.rtol * eb[1].u.abs() / eb[1].v.abs();
        assert!(
            (ea[1].t - eb[1].t).abs() < dt_b,
            "{method:?} {} vs {} (tol {dt_b})",
            ea[1].t,
            eb[1].t
        );
        let mean_step = 0.03 / a.stats().accepted as f64;
        assert!(
            stick < 0.2 * mean_step,
            "{method:?} stick {stick} vs mean step {mean_step}"
        );
    }
}

#[test]
fn energy_balance_closes_and_force_stays_in_the_cone() {
    both_methods(|| {
        // Input work = viscous + friction dissipation + change of stored energy, integrated on the
        // dense output with 5-point Gauss (exact for the interpolant); the interpolant itself is
        // accurate to ~rtol, so the balance closes to ~1e-9 relative at rtol 1e-11.
        let iso = Isolator::paper();
        let z = 0.055 * iso.a;
        for omega in [22.0, 25.0, 60.0] {
            let exc = Excitation::harmonic(z, omega).unwrap();
            let (s, st) = summary_at_rest(&iso, exc, 20.0, 5.0, tol(1e-11, 1e-15)).unwrap();
            assert_energy_closes(&s, 1e-6, &format!("omega {omega}, {st:?}"));
            assert!(s.max_abs_force <= iso.slip_force * (1.0 + 1e-12));
            assert!(s.dissipated_friction >= 0.0);
        }
    });
}

#[test]
fn linear_isolator_steady_state_matches_closed_form() {
    both_methods(|| {
        // m u'' + c u' + k u = m w^2 Z sin(w t): U = m w^2 Z / |k - m w^2 + i c w|. After 40 s the
        // transient has decayed by exp(-zeta wn 40) = exp(-85).
        let iso = Isolator {
            kh: 0.0,
            slip_force: f64::INFINITY,
            ..Isolator::paper()
        };
        let z = 0.004;
        for omega in [50.0, 141.0, 400.0] {
            let exc = Excitation::harmonic(z, omega).unwrap();
            let (s, _) = summary_at_rest(&iso, exc, 40.0, 10.0, tol(1e-10, 1e-14)).unwrap();
            let (m, k, c) = (iso.m, iso.kv, iso.c());
            let u_ex = m * omega * omega * z / ((k - m * omega * omega).hypot(c * omega));
            assert!(
                (s.u1 - u_ex).abs() < 1e-7 * u_ex,
                "omega {omega}: {} vs {u_ex}",
                s.u1
            );
        }
    });
}

#[test]
fn sampled_excitation_steps_land_on_every_sample() {
    let iso = Isolator::paper();
    let fs = 1000.0;
    let acc: Vec<f64> = (0..2001)
        .map(|k| 30.0 * ((k as f64) * 0.37).sin())
        .collect();
    let exc = Excitation::sampled(acc, fs).unwrap();
    let (tr, st) = simulate(
        &iso,
        exc,
        2.0,
        None,
        Options::default(),
        InitialState::default(),
    )
    .unwrap();
    assert_eq!(tr.t.len(), 2001);
    // Every interior sample time ends a step (no kink inside a step).
    assert!(st.breaks >= 1999, "{st:?}");
    for f in &tr.force {
        assert!(f.abs() <= iso.slip_force * (1.0 + 1e-12));
    }
}

#[test]
fn sweep_runs_and_reports_per_step() {
    both_methods(|| {
        let iso = Isolator::paper();
        let omegas: Vec<f64> = (0..20).map(|i| 20.0 + i as f64).collect();
        let so = SweepOptions {
            ode: with_method(Options {
                rtol: 1e-8,
                ..Options::default()
            }),
            history_per_cycle: 16,
            ..SweepOptions::default()
        };
        let r = stepped_sine(&iso, 0.055 * iso.a, &omegas, &so, || Ok(())).unwrap();
        assert_eq!(r.steps.len(), 20);
        for s in &r.steps {
            assert!(s.x_max >= s.x_half_pp * (1.0 - 1e-9));
            assert!(s.x1 > 0.0 && s.cycles == 15);
        }
        assert_eq!(r.history.t.len(), 20 * 15 * 16);
        assert!(r.history.t.windows(2).all(|w| w[1] > w[0]));
    });
}

#[test]
fn bistable_spring_with_friction_locates_events_on_g_itself() {
    both_methods(|| {
        // L0/a = 2.5 > 1 + kv/kh: two stable equilibria, g not monotone (local max at -s*). A slip
        // force above the local max g(-s*) keeps every threshold crossing in a positive-stiffness
        // range; the events are found on g(u - w) itself. Energy must balance and |F| <= sf.
        let iso = Isolator {
            l0: 0.2,
            slip_force: 300.0,
            ..Isolator::paper()
        };
        let m = model::Model::new(&iso).unwrap();
        assert!(m.bistable() && m.d.is_nan());
        assert!(m.g(-m.s_star) < iso.slip_force);
        let exc = Excitation::harmonic(0.08, 50.0).unwrap();
        let opts = tol(1e-11, 1e-15);
        let (s, st) = summary_at_rest(&iso, exc, 5.0, 5.0, opts).unwrap();
        assert!(st.stick_to_slip > 5, "{st:?}");
        assert!(s.max_abs_force <= iso.slip_force * (1.0 + 1e-12));
        assert_energy_closes(&s, 1e-6, "bistable");
        // A slip force below the local maximum can be reached where g' < 0: no consistent motion
        // of a massless spring in series with a slider; reported as an integration error.
        let low = Isolator {
            slip_force: 0.5 * m.g(-m.s_star),
            ..iso
        };
        let exc = Excitation::harmonic(0.05, 30.0).unwrap();
        let r = summary_at_rest(&low, exc, 5.0, 5.0, opts);
        match r {
            Err(crate::QzsError::Integration { detail, .. }) => {
                assert!(detail.contains("negative-stiffness"), "{detail}")
            }
            other => panic!("expected the negative-stiffness error, got {other:?}"),
        }
    });
}

#[test]
fn zeno_guard_flags_accumulating_and_stalled_events_only() {
    // Events at t_n = 1 - 2^-n accumulate at t = 1 (a Zeno cascade): flagged after `limit`
    // shrinking gaps.
    let mut g = driver::ZenoGuard::new(64);
    let hit = (1..200).find_map(|n| g.event(1.0 - 0.5f64.powi(n)));
    assert_eq!(hit, Some(64));
    // Regular stick-slip (two events per period, unequal phases) never triggers.
    let mut g = driver::ZenoGuard::new(64);
    for n in 0..100_000 {
        let t = n as f64 * 0.1 + if n % 2 == 1 { 0.03 } else { 0.0 };
        assert_eq!(g.event(t), None);
    }
    // Events stuck at one instant: flagged.
    let mut g = driver::ZenoGuard::new(8);
    assert_eq!((0..20).find_map(|_| g.event(3.0)), Some(8));
}

#[test]
fn dop853_agrees_with_dopri5_on_an_event_rich_run_and_takes_fewer_steps() {
    // Paper isolator at omega = 20 rad/s, Zhat = 0.055: it sticks and slips twice per cycle.
    // Two independent integrations (DOPRI5 throughout; DOP853 with the event steps handed to
    // DOPRI5) at rtol 1e-11 must give the same events and states to well within the
    // difference their tolerances allow (1e-8 s, 1e-8 relative).
    let iso = Isolator::paper();
    let exc = Excitation::harmonic(0.055 * iso.a, 20.0).unwrap();
    let t_end = 40.0 * 2.0 * std::f64::consts::PI / 20.0;
    let o = |method| Options {
        rtol: 1e-11,
        atol: 1e-15,
        log_events: true,
        method,
        ..Options::default()
    };
    let a = run_at_rest(&iso, exc.clone(), t_end, o(Method::Dopri5));
    let b = run_at_rest(&iso, exc.clone(), t_end, o(Method::Dop853));
    let (ea, eb) = (a.events(), b.events());
    assert!(ea.len() > 100, "{}", ea.len());
    assert_eq!(ea.len(), eb.len());
    for (x, y) in ea.iter().zip(eb) {
        assert_eq!((x.from, x.to), (y.from, y.to));
        assert!((x.t - y.t).abs() < 1e-8, "{x:?} {y:?}");
        assert!((x.u - y.u).abs() < 1e-8 * iso.a, "{x:?} {y:?}");
    }
    let (ya, yb) = (a.state(), b.state());
    assert!((ya[0] - yb[0]).abs() < 1e-8 * iso.a && (ya[1] - yb[1]).abs() < 1e-7 * iso.a);
    let (sa, sb) = (a.stats(), b.stats());
    assert_eq!(sa.high_order, 0);
    assert!(sb.high_order > 0 && sb.handed > 0, "{sb:?}");
    assert!(
        3 * sb.accepted < sa.accepted,
        "DOP853 {} vs DOPRI5 {} accepted steps",
        sb.accepted,
        sa.accepted
    );
    // Whether the observer reads the dense output changes nothing in the trajectory.
    let mut c = Integrator::new(
        &iso,
        exc.clone(),
        o(Method::Dop853),
        InitialState::default(),
    )
    .unwrap();
    let mut rec = Recorder::new(100.0, t_end);
    c.advance(t_end, &mut rec).unwrap();
    assert_eq!(c.state(), b.state());
    assert_eq!(c.stats().accepted, b.stats().accepted);
    // Without friction no step is handed over.
    let free_iso = iso.frictionless();
    let free = run_at_rest(&free_iso, exc, t_end, o(Method::Dop853));
    assert_eq!(free.stats().handed, 0);
    assert_eq!(free.stats().high_order, free.stats().accepted);
}

#[test]
fn dop853_rejection_at_a_tiny_break_ends_in_an_error_not_a_loop() {
    // Found by the fuzz run: a degenerate spring (a = 1e-300) whose every step is rejected,
    // with t_end = 5e-324 so that each attempt lands on the end. DOP853 used to reset a
    // proposal that had shrunk to zero and retry until max_steps (hours at the default).
    let iso = Isolator {
        m: 22.92418896829644,
        kv: 664409.7972529387,
        kh: 1.0,
        a: 1e-300,
        l0: 0.44,
        zeta: 0.015,
        ..linear_friction(f64::INFINITY)
    };
    let fs = f64::MIN_POSITIVE;
    let acc = vec![5e-324, 5e-324, fs, 1e-300, 1e-300];
    let exc = Excitation::sampled(acc, fs).unwrap();
    for method in [Method::Dopri5, Method::Dop853] {
        let opts = Options {
            method,
            ..Options::default()
        };
        let mut it = Integrator::new(&iso, exc.clone(), opts, InitialState::default()).unwrap();
        let r = it.advance(5e-324, &mut driver::NoObserver);
        match r {
            Err(QzsError::Integration { detail, .. }) => {
                assert!(detail.contains("underflow"), "{method:?}: {detail}")
            }
            other => panic!("{method:?}: {other:?}"),
        }
        assert!(it.stats().rejected < 100, "{method:?} {:?}", it.stats());
    }
}

#[test]
fn stuck_force_is_clamped_to_the_friction_cone() {
    // Stuck at |u| ~ 7e-3 m with a slip deflection d = 5e-14 m (slip force 1e-9 N on kv = 2e4
    // N/m): d is ~6e4 ulps of u, so with w = fl(u - d) (as a slip -> stick restart freezes it)
    // the computed u - w is d to within ulp(u), and g(u - w) can exceed the slip force by
    // ulp(u)/d ~ 1.7e-5 relative. Find such a w, then check that the sample reports exactly
    // the slip force (and a w a few ulps further in keeps the unclamped value).
    let iso = Isolator {
        m: 1.0,
        kv: 2e4,
        zeta: 0.05,
        ..linear_friction(1e-9)
    };
    let model = model::Model::new(&iso).unwrap();
    let u = 7e-3;
    let ulp = u * f64::EPSILON;
    let mut w = u - model.d;
    while model.g(u - w) <= iso.slip_force {
        w -= ulp;
    }
    let excess = model.g(u - w) / iso.slip_force - 1.0;
    assert!(excess > 0.0 && excess < 1e-4, "{excess}");
    let exc = Excitation::harmonic(0.0, 1.0).unwrap();
    let forcing = exc.forcing(0.0, 1e-3);
    let sample_at = |w: f64| {
        let dense = dopri::Dense {
            t0: 0.0,
            h: 1e-3,
            y0: [u, 0.0],
            q: [[0.0; 2]; 4],
        };
        let seg = Segment {
            dense: driver::DenseRef::Dopri5(&dense),
            t0: 0.0,
            t1: 1e-3,
            mode: Mode::Stick,
            w,
            s_frozen: 0.0,
            model: &model,
            exc: &exc,
            forcing: &forcing,
            end: None,
        };
        seg.sample(5e-4)
    };
    let s = sample_at(w);
    assert_eq!(s.force, iso.slip_force);
    assert_eq!(s.acc, -iso.slip_force / iso.m);
    let inner = w + 8.0 * ulp;
    assert!(model.g(u - inner) < iso.slip_force);
    assert_eq!(sample_at(inner).force, model.g(u - inner));
    let s = sample_at(2.0 * u - w);
    assert_eq!(s.force, -iso.slip_force);
}

#[test]
fn dop853_dense_output_matches_step_end_points_on_a_slow_stiff_run() {
    // The slowly forced, stiff-ish case (|lambda| ~ 57 rad/s, omega = 1.28 rad/s, no friction)
    // where uncapped DOP853 steps grew to |h lambda| = 11..13 and the dense output inside them
    // was off by 1e-6..1e-4 of max|u| at rtol 1e-10 (u(120.6476) = -7.3414488e-7 against
    // -7.3416416e-7). Every 80th sample (inside long steps) against a run ending exactly
    // there, whose last value is a step end point: measured agreement 5.5e-12 of max|u| (the
    // two runs take different steps, so this is their error difference). Bound: 1e-10, the
    // tolerance (before the cap: 1.2e-5 of max|u|).
    let iso = Isolator {
        m: 1.0,
        kv: 16384.0,
        kh: 16384.0,
        a: 0.0625,
        l0: 0.1125,
        zeta: 0.02,
        ..linear_friction(f64::INFINITY)
    };
    let om = 1.28;
    let per = 2.0 * std::f64::consts::PI / om;
    let exc = Excitation::harmonic(0.003125, om).unwrap();
    let opts = Options {
        rtol: 1e-10,
        atol: 3.125e-15,
        method: Method::Auto,
        ..Options::default()
    };
    let init = InitialState::default();
    let (tr, st) = simulate(&iso, exc.clone(), 30.0 * per, Some(64.0 / per), opts, init).unwrap();
    assert_eq!(st.high_order, st.accepted);
    assert_eq!(tr.t.len(), 30 * 64 + 1);
    let umax = tr.u.iter().fold(0.0f64, |m, u| m.max(u.abs()));
    let mut worst: f64 = 0.0;
    for j in (37..tr.t.len()).step_by(80) {
        let mut it = Integrator::new(&iso, exc.clone(), opts, init).unwrap();
        it.advance(tr.t[j], &mut driver::NoObserver).unwrap();
        assert_eq!(it.t(), tr.t[j]);
        worst = worst.max((it.state()[0] - tr.u[j]).abs() / umax);
    }
    assert!(worst <= 1e-10, "{worst:e}");
    // Every accepted step obeys h rho <= DENSE_RADIUS: with rho >= sqrt(k(0)/m) ~ 57 1/s,
    // at least t_end sqrt(k(0)/m) / DENSE_RADIUS steps.
    let k0 = iso.k0();
    let min_steps = 30.0 * per * (k0 / iso.m).sqrt() / dop853::DENSE_RADIUS;
    assert!(
        st.accepted as f64 >= min_steps,
        "{} < {min_steps}",
        st.accepted
    );
}
