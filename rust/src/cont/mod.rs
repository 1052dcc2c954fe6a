//! One pseudo-arc-length continuation engine for every kind of branch.
//!
//! A branch problem ([`BranchProblem`]) is a residual `R(y) = 0` of `n` equations in `n + 1`
//! scaled unknowns `y`, the last of which is the continuation parameter (omega / omega_scale
//! for the frequency responses), with its Jacobian. The engine owns everything else, once:
//!
//! * the Newton corrector on `[R(y); constraint] = 0` ([`correct`]), with the pseudo-arc-length
//!   constraint `t . (y - y_pred) = 0` or a problem-defined one (the slip kink of the
//!   single-harmonic balance);
//! * the predictor-corrector loop with step control (Newton iterations against a target, the
//!   angle between successive tangents, a step cap growing with the amplitude and with the
//!   distance from the window, and with [`ContinuationOptions::step_tol`] the distance between
//!   predictor and corrected point), its termination tests and messages;
//! * backward tracing from a start with several solutions at `w_min`, prepended to the branch;
//! * detection of special points by sign changes of test functions (folds, stability changes,
//!   peaks of the first-harmonic transmissibilities) and their refinement on the branch by the
//!   crate's one root finder ([`crate::math::root`]) on the arc parameter; the slip onset/end
//!   are the kinks the problem's hook inserts;
//! * options ([`ContinuationOptions`]), status, statistics and the shared constants.
//!
//! A problem supplies its evaluation, the solve of the bordered Newton system and the tangent
//! (for dense problems the helpers [`dense_step`] and [`dense_tangent`] do both), the point data it
//! keeps, a start point, and optionally a kink hook (a non-smooth point located exactly and
//! inserted into the branch, with one-sided tangents).

use nalgebra::{DMatrix, DVector};

use crate::error::{invalid, positive, QzsError, Result};
use crate::math::root::{try_illinois, Bracket};
use crate::poll::{self, Poll};

/// Newton convergence: last step (scaled, inf-norm, relative to max(1, |y|)).
pub const TOL_STEP: f64 = 1e-10;
/// |max Re| / omega at or below which a point counts as marginally stable (the Hill exponents of
/// the 2x2 closed form and of the linearised 2(2H+1) problem are accurate to ~1e-12 relative).
pub const MARGINAL_TOL: f64 = 1e-9;
/// The far end of the branch is taken as reached, beyond w_max with omega increasing, on a
/// stable point where the relative motion lags the base by more than acos(-0.7) = 134 degrees
/// (cos phi < -0.7: the post-resonance, inertia-dominated lower branch, on which U -> Z
/// monotonically as omega grows). The upper branch up to its fold stays near 90 degrees or
/// below; the middle branch, also post-resonance, is unstable.
pub const FAR_END_COS: f64 = -0.7;
/// Stop (status AmplitudeCap) when the relative amplitude exceeds this multiple of max(Z, a).
pub const AMPLITUDE_CAP: f64 = 100.0;
/// Default far end of the continuation as a multiple of w_max.
pub const OMEGA_FAR_FACTOR: f64 = 50.0;

/// The default far end [rad/s] of a continuation of `iso` up to `w_max`: far beyond both the
/// window (50 w_max) and the large-amplitude backbone (10 sqrt((kv + kh)/m)). The Python front
/// uses this one (`omega_far=None`).
pub fn default_omega_far(iso: &crate::model::params::Isolator, w_max: f64) -> f64 {
    (OMEGA_FAR_FACTOR * w_max).max(10.0 * ((iso.kv + iso.kh) / iso.m).sqrt())
}
/// Newton iterations of the corrector inside the refinement of a special point.
const REFINE_ITER: usize = 20;
/// Refinement of special points: the bracket on the arc parameter is narrowed to 1e-11 of
/// max(1, its first width) (below 1e-11 omega_scale / omega_n in Omega), at most 100 points.
const REFINE_TOL: f64 = 1e-11;
const REFINE_EVALS: usize = 100;
/// A special point refined to within this distance (scaled, max-norm) of a slip onset/end in the
/// same interval sits on the corner there. A test function that jumps across zero at the corner
/// (the tangent of a non-smooth fold) is bracketed down to the refinement tolerance, 1e-11, and
/// the corrector converges to 1e-9 (multi-harmonic); a smooth fold next to a slip end is ~3e-4
/// away at Zhat = 0.055 (measured).
pub const CORNER_TOL: f64 = 1e-7;

/// Options of the continuation (defaults from [`ContinuationOptions::new`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContinuationOptions {
    /// Frequency window [rad/s]; the branch starts at `w_min`.
    pub w_min: f64,
    pub w_max: f64,
    /// Initial, smallest and largest arc-length step in scaled units.
    pub ds_initial: f64,
    pub ds_min: f64,
    pub ds_max: f64,
    /// Largest accepted angle between successive tangents [rad] (not applied at kinks).
    pub max_angle: f64,
    /// Cap on the number of branch points.
    pub max_points: usize,
    /// Newton iterations per step: cap and target for the step-size control.
    pub max_iter: usize,
    pub target_iter: usize,
    /// Stop (status OmegaCap) when the branch goes beyond this frequency [rad/s].
    pub omega_far: f64,
    /// Hill stability per point (multi-harmonic balance; the closed-form single-harmonic
    /// exponents are always computed)?
    pub hill: bool,
    /// Refine special points (folds, stability changes, peaks)?
    pub refine: bool,
    /// Step control by accuracy: `Some(tol)` also steers the step so that the distance between
    /// the Euler predictor and the corrected point (scaled, max-norm; about curvature ds^2 / 2,
    /// four times the chord error of the polyline between points) stays near `tol`, and rejects
    /// steps where it exceeds `4 tol`; `ds_max` is then usually set much larger. `None`: the
    /// angle and iteration control alone (the behaviour before the accuracy control).
    pub step_tol: Option<f64>,
    /// Newton convergence of the multi-harmonic corrector on the scaled residual max-norm;
    /// `None`: its default (the single-harmonic closed form keeps its own).
    pub tol_res: Option<f64>,
    /// Newton convergence of the multi-harmonic corrector on the last step (scaled, max-norm,
    /// relative to max(1, |y|)); default [`TOL_STEP`].
    pub tol_step: f64,
    /// Per-point sampling check of problems that have one (the multi-harmonic `aft_error`:
    /// the residual re-evaluated with twice the samples); NaN when off.
    pub aft_check: bool,
}

impl ContinuationOptions {
    /// Defaults on the window (w_min, w_max) [rad/s], with `omega_far = 50 w_max` (see
    /// [`ContinuationOptions::for_isolator`] for the default that also clears the backbone).
    pub fn new(w_min: f64, w_max: f64) -> Self {
        ContinuationOptions {
            w_min,
            w_max,
            ds_initial: 0.02,
            ds_min: 1e-9,
            ds_max: 0.06,
            max_angle: 0.035,
            max_points: 20_000,
            max_iter: 12,
            target_iter: 4,
            omega_far: OMEGA_FAR_FACTOR * w_max,
            hill: true,
            refine: true,
            step_tol: None,
            tol_res: None,
            tol_step: TOL_STEP,
            aft_check: true,
        }
    }

    /// [`ContinuationOptions::new`] with the far end of [`default_omega_far`].
    pub fn for_isolator(iso: &crate::model::params::Isolator, w_min: f64, w_max: f64) -> Self {
        ContinuationOptions {
            omega_far: default_omega_far(iso, w_max),
            ..Self::new(w_min, w_max)
        }
    }

