//! The inlet valve and its wheel cylinder as a hybrid system (MODEL.md §2, §5).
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

use super::{Guards, HybridSystem, MAX_GUARDS, Matrix, Vector};
use crate::input::Signal;
use crate::params::{ContactModel, Params};
use crate::physics::caliper::PvCurve;
use crate::physics::inlet_valve::SeatGeometry;
use crate::physics::magnet::Magnet;
use crate::physics::orifice::Orifice;

/// Index of the core position `x` (m) in the state.
pub const X: usize = 0;
/// Index of the core velocity `v` (m/s) in the state.
pub const V: usize = 1;
/// Index of the wheel-cylinder volume `V_w` (m³) in the state.
pub const VW: usize = 2;
/// Index of the volume delivered by the master cylinder `V_in` (m³) in the state.
pub const VIN: usize = 3;

/// Where the core is, as far as the dynamics are concerned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Core {
    /// On the seat, held by the magnet (`x = 0`, `v = 0`); only pressure can lift it.
    Seated,
    /// Between the stops (or, with penalty contact, anywhere).
    Free,
    /// On the open stop (`x = x_m`, `v = 0`).
    FullOpen,
}

/// Smooth branch of the core position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Zone {
    /// `x < 0`: penetrating the seat (penalty contact only).
    BelowSeat,
    /// `0 ≤ x < x_cap`: the flow area grows with the opening.
    Throttling,
    /// `x_cap ≤ x ≤ x_m`: the flow area is the bore area.
    Capped,
    /// `x > x_m`: penetrating the open stop (penalty contact only).
    AboveStop,
}

/// The discrete state of the valve system.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ValveMode {
    /// Core mode.
    pub core: Core,
    /// Position branch (meaningful while FREE).
    pub zone: Zone,
    /// Caliper P-V segment.
    pub segment: usize,
}

impl ValveMode {
    /// The CSV/JSON name of the core mode.
    pub fn core_name(&self) -> &'static str {
        match self.core {
            Core::Seated => "seated",
            Core::Free => "free",
            Core::FullOpen => "full_open",
        }
    }
}

/// Event kinds of the valve system (indices into [`ValveSystem::EVENT_KINDS`]).
pub mod event {
    /// The core hit the seat.
    pub const SEAT_IMPACT: usize = 0;
    /// The core hit the open stop.
    pub const FULL_OPEN_IMPACT: usize = 1;
    /// The seated core lifted off (opening force crossed 0).
    pub const LIFT_OFF: usize = 2;
    /// The core left the open stop (net force turned closing).
    pub const LEAVE_OPEN_STOP: usize = 3;
    /// The caliper changed P-V phase.
    pub const CALIPER_PHASE: usize = 4;
    /// The opening crossed the bore cap of the flow area.
    pub const FLOW_AREA_CAP: usize = 5;
    /// An input (pressure or current) breakpoint.
    pub const INPUT_BREAKPOINT: usize = 6;
}

/// Guard indices.
const G_ZONE_LO: usize = 0;
const G_ZONE_HI: usize = 1;
const G_SEG_LO: usize = 2;
const G_SEG_HI: usize = 3;
const G_RELEASE: usize = 4;

/// The inlet valve + wheel cylinder system, with every derived constant computed once.
#[derive(Debug, Clone)]
pub struct ValveSystem {
    valve: crate::params::ValveParams,
    geometry: SeatGeometry,
    orifice: Orifice,
    magnet: Magnet,
    caliper: PvCurve,
    pm: Signal,
    current: Signal,
    contact: ContactModel,
    /// `k_s` (N/m).
    ks: f64,
    /// `k_s (x_0 + x_m)`: spring force at the seat (N).
    spring_at_seat_n: f64,
    /// Stroke `x_m` (m).
    xm: f64,
    /// Flow-area cap opening, at most `x_m` (m).
    x_cap: f64,
    /// Core mass (kg).
    mass: f64,
    /// Viscous damping (N·s/m).
    b: f64,
    /// `2 C_d² cos φ` of the steady flow force (-).
    k_flow_force: f64,
    /// `ρ L` of the transient flow force (kg/m²).
    rho_l: f64,
    /// Leakage area (m²).
    leak_area: f64,
    restitution: f64,
    v_stick: f64,
    penalty_k: f64,
    penalty_c: f64,
    /// Offset from a stop after a reset, so a re-impact is seen as a sign change (m).
    nudge_m: f64,
    scales: Vector<4>,
}

