//! The inlet valve and its wheel cylinder as a hybrid system (docs/model.md §1-6).
//!
//! State `y = [x, v, V_w, V_in]`: core position (m, 0 = seated), core velocity (m/s), fluid volume
//! in the wheel cylinder (m³) and fluid volume that has left the master cylinder (m³). The last two
//! have the same inflow here; they are kept apart so that volume conservation is checked across
//! every event reset rather than assumed.
//!
//! Modes: the core is SEATED, FREE or FULL_OPEN (or, with the penalty contact model, always FREE
//! and allowed to penetrate its stops); within FREE the *zone* says which smooth branch of the flow
//! area applies (throttling below the bore cap, capped above it); the caliper *segment* says which
//! branch of the piecewise-linear P-V curve applies. Every branch boundary is a guard, so no step
//! ever straddles a kink of the right-hand side.

use super::inlet::{CORE_EVENT_KINDS, CoreMask, G_CHECK, InletValve, ZoneMask};
pub use super::inlet::{Core, Slide, Zone, event};
use super::{Guards, HybridSystem, MAX_GUARDS, Matrix, Vector};
use crate::input::{Signal, WindowLanes};
use crate::lanes::{LaneMask, Lanes, Real, each_lane};
use crate::params::Params;
use crate::physics::caliper::PvCurve;
use crate::physics::check_valve::CheckValve;

/// Index of the core position `x` (m) in the state.
pub const X: usize = 0;
/// Index of the core velocity `v` (m/s) in the state.
pub const V: usize = 1;
/// Index of the wheel-cylinder volume `V_w` (m³) in the state.
pub const VW: usize = 2;
/// Index of the volume delivered by the master cylinder `V_in` (m³) in the state.
pub const VIN: usize = 3;

/// The discrete state of the valve system.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ValveMode {
    /// Core mode.
    pub core: Core,
    /// Position branch (meaningful while FREE or STUCK).
    pub zone: Zone,
    /// Sliding direction (meaningful while FREE, with friction).
    pub slide: Slide,
    /// Caliper P-V segment.
    pub segment: usize,
    /// The check valve in parallel with the inlet is off its seat.
    pub check_open: bool,
}

impl ValveMode {
    /// The CSV/JSON name of the core mode.
    pub fn core_name(&self) -> &'static str {
        self.core.name()
    }

    /// The core mode's number ([`Core::code`]).
    pub fn core_code(&self) -> i32 {
        self.core.code()
    }
}

/// The hydraulic state of one instant ([`instant`]).
struct Instant<R: Real> {
    pm_dot: R,
    dpw_dvw: R,
    dp: R,
    x: R,
    vel: R,
    zone: ZoneMask<R::Mask>,
    a_geom: R,
    a_geom_x: R,
    of: crate::physics::orifice::OrificeFlow<R>,
    /// The check valve's flow back to the master cylinder.
    back: crate::physics::check_valve::CheckFlow<R>,
    dp_dot: R,
    q_dot: R,
}

/// A valve mode as the generic law sees it, lane by lane: the core's mode and zone as masks,
/// the sliding direction, the check valve, and the line of the caliper segment.
#[derive(Debug, Clone, Copy)]
pub struct ModeMask<R: Real> {
    core: CoreMask<R::Mask>,
    zone: ZoneMask<R::Mask>,
    /// The core slides open (its Coulomb friction's sign).
    opening: R::Mask,
    check_open: R::Mask,
    /// The caliper segment's pressure at its first volume (Pa), its slope (Pa/m³) and that
    /// volume (m³): `p_w = p₀ + s (V_w − V₀)`.
    pw0_pa: R,
    pw_slope: R,
    vw0_m3: R,
}

impl ModeMask<f64> {
    /// One trajectory's mode on its caliper curve.
    #[inline(always)]
    fn of(caliper: &PvCurve, mode: &ValveMode) -> Self {
        let (pw0_pa, pw_slope, vw0_m3) = caliper.segment_line(mode.segment);
        ModeMask {
            core: mode.core.mask(),
            zone: mode.zone.mask(),
            opening: mode.slide == Slide::Opening,
            check_open: mode.check_open,
            pw0_pa,
            pw_slope,
            vw0_m3,
        }
    }
}