    pub fn validate(&self) -> Result<()> {
        positive("w_min", self.w_min, "0 < w_min < w_max < inf [rad/s]")?;
        if !(self.w_max.is_finite() && self.w_max > self.w_min) {
            return invalid("w_max", self.w_max, "0 < w_min < w_max < inf [rad/s]");
        }
        if !(self.ds_min > 0.0
            && self.ds_min <= self.ds_initial
            && self.ds_initial <= self.ds_max
            && self.ds_max.is_finite())
        {
            return invalid(
                "ds_initial",
                self.ds_initial,
                "0 < ds_min <= ds_initial <= ds_max < inf (scaled arc length)",
            );
        }
        if !(self.max_angle > 0.0 && self.max_angle < 1.5) {
            return invalid("max_angle", self.max_angle, "0 < max_angle < 1.5 [rad]");
        }
        if self.max_points < 2 {
            return invalid("max_points", self.max_points as f64, "max_points >= 2");
        }
        if self.max_iter < 2 || self.target_iter < 1 || self.target_iter > self.max_iter {
            return invalid(
                "max_iter",
                self.max_iter as f64,
                "2 <= max_iter, 1 <= target_iter <= max_iter",
            );
        }
        if self.omega_far.partial_cmp(&self.w_max) != Some(std::cmp::Ordering::Greater) {
            return invalid("omega_far", self.omega_far, "omega_far > w_max [rad/s]");
        }
        if let Some(t) = self.step_tol {
            positive("step_tol", t, "0 < step_tol < inf (scaled arc length)")?;
        }
        if let Some(t) = self.tol_res {
            positive("tol_res", t, "0 < tol_res < inf (scaled residual)")?;
        }
        positive(
            "tol_step",
            self.tol_step,
            "0 < tol_step < inf (relative step)",
        )?;
        Ok(())
    }
}

/// How the continuation ended (`status as i64`, 0..4 in this order, is the status code of a
/// design-map entry).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// The branch left the window for good (post-resonance, beyond w_max), or went
    /// below w_min / 2.
    Complete,
    /// `max_points` reached.
    PointCap,
    /// The branch went beyond `omega_far`.
    OmegaCap,
    /// Newton failed even with the smallest step.
    StepUnderflow,
    /// The relative amplitude exceeded 100 max(Z, a) (unbounded undamped resonance).
    AmplitudeCap,
}

impl Status {
    pub fn name(&self) -> &'static str {
        match self {
            Status::Complete => "complete",
            Status::PointCap => "point_cap",
            Status::OmegaCap => "omega_cap",
            Status::StepUnderflow => "step_underflow",
            Status::AmplitudeCap => "amplitude_cap",
        }
    }
}

/// Kind of a special point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpecialKind {
    /// d omega/ds changes from + to - (a local maximum of omega along the branch): an upward
    /// sweep loses the branch and jumps (down, for the hardening QZS spring).
    FoldJumpDown,
    /// d omega/ds changes from - to + (a local minimum of omega): a downward sweep jumps up.
    FoldJumpUp,
    /// The peak stretch reaches d with the branch going from stuck to stick-slip.
    SlipOnset,
    /// The peak stretch falls to d with the branch going from stick-slip to stuck.
    SlipEnd,
    StabilityLoss,
    StabilityGain,
    /// Local maximum of |X|/Z along the branch.
    PeakTAbs,
    /// Local maximum of U/Z along the branch.
    PeakTRel,
    /// A corner that no kink hook locates, crossed by the engine: the last point before the
    /// crossing, within the smallest step of the corner (not refined, not smooth).
    Corner,
}

impl SpecialKind {
    pub fn name(&self) -> &'static str {
        match self {
            SpecialKind::FoldJumpDown => "fold_jump_down",
            SpecialKind::FoldJumpUp => "fold_jump_up",
            SpecialKind::SlipOnset => "slip_onset",
            SpecialKind::SlipEnd => "slip_end",
            SpecialKind::StabilityLoss => "stability_loss",
            SpecialKind::StabilityGain => "stability_gain",
            SpecialKind::PeakTAbs => "peak_T_abs",
            SpecialKind::PeakTRel => "peak_T_rel",
            SpecialKind::Corner => "corner",
        }
    }
}

/// Test functions whose sign changes along the branch mark special points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Test {
    /// The parameter component of the tangent (folds).
    Fold,
    /// Stability indicator (positive: unstable).
    Stability,
    /// Derivative of |X_1|^2 along the branch (maxima only).
    PeakTAbs,
    /// Derivative of |X_1 - Z|^2 along the branch (maxima only).
    PeakTRel,
}

impl Test {
    fn max_only(self) -> bool {
        matches!(self, Test::PeakTAbs | Test::PeakTRel)
    }

    fn kind(self, before: f64) -> SpecialKind {
        match (self, before > 0.0) {
            (Test::Fold, true) => SpecialKind::FoldJumpDown,
            (Test::Fold, false) => SpecialKind::FoldJumpUp,
            (Test::Stability, true) => SpecialKind::StabilityGain,
            (Test::Stability, false) => SpecialKind::StabilityLoss,
            (Test::PeakTAbs, _) => SpecialKind::PeakTAbs,
            (Test::PeakTRel, _) => SpecialKind::PeakTRel,
        }
    }
}

/// A special point of a branch.
#[derive(Debug, Clone)]
pub struct SpecialPoint<P> {
    pub kind: SpecialKind,
    /// The refined point, or the branch point just after the sign change when refinement was off
    /// or failed, or the kink point itself.
    pub point: P,
    /// Index of the branch point at or just before this one.
    pub index: usize,
    /// False when the point sits on a kink (non-smooth fold, peak or stability change).
    pub smooth: bool,
    /// True when located exactly (kinks) or by the refinement.
    pub refined: bool,
}

/// Counters of the work done.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    pub steps_accepted: usize,
    pub steps_rejected: usize,
    pub newton_iterations: usize,
    /// Residual evaluations (problems that count them; 0 otherwise).
    pub evaluations: usize,
    pub refine_evaluations: usize,
}

/// The continued branch (`S`: the special points as the problem reports them).
#[derive(Debug, Clone)]
pub struct Branch<P, S = SpecialPoint<P>> {
    pub points: Vec<P>,
    pub special: Vec<S>,
    pub status: Status,
    pub message: String,
    pub stats: Stats,
    /// Scale of omega in the scaled unknowns [rad/s].
    pub omega_scale: f64,
}

impl<P> Branch<P> {
    /// The same branch with each special point converted by `f`.
    pub fn map_special<S>(self, f: impl FnMut(SpecialPoint<P>) -> S) -> Branch<P, S> {
        Branch {
            points: self.points,
            special: self.special.into_iter().map(f).collect(),
            status: self.status,
            message: self.message,
            stats: self.stats,
            omega_scale: self.omega_scale,
        }
    }
}

/// The few vector operations the engine needs, for fixed-size and dynamic unknowns.
pub trait Vector: Clone {
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    fn at(&self, i: usize) -> f64;
    fn dot(&self, o: &Self) -> f64;
    fn amax(&self) -> f64;
    /// `self + a x`.
    fn axpy(&self, a: f64, x: &Self) -> Self;
    fn minus(&self, o: &Self) -> Self;
    fn neg(&self) -> Self;
    fn add_assign(&mut self, o: &Self);
    /// The unit vector along the continuation parameter, of the length of `self`.
    fn unit_last(&self) -> Self;
    /// The continuation-parameter component.
    fn last(&self) -> f64 {
        self.at(self.len() - 1)
    }
    /// max |y_i| over the state components (all but the parameter).
    fn amax_state(&self) -> f64 {
        (0..self.len() - 1)
            .map(|i| self.at(i).abs())
            .fold(0.0, f64::max)
    }
}

