//! Event location on the dense output.

use super::DenseOutput;
use crate::system::{Guards, HybridSystem, MAX_GUARDS};

/// The earliest guard that crossed below its floor over the step, and the time it did.
///
/// A guard `g` with a finite `floor` (the solver's resolution of it, [`HybridSystem::guard_scales`]
/// times `atol`) fires when `g < −floor`, not `g < 0`: a crossing shallower than the solver
/// resolves is noise. Without this, a core whose force balance lies within rounding of its seat
/// (the valve exactly at its limit) oscillated through the seat by 10⁻¹⁶ m, far below `atol`,
/// and each pass fired an impact, until the event-rate guard stopped the run (found by the
/// property tests, Tsit5 at 0.243 A). A guard with an infinite floor fires at `g < 0` and only
/// on step ends. The guards are also evaluated at the step's midpoint, so a guard that dips and
/// comes back inside one step (a grazing contact) is found even though both step ends are
/// above the floor. Each crossing is bracketed on the step's dense output and narrowed to
/// `tol_s` by the Illinois variant of regula falsi (superlinear, and it never leaves the
/// bracket). The time returned is the bracket's far end, where the guard is already below its
/// floor, so the reset always sees the crossing as done.
pub(super) fn first_crossing<S, D, const N: usize>(
    sys: &S,
    mode: &S::Mode,
    dense: &D,
    g0: &Guards,
    g1: &Guards,
    floor: &Guards,
    tol_s: f64,
) -> Option<(f64, usize)>
where
    S: HybridSystem<N>,
    D: DenseOutput<N>,
{
    let (t0, t1) = (dense.t0(), dense.t1());
    let t_mid = 0.5 * (t0 + t1);
    let g_mid = sys.guards(t_mid, &dense.eval(t_mid), mode);
    let mut best: Option<(f64, usize)> = None;
    for i in 0..MAX_GUARDS {
        let checks_mid = floor[i].is_finite();
        let shift = shift(floor[i]);
        let (s0, s_mid, s1) = (g0[i] + shift, g_mid[i] + shift, g1[i] + shift);
        // A NaN or below-floor start value brackets nothing.
        if s0.is_nan() || s0 < 0.0 {
            continue;
        }
        // The first half-step whose ends bracket a crossing (the whole step when the midpoint
        // does not count).
        let (a, ga, mut b, mut gb) = if checks_mid && s_mid < 0.0 {
            (t0, s0, t_mid, s_mid)
        } else if s1 < 0.0 {
            if s_mid >= 0.0 {
                (t_mid, s_mid, t1, s1)
            } else {
                (t0, s0, t1, s1)
            }
        } else {
            continue;
        };
        let g = |t: f64| sys.guards(t, &dense.eval(t), mode)[i] + shift;
        // A later-found guard only matters if it crosses before the best so far.
        if let Some((t_best, _)) = best {
            if a >= t_best {
                continue;
            }
            if t_best < b {
                b = t_best;
                gb = g(b);
                if gb >= 0.0 {
                    continue;
                }
            }
        }
        let t = locate(g, a, ga, b, gb, tol_s);
        if best.is_none_or(|(tb, _)| t < tb) {
            best = Some((t, i));
        }
    }
    // A guard whose dip missed the midpoint and came back by the step's end brackets nothing
    // above; if it is already below its floor at the earliest crossing found, it crossed first
    // (a core reaching its seat and rest within one step: the rest was found, the seat not).
    let (t_best, i_best) = best?;
    let g_best = sys.guards(t_best, &dense.eval(t_best), mode);
    for i in 0..MAX_GUARDS {
        let shift = shift(floor[i]);
        let (s0, sb) = (g0[i] + shift, g_best[i] + shift);
        if i == i_best || s0.is_nan() || s0 < 0.0 || sb.is_nan() || sb >= 0.0 {
            continue;
        }
        let g = |t: f64| sys.guards(t, &dense.eval(t), mode)[i] + shift;
        let t = locate(g, t0, s0, t_best, sb, tol_s);
        if best.is_none_or(|(tb, _)| t < tb) {
            best = Some((t, i));
        }
    }
    best
}

/// Whether guard value `g` is below its `floor` (see [`first_crossing`]).
#[inline]
pub(super) fn violated(g: f64, floor: f64) -> bool {
    g + shift(floor) < 0.0
}

/// What a guard's value is shifted by before its sign is read: its floor, or 0 for a guard with
/// an infinite floor (one that fires at `g < 0`, on step ends only).
#[inline]
fn shift(floor: f64) -> f64 {
    if floor.is_finite() { floor } else { 0.0 }
}

