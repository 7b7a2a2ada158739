//! Parameters: plain data with the defaults of docs/model.md, TOML in and out, validation.
//!
//! Every field is SI unless its name says otherwise (`phi_deg`). Names follow the symbols of docs/model.md
//! in lower case (`ks`, `x0`, `rv`, ...). A TOML file may name any subset of fields: what it does
//! not name keeps its default; a field the schema does not know is an error.

use serde::{Deserialize, Serialize};

use crate::error::ParamError;

mod braking;
pub mod docs;
mod ecu;
pub mod paths;
pub mod units;

pub use braking::{
    BatteryParams, BrakeParams, CoilDriver, CoilModel, CoilParams, ControlParams, ControllerKind, LpaParams,
    MotorParams, OutletParams, PdlFeedback, PumpModel, PumpParams, TyreModel, TyreParams, VehicleParams,
};
pub use ecu::{CoilTemperature, EcuCoil, EcuHydraulics, EcuModel, EcuParams};

/// The whole parameter tree of a valve-level simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// The inlet (normally open) solenoid valve.
    pub valve: ValveParams,
    /// The check valve in parallel with the inlet valve.
    pub check_valve: CheckValveParams,
    /// The brake fluid.
    pub fluid: FluidParams,
    /// The wheel cylinder (caliper) pressure-volume law.
    pub caliper: CaliperParams,
    /// Inputs: master-cylinder pressure and coil current against time, and the run length.
    pub inputs: InputParams,
    /// Integrator settings.
    pub solver: SolverParams,
    /// Outlet (normally closed) valve of the braking system.
    pub outlet: OutletParams,
    /// Low-pressure accumulator behind the outlet valve.
    pub lpa: LpaParams,
    /// Return pump from the accumulator to the master cylinder's side.
    pub pump: PumpParams,
    /// Inlet-valve coil and its driver.
    pub coil: CoilParams,
    /// Vehicle body (Table 2 of the paper and docs/model.md §10.1).
    pub vehicle: VehicleParams,
    /// Tyres (Magic Formula) and wheel spin.
    pub tyre: TyreParams,
    /// Friction brakes.
    pub brake: BrakeParams,
    /// Traction motor used as generator.
    pub motor: MotorParams,
    /// Traction battery.
    pub battery: BatteryParams,
    /// Controllers (ECU): blending, PDL, PWM.
    pub control: ControlParams,
    /// The PDL ECU's own calibration of its valve (docs/model.md §10.4).
    pub ecu: EcuParams,
}

/// How the magnet force depends on current and core position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum MagnetLaw {
    /// `F_e = K_i·I + K_xv·x` (paper eq 4-5, the linearisation at the seat).
    Linear,
    /// `F_e = K_i·I·(l_0/(l_0 + x))²`: force falls as the air gap opens (eq 3 family): the
    /// core modulates as the paper's Figs 7-10 show (docs/model.md §7; the default).
    #[default]
    Reluctance,
}

/// Whether the film between ball and seat damps the core (docs/model.md §2.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SeatFilm {
    /// Reynolds squeeze film on the contact circle, finite at contact through the roughness.
    #[default]
    Squeeze,
    /// No film damping: the paper's constant `B` (set it as `valve.b`).
    None,
}

/// How the hard stops of the core are modelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ContactModel {
    /// Hybrid automaton: SEATED / FREE / FULL_OPEN with located impact events (exact, default).
    #[default]
    Event,
    /// Stiff spring-damper at each stop (`penalty_k`, `penalty_c`), one smooth mode.
    Penalty,
}