impl<const N: usize> Vector for [f64; N] {
    fn len(&self) -> usize {
        N
    }
    fn at(&self, i: usize) -> f64 {
        self[i]
    }
    #[inline]
    fn dot(&self, o: &Self) -> f64 {
        let mut s = self[0] * o[0];
        for i in 1..N {
            s += self[i] * o[i];
        }
        s
    }
    #[inline]
    fn amax(&self) -> f64 {
        let mut m = self[0].abs();
        for v in &self[1..] {
            m = m.max(v.abs());
        }
        m
    }
    #[inline]
    fn axpy(&self, a: f64, x: &Self) -> Self {
        std::array::from_fn(|i| self[i] + a * x[i])
    }
    #[inline]
    fn minus(&self, o: &Self) -> Self {
        std::array::from_fn(|i| self[i] - o[i])
    }
    #[inline]
    fn neg(&self) -> Self {
        std::array::from_fn(|i| -self[i])
    }
    #[inline]
    fn add_assign(&mut self, o: &Self) {
        for i in 0..N {
            self[i] += o[i];
        }
    }
    fn unit_last(&self) -> Self {
        std::array::from_fn(|i| if i + 1 == N { 1.0 } else { 0.0 })
    }
}

impl Vector for DVector<f64> {
    fn len(&self) -> usize {
        self.nrows()
    }
    fn at(&self, i: usize) -> f64 {
        self[i]
    }
    fn dot(&self, o: &Self) -> f64 {
        self.dot(o)
    }
    fn amax(&self) -> f64 {
        self.amax()
    }
    fn axpy(&self, a: f64, x: &Self) -> Self {
        self + x * a
    }
    fn minus(&self, o: &Self) -> Self {
        self - o
    }
    fn neg(&self) -> Self {
        -self
    }
    fn add_assign(&mut self, o: &Self) {
        *self += o;
    }
    fn unit_last(&self) -> Self {
        let mut e = DVector::zeros(self.nrows());
        e[self.nrows() - 1] = 1.0;
        e
    }
}

/// The additional equation of the corrector.
#[derive(Debug)]
pub enum Constraint<'a, V> {
    /// Pseudo-arc-length: `t . (y - y_pred) = 0`.
    Arc { t: &'a V, y_pred: &'a V },
    /// The problem's own equation ([`BranchProblem::constraint`]), e.g. the slip kink.
    Problem,
}

impl<V> Clone for Constraint<'_, V> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<V> Copy for Constraint<'_, V> {}

/// Result of one corrector run.
#[derive(Debug, Clone)]
pub struct Corrected<V, E> {
    pub y: V,
    pub iterations: usize,
    pub converged: bool,
    /// Evaluation at `y`.
    pub eval: Option<E>,
    /// max-norm of the scaled augmented residual at `y`.
    pub residual: f64,
}

/// The corrector result of problem `P`.
pub type CorrectedOf<P> = Corrected<<P as BranchProblem>::V, <P as BranchProblem>::Eval>;

/// Outcome of a kink hook: no kink on this step, a located kink point, or a failed location
/// (the step is halved).
pub enum Kink<P> {
    None,
    Found(P),
    Failed,
}

/// A branch problem: what the engine needs to continue, stop and analyse one kind of branch.
pub trait BranchProblem {
    /// Scaled unknowns, the continuation parameter last.
    type V: Vector;
    /// One evaluation at `y`: scaled residual and Jacobian (and whatever the problem keeps).
    type Eval: Clone;
    /// A point of the branch.
    type Point: Clone;
    /// Which one-sided Jacobian to use (non-smooth problems); `()` otherwise.
    type Side: Copy;

    /// Scale of omega in the scaled unknowns [rad/s].
    fn omega_scale(&self) -> f64;
    /// Newton convergence on the scaled residual max-norm.
    fn tol_res(&self) -> f64;
    /// Newton convergence on the last step (scaled, max-norm, relative to max(1, |y|)).
    fn tol_step(&self) -> f64 {
        TOL_STEP
    }
    /// Evaluation at scaled `y`; an error makes the corrector give up (not converged).
    fn eval(&self, y: &Self::V, side: Self::Side) -> Result<Self::Eval>;
    /// max-norm of the scaled residual of an evaluation.
    fn residual_norm(&self, e: &Self::Eval) -> f64;
    /// Newton step `dy` solving `[J; row] dy = -[R; g]` (None when singular).
    fn newton_step(&self, e: &Self::Eval, row: &Self::V, g: f64) -> Option<Self::V>;
    /// Unit tangent at an evaluation, oriented like `t_prev` (problems that carry the
    /// orientation themselves use `orient`, +-1).
    fn tangent(&self, e: &Self::Eval, t_prev: &Self::V, orient: f64) -> Option<Self::V>;
    /// The problem's own constraint `(g, dg/dy)` for [`Constraint::Problem`].
    fn constraint(&self, _y: &Self::V, _e: &Self::Eval) -> (f64, Self::V) {
        unreachable!("this problem defines no constraint of its own")
    }
    /// Counts of residual evaluations so far (0 if not counted).
    fn evaluations(&self) -> usize {
        0
    }

    /// The converged start point at `opt.w_min` and its side.
    fn start(
        &self,
        opt: &ContinuationOptions,
        poll: &mut Poll,
    ) -> Result<(CorrectedOf<Self>, Self::Side)>;
    /// Number of periodic solutions at `w_min` (the branch has left the window below `w_min`
    /// for good once it has crossed omega = w_min that often).
    fn solutions_at_start(&self, opt: &ContinuationOptions) -> Result<usize>;
    /// The linear isolator (one solution everywhere; no backward tracing or phase test).
    fn linear(&self) -> bool;

