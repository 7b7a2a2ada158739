//! Issue 16, item 2: dry friction on the core, Karnopp's stick-slip law as a hybrid automaton
//! (docs/model.md §2.4). A sliding core feels `F_c` against its motion; a core at rest (on the
//! seat, on the open stop or stuck mid-stroke) moves only once the other forces exceed `F_st`.
//! In the static (I, Δp) curve that opens a band around the law: the seated core lifts off
//! `F_st / A_s` above it, and a core closing slowly reseats `F_c / A_s` below it.

mod presets;

use pdl_core::params::{Params, Profile};
use pdl_core::physics::inlet_valve::{SeatGeometry, static_dp_limit_pa};
use pdl_core::solver::DenseOutput;
use pdl_core::solver::Recorder;
use pdl_core::system::HybridSystem;
use pdl_core::system::valve::{Core, V, VW, ValveMode, ValveSystem, X, event};
use pdl_core::valve_run::{ValveRun, simulate};

/// The static-curve procedure: coil at `current_a`, inlet ramped slowly (3.5 MPa over 3 s) so
/// the core follows it quasi-statically, then held.
fn static_curve(base: &Params, current_a: f64, friction_n: f64, stiction_n: f64) -> Params {
    let mut p = base.clone();
    p.inputs.current_a = Profile::Constant { value: current_a };
    p.inputs.pm_pa = Profile::Ramp {
        t_start_s: 0.1,
        t_end_s: 3.1,
        from: 0.0,
        to: 3.5e6,
    };
    p.inputs.t_end_s = 3.5;
    (p.valve.friction_n, p.valve.stiction_n) = (friction_n, stiction_n);
    p
}

/// Records the Δp of the first lift-off from the seat and checks the stick-slip invariants at
/// every step and event: a stuck core does not move, static friction holds it only within
/// `±F_st`, and it breaks away only beyond.
struct StickSlip<'a> {
    sys: &'a ValveSystem,
    stiction_n: f64,
    lift_off_dp_pa: Option<f64>,
    sticks: usize,
    breakaways: usize,
    stuck_steps: usize,
    x_m: f64,
}

impl<'a> StickSlip<'a> {
    fn new(sys: &'a ValveSystem, p: &Params) -> Self {
        StickSlip {
            sys,
            stiction_n: p.valve.stiction_n,
            lift_off_dp_pa: None,
            sticks: 0,
            breakaways: 0,
            stuck_steps: 0,
            x_m: p.valve.xm,
        }
    }

    /// The force, friction aside, on the core at rest where `y` has it (N).
    fn held_n(&self, t: f64, y: &pdl_core::system::Vector<4>, mode: &ValveMode) -> f64 {
        let stuck = ValveMode {
            core: Core::Stuck,
            ..*mode
        };
        -self.sys.friction_force_n(t, y, &stuck)
    }
}

impl Recorder<4, ValveMode> for StickSlip<'_> {
    fn on_step(&mut self, mode: &ValveMode, dense: &dyn DenseOutput<4>) {
        if mode.core == Core::Stuck {
            let (y0, y1) = (dense.eval(dense.t0()), dense.eval(dense.t1()));
            // Its rows of f are exactly 0; the integrators' arithmetic may move x by an ulp.
            assert!(
                (y1[X] - y0[X]).abs() <= 1e-12 * self.x_m && y1[V].abs() <= 1e-12,
                "a stuck core moved: {y0:?} → {y1:?}"
            );
            self.stuck_steps += 1;
        }
    }

    fn on_event(
        &mut self,
        t: f64,
        kind: usize,
        before: &pdl_core::system::Vector<4>,
        after: &pdl_core::system::Vector<4>,
        mode: &ValveMode,
    ) {
        match kind {
            event::LIFT_OFF if self.lift_off_dp_pa.is_none() => {
                self.lift_off_dp_pa = Some(self.sys.pm_pa(t) - self.sys.pw_pa(after[VW], mode.segment));
            }
            event::CORE_STICKS => {
                self.sticks += 1;
                let held = self.held_n(t, after, mode);
                assert!(held.abs() <= self.stiction_n, "stuck at t = {t} with {held} N");
                assert_eq!(after[X], before[X]);
            }
            event::BREAKAWAY => {
                self.breakaways += 1;
                let f = self.held_n(t, after, mode);
                // Located to the event tolerance: just past F_st, never well inside it.
                assert!(f.abs() >= self.stiction_n * (1.0 - 1e-6), "broke away at {f} N");
                assert_eq!(f > 0.0, mode.slide == pdl_core::system::valve::Slide::Opening);
            }
            _ => {}
        }
    }
}

fn run_checked(p: &Params) -> (ValveRun, Option<f64>, usize, usize, usize) {
    let sys = ValveSystem::new(p);
    let mut rec = StickSlip::new(&sys, p);
    let run = simulate(p, &mut rec).expect("run finishes");
    (run, rec.lift_off_dp_pa, rec.sticks, rec.breakaways, rec.stuck_steps)
}

fn pressure_area_m2(p: &Params) -> f64 {
    SeatGeometry::new(&p.valve).pressure_area_m2
}

