//! Dotted parameter paths: every scalar parameter by name (`valve.ks`, `vehicle.mass`,
//! `inputs.pm_pa.to`), for sweeps, Monte Carlo and Python alike.
//!
//! A name resolves to a path if it is the whole path or a unique suffix of it on a dot
//! boundary (`ks`, `pm_pa.to`); an ambiguous suffix lists its candidates, an unknown one
//! suggests the closest names. The registry is a table of accessor functions, so setting a
//! parameter for each of a million runs costs nothing; a test checks it against the serde tree,
//! so a field added without a path fails the build's tests.

use crate::error::ParamError;
use crate::params::{Params, Profile};

/// One scalar parameter: its path, its SI unit and how to read and write it.
#[derive(Clone, Copy)]
pub struct ParamPath {
    /// Dotted path, e.g. `valve.ks`.
    pub path: &'static str,
    /// SI unit of the value (`-` for dimensionless).
    pub unit: &'static str,
    get: fn(&Params) -> Option<f64>,
    set: fn(&mut Params, f64) -> Result<(), &'static str>,
}

impl std::fmt::Debug for ParamPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ParamPath({} [{}])", self.path, self.unit)
    }
}

impl PartialEq for ParamPath {
    fn eq(&self, other: &Self) -> bool {
        self.path == other.path
    }
}

impl ParamPath {
    /// The value in `params`; an error if the path names a field of another kind of input
    /// profile than the one `params` holds (e.g. `inputs.pm_pa.to` of a constant profile).
    pub fn get(&self, params: &Params) -> Result<f64, ParamError> {
        (self.get)(params).ok_or_else(|| self.wrong_profile())
    }

    /// Set the value in `params` (not validated: call [`Params::validate`] after).
    pub fn set(&self, params: &mut Params, value: f64) -> Result<(), ParamError> {
        match (self.set)(params, value) {
            Ok(()) => Ok(()),
            Err(WRONG_PROFILE) => Err(self.wrong_profile()),
            Err(why) => Err(ParamError::invalid(self.path, value, why)),
        }
    }

    fn wrong_profile(&self) -> ParamError {
        let profile = self.path.rsplit_once('.').map_or(self.path, |(head, _)| head);
        ParamError::invalid(
            self.path,
            "(absent)",
            format!("{profile} is a profile of another kind; set its kind first (see `pdl params`)"),
        )
    }
}

const WRONG_PROFILE: &str = "wrong profile";

/// A count held as `u64`: a whole number in `[0, 2^53]` (so that it is exact as `f64`).
fn whole(v: f64) -> Result<u64, &'static str> {
    if v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v <= 9_007_199_254_740_992.0 {
        Ok(v as u64)
    } else {
        Err("must be a whole number ≥ 0")
    }
}

impl ParamPath {
    /// Whether the parameter is a count (`solver.max_steps`): whole numbers only.
    pub fn is_count(&self) -> bool {
        COUNTS.iter().any(|c| c.path == self.path)
    }
}

macro_rules! field {
    ($sec:ident . $f:ident, $unit:expr) => {
        ParamPath {
            path: concat!(stringify!($sec), ".", stringify!($f)),
            unit: $unit,
            get: |p| Some(p.$sec.$f),
            set: |p, v| {
                p.$sec.$f = v;
                Ok(())
            },
        }
    };
}

/// A field of a section nested in a section (`ecu.caliper.aw`).
macro_rules! nested_field {
    ($sec:ident . $sub:ident . $f:ident, $unit:expr) => {
        ParamPath {
            path: concat!(stringify!($sec), ".", stringify!($sub), ".", stringify!($f)),
            unit: $unit,
            get: |p| Some(p.$sec.$sub.$f),
            set: |p, v| {
                p.$sec.$sub.$f = v;
                Ok(())
            },
        }
    };
}

macro_rules! count {
    ($sec:ident . $f:ident) => {
        ParamPath {
            path: concat!(stringify!($sec), ".", stringify!($f)),
            unit: "-",
            get: |p| Some(p.$sec.$f as f64),
            set: |p, v| {
                p.$sec.$f = whole(v)?;
                Ok(())
            },
        }
    };
}

macro_rules! profile_field {
    ($f:ident, $name:literal, $variant:ident, $unit:expr) => {
        ParamPath {
            path: concat!("inputs.", stringify!($f), ".", $name),
            unit: $unit,
            get: |p| match &p.inputs.$f {
                Profile::$variant { .. } => profile_value(&p.inputs.$f, $name),
                _ => None,
            },
            set: |p, v| match profile_slot(&mut p.inputs.$f, $name) {
                Some(slot) => {
                    *slot = v;
                    Ok(())
                }
                None => Err(WRONG_PROFILE),
            },
        }
    };
}