impl<const L: usize> ModeMask<Lanes<L>> {
    /// The modes of `L` trajectories, one per lane.
    #[inline(always)]
    fn lanes(each: &[ModeMask<f64>; L]) -> Self {
        let m = |f: fn(&ModeMask<f64>) -> bool| LaneMask::from_bools(each_lane(|l| f(&each[l])));
        ModeMask {
            core: CoreMask {
                seated: m(|e| e.core.seated),
                full_open: m(|e| e.core.full_open),
                free: m(|e| e.core.free),
            },
            zone: ZoneMask {
                below_seat: m(|e| e.zone.below_seat),
                throttling: m(|e| e.zone.throttling),
                above_stop: m(|e| e.zone.above_stop),
            },
            opening: m(|e| e.opening),
            check_open: m(|e| e.check_open),
            pw0_pa: Lanes::from_fn(|l| each[l].pw0_pa),
            pw_slope: Lanes::from_fn(|l| each[l].pw_slope),
            vw0_m3: Lanes::from_fn(|l| each[l].vw0_m3),
        }
    }
}

/// The inputs at time `t`, value and slope: one trajectory's signals, or each lane's.
trait Drive<R> {
    /// Master-cylinder pressure (Pa) and its rate (Pa/s).
    fn pm(&self, t: R) -> (R, R);
    /// Coil current (A) and its rate (A/s).
    fn current(&self, t: R) -> (R, R);
}

impl Drive<f64> for ValveSystem {
    #[inline(always)]
    fn pm(&self, t: f64) -> (f64, f64) {
        self.pm.eval(t)
    }
    #[inline(always)]
    fn current(&self, t: f64) -> (f64, f64) {
        self.current.eval(t)
    }
}

/// The lanes' inputs over one step: each signal's window around the step in lanes, and the
/// signals themselves should a stage fall past it.
pub struct DriveLanes<'a, const L: usize> {
    pm: WindowLanes<L>,
    current: WindowLanes<L>,
    systems: &'a [&'a ValveSystem; L],
}

impl<const L: usize> Drive<Lanes<L>> for DriveLanes<'_, L> {
    #[inline(always)]
    fn pm(&self, t: Lanes<L>) -> (Lanes<L>, Lanes<L>) {
        self.pm.eval(t).unwrap_or_else(|| {
            let v: [(f64, f64); L] = std::array::from_fn(|l| self.systems[l].pm.eval(t.0[l]));
            (Lanes(v.map(|p| p.0)), Lanes(v.map(|p| p.1)))
        })
    }
    #[inline(always)]
    fn current(&self, t: Lanes<L>) -> (Lanes<L>, Lanes<L>) {
        self.current.eval(t).unwrap_or_else(|| {
            let v: [(f64, f64); L] = std::array::from_fn(|l| self.systems[l].current.eval(t.0[l]));
            (Lanes(v.map(|p| p.0)), Lanes(v.map(|p| p.1)))
        })
    }
}

/// The smooth law of the inlet and the check valve, with its constants: one trajectory's, or
/// `L` trajectories' in lanes ([`ValveLanes`]).
struct Law<'a, R: Real> {
    inlet: &'a InletValve<R>,
    check: &'a CheckValve<R>,
}

/// The hydraulic state at `(t, y)` in `mode` that the flow and the core's forces need.
#[inline(always)]
fn instant<R: Real>(law: &Law<'_, R>, drive: &impl Drive<R>, t: R, y: &[R; 4], mode: &ModeMask<R>) -> Instant<R> {
    let (pm, pm_dot) = drive.pm(t);
    let pw = mode.pw0_pa + mode.pw_slope * (y[VW] - mode.vw0_m3);
    let dpw_dvw = mode.pw_slope;
    let dp = pm - pw;
    let iv = law.inlet;
    let (x, vel, zone) = iv.effective_on(mode.core, mode.zone, y[X], y[V]);
    let (a_geom, a_geom_x) = iv.flow_area_on(x, zone);
    let of = iv.orifice.flow_with_derivatives(a_geom + iv.leak_area, dp);
    let back = law.check.flow(mode.check_open, -dp);
    // Δp changes with the inlet pressure and with the caliper filling:
    // dΔp/dt = ṗm − p_w'(V) (q − q_back).
    let dp_dot = pm_dot - dpw_dvw * (of.q - back.q);
    let q_dot = of.q_a * a_geom_x * vel + of.q_dp * dp_dot;
    Instant {
        pm_dot,
        dpw_dvw,
        dp,
        x,
        vel,
        zone,
        a_geom,
        a_geom_x,
        of,
        back,
        dp_dot,
        q_dot,
    }
}

