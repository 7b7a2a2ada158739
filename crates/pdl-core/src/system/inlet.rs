//! The inlet valve's core as a hybrid component: forces, flow, stops, guards and resets
//! (docs/model.md §2). Shared by the valve-only system and the braking system, which differ only in
//! what lies downstream of the valve.

use super::Guards;
use crate::lanes::{Lanes, Real};
use crate::params::{ContactModel, FluidParams, ValveParams};
use crate::physics::damping::CoreDamping;
use crate::physics::inlet_valve::SeatGeometry;
use crate::physics::magnet::Magnet;
use crate::physics::orifice::Orifice;

/// Where the core is, as far as the dynamics are concerned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Core {
    /// On the seat, held by the magnet (`x = 0`, `v = 0`); only pressure can lift it.
    Seated,
    /// Between the stops (or, with penalty contact, anywhere).
    Free,
    /// On the open stop (`x = x_m`, `v = 0`).
    FullOpen,
    /// At rest between the stops, held by static friction (`v = 0`, `x` fixed); only with
    /// `valve.stiction_n > 0` (docs/model.md §2.4).
    Stuck,
}

impl Core {
    /// Its number where an output is an integer (an FMU's `mode`): 0 seated, 1 free,
    /// 2 full_open, 3 stuck.
    pub fn code(self) -> i32 {
        match self {
            Core::Seated => 0,
            Core::Free => 1,
            Core::FullOpen => 2,
            Core::Stuck => 3,
        }
    }

    /// The name every output uses (`seated`, `free`, `full_open`).
    pub fn name(self) -> &'static str {
        match self {
            Core::Seated => "seated",
            Core::Free => "free",
            Core::FullOpen => "full_open",
            Core::Stuck => "stuck",
        }
    }
}

/// The way a FREE core slides, which sets the sign of its Coulomb friction (docs/model.md §2.4).
/// Part of the mode, so the friction force is smooth within a mode and flips only at a located
/// `v = 0` event, never inside a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slide {
    /// `v > 0`: away from the seat.
    Opening,
    /// `v < 0`: towards the seat.
    Closing,
}

impl Slide {
    /// `+1` opening, `−1` closing.
    #[inline(always)]
    pub fn sign(self) -> f64 {
        match self {
            Slide::Opening => 1.0,
            Slide::Closing => -1.0,
        }
    }

    /// The way a core moves under velocity `v`, or from rest under net force `force_n`.
    pub fn of(v: f64, force_n: f64) -> Slide {
        if v > 0.0 || (v == 0.0 && force_n > 0.0) {
            Slide::Opening
        } else {
            Slide::Closing
        }
    }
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

/// A [`Zone`] as masks, lane by lane (`M` is `bool` for one trajectory): which smooth branch of
/// the position each lane's law takes. Capped is none of the three.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ZoneMask<M> {
    /// [`Zone::BelowSeat`].
    pub below_seat: M,
    /// [`Zone::Throttling`].
    pub throttling: M,
    /// [`Zone::AboveStop`].
    pub above_stop: M,
}

impl Zone {
    /// The zone as the masks of the generic law.
    #[inline(always)]
    pub fn mask(self) -> ZoneMask<bool> {
        ZoneMask {
            below_seat: self == Zone::BelowSeat,
            throttling: self == Zone::Throttling,
            above_stop: self == Zone::AboveStop,
        }
    }
}

/// A [`Core`] mode as masks, lane by lane; Stuck is none of the three.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CoreMask<M> {
    /// [`Core::Seated`].
    pub seated: M,
    /// [`Core::FullOpen`].
    pub full_open: M,
    /// [`Core::Free`].
    pub free: M,
}

impl Core {
    /// The core mode as the masks of the generic law.
    #[inline(always)]
    pub fn mask(self) -> CoreMask<bool> {
        CoreMask {
            seated: self == Core::Seated,
            full_open: self == Core::FullOpen,
            free: self == Core::Free,
        }
    }
}

