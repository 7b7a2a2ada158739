//! The `pdl` binary as a user runs it: outputs, formats, and bad input.

use std::path::Path;
use std::process::{Command, Output};

fn pdl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pdl"))
        .args(args)
        .output()
        .expect("pdl runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

fn json(args: &[&str]) -> serde_json::Value {
    let mut all = args.to_vec();
    all.extend(["--summary", "json"]);
    let o = pdl(&all);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(&stdout(&o)).unwrap()
}

/// Files in `dir`, to check that a failed run left nothing behind (not even a temporary file).
fn entries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect()
}

#[test]
fn default_run_prints_a_summary_with_the_limited_dp() {
    let o = pdl(&["valve"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("dp_final_mpa"), "{text}");
    let v = json(&["valve"]);
    for key in [
        "dp_final_mpa",
        "pw_final_mpa",
        "dp_lim_static_mpa",
        "settle_time_s",
        "openings",
        "steps",
        "rejected",
        "rhs_evals",
        "jac_evals",
        "events",
        "wall_s",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    let dp = v["dp_final_mpa"].as_f64().unwrap();
    assert!((dp - 1.17).abs() < 0.06, "{dp}");
    assert!(v["wall_s"].as_f64().unwrap() < 1.0);
}

#[test]
fn flags_change_the_run_as_the_static_law_says() {
    let v = json(&["valve", "--current-ma", "190", "--pm-mpa", "3.0"]);
    let static_dp = v["dp_lim_static_mpa"].as_f64().unwrap();
    assert!((static_dp - 2.29).abs() < 0.01, "{static_dp}");
    assert!((v["pw_final_mpa"].as_f64().unwrap() - 0.7).abs() < 0.1);
    let short = json(&["valve", "--t-end-s", "0.3"]);
    assert!(
        (short["pm_final_mpa"].as_f64().unwrap() - 1.4).abs() < 1e-9,
        "pm on the ramp at 0.3 s"
    );
    let r23 = json(&["valve", "--method", "rosenbrock23", "--rtol", "1e-5"]);
    assert_eq!(r23["method"], "rosenbrock23");
    let rodas4 = json(&["valve"]);
    assert_eq!(rodas4["method"], "rodas4");
    // Another method, another tolerance, the same run: 1.1588 against 1.1568 MPa.
    let (a, b) = (
        r23["dp_final_mpa"].as_f64().unwrap(),
        rodas4["dp_final_mpa"].as_f64().unwrap(),
    );
    assert!((a / b - 1.0).abs() < 3e-3, "{a} vs {b}");
    assert_eq!(r23["openings"], rodas4["openings"]);
}

#[test]
fn csv_has_the_documented_columns_grid_rows_and_event_rows() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.csv");
    let v = json(&["valve", "--out", out.to_str().unwrap(), "--dt-out-s", "1e-3"]);
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t_s,x_mm,v_mm_s,pm_mpa,pw_mpa,dp_mpa,q_cm3_s,i_ma,f_magnet_n,f_spring_n,f_hydraulic_n,f_friction_n,mode"
    );
    let rows: Vec<Vec<String>> = lines.map(|l| l.split(',').map(String::from).collect()).collect();
    let events: u64 = v["events"]
        .as_object()
        .unwrap()
        .values()
        .map(|n| n.as_u64().unwrap())
        .sum();
    assert_eq!(
        rows.len() as u64,
        1501 + events,
        "1.5 s at 1 ms, plus one row per event"
    );
    let mut last_t = -1.0;
    for r in &rows {
        assert_eq!(r.len(), 13);
        // A seated core is held: the magnet's closing force at least balances the spring and
        // the pressure (the forces' signs as eq 14 has them); no friction by default.
        assert_eq!(r[11], "0");
        if r[12] == "seated" {
            let f = |k: usize| r[k].parse::<f64>().unwrap();
            assert!(-f(8) + f(9) + f(10) <= 1e-9, "seated with a net opening force: {r:?}");
            assert!(f(8) > 0.0 && f(9) > 0.0, "{r:?}");
        }
        let t: f64 = r[0].parse().unwrap();
        assert!(t >= last_t, "time runs forward");
        last_t = t;
        let x: f64 = r[1].parse().unwrap();
        assert!((-1e-6..=0.3 + 1e-6).contains(&x), "x_mm {x}");
        let (pm, pw, dp): (f64, f64, f64) = (r[3].parse().unwrap(), r[4].parse().unwrap(), r[5].parse().unwrap());
        assert!((pm - pw - dp).abs() < 1e-9);
        assert!(["seated", "free", "full_open"].contains(&r[12].as_str()));
    }
    // Between t = 0.7 s and the end the valve holds: seated, no flow, pw constant.
    let late: Vec<&Vec<String>> = rows.iter().filter(|r| r[0].parse::<f64>().unwrap() > 0.7).collect();
    assert!(
        late.iter()
            .all(|r| r[12] == "seated" && r[6].parse::<f64>().unwrap() == 0.0)
    );
}