macro_rules! profile {
    ($f:ident, $unit:expr) => {
        [
            profile_field!($f, "value", Constant, $unit),
            profile_field!($f, "t_start_s", Ramp, "s"),
            profile_field!($f, "t_end_s", Ramp, "s"),
            profile_field!($f, "from", Ramp, $unit),
            profile_field!($f, "to", Ramp, $unit),
            profile_field!($f, "t_s", Step, "s"),
            profile_field!($f, "before", Step, $unit),
            profile_field!($f, "after", Step, $unit),
        ]
    };
}

fn profile_value(profile: &Profile, name: &str) -> Option<f64> {
    let mut copy = profile.clone();
    profile_slot(&mut copy, name).map(|v| *v)
}

fn profile_slot<'a>(profile: &'a mut Profile, name: &str) -> Option<&'a mut f64> {
    match (profile, name) {
        (Profile::Constant { value }, "value") => Some(value),
        (Profile::Ramp { t_start_s, .. }, "t_start_s") => Some(t_start_s),
        (Profile::Ramp { t_end_s, .. }, "t_end_s") => Some(t_end_s),
        (Profile::Ramp { from, .. }, "from") => Some(from),
        (Profile::Ramp { to, .. }, "to") => Some(to),
        (Profile::Step { t_s, .. }, "t_s") => Some(t_s),
        (Profile::Step { before, .. }, "before") => Some(before),
        (Profile::Step { after, .. }, "after") => Some(after),
        _ => None,
    }
}