/// Guard slot of the lower bound of the position zone.
pub const G_ZONE_LO: usize = 0;
/// Guard slot of the upper bound of the position zone.
pub const G_ZONE_HI: usize = 1;
/// Guard slot of the release from a stop (SEATED / FULL_OPEN).
pub const G_RELEASE: usize = 4;
/// Guard slot of the check valve's cracking pressure.
pub const G_CHECK: usize = 6;
/// Guard slot of the FREE core's velocity in its sliding direction (`v = 0`, with friction).
pub const G_SLIP: usize = 8;

/// Names of the core's event kinds, by index (shared by every system with an inlet valve, which
/// lists them first).
pub const CORE_EVENT_KINDS: [&str; 11] = [
    "seat_impact",
    "full_open_impact",
    "lift_off",
    "leave_open_stop",
    "caliper_phase",
    "flow_area_cap",
    "input_breakpoint",
    "check_valve",
    "core_sticks",
    "core_reverses",
    "breakaway",
];

/// Event kinds of the core (indices shared by every system that has an inlet valve).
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
    /// An input breakpoint.
    pub const INPUT_BREAKPOINT: usize = 6;
    /// The check valve in parallel with the inlet cracked open or shut.
    pub const CHECK_VALVE: usize = 7;
    /// The sliding core came to rest and static friction holds it (docs/model.md §2.4).
    pub const CORE_STICKS: usize = 8;
    /// The sliding core came to rest and moves back at once: its friction changes sign.
    pub const CORE_REVERSES: usize = 9;
    /// The core held mid-stroke by static friction broke away.
    pub const BREAKAWAY: usize = 10;
}

/// The valve core, with every derived constant computed once; `R` is `f64`, or [`Lanes`] of
/// several trajectories' cores of one contact model ([`InletValve::lanes`]), for the smooth law
/// (flow, forces); modes, guards and resets are one trajectory's.
#[derive(Debug, Clone)]
pub struct InletValve<R = f64> {
    /// Pressure area `A_s` (m²), eq 9.
    pub(crate) pressure_area_m2: R,
    /// Slope of the flow area `dA_j/dx` (m), eq 19.
    pub(crate) flow_area_slope_m: R,
    /// Bore area, the flow area's cap (m²).
    pub(crate) bore_area_m2: R,
    pub(crate) orifice: Orifice<R>,
    pub(crate) magnet: Magnet<R>,
    pub(crate) contact: ContactModel,
    /// `k_s` (N/m).
    pub(crate) ks: R,
    /// `k_s (x_0 + x_m)`: spring force at the seat (N).
    pub(crate) spring_at_seat_n: R,
    /// Stroke `x_m` (m).
    pub(crate) xm: R,
    /// Flow-area cap opening, at most `x_m` (m).
    pub(crate) x_cap: R,
    /// Core mass (kg).
    pub(crate) mass: R,
    /// Its inverse (1/kg): the right-hand side multiplies instead of dividing.
    pub(crate) inv_mass: R,
    /// Viscous damping from the fluid and `valve.b` (docs/model.md §2.2).
    pub(crate) damping: CoreDamping<R>,
    /// `2 C_d² cos φ` of the steady flow force (-).
    pub(crate) k_flow_force: R,
    /// `ρ L` of the transient flow force (kg/m²).
    pub(crate) rho_l: R,
    /// Leakage area (m²).
    pub(crate) leak_area: R,
    restitution: R,
    v_stick: R,
    /// Coulomb friction `F_c sign(v)` of a core sliding open and closed (N): `±F_c`, both
    /// exactly +0 without friction.
    friction_opening_n: R,
    /// See `friction_opening_n`.
    friction_closing_n: R,
    /// Static friction `F_st ≥ F_c` (N); 0 turns the friction model off.
    stiction_n: R,
    pub(crate) penalty_k: R,
    pub(crate) penalty_c: R,
    /// Offset from a stop after a reset, so a re-impact is seen as a sign change (m).
    pub(crate) nudge_m: R,
}