/// Inlet valve (Table 1 of the paper unless noted).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ValveParams {
    /// Return-spring stiffness `k_s` (N/m). Default 340, Table 1.
    pub ks: f64,
    /// Spring preload travel `x_0` (m). Default 3.1e-3, Table 1.
    pub x0: f64,
    /// Stroke `x_m`, seat to open stop (m). Default 0.3e-3, Table 1.
    pub xm: f64,
    /// Ball (core tip) radius `R_v` (m). Default 0.794e-3, Table 1.
    pub rv: f64,
    /// Bore diameter `d_1` (m); caps the flow area at `π d_1²/4`. Default 0.65e-3, Table 1.
    pub d1: f64,
    /// Seat outer diameter `d_2` (m). Default 1.2e-3, Table 1.
    pub d2: f64,
    /// Seat cone half angle `φ` (degrees). Default 57 (Table 1 gives the included angle 114°).
    pub phi_deg: f64,
    /// Core and plug mass `m` (kg). Default 2.1e-3, Table 1.
    pub m: f64,
    /// Viscous damping `B` (N·s/m) added to the fluid's (eddy currents, seal drag). Default 0:
    /// the core's damping is the fluid's, from the guide and seat geometry (docs/model.md §2.2).
    pub b: f64,
    /// Armature diameter `D` in its guide sleeve (m). Default 5e-3, a typical ABS inlet valve
    /// armature (with `armature_len` about the paper's 2.1 g of steel).
    pub armature_d: f64,
    /// Armature length `L` (m). Default 12e-3 (see `armature_d`).
    pub armature_len: f64,
    /// Radial clearance `c` between armature and sleeve (m). Default 0.1e-3, typical.
    pub guide_gap: f64,
    /// Diameter `d_b` of the armature's axial balance bore (m), through which the fluid it
    /// displaces passes (or the bore equivalent to its grooves); 0 = none. Default 2.5e-3: with
    /// the reluctance magnet at `l0 = 4e-3` the fig7/fig9 runs then modulate as the paper's
    /// Figs 7-10 and end on the static law within 5 % (docs/model.md §2.2, §7). At 1.2e-3 the
    /// guide damps 1.53 N·s/m at 20 °C, the engineering `B = 1.5` the valve had before.
    pub balance_bore_d: f64,
    /// Squeeze-film damping at the seat. Default `squeeze`.
    pub seat_film: SeatFilm,
    /// Gap `h_r` between ball and seat at contact (m): the summed peak heights of the two
    /// surfaces, where the squeeze film ends. Default 2e-6 (a coined seat of Ra 0.3 µm has a
    /// peak-to-valley height Rz of about 2 µm).
    pub seat_roughness: f64,
    /// Orifice discharge coefficient `C_d` (-). Default 0.62, sharp-edged orifice.
    pub cd: f64,
    /// Current-force coefficient `K_i` (N/A). Default 13.15, fit to the paper's three points.
    pub ki: f64,
    /// Displacement-force coefficient `K_xv` (N/m), linear magnet law only. Default 0.
    pub kxv: f64,
    /// Coil current up to which the force is linear in it, `K_i I` (A): above it the magnet
    /// saturates (docs/model.md §2, "Saturation"). Default 0.5, the current that holds the valve
    /// shut (`control.i_close_a`), so every current pdl commands by default is in the linear
    /// range; the paper's law was measured at 130-190 mA. An estimate: the paper gives no
    /// saturation data.
    pub sat_current_a: f64,
    /// Span of the saturation (A): above `sat_current_a` the force follows
    /// `K_i (I_k + I_w tanh((I − I_k)/I_w))`, tangent to the line at the knee, at most
    /// `K_i (I_k + I_w)`. Default 0.5 (the force at most twice the knee's: 13.15 N, a limit of
    /// 20.4 MPa). An estimate.
    pub sat_span_a: f64,
    /// Magnet force law. Default `reluctance` (the paper's eq 3): its force falls as the core
    /// opens, so the core modulates as the paper's Figs 7-10 show; `linear` (eq 4-5, flat with
    /// `kxv = 0`) has the same static law and throttles instead (docs/model.md §7).
    pub magnet: MagnetLaw,
    /// Air gap `l_0` of the reluctance law with the valve shut (m). Default 4e-3: with
    /// `balance_bore_d = 2.5e-3` the fig7/fig9 runs then show the paper's modulation and end on
    /// the static law within 5 % (docs/model.md §7).
    pub l0: f64,
    /// Damping length `L` of the transient flow force `−ρ L dq/dt` (m). Default 2e-3.
    pub damping_length: f64,
    /// Coefficient of restitution `e` at both stops (-). Default 0 (no rebound).
    pub restitution: f64,
    /// Rebound speed below which the core sticks to a stop (m/s). Default 1e-4.
    pub v_stick: f64,
    /// Coulomb (sliding) friction `F_c` on the moving core (N): the armature's guide drag and
    /// the magnetic hysteresis, as a force against the sliding direction. Default 0, as the
    /// paper ("very small ... neglected"); with it the static (I, Δp) curve opens a band
    /// `±F_c / A_s` around the law (docs/model.md §2.4).
    pub friction_n: f64,
    /// Static friction `F_st ≥ F_c` (N): a core at rest, on a stop or mid-stroke, moves only
    /// once the other forces exceed it. Default 0 (docs/model.md §2.4).
    pub stiction_n: f64,
    /// Leakage area past the closed seat (m²). Default 0.
    pub leak_area: f64,
    /// Critical Reynolds number of the laminar-turbulent orifice transition (-). Default 12.
    pub re_cr: f64,
    /// Floor of the laminar transition pressure `p_cr` (Pa). Default 100.
    pub p_cr_floor: f64,
    /// Stop model. Default `event`.
    pub contact: ContactModel,
    /// Penalty contact stiffness (N/m). Default 1e7.
    pub penalty_k: f64,
    /// Penalty contact damping (N·s/m). Default 20.
    pub penalty_c: f64,
}