/// The time from a step's start at which the first guard crosses below its floor (its floor
/// added, as [`first_crossing`] counts it), by linear interpolation between the guards
/// `g0` at the start and `g1` a time `h` later, and that guard; `None` if none crosses. For a
/// rejected attempt `g1` is at its end state; for the step accepted after it, the same line
/// extrapolated past its end.
#[inline]
pub(super) fn crossing_time(
    g0: &Guards,
    g1: &Guards,
    floor: &Guards,
    h: f64,
    only: Option<usize>,
) -> Option<(f64, usize)> {
    let mut best: Option<(f64, usize)> = None;
    for i in 0..MAX_GUARDS {
        if only.is_some_and(|j| j != i) {
            continue;
        }
        let shift = shift(floor[i]);
        let (s0, s1) = (g0[i] + shift, g1[i] + shift);
        // Falling towards the floor from above it (a NaN compares false and counts as neither).
        if !(s0 >= 0.0 && s1 < s0 && s1.is_finite()) {
            continue;
        }
        let tau = h * s0 / (s0 - s1);
        if tau.is_finite() && best.is_none_or(|(t, _)| tau < t) {
            best = Some((tau, i));
        }
    }
    best
}

/// Illinois root finder on a bracket with `g(a) ≥ 0 > g(b)`; returns the end with `g < 0`.
fn locate(g: impl Fn(f64) -> f64, mut a: f64, mut ga: f64, mut b: f64, mut gb: f64, tol_s: f64) -> f64 {
    let mut side = 0i8;
    for _ in 0..200 {
        if b - a <= tol_s {
            break;
        }
        let mut t = (a * gb - b * ga) / (gb - ga);
        if !(t > a && t < b) {
            t = 0.5 * (a + b);
        }
        let gt = g(t);
        if gt < 0.0 {
            b = t;
            gb = gt;
            if side == -1 {
                ga *= 0.5;
            }
            side = -1;
        } else {
            a = t;
            ga = gt;
            if side == 1 {
                gb *= 0.5;
            }
            side = 1;
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::{first_crossing, locate};
    use crate::solver::DenseOutput;
    use crate::system::{Guards, HybridSystem, MAX_GUARDS, Matrix, Vector};

    /// `y = t` over one step `[0, 1]`, with two guards: a dip below zero on (0.55, 0.8), which
    /// misses the midpoint and is back above by the end, and a plain crossing at 0.7.
    struct DipAndCross;

    impl HybridSystem<1> for DipAndCross {
        type Mode = ();
        const EVENT_KINDS: &'static [&'static str] = &["dip", "cross", "breakpoint"];
        const BREAKPOINT_KIND: usize = 2;
        fn rhs(&self, _: f64, _: &Vector<1>, _: &()) -> Vector<1> {
            Vector::<1>::new(1.0)
        }
        fn rhs_jac(&self, t: f64, y: &Vector<1>, m: &(), j: &mut Matrix<1>, d: &mut Vector<1>) -> Vector<1> {
            (j[(0, 0)], d[0]) = (0.0, 0.0);
            self.rhs(t, y, m)
        }
        fn guards(&self, _: f64, y: &Vector<1>, _: &()) -> Guards {
            let mut g = [f64::INFINITY; MAX_GUARDS];
            g[0] = (y[0] - 0.675).powi(2) - 0.125f64.powi(2);
            g[1] = 0.7 - y[0];
            g
        }
        fn on_event(&self, _: f64, _: &mut Vector<1>, _: &mut (), guard: usize) -> usize {
            guard
        }
        fn initial_mode(&self, _: f64, _: &mut Vector<1>) {}
        fn next_breakpoint(&self, _: f64, _: &()) -> f64 {
            f64::INFINITY
        }
        fn scales(&self) -> Vector<1> {
            Vector::<1>::new(1.0)
        }
    }

    struct Line;

    impl DenseOutput<1> for Line {
        fn t0(&self) -> f64 {
            0.0
        }
        fn t1(&self) -> f64 {
            1.0
        }
        fn eval(&self, t: f64) -> Vector<1> {
            Vector::<1>::new(t)
        }
    }

    #[test]
    fn a_dip_that_misses_the_midpoint_is_found_when_another_guard_crosses_inside_it() {
        let sys = DipAndCross;
        let (g0, g1) = (
            sys.guards(0.0, &Line.eval(0.0), &()),
            sys.guards(1.0, &Line.eval(1.0), &()),
        );
        let floor = [0.0; MAX_GUARDS];
        let (t, guard) = first_crossing(&sys, &(), &Line, &g0, &g1, &floor, 1e-12).expect("a crossing");
        assert_eq!(guard, 0, "the dip at 0.55 comes before the crossing at 0.7");
        assert!((t - 0.55).abs() < 1e-9, "{t}");
    }

    #[test]
    fn illinois_brackets_to_tolerance_from_the_negative_side() {
        let root = 0.3f64.sqrt();
        let t = locate(|t| 0.3 - t * t, 0.0, 0.3, 1.0, -0.7, 1e-13);
        assert!(t >= root && t - root <= 1e-13, "{t} vs {root}");
        // A guard that is flat then drops (as at a contact) still converges.
        let t = locate(|t: f64| if t < 0.7 { 1.0 } else { -1.0 }, 0.0, 1.0, 1.0, -1.0, 1e-12);
        assert!((t - 0.7).abs() <= 1e-12);
    }
}