/// The right-hand side, and with `JAC` its Jacobian (row-major) and `∂f/∂t`, in one pass, for
/// one trajectory or for each lane in its own mode; `at_rest` leaves out the core's Coulomb
/// friction (for the force on a core at rest; it is constant within a mode, so it has no
/// partials). docs/model.md §1-2.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn law<R: Real, const JAC: bool>(
    law: &Law<'_, R>,
    drive: &impl Drive<R>,
    t: R,
    y: &[R; 4],
    mode: &ModeMask<R>,
    at_rest: bool,
    jac: Option<(&mut [[R; 4]; 4], &mut [R; 4])>,
) -> [R; 4] {
    let Instant {
        pm_dot,
        dpw_dvw,
        dp,
        x,
        vel,
        zone,
        a_geom,
        a_geom_x,
        of,
        back,
        dp_dot,
        q_dot,
    } = instant(law, drive, t, y, mode);
    let iv = law.inlet;
    let zero = R::splat(0.0);
    // Net flow into the wheel: the inlet's less the check valve's back to the master cylinder.
    let q_net = of.q - back.q;
    // Its partials in V_w and t through Δp = p_m − p_w (the check valve sees −Δp).
    let q_net_dp = of.q_dp + back.q_dp;
    let q_vw = -q_net_dp * dpw_dvw;
    let q_t = q_net_dp * pm_dot;
    // x acts on the flow through the inlet's area while the core moves or is stuck mid-stroke
    // (on a stop the area is fixed).
    let q_x = of.q_a * a_geom_x;
    let on_stop = mode.core.seated | mode.core.full_open;

    let free = mode.core.free;
    if !R::any(free) {
        if JAC {
            let (jac, dfdt) = jac.expect("JAC needs outputs");
            let q_x = R::select(on_stop, zero, q_x);
            *jac = [[zero; 4]; 4];
            jac[VW][VW] = q_vw;
            jac[VIN][VW] = q_vw;
            jac[VW][X] = q_x;
            jac[VIN][X] = q_x;
            *dfdt = [zero, zero, q_t, q_t];
        }
        return [zero, zero, q_net, q_net];
    }

    let (current, current_dot) = drive.current(t);
    let friction_n = if at_rest {
        zero
    } else {
        iv.sliding_friction_on(mode.opening)
    };
    let forces = iv.forces_on(x, vel, zone, current, dp, a_geom, q_dot, friction_n);
    let force = forces.net_n();
    let inv_m = iv.inv_mass;
    let f = [
        R::select(free, vel, zero),
        R::select(free, force * inv_m, zero),
        q_net,
        q_net,
    ];

    if JAC {
        let (jac, dfdt) = jac.expect("JAC needs outputs");
        // Partial derivatives of the flow: x acts through the inlet's area, V_w and t through
        // Δp (∂Δp/∂V_w = −p_w'), for the inlet and the check valve alike.
        // dΔp/dt = ṗm − p_w' q_net (p̈m = 0 between breakpoints).
        let dpdot_x = -dpw_dvw * q_x;
        let dpdot_vw = -dpw_dvw * q_vw;
        let dpdot_t = -dpw_dvw * q_t;
        let qdot_x = of.q_aa * a_geom_x * a_geom_x * vel + of.q_adp * a_geom_x * dp_dot + of.q_dp * dpdot_x;
        let qdot_v = of.q_a * a_geom_x;
        let qdot_vw = -dpw_dvw * (of.q_adp * a_geom_x * vel + of.q_dpdp * dp_dot) + of.q_dp * dpdot_vw;
        let qdot_t = pm_dot * (of.q_adp * a_geom_x * vel + of.q_dpdp * dp_dot) + of.q_dp * dpdot_t;

        let [force_x, force_v, force_vw, force_t] = iv.force_partials(
            &forces,
            a_geom_x,
            dpw_dvw,
            pm_dot,
            current_dot,
            [qdot_x, qdot_v, qdot_vw, qdot_t],
        );
        let moving = |v: R| R::select(free, v, zero);
        let q_x = R::select(on_stop, zero, q_x);
        *jac = [
            [zero, moving(R::splat(1.0)), zero, zero],
            [
                moving(force_x * inv_m),
                moving(force_v * inv_m),
                moving(force_vw * inv_m),
                zero,
            ],
            [q_x, zero, q_vw, zero],
            [q_x, zero, q_vw, zero],
        ];
        *dfdt = [zero, moving(force_t * inv_m), q_t, q_t];
    }
    f
}

/// Guard slots of the caliper segment bounds (the core's slots are `inlet`'s).
const G_SEG_LO: usize = 2;
const G_SEG_HI: usize = 3;

/// The inlet valve + wheel cylinder system, with every derived constant computed once.
#[derive(Debug, Clone)]
pub struct ValveSystem {
    valve: crate::params::ValveParams,
    inlet: InletValve,
    check: CheckValve,
    caliper: PvCurve,
    pm: Signal,
    current: Signal,
    scales: Vector<4>,
}

impl ValveSystem {
    /// Build the system of a validated parameter set.
    pub fn new(p: &Params) -> Self {
        Self::with_inputs(p, Signal::new(&p.inputs.pm_pa), Signal::new(&p.inputs.current_a))
    }