impl Default for ValveParams {
    fn default() -> Self {
        ValveParams {
            ks: 340.0,
            x0: 3.1e-3,
            xm: 0.3e-3,
            rv: 0.794e-3,
            d1: 0.65e-3,
            d2: 1.2e-3,
            phi_deg: 57.0,
            m: 2.1e-3,
            b: 0.0,
            armature_d: 5e-3,
            armature_len: 12e-3,
            guide_gap: 0.1e-3,
            balance_bore_d: 2.5e-3,
            seat_film: SeatFilm::Squeeze,
            seat_roughness: 2e-6,
            cd: 0.62,
            ki: 13.15,
            kxv: 0.0,
            sat_current_a: 0.5,
            sat_span_a: 0.5,
            magnet: MagnetLaw::Reluctance,
            l0: 4e-3,
            damping_length: 2e-3,
            restitution: 0.0,
            v_stick: 1e-4,
            friction_n: 0.0,
            stiction_n: 0.0,
            leak_area: 0.0,
            re_cr: 12.0,
            p_cr_floor: 100.0,
            contact: ContactModel::Event,
            penalty_k: 1e7,
            penalty_c: 20.0,
        }
    }
}

/// Whether the inlet valve has a check valve in parallel (docs/model.md §2.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CheckValveModel {
    /// A spring-loaded ball check valve lets the wheel back to the master cylinder, as in
    /// production modulators.
    #[default]
    Fitted,
    /// None: a falling inlet pressure cannot release the wheel through an energised inlet.
    None,
}

/// The check valve in parallel with the inlet valve: it opens from the wheel cylinder to the
/// master cylinder when `p_w` exceeds `p_m` by its cracking pressure (docs/model.md §2.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CheckValveParams {
    /// Fitted or not. Default `fitted`.
    pub model: CheckValveModel,
    /// Cracking pressure `p_c` (Pa): `p_w − p_m` at which the ball lifts. Default 2e4, an
    /// engineering value for a soft-sprung return check valve.
    pub crack_pa: f64,
    /// Pressure rise over cracking at which the ball is fully open (Pa). Default 5e4.
    pub band_pa: f64,
    /// Diameter of its fully open orifice (m). Default 0.8e-3, engineering value.
    pub d_bore: f64,
    /// Discharge coefficient (-). Default 0.62, sharp-edged orifice.
    pub cd: f64,
}

impl Default for CheckValveParams {
    fn default() -> Self {
        CheckValveParams {
            model: CheckValveModel::Fitted,
            crack_pa: 2e4,
            band_pa: 5e4,
            d_bore: 0.8e-3,
            cd: 0.62,
        }
    }
}

/// Brake fluid (DOT 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FluidParams {
    /// Density `ρ` (kg/m³). Default 1040.
    pub rho: f64,
    /// Fluid temperature (°C). Default 20 (the paper's bench). The viscosity follows it.
    pub temp_c: f64,
    /// Kinematic viscosity at −40 °C (m²/s). Default 1.2e-3 (1200 mm²/s, a typical DOT 4, Shell
    /// Donax UB's data sheet; FMVSS 116 allows at most 1800 mm²/s).
    pub nu_m40: f64,
    /// Kinematic viscosity at 100 °C (m²/s). Default 2.5e-6 (2.5 mm²/s, the same fluid; FMVSS 116
    /// asks at least 1.5). Between and beyond, ASTM D341's Walther line: 18.2 mm²/s at 20 °C.
    pub nu_100: f64,
}

impl Default for FluidParams {
    fn default() -> Self {
        FluidParams {
            rho: 1040.0,
            temp_c: 20.0,
            nu_m40: 1.2e-3,
            nu_100: 2.5e-6,
        }
    }
}

/// Wheel cylinder: piecewise-linear pressure against piston travel (eq 24-25), or a table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CaliperParams {
    /// Piston area `A_w` (m²). Default 2.1e-3 (Ø52 mm).
    pub aw: f64,
    /// Pad clearance travel `x_wm` (m). Default 0.15e-3.
    pub xwm: f64,
    /// Clearance-phase stiffness `k_wp` (Pa/m). Default 6.7e8 (0.1 MPa at the end of clearance).
    pub kwp: f64,
    /// Pad-compression stiffness `E/D` (Pa/m). Default 4.5e10 (E 0.5 GPa, D 11 mm).
    pub e_over_d: f64,
    /// Optional tabulated law: `[volume m³, pressure Pa]` points, strictly increasing in both,
    /// starting at `[0, p0]`; extrapolated with the last slope. Empty (default): the piecewise law.
    pub pv_table_m3_pa: Vec<[f64; 2]>,
}

impl CaliperParams {
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        positive("caliper.aw", self.aw, "m²")?;
        positive("caliper.xwm", self.xwm, "m")?;
        positive("caliper.kwp", self.kwp, "Pa/m")?;
        positive("caliper.e_over_d", self.e_over_d, "Pa/m")?;
        validate_pv_table(&self.pv_table_m3_pa)
    }
}

impl Default for CaliperParams {
    fn default() -> Self {
        CaliperParams {
            aw: 2.1e-3,
            xwm: 0.15e-3,
            kwp: 6.7e8,
            e_over_d: 4.5e10,
            pv_table_m3_pa: Vec::new(),
        }
    }
}

