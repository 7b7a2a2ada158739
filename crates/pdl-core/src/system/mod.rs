//! Assembled hybrid ODE systems on a fixed state size, and the one trait the solver drives.

pub mod actuators;
pub mod braking;
pub mod inlet;
pub mod valve;

use nalgebra::{SMatrix, SVector};

/// A state vector of `N` components on the stack.
pub type Vector<const N: usize> = SVector<f64, N>;
/// An `N × N` matrix on the stack.
pub type Matrix<const N: usize> = SMatrix<f64, N, N>;

/// Largest number of guard functions a system may have.
pub const MAX_GUARDS: usize = 10;

/// Largest number of event kinds a system may name.
pub const MAX_EVENT_KINDS: usize = 20;

/// Guard values: an event fires when a guard goes from `≥ 0` to `< 0`; `+∞` means inactive.
pub type Guards = [f64; MAX_GUARDS];

/// The right-hand side of `L` trajectories of one system type at once, one per lane
/// (docs/model.md §13): `L` systems packed, each lane in its own mode, computed by the same
/// generic law as [`HybridSystem::rhs`], so each lane's value is that function's to the bit.
pub trait LaneLaw<'a, S: HybridSystem<N> + 'a, const N: usize, const L: usize>: Sized {
    /// What the law takes from one step of the lanes: their modes, and whatever the system
    /// precomputes for a step from their times (built once an attempt).
    type Step;
    /// `L` systems in lanes; `None` if their laws differ in structure (a choice parameter) so
    /// that they cannot share lanes.
    fn pack(systems: [&'a S; L]) -> Option<Self>;
    /// A step of the lanes from times `t` in `modes` (no step crosses a breakpoint).
    fn step(&self, t: [f64; L], modes: [&S::Mode; L]) -> Self::Step;
    /// `f(t, y)` of every lane, at a time within its step.
    fn rhs(
        &self,
        t: crate::lanes::Lanes<L>,
        y: &[crate::lanes::Lanes<L>; N],
        step: &Self::Step,
    ) -> [crate::lanes::Lanes<L>; N];
    /// [`LaneLaw::rhs`] with the Jacobian (`jac[i][j] = ∂f_i/∂y_j`) and `∂f/∂t` of every lane,
    /// the numbers [`HybridSystem::rhs_jac`] gives each lane.
    fn rhs_jac(
        &self,
        t: crate::lanes::Lanes<L>,
        y: &[crate::lanes::Lanes<L>; N],
        step: &Self::Step,
        jac: &mut [[crate::lanes::Lanes<L>; N]; N],
        dfdt: &mut [crate::lanes::Lanes<L>; N],
    ) -> [crate::lanes::Lanes<L>; N];
}

/// A hybrid system: smooth dynamics within a discrete mode, guards that end a mode, and resets.
///
/// The solver knows nothing else about the physics. All methods are pure in `self`: the mode is
/// explicit state owned by the solver, which makes a run reproducible and restartable.
pub trait HybridSystem<const N: usize> {
    /// The discrete state (e.g. SEATED / FREE / FULL_OPEN and the caliper phase).
    type Mode: Copy + PartialEq + std::fmt::Debug;

    /// Names of the event kinds that [`HybridSystem::on_event`] returns, by index.
    const EVENT_KINDS: &'static [&'static str];

    /// The kind index the solver reports when it stops at an input breakpoint.
    const BREAKPOINT_KIND: usize;

    /// Nominal magnitude of each guard (its unit), like [`HybridSystem::scales`] for states. Each
    /// guard is also checked at every step's midpoint, so a dip below zero and back inside one
    /// step (a grazing contact) is found; a dip counts only if it is deeper than `atol` times
    /// this scale, the solver's own resolution of that quantity (a core resting a rounding error
    /// above its seat must not fire impacts without end). `+∞` checks a guard at step ends only,
    /// for guards that rest at zero in an equilibrium. Default: 0 (every dip counts).
    fn guard_scales(&self) -> Guards {
        [0.0; MAX_GUARDS]
    }

    /// Right-hand side `f(t, y)` in `mode`.
    fn rhs(&self, t: f64, y: &Vector<N>, mode: &Self::Mode) -> Vector<N>;

    /// `f(t, y)` together with its Jacobian `∂f/∂y` and time derivative `∂f/∂t`, analytically.
    fn rhs_jac(&self, t: f64, y: &Vector<N>, mode: &Self::Mode, jac: &mut Matrix<N>, dfdt: &mut Vector<N>)
    -> Vector<N>;

    /// Guard functions of `mode` at `(t, y)`.
    fn guards(&self, t: f64, y: &Vector<N>, mode: &Self::Mode) -> Guards;

    /// Apply the reset of guard `guard` that fired at `t`: change `y` and `mode` and return the
    /// event kind. Afterwards every guard of the new mode must be `≥ 0` or fire again at once.
    fn on_event(&self, t: f64, y: &mut Vector<N>, mode: &mut Self::Mode, guard: usize) -> usize;

    /// The mode a run starts in, projecting `y` onto it where needed.
    fn initial_mode(&self, t: f64, y: &mut Vector<N>) -> Self::Mode;

    /// The first breakpoint strictly after `t` (s), or `+∞`: an input kink, a controller sample, a
    /// scheduled switching. The solver stops exactly there and calls [`HybridSystem::on_breakpoint`].
    fn next_breakpoint(&self, t: f64, mode: &Self::Mode) -> f64;

    /// Called after [`HybridSystem::on_breakpoint`] at `t` fired and no event followed: update
    /// `f`, the right-hand side at `(t, y)` in the mode before the breakpoint, to the one in
    /// `mode`, the mode after it, recomputing only the rows a breakpoint can change (a controller
    /// sample's new coil or torque command), and return `true`; return `false` when that is not
    /// possible (the breakpoint may have changed `y`), and the solver evaluates the whole
    /// right-hand side. Saves the explicit methods' first stage after every controller sample,
    /// one evaluation in seven on the braking run.
    fn patch_rhs(&self, _t: f64, _y: &Vector<N>, _mode: &Self::Mode, _f: &mut Vector<N>) -> bool {
        false
    }

    /// Act at a breakpoint reached at `t`: sample a controller, switch a valve, or nothing. May
    /// change `y` (a discrete reset) and `mode`; returns the event kind to report.
    fn on_breakpoint(&self, _t: f64, _y: &mut Vector<N>, _mode: &mut Self::Mode) -> usize {
        Self::BREAKPOINT_KIND
    }

    /// Nominal magnitude of each state component (its unit), for absolute tolerances.
    fn scales(&self) -> Vector<N>;

    /// Whether an event of `kind` ends the run (e.g. a vehicle coming to rest). None does by default.
    fn is_terminal(&self, _kind: usize) -> bool {
        false
    }
}
