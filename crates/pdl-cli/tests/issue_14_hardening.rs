//! Issue 14: the defects an independent attack found, each reproduced as it was reported and
//! checked to give the intended behaviour (docs/reliability.md, "Signals", "Resources",
//! "Resume").

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn pdl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pdl"))
}

fn pdl_in(dir: &Path, args: &str) -> Output {
    pdl()
        .current_dir(dir)
        .args(args.split_whitespace())
        .output()
        .expect("pdl runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    v.sort();
    v
}

/// Wait for `child` at most `limit`; kill it and fail if it is still running then.
fn wait_within(child: &mut Child, limit: Duration, what: &str) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("{what}: still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Start `pdl ARGS` in `dir`, stderr captured, stdout as given.
fn start(dir: &Path, args: &str, stdout: Stdio) -> Child {
    pdl()
        .current_dir(dir)
        .args(args.split_whitespace())
        .stdout(stdout)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Wait at most `limit` for `child` ([`wait_within`]), then its exit status and stderr.
fn finish(child: &mut Child, limit: Duration, what: &str) -> (std::process::ExitStatus, String) {
    let status = wait_within(child, limit, what);
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    (status, err)
}

fn send(child: &Child, signal: &str) {
    let ok = Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -{signal}");
}

/// A parameter file that makes one valve run take about 4 s per simulated second (h ≤ 0.1 µs).
const SLOW: &str = "[solver]\nh_max_s = 1e-7\nh_min_s = 1e-12\nmax_steps = 1000000000\n";

/// Item 0: `pdl … | head -1` ends quietly once the reader is gone, every time.
#[test]
fn a_closed_stdout_ends_quietly() {
    for args in [
        "valve --scenario fig7",
        "valve --scenario fig9 --summary json",
        "params",
    ] {
        for _ in 0..5 {
            let mut child = start(Path::new("."), args, Stdio::piped());
            let mut first = String::new();
            BufReader::new(child.stdout.take().unwrap())
                .read_line(&mut first)
                .unwrap();
            // The reader is dropped here, closing the pipe (as `head -1` does).
            let (status, err) = finish(&mut child, Duration::from_secs(30), args);
            assert!(!first.is_empty(), "{args}");
            assert!(
                !err.contains("panicked") && !err.contains("Broken pipe"),
                "{args}: {err}"
            );
            assert_eq!(status.code(), Some(0), "{args}: {err}");
        }
    }
}

/// Item 0: the summary of a finished study, printed again on `--resume`, into a closed pipe.
#[test]
fn a_resumed_study_into_a_closed_pipe_keeps_its_file_and_exits_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let args = "mc --samples 50 --tol ks=norm:5% --progress off --out r.csv";
    assert!(pdl_in(d, args).status.success());
    let before = std::fs::read(d.join("r.csv")).unwrap();
    for _ in 0..3 {
        let mut child = start(d, &format!("{args} --resume"), Stdio::piped());
        drop(child.stdout.take());
        let (status, err) = finish(&mut child, Duration::from_secs(30), "resume");
        assert!(!err.contains("panicked"), "{err}");
        assert_eq!(status.code(), Some(0), "{err}");
        assert_eq!(std::fs::read(d.join("r.csv")).unwrap(), before);
    }
}

/// Items 0, 6, 14 and the "Ctrl-C within 0.5 s" requirement: SIGINT, SIGTERM and SIGHUP stop a
/// single long run within half a second, remove its temporary file, say so, and exit 128 + n.
#[test]
fn signals_stop_a_long_single_run_promptly_and_leave_no_file() {
    for (signal, code, name) in [("INT", 130, "SIGINT"), ("TERM", 143, "SIGTERM"), ("HUP", 129, "SIGHUP")] {
        for command in [
            "valve --t-end-s 2.5",
            "valve --t-end-s 2.5 --out o.csv",
            "hil --out o.csv --plot o.png",
        ] {
            let dir = tempfile::tempdir().unwrap();
            let d = dir.path();
            std::fs::write(d.join("slow.toml"), SLOW).unwrap();
            let mut child = start(d, &format!("{command} --params slow.toml"), Stdio::null());
            std::thread::sleep(Duration::from_millis(400));
            assert!(child.try_wait().unwrap().is_none(), "the run should still be going");
            let t0 = Instant::now();
            send(&child, signal);
            let (status, err) = finish(&mut child, Duration::from_secs(5), command);
            let took = t0.elapsed();
            assert_eq!(status.code(), Some(code), "{signal} {command}: {err}");
            assert!(took < Duration::from_millis(500), "{signal} {command}: took {took:?}");
            assert!(err.contains(&format!("stopped by {name}")), "{signal}: {err}");
            assert_eq!(names(d), ["slow.toml"], "{signal} {command}: files left behind");
        }
    }
}

/// Item 14: a study stopped by SIGTERM keeps its rows, says so, and exits 143; `--resume`
/// accepts what it kept and goes on from there.
#[test]
fn sigterm_stops_a_study_whose_rows_resume_accepts() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let args = "mc --samples 3000000 --tol ks=norm:5% --progress off --jobs 1 --out r.csv";
    let mut child = start(d, args, Stdio::null());
    std::thread::sleep(Duration::from_millis(700));
    send(&child, "TERM");
    let (status, err) = finish(&mut child, Duration::from_secs(10), "study");
    assert_eq!(status.code(), Some(143), "{err}");
    assert!(
        err.contains("stopped by SIGTERM after") && err.contains("--resume"),
        "{err}"
    );
    let kept = std::fs::read_to_string(d.join("r.csv")).unwrap();
    let rows = kept.lines().count() - 1;
    assert!(rows > 0, "rows kept: {rows}");
    // The resumed study starts after the kept rows and keeps them unchanged (stopped again by
    // SIGHUP: 3 million runs are not waited for).
    let mut child = start(d, &format!("{args} --resume"), Stdio::null());
    std::thread::sleep(Duration::from_millis(700));
    send(&child, "HUP");
    let (status, err) = finish(&mut child, Duration::from_secs(10), "resumed study");
    assert_eq!(status.code(), Some(129), "{err}");
    assert!(err.contains(&format!("resuming at run {rows} of 3000000")), "{err}");
    let after = std::fs::read_to_string(d.join("r.csv")).unwrap();
    assert!(after.starts_with(&kept), "the kept rows changed");
    assert!(after.lines().count() - 1 > rows, "the resumed study added no rows");
}

/// Item 5: a named pipe with no writer is refused at once, not waited on.
#[test]
fn a_fifo_input_is_refused_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    assert!(Command::new("mkfifo").arg(d.join("f")).status().unwrap().success());
    for args in [
        "params --params f",
        "hil --scenario f",
        "mc --tolerances f",
        "sweep --param ks --scenario f.csv",
    ] {
        if args.ends_with(".csv") {
            std::fs::rename(d.join("f"), d.join("f.csv")).unwrap();
        }
        let mut child = start(d, args, Stdio::null());
        let (status, err) = finish(&mut child, Duration::from_secs(5), args);
        assert_eq!(status.code(), Some(2), "{args}: {err}");
        assert!(err.contains("is not a regular file"), "{args}: {err}");
    }
}