    /// A branch point from a converged corrector run with tangent `t`, on `side`.
    fn make_point(
        &self,
        c: &Corrected<Self::V, Self::Eval>,
        t: Self::V,
        side: Self::Side,
    ) -> Result<Self::Point>;
    /// A point for the refinement of a special point of `test`: only what the test function
    /// and the special point need (e.g. no Hill stability for a fold or a peak); by default
    /// [`BranchProblem::make_point`].
    fn make_probe(
        &self,
        c: &Corrected<Self::V, Self::Eval>,
        t: Self::V,
        side: Self::Side,
        _test: Test,
    ) -> Result<Self::Point> {
        self.make_point(c, t, side)
    }
    fn y<'a>(&self, p: &'a Self::Point) -> &'a Self::V;
    /// Tangents arriving at and leaving a point (equal except at kinks).
    fn t_in<'a>(&self, p: &'a Self::Point) -> &'a Self::V;
    fn t_out<'a>(&self, p: &'a Self::Point) -> &'a Self::V;
    fn omega(&self, p: &Self::Point) -> f64;
    /// The side of the branch leaving `p`.
    fn side(&self, p: &Self::Point) -> Self::Side;
    /// The same point traversed the other way (tangents negated and in/out swapped).
    fn reverse(&self, p: &Self::Point) -> Self::Point;
    /// Relative amplitude for the amplitude cap [m].
    fn amplitude(&self, p: &Self::Point) -> f64;
    /// Z and the length a of the isolator [m] (the amplitude cap is 100 max(Z, a)).
    fn amplitude_scale(&self) -> f64;
    /// Is `p` stable and on the post-resonance branch (far-end test beyond w_max)?
    fn post_resonance(&self, p: &Self::Point) -> Result<bool>;
    /// Hint appended to the step-underflow message.
    fn underflow_hint(&self) -> &'static str {
        ""
    }
    /// May the engine cross a corner that no kink hook locates (`cross_corner`)? Only where
    /// one evaluation covers both sides of it; a problem whose `Side` selects the formula of
    /// one regime says no (the crossing would continue that regime's formula beyond it).
    fn crosses_corners(&self) -> bool {
        true
    }
    /// Marks `p` as the point where a corner was crossed: `located` when `p` lies on the corner
    /// (bisection on [`regime`](Self::regime)), else the corner lies just after `p` (a no-op
    /// where points cannot say).
    fn mark_crossed(&self, _p: &mut Self::Point, _located: bool) {}
    /// Was a corner crossed at `p` ([`mark_crossed`](Self::mark_crossed)), and was it located?
    fn crossed_at(&self, _p: &Self::Point) -> Option<bool> {
        None
    }
    /// The regime of an evaluation, piecewise constant along the branch (e.g. the slip phases
    /// per cycle), or None. Where it differs on the two sides of a crossed corner, the engine
    /// locates the corner by bisection on it.
    fn regime(&self, _e: &Self::Eval) -> Option<u64> {
        None
    }
    /// Hint appended to the amplitude-cap message.
    fn amplitude_hint(&self) -> &'static str;

    /// Kink hook before correcting the predictor `pred = y + ds t_out` from `p`.
    fn kink_before(
        &self,
        _p: &Self::Point,
        _pred: &Self::V,
        _ds: f64,
        _orient: f64,
        _opt: &ContinuationOptions,
        _poll: &mut Poll,
    ) -> Result<Kink<Self::Point>> {
        Ok(Kink::None)
    }
    /// Kink hook after a converged corrector run from `p`.
    fn kink_after(
        &self,
        _p: &Self::Point,
        _c: &Corrected<Self::V, Self::Eval>,
        _orient: f64,
        _opt: &ContinuationOptions,
        _poll: &mut Poll,
    ) -> Result<Kink<Self::Point>> {
        Ok(Kink::None)
    }
    /// Is `p` a kink inserted by the hook; then `Some(true)` for slip onset, `Some(false)` end.
    fn kink_kind(&self, _p: &Self::Point) -> Option<bool> {
        None
    }

    /// The test functions of this problem.
    fn tests(&self) -> &'static [Test];
    /// Index of the first-harmonic sine coefficient in `y` (peak tests).
    fn first_harmonic(&self) -> usize;
    /// Stability indicator of `p` on the arriving (`out = false`) or leaving side.
    fn stability_test(&self, p: &Self::Point, out: bool) -> f64;
}

fn test_value<P: BranchProblem>(prob: &P, test: Test, p: &P::Point, out: bool) -> f64 {
    let t = if out { prob.t_out(p) } else { prob.t_in(p) };
    let y = prob.y(p);
    let i = prob.first_harmonic();
    match test {
        Test::Fold => t.last(),
        Test::Stability => prob.stability_test(p, out),
        Test::PeakTAbs => y.at(i) * t.at(i) + y.at(i + 1) * t.at(i + 1),
        Test::PeakTRel => (y.at(i) - 1.0) * t.at(i) + y.at(i + 1) * t.at(i + 1),
    }
}

/// Newton corrector for `[R(y); constraint] = 0` from `y0` (the Jacobian of `side`), checking
/// `poll` once per iteration.
pub fn correct<P: BranchProblem>(
    prob: &P,
    y0: P::V,
    constraint: Constraint<'_, P::V>,
    side: P::Side,
    max_iter: usize,
    poll: &mut Poll,
) -> Result<Corrected<P::V, P::Eval>> {
    let mut y = y0;
    let mut last = f64::INFINITY;
    let mut out = Corrected {
        y: y.clone(),
        iterations: 0,
        converged: false,
        eval: None,
        residual: f64::INFINITY,
    };
    let n = y.len() - 1;
    for it in 0..=max_iter {
        poll.tick()?;
        let Ok(e) = prob.eval(&y, side) else {
            return Ok(out);
        };
        let (g, row) = match constraint {
            Constraint::Arc { t, y_pred } => (t.dot(&y.minus(y_pred)), None),
            Constraint::Problem => {
                let (g, row) = prob.constraint(&y, &e);
                (g, Some(row))
            }
        };
        let rn = prob.residual_norm(&e).max(g.abs());
        let done = it > 0 && last <= prob.tol_step() * y.amax().max(1.0) && rn <= prob.tol_res();
        let stop = done || it == max_iter;
        let dy = if stop {
            None
        } else {
            let row = match (&row, constraint) {
                (Some(r), _) => r,
                (None, Constraint::Arc { t, .. }) => t,
                (None, Constraint::Problem) => unreachable!(),
            };
            prob.newton_step(&e, row, g)
        };
        out = Corrected {
            y: y.clone(),
            iterations: it,
            converged: done,
            eval: Some(e),
            residual: rn,
        };
        if stop {
            return Ok(out);
        }
        let Some(dy) = dy else {
            return Ok(out);
        };
        last = dy.amax();
        y.add_assign(&dy);
        if !last.is_finite() || y.at(n) <= 0.0 {
            return Ok(out);
        }
    }
    Ok(out)
}

/// Damped Newton on R(y) = 0 in the unknowns y[0..n] at the fixed last unknown (omega) of
/// `y0` (n + 1 entries): the full step, halved (at most 30 times) until |R|_max falls; at most
/// `max_iter` iterations, stopping at |R|_max <= `tol`, a singular Jacobian or a step that
/// does not reduce |R|_max. `eval` gives (R, dR/dy) (n and n x (n + 1), an error where y cannot
/// be evaluated). Returns the best iterate (the corrector then polishes and judges it).
pub fn damped_newton(
    y0: DVector<f64>,
    max_iter: usize,
    tol: f64,
    poll: &mut Poll,
    eval: impl Fn(&DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)>,
) -> Result<DVector<f64>> {
    let n = y0.len() - 1;
    let mut y = y0;
    let Ok((mut r, mut js)) = eval(&y) else {
        return Ok(y);
    };
    for _ in 0..max_iter {
        let rn = r.amax();
        if rn <= tol {
            break;
        }
        let a = js.view((0, 0), (n, n)).into_owned();
        let Some(dq) = a.lu().solve(&(-&r)) else {
            break;
        };
        let mut lam = 1.0;
        let mut moved = false;
        for _ in 0..30 {
            poll.tick()?;
            let mut yt = y.clone();
            for i in 0..n {
                yt[i] += lam * dq[i];
            }
            if let Ok((rt, jt)) = eval(&yt) {
                if rt.amax() < rn {
                    y = yt;
                    r = rt;
                    js = jt;
                    moved = true;
                    break;
                }
            }
            lam *= 0.5;
        }
        if !moved {
            break;
        }
    }
    Ok(y)
}

/// Newton step of a dense problem: solves `[J; row] dy = -[r; g]` by LU (`js` is n x (n+1)).
pub fn dense_step(
    js: &DMatrix<f64>,
    r: &DVector<f64>,
    row: &DVector<f64>,
    g: f64,
) -> Option<DVector<f64>> {
    let n = js.nrows();
    let mut a = DMatrix::zeros(n + 1, n + 1);
    a.view_mut((0, 0), (n, n + 1)).copy_from(js);
    for j in 0..=n {
        a[(n, j)] = row[j];
    }
    let mut b = DVector::zeros(n + 1);
    for i in 0..n {
        b[i] = -r[i];
    }
    b[n] = -g;
    a.lu().solve(&b)
}