/// A scalar input against time. Values are in the unit of the field that holds the profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Profile {
    /// The same value at all times.
    Constant {
        /// The value, at every time.
        value: f64,
    },
    /// `from` until `t_start_s`, linear to `to` at `t_end_s`, then held.
    Ramp {
        /// Start of the ramp (s).
        t_start_s: f64,
        /// End of the ramp (s), after `t_start_s`.
        t_end_s: f64,
        /// Value before the ramp.
        from: f64,
        /// Value after the ramp (the plateau).
        to: f64,
    },
    /// `before` until `t_s`, `after` from `t_s` on.
    Step {
        /// Time of the step (s).
        t_s: f64,
        /// Value before the step.
        before: f64,
        /// Value from the step on.
        after: f64,
    },
    /// Linear between `[t_s, value]` points (times strictly increasing), held outside them.
    Table {
        /// The points.
        points: Vec<[f64; 2]>,
    },
}

impl Profile {
    /// The paper's valve-level pressure input: 0 until 0.1 s, ramp to `plateau_pa` at 0.6 s.
    pub fn paper_ramp(plateau_pa: f64) -> Self {
        Profile::Ramp {
            t_start_s: 0.1,
            t_end_s: 0.6,
            from: 0.0,
            to: plateau_pa,
        }
    }

    /// The largest value the profile takes.
    pub fn max_value(&self) -> f64 {
        match self {
            Profile::Constant { value } => *value,
            Profile::Ramp { from, to, .. } => from.max(*to),
            Profile::Step { before, after, .. } => before.max(*after),
            Profile::Table { points } => points.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// Inputs and run length of a valve simulation (docs/model.md §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InputParams {
    /// Master-cylinder (inlet) pressure `p_m(t)` (Pa). Default: 0 → 3.5 MPa over 0.1-0.6 s.
    pub pm_pa: Profile,
    /// Coil current `I(t)` (A), acting directly on the magnet. Default: constant 0.14 A.
    pub current_a: Profile,
    /// End of the simulation (s). Default 1.5.
    pub t_end_s: f64,
}

impl Default for InputParams {
    fn default() -> Self {
        InputParams {
            pm_pa: Profile::paper_ramp(3.5e6),
            current_a: Profile::Constant { value: 0.14 },
            t_end_s: 1.5,
        }
    }
}

/// Integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Rodas4: L-stable, stiffly accurate Rosenbrock, order 4(3), dense output of order 3.
    #[default]
    Rodas4,
    /// Rosenbrock23 (Shampine & Reichelt's ode23s): L-stable, order 2(3), cheap at loose tolerances.
    Rosenbrock23,
    /// Dormand-Prince 5(4): explicit, for non-stiff runs; dense output of order 4.
    Dp5,
    /// Tsitouras 5(4): explicit like DP5, same cost per step, smaller error constants, so fewer
    /// steps at a given accuracy; dense output of order 4.
    Tsit5,
    /// Bogacki-Shampine 3(2) (MATLAB's `ode23`): explicit, three new stages a step where the
    /// fifth-order methods take six; for loose tolerances and for runs whose steps a sample
    /// period bounds (the braking run); dense output of order 3.
    Bs3,
    /// Dormand-Prince 8(5,3) (Hairer's DOP853): explicit, order 8, twelve stages a step and
    /// three more for its order-7 dense output; for tight tolerances, where it takes a fraction
    /// of a fifth-order method's steps.
    Dop853,
    /// DP5 while the run is non-stiff, Rodas4 while it is stiff, switched on a stiffness estimate.
    Auto,
}

impl Method {
    /// All methods, for help texts and benches.
    pub const ALL: [Method; 7] = [
        Method::Rodas4,
        Method::Rosenbrock23,
        Method::Dp5,
        Method::Tsit5,
        Method::Bs3,
        Method::Dop853,
        Method::Auto,
    ];

    /// The name used in TOML and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Rodas4 => "rodas4",
            Method::Rosenbrock23 => "rosenbrock23",
            Method::Dp5 => "dp5",
            Method::Tsit5 => "tsit5",
            Method::Bs3 => "bs3",
            Method::Dop853 => "dop853",
            Method::Auto => "auto",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::ALL.into_iter().find(|m| m.name() == s).ok_or_else(|| {
            let names: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
            ParamError::invalid("solver.method", s, format!("must be one of {}", names.join(", ")))
        })
    }
}

/// Integrator settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverParams {
    /// Method. Default `rodas4`.
    pub method: Method,
    /// Relative tolerance (-). Default 1e-6.
    pub rtol: f64,
    /// Absolute tolerance, as a fraction of each state's nominal scale (-). Default 1e-6.
    /// The scales are the stroke (m), stroke per ms (m/s) and the clearance volume (m³).
    pub atol: f64,
    /// Largest step (s). Default 0.1: a bound, not an accuracy setting (error control sets the
    /// step); steps are also cut at every input breakpoint, and guards are checked at each
    /// step's midpoint as well as its ends, so a long step does not hide an event.
    pub h_max_s: f64,
    /// Smallest step before the run fails with `StepSizeTooSmall` (s). Default 1e-14.
    pub h_min_s: f64,
    /// Largest number of steps, accepted and rejected (-). Default 10 000 000.
    pub max_steps: u64,
    /// Largest number of discrete events (-). Default 1 000 000.
    pub max_events: u64,
    /// Largest event rate (events per second of simulated time), counted over windows of 1 ms,
    /// before the run fails with `EventRate`: chatter (a Zeno-like run) is stopped within a
    /// millisecond of simulated time instead of after `max_events`. Default 1e6, i.e. 1 000
    /// events in a millisecond; the braking run's 1 kHz ECU and 250 Hz PWM make about two.
    pub max_events_per_s: f64,
    /// Event-time tolerance of the root finder (s). Default 1e-12.
    pub event_tol_s: f64,
    /// Fixed step (s) for real-time style runs: every step is accepted, no error control; events
    /// are still located. 0 (default) means adaptive stepping.
    pub fixed_step_s: f64,
}