const FIELDS: [ParamPath; 141] = [
    field!(valve.ks, "N/m"),
    field!(valve.x0, "m"),
    field!(valve.xm, "m"),
    field!(valve.rv, "m"),
    field!(valve.d1, "m"),
    field!(valve.d2, "m"),
    field!(valve.phi_deg, "deg"),
    field!(valve.m, "kg"),
    field!(valve.b, "N·s/m"),
    field!(valve.armature_d, "m"),
    field!(valve.armature_len, "m"),
    field!(valve.guide_gap, "m"),
    field!(valve.balance_bore_d, "m"),
    field!(valve.seat_roughness, "m"),
    field!(valve.cd, "-"),
    field!(valve.ki, "N/A"),
    field!(valve.kxv, "N/m"),
    field!(valve.l0, "m"),
    field!(valve.sat_current_a, "A"),
    field!(valve.sat_span_a, "A"),
    field!(valve.damping_length, "m"),
    field!(valve.restitution, "-"),
    field!(valve.v_stick, "m/s"),
    field!(valve.friction_n, "N"),
    field!(valve.stiction_n, "N"),
    field!(valve.leak_area, "m²"),
    field!(valve.re_cr, "-"),
    field!(valve.p_cr_floor, "Pa"),
    field!(valve.penalty_k, "N/m"),
    field!(valve.penalty_c, "N·s/m"),
    field!(fluid.rho, "kg/m³"),
    field!(check_valve.crack_pa, "Pa"),
    field!(check_valve.band_pa, "Pa"),
    field!(check_valve.d_bore, "m"),
    field!(check_valve.cd, "-"),
    field!(fluid.temp_c, "°C"),
    field!(fluid.nu_m40, "m²/s"),
    field!(fluid.nu_100, "m²/s"),
    field!(caliper.aw, "m²"),
    field!(caliper.xwm, "m"),
    field!(caliper.kwp, "Pa/m"),
    field!(caliper.e_over_d, "Pa/m"),
    field!(solver.rtol, "-"),
    field!(solver.atol, "-"),
    field!(solver.h_max_s, "s"),
    field!(solver.h_min_s, "s"),
    field!(solver.event_tol_s, "s"),
    field!(solver.max_events_per_s, "1/s"),
    field!(solver.fixed_step_s, "s"),
    field!(outlet.d_bore, "m"),
    field!(outlet.cd, "-"),
    field!(outlet.delay_s, "s"),
    field!(lpa.capacity_m3, "m³"),
    field!(lpa.p_preload_pa, "Pa"),
    field!(lpa.p_full_pa, "Pa"),
    field!(pump.q_nom_m3_s, "m³/s"),
    field!(pump.p_stall_pa, "Pa"),
    field!(coil.inductance_h, "H"),
    field!(coil.r_ohm, "Ω"),
    field!(coil.temp_c, "°C"),
    field!(coil.temp_ref_c, "°C"),
    field!(coil.alpha_per_k, "1/K"),
    field!(coil.thermal_capacity_j_per_k, "J/K"),
    field!(coil.thermal_resistance_k_per_w, "K/W"),
    field!(coil.supply_v, "V"),
    field!(coil.regulator_tau_s, "s"),
    field!(coil.gain_error, "-"),
    field!(coil.offset_a, "A"),
    field!(vehicle.mass, "kg"),
    field!(vehicle.wheelbase, "m"),
    field!(vehicle.cg_to_front, "m"),
    field!(vehicle.cg_height, "m"),
    field!(vehicle.frontal_area, "m²"),
    field!(vehicle.cd_aero, "-"),
    field!(vehicle.rho_air, "kg/m³"),
    field!(vehicle.c_rr, "-"),
    field!(vehicle.g, "m/s²"),
    field!(vehicle.v0_kmh, "km/h"),
    field!(vehicle.v_stop_kmh, "km/h"),
    field!(tyre.radius, "m"),
    field!(tyre.j_wheel, "kg·m²"),
    field!(tyre.b, "-"),
    field!(tyre.c, "-"),
    field!(tyre.mu, "-"),
    field!(tyre.e, "-"),
    field!(tyre.v_floor, "m/s"),
    field!(brake.mu_b, "-"),
    field!(brake.r_b, "m"),
    field!(brake.beta, "-"),
    field!(brake.omega_smooth, "rad/s"),
    field!(motor.t_peak_nm, "N·m"),
    field!(motor.p_max_w, "W"),
    field!(motor.n_max_rpm, "rpm"),
    field!(motor.eta, "-"),
    field!(motor.tau_s, "s"),
    field!(motor.fade_full_kmh, "km/h"),
    field!(motor.fade_zero_kmh, "km/h"),
    field!(motor.j_rotor, "kg·m²"),
    field!(motor.i0, "-"),
    field!(motor.ig, "-"),
    field!(battery.v_oc, "V"),
    field!(battery.capacity_ah, "A·h"),
    field!(battery.r_int, "Ω"),
    field!(battery.i_charge_max, "A"),
    field!(battery.soc_max, "-"),
    field!(battery.soc0, "-"),
    field!(control.sample_hz, "Hz"),
    field!(control.i_close_a, "A"),
    field!(control.release_band_pa, "Pa"),
    field!(control.stable_margin, "-"),
    field!(control.prefill_pa, "Pa"),
    field!(control.inlet_engage_lead_s, "s"),
    field!(control.regen_off_pa, "Pa"),
    field!(control.pdl_adapt_tau_s, "s"),
    field!(control.pwm_hz, "Hz"),
    field!(control.pwm_kp_per_mpa, "1/MPa"),
    field!(control.pwm_ki_per_mpa_s, "1/(MPa·s)"),
    field!(control.pwm_deadband_pa, "Pa"),
    field!(control.pwm_hold_band_pa, "Pa"),
    field!(ecu.ki, "N/A"),
    field!(ecu.ks, "N/m"),
    field!(ecu.x0, "m"),
    field!(ecu.xm, "m"),
    field!(ecu.rv, "m"),
    field!(ecu.phi_deg, "deg"),
    field!(ecu.l0, "m"),
    field!(ecu.coil_r_ohm, "Ω"),
    field!(ecu.coil_inductance_h, "H"),
    nested_field!(ecu.caliper.aw, "m²"),
    nested_field!(ecu.caliper.xwm, "m"),
    nested_field!(ecu.caliper.kwp, "Pa/m"),
    nested_field!(ecu.caliper.e_over_d, "Pa/m"),
    nested_field!(ecu.outlet.d_bore, "m"),
    nested_field!(ecu.outlet.cd, "-"),
    nested_field!(ecu.outlet.delay_s, "s"),
    nested_field!(ecu.lpa.capacity_m3, "m³"),
    nested_field!(ecu.lpa.p_preload_pa, "Pa"),
    nested_field!(ecu.lpa.p_full_pa, "Pa"),
    nested_field!(ecu.pump.q_nom_m3_s, "m³/s"),
    nested_field!(ecu.pump.p_stall_pa, "Pa"),
    field!(inputs.t_end_s, "s"),
];

const COUNTS: [ParamPath; 2] = [count!(solver.max_steps), count!(solver.max_events)];

const PM_PROFILE: [ParamPath; 8] = profile!(pm_pa, "Pa");
const CURRENT_PROFILE: [ParamPath; 8] = profile!(current_a, "A");