/// Unit tangent of a dense problem with `t . t_prev > 0`: solves `[J; t_prev] t = e_(n+1)`.
pub fn dense_tangent(js: &DMatrix<f64>, t_prev: &DVector<f64>) -> Option<DVector<f64>> {
    let n = js.nrows();
    let mut a = DMatrix::zeros(n + 1, n + 1);
    a.view_mut((0, 0), (n, n + 1)).copy_from(js);
    for j in 0..=n {
        a[(n, j)] = t_prev[j];
    }
    let mut b = DVector::zeros(n + 1);
    b[n] = 1.0;
    let t = a.lu().solve(&b)?;
    let nn = t.norm();
    if nn > 0.0 && nn.is_finite() {
        Some(t / nn)
    } else {
        None
    }
}

/// The branch of a [`RunBranch`] problem, its special points as handed out.
pub type RunResult<P> = Result<Branch<<P as BranchProblem>::Point, <P as RunBranch>::Special>>;

/// The entry points of every branch problem built from a model (e.g. [`crate::hb::Hb1`]), with
/// omega scaled by ws = (w_max - w_min) / 10 of the window.
pub trait RunBranch: BranchProblem + Sized {
    /// What the problem is built from.
    type Model;
    /// A special point as handed out.
    type Special;

    /// The problem for `model` on the window of `opt` (validated), omega scale `omega_scale`.
    fn build(model: Self::Model, omega_scale: f64, opt: &ContinuationOptions) -> Result<Self>;

    /// A special point of the engine as handed out.
    fn special(s: SpecialPoint<Self::Point>) -> Self::Special;

    /// Runs the whole continuation (never checks for interruption).
    fn run(model: Self::Model, opt: &ContinuationOptions) -> RunResult<Self> {
        Self::run_polled(model, opt, &mut Poll::never())
    }

    /// [`run`](Self::run) calling `check` about every 0.2 s of wall time (between corrector
    /// iterations, points and refinement steps); an error from it (e.g.
    /// [`QzsError::Interrupted`]) aborts the run and is returned.
    fn run_with_check(
        model: Self::Model,
        opt: &ContinuationOptions,
        check: &mut dyn FnMut() -> Result<()>,
    ) -> RunResult<Self> {
        Self::run_polled(model, opt, &mut Poll::new(poll::INTERVAL, check))
    }

    /// [`run`](Self::run) with a caller-made [`Poll`] (any interval).
    fn run_polled(
        model: Self::Model,
        opt: &ContinuationOptions,
        poll: &mut Poll,
    ) -> RunResult<Self> {
        opt.validate()?;
        let prob = Self::build(model, (opt.w_max - opt.w_min) / 10.0, opt)?;
        Ok(run_polled(&prob, opt, poll)?.map_special(Self::special))
    }
}

/// The engine: runs the whole continuation of `prob`, calling `poll` (between corrector
/// iterations, points and refinement steps); [`RunBranch`] builds the problem and calls it.
pub fn run_polled<P: BranchProblem>(
    prob: &P,
    opt: &ContinuationOptions,
    poll: &mut Poll,
) -> Result<Branch<P::Point>> {
    opt.validate()?;
    let (c0, side0) = prob.start(opt, poll)?;
    let e0 = c0.eval.as_ref().expect("converged start has an evaluation");
    let e_w = c0.y.unit_last();
    let mut t0 = prob
        .tangent(e0, &e_w, 1.0)
        .ok_or_else(|| QzsError::Newton {
            omega: opt.w_min,
            iterations: c0.iterations,
            residual: c0.residual,
            hint: "singular Jacobian at the start point (a fold at w_min); move w_min".into(),
        })?;
    let mut orient = 1.0;
    if t0.last() < 0.0 {
        orient = -1.0;
        t0 = t0.neg();
    }
    let first = prob.make_point(&c0, t0, side0)?;
    let mut stats = Stats::default();
    let n_min = prob.solutions_at_start(opt)?.max(1);
    let mut crossings = 1usize; // the start point
    let (mut points, mut status, mut message) = trace(
        prob,
        first.clone(),
        orient,
        opt,
        n_min,
        &mut crossings,
        &mut stats,
        poll,
    )?;
    // With several solutions at w_min the branch also continues to lower frequencies from the
    // start (e.g. to a jump-up fold below w_min and back along the middle and upper branches):
    // traced backwards and prepended.
    if crossings < n_min && !prob.linear() {
        // one point budget for the whole branch
        let ob = ContinuationOptions {
            max_points: (opt.max_points + 1).saturating_sub(points.len()).max(2),
            ..*opt
        };
        let b = prob.reverse(&first);
        let (back, st, msg) = trace(
            prob,
            b,
            -orient,
            &ob,
            n_min,
            &mut crossings,
            &mut stats,
            poll,
        )?;
        let mut all: Vec<P::Point> = back[1..].iter().rev().map(|q| prob.reverse(q)).collect();
        all.append(&mut points);
        points = all;
        if st == Status::PointCap {
            status = st;
            message = format!(
                "stopped after max_points = {} points (forward and backwards from w_min) before \
                 the branch left the window; raise max_points",
                opt.max_points
            );
        } else if st != Status::Complete {
            status = st;
            message = format!("backwards from w_min: {msg}");
        } else if status == Status::Complete {
            message = format!("{message}; backwards from w_min: {msg}");
        }
    }
    stats.evaluations = prob.evaluations();
    let mut branch = Branch {
        points,
        special: Vec::new(),
        status,
        message,
        stats,
        omega_scale: prob.omega_scale(),
    };
    special_points(prob, &mut branch, opt.refine, poll)?;
    branch.stats.evaluations = prob.evaluations();
    Ok(branch)
}

/// Drops the corner that [`trace`] found ahead of the point before it, with the points of the
/// smallest steps after it, when no step larger than those could leave it (at most 8 times
/// per trace): the step becomes half the one it was found with. The number of points dropped.
fn drop_corner<T>(points: &mut Vec<T>, st: &mut Stuck, ds: &mut f64) -> Option<usize> {
    match st.ahead.take() {
        Some((i, ds_found)) if i > 0 && i < points.len() && st.dropped < 8 => {
            let n = points.len() - i;
            points.truncate(i);
            *ds = 0.5 * ds_found;
            st.dropped += 1;
            Some(n)
        }
        _ => None,
    }
}

/// What lets [`trace`] go on once the step has fallen below `ds_min`.
#[derive(Default)]
struct Stuck {
    /// A corner found ahead of a point (kink_before) and the step it was found with.
    ahead: Option<(usize, f64)>,
    /// Corners dropped ([`drop_corner`], at most 8 per trace).
    dropped: usize,
    /// Corners crossed ([`cross_corner`], at most 16 per trace).
    crossed: usize,
    /// No lookahead for corners in the next step (set after a drop).
    skip_lookahead: bool,
}