impl ValveSystem {
    /// Build the system of a validated parameter set.
    pub fn new(p: &Params) -> Self {
        let v = &p.valve;
        let geometry = SeatGeometry::new(v);
        let clearance_volume = p.caliper.aw * p.caliper.xwm;
        ValveSystem {
            valve: v.clone(),
            geometry,
            orifice: Orifice::new(v, &p.fluid),
            magnet: Magnet::new(v),
            caliper: PvCurve::new(&p.caliper),
            pm: Signal::new(&p.inputs.pm_pa),
            current: Signal::new(&p.inputs.current_a),
            contact: v.contact,
            ks: v.ks,
            spring_at_seat_n: v.ks * (v.x0 + v.xm),
            xm: v.xm,
            x_cap: geometry.x_cap_m.min(v.xm),
            mass: v.m,
            b: v.b,
            k_flow_force: 2.0 * v.cd * v.cd * geometry.cos_phi,
            rho_l: p.fluid.rho * v.damping_length,
            leak_area: v.leak_area,
            restitution: v.restitution,
            v_stick: v.v_stick,
            penalty_k: v.penalty_k,
            penalty_c: v.penalty_c,
            nudge_m: 1e-12 * v.xm,
            scales: Vector::<4>::new(v.xm, v.xm * 1e3, clearance_volume, clearance_volume),
        }
    }

    /// The paper's initial state: core on its open stop at rest, caliper empty.
    pub fn initial_state(&self) -> Vector<4> {
        Vector::<4>::new(self.xm, 0.0, 0.0, 0.0)
    }

    /// The valve parameters the system was built from.
    pub fn valve_params(&self) -> &crate::params::ValveParams {
        &self.valve
    }