impl<const L: usize> InletValve<Lanes<L>> {
    /// The cores of `L` trajectories, one per lane; `None` unless they share their contact
    /// model and magnet law (the structure of the law, which lanes cannot mix).
    pub fn lanes(each: [&InletValve; L]) -> Option<Self> {
        let contact = each[0].contact;
        if each.iter().any(|v| v.contact != contact) {
            return None;
        }
        macro_rules! pack {
            ($f:ident) => {
                Lanes::from_fn(|l| each[l].$f)
            };
        }
        Some(InletValve {
            pressure_area_m2: pack!(pressure_area_m2),
            flow_area_slope_m: pack!(flow_area_slope_m),
            bore_area_m2: pack!(bore_area_m2),
            orifice: Orifice::lanes(each.map(|v| &v.orifice)),
            magnet: Magnet::lanes(each.map(|v| &v.magnet))?,
            contact,
            ks: pack!(ks),
            spring_at_seat_n: pack!(spring_at_seat_n),
            xm: pack!(xm),
            x_cap: pack!(x_cap),
            mass: pack!(mass),
            inv_mass: pack!(inv_mass),
            damping: CoreDamping::lanes(each.map(|v| &v.damping)),
            k_flow_force: pack!(k_flow_force),
            rho_l: pack!(rho_l),
            leak_area: pack!(leak_area),
            restitution: pack!(restitution),
            v_stick: pack!(v_stick),
            friction_opening_n: pack!(friction_opening_n),
            friction_closing_n: pack!(friction_closing_n),
            stiction_n: pack!(stiction_n),
            penalty_k: pack!(penalty_k),
            penalty_c: pack!(penalty_c),
            nudge_m: pack!(nudge_m),
        })
    }
}

/// The forces on the free core at one instant (eq 14), term by term, so the net force and its
/// partial derivatives come from one law ([`InletValve::forces`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoreForces<R = f64> {
    /// The magnet's closing force and its partials.
    pub magnet: crate::physics::magnet::MagnetForce<R>,
    /// Spring force `k_s (x_0 + x_m − x)` (N), opening.
    pub spring_n: R,
    /// `A_s − 2 C_d² cos φ A_j(x)` (m²): the hydrostatic less the steady flow force per Pa.
    pub pressure_coef_m2: R,
    /// The pressure drop it acts on (Pa).
    pub dp_pa: R,
    /// Transient flow force `−ρ L q̇` (N).
    pub transient_n: R,
    /// Penalty contact force (N) and its partials in `x` (N/m) and `v` (N·s/m).
    pub contact_n: R,
    /// See `contact_n`.
    pub contact_x: R,
    /// See `contact_n`.
    pub contact_v: R,
    /// Viscous damping force `B(x) v` (N), resisting.
    pub damping_n: R,
    /// Its partials in `x` (N/m) and `v` (N·s/m): `B'(x) v` and `B(x)`.
    pub damping_x: R,
    /// See `damping_x`.
    pub damping_v: R,
    /// Coulomb friction `F_c sign(v)` (N), resisting; constant within a mode.
    pub friction_n: R,
}

impl<R: Real> CoreForces<R> {
    /// Net force in `+x` (N): `−F_e + F_s + F_h − B v − F_c sign(v)` (+ contact).
    #[inline(always)]
    pub fn net_n(&self) -> R {
        -self.magnet.force_n + self.spring_n + self.pressure_coef_m2 * self.dp_pa + self.transient_n + self.contact_n
            - self.damping_n
            - self.friction_n
    }
}

/// Flow through the valve and the net force on its core at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InletState {
    /// Flow from inlet to outlet (m³/s).
    pub q: f64,
    /// Net force on the core in +x (N); 0 while the core is held at a stop.
    pub force_n: f64,
}