impl Default for SolverParams {
    fn default() -> Self {
        SolverParams {
            method: Method::Rodas4,
            rtol: 1e-6,
            atol: 1e-6,
            h_max_s: 0.1,
            h_min_s: 1e-14,
            max_steps: 10_000_000,
            max_events: 1_000_000,
            max_events_per_s: 1e6,
            event_tol_s: 1e-12,
            fixed_step_s: 0.0,
        }
    }
}

impl Params {
    /// Parse a (possibly partial) TOML document over the defaults and validate the result.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Params, ParamError> {
        let params: Params = toml::from_str(text).map_err(|e| ParamError::Parse {
            source_name: source_name.to_string(),
            // The parser quotes the offending line: cut, so a one-line 200 MB file is not echoed.
            message: crate::limits::cut(&one_line(&e.to_string()), 4 * crate::limits::MAX_ECHO_CHARS),
        })?;
        params.validate()?;
        Ok(params)
    }

    /// The text value of a choice field (`valve.magnet`, `solver.method`, `control.controller`,
    /// …): the fields that are named options rather than numbers ([`paths`] holds the numbers).
    pub fn choice(&self, path: &str) -> Option<String> {
        let path = self.choice_path(path)?;
        let tree = toml::Value::try_from(self).ok()?;
        let leaf = path.split('.').try_fold(&tree, |node, key| node.get(key))?;
        leaf.as_str().map(str::to_string)
    }

    /// The full path of a choice field named by its path or a unique suffix of it on a dot
    /// boundary (`contact` → `valve.contact`), as numeric paths resolve.
    pub fn choice_path(&self, name: &str) -> Option<String> {
        fn walk(v: &toml::Value, prefix: &str, out: &mut Vec<String>) {
            if let toml::Value::Table(t) = v {
                for (k, v) in t {
                    let path = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    match v {
                        toml::Value::String(_) => out.push(path),
                        _ => walk(v, &path, out),
                    }
                }
            }
        }
        let tree = toml::Value::try_from(self).ok()?;
        let mut all = Vec::new();
        walk(&tree, "", &mut all);
        if all.iter().any(|p| p == name) {
            return Some(name.to_string());
        }
        let tail = format!(".{name}");
        let hits: Vec<String> = all.into_iter().filter(|p| p.ends_with(&tail)).collect();
        match hits.as_slice() {
            [one] => Some(one.clone()),
            many => paths::prefer_plant(many, |p| p.as_str()).cloned(),
        }
    }

    /// Set a choice field to `value`, validated (the parameters are unchanged on error).
    pub fn set_choice(&mut self, path: &str, value: &str) -> Result<(), ParamError> {
        let next = self.with_choice(path, value)?;
        next.validate()?;
        *self = next;
        Ok(())
    }

    /// These parameters with the choice field `path` set to `value`, not yet validated (a
    /// caller setting several fields validates once, after the last).
    pub fn with_choice(&self, path: &str, value: &str) -> Result<Params, ParamError> {
        let Some(path) = self.choice_path(path) else {
            return Err(ParamError::invalid("parameter", path, "no such choice field"));
        };
        let path = path.as_str();
        let mut tree = toml::Value::try_from(self).expect("parameters always serialise");
        let keys: Vec<&str> = path.split('.').collect();
        let (last, parents) = keys.split_last().expect("a path has a key");
        let mut node = &mut tree;
        for key in parents {
            node = node.get_mut(*key).expect("the path exists");
        }
        node.as_table_mut()
            .expect("a choice lives in a table")
            .insert((*last).to_string(), toml::Value::String(value.to_string()));
        tree.try_into()
            .map_err(|e: toml::de::Error| ParamError::invalid(path, crate::limits::echo(value), one_line(e.message())))
    }

    /// The full parameter set as TOML.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("parameters always serialise")
    }

    /// Check every field against its physical range; the first violation is returned.
    pub fn validate(&self) -> Result<(), ParamError> {
        let v = &self.valve;
        positive("valve.ks", v.ks, "N/m")?;
        non_negative("valve.x0", v.x0, "m")?;
        positive("valve.xm", v.xm, "m")?;
        positive("valve.rv", v.rv, "m")?;
        positive("valve.d1", v.d1, "m")?;
        positive("valve.d2", v.d2, "m")?;
        let d_m = 0.5 * (v.d1 + v.d2);
        if v.d2 <= v.d1 {
            return Err(ParamError::invalid(
                "valve.d2",
                v.d2,
                format!("must exceed valve.d1 = {} m", v.d1),
            ));
        }
        if d_m >= 2.0 * v.rv {
            return Err(ParamError::invalid(
                "valve.rv",
                v.rv,
                format!("must exceed half the mean seat diameter (d1+d2)/4 = {} m", d_m / 2.0),
            ));
        }
        in_open_range("valve.phi_deg", v.phi_deg, 0.0, 90.0, "degrees")?;
        positive("valve.m", v.m, "kg")?;
        non_negative("valve.b", v.b, "N·s/m")?;
        positive("valve.armature_d", v.armature_d, "m")?;
        below("valve.armature_d", v.armature_d, 0.1, "m")?;
        positive("valve.armature_len", v.armature_len, "m")?;
        below("valve.armature_len", v.armature_len, 0.2, "m")?;
        positive("valve.guide_gap", v.guide_gap, "m")?;
        if v.guide_gap >= 0.25 * v.armature_d {
            return Err(ParamError::invalid(
                "valve.guide_gap",
                v.guide_gap,
                format!("must be below a quarter of valve.armature_d = {} m", v.armature_d),
            ));
        }
        non_negative("valve.balance_bore_d", v.balance_bore_d, "m")?;
        if v.balance_bore_d >= v.armature_d {
            return Err(ParamError::invalid(
                "valve.balance_bore_d",
                v.balance_bore_d,
                format!("must be below valve.armature_d = {} m", v.armature_d),
            ));
        }
        positive("valve.seat_roughness", v.seat_roughness, "m")?;
        below("valve.seat_roughness", v.seat_roughness, 1e-4, "m")?;
        in_half_open_range("valve.cd", v.cd, 0.0, 1.0, "")?;
        positive("valve.ki", v.ki, "N/A")?;
        finite("valve.kxv", v.kxv)?;
        positive("valve.sat_current_a", v.sat_current_a, "A")?;
        below("valve.sat_current_a", v.sat_current_a, 100.0, "A")?;
        positive("valve.sat_span_a", v.sat_span_a, "A")?;
        below("valve.sat_span_a", v.sat_span_a, 100.0, "A")?;
        positive("valve.l0", v.l0, "m")?;
        non_negative("valve.damping_length", v.damping_length, "m")?;
        if !(0.0..=1.0).contains(&v.restitution) {
            return Err(ParamError::invalid(
                "valve.restitution",
                v.restitution,
                "must be in [0, 1]",
            ));
        }
        positive("valve.v_stick", v.v_stick, "m/s")?;
        // A newton on a 2 g core against a 1.2 N spring preload is a seized valve, not friction.
        non_negative("valve.friction_n", v.friction_n, "N")?;
        below("valve.friction_n", v.friction_n, 1.0, "N")?;
        non_negative("valve.stiction_n", v.stiction_n, "N")?;
        below("valve.stiction_n", v.stiction_n, 1.0, "N")?;
        if v.stiction_n < v.friction_n {
            return Err(ParamError::invalid(
                "valve.stiction_n",
                v.stiction_n,
                format!(
                    "must be at least valve.friction_n = {} N (static friction is never below sliding)",
                    v.friction_n
                ),
            ));
        }
        non_negative("valve.leak_area", v.leak_area, "m²")?;
        positive("valve.re_cr", v.re_cr, "")?;
        positive("valve.p_cr_floor", v.p_cr_floor, "Pa")?;
        positive("valve.penalty_k", v.penalty_k, "N/m")?;
        non_negative("valve.penalty_c", v.penalty_c, "N·s/m")?;
        // A spring of 100 N/mm or a coil of 1 kN/A is a typo, not a brake valve (ks = 1e300
        // gave a static Δp of −6e297 MPa).
        below("valve.ks", v.ks, 1e5, "N/m")?;
        below("valve.ki", v.ki, 1e3, "N/A")?;
        // A stroke of a kilometre is a typo, not a valve.
        below("valve.xm", v.xm, 0.1, "m")?;
        below("valve.x0", v.x0, 1.0, "m")?;

        let cv = &self.check_valve;
        non_negative("check_valve.crack_pa", cv.crack_pa, "Pa")?;
        below("check_valve.crack_pa", cv.crack_pa, 1e6, "Pa")?;
        positive("check_valve.band_pa", cv.band_pa, "Pa")?;
        below("check_valve.band_pa", cv.band_pa, 1e6, "Pa")?;
        positive("check_valve.d_bore", cv.d_bore, "m")?;
        below("check_valve.d_bore", cv.d_bore, 0.02, "m")?;
        in_half_open_range("check_valve.cd", cv.cd, 0.0, 1.0, "")?;

        let f = &self.fluid;
        positive("fluid.rho", f.rho, "kg/m³")?;
        in_closed_range("fluid.temp_c", f.temp_c, -50.0, 150.0, "°C")?;
        positive("fluid.nu_m40", f.nu_m40, "m²/s")?;
        positive("fluid.nu_100", f.nu_100, "m²/s")?;
        below("fluid.nu_m40", f.nu_m40, 1.0, "m²/s")?;
        if f.nu_100 > f.nu_m40 {
            return Err(ParamError::invalid(
                "fluid.nu_100",
                f.nu_100,
                format!(
                    "must not exceed fluid.nu_m40 = {} m²/s (a fluid thins as it warms)",
                    f.nu_m40
                ),
            ));
        }

        self.caliper.validate()?;

        let i = &self.inputs;
        validate_profile("inputs.pm_pa", &i.pm_pa, "Pa")?;
        validate_profile("inputs.current_a", &i.current_a, "A")?;
        positive("inputs.t_end_s", i.t_end_s, "s")?;

        let s = &self.solver;
        // Beyond these the error control no longer bounds anything physical (at rtol 0.9 the
        // valve's Δp came out −4 MPa); below them the steps fall under f64 rounding.
        in_closed_range("solver.rtol", s.rtol, RTOL_MIN, RTOL_MAX, "")?;
        in_closed_range(
            "solver.atol",
            s.atol,
            RTOL_MIN,
            RTOL_MAX,
            "(in units of each state's scale)",
        )?;
        positive("solver.h_max_s", s.h_max_s, "s")?;
        positive("solver.h_min_s", s.h_min_s, "s")?;
        if s.h_min_s >= s.h_max_s {
            return Err(ParamError::invalid(
                "solver.h_min_s",
                s.h_min_s,
                format!("must be below solver.h_max_s = {} s", s.h_max_s),
            ));
        }
        if s.max_steps == 0 {
            return Err(ParamError::invalid("solver.max_steps", 0, "must be ≥ 1"));
        }
        positive("solver.event_tol_s", s.event_tol_s, "s")?;
        positive("solver.max_events_per_s", s.max_events_per_s, "1/s")?;
        non_negative("solver.fixed_step_s", s.fixed_step_s, "s")?;
        self.outlet.validate()?;
        self.lpa.validate()?;
        self.pump.validate()?;
        self.coil.validate()?;
        self.vehicle.validate()?;
        self.tyre.validate()?;
        self.brake.validate()?;
        self.motor.validate()?;
        self.battery.validate()?;
        self.control.validate()?;
        self.ecu.validate()?;
        Ok(())
    }
}