/// Item 12: a pedal file whose header is one 2 MB line is named with its line number, and the
/// message quotes at most a readable piece of it.
#[test]
fn a_huge_header_line_is_cut_in_the_message() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut body = "x".repeat(2 << 20);
    body.push_str("\n0,0\n");
    std::fs::write(d.join("p.csv"), body).unwrap();
    let o = pdl_in(d, "hil --scenario p.csv");
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2));
    assert!(err.len() < 400, "{} bytes of message", err.len());
    assert!(err.contains("line 1: header must be `t_s,pm_mpa`"), "{err}");
    assert!(err.contains("(2097152 characters)"), "{err}");
}

/// Item 14: an infinite yield bound is refused (it printed as `null`).
#[test]
fn an_infinite_spec_bound_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let o = pdl()
        .current_dir(dir.path())
        .args(["mc", "--tol", "ks=norm:5%", "--spec", "dp_final_mpa in [1,inf]"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("must be finite"), "{}", text(&o.stderr));
}

/// Item 4, 14: resume refuses a damaged row with its line and reason, whatever the damage.
#[test]
fn resume_refuses_every_damaged_row() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mc = "mc --tol ks=norm:5% --progress off --samples 40 --out r.csv";
    assert!(pdl_in(d, mc).status.success());
    let full = std::fs::read_to_string(d.join("r.csv")).unwrap();
    let lines: Vec<&str> = full.lines().take(21).collect();
    let with = |k: usize, row: String| -> String {
        let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        v[k] = row;
        v.join("\n") + "\n"
    };
    let fields = |k: usize| -> Vec<String> { lines[k].split(',').map(str::to_string).collect() };
    let set = |k: usize, j: usize, value: &str| -> String {
        let mut f = fields(k);
        f[j] = value.to_string();
        with(k, f.join(","))
    };
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "extra field",
            with(7, format!("{},junk", lines[7])),
            "corrupted at line 8: an ok run with an error message or extra fields",
        ),
        (
            "nan input",
            set(9, 3, "NaN"),
            "corrupted at line 10: valve.ks = NaN in run 8",
        ),
        (
            "tampered input",
            set(9, 3, "340.5"),
            "corrupted at line 10: valve.ks = 340.5 in run 8",
        ),
        (
            "tampered stream",
            set(4, 1, "498"),
            "corrupted at line 5: stream `498` in run 3, whose stream is 3",
        ),
        ("unknown status", set(4, 2, "fine"), "status `fine` is not ok"),
        (
            "unterminated quote",
            with(6, {
                let f = fields(6);
                let empties = ",".repeat(f.len() - 4);
                format!("{},{},non_finite,{}{empties}\"half a message", f[0], f[1], f[3])
            }),
            "corrupted at line 7: the error message is not one quoted field",
        ),
        (
            "crlf",
            full.lines().take(21).collect::<Vec<_>>().join("\r\n") + "\r\n",
            "CR LF",
        ),
    ];
    for (what, body, needle) in cases {
        std::fs::write(d.join("r.csv"), &body).unwrap();
        let o = pdl_in(d, &format!("{mc} --resume"));
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(
            err.contains(needle),
            "{what}: `{}` should contain `{needle}`",
            err.trim_end()
        );
        assert_eq!(
            std::fs::read_to_string(d.join("r.csv")).unwrap(),
            body,
            "{what}: the file was changed"
        );
    }
    // The undamaged prefix still resumes to the uninterrupted file, byte for byte.
    std::fs::write(d.join("r.csv"), lines.join("\n") + "\n").unwrap();
    assert!(pdl_in(d, &format!("{mc} --resume")).status.success());
    assert_eq!(std::fs::read_to_string(d.join("r.csv")).unwrap(), full);
}