impl<R: Real> InletValve<R> {
    /// Flow area (m²) and its slope `dA/dx` (m) for position `x` on branch `zone`: 0 below the
    /// seat and at a closed throttle, `(dA/dx) x` while throttling, the bore's when capped.
    #[inline(always)]
    pub fn flow_area_on(&self, x: R, zone: ZoneMask<R::Mask>) -> (R, R) {
        let zero = R::splat(0.0);
        let throttling = zone.throttling & x.gt(zero);
        let capped = !(zone.below_seat | zone.throttling);
        (
            R::select(
                throttling,
                self.flow_area_slope_m * x,
                R::select(capped, self.bore_area_m2, zero),
            ),
            R::select(throttling, self.flow_area_slope_m, zero),
        )
    }

    /// Position, velocity and zone that the dynamics use in `core` mode, lane by lane: a
    /// seated core at the seat, one on the open stop at `x_m`, a stuck one at rest.
    #[inline(always)]
    pub fn effective_on(
        &self,
        core: CoreMask<R::Mask>,
        zone: ZoneMask<R::Mask>,
        x: R,
        v: R,
    ) -> (R, R, ZoneMask<R::Mask>) {
        let zero = R::splat(0.0);
        let held = core.seated | core.full_open;
        let moving = !held;
        let open_stop_throttling = self.x_cap.ge(self.xm);
        (
            R::select(core.seated, zero, R::select(core.full_open, self.xm, x)),
            R::select(core.free, v, zero),
            ZoneMask {
                below_seat: moving & zone.below_seat,
                throttling: core.seated | (core.full_open & open_stop_throttling) | (moving & zone.throttling),
                above_stop: moving & zone.above_stop,
            },
        )
    }

    /// Coulomb friction `F_c sign(v)` of a core sliding open where `opening`, else closed (N,
    /// resisting).
    #[inline(always)]
    pub fn sliding_friction_on(&self, opening: R::Mask) -> R {
        R::select(opening, self.friction_opening_n, self.friction_closing_n)
    }

    /// Penalty contact force (N) and its derivatives in `x` and `v`: the stops' springs and
    /// dampers where the core is past them (penalty contact only).
    #[inline(always)]
    pub fn contact_force(&self, zone: ZoneMask<R::Mask>, x: R, v: R) -> (R, R, R) {
        let zero = R::splat(0.0);
        if self.contact != ContactModel::Penalty {
            return (zero, zero, zero);
        }
        let inside = zone.below_seat | zone.above_stop;
        let depth = R::select(zone.above_stop, x - self.xm, x);
        (
            R::select(inside, -self.penalty_k * depth - self.penalty_c * v, zero),
            R::select(inside, -self.penalty_k, zero),
            R::select(inside, -self.penalty_c, zero),
        )
    }