/// Smallest relative (and scaled absolute) tolerance accepted: about 500 ulp of 1.0.
pub const RTOL_MIN: f64 = 1e-13;
/// Largest: a 1 % local error per step; looser results stop meaning anything.
pub const RTOL_MAX: f64 = 1e-2;

pub(crate) fn in_closed_range(path: &str, x: f64, lo: f64, hi: f64, unit: &str) -> Result<(), ParamError> {
    finite(path, x)?;
    if (lo..=hi).contains(&x) {
        Ok(())
    } else {
        Err(ParamError::invalid(
            path,
            x,
            format!("must be in [{lo:e}, {hi:e}]{}", unit_suffix(unit)),
        ))
    }
}

fn one_line(message: &str) -> String {
    message.split_whitespace().collect::<Vec<_>>().join(" ")
}

pub(crate) fn finite(path: &str, x: f64) -> Result<(), ParamError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(ParamError::invalid(path, x, "must be a finite number"))
    }
}

fn unit_suffix(unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    }
}

pub(crate) fn positive(path: &str, x: f64, unit: &str) -> Result<(), ParamError> {
    finite(path, x)?;
    if x > 0.0 {
        Ok(())
    } else {
        Err(ParamError::invalid(
            path,
            x,
            format!("must be > 0{}", unit_suffix(unit)),
        ))
    }
}