    /// The seat geometry in use.
    pub fn geometry(&self) -> &SeatGeometry {
        &self.geometry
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

    /// Flow area (m²) of the valve and its slope `dA/dx` (m) for position `x` on branch `zone`.
    #[inline]
    fn flow_area(&self, x: f64, zone: Zone) -> (f64, f64) {
        match zone {
            Zone::BelowSeat => (0.0, 0.0),
            Zone::Throttling if x > 0.0 => (self.geometry.flow_area_slope_m * x, self.geometry.flow_area_slope_m),
            Zone::Throttling => (0.0, 0.0),
            Zone::Capped | Zone::AboveStop => (self.geometry.bore_area_m2, 0.0),
        }
    }

    fn zone_of(&self, x: f64) -> Zone {
        if x < 0.0 {
            Zone::BelowSeat
        } else if x < self.x_cap {
            Zone::Throttling
        } else if x <= self.xm {
            Zone::Capped
        } else {
            Zone::AboveStop
        }
    }

    /// Net force on the core (N) at `(t, x, v)` if it were free on branch `zone`.
    fn net_force(&self, t: f64, x: f64, vel: f64, vw: f64, zone: Zone, segment: usize) -> f64 {
        let y = Vector::<4>::new(x, vel, vw, 0.0);
        let mode = ValveMode {
            core: Core::Free,
            zone,
            segment,
        };
        self.eval::<false>(t, &y, &mode, None)[V] * self.mass
    }

    /// Opening force on the seated core (N): positive means it lifts off.
    fn seated_opening_force(&self, t: f64, vw: f64, segment: usize) -> f64 {
        self.net_force(t, 0.0, 0.0, vw, Zone::Throttling, segment)
    }

    /// Net force on the core held at the open stop (N): negative means it leaves the stop.
    fn open_stop_force(&self, t: f64, vw: f64, segment: usize) -> f64 {
        let zone = if self.x_cap < self.xm {
            Zone::Capped
        } else {
            Zone::Throttling
        };
        self.net_force(t, self.xm, 0.0, vw, zone, segment)
    }

    /// The right-hand side, and with `JAC` its Jacobian and `∂f/∂t`, in one pass.
    #[inline(always)]
    fn eval<const JAC: bool>(
        &self,
        t: f64,
        y: &Vector<4>,
        mode: &ValveMode,
        jac: Option<(&mut Matrix<4>, &mut Vector<4>)>,
    ) -> Vector<4> {
        let (pm, pm_dot) = self.pm.eval(t);
        let (pw, dpw_dvw) = self.caliper.pressure(y[VW], mode.segment);
        let dp = pm - pw;
        let (x, vel) = match mode.core {
            Core::Seated => (0.0, 0.0),
            Core::FullOpen => (self.xm, 0.0),
            Core::Free => (y[X], y[V]),
        };
        let zone = match mode.core {
            Core::Seated => Zone::Throttling,
            Core::FullOpen if self.x_cap < self.xm => Zone::Capped,
            Core::FullOpen => Zone::Throttling,
            Core::Free => mode.zone,
        };
        let (a_geom, a_geom_x) = self.flow_area(x, zone);
        let of = self.orifice.flow_with_derivatives(a_geom + self.leak_area, dp);
        let q = of.q;
        // Δp changes with the inlet pressure and with the caliper filling: dΔp/dt = ṗm − p_w'(V) q.
        let dp_dot = pm_dot - dpw_dvw * q;
        let q_dot = of.q_a * a_geom_x * vel + of.q_dp * dp_dot;

        let mut f = Vector::<4>::zeros();
        f[VW] = q;
        f[VIN] = q;
        if mode.core != Core::Free {
            if JAC {
                let (jac, dfdt) = jac.expect("JAC needs outputs");
                jac.fill(0.0);
                dfdt.fill(0.0);
                let q_vw = -of.q_dp * dpw_dvw;
                jac[(VW, VW)] = q_vw;
                jac[(VIN, VW)] = q_vw;
                dfdt[VW] = of.q_dp * pm_dot;
                dfdt[VIN] = dfdt[VW];
            }
            return f;
        }

        let (current, current_dot) = self.current.eval(t);
        let mag = self.magnet.force(current, x);
        let f_spring = self.spring_at_seat_n - self.ks * x;
        let a_s = self.geometry.pressure_area_m2;
        // Hydrostatic force opens, steady flow force closes (eq 20-22).
        let f_static = (a_s - self.k_flow_force * a_geom) * dp;
        let f_transient = -self.rho_l * q_dot;
        let (f_contact, contact_x, contact_v) = match (self.contact, zone) {
            (ContactModel::Penalty, Zone::BelowSeat) => (
                -self.penalty_k * x - self.penalty_c * vel,
                -self.penalty_k,
                -self.penalty_c,
            ),
            (ContactModel::Penalty, Zone::AboveStop) => (
                -self.penalty_k * (x - self.xm) - self.penalty_c * vel,
                -self.penalty_k,
                -self.penalty_c,
            ),
            _ => (0.0, 0.0, 0.0),
        };
        let force = -mag.force_n + f_spring + f_static + f_transient + f_contact - self.b * vel;
        let inv_m = 1.0 / self.mass;
        f[X] = vel;
        f[V] = force * inv_m;

        if JAC {
            let (jac, dfdt) = jac.expect("JAC needs outputs");
            // Partial derivatives of the flow: x acts through the area, V_w through Δp (∂Δp/∂V_w = −p_w').
            let q_x = of.q_a * a_geom_x;
            let q_vw = -of.q_dp * dpw_dvw;
            let q_t = of.q_dp * pm_dot;
            // dΔp/dt = ṗm − p_w' q (p̈m = 0 between breakpoints).
            let dpdot_x = -dpw_dvw * q_x;
            let dpdot_vw = -dpw_dvw * q_vw;
            let dpdot_t = -dpw_dvw * q_t;
            let qdot_x = of.q_aa * a_geom_x * a_geom_x * vel + of.q_adp * a_geom_x * dp_dot + of.q_dp * dpdot_x;
            let qdot_v = of.q_a * a_geom_x;
            let qdot_vw = -dpw_dvw * (of.q_adp * a_geom_x * vel + of.q_dpdp * dp_dot) + of.q_dp * dpdot_vw;
            let qdot_t = pm_dot * (of.q_adp * a_geom_x * vel + of.q_dpdp * dp_dot) + of.q_dp * dpdot_t;

            let force_x = -mag.d_dx - self.ks - self.k_flow_force * a_geom_x * dp - self.rho_l * qdot_x + contact_x;
            let force_v = -self.rho_l * qdot_v + contact_v - self.b;
            let force_vw = -(a_s - self.k_flow_force * a_geom) * dpw_dvw - self.rho_l * qdot_vw;
            let force_t = -mag.d_di * current_dot + (a_s - self.k_flow_force * a_geom) * pm_dot - self.rho_l * qdot_t;

            jac.fill(0.0);
            jac[(X, V)] = 1.0;
            jac[(V, X)] = force_x * inv_m;
            jac[(V, V)] = force_v * inv_m;
            jac[(V, VW)] = force_vw * inv_m;
            jac[(VW, X)] = q_x;
            jac[(VW, VW)] = q_vw;
            jac[(VIN, X)] = q_x;
            jac[(VIN, VW)] = q_vw;
            dfdt[X] = 0.0;
            dfdt[V] = force_t * inv_m;
            dfdt[VW] = q_t;
            dfdt[VIN] = q_t;
        }
        f
    }

    fn zone_bounds(&self, zone: Zone) -> (f64, f64) {
        match zone {
            Zone::BelowSeat => (f64::NEG_INFINITY, 0.0),
            Zone::Throttling => (0.0, self.x_cap),
            Zone::Capped => (self.x_cap, self.xm),
            Zone::AboveStop => (self.xm, f64::INFINITY),
        }
    }

    /// Reset at the seat: stop, rebound, or stick (MODEL.md §2).
    fn impact_seat(&self, t: f64, y: &mut Vector<4>, mode: &mut ValveMode) {
        y[X] = 0.0;
        let rebound = -self.restitution * y[V];
        if rebound.abs() < self.v_stick && self.seated_opening_force(t, y[VW], mode.segment) <= 0.0 {
            *mode = ValveMode {
                core: Core::Seated,
                ..*mode
            };
            y[V] = 0.0;
        } else {
            y[V] = if rebound.abs() < self.v_stick { 0.0 } else { rebound };
            y[X] = self.nudge_m;
            mode.zone = Zone::Throttling;
        }
    }

    /// Reset at the open stop: stop, rebound, or stick.
    fn impact_open_stop(&self, t: f64, y: &mut Vector<4>, mode: &mut ValveMode) {
        y[X] = self.xm;
        let rebound = -self.restitution * y[V];
        if rebound.abs() < self.v_stick && self.open_stop_force(t, y[VW], mode.segment) >= 0.0 {
            *mode = ValveMode {
                core: Core::FullOpen,
                ..*mode
            };
            y[V] = 0.0;
        } else {
            y[V] = if rebound.abs() < self.v_stick { 0.0 } else { rebound };
            y[X] = self.xm - self.nudge_m;
            mode.zone = self.zone_of(y[X]);
        }
    }
}

impl HybridSystem<4> for ValveSystem {
    type Mode = ValveMode;