impl Stuck {
    /// Below `ds_min`: a corner found ahead that no step can leave is dropped
    /// ([`drop_corner`]), else a corner that no kink hook locates is crossed from the last point
    /// ([`cross_corner`]). True when the trace goes on (after a drop without lookahead for one
    /// step), false when the branch ends with step_underflow.
    fn recover<P: BranchProblem>(
        &mut self,
        prob: &P,
        points: &mut Vec<P::Point>,
        ds: &mut f64,
        (orient, opt): (f64, &ContinuationOptions),
        stats: &mut Stats,
        poll: &mut Poll,
    ) -> Result<bool> {
        if let Some(n) = drop_corner(points, self, ds) {
            stats.steps_accepted -= n;
            self.skip_lookahead = true;
            return Ok(true);
        }
        if self.crossed < 16 && prob.crosses_corners() {
            let last = points.last().expect("non-empty");
            if let Some((q, ra, rb)) = cross_corner(prob, last, orient, opt, stats, poll)? {
                // a corner the hooks located (a point of the last few, within 1e-6) is
                // reported as such already
                let y = prob.y(last).clone();
                let n = points.len();
                let hooked = points[n.saturating_sub(4)..]
                    .iter()
                    .any(|k| prob.kink_kind(k).is_some() && prob.y(k).minus(&y).amax() <= 1e-6);
                if !hooked {
                    let at = match (ra, rb) {
                        (Some(a), Some(b)) if a != b => {
                            locate_corner(prob, last, &q, a, orient, opt, stats, poll)?
                        }
                        _ => None,
                    };
                    match at {
                        Some(mut c) => {
                            prob.mark_crossed(&mut c, true);
                            points.push(c);
                            stats.steps_accepted += 1;
                        }
                        None => prob.mark_crossed(points.last_mut().expect("non-empty"), false),
                    }
                }
                points.push(q);
                stats.steps_accepted += 1;
                self.crossed += 1;
                self.ahead = None;
                *ds = 1e-3_f64.min(opt.ds_max);
                return Ok(true);
            }
        }
        Ok(false)
    }
}

/// [`correct`] from `pred` on the pseudo-arc-length hyperplane through it normal to `t`, with
/// the continuation's iteration cap, its iterations added to `stats`.
fn correct_arc<P: BranchProblem>(
    prob: &P,
    pred: P::V,
    t: &P::V,
    side: P::Side,
    opt: &ContinuationOptions,
    stats: &mut Stats,
    poll: &mut Poll,
) -> Result<CorrectedOf<P>> {
    let c = correct(
        prob,
        pred.clone(),
        Constraint::Arc { t, y_pred: &pred },
        side,
        opt.max_iter,
        poll,
    )?;
    stats.newton_iterations += c.iterations;
    Ok(c)
}

/// The branch past a corner that no kink hook locates (a regime change inside the problem's
/// own residual, e.g. a second slip phase per cycle appearing in the ratchet's march), once the
/// steps have crept into it: `p` lies within about `ds_min` of the corner, and the corrector
/// cannot leave it along the arriving tangent when the leaving piece turns back by more than 90
/// degrees (the arc-length hyperplane misses it; Newton alternates between the two pieces).
/// The leaving piece's tangent is the null direction of the Jacobian just beyond `p`; both of
/// its orientations are tried with a short arc-length step, and a point that lies back on the
/// arriving piece or away from the step is refused. The first point on the leaving piece, or
/// None (the branch then ends with `step_underflow` as before). With the point, the problem's
/// regimes at `p` and at it.
type Crossing<P> = (<P as BranchProblem>::Point, Option<u64>, Option<u64>);

fn cross_corner<P: BranchProblem>(
    prob: &P,
    p: &P::Point,
    orient: f64,
    opt: &ContinuationOptions,
    stats: &mut Stats,
    poll: &mut Poll,
) -> Result<Option<Crossing<P>>> {
    let (y, t1) = (prob.y(p), prob.t_out(p));
    let side = prob.side(p);
    for probe in [1e-7, 1e-5] {
        let Ok(e) = prob.eval(&y.axpy(probe, t1), side) else {
            continue;
        };
        let Some(t2) = prob.tangent(&e, t1, orient) else {
            continue;
        };
        for d in [t2.clone(), t2.neg()] {
            for step in [1e-6, 1e-4] {
                let c = correct_arc(prob, y.axpy(step, &d), &d, side, opt, stats, poll)?;
                if !c.converged {
                    continue;
                }
                let dy = c.y.minus(y);
                let len = dy.dot(&dy).sqrt();
                if len > 4.0 * step || dy.dot(t1) < -0.99 * len {
                    continue;
                }
                let Some(tn) = c.eval.as_ref().and_then(|e| prob.tangent(e, &d, orient)) else {
                    continue;
                };
                let rb = c.eval.as_ref().and_then(|e| prob.regime(e));
                let ra = prob.eval(y, side).ok().and_then(|e| prob.regime(&e));
                return Ok(Some((prob.make_point(&c, tn, side)?, ra, rb)));
            }
        }
    }
    Ok(None)
}

/// The corner crossed from `p` (regime `ra`, arriving piece) to `q` (another regime, leaving
/// piece), located by bisection on the regime: each probe is the corrector's solution on the
/// hyperplane through `p + theta (q - p)` normal to the sum of the two pieces' tangents (a
/// direction along which both pieces advance, whatever the turn between them up to 180
/// degrees), and its regime says on which piece it lies. The last probe on the arriving piece
/// once the bracket is below 1e-12 (scaled; at most 60 probes), with its own tangent; None
/// when no probe landed there or one failed to converge before the bracket was 1e-9.
#[allow(clippy::too_many_arguments)]
fn locate_corner<P: BranchProblem>(
    prob: &P,
    p: &P::Point,
    q: &P::Point,
    ra: u64,
    orient: f64,
    opt: &ContinuationOptions,
    stats: &mut Stats,
    poll: &mut Poll,
) -> Result<Option<P::Point>> {
    let side = prob.side(p);
    let (a, chord) = (prob.y(p), prob.y(q).minus(prob.y(p)));
    let t1 = prob.t_out(p);
    let d = t1.axpy(1.0, prob.t_in(q));
    let len = chord.dot(&chord).sqrt();
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    let mut best = None;
    for _ in 0..60 {
        if (hi - lo) * len <= 1e-12 {
            break;
        }
        let mid = 0.5 * (lo + hi);
        let c = correct_arc(prob, a.axpy(mid, &chord), &d, side, opt, stats, poll)?;
        let r = c.eval.as_ref().and_then(|e| prob.regime(e));
        if !c.converged || r.is_none() {
            if (hi - lo) * len > 1e-9 {
                return Ok(None);
            }
            break;
        }
        if r == Some(ra) {
            lo = mid;
            best = Some(c);
        } else {
            hi = mid;
        }
    }
    let Some(c) = best else { return Ok(None) };
    let Some(t) = c.eval.as_ref().and_then(|e| prob.tangent(e, t1, orient)) else {
        return Ok(None);
    };
    Ok(Some(prob.make_point(&c, t, side)?))
}