    /// The system of `p` driven by the inlet pressure `pm` (Pa) and the coil current `current`
    /// (A) instead of `p.inputs` (a co-simulation step's inputs).
    pub fn with_inputs(p: &Params, pm: Signal, current: Signal) -> Self {
        let v = &p.valve;
        let clearance_volume = p.caliper.aw * p.caliper.xwm;
        ValveSystem {
            valve: v.clone(),
            inlet: InletValve::new(v, &p.fluid),
            check: CheckValve::new(&p.check_valve, v, &p.fluid),
            caliper: PvCurve::new(&p.caliper),
            pm,
            current,
            scales: Vector::<4>::new(v.xm, v.xm * 1e3, clearance_volume, clearance_volume),
        }
    }

    /// The paper's initial state: core on its open stop at rest, caliper empty.
    pub fn initial_state(&self) -> Vector<4> {
        Vector::<4>::new(self.inlet.xm, 0.0, 0.0, 0.0)
    }

    /// The valve parameters the system was built from.
    pub fn valve_params(&self) -> &crate::params::ValveParams {
        &self.valve
    }

    /// Master-cylinder pressure (Pa) at `t`.
    pub fn pm_pa(&self, t: f64) -> f64 {
        self.pm.eval(t).0
    }

    /// Coil current (A) at `t`.
    pub fn current_a(&self, t: f64) -> f64 {
        self.current.eval(t).0
    }

    /// Wheel-cylinder pressure (Pa) of volume `vw` on segment `segment`.
    pub fn pw_pa(&self, vw: f64, segment: usize) -> f64 {
        self.caliper.pressure(vw, segment).0
    }

    /// Flow through the inlet valve (m³/s) at `(t, y)` in `mode`.
    pub fn flow_m3_s(&self, t: f64, y: &Vector<4>, mode: &ValveMode) -> f64 {
        self.rhs(t, y, mode)[VW]
    }

    /// Net force on the core (N), friction aside, at `(t, x, v)` if it were free on branch
    /// `zone`, the rest of the mode (caliper segment, check valve) as in `mode`.
    fn net_force(&self, t: f64, x: f64, vel: f64, vw: f64, zone: Zone, mode: &ValveMode) -> f64 {
        let y = Vector::<4>::new(x, vel, vw, 0.0);
        let mode = ValveMode {
            core: Core::Free,
            zone,
            ..*mode
        };
        self.eval::<false>(t, &y, &mode, true, None)[V] * self.inlet.mass
    }

    /// Opening force on the seated core (N): positive means it lifts off.
    #[cfg(test)]
    fn seated_opening_force(&self, t: f64, vw: f64, segment: usize) -> f64 {
        self.net_force(t, 0.0, 0.0, vw, Zone::Throttling, &Self::test_mode(segment))
    }

    /// Net force on the core held at the open stop (N): negative means it leaves the stop.
    #[cfg(test)]
    fn open_stop_force(&self, t: f64, vw: f64, segment: usize) -> f64 {
        let (x, _, zone) = self.inlet.effective(Core::FullOpen, Zone::Capped, 0.0, 0.0);
        self.net_force(t, x, 0.0, vw, zone, &Self::test_mode(segment))
    }

    /// A mode on caliper `segment` with the check valve shut, for the force tests.
    #[cfg(test)]
    fn test_mode(segment: usize) -> ValveMode {
        ValveMode {
            core: Core::Free,
            zone: Zone::Throttling,
            slide: Slide::Opening,
            segment,
            check_open: false,
        }
    }