    const EVENT_KINDS: &'static [&'static str] = &[
        "seat_impact",
        "full_open_impact",
        "lift_off",
        "leave_open_stop",
        "caliper_phase",
        "flow_area_cap",
        "input_breakpoint",
    ];
    const BREAKPOINT_KIND: usize = event::INPUT_BREAKPOINT;

    #[inline]
    fn rhs(&self, t: f64, y: &Vector<4>, mode: &ValveMode) -> Vector<4> {
        self.eval::<false>(t, y, mode, None)
    }

    #[inline]
    fn rhs_jac(&self, t: f64, y: &Vector<4>, mode: &ValveMode, jac: &mut Matrix<4>, dfdt: &mut Vector<4>) -> Vector<4> {
        self.eval::<true>(t, y, mode, Some((jac, dfdt)))
    }

    fn guards(&self, t: f64, y: &Vector<4>, mode: &ValveMode) -> Guards {
        let mut g = [f64::INFINITY; MAX_GUARDS];
        let (v_lo, v_hi) = self.caliper.bounds(mode.segment);
        g[G_SEG_LO] = y[VW] - v_lo;
        g[G_SEG_HI] = v_hi - y[VW];
        match mode.core {
            Core::Free => {
                let (lo, hi) = self.zone_bounds(mode.zone);
                g[G_ZONE_LO] = y[X] - lo;
                g[G_ZONE_HI] = hi - y[X];
            }
            Core::Seated => g[G_RELEASE] = -self.seated_opening_force(t, y[VW], mode.segment),
            Core::FullOpen => g[G_RELEASE] = self.open_stop_force(t, y[VW], mode.segment),
        }
        g
    }

