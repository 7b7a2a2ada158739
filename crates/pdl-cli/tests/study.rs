//! `pdl sweep` and `pdl mc` as a user runs them: tables, determinism across `--jobs`, kill -9
//! and Ctrl-C then `--resume`, and bad input.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn pdl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pdl"))
        .args(args)
        .output()
        .expect("pdl runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8(b.to_vec()).unwrap()
}

fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    v.sort();
    v
}

/// `pdl mc` arguments for a 2-thread study of `samples` runs with tolerances `tols`, to `out`.
fn mc_args(samples: &str, tols: &[&str], out: &Path) -> Vec<String> {
    let mut a: Vec<String> = ["mc", "--samples", samples, "--jobs", "2", "--progress", "off", "--out"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    a.push(out.to_str().unwrap().to_string());
    for t in tols {
        a.extend(["--tol".to_string(), t.to_string()]);
    }
    a
}

/// Start `pdl` in the background and return once `file` holds more than `rows` lines (or a
/// minute has passed, or the run finished).
fn start_until_rows(args: &[String], file: &Path, rows: usize) -> std::process::Child {
    let mut child = Command::new(env!("CARGO_BIN_EXE_pdl"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        let lines = std::fs::read(file)
            .map(|b| b.iter().filter(|&&c| c == b'\n').count())
            .unwrap_or(0);
        if lines > rows || t0.elapsed() > Duration::from_secs(60) || child.try_wait().unwrap().is_some() {
            return child;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn sweep_ks_alone_prints_eleven_points_and_the_slope() {
    let o = pdl(&["sweep", "--param", "ks"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    let rows: Vec<&str> = out
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| valve"))
        .collect();
    assert_eq!(rows.len(), 11, "{out}");
    // ±20 % of 340 N/m, the nominal in the middle.
    assert!(
        rows[0].starts_with("| 272 |") && rows[5].starts_with("| 340 |") && rows[10].starts_with("| 408 |"),
        "{out}"
    );
    assert!(out.contains("slope d(dp_final_mpa)/d(valve.ks) = -0.0058"), "{out}");
    // JSON carries the same rows.
    let o = pdl(&[
        "sweep",
        "--param",
        "valve.ks=300,340",
        "--summary",
        "json",
        "--metric",
        "dp_final_mpa",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["rows"].as_array().unwrap().len(), 2);
    assert!(v["rows"][0]["dp_final_mpa"].as_f64().unwrap() > v["rows"][1]["dp_final_mpa"].as_f64().unwrap());
}

#[test]
fn a_grid_over_two_parameters_with_units() {
    let o = pdl(&[
        "sweep",
        "--param",
        "ks=300,380",
        "--param",
        "x0=3mm:3.2mm:3",
        "--metric",
        "dp_lim_static_mpa",
        "--summary",
        "json",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 6);
    assert!((rows[1]["valve.x0"].as_f64().unwrap() - 3.1e-3).abs() < 1e-15);
    assert_eq!(rows[3]["valve.ks"].as_f64().unwrap(), 380.0);
}

#[test]
fn the_same_study_with_any_jobs_writes_byte_identical_files() {
    let dir = tempfile::tempdir().unwrap();
    let mut outputs = Vec::new();
    for jobs in ["1", "2", "4"] {
        let out = dir.path().join(format!("mc{jobs}.csv"));
        let o = pdl(&[
            "mc",
            "--samples",
            "300",
            "--tol",
            "ks=norm:10%",
            "--tol",
            "x0=unif:±0.05mm",
            "--sampling",
            "lhs",
            "--seed",
            "9",
            "--jobs",
            jobs,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        outputs.push((std::fs::read(&out).unwrap(), text(&o.stdout)));
    }
    assert_eq!(outputs[0], outputs[1]);
    assert_eq!(outputs[0], outputs[2]);
    assert_eq!(text(&outputs[0].0).lines().count(), 301);
}

/// Start a study, interrupt it with `signal` once its file holds some rows, resume it and
/// compare with an uninterrupted run.
fn interrupt_and_resume(signal: &str, kill_points: &[usize]) {
    let dir = tempfile::tempdir().unwrap();
    let args = |out: &Path| mc_args("6000", &["ks=norm:10%", "ki=norm:5%"], out);
    let whole = dir.path().join("whole.csv");
    let o = Command::new(env!("CARGO_BIN_EXE_pdl"))
        .args(args(&whole))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let expected = std::fs::read(&whole).unwrap();
    for &rows in kill_points {
        let part = dir.path().join(format!("part{rows}.csv"));
        let mut child = start_until_rows(&args(&part), &part, rows);
        let status = Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(status.success());
        let exit = child.wait().unwrap();
        let partial = std::fs::read(&part).unwrap();
        if exit.success() {
            // It finished before the signal landed: nothing to resume, still identical.
            assert_eq!(partial, expected);
            continue;
        }
        if signal == "-INT" {
            assert_eq!(exit.code(), Some(130), "Ctrl-C exits 130");
        }
        // The signal may land after the last row was written but before the exit: then the
        // file is already whole, and resuming must leave it so.
        assert!(
            partial.len() <= expected.len(),
            "interrupted at {rows}: longer than the whole"
        );
        let o = Command::new(env!("CARGO_BIN_EXE_pdl"))
            .args(args(&part))
            .arg("--resume")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert_eq!(
            std::fs::read(&part).unwrap(),
            expected,
            "resumed from {rows} rows ({signal})"
        );
    }
}

/// `kill -9` just after the header, at two fixed points and at three random ones (the row counts
/// from `PDL_KILL_SEED`, else the clock; the seed is printed, so a failure can be replayed); the
/// moment within a write is random anyway, so torn last lines are exercised too.
#[test]
fn kill_9_part_way_then_resume_gives_the_uninterrupted_file() {
    let seed: u64 = std::env::var("PDL_KILL_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(1, |d| d.as_nanos() as u64)
        });
    println!("PDL_KILL_SEED={seed}");
    let mut x = seed | 1;
    let mut random_rows = || {
        // xorshift64: enough to spread kill points over the first three quarters of the 6 000 rows.
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x % 4_500) as usize + 50
    };
    let points = [10, 1500, 4000, random_rows(), random_rows(), random_rows()];
    interrupt_and_resume("-9", &points);
}

#[test]
fn ctrl_c_keeps_what_was_done_and_resume_finishes_it() {
    interrupt_and_resume("-INT", &[2000]);
}

#[test]
fn bad_study_input_is_a_one_line_error_with_exit_2_and_no_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let o_ = out.to_str().unwrap();
    for (args, needle) in [
        (vec!["sweep", "--param", "kss", "--out", o_], "closest: valve.ks"),
        (
            vec!["sweep", "--param", "cd", "--out", o_],
            "ambiguous; it could be valve.cd, check_valve.cd, outlet.cd",
        ),
        (vec!["sweep", "--param", "ks=1:2", "--out", o_], "FROM:TO:STEPS"),
        (
            vec!["sweep", "--param", "x0=3kg,4kg", "--out", o_],
            "does not fit valve.x0 [m]",
        ),
        (
            vec!["sweep", "--param", "ks", "--metric", "rmse_mpa", "--out", o_],
            "valve runs report dp_final_mpa",
        ),
        (
            vec!["sweep", "--param", "ks", "--scenario", "fig8", "--out", o_],
            "must be one of valve",
        ),
        (
            vec!["sweep", "--param", "ks", "--out", "r.json"],
            "must end in .csv or .parquet",
        ),
        (vec!["mc", "--out", o_], "no tolerances"),
        (
            vec!["mc", "--tol", "ks=norm:5mm", "--out", o_],
            "does not fit valve.ks [N/m]",
        ),
        (vec!["mc", "--tol", "ks=gauss:5%", "--out", o_], "unknown distribution"),
        (
            vec!["mc", "--tol", "ks=norm:5%", "--samples", "0", "--out", o_],
            "at least 1",
        ),
        (
            vec!["mc", "--tol", "ks=norm:5%", "--spec", "rmse in [1,2]", "--out", o_],
            "not a reported metric",
        ),
        (
            vec!["mc", "--tol", "ks=norm:5%", "--jobs", "0", "--out", o_],
            "--jobs = 0: need at least 1",
        ),
    ] {
        let o = pdl(&args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
    }
    assert!(files(dir.path()).is_empty(), "{:?}", files(dir.path()));
    // An existing results file is not clobbered by accident.
    assert!(
        pdl(&["mc", "--tol", "ks=norm:5%", "--samples", "5", "--out", o_])
            .status
            .success()
    );
    let o = pdl(&["mc", "--tol", "ks=norm:5%", "--samples", "5", "--out", o_]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--resume") && text(&o.stderr).contains("--force"));
    // A tolerance file with a typo names the file and the field.
    let tol = dir.path().join("tol.toml");
    std::fs::write(&tol, "[tolerances]\n\"valve.kss\" = \"norm:5%\"\n").unwrap();
    let o = pdl(&["mc", "--tolerances", tol.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("tol.toml") && text(&o.stderr).contains("valve.ks"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn failed_runs_are_rows_with_their_kind_and_the_exit_status_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f.csv");
    let tol = dir.path().join("tol.toml");
    std::fs::write(&tol, "[tolerances]\n\"valve.xm\" = \"norm:±0.5mm\"\n").unwrap();
    let o = pdl(&[
        "mc",
        "--samples",
        "300",
        "--tolerances",
        tol.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("invalid_parameters"));
    assert!(text(&o.stdout).contains("failed:"), "{}", text(&o.stdout));
    let csv = std::fs::read_to_string(&out).unwrap();
    assert_eq!(csv.lines().count(), 301, "every run has its row");
    assert!(
        csv.lines()
            .any(|l| l.contains(",invalid_parameters,") && l.contains("must be > 0 m"))
    );
}

#[test]
fn parquet_output_appears_when_the_study_is_done_and_resumes_like_csv() {
    let dir = tempfile::tempdir().unwrap();
    let args = |out: &Path| mc_args("4000", &["ks=norm:10%", "xm=norm:±0.4mm"], out);
    let whole = dir.path().join("whole.parquet");
    let o = Command::new(env!("CARGO_BIN_EXE_pdl"))
        .args(args(&whole))
        .output()
        .unwrap();
    // Some strokes are negative: those runs fail, are recorded, and the exit status says so.
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let bytes = std::fs::read(&whole).unwrap();
    assert!(bytes.starts_with(b"PAR1") && bytes.ends_with(b"PAR1"));
    assert_eq!(files(dir.path()), ["whole.parquet", "whole.parquet.study.toml"]);
    // Killed part way: the journal holds the rows, no Parquet yet; resumed: the same file.
    let part = dir.path().join("part.parquet");
    let journal = dir.path().join("part.parquet.partial.csv");
    let mut child = start_until_rows(&args(&part), &journal, 500);
    child.kill().unwrap();
    let exit = child.wait().unwrap();
    if !exit.success() && exit.code() != Some(1) {
        assert!(!part.exists() && journal.exists());
        let o = Command::new(env!("CARGO_BIN_EXE_pdl"))
            .args(args(&part))
            .arg("--resume")
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    }
    assert_eq!(std::fs::read(&part).unwrap(), bytes);
    assert!(!journal.exists());
    // Resuming a finished Parquet study is refused, not silently redone.
    let o = Command::new(env!("CARGO_BIN_EXE_pdl"))
        .args(args(&part))
        .arg("--resume")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("complete"), "{}", text(&o.stderr));
}

/// `--no-percentiles`: the same study gives the same file and the same moments and yield,
/// without percentiles; a study too large to summarise exactly runs with it; the options that
/// need every value are refused with exit 2 and no file.
#[test]
fn no_percentiles_keeps_the_moments_and_the_file_and_lifts_the_summary_limit() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = mc_args("400", &["ks=norm:10%", "ki=norm:5%"], &out);
        args.extend(["--summary", "json", "--spec", "dp_final_mpa in [1.1,1.3]"].map(String::from));
        args.extend(extra.iter().map(|s| s.to_string()));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = pdl(&args);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        (std::fs::read(&out).unwrap(), json)
    };
    let (file_all, all) = run("all.csv", &[]);
    let (file_moments, moments) = run("moments.csv", &["--no-percentiles"]);
    assert_eq!(file_all, file_moments, "the rows do not depend on the summary");
    assert_eq!(
        (all["percentiles_kept"].as_bool(), moments["percentiles_kept"].as_bool()),
        (Some(true), Some(false))
    );
    assert_eq!(all["yield"], moments["yield"]);
    assert!(all["yield"]["pass"].as_u64().unwrap() > 0);
    let metrics = |j: &serde_json::Value| j["metrics"].as_array().unwrap().clone();
    for (a, m) in metrics(&all).iter().zip(&metrics(&moments)) {
        for key in ["name", "n", "nan", "mean", "sd", "min", "max"] {
            assert_eq!(a[key], m[key], "{key} of {}", a["name"]);
        }
        assert!(a.get("p50").is_some() && m.get("p50").is_none(), "{m}");
    }
    assert!(moments["convergence"].as_array().unwrap().is_empty());
    // The table says what it left out.
    let out = dir.path().join("t.csv");
    let mut args = mc_args("50", &["ks=norm:10%"], &out);
    args.push("--no-percentiles".into());
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = pdl(&args);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let table = text(&o.stdout);
    assert!(
        table.contains("| metric | n | mean | sd | min | max |") && table.contains("percentiles: not kept"),
        "{table}"
    );
    // Over the summary's limit, refused before any run; with --no-percentiles it starts.
    let big = [
        "mc",
        "--tol",
        "ks=norm:5%",
        "--samples",
        "1000000000000",
        "--jobs",
        "1",
        "--progress",
        "off",
    ];
    let o = pdl(&big);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--no-percentiles"), "{}", text(&o.stderr));
    let mut child = Command::new(env!("CARGO_BIN_EXE_pdl"))
        .args(big)
        .arg("--no-percentiles")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        child.try_wait().unwrap().is_none(),
        "a 10¹² run study with --no-percentiles should be running"
    );
    child.kill().unwrap();
    child.wait().unwrap();
    // What needs every value is refused, with nothing written.
    let o_ = dir.path().join("r.csv");
    let o_ = o_.to_str().unwrap();
    let png = dir.path().join("h.png");
    for (args, needle) in [
        (
            vec![
                "mc",
                "--tol",
                "ks=norm:5%",
                "--no-percentiles",
                "--plot",
                png.to_str().unwrap(),
                "--out",
                o_,
            ],
            "--plot draws histograms",
        ),
        (
            vec![
                "mc",
                "--scenario",
                "table3",
                "--tol",
                "ks=norm:5%",
                "--no-percentiles",
                "--out",
                o_,
            ],
            "made of percentiles",
        ),
        (
            vec![
                "mc",
                "--tol",
                "ks=norm:5%",
                "--no-percentiles",
                "--max-summary-bytes",
                "100",
                "--out",
                o_,
            ],
            "cannot be used with",
        ),
    ] {
        let o = pdl(&args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!Path::new(o_).exists() && !png.exists(), "{args:?}");
    }
}