pub(crate) fn non_negative(path: &str, x: f64, unit: &str) -> Result<(), ParamError> {
    finite(path, x)?;
    if x >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::invalid(
            path,
            x,
            format!("must be ≥ 0{}", unit_suffix(unit)),
        ))
    }
}

pub(crate) fn below(path: &str, x: f64, max: f64, unit: &str) -> Result<(), ParamError> {
    if x < max {
        Ok(())
    } else {
        Err(ParamError::invalid(
            path,
            x,
            format!("must be < {max}{} (physically plausible)", unit_suffix(unit)),
        ))
    }
}

pub(crate) fn in_open_range(path: &str, x: f64, lo: f64, hi: f64, unit: &str) -> Result<(), ParamError> {
    finite(path, x)?;
    if x > lo && x < hi {
        Ok(())
    } else {
        Err(ParamError::invalid(
            path,
            x,
            format!("must be in ({lo}, {hi}){}", unit_suffix(unit)),
        ))
    }
}

pub(crate) fn in_half_open_range(path: &str, x: f64, lo: f64, hi: f64, unit: &str) -> Result<(), ParamError> {
    finite(path, x)?;
    if x > lo && x <= hi {
        Ok(())
    } else {
        Err(ParamError::invalid(
            path,
            x,
            format!("must be in ({lo}, {hi}]{}", unit_suffix(unit)),
        ))
    }
}