    /// The terms of eq 14 on the free core at `(x, v)` on `zone` (the effective state), for coil
    /// current `current_a` (A), pressure drop `dp` (Pa), geometric flow area `a_geom` (m²) and
    /// flow rate of change `q_dot` (m³/s²), with Coulomb friction `friction_n` (N,
    /// [`InletValve::friction_n`]): the one force law of the valve and the braking systems
    /// (docs/model.md §2).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn forces_on(
        &self,
        x: R,
        v: R,
        zone: ZoneMask<R::Mask>,
        current_a: R,
        dp: R,
        a_geom: R,
        q_dot: R,
        friction_n: R,
    ) -> CoreForces<R> {
        let (contact_n, contact_x, contact_v) = self.contact_force(zone, x, v);
        let (b, b_x) = self.damping.coefficient(x);
        CoreForces {
            magnet: self.magnet.force(current_a, x),
            spring_n: self.spring_at_seat_n - self.ks * x,
            // Hydrostatic force opens, steady flow force closes (eq 20-22).
            pressure_coef_m2: self.pressure_area_m2 - self.k_flow_force * a_geom,
            dp_pa: dp,
            transient_n: -self.rho_l * q_dot,
            contact_n,
            contact_x,
            contact_v,
            damping_n: b * v,
            damping_x: b_x * v,
            damping_v: b,
            friction_n,
        }
    }

    /// The partial derivatives of the net force of `f` (the terms at one instant), by the
    /// chain rule through `q̇`: `a_geom_x = ∂A/∂x` (m), `dpw_dvw = p_w'(V_w)` (Pa/m³), `pm_dot`
    /// (Pa/s), `current_dot` (A/s) and `qdot`, the partials of `q̇` in `x`, `v`, `V_w` and `t`.
    /// For the valve system's analytic Jacobian.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn force_partials(
        &self,
        f: &CoreForces<R>,
        a_geom_x: R,
        dpw_dvw: R,
        pm_dot: R,
        current_dot: R,
        qdot: [R; 4],
    ) -> [R; 4] {
        let [qdot_x, qdot_v, qdot_vw, qdot_t] = qdot;
        let dp = f.dp_pa;
        [
            -f.magnet.d_dx - self.ks - self.k_flow_force * a_geom_x * dp - self.rho_l * qdot_x + f.contact_x
                - f.damping_x,
            -self.rho_l * qdot_v + f.contact_v - f.damping_v,
            -f.pressure_coef_m2 * dpw_dvw - self.rho_l * qdot_vw,
            -f.magnet.d_di * current_dot + f.pressure_coef_m2 * pm_dot - self.rho_l * qdot_t,
        ]
    }
}

impl InletValve {
    /// The inlet valve of a parameter set.
    pub fn new(v: &ValveParams, fluid: &FluidParams) -> Self {
        let geometry = SeatGeometry::new(v);
        InletValve {
            pressure_area_m2: geometry.pressure_area_m2,
            flow_area_slope_m: geometry.flow_area_slope_m,
            bore_area_m2: geometry.bore_area_m2,
            orifice: Orifice::new(v, fluid),
            magnet: Magnet::new(v),
            contact: v.contact,
            ks: v.ks,
            spring_at_seat_n: v.ks * (v.x0 + v.xm),
            xm: v.xm,
            x_cap: geometry.x_cap_m.min(v.xm),
            mass: v.m,
            inv_mass: 1.0 / v.m,
            damping: CoreDamping::new(v, fluid),
            k_flow_force: 2.0 * v.cd * v.cd * geometry.cos_phi,
            rho_l: fluid.rho * v.damping_length,
            leak_area: v.leak_area,
            restitution: v.restitution,
            v_stick: v.v_stick,
            friction_opening_n: v.friction_n,
            friction_closing_n: if v.friction_n > 0.0 { -v.friction_n } else { 0.0 },
            stiction_n: v.stiction_n,
            penalty_k: v.penalty_k,
            penalty_c: v.penalty_c,
            nudge_m: 1e-12 * v.xm,
        }
    }