/// Item 13: a finished valve run whose result breaks a physical invariant is a failed run.
/// The loosest accepted tolerance still gives a physical result here; the invariant check is
/// exercised on a forged result in the core's tests.
#[test]
fn the_loosest_accepted_tolerance_still_gives_a_physical_valve_result() {
    let dir = tempfile::tempdir().unwrap();
    let o = pdl_in(dir.path(), "valve --rtol 1e-2 --summary json");
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (pw, pm) = (v["pw_final_mpa"].as_f64().unwrap(), v["pm_final_mpa"].as_f64().unwrap());
    assert!(pw <= pm * 1.1, "pw {pw} pm {pm}");
    assert!(v["dp_final_mpa"].as_f64().unwrap() > 0.0);
}

/// Item 10: a full disk while the Parquet file is written keeps the journal and says that
/// `--resume` finishes it; it then does, equal to an uninterrupted Parquet study.
#[test]
fn a_full_disk_at_parquet_finalisation_keeps_the_journal_and_resume_finishes_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mc = "mc --tol ks=norm:5% --progress off --samples 2000";
    // The finished table of the same study, as the journal a Parquet study writes: the study's
    // definition does not depend on the output's name.
    assert!(pdl_in(d, &format!("{mc} --out r.csv")).status.success());
    std::fs::rename(d.join("r.csv"), d.join("r.parquet.partial.csv")).unwrap();
    std::fs::rename(d.join("r.csv.study.toml"), d.join("r.parquet.study.toml")).unwrap();
    // A file-size limit of 8 KiB stands for a disk that fills while the Parquet file is written
    // (the journal is only read now).
    let script = format!(
        "trap '' XFSZ; ulimit -f 8; exec \"{}\" {mc} --out r.parquet --resume",
        env!("CARGO_BIN_EXE_pdl")
    );
    let o = Command::new("sh")
        .current_dir(d)
        .args(["-c", &script])
        .output()
        .unwrap();
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("every run is kept in r.parquet.partial.csv") && err.contains("--resume to write r.parquet"),
        "{err}"
    );
    assert!(!d.join("r.parquet").exists(), "no half Parquet file");
    assert!(
        names(d).iter().all(|n| !n.starts_with(".pdl-partial")),
        "{:?}",
        names(d)
    );
    let o = pdl_in(d, &format!("{mc} --out r.parquet --resume"));
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(!d.join("r.parquet.partial.csv").exists());
    let other = tempfile::tempdir().unwrap();
    assert!(pdl_in(other.path(), &format!("{mc} --out r.parquet")).status.success());
    assert_eq!(
        std::fs::read(d.join("r.parquet")).unwrap(),
        std::fs::read(other.path().join("r.parquet")).unwrap()
    );
}
