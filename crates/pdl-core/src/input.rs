//! Input signals against time (pressure, current): piecewise linear with optional jumps.
//!
//! Each knot is a breakpoint: the solver stops exactly there, so a kink or a jump in an input never
//! sits inside a step. Between knots the value is linear, so its second derivative is zero, which
//! the analytic `∂f/∂t` relies on.

use crate::lanes::{Lanes, Real};
use crate::params::Profile;

/// One linear piece of a signal: `value + slope·(t − t_start)`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Piece {
    t_start: f64,
    value: f64,
    slope: f64,
}

/// A piecewise-linear signal built once from a [`Profile`].
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    /// Knot times (s), strictly increasing.
    t: Vec<f64>,
    /// The linear pieces: `pieces[0]` before the first knot, `pieces[k + 1]` from knot `k` to the
    /// next. Kept so that an evaluation, which the right-hand side makes at every stage, is one
    /// short scan and one multiply-add, with no division.
    pieces: Vec<Piece>,
}

impl Signal {
    /// The signal of a profile.
    pub fn new(profile: &Profile) -> Self {
        // Knots as (time, value just before, value at and just after), and the value before them.
        let (initial, knots): (f64, Vec<(f64, f64, f64)>) = match profile {
            Profile::Constant { value } => (*value, Vec::new()),
            Profile::Ramp {
                t_start_s,
                t_end_s,
                from,
                to,
            } => (*from, vec![(*t_start_s, *from, *from), (*t_end_s, *to, *to)]),
            Profile::Step { t_s, before, after } => (*before, vec![(*t_s, *before, *after)]),
            Profile::Table { points } => (points[0][1], points.iter().map(|p| (p[0], p[1], p[1])).collect()),
        };
        let first = Piece {
            t_start: 0.0,
            value: initial,
            slope: 0.0,
        };
        let pieces = std::iter::once(first)
            .chain(knots.iter().enumerate().map(|(k, &(t_k, _, right))| Piece {
                t_start: t_k,
                value: right,
                slope: match knots.get(k + 1) {
                    Some(&(t_next, left_next, _)) => (left_next - right) / (t_next - t_k),
                    None => 0.0,
                },
            }))
            .collect();
        Signal {
            t: knots.iter().map(|k| k.0).collect(),
            pieces,
        }
    }

    /// Value and slope (per second) at time `t`; at a knot, the values just after it.
    #[inline]
    pub fn eval(&self, t: f64) -> (f64, f64) {
        // The piece index is the number of knots at or before `t`. Profiles have a handful of
        // knots, where a forward scan beats a binary search.
        let k = if self.t.len() <= 8 {
            self.t.iter().take_while(|&&tk| tk <= t).count()
        } else {
            self.t.partition_point(|&tk| tk <= t)
        };
        let p = &self.pieces[k];
        (p.value + p.slope * (t - p.t_start), p.slope)
    }

    /// The pieces a step from `t` can reach: the one at `t` and the next, with the knots that
    /// start the next and the one after it (+∞ past the last knot). A step never crosses a knot,
    /// so its stages lie on these two pieces ([`Window`]).
    #[inline]
    pub fn window(&self, t: f64) -> Window {
        let k = if self.t.len() <= 8 {
            self.t.iter().take_while(|&&tk| tk <= t).count()
        } else {
            self.t.partition_point(|&tk| tk <= t)
        };
        let now = self.pieces[k];
        Window {
            now,
            next_t: self.t.get(k).copied().unwrap_or(f64::INFINITY),
            next: self.pieces.get(k + 1).copied().unwrap_or(now),
            after_next_t: self.t.get(k + 1).copied().unwrap_or(f64::INFINITY),
        }
    }

    /// The first knot strictly after `t` (s), or +∞.
    #[inline]
    pub fn next_breakpoint(&self, t: f64) -> f64 {
        let n = self.t.partition_point(|&tk| tk <= t);
        self.t.get(n).copied().unwrap_or(f64::INFINITY)
    }
}

/// The two pieces of a signal around a step ([`Signal::window`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    now: Piece,
    next_t: f64,
    next: Piece,
    after_next_t: f64,
}

/// The windows of `L` trajectories' signals, one per lane: [`Signal::eval`] at a time in each
/// lane's window, in lanes, with the same arithmetic.
#[derive(Debug, Clone, Copy)]
pub struct WindowLanes<const L: usize> {
    now: [Lanes<L>; 3],
    next_t: Lanes<L>,
    next: [Lanes<L>; 3],
    after_next_t: Lanes<L>,
}

impl<const L: usize> WindowLanes<L> {
    /// The lanes' windows.
    #[inline(always)]
    pub fn new(each: &[Window; L]) -> Self {
        let piece = |f: fn(&Window) -> Piece| {
            [
                Lanes::from_fn(|l| f(&each[l]).t_start),
                Lanes::from_fn(|l| f(&each[l]).value),
                Lanes::from_fn(|l| f(&each[l]).slope),
            ]
        };
        WindowLanes {
            now: piece(|w| w.now),
            next_t: Lanes::from_fn(|l| each[l].next_t),
            next: piece(|w| w.next),
            after_next_t: Lanes::from_fn(|l| each[l].after_next_t),
        }
    }

    /// Value and slope at `t`, each lane on its window's piece; `None` if a lane's `t` is past
    /// its window.
    #[inline(always)]
    pub fn eval(&self, t: Lanes<L>) -> Option<(Lanes<L>, Lanes<L>)> {
        if Lanes::any(t.ge(self.after_next_t)) {
            return None;
        }
        // The piece index is the number of knots at or before `t`, as `Signal::eval` counts.
        let after = t.ge(self.next_t);
        let pick = |i: usize| Lanes::select(after, self.next[i], self.now[i]);
        let (t_start, value, slope) = (pick(0), pick(1), pick(2));
        Some((value + slope * (t - t_start), slope))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_step_and_table() {
        let r = Signal::new(&Profile::paper_ramp(3.5e6));
        assert_eq!(r.eval(0.05), (0.0, 0.0));
        let (v, s) = r.eval(0.35);
        assert!((v - 1.75e6).abs() < 1e-6 && (s - 7e6).abs() < 1e-6);
        assert_eq!(r.eval(1.0), (3.5e6, 0.0));
        assert_eq!(r.next_breakpoint(0.0), 0.1);
        assert_eq!(r.next_breakpoint(0.1), 0.6);
        assert_eq!(r.next_breakpoint(0.6), f64::INFINITY);

        let st = Signal::new(&Profile::Step {
            t_s: 0.2,
            before: 1.0,
            after: 2.0,
        });
        assert_eq!(st.eval(0.199).0, 1.0);
        assert_eq!(st.eval(0.2).0, 2.0);

        let tb = Signal::new(&Profile::Table {
            points: vec![[0.0, 0.0], [1.0, 2.0], [2.0, 2.0], [3.0, 1.0]],
        });
        assert_eq!(tb.eval(0.5), (1.0, 2.0));
        assert_eq!(tb.eval(2.5), (1.5, -1.0));
        assert_eq!(tb.eval(10.0), (1.0, 0.0));
    }
}