    /// The zone a position belongs to.
    pub fn zone_of(&self, x: f64) -> Zone {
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

    /// Position bounds of a zone (m).
    pub fn zone_bounds(&self, zone: Zone) -> (f64, f64) {
        match zone {
            Zone::BelowSeat => (f64::NEG_INFINITY, 0.0),
            Zone::Throttling => (0.0, self.x_cap),
            Zone::Capped => (self.x_cap, self.xm),
            Zone::AboveStop => (self.xm, f64::INFINITY),
        }
    }

    /// Flow area (m²) and its slope `dA/dx` (m) for position `x` on branch `zone`.
    #[inline(always)]
    pub fn flow_area(&self, x: f64, zone: Zone) -> (f64, f64) {
        self.flow_area_on(x, zone.mask())
    }

    /// Position, velocity and zone that the dynamics use in `core` mode.
    #[inline]
    pub fn effective(&self, core: Core, zone: Zone, x: f64, v: f64) -> (f64, f64, Zone) {
        match core {
            Core::Seated => (0.0, 0.0, Zone::Throttling),
            Core::FullOpen => (self.xm, 0.0, self.open_stop_zone()),
            Core::Free => (x, v, zone),
            Core::Stuck => (x, 0.0, zone),
        }
    }

    /// Coulomb friction `F_c sign(v)` on the core in `core` mode sliding `slide` (N, resisting;
    /// exactly 0 without friction or at rest, so a frictionless run is unchanged to the bit).
    #[inline(always)]
    pub fn friction_n(&self, core: Core, slide: Slide) -> f64 {
        if core == Core::Free {
            self.sliding_friction_n(slide)
        } else {
            0.0
        }
    }

    /// Coulomb friction `F_c sign(v)` of a core sliding `slide` (N, resisting).
    #[inline(always)]
    pub fn sliding_friction_n(&self, slide: Slide) -> f64 {
        self.sliding_friction_on(slide == Slide::Opening)
    }

    /// Whether the core has friction at all (`F_st > 0`; `F_c ≤ F_st`).
    #[inline(always)]
    fn has_friction(&self) -> bool {
        self.stiction_n > 0.0
    }

    fn open_stop_zone(&self) -> Zone {
        if self.x_cap < self.xm {
            Zone::Capped
        } else {
            Zone::Throttling
        }
    }

    /// Flow and net core force for coil current `current_a` (A), pressure drop `dp` (Pa) and
    /// `dp_dot_ext = ṗ_m + p_w' q_out` (Pa/s), the part of `dΔp/dt` that does not come from this
    /// valve's own flow; `dpw_dv` is the downstream stiffness `p_w'(V_w)` (Pa/m³); `friction_n`
    /// the Coulomb friction ([`InletValve::friction_n`], or 0 for the force on a core at rest).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn state(
        &self,
        core: Core,
        zone: Zone,
        x: f64,
        v: f64,
        current_a: f64,
        dp: f64,
        dp_dot_ext: f64,
        dpw_dv: f64,
        friction_n: f64,
    ) -> InletState {
        let (x, v, zone) = self.effective(core, zone, x, v);
        let (a_geom, a_geom_x) = self.flow_area(x, zone);
        let of = self.orifice.flow_with_derivatives(a_geom + self.leak_area, dp);
        if core != Core::Free {
            return InletState { q: of.q, force_n: 0.0 };
        }
        let dp_dot = dp_dot_ext - dpw_dv * of.q;
        let q_dot = of.q_a * a_geom_x * v + of.q_dp * dp_dot;
        let force_n = self
            .forces(x, v, zone, current_a, dp, a_geom, q_dot, friction_n)
            .net_n();
        InletState { q: of.q, force_n }
    }