/// Every scalar parameter path, in the order of the parameter file.
pub fn all() -> impl Iterator<Item = &'static ParamPath> {
    FIELDS
        .iter()
        .chain(COUNTS.iter())
        .chain(PM_PROFILE.iter())
        .chain(CURRENT_PROFILE.iter())
}

/// The section whose fields a short name never means: the ECU's belief of the valve has the
/// plant's names (`ecu.ki` beside `valve.ki`), and `ks` or `x0` alone mean the plant's, as they
/// did before the ECU had its own (docs/model.md §10.4); the ECU's are written in full.
pub const FULL_NAME_ONLY: &str = "ecu.";

/// Of several suffix matches, the one that is not a [`FULL_NAME_ONLY`] field, if just one is.
pub fn prefer_plant<T>(matches: &[T], path: impl Fn(&T) -> &str) -> Option<&T> {
    let mut plant = matches.iter().filter(|m| !path(m).starts_with(FULL_NAME_ONLY));
    match (plant.next(), plant.next()) {
        (Some(one), None) => Some(one),
        _ => None,
    }
}

/// Resolve a name (a whole path or a unique dot-boundary suffix of one; a suffix shared with an
/// `ecu.` field means the plant's) to its path.
pub fn resolve(name: &str) -> Result<&'static ParamPath, ParamError> {
    let name = name.trim();
    if let Some(exact) = all().find(|p| p.path == name) {
        return Ok(exact);
    }
    let matches: Vec<&'static ParamPath> = all()
        .filter(|p| {
            p.path.len() > name.len()
                && p.path.ends_with(name)
                && p.path.as_bytes()[p.path.len() - name.len() - 1] == b'.'
        })
        .collect();
    match matches.as_slice() {
        [one] => Ok(one),
        [] => {
            let mut scored: Vec<(f64, &str)> = all()
                .map(|p| {
                    let last = p.path.rsplit('.').next().unwrap_or(p.path);
                    let score = strsim::jaro_winkler(name, p.path).max(strsim::jaro_winkler(name, last));
                    (score, p.path)
                })
                .collect();
            // The plant's field before the ECU's of the same name.
            let ecu = |p: &str| p.starts_with(FULL_NAME_ONLY);
            scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(ecu(a.1).cmp(&ecu(b.1))).then(a.1.cmp(b.1)));
            let close: Vec<&str> = scored.iter().take(3).map(|s| s.1).collect();
            Err(ParamError::invalid(
                "parameter",
                name,
                format!(
                    "no such parameter; closest: {} (`pdl params` lists them all)",
                    close.join(", ")
                ),
            ))
        }
        many => match prefer_plant(many, |p| p.path) {
            Some(plant) => Ok(plant),
            None => Err(ParamError::invalid(
                "parameter",
                name,
                format!(
                    "ambiguous; it could be {}",
                    many.iter().map(|p| p.path).collect::<Vec<_>>().join(", ")
                ),
            )),
        },
    }
}