#[test]
fn dry_friction_opens_a_band_of_fc_over_as_around_the_static_law() {
    // F_st = F_c = 10 mN, 17.0 kPa over A_s: the flat valve, which throttles, follows the slow
    // ramp quasi-statically, so the static curve's two branches are the law ± F_c / A_s.
    let base = presets::flat_valve();
    let f = 0.01;
    let band_pa = f / pressure_area_m2(&base);
    assert!((band_pa - 17.02e3).abs() < 10.0, "{band_pa}");
    for current_a in [0.13, 0.16, 0.19] {
        let law = static_dp_limit_pa(&base.valve, current_a);
        let (dry, lift, sticks, breakaways, stuck_steps) = run_checked(&static_curve(&base, current_a, f, f));
        let (smooth, lift0, ..) = run_checked(&static_curve(&base, current_a, 0.0, 0.0));
        // Opening (seated, no flow, so the balance is exact): the law without friction, F_st / A_s
        // above it with.
        let (lift, lift0) = (lift.expect("lifts off"), lift0.expect("lifts off"));
        assert!(
            (lift0 - law).abs() < 50.0,
            "{current_a} A: lift-off {lift0} vs law {law}"
        );
        assert!(
            (lift - law - band_pa).abs() < 50.0,
            "{current_a} A: lift-off {lift} vs {}",
            law + band_pa
        );
        // Closing slowly, friction helps the flow hold the core open: it reseats F_c / A_s lower.
        let shift = dry.kpis.dp_final_pa - smooth.kpis.dp_final_pa;
        assert!(
            (shift + band_pa).abs() < 0.03 * band_pa,
            "{current_a} A: final Δp moved {shift} Pa"
        );
        // The throttling core sticks and slips on its way (and never moves while stuck).
        assert!(
            sticks >= 3 && breakaways >= 2 && stuck_steps > 0,
            "{sticks} / {breakaways} / {stuck_steps}"
        );
        assert_eq!(dry.kpis.final_mode, Core::Seated);
        assert!(dry.kpis.volume_error_rel < 1e-9);
    }
}

#[test]
fn static_friction_beyond_sliding_friction_widens_the_opening_branch_only() {
    // F_st = 1.5 F_c on the default (modulating) valve: the lift-off moves up by F_st / A_s, and
    // the final Δp ends below the frictionless run's, by at most F_st / A_s.
    let base = Params::default();
    let (fc, fs) = (0.01, 0.015);
    let a_s = pressure_area_m2(&base);
    for current_a in [0.13, 0.16, 0.19] {
        let law = static_dp_limit_pa(&base.valve, current_a);
        let (dry, lift, sticks, ..) = run_checked(&static_curve(&base, current_a, fc, fs));
        let (smooth, ..) = run_checked(&static_curve(&base, current_a, 0.0, 0.0));
        let lift = lift.expect("lifts off");
        assert!((lift - law - fs / a_s).abs() < 50.0, "{current_a} A: lift-off {lift}");
        let shift = smooth.kpis.dp_final_pa - dry.kpis.dp_final_pa;
        assert!(
            shift > 0.0 && shift < 1.05 * fs / a_s,
            "{current_a} A: final Δp lower by {shift} Pa"
        );
        assert!(sticks > 0);
    }
}

#[test]
fn friction_dissipates_so_the_modulation_slows_and_the_core_opens_fewer_times() {
    // The fig7 3.5 MPa case: more friction, fewer openings and a longer period.
    let case = |f: f64| {
        let mut p = pdl_core::scenario::ValveScenario::Fig7.cases(&Params::default())[2]
            .params
            .clone();
        (p.valve.friction_n, p.valve.stiction_n) = (f, 1.5 * f);
        run_checked(&p).0.kpis
    };
    let (k0, k1, k2) = (case(0.0), case(0.01), case(0.02));
    assert!(
        k0.openings > k1.openings && k1.openings > k2.openings,
        "{} {} {}",
        k0.openings,
        k1.openings,
        k2.openings
    );
    assert!(k0.modulation_period_s < k1.modulation_period_s && k1.modulation_period_s < k2.modulation_period_s);
}

#[test]
fn stick_slip_converges_with_the_tolerance_and_agrees_across_methods() {
    use pdl_core::params::Method;
    let kinds = <ValveSystem as HybridSystem<4>>::EVENT_KINDS;
    let sticks = |r: &ValveRun| r.stats.events[kinds.iter().position(|k| *k == "core_sticks").unwrap()];
    let mut p = static_curve(&presets::flat_valve(), 0.16, 0.01, 0.015);
    (p.solver.rtol, p.solver.atol) = (1e-10, 1e-10);
    let (reference, ..) = run_checked(&p);
    for method in [Method::Rodas4, Method::Dp5, Method::Tsit5, Method::Rosenbrock23] {
        p.solver.method = method;
        (p.solver.rtol, p.solver.atol) = (1e-7, 1e-7);
        let (r, ..) = run_checked(&p);
        // Δp is 1.59 MPa: the runs agree to 3e-7 of it (0.5 Pa).
        let err = (r.kpis.dp_final_pa - reference.kpis.dp_final_pa).abs();
        assert!(err < 0.5, "{method:?}: final Δp off by {err} Pa");
        assert_eq!(sticks(&r), sticks(&reference), "{method:?}");
    }
}