/// Follows the branch from `first` along its leaving tangent until it leaves the window for
/// good (beyond w_max on the post-resonance branch, or below w_min after passing all solutions
/// there) or a cap is hit.
#[allow(clippy::too_many_arguments)]
fn trace<P: BranchProblem>(
    prob: &P,
    first: P::Point,
    orient: f64,
    opt: &ContinuationOptions,
    n_min: usize,
    crossings: &mut usize,
    stats: &mut Stats,
    poll: &mut Poll,
) -> Result<(Vec<P::Point>, Status, String)> {
    let ws = prob.omega_scale();
    let linear = prob.linear();
    let mut points = vec![first];
    let mut ds = opt.ds_initial;
    let mut status = Status::PointCap;
    let mut message = format!(
        "stopped after max_points = {} points before the branch left the window; raise \
         max_points",
        opt.max_points
    );
    let mut guard = 0usize;
    // accuracy control: the step at which a corner was first seen inside a step (angle above
    // 4 max_angle), to resume from once the corner is passed at the smallest steps
    let mut ds_resume: Option<f64> = None;
    // a corner found ahead of a point (kink_before) and the step it was found with: if no
    // step can leave it, it is dropped and the branch goes on from the point before it with
    // half that step and without looking ahead for corners (once per corner; a finder can land
    // on a corner past a fold that lies between the point and it, on nearly parallel pieces)
    let mut stuck = Stuck::default();
    while points.len() < opt.max_points {
        guard += 1;
        if guard > 20 * opt.max_points {
            break;
        }
        poll.tick()?;
        let p = points.last().expect("non-empty").clone();
        let (y, t) = (prob.y(&p), prob.t_out(&p));
        let pred = y.axpy(ds, t);
        let side = prob.side(&p);
        // anticipated kink crossing: locate the kink first; otherwise correct, and if the
        // step crossed the kink without the predictor noticing, locate it in between
        let mut kink = if stuck.skip_lookahead {
            Kink::None
        } else {
            prob.kink_before(&p, &pred, ds, orient, opt, poll)?
        };
        let looked_ahead = !stuck.skip_lookahead;
        stuck.skip_lookahead = false;
        let mut c = None;
        let after = matches!(kink, Kink::None);
        if after {
            let cc = correct_arc(prob, pred.clone(), t, side, opt, stats, poll)?;
            if cc.converged {
                kink = prob.kink_after(&p, &cc, orient, opt, poll)?;
            }
            c = Some(cc);
        }
        // a located kink is the next point, a failed search halves the step; the step-size
        // floor is tested after a failure, and after a kink located behind the step
        if !matches!(kink, Kink::None) {
            let failed = matches!(kink, Kink::Failed);
            if let Kink::Found(k) = kink {
                stats.steps_accepted += 1;
                points.push(k);
                stuck.ahead = (looked_ahead && !after).then_some((points.len() - 1, ds));
            } else {
                stats.steps_rejected += 1;
                ds *= 0.5;
            }
            if (failed || after) && ds < opt.ds_min {
                if stuck.recover(prob, &mut points, &mut ds, (orient, opt), stats, poll)? {
                    continue;
                }
                status = Status::StepUnderflow;
                let omega = prob.omega(&p);
                message =
                    format!("could not locate the slip kink U = d near omega = {omega} rad/s");
                break;
            }
            continue;
        }
        let c = c.expect("corrected: no kink located before the step");
        let tn = match (&c.eval, c.converged) {
            (Some(e), true) => prob.tangent(e, t, orient),
            _ => None,
        };
        let mut ok = false;
        if let Some(tn) = tn {
            let ang = tn.dot(t).clamp(-1.0, 1.0).acos();
            if opt.step_tol.is_some() && ang > 4.0 * opt.max_angle && ds_resume.is_none() {
                ds_resume = Some(ds);
            }
            // accuracy control: the corrector's distance from the Euler predictor
            // (~ curvature ds^2 / 2 in scaled units)
            let fp = match opt.step_tol {
                None => Some(2.0),
                Some(tol) => {
                    let dist = c.y.minus(&pred).amax();
                    if dist > 4.0 * tol {
                        None
                    } else if dist > 0.0 {
                        Some((tol / dist).sqrt().clamp(0.5, 2.0))
                    } else {
                        Some(2.0)
                    }
                }
            };
            let small = ds <= 4.0 * opt.ds_min;
            if (ang <= opt.max_angle && fp.is_some()) || small {
                let fi = (opt.target_iter as f64 / c.iterations.max(1) as f64).clamp(0.5, 2.0);
                let fa = if ang > 0.0 {
                    (0.8 * opt.max_angle / ang).clamp(0.5, 2.0)
                } else {
                    2.0
                };
                let fa = fa.min(fp.unwrap_or(0.5));
                points.push(prob.make_point(&c, tn, side)?);
                stats.steps_accepted += 1;
                if !small {
                    stuck.ahead = None; // the branch left the corner
                }
                // relative resolution for large responses: the cap grows with |X|/Z; outside
                // the window it grows with the (scaled) distance from it
                let yw = [opt.w_min / ws, opt.w_max / ws];
                let dist = (yw[0] - y.last()).max(y.last() - yw[1]).max(0.0);
                let ds_cap = opt.ds_max * (y.amax_state() / 10.0).max(1.0) * (1.0 + dist);
                ds = (ds * fi.min(fa)).min(ds_cap);
                if opt.step_tol.is_some() && ang > opt.max_angle {
                    if let Some(r) = ds_resume.take() {
                        // a corner passed: resume near the step before it (a step too long
                        // for the leaving side is rejected and halved as usual)
                        ds = ds.max(0.25 * r).min(ds_cap);
                    }
                }
                ok = true;
            }
        }
        if !ok {
            stats.steps_rejected += 1;
            ds *= 0.5;
            if ds < opt.ds_min {
                if stuck.recover(prob, &mut points, &mut ds, (orient, opt), stats, poll)? {
                    continue;
                }
                status = Status::StepUnderflow;
                message = format!(
                    "Newton failed with the smallest step ds = {:e} at omega = {} rad/s \
                     (residual {:e}); the branch may end at a singular point{}",
                    opt.ds_min,
                    prob.omega(&p),
                    c.residual,
                    prob.underflow_hint()
                );
                break;
            }
            continue;
        }
        // termination
        let q = points.last().expect("non-empty");
        let (wq, wp) = (prob.omega(q), prob.omega(&points[points.len() - 2]));
        if (wp - opt.w_min) * (wq - opt.w_min) < 0.0 {
            *crossings += 1;
        }
        let dir = prob.t_out(q).last();
        if wq > opt.omega_far {
            status = Status::OmegaCap;
            message = format!(
                "the branch went beyond omega_far = {} rad/s without returning; raise omega_far \
                 to follow it further",
                opt.omega_far
            );
            break;
        }
        if wq < 1e-3 * opt.w_min {
            status = Status::Complete;
            message = "the branch left the window towards omega -> 0 (below w_min / 1000)".into();
            break;
        }
        if prob.amplitude(q) > AMPLITUDE_CAP * prob.amplitude_scale() {
            status = Status::AmplitudeCap;
            message = format!(
                "the relative amplitude exceeds {AMPLITUDE_CAP} max(Z, a) at omega = {wq} rad/s{}",
                prob.amplitude_hint()
            );
            break;
        }
        // the unstable middle branch is also post-resonance: post_resonance requires stability
        if wq > opt.w_max && dir > 0.0 && prob.post_resonance(q)? {
            status = Status::Complete;
            message = "the branch left the window for good (beyond w_max on the post-resonance \
                       branch)"
                .into();
            break;
        }
        if wq < opt.w_min && dir < 0.0 && (linear || *crossings >= n_min) {
            status = Status::Complete;
            message = format!(
                "the branch left the window for good (below w_min after passing all {n_min} \
                 solution(s) at w_min)"
            );
            break;
        }
    }
    Ok((points, status, message))
}