#[test]
fn scenarios_print_a_row_per_case() {
    let o = pdl(&["valve", "--scenario", "fig7"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert_eq!(text.lines().count(), 5, "{text}");
    let v = json(&["valve", "--scenario", "fig9"]);
    let cases = v.as_array().unwrap();
    assert_eq!(cases.len(), 4);
    let pw: Vec<f64> = cases.iter().map(|c| c["pw_final_mpa"].as_f64().unwrap()).collect();
    assert!((pw[0] - 2.1).abs() < 0.1 && (pw[3] - 0.7).abs() < 0.1, "{pw:?}");
    // A scenario fixes the inputs, so an input flag alongside is a usage error.
    let o = pdl(&["valve", "--scenario", "fig7", "--pm-mpa", "2"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn params_prints_a_complete_file_that_reproduces_the_default_run() {
    let o = pdl(&["params"]);
    assert!(o.status.success());
    let text = stdout(&o);
    for section in ["[valve]", "[fluid]", "[caliper]", "[inputs", "[solver]"] {
        assert!(text.contains(section), "{section} missing");
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("defaults.toml");
    std::fs::write(&file, &text).unwrap();
    let mut a = json(&["valve"]);
    let mut b = json(&["valve", "--params", file.to_str().unwrap()]);
    a.as_object_mut().unwrap().remove("wall_s");
    b.as_object_mut().unwrap().remove("wall_s");
    assert_eq!(a, b);
}

/// Run `args` expecting a bad-input failure: exit 2, one line on stderr containing `needle`,
/// nothing on stdout, and no file created in `dir`.
fn rejects(dir: &Path, args: &[&str], needle: &str) {
    let before = entries(dir);
    let o = pdl(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: one line, got {err}");
    assert!(err.contains(needle), "{args:?}: {err} should mention {needle}");
    assert!(stdout(&o).is_empty(), "{args:?}");
    assert_eq!(entries(dir), before, "{args:?} left files behind");
}

#[test]
fn bad_input_is_a_one_line_error_with_exit_2_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("out.csv");
    let out_s = out.to_str().unwrap();
    let write = |name: &str, text: &str| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let malformed = write("malformed.toml", "[valve\nks = 1");
    let unknown = write("unknown.toml", "[valve]\nkss = 400.0\n");
    let negative = write("negative.toml", "[valve]\nm = -2.1e-3\n");
    let nan = write("nan.toml", "[fluid]\nrho = nan\n");
    let zero_stroke = write("stroke.toml", "[valve]\nxm = 0.0\n");
    let wrong_type = write("type.toml", "[valve]\nks = \"stiff\"\n");
    rejects(d, &["valve", "--params", &malformed, "--out", out_s], "malformed.toml");
    rejects(d, &["valve", "--params", &unknown, "--out", out_s], "kss");
    rejects(d, &["valve", "--params", &negative, "--out", out_s], "valve.m");
    rejects(d, &["valve", "--params", &nan, "--out", out_s], "fluid.rho");
    rejects(d, &["valve", "--params", &zero_stroke, "--out", out_s], "valve.xm");
    rejects(d, &["valve", "--params", &wrong_type, "--out", out_s], "ks");
    rejects(
        d,
        &[
            "valve",
            "--params",
            d.join("missing.toml").to_str().unwrap(),
            "--out",
            out_s,
        ],
        "missing.toml",
    );
    rejects(
        d,
        &["valve", "--params", d.to_str().unwrap(), "--out", out_s],
        "--params",
    );
    rejects(d, &["valve", "--t-end-s", "0", "--out", out_s], "--t-end-s");
    rejects(d, &["valve", "--pm-mpa", "-1", "--out", out_s], "--pm-mpa");
    rejects(d, &["valve", "--current-ma", "nan", "--out", out_s], "--current-ma");
    rejects(d, &["valve", "--rtol", "0", "--out", out_s], "--rtol");
    rejects(d, &["valve", "--method", "euler", "--out", out_s], "rodas4");
    rejects(d, &["valve", "--dt-out-s", "0", "--out", out_s], "--dt-out-s");
    rejects(
        d,
        &["valve", "--out", d.join("no/such/dir/out.csv").to_str().unwrap()],
        "--out",
    );
    rejects(d, &["valve", "--out", d.to_str().unwrap()], "directory");
}

#[test]
fn hil_runs_a_scenario_and_writes_its_trace() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("mild.csv");
    let v = json(&[
        "hil",
        "--scenario",
        "mild",
        "--controller",
        "pdl",
        "--out",
        out.to_str().unwrap(),
    ]);
    for key in [
        "rmse_mpa",
        "mean_decel_mps2",
        "mfdd_mps2",
        "stop_distance_m",
        "energy_recovered_wh",
        "regen_share",
        "pw_estimate_rmse_mpa",
        "steps",
        "wall_s",
    ] {
        assert!(v.get(key).is_some_and(|x| !x.is_null()), "missing {key} in {v}");
    }
    assert_eq!(v["stopped"], true);
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    for col in [
        "t_s",
        "v_kmh",
        "pm_mpa",
        "pw_mpa",
        "p_regen_mpa",
        "p_equiv_mpa",
        "i_ma",
        "t_motor_nm",
        "soc",
        "decel_mps2",
    ] {
        assert!(
            header.split(',').any(|c| c == col),
            "column {col} missing from {header}"
        );
    }
    // One row per ECU sample (1 kHz) until the car stops, plus the stop.
    let rows = lines.count() as f64;
    let expected = (1.0 + v["stop_time_s"].as_f64().unwrap()) * 1000.0;
    assert!((rows - expected).abs() < 3.0, "{rows} rows vs {expected}");
}

#[test]
fn hil_pedal_file_and_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = d.join("pedal.csv");
    std::fs::write(&good, "t_s,pm_mpa\n0.5,0\n1.5,2.0\n").unwrap();
    let v = json(&["hil", "--scenario", good.to_str().unwrap()]);
    assert_eq!(v["stopped"], true);
    let write = |name: &str, text: &str| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let bad_row = write("bad.csv", "t_s,pm_mpa\n0.5,0\n1.0,abc\n");
    let bad_header = write("header.csv", "time,pressure\n0,0\n");
    let negative_speed = write("speed.toml", "[vehicle]\nv0_kmh = -10.0\n");
    let negative_mass = write("mass.toml", "[vehicle]\nmass = -1250.0\n");
    let out = d.join("out.csv");
    let out_s = out.to_str().unwrap();
    rejects(d, &["hil", "--scenario", "gentle", "--out", out_s], "gentle");
    rejects(d, &["hil", "--scenario", &bad_row, "--out", out_s], "line 3");
    rejects(d, &["hil", "--scenario", &bad_header, "--out", out_s], "header");
    rejects(
        d,
        &["hil", "--params", &negative_speed, "--out", out_s],
        "vehicle.v0_kmh",
    );
    rejects(d, &["hil", "--params", &negative_mass, "--out", out_s], "vehicle.mass");
}

#[test]
fn compare_prints_table3_beside_the_paper() {
    let o = pdl(&["compare"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert_eq!(
        text.lines()
            .filter(|l| l.starts_with("| mild") || l.starts_with("| medium") || l.starts_with("| dynamic"))
            .count(),
        6,
        "{text}"
    );
    let o = pdl(&["compare", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    for row in v.as_array().unwrap() {
        let (pdl, pwm) = (
            row["pdl"]["rmse_mpa"].as_f64().unwrap(),
            row["pwm"]["rmse_mpa"].as_f64().unwrap(),
        );
        assert_eq!(row["improvement"].as_f64().unwrap(), 1.0 - pdl / pwm, "{row}");
        // docs/model.md §10.3: with the current-regulated driver PDL wins the medium and dynamic
        // scenarios; the tuned PWM wins mild.
        assert_eq!(pdl < pwm, row["scenario"] != "mild", "{row}");
    }
}

#[test]
fn compare_over_tolerances_prints_the_spread_of_every_arm_and_keeps_every_unit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("units.csv");
    let args = [
        "compare",
        "--tol",
        "valve.ki=norm:5%",
        "--samples",
        "2",
        "--progress",
        "off",
    ];
    let o = pdl(&[&args[..], &["--out", out.to_str().unwrap()]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    // Three scenarios, two controllers, two ECUs.
    let rows: Vec<&str> = text
        .lines()
        .filter(|l| l.contains("| nominal |") || l.contains("| end-of-line |"))
        .collect();
    assert_eq!(rows.len(), 12, "{text}");
    assert!(
        text.contains("2 units: 2 ok") && text.contains("valve.ki=norm:5%"),
        "{text}"
    );
    // One row per unit, the table3 KPIs as columns.
    let csv = std::fs::read_to_string(&out).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(csv.lines().next().unwrap().contains("mild_pdl_eol_rmse_mpa"), "{csv}");
    // JSON: the same rows, machine-readable, and the nominal unit's PDL error is Table 3's.
    let o = pdl(&[&args[..], &["--json"]].concat());
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let rows = v["robustness"].as_array().unwrap();
    assert_eq!(rows.len(), 12);
    let mild_pdl = rows
        .iter()
        .find(|r| r["scenario"] == "mild" && r["controller"] == "pdl" && r["ecu"] == "nominal")
        .unwrap();
    let table3 = serde_json::from_str::<serde_json::Value>(&stdout(&pdl(&["compare", "--json"]))).unwrap();
    assert_eq!(
        mild_pdl["rmse_mpa"]["nominal"], table3[0]["pdl"]["rmse_mpa"],
        "{mild_pdl}"
    );
}

#[test]
fn hil_plot_writes_a_png_and_rejects_other_extensions() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("mild.png");
    let o = pdl(&["hil", "--scenario", "mild", "--plot", png.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert!(bytes.len() > 50_000, "a real picture, {} bytes", bytes.len());
    rejects(
        dir.path(),
        &["hil", "--plot", dir.path().join("x.jpg").to_str().unwrap()],
        ".png",
    );
}

#[test]
fn tune_pwm_ranks_the_grid_and_the_default_gains_come_out_on_top() {
    // A small grid around the defaults, judged at the default regulator time constants: the
    // tuned defaults must win against their neighbours (K_i 768 is better at the nominal τ, and
    // worse at 1 ms).
    let o = pdl(&[
        "tune-pwm",
        "--hz",
        "500",
        "--kp",
        "6",
        "--ki",
        "512,768",
        "--deadband-kpa",
        "0",
        "--hold-band-kpa",
        "2",
        "--top",
        "4",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let first = text.lines().nth(2).expect("a ranked row");
    assert!(first.starts_with("| 1 | 500 | 6 | 512 | 0 | 2 |"), "{text}");
    // Two settings ranked, and the line naming the time constants.
    assert_eq!(text.lines().count(), 2 + 2 + 1, "{text}");
}

/// `pdl valve --out` traces of a perturbed valve, and `pdl fit --traces` on them (issue 17).
fn perturbed_traces(dir: &Path) -> String {
    let plant = [
        "--set",
        "valve.ki=12.624",
        "--set",
        "valve.x0=3.15mm",
        "--dt-out-s",
        "1e-3",
    ];
    let mut files = Vec::new();
    for (name, pm, ma) in [("a.csv", "3.5", "140"), ("b.csv", "3", "190")] {
        let out = dir.join(name);
        let mut args = vec![
            "valve",
            "--pm-mpa",
            pm,
            "--current-ma",
            ma,
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(plant);
        let o = pdl(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        files.push(out.display().to_string());
    }
    files.join(",")
}

/// `pdl fit --traces TRACES --fit valve.ki,valve.x0 --out OUT` and `extra`.
fn fit_ki_x0(traces: &str, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "fit",
        "--traces",
        traces,
        "--fit",
        "valve.ki,valve.x0",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    pdl(&args)
}

#[test]
fn fit_traces_recovers_a_perturbed_valve_from_its_own_trajectories_and_writes_a_parameter_file() {
    let dir = tempfile::tempdir().unwrap();
    let traces = perturbed_traces(dir.path());
    let out = dir.path().join("fitted.toml");
    let plot = dir.path().join("fit.png");
    let o = fit_ki_x0(&traces, &out, &["--plot", plot.to_str().unwrap(), "--jobs", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("| valve.ki |") && text.contains("correlation:"), "{text}");
    let fitted = pdl_core::Params::from_toml_str(&std::fs::read_to_string(&out).unwrap(), "fitted.toml").unwrap();
    assert!((fitted.valve.ki / 12.624 - 1.0).abs() < 1e-4, "{}", fitted.valve.ki);
    assert!((fitted.valve.x0 / 3.15e-3 - 1.0).abs() < 1e-4, "{}", fitted.valve.x0);
    assert!(std::fs::metadata(&plot).unwrap().len() > 10_000);
    // The fitted file drives the valve it describes: `--params` reads it back.
    let o = pdl(&["valve", "--params", out.to_str().unwrap(), "--summary", "json"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_fit_that_does_not_converge_exits_1_and_still_writes_its_best_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let traces = perturbed_traces(dir.path());
    let out = dir.path().join("fitted.toml");
    let o = fit_ki_x0(&traces, &out, &["--max-evaluations", "3"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("did not converge (stopped: the evaluation budget ran out)"),
        "{}",
        stderr(&o)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("NOT converged"), "{text}");
    let best = pdl_core::Params::from_toml_str(&text, "fitted.toml").unwrap();
    assert!(best.valve.ki != pdl_core::Params::default().valve.ki);
}

/// `pdl --version` names the version and how this binary runs a study's lanes on this CPU, the
/// core's own report; `-V` stays one line.
#[test]
fn version_reports_the_vector_unit_studies_run_on() {
    let o = pdl(&["--version"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let report = pdl_core::batch::scenario::StudySimd::detect();
    assert_eq!(
        out.lines().collect::<Vec<_>>(),
        [format!("pdl {}", env!("CARGO_PKG_VERSION")), format!("simd: {report}")]
    );
    assert!(
        out.contains(&format!("side by side on {}", report.used.name())),
        "{out}"
    );
    let short = pdl(&["-V"]);
    assert_eq!(stdout(&short).lines().count(), 1, "{}", stdout(&short));
}