/// Apply one `PATH=VALUE` assignment (`valve.ks=320`, `x0=3.05mm`, `valve.magnet=reluctance`)
/// to `params`: the path by its dotted name or a unique suffix, as [`resolve`] finds it; the
/// value in SI or with a unit ([`crate::params::units::parse_value`]); a choice field, named
/// in full, takes its option's name. Not validated here: a caller applying several validates
/// once, after the last. Errors name the assignment as written.
pub fn assign(params: &mut Params, spec: &str) -> Result<(), ParamError> {
    let Some((name, value)) = spec.split_once('=') else {
        return Err(ParamError::invalid(
            "assignment",
            crate::limits::echo(spec),
            "expected PATH=VALUE, e.g. valve.ks=320 or x0=3.05mm",
        ));
    };
    let (name, value) = (name.trim(), value.trim());
    if params.choice(name).is_some() {
        *params = params.with_choice(name, value)?;
        return Ok(());
    }
    let path = resolve(name)?;
    let v = crate::params::units::parse_value(value, path, path.path)?;
    path.set(params, v)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every float leaf of the serde tree, as a dotted path and value.
    fn leaves(v: &toml::Value, prefix: &str, out: &mut Vec<(String, f64)>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let path = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    leaves(v, &path, out);
                }
            }
            toml::Value::Float(x) => out.push((prefix.to_string(), *x)),
            toml::Value::Integer(i) => out.push((prefix.to_string(), *i as f64)),
            _ => {}
        }
    }

    fn tree_of(p: &Params) -> Vec<(String, f64)> {
        let mut out = Vec::new();
        leaves(&toml::Value::try_from(p).unwrap(), "", &mut out);
        out
    }

    #[test]
    fn the_registry_covers_every_float_field_exactly() {
        let mut p = Params::default();
        let mut seen = std::collections::BTreeSet::new();
        // The defaults hold a ramp and a constant; a step exercises the third profile kind.
        for variant in 0..2 {
            if variant == 1 {
                p.inputs.pm_pa = Profile::Step {
                    t_s: 0.2,
                    before: 1.0,
                    after: 2.0,
                };
                p.inputs.current_a = Profile::Ramp {
                    t_start_s: 0.1,
                    t_end_s: 0.2,
                    from: 0.1,
                    to: 0.2,
                };
            }
            for (path, value) in tree_of(&p) {
                let entry = resolve(&path).unwrap_or_else(|e| panic!("{path} has no entry: {e}"));
                assert_eq!(entry.path, path);
                assert_eq!(entry.get(&p).unwrap(), value, "{path}");
                // Writing goes to the same field the serde tree shows.
                let mut q = p.clone();
                entry.set(&mut q, (value * 1.5 + 1.0).round()).unwrap();
                let changed: Vec<_> = tree_of(&q)
                    .into_iter()
                    .zip(tree_of(&p))
                    .filter(|(a, b)| a != b)
                    .collect();
                assert_eq!(changed.len(), 1, "{path}: {changed:?}");
                assert_eq!(changed[0].0.0, path);
                seen.insert(path);
            }
        }
        // ... and nothing more: every entry names a real field of some profile kind.
        for entry in all() {
            assert!(
                seen.contains(entry.path) || entry.path.starts_with("inputs."),
                "{}",
                entry.path
            );
        }
        assert_eq!(all().count(), FIELDS.len() + COUNTS.len() + 16);
        assert!(all().all(|e| !e.unit.is_empty() && e.unit != "?"));
    }

    #[test]
    fn names_resolve_by_unique_suffix_and_errors_help() {
        assert_eq!(resolve("ks").unwrap().path, "valve.ks");
        assert_eq!(resolve("valve.ks").unwrap().path, "valve.ks");
        assert_eq!(resolve("mass").unwrap().path, "vehicle.mass");
        assert_eq!(resolve("pm_pa.to").unwrap().path, "inputs.pm_pa.to");
        assert_eq!(resolve("xwm").unwrap().path, "caliper.xwm");
        // `cd` is the valve's, the outlet's (and part of `cd_aero`, which does not count).
        let e = resolve("cd").unwrap_err().to_string();
        assert!(
            e.contains("ambiguous") && e.contains("valve.cd") && e.contains("outlet.cd"),
            "{e}"
        );
        assert!(!e.contains("cd_aero"), "{e}");
        // A typo suggests the intended name.
        let e = resolve("kss").unwrap_err().to_string();
        assert!(e.contains("no such parameter") && e.contains("valve.ks"), "{e}");
        let e = resolve("vehicle.mas").unwrap_err().to_string();
        assert!(e.contains("vehicle.mass"), "{e}");
        // Counts take whole numbers only.
        let mut p = Params::default();
        let steps = resolve("max_steps").unwrap();
        assert!(steps.is_count());
        steps.set(&mut p, 500.0).unwrap();
        assert_eq!(p.solver.max_steps, 500);
        let e = steps.set(&mut p, 1.5).unwrap_err().to_string();
        assert!(e.contains("solver.max_steps") && e.contains("whole number"), "{e}");
        // A profile field of another kind is a clear error, not a silent no-op.
        let mut p = Params::default();
        let e = resolve("current_a.to")
            .unwrap()
            .set(&mut p, 0.2)
            .unwrap_err()
            .to_string();
        assert!(e.contains("inputs.current_a"), "{e}");
    }

    #[test]
    fn a_short_name_shared_with_the_ecu_means_the_plant() {
        assert_eq!(resolve("ks").unwrap().path, "valve.ks");
        assert_eq!(resolve("ecu.ks").unwrap().path, "ecu.ks");
        assert_eq!(resolve("valve.x0").unwrap().path, "valve.x0");
        let p = Params::default();
        assert_eq!(p.choice_path("magnet").as_deref(), Some("valve.magnet"));
        assert_eq!(p.choice_path("ecu.magnet").as_deref(), Some("ecu.magnet"));
        // Other ambiguities still are.
        assert!(resolve("cd").is_err());
    }
}