    /// The smooth law of this system's valves.
    #[inline(always)]
    fn law(&self) -> Law<'_, f64> {
        Law {
            inlet: &self.inlet,
            check: &self.check,
        }
    }

    /// The terms of eq 14 on the core at `(t, y)` in `mode` (N), as if it were free at its
    /// effective position: what holds it at a stop, or moves it between them.
    pub fn core_forces(&self, t: f64, y: &Vector<4>, mode: &ValveMode) -> crate::system::inlet::CoreForces {
        let i = instant(&self.law(), self, t, &(*y).into(), &ModeMask::of(&self.caliper, mode));
        let current = self.current.eval(t).0;
        let friction = self.inlet.friction_n(mode.core, mode.slide);
        self.inlet
            .forces_on(i.x, i.vel, i.zone, current, i.dp, i.a_geom, i.q_dot, friction)
    }

    /// Dry friction on the core (N, + opening) at `(t, y)` in `mode`: `−F_c sign(v)` while FREE,
    /// the force static friction balances while STUCK, 0 on a stop (whose reaction takes it).
    pub fn friction_force_n(&self, t: f64, y: &Vector<4>, mode: &ValveMode) -> f64 {
        match mode.core {
            // `0 −`, not `−`: no friction is +0, never −0 in a CSV.
            Core::Free => 0.0 - self.inlet.sliding_friction_n(mode.slide),
            Core::Stuck => -self.net_force(t, y[X], 0.0, y[VW], mode.zone, mode),
            Core::Seated | Core::FullOpen => 0.0,
        }
    }

    /// The right-hand side, and with `JAC` its Jacobian and `∂f/∂t`, in one pass ([`law`]).
    #[inline(always)]
    fn eval<const JAC: bool>(
        &self,
        t: f64,
        y: &Vector<4>,
        mode: &ValveMode,
        at_rest: bool,
        jac: Option<(&mut Matrix<4>, &mut Vector<4>)>,
    ) -> Vector<4> {
        let mode = ModeMask::of(&self.caliper, mode);
        let y: [f64; 4] = (*y).into();
        match jac {
            Some((jac, dfdt)) if JAC => {
                let (mut j, mut d) = ([[0.0; 4]; 4], [0.0; 4]);
                let f = law::<f64, true>(&self.law(), self, t, &y, &mode, at_rest, Some((&mut j, &mut d)));
                *jac = Matrix::<4>::from_fn(|r, c| j[r][c]);
                *dfdt = Vector::<4>::from(d);
                Vector::<4>::from(f)
            }
            _ => Vector::<4>::from(law::<f64, false>(&self.law(), self, t, &y, &mode, at_rest, None)),
        }
    }
}

/// `L` valve systems in lanes ([`super::LaneLaw`]): their inlet and check valves' constants
/// packed, their input signals each lane's own.
pub struct ValveLanes<'a, const L: usize> {
    inlet: InletValve<Lanes<L>>,
    check: CheckValve<Lanes<L>>,
    systems: [&'a ValveSystem; L],
}

/// One step's lanes: their modes, and their inputs' windows.
pub struct ValveStepLanes<const L: usize> {
    modes: ModeMask<Lanes<L>>,
    pm: WindowLanes<L>,
    current: WindowLanes<L>,
}

impl<'a, const L: usize> super::LaneLaw<'a, ValveSystem, 4, L> for ValveLanes<'a, L> {
    type Step = ValveStepLanes<L>;

    fn pack(systems: [&'a ValveSystem; L]) -> Option<Self> {
        Some(ValveLanes {
            inlet: InletValve::lanes(systems.map(|s| &s.inlet))?,
            check: CheckValve::lanes(systems.map(|s| &s.check)),
            systems,
        })
    }

    #[inline(always)]
    fn step(&self, t: [f64; L], modes: [&ValveMode; L]) -> Self::Step {
        let s = &self.systems;
        ValveStepLanes {
            modes: ModeMask::lanes(&each_lane(|l| ModeMask::of(&s[l].caliper, modes[l]))),
            pm: WindowLanes::new(&each_lane(|l| s[l].pm.window(t[l]))),
            current: WindowLanes::new(&each_lane(|l| s[l].current.window(t[l]))),
        }
    }

    #[inline(always)]
    fn rhs(&self, t: Lanes<L>, y: &[Lanes<L>; 4], step: &Self::Step) -> [Lanes<L>; 4] {
        law::<Lanes<L>, false>(&self.law(), &self.drive(step), t, y, &step.modes, false, None)
    }

    #[inline(always)]
    fn rhs_jac(
        &self,
        t: Lanes<L>,
        y: &[Lanes<L>; 4],
        step: &Self::Step,
        jac: &mut [[Lanes<L>; 4]; 4],
        dfdt: &mut [Lanes<L>; 4],
    ) -> [Lanes<L>; 4] {
        law::<Lanes<L>, true>(
            &self.law(),
            &self.drive(step),
            t,
            y,
            &step.modes,
            false,
            Some((jac, dfdt)),
        )
    }
}

impl<'a, const L: usize> ValveLanes<'a, L> {
    /// The packed valves' law.
    #[inline(always)]
    fn law(&self) -> Law<'_, Lanes<L>> {
        Law {
            inlet: &self.inlet,
            check: &self.check,
        }
    }

    /// The lanes' inputs over `step`.
    #[inline(always)]
    fn drive<'s>(&'s self, step: &ValveStepLanes<L>) -> DriveLanes<'s, L> {
        DriveLanes {
            pm: step.pm,
            current: step.current,
            systems: &self.systems,
        }
    }
}

impl HybridSystem<4> for ValveSystem {
    type Mode = ValveMode;