    /// The terms of eq 14 on the free core at `(x, v)` on `zone` (see [`InletValve::forces_on`]).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn forces(
        &self,
        x: f64,
        v: f64,
        zone: Zone,
        current_a: f64,
        dp: f64,
        a_geom: f64,
        q_dot: f64,
        friction_n: f64,
    ) -> CoreForces {
        self.forces_on(x, v, zone.mask(), current_a, dp, a_geom, q_dot, friction_n)
    }

    /// Write the core's guards for `(core, zone, slide)` at `(x, v)` into `g`. `held_force` is
    /// the net force, friction aside, the core would feel released where it is with `v = 0`
    /// (only called while SEATED, FULL_OPEN or STUCK). Static friction `F_st` holds a core at rest
    /// until that force exceeds it; a sliding core's `v = 0` is a guard when it has friction.
    #[allow(clippy::too_many_arguments)]
    pub fn guards(
        &self,
        core: Core,
        zone: Zone,
        slide: Slide,
        x: f64,
        v: f64,
        held_force: impl Fn() -> f64,
        g: &mut Guards,
    ) {
        match core {
            Core::Free => {
                let (lo, hi) = self.zone_bounds(zone);
                g[G_ZONE_LO] = x - lo;
                g[G_ZONE_HI] = hi - x;
                if self.has_friction() {
                    g[G_SLIP] = v * slide.sign();
                }
            }
            Core::Seated => g[G_RELEASE] = self.stiction_n - held_force(),
            Core::FullOpen => g[G_RELEASE] = held_force() + self.stiction_n,
            Core::Stuck => g[G_RELEASE] = self.stiction_n - held_force().abs(),
        }
    }

    /// Scales of the core's guards (see `HybridSystem::guard_scales`): the zone bounds are
    /// positions, resolved to `atol` of the stroke; the held core's net force rests at zero when
    /// the valve sits at its limit, so it is checked at step ends only.
    /// The sliding velocity is resolved to `atol` of the velocity scale `x_m / 1 ms`.
    pub fn guard_scales(&self, g: &mut Guards) {
        g[G_ZONE_LO] = self.xm;
        g[G_ZONE_HI] = self.xm;
        g[G_RELEASE] = f64::INFINITY;
        g[G_SLIP] = self.xm * 1e3;
    }

    /// Apply the reset of core guard `guard`; `force_at` gives the net force, friction aside, at
    /// `(x, zone)` with `v = 0`, for the sticking test. Returns the event kind.
    #[allow(clippy::too_many_arguments)]
    pub fn on_event(
        &self,
        guard: usize,
        x: &mut f64,
        v: &mut f64,
        core: &mut Core,
        zone: &mut Zone,
        slide: &mut Slide,
        force_at: impl Fn(f64, Zone) -> f64,
    ) -> usize {
        let penalty = self.contact == ContactModel::Penalty;
        // A core that comes to rest at a stop reaches `v = 0` and the stop within the event
        // tolerance of each other, and the dense output may order them either way (found by the
        // property tests: a braking run stuck 8.5 nm inside the seat). Past its zone's bound,
        // the bound's event comes first; the new mode's guards then see `v`.
        let (lo, hi) = self.zone_bounds(*zone);
        let guard = match guard {
            G_SLIP if *core == Core::Free && *x < lo => G_ZONE_LO,
            G_SLIP if *core == Core::Free && *x > hi => G_ZONE_HI,
            other => other,
        };
        match (guard, *core, *zone) {
            (G_RELEASE, Core::Seated, _) => {
                (*core, *zone, *x, *v) = (Core::Free, Zone::Throttling, self.nudge_m, 0.0);
                *slide = Slide::Opening;
                event::LIFT_OFF
            }
            (G_RELEASE, Core::FullOpen, _) => {
                *x = self.xm - self.nudge_m;
                (*core, *zone, *v) = (Core::Free, self.zone_of(*x), 0.0);
                *slide = Slide::Closing;
                event::LEAVE_OPEN_STOP
            }
            // Karnopp's stick-slip law as a hybrid automaton (docs/model.md §2.4): the sliding
            // core stopped; static friction holds it if the other forces do not exceed `F_st`,
            // else it slides back at once and its friction changes sign. `v` is the located
            // crossing's, a resolution floor past 0 in the new direction.
            (G_SLIP, Core::Free, _) => {
                let force = force_at(*x, *zone);
                if force.abs() <= self.stiction_n {
                    (*core, *v) = (Core::Stuck, 0.0);
                    event::CORE_STICKS
                } else {
                    *slide = Slide::of(0.0, force);
                    event::CORE_REVERSES
                }
            }
            (G_RELEASE, Core::Stuck, _) => {
                *slide = Slide::of(0.0, force_at(*x, *zone));
                (*core, *v) = (Core::Free, 0.0);
                event::BREAKAWAY
            }
            (G_ZONE_LO, Core::Free, Zone::Throttling) if penalty => {
                *zone = Zone::BelowSeat;
                event::SEAT_IMPACT
            }
            (G_ZONE_LO, Core::Free, Zone::Throttling) => {
                self.impact_seat(x, v, core, zone, slide, force_at);
                event::SEAT_IMPACT
            }
            (G_ZONE_LO, Core::Free, Zone::Capped) => {
                *zone = Zone::Throttling;
                event::FLOW_AREA_CAP
            }
            (G_ZONE_LO, Core::Free, Zone::AboveStop) => {
                *zone = Zone::Capped;
                event::LEAVE_OPEN_STOP
            }
            (G_ZONE_HI, Core::Free, Zone::BelowSeat) => {
                *zone = Zone::Throttling;
                event::LIFT_OFF
            }
            (G_ZONE_HI, Core::Free, Zone::Throttling) => {
                *zone = Zone::Capped;
                event::FLOW_AREA_CAP
            }
            (G_ZONE_HI, Core::Free, Zone::Capped) if penalty => {
                *zone = Zone::AboveStop;
                event::FULL_OPEN_IMPACT
            }
            (G_ZONE_HI, Core::Free, Zone::Capped) => {
                self.impact_open_stop(x, v, core, zone, slide, force_at);
                event::FULL_OPEN_IMPACT
            }
            other => unreachable!("core guard {other:?} is never active"),
        }
    }

    /// The core mode a run starts in, projecting `(x, v)` onto a stop where it lies on one; a
    /// core at rest between them that static friction holds starts STUCK.
    pub fn initial(&self, x: &mut f64, v: &mut f64, force_at: impl Fn(f64, Zone) -> f64) -> (Core, Zone, Slide) {
        let (mut core, mut zone) = (Core::Free, self.zone_of(*x));
        let mut slide = Slide::of(*v, 0.0);
        if self.contact == ContactModel::Event && *x >= self.xm {
            *v = v.min(0.0);
            self.impact_open_stop(x, v, &mut core, &mut zone, &mut slide, force_at);
        } else if self.contact == ContactModel::Event && *x <= 0.0 {
            *v = v.max(0.0);
            self.impact_seat(x, v, &mut core, &mut zone, &mut slide, force_at);
        } else if *v == 0.0 {
            let force = force_at(*x, zone);
            slide = Slide::of(0.0, force);
            if self.has_friction() && force.abs() <= self.stiction_n {
                core = Core::Stuck;
            }
        }
        (core, zone, slide)
    }

    /// Reset at the seat: stop, rebound, or stick (sticks only if the force, with static
    /// friction's help, holds it there).
    fn impact_seat(
        &self,
        x: &mut f64,
        v: &mut f64,
        core: &mut Core,
        zone: &mut Zone,
        slide: &mut Slide,
        force_at: impl Fn(f64, Zone) -> f64,
    ) {
        let rebound = -self.restitution * *v;
        if rebound.abs() < self.v_stick && force_at(0.0, Zone::Throttling) <= self.stiction_n {
            (*core, *zone, *x, *v) = (Core::Seated, Zone::Throttling, 0.0, 0.0);
        } else {
            *v = if rebound.abs() < self.v_stick { 0.0 } else { rebound };
            (*core, *zone, *x, *slide) = (Core::Free, Zone::Throttling, self.nudge_m, Slide::Opening);
        }
    }

    /// Reset at the open stop: stop, rebound, or stick.
    fn impact_open_stop(
        &self,
        x: &mut f64,
        v: &mut f64,
        core: &mut Core,
        zone: &mut Zone,
        slide: &mut Slide,
        force_at: impl Fn(f64, Zone) -> f64,
    ) {
        let rebound = -self.restitution * *v;
        if rebound.abs() < self.v_stick && force_at(self.xm, self.open_stop_zone()) >= -self.stiction_n {
            (*core, *zone, *x, *v) = (Core::FullOpen, self.open_stop_zone(), self.xm, 0.0);
        } else {
            *v = if rebound.abs() < self.v_stick { 0.0 } else { rebound };
            *x = self.xm - self.nudge_m;
            (*core, *zone, *slide) = (Core::Free, self.zone_of(*x), Slide::Closing);
        }
    }
}