fn validate_pv_table(points: &[[f64; 2]]) -> Result<(), ParamError> {
    const PATH: &str = "caliper.pv_table_m3_pa";
    if points.is_empty() {
        return Ok(());
    }
    if points.len() < 2 {
        return Err(ParamError::invalid(
            PATH,
            format!("{points:?}"),
            "needs at least 2 points",
        ));
    }
    for (k, p) in points.iter().enumerate() {
        if !p[0].is_finite() || !p[1].is_finite() {
            return Err(ParamError::invalid(
                &format!("{PATH}[{k}]"),
                format!("{p:?}"),
                "must be finite",
            ));
        }
    }
    if points[0][0] != 0.0 || points[0][1] < 0.0 {
        return Err(ParamError::invalid(
            &format!("{PATH}[0]"),
            format!("{:?}", points[0]),
            "must start at volume 0 m³ with a pressure ≥ 0 Pa",
        ));
    }
    for k in 1..points.len() {
        if points[k][0] <= points[k - 1][0] || points[k][1] <= points[k - 1][1] {
            return Err(ParamError::invalid(
                &format!("{PATH}[{k}]"),
                format!("{:?}", points[k]),
                "volume and pressure must both increase strictly",
            ));
        }
    }
    Ok(())
}

fn validate_profile(path: &str, profile: &Profile, unit: &str) -> Result<(), ParamError> {
    let value_ok = |sub: &str, x: f64| non_negative(&format!("{path}.{sub}"), x, unit);
    let time_ok = |sub: &str, t: f64| non_negative(&format!("{path}.{sub}"), t, "s");
    match profile {
        Profile::Constant { value } => value_ok("value", *value),
        Profile::Ramp {
            t_start_s,
            t_end_s,
            from,
            to,
        } => {
            time_ok("t_start_s", *t_start_s)?;
            time_ok("t_end_s", *t_end_s)?;
            if t_end_s <= t_start_s {
                return Err(ParamError::invalid(
                    &format!("{path}.t_end_s"),
                    t_end_s,
                    format!("must be after t_start_s = {t_start_s} s"),
                ));
            }
            value_ok("from", *from)?;
            value_ok("to", *to)
        }
        Profile::Step { t_s, before, after } => {
            time_ok("t_s", *t_s)?;
            value_ok("before", *before)?;
            value_ok("after", *after)
        }
        Profile::Table { points } => {
            if points.is_empty() {
                return Err(ParamError::invalid(
                    &format!("{path}.points"),
                    "[]",
                    "needs at least 1 point",
                ));
            }
            for (k, p) in points.iter().enumerate() {
                time_ok(&format!("points[{k}] time"), p[0])?;
                value_ok(&format!("points[{k}] value"), p[1])?;
                if k > 0 && p[0] <= points[k - 1][0] {
                    return Err(ParamError::invalid(
                        &format!("{path}.points[{k}]"),
                        format!("{p:?}"),
                        "times must increase strictly",
                    ));
                }
            }
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip_through_toml() {
        let p = Params::default();
        p.validate().unwrap();
        let text = p.to_toml_string();
        let back = Params::from_toml_str(&text, "<test>").unwrap();
        assert_eq!(p, back);
    }

    #[test]
    fn partial_file_overrides_only_what_it_names() {
        let p = Params::from_toml_str("[valve]\nks = 400.0\n", "<test>").unwrap();
        assert_eq!(p.valve.ks, 400.0);
        let mut expected = Params::default();
        expected.valve.ks = 400.0;
        assert_eq!(p, expected);
    }

    #[test]
    fn unknown_field_is_rejected_with_its_name() {
        let err = Params::from_toml_str("[valve]\nkss = 1.0\n", "f.toml").unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("kss"), "{msg}");
        assert!(msg.starts_with("f.toml"), "{msg}");
        assert!(!msg.contains('\n'));
    }

    #[test]
    fn non_physical_values_name_the_field() {
        for (text, field) in [
            ("[valve]\nm = -1.0", "valve.m"),
            ("[valve]\nxm = 0.0", "valve.xm"),
            ("[valve]\nxm = 1000.0", "valve.xm"),
            ("[fluid]\nrho = nan", "fluid.rho"),
            ("[inputs]\nt_end_s = 0.0", "inputs.t_end_s"),
            ("[valve]\nd2 = 0.5e-3", "valve.d2"),
            ("[solver]\nrtol = 0.0", "solver.rtol"),
            (
                "[inputs.pm_pa]\nkind = \"ramp\"\nt_start_s = 0.5\nt_end_s = 0.2\nfrom = 0.0\nto = 1e6",
                "inputs.pm_pa.t_end_s",
            ),
            (
                "[caliper]\npv_table_m3_pa = [[0.0, 0.0], [1e-7, 1e5], [0.5e-7, 2e5]]",
                "caliper.pv_table_m3_pa[2]",
            ),
        ] {
            let err = Params::from_toml_str(text, "<test>").unwrap_err();
            match err {
                ParamError::Invalid { path, .. } => assert_eq!(path, field, "{text}"),
                other => panic!("{text}: {other}"),
            }
        }
    }
}