    fn on_event(&self, t: f64, y: &mut Vector<4>, mode: &mut ValveMode, guard: usize) -> usize {
        let penalty = self.contact == ContactModel::Penalty;
        match (guard, mode.core, mode.zone) {
            (G_SEG_LO, ..) => {
                mode.segment -= 1;
                event::CALIPER_PHASE
            }
            (G_SEG_HI, ..) => {
                mode.segment += 1;
                event::CALIPER_PHASE
            }
            (G_RELEASE, Core::Seated, _) => {
                *mode = ValveMode {
                    core: Core::Free,
                    zone: Zone::Throttling,
                    ..*mode
                };
                y[X] = self.nudge_m;
                y[V] = 0.0;
                event::LIFT_OFF
            }
            (G_RELEASE, Core::FullOpen, _) => {
                y[X] = self.xm - self.nudge_m;
                y[V] = 0.0;
                *mode = ValveMode {
                    core: Core::Free,
                    zone: self.zone_of(y[X]),
                    ..*mode
                };
                event::LEAVE_OPEN_STOP
            }
            (G_ZONE_LO, Core::Free, Zone::Throttling) if penalty => {
                mode.zone = Zone::BelowSeat;
                event::SEAT_IMPACT
            }
            (G_ZONE_LO, Core::Free, Zone::Throttling) => {
                self.impact_seat(t, y, mode);
                event::SEAT_IMPACT
            }
            (G_ZONE_LO, Core::Free, Zone::Capped) => {
                mode.zone = Zone::Throttling;
                event::FLOW_AREA_CAP
            }
            (G_ZONE_LO, Core::Free, Zone::AboveStop) => {
                mode.zone = Zone::Capped;
                event::LEAVE_OPEN_STOP
            }
            (G_ZONE_HI, Core::Free, Zone::BelowSeat) => {
                mode.zone = Zone::Throttling;
                event::LIFT_OFF
            }
            (G_ZONE_HI, Core::Free, Zone::Throttling) => {
                mode.zone = Zone::Capped;
                event::FLOW_AREA_CAP
            }
            (G_ZONE_HI, Core::Free, Zone::Capped) if penalty => {
                mode.zone = Zone::AboveStop;
                event::FULL_OPEN_IMPACT
            }
            (G_ZONE_HI, Core::Free, Zone::Capped) => {
                self.impact_open_stop(t, y, mode);
                event::FULL_OPEN_IMPACT
            }
            other => unreachable!("guard {other:?} is never active"),
        }
    }

    fn initial_mode(&self, t: f64, y: &mut Vector<4>) -> ValveMode {
        let segment = self.caliper.segment_of(y[VW]);
        let mut mode = ValveMode {
            core: Core::Free,
            zone: self.zone_of(y[X]),
            segment,
        };
        if self.contact == ContactModel::Event {
            if y[X] >= self.xm {
                y[V] = y[V].min(0.0);
                self.impact_open_stop(t, y, &mut mode);
            } else if y[X] <= 0.0 {
                y[V] = y[V].max(0.0);
                self.impact_seat(t, y, &mut mode);
            }
        }
        mode
    }

    fn next_breakpoint(&self, t: f64) -> f64 {
        self.pm.next_breakpoint(t).min(self.current.next_breakpoint(t))
    }

    fn scales(&self) -> Vector<4> {
        self.scales
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
            segment,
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
            segment: 1,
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
        let mut pen = Params::default();
        pen.valve.contact = ContactModel::Penalty;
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
            segment: 0,
        };
        assert!(sys.rhs(0.3, &y, &mode)[VW] > 0.0);
    }
}