/// Detects and refines the special points of a branch.
fn special_points<P: BranchProblem>(
    prob: &P,
    br: &mut Branch<P::Point>,
    refine: bool,
    poll: &mut Poll,
) -> Result<()> {
    let tests = prob.tests();
    let pts = &br.points;
    let mut out = Vec::new();
    for (i, p) in pts.iter().enumerate() {
        poll.tick()?;
        if let Some(onset) = prob.kink_kind(p) {
            let kink = |kind| SpecialPoint {
                kind,
                point: p.clone(),
                index: i,
                smooth: false,
                refined: true,
            };
            out.push(kink(if onset {
                SpecialKind::SlipOnset
            } else {
                SpecialKind::SlipEnd
            }));
            for &test in tests {
                let a = test_value(prob, test, p, false);
                let b = test_value(prob, test, p, true);
                if a * b < 0.0 && (!test.max_only() || a > 0.0) {
                    out.push(kink(test.kind(a)));
                }
            }
        }
        if let Some(located) = prob.crossed_at(p) {
            out.push(SpecialPoint {
                kind: SpecialKind::Corner,
                point: p.clone(),
                index: i,
                smooth: false,
                refined: located,
            });
        }
        let Some(q) = pts.get(i + 1) else { break };
        for &test in tests {
            let a = test_value(prob, test, p, true);
            let b = test_value(prob, test, q, false);
            if a * b < 0.0 && (!test.max_only() || a > 0.0) {
                let found = if refine {
                    refine_on(prob, p, q, test, a, b, &mut br.stats, poll)?
                } else {
                    None
                };
                let refined = found.is_some();
                out.push(SpecialPoint {
                    kind: test.kind(a),
                    point: found.unwrap_or_else(|| q.clone()),
                    index: i,
                    smooth: true,
                    refined,
                });
            }
        }
    }
    mark_corners(prob, &mut out);
    // in branch order: by interval, then by the distance along the interval's leaving tangent
    // (as a fraction of the interval); points closer than 1e-5 of the interval keep the order of
    // the tests (a fold before its stability change, refined 1e-8 to 1e-6 apart)
    let mut along: Vec<f64> = out
        .iter()
        .map(|s| {
            let Some(q) = pts.get(s.index + 1) else {
                return 0.0;
            };
            let (p, t) = (&pts[s.index], prob.t_out(&pts[s.index]));
            t.dot(&prob.y(&s.point).minus(prob.y(p))) / t.dot(&prob.y(q).minus(prob.y(p)))
        })
        .collect();
    let mut swapped = true;
    while swapped {
        swapped = false;
        for k in 1..out.len() {
            if out[k - 1].index == out[k].index && along[k - 1] > along[k] + 1e-5 {
                out.swap(k - 1, k);
                along.swap(k - 1, k);
                swapped = true;
            }
        }
    }
    br.special = out;
    Ok(())
}

/// Special points of the tests that the refinement located on a slip onset/end of the same
/// interval (to [`CORNER_TOL`]) sit on the corner of the branch there: a fold there is a
/// non-smooth fold (the parameter component of the tangent jumps across zero), so it is marked
/// non-smooth and moved onto the corner, which the kink hook locates exactly. The hook reports
/// such a fold at the corner itself (the tests across its one-sided tangents), so pairs are rare.
fn mark_corners<P: BranchProblem>(prob: &P, out: &mut [SpecialPoint<P::Point>]) {
    let slip: Vec<(usize, P::Point)> = out
        .iter()
        .filter(|s| s.refined && matches!(s.kind, SpecialKind::SlipOnset | SpecialKind::SlipEnd))
        .map(|s| (s.index, s.point.clone()))
        .collect();
    for s in out.iter_mut() {
        if !s.smooth || !s.refined {
            continue;
        }
        let y = prob.y(&s.point);
        if let Some((_, k)) = slip
            .iter()
            .find(|(i, k)| *i == s.index && prob.y(k).minus(y).amax() <= CORNER_TOL)
        {
            s.point = k.clone();
            s.smooth = false;
        }
    }
}

/// Why the refinement stopped early: no converged point (give up, keep the branch point) or an
/// error from the poll (abort the run).
enum Stop {
    GiveUp,
    Error(QzsError),
}

/// Root of the test function on the arc parameter of the interval (p, q) by the Illinois
/// iteration; the point at the last evaluation (None when a corrector fails).
#[allow(clippy::too_many_arguments)]
fn refine_on<P: BranchProblem>(
    prob: &P,
    p: &P::Point,
    q: &P::Point,
    test: Test,
    fa: f64,
    fb: f64,
    stats: &mut Stats,
    poll: &mut Poll,
) -> Result<Option<P::Point>> {
    let t = prob.t_out(p);
    let y0 = prob.y(p);
    let dq = prob.y(q).minus(y0);
    let s_end = t.dot(&dq);
    if s_end <= 0.0 {
        return Ok(None);
    }
    let side = prob.side(p);
    let mut best = None;
    let mut at = |s: f64| -> std::result::Result<f64, Stop> {
        let guess = y0.axpy(s / s_end, &dq);
        let pred = y0.axpy(s, t);
        let c = correct(
            prob,
            guess,
            Constraint::Arc { t, y_pred: &pred },
            side,
            REFINE_ITER,
            poll,
        )
        .map_err(Stop::Error)?;
        let e = match (&c.eval, c.converged) {
            (Some(e), true) => e,
            _ => return Err(Stop::GiveUp),
        };
        let tn = prob.tangent(e, t, 1.0).ok_or(Stop::GiveUp)?;
        // the tangent keeps the orientation of t (re-oriented for problems that ignore t_prev)
        let tn = if tn.dot(t) < 0.0 { tn.neg() } else { tn };
        let pt = prob
            .make_probe(&c, tn, side, test)
            .map_err(|_| Stop::GiveUp)?;
        stats.refine_evaluations += 1;
        let f = test_value(prob, test, &pt, true);
        best = Some(pt);
        Ok(f)
    };
    let tol = Bracket {
        abs: REFINE_TOL * s_end.max(1.0),
        rel: 0.0,
        max_evals: REFINE_EVALS,
    };
    match try_illinois(&mut at, 0.0, fa, s_end, fb, tol) {
        Ok(_) => Ok(best),
        Err(Stop::GiveUp) => Ok(None),
        Err(Stop::Error(e)) => Err(e),
    }
}

/// Test of a [`RunBranch`] problem's interruption: a check that fails on its `n`-th call stops
/// the run with that error after exactly `n` calls; a check that always passes leaves the
/// branch unchanged and is called at least once per corrector iteration; the 0.2 s entry point
/// never checks within a shorter run.
#[cfg(test)]
pub(crate) fn check_error_aborts_the_run<P: RunBranch>(
    mk: impl Fn() -> P::Model,
    opt: &ContinuationOptions,
) {
    let zero = std::time::Duration::ZERO;
    let plain = P::run(mk(), opt).unwrap();
    let mut calls = 0usize;
    let mut ok = || {
        calls += 1;
        Ok(())
    };
    let polled = P::run_polled(mk(), opt, &mut Poll::new(zero, &mut ok)).unwrap();
    assert_eq!(polled.points.len(), plain.points.len());
    assert_eq!(polled.special.len(), plain.special.len());
    assert_eq!(polled.stats, plain.stats);
    assert!(calls >= plain.stats.newton_iterations, "{calls}");
    for n in [1, 5, calls / 2, calls] {
        let mut k = 0usize;
        let mut stop = || {
            k += 1;
            if k >= n {
                Err(QzsError::Interrupted)
            } else {
                Ok(())
            }
        };
        let r = P::run_polled(mk(), opt, &mut Poll::new(zero, &mut stop));
        assert!(matches!(r, Err(QzsError::Interrupted)), "n = {n}");
        assert_eq!(k, n);
    }
    let mut never = || Err(QzsError::Interrupted);
    let t = std::time::Instant::now();
    let r = P::run_with_check(mk(), opt, &mut never);
    if t.elapsed() < poll::INTERVAL {
        assert!(r.is_ok());
    }
}
