//! Automatic switching between the explicit DP5 and the implicit Rodas4 on a stiffness estimate.
//!
//! Explicit: Hairer's DOPRI5 test, `h·ρ` from the last two stages (both at `t + h`); stiff when it
//! exceeds 3.25 (the edge of DP5's stability region on the negative axis) in 15 attempts with no
//! run of 6 non-stiff ones between. Implicit: `h·‖D⁻¹ J D‖∞` with `D` the state scales (a bound on
//! `h·ρ(J)` that does not depend on units); back to explicit after 15 accepted steps below 2.5.
//! The thresholds follow DOPRI5 and OrdinaryDiffEq's `AutoSwitch`.

use super::dp5::Dp5;
use super::rosenbrock::Rodas4;
use super::{Attempt, DenseOutput, Stats, Stepper};
use crate::error::SolverError;
use crate::system::{HybridSystem, Vector};

const STIFF_H_RHO: f64 = 3.25;
const NONSTIFF_H_RHO: f64 = 2.5;
const TO_IMPLICIT: u32 = 15;
const TO_EXPLICIT: u32 = 15;
const RESET_STIFF_COUNT: u32 = 6;

/// DP5 while the problem is non-stiff, Rodas4 while it is stiff.
pub struct Auto<const N: usize> {
    explicit: Dp5<N>,
    implicit: Rodas4<N>,
    implicit_active: bool,
    /// Whether the last attempt was made by the implicit method (its dense output is the valid one).
    last_implicit: bool,
    switch_pending: bool,
    stiff_count: u32,
    nonstiff_count: u32,
    /// `h·‖D⁻¹ J D‖∞` of the last implicit attempt.
    h_norm_j: f64,
}

impl<const N: usize> DenseOutput<N> for Auto<N> {
    fn t0(&self) -> f64 {
        if self.last_implicit {
            self.implicit.t0()
        } else {
            self.explicit.t0()
        }
    }
    fn t1(&self) -> f64 {
        if self.last_implicit {
            self.implicit.t1()
        } else {
            self.explicit.t1()
        }
    }
    #[inline]
    fn eval(&self, t: f64) -> Vector<N> {
        if self.last_implicit {
            self.implicit.eval(t)
        } else {
            self.explicit.eval(t)
        }
    }
}

impl<const N: usize> Auto<N> {
    /// Before an attempt: make a pending switch, and note which method makes this attempt.
    #[inline(always)]
    fn prepare(&mut self, stats: &mut Stats) {
        if self.switch_pending {
            self.switch_pending = false;
            self.implicit_active = !self.implicit_active;
            self.stiff_count = 0;
            self.nonstiff_count = 0;
            self.explicit.invalidate();
            self.implicit.invalidate();
            stats.method_switches += 1;
        }
        self.last_implicit = self.implicit_active;
    }

    /// After an explicit attempt: count it stiff or not, and ask for the switch after enough.
    #[inline(always)]
    fn count_stiffness(&mut self) {
        if self.explicit.h_rho > STIFF_H_RHO {
            self.stiff_count += 1;
            self.nonstiff_count = 0;
            if self.stiff_count >= TO_IMPLICIT {
                self.switch_pending = true;
            }
        } else {
            self.nonstiff_count += 1;
            if self.nonstiff_count >= RESET_STIFF_COUNT {
                self.stiff_count = 0;
            }
        }
    }
}

/// `auto` in lanes: its explicit attempts are DP5's, made in lanes; its implicit ones alone.
impl<const N: usize> super::lanes::LaneStepper<super::dp5::Dp5Tableau, N, 7, 5> for Auto<N> {
    #[inline(always)]
    fn explicit(&mut self, stats: &mut Stats) -> Option<&mut Dp5<N>> {
        self.prepare(stats);
        (!self.implicit_active).then_some(&mut self.explicit)
    }
    #[inline(always)]
    fn erk(&mut self) -> &mut Dp5<N> {
        &mut self.explicit
    }
    #[inline(always)]
    fn explicit_done(&mut self) {
        self.count_stiffness();
    }
}

impl<const N: usize> Stepper<N> for Auto<N> {
    #[inline(always)]
    fn error_exponent(&self) -> u32 {
        if self.last_implicit {
            self.implicit.error_exponent()
        } else {
            self.explicit.error_exponent()
        }
    }

    fn new() -> Self {
        let mut explicit = Dp5::new();
        explicit.track_stiffness = true;
        Auto {
            explicit,
            implicit: Rodas4::new(),
            implicit_active: false,
            last_implicit: false,
            switch_pending: false,
            stiff_count: 0,
            nonstiff_count: 0,
            h_norm_j: 0.0,
        }
    }

    #[inline]
    fn attempt<S: HybridSystem<N>>(
        &mut self,
        sys: &S,
        mode: &S::Mode,
        t: f64,
        y: &Vector<N>,
        h: f64,
        stats: &mut Stats,
    ) -> Result<Attempt<N>, SolverError> {
        self.prepare(stats);
        if self.implicit_active {
            let a = self.implicit.attempt(sys, mode, t, y, h, stats)?;
            let scales = sys.scales();
            let jac = &self.implicit.lin.jac;
            let mut norm = 0.0f64;
            for i in 0..N {
                let row: f64 = (0..N).map(|j| (jac[(i, j)] * scales[j] / scales[i]).abs()).sum();
                norm = norm.max(row);
            }
            self.h_norm_j = h * norm;
            Ok(a)
        } else {
            let a = self.explicit.attempt(sys, mode, t, y, h, stats)?;
            self.count_stiffness();
            Ok(a)
        }
    }

    fn accepted(&mut self) {
        if self.last_implicit {
            self.implicit.accepted();
            if self.h_norm_j < NONSTIFF_H_RHO {
                self.nonstiff_count += 1;
                if self.nonstiff_count >= TO_EXPLICIT {
                    self.switch_pending = true;
                }
            } else {
                self.nonstiff_count = 0;
            }
        } else {
            self.explicit.accepted();
        }
    }

    fn invalidate(&mut self) {
        self.explicit.invalidate();
        self.implicit.invalidate();
    }

    fn truncate(&mut self, t: f64) {
        if self.last_implicit {
            self.implicit.truncate(t)
        } else {
            self.explicit.truncate(t)
        }
    }

    fn fsal_mut(&mut self) -> Option<&mut Vector<N>> {
        if self.implicit_active || self.switch_pending {
            return None;
        }
        // The caller patches rather than invalidates; the idle implicit method forgets its cache
        // as it would have.
        self.implicit.invalidate();
        self.explicit.fsal_mut()
    }
}