    const EVENT_KINDS: &'static [&'static str] = &CORE_EVENT_KINDS;
    const BREAKPOINT_KIND: usize = event::INPUT_BREAKPOINT;

    #[inline]
    fn rhs(&self, t: f64, y: &Vector<4>, mode: &ValveMode) -> Vector<4> {
        self.eval::<false>(t, y, mode, false, None)
    }

    #[inline]
    fn rhs_jac(&self, t: f64, y: &Vector<4>, mode: &ValveMode, jac: &mut Matrix<4>, dfdt: &mut Vector<4>) -> Vector<4> {
        self.eval::<true>(t, y, mode, false, Some((jac, dfdt)))
    }

    fn guards(&self, t: f64, y: &Vector<4>, mode: &ValveMode) -> Guards {
        let mut g = [f64::INFINITY; MAX_GUARDS];
        let (v_lo, v_hi) = self.caliper.bounds(mode.segment);
        g[G_SEG_LO] = y[VW] - v_lo;
        g[G_SEG_HI] = v_hi - y[VW];
        let held = || {
            let (x, _, zone) = self.inlet.effective(mode.core, mode.zone, y[X], 0.0);
            self.net_force(t, x, 0.0, y[VW], zone, mode)
        };
        self.inlet
            .guards(mode.core, mode.zone, mode.slide, y[X], y[V], held, &mut g);
        g[G_CHECK] = self
            .check
            .guard_m3(mode.check_open, y[VW], &self.caliper, self.pm.eval(t).0);
        g
    }

    fn on_event(&self, t: f64, y: &mut Vector<4>, mode: &mut ValveMode, guard: usize) -> usize {
        match guard {
            G_SEG_LO => {
                mode.segment -= 1;
                event::CALIPER_PHASE
            }
            G_SEG_HI => {
                mode.segment += 1;
                event::CALIPER_PHASE
            }
            G_CHECK => {
                mode.check_open = !mode.check_open;
                event::CHECK_VALVE
            }
            _ => {
                let (vw, at_event) = (y[VW], *mode);
                let force_at = |x: f64, zone: Zone| self.net_force(t, x, 0.0, vw, zone, &at_event);
                let (mut x, mut v) = (y[X], y[V]);
                let kind = self.inlet.on_event(
                    guard,
                    &mut x,
                    &mut v,
                    &mut mode.core,
                    &mut mode.zone,
                    &mut mode.slide,
                    force_at,
                );
                (y[X], y[V]) = (x, v);
                kind
            }
        }
    }

    fn initial_mode(&self, t: f64, y: &mut Vector<4>) -> ValveMode {
        let segment = self.caliper.segment_of(y[VW]);
        let vw = y[VW];
        let check_open = self
            .check
            .opens_at(self.caliper.pressure(vw, segment).0 - self.pm.eval(t).0);
        let start = ValveMode {
            core: Core::Free,
            zone: Zone::Throttling,
            slide: Slide::Opening,
            segment,
            check_open,
        };
        let force_at = |x: f64, zone: Zone| self.net_force(t, x, 0.0, vw, zone, &start);
        let (mut x, mut v) = (y[X], y[V]);
        let (core, zone, slide) = self.inlet.initial(&mut x, &mut v, force_at);
        (y[X], y[V]) = (x, v);
        ValveMode {
            core,
            zone,
            slide,
            ..start
        }
    }

    fn next_breakpoint(&self, t: f64, _mode: &ValveMode) -> f64 {
        self.pm.next_breakpoint(t).min(self.current.next_breakpoint(t))
    }

    fn scales(&self) -> Vector<4> {
        self.scales
    }

    fn guard_scales(&self) -> Guards {
        let mut g = [f64::INFINITY; MAX_GUARDS];
        self.inlet.guard_scales(&mut g);
        g[G_SEG_LO] = self.scales[VW];
        g[G_SEG_HI] = self.scales[VW];
        g[G_CHECK] = self.scales[VW];
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::system::inlet::{G_RELEASE, G_SLIP};

    fn check_jacobian(sys: &ValveSystem, t: f64, y: Vector<4>, mode: ValveMode) {
        let mut jac = Matrix::<4>::zeros();
        let mut dfdt = Vector::<4>::zeros();
        let f = sys.rhs_jac(t, &y, &mode, &mut jac, &mut dfdt);
        assert_eq!(f, sys.rhs(t, &y, &mode));
        let scales = sys.scales();
        for j in 0..4 {
            let h = 1e-7 * scales[j].max(y[j].abs());
            let (mut yp, mut ym) = (y, y);
            yp[j] += h;
            ym[j] -= h;
            let fd = (sys.rhs(t, &yp, &mode) - sys.rhs(t, &ym, &mode)) / (2.0 * h);
            for i in 0..4 {
                let tol = 1e-5 * fd[i].abs().max(jac[(i, j)].abs()) + 1e-9 * (f[i].abs() / scales[j]);
                assert!(
                    (fd[i] - jac[(i, j)]).abs() <= tol,
                    "J[{i},{j}] at {y:?} {mode:?}: analytic {} vs fd {}",
                    jac[(i, j)],
                    fd[i]
                );
            }
        }
        let ht = 1e-7;
        let fdt = (sys.rhs(t + ht, &y, &mode) - sys.rhs(t - ht, &y, &mode)) / (2.0 * ht);
        for i in 0..4 {
            assert!(
                (fdt[i] - dfdt[i]).abs() <= 1e-5 * fdt[i].abs().max(dfdt[i].abs()) + 1e-12,
                "df/dt[{i}]: {} vs {}",
                dfdt[i],
                fdt[i]
            );
        }
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences_in_every_branch() {
        let mut p = Params::default();
        p.valve.magnet = crate::params::MagnetLaw::Reluctance;
        let sys = ValveSystem::new(&p);
        let v_clear = p.caliper.aw * p.caliper.xwm;
        let free = |zone, segment| ValveMode {
            core: Core::Free,
            zone,
            slide: Slide::Opening,
            segment,
            check_open: false,
        };
        // Mid-ramp (t = 0.3 s, ṗm ≠ 0), throttling and capped, both caliper phases.
        check_jacobian(
            &sys,
            0.3,
            Vector::<4>::new(0.05e-3, 0.02, 0.5 * v_clear, 0.5 * v_clear),
            free(Zone::Throttling, 0),
        );
        check_jacobian(
            &sys,
            0.3,
            Vector::<4>::new(0.01e-3, -0.05, 1.2 * v_clear, 1.2 * v_clear),
            free(Zone::Throttling, 1),
        );
        check_jacobian(
            &sys,
            0.3,
            Vector::<4>::new(0.2e-3, 0.1, 1.1 * v_clear, 1.1 * v_clear),
            free(Zone::Capped, 1),
        );
        let seated = ValveMode {
            core: Core::Seated,
            zone: Zone::Throttling,
            slide: Slide::Opening,
            segment: 1,
            check_open: false,
        };
        check_jacobian(
            &sys,
            0.3,
            Vector::<4>::new(0.0, 0.0, 1.1 * v_clear, 1.1 * v_clear),
            seated,
        );
        let open = ValveMode {
            core: Core::FullOpen,
            ..seated
        };
        check_jacobian(
            &sys,
            0.3,
            Vector::<4>::new(0.3e-3, 0.0, 1.1 * v_clear, 1.1 * v_clear),
            open,
        );
        // The wheel above the inlet (p_w 1.45 / 1.79 / 2.13 MPa against p_m 1.4 MPa): the check
        // valve in its opening band and fully open.
        let open_check = |m: ValveMode| ValveMode { check_open: true, ..m };
        for (v_rel, m) in [
            (1.2, open_check(seated)),
            (1.25, open_check(free(Zone::Throttling, 1))),
            (1.3, open_check(seated)),
        ] {
            let y = Vector::<4>::new(
                if m.core == Core::Free { 0.01e-3 } else { 0.0 },
                0.0,
                v_rel * v_clear,
                v_clear,
            );
            assert!(
                sys.rhs(0.3, &y, &m)[VW] < 0.0,
                "the check valve returns fluid at {v_rel}"
            );
            check_jacobian(&sys, 0.3, y, m);
        }
        // With dry friction: sliding either way (a constant force within the mode) and stuck
        // mid-stroke (the core's rows vanish, the flow still depends on where it stuck).
        let mut dry = Params::default();
        (dry.valve.friction_n, dry.valve.stiction_n) = (0.01, 0.015);
        let sys = ValveSystem::new(&dry);
        let y = Vector::<4>::new(0.05e-3, 0.02, 0.5 * v_clear, 0.5 * v_clear);
        for slide in [Slide::Opening, Slide::Closing] {
            check_jacobian(
                &sys,
                0.3,
                y,
                ValveMode {
                    slide,
                    ..free(Zone::Throttling, 0)
                },
            );
        }
        check_jacobian(
            &sys,
            0.3,
            y,
            ValveMode {
                core: Core::Stuck,
                ..free(Zone::Throttling, 0)
            },
        );
        let mut pen = Params::default();
        pen.valve.contact = crate::params::ContactModel::Penalty;
        let sys = ValveSystem::new(&pen);
        check_jacobian(
            &sys,
            0.3,
            Vector::<4>::new(-1e-7, -0.01, 1.1 * v_clear, 1.1 * v_clear),
            free(Zone::BelowSeat, 1),
        );
    }

    #[test]
    fn forces_have_the_right_signs() {
        let p = Params::default();
        let sys = ValveSystem::new(&p);
        // At t = 0, Δp = 0: the 140 mA magnet (1.84 N) beats the spring at the open stop (1.05 N).
        assert!(sys.open_stop_force(0.0, 0.0, 0) < 0.0);
        // Seated at Δp just above Δp_lim the core lifts; just below it stays.
        let dp_lim = crate::physics::inlet_valve::static_dp_limit_pa(&p.valve, 0.14);
        let t_at = |dp: f64| 0.1 + dp / 7e6; // on the 3.5 MPa ramp, pw = 0
        assert!(sys.seated_opening_force(t_at(dp_lim * 1.01), 0.0, 0) > 0.0);
        assert!(sys.seated_opening_force(t_at(dp_lim * 0.99), 0.0, 0) < 0.0);
        // More fluid in the caliper raises pw and so lowers the opening force.
        let v_clear = p.caliper.aw * p.caliper.xwm;
        assert!(sys.seated_opening_force(0.5, 2.0 * v_clear, 1) < sys.seated_opening_force(0.5, v_clear, 1));
        // Flow runs into the caliper when pm > pw.
        let y = Vector::<4>::new(0.2e-3, 0.0, 0.0, 0.0);
        let mode = ValveMode {
            core: Core::Free,
            zone: Zone::Capped,
            slide: Slide::Opening,
            segment: 0,
            check_open: false,
        };
        assert!(sys.rhs(0.3, &y, &mode)[VW] > 0.0);
    }

    #[test]
    fn coulomb_friction_resists_the_sliding_direction_and_static_friction_holds_a_stuck_core() {
        let mut p = Params::default();
        (p.valve.friction_n, p.valve.stiction_n) = (0.01, 0.015);
        let sys = ValveSystem::new(&p);
        let frictionless = ValveSystem::new(&Params::default());
        let v_clear = p.caliper.aw * p.caliper.xwm;
        let y = Vector::<4>::new(0.05e-3, 0.02, 0.5 * v_clear, 0.5 * v_clear);
        let mode = |core, slide| ValveMode {
            core,
            zone: Zone::Throttling,
            slide,
            segment: 0,
            check_open: false,
        };
        let accel = |s: &ValveSystem, m| s.rhs(0.3, &y, &m)[V];
        let free = accel(&frictionless, mode(Core::Free, Slide::Opening));
        // F_c / m = 4.76 m/s² less while opening, more while closing.
        for (slide, sign) in [(Slide::Opening, -1.0), (Slide::Closing, 1.0)] {
            let da = accel(&sys, mode(Core::Free, slide)) - free;
            assert!((da - sign * 0.01 / p.valve.m).abs() < 1e-9, "{slide:?}: {da}");
            assert_eq!(sys.friction_force_n(0.3, &y, &mode(Core::Free, slide)), sign * 0.01);
        }
        // Stuck: no motion, and static friction takes exactly what the other forces leave.
        let stuck = mode(Core::Stuck, Slide::Opening);
        let f = sys.rhs(0.3, &y, &stuck);
        assert_eq!((f[X], f[V]), (0.0, 0.0));
        let held = sys.net_force(0.3, y[X], 0.0, y[VW], Zone::Throttling, &stuck);
        assert_eq!(sys.friction_force_n(0.3, &y, &stuck), -held);
        // Its guard is F_st − |F|; the FREE core's is its velocity in the sliding direction.
        let g = sys.guards(0.3, &y, &stuck);
        assert!((g[G_RELEASE] - (0.015 - held.abs())).abs() < 1e-15);
        assert_eq!(sys.guards(0.3, &y, &mode(Core::Free, Slide::Closing))[G_SLIP], -0.02);
        // Without friction none of this exists: no sliding guard, no friction force.
        assert_eq!(
            frictionless.guards(0.3, &y, &mode(Core::Free, Slide::Opening))[G_SLIP],
            f64::INFINITY
        );
    }

    #[test]
    fn static_friction_moves_the_seated_cores_lift_off_by_fs() {
        // The seated core lifts off when the opening force exceeds F_st, not 0; the core on the
        // open stop leaves it when the closing force exceeds F_st.
        let mut p = Params::default();
        p.valve.stiction_n = 0.015;
        let sys = ValveSystem::new(&p);
        let frictionless = ValveSystem::new(&Params::default());
        let v_clear = p.caliper.aw * p.caliper.xwm;
        let y = Vector::<4>::new(0.0, 0.0, 1.1 * v_clear, 1.1 * v_clear);
        for core in [Core::Seated, Core::FullOpen] {
            let m = ValveMode {
                core,
                zone: Zone::Throttling,
                slide: Slide::Opening,
                segment: 1,
                check_open: false,
            };
            let (g, g0) = (
                sys.guards(0.3, &y, &m)[G_RELEASE],
                frictionless.guards(0.3, &y, &m)[G_RELEASE],
            );
            assert!((g - g0 - 0.015).abs() < 1e-15, "{core:?}: {g} vs {g0}");
        }
    }
}
