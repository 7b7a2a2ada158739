//! Issue 15: thin surfaces over one vocabulary. The CLI's JSON, table and CSV take every name
//! from the core's tables; `tune-pwm` is a loop over the batch engine (progress, exit status);
//! sweep slopes only where a slope means something; `--progress bar` reports into a log too.

use std::process::{Command, Output};

fn pdl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pdl"))
        .args(args)
        .output()
        .expect("pdl runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn json(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", text(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn every_summary_key_is_explained_in_the_table() {
    for (args, first) in [
        (&["valve"][..], "pm_plateau_mpa"),
        (&["braking", "--scenario", "mild"][..], "scenario"),
    ] {
        let table = pdl(args);
        assert!(table.status.success(), "{}", text(&table.stderr));
        let table = text(&table.stdout);
        let mut js = args.to_vec();
        js.extend(["--summary", "json"]);
        let j = json(&pdl(&js));
        let keys: Vec<&String> = j.as_object().unwrap().keys().collect();
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(keys.len(), lines.len(), "{table}");
        assert_eq!(keys[0], first);
        for (k, line) in keys.iter().zip(&lines) {
            // `key value unit meaning`: the same keys in the same order, each with a meaning.
            let mut cells = line.split_whitespace();
            assert_eq!(cells.next(), Some(k.as_str()), "{line}");
            assert!(line.split_whitespace().count() >= 4, "no unit or meaning: {line}");
        }
    }
    // The braking run's times say their origin.
    let t = text(&pdl(&["braking"]).stdout);
    let stop = t.lines().find(|l| l.starts_with("stop_time_s")).unwrap();
    assert!(stop.contains("from the pedal"), "{stop}");
    let regen = t.lines().find(|l| l.starts_with("regen_end_s")).unwrap();
    assert!(regen.contains("from t = 0"), "{regen}");
}

#[test]
fn csv_headers_are_the_core_columns() {
    let dir = tempfile::tempdir().unwrap();
    let v = dir.path().join("v.csv");
    let b = dir.path().join("b.csv");
    assert!(pdl(&["valve", "--out", v.to_str().unwrap()]).status.success());
    assert!(pdl(&["braking", "--out", b.to_str().unwrap()]).status.success());
    let head = |p: &std::path::Path| std::fs::read_to_string(p).unwrap().lines().next().unwrap().to_string();
    let names = |c: &[pdl_core::metrics::keys::Column]| c.iter().map(|c| c.name).collect::<Vec<_>>().join(",");
    assert_eq!(head(&v), names(&pdl_core::trace::VALVE_COLUMNS));
    assert_eq!(head(&b), names(&pdl_core::trace::BRAKING_COLUMNS));
}

#[test]
fn sweep_slopes_only_where_they_mean_something_and_the_heading_restates_the_case() {
    // The flat valve, whose final Δp sits on the law; the modulating default re-seats 1-2.5 %
    // below it by an amount that itself depends on k_s (its slope is 9 % off the law's).
    let flat = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/valve_flat.toml");
    let out = pdl(&[
        "sweep",
        "--param",
        "ks",
        "--values",
        "320,340,360",
        "--scenario",
        "fig7",
        "--params",
        flat,
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let t = text(&out.stdout);
    assert!(
        t.starts_with("scenario fig7 (valve at 140 mA, inlet to 3.5 MPa), 3 runs"),
        "{t}"
    );
    // The simulated Δp follows the static law, whose slope in k_s is −(x_0 + x_m)/A_s
    // (eq 12), computed here from the parameters, not copied from a run.
    let p = pdl_core::Params::default();
    let geometry = pdl_core::physics::inlet_valve::SeatGeometry::new(&p.valve);
    let law = -(p.valve.x0 + p.valve.xm) / geometry.pressure_area_m2 * 1e-6;
    let line = t
        .lines()
        .find(|l| l.starts_with("slope d(dp_final_mpa)/d(valve.ks) = "))
        .expect(&t);
    let slope: f64 = line
        .split(" = ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((slope / law - 1.0).abs() < 0.02, "{slope} vs the law's {law}");
    assert!(!t.contains("slope d(openings)"), "{t}");
    assert!(!t.contains("slope d(settle_time_s)"), "{t}");
    let j = json(&pdl(&[
        "sweep",
        "--param",
        "ks",
        "--values",
        "320,340",
        "--scenario",
        "fig7",
        "--summary",
        "json",
    ]));
    let slopes: Vec<&str> = j["slopes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["metric"].as_str().unwrap())
        .collect();
    assert_eq!(slopes, ["dp_final_mpa", "dp_lim_static_mpa", "overshoot_mpa"]);
}

/// The default setting of the tuned baseline, as one grid point.
const ONE_SETTING: [&str; 12] = [
    "--hz",
    "500",
    "--kp",
    "6",
    "--ki",
    "512",
    "--deadband-kpa",
    "0",
    "--hold-band-kpa",
    "2",
    "--tau-ms",
    "0.5",
];

#[test]
fn tune_pwm_runs_on_the_batch_engine_with_progress_and_the_same_numbers() {
    let mut args = vec!["tune-pwm", "--progress", "bar", "--jobs", "1"];
    args.extend(ONE_SETTING);
    let out = pdl(&args);
    assert!(out.status.success(), "{}", text(&out.stderr));
    // Progress into a log (stderr is a pipe here): text lines, the last one complete.
    let err = text(&out.stderr);
    assert!(err.lines().any(|l| l.starts_with("progress: 3/3 (100.0 %)")), "{err}");
    // The ranked setting's mild RMSE is that of `pdl braking` with the same (default) gains.
    let row = text(&out.stdout).lines().nth(2).unwrap().to_string();
    let mild: f64 = row.split('|').nth(7).unwrap().trim().parse().unwrap();
    let run = json(&pdl(&["braking", "--controller", "pwm", "--summary", "json"]));
    let rmse = run["rmse_mpa"].as_f64().unwrap();
    assert_eq!(format!("{mild:.4e}"), format!("{rmse:.4e}"), "{row}");
    // And the thread count changes nothing.
    let mut two = vec!["tune-pwm", "--progress", "off", "--jobs", "2"];
    two.extend(ONE_SETTING);
    assert_eq!(text(&pdl(&two).stdout), text(&out.stdout));
}

#[test]
fn a_setting_the_solver_cannot_run_is_a_simulation_failure_not_bad_input() {
    let mut args = vec!["tune-pwm", "--progress", "off", "--set", "solver.max_steps=50"];
    args.extend(ONE_SETTING);
    let out = pdl(&args);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(err.contains("mild: 500 Hz") && err.contains("steps"), "{err}");
}

#[test]
fn a_choice_field_resolves_by_its_suffix_as_numbers_do() {
    let by_suffix = json(&pdl(&["valve", "--set", "contact=penalty", "--summary", "json"]));
    let by_path = json(&pdl(&["valve", "--set", "valve.contact=penalty", "--summary", "json"]));
    assert_eq!(by_suffix["dp_final_mpa"], by_path["dp_final_mpa"]);
    assert_ne!(by_suffix["steps"], json(&pdl(&["valve", "--summary", "json"]))["steps"]);
    // `method` is a unique suffix too (solver.method); a wrong option names the field.
    let bad = pdl(&["valve", "--set", "method=euler"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(text(&bad.stderr).contains("solver.method"), "{}", text(&bad.stderr));
}
