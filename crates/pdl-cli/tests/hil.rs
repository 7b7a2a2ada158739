//! Issue 18: `pdl plant --udp` and `pdl ecu --udp` as two processes on the loopback, as a user
//! runs them (docs/hil.md). Every plant binds 127.0.0.1 on a port the kernel picks, and every
//! run ends by itself (the car's stop, or a time-out).

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, ChildStderr, Command, Stdio};

const PDL: &str = env!("CARGO_BIN_EXE_pdl");

/// A `pdl plant` on a free loopback port, its address read from its first line.
struct PlantProcess {
    child: Child,
    addr: String,
    stderr: BufReader<ChildStderr>,
}

fn plant(dir: &Path, extra: &[&str]) -> PlantProcess {
    let mut child = Command::new(PDL)
        .current_dir(dir)
        .args(["plant", "--udp", "127.0.0.1:0", "--connect-timeout-s", "60"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("pdl plant starts");
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    stderr.read_line(&mut line).unwrap();
    let addr = line
        .split("on udp ")
        .nth(1)
        .and_then(|r| r.split(',').next())
        .unwrap_or_else(|| panic!("the plant says where it listens: {line}"))
        .to_string();
    PlantProcess { child, addr, stderr }
}

impl PlantProcess {
    /// Wait for the plant's end; its stdout (the summary) and the rest of its stderr.
    fn finish(mut self) -> (std::process::ExitStatus, String, String) {
        let mut rest = String::new();
        std::io::Read::read_to_string(&mut self.stderr, &mut rest).unwrap();
        let out = self.child.wait_with_output().unwrap();
        (out.status, String::from_utf8(out.stdout).unwrap(), rest)
    }
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("{e}: {text}"))
}

#[test]
fn pdl_ecu_in_lockstep_reproduces_pdl_hil_and_the_log_replays_it() {
    let dir = tempfile::tempdir().unwrap();
    for controller in ["pdl", "pwm"] {
        let plant = plant(
            dir.path(),
            &[
                "--out",
                "plant.csv",
                "--messages",
                "messages.csv",
                "--stats",
                "stats.json",
                "--summary",
                "json",
                "--quiet",
            ],
        );
        let ecu = Command::new(PDL)
            .args(["ecu", "--udp", &plant.addr, "--controller", controller])
            .output()
            .unwrap();
        assert!(ecu.status.success(), "{}", String::from_utf8_lossy(&ecu.stderr));
        let (status, out, err) = plant.finish();
        assert!(status.success(), "{err}");
        let over_udp = json(&out);
        let one_process = Command::new(PDL)
            .current_dir(dir.path())
            .args([
                "hil",
                "--scenario",
                "mild",
                "--controller",
                controller,
                "--out",
                "hil.csv",
                "--summary",
                "json",
            ])
            .output()
            .unwrap();
        let one_process = json(&String::from_utf8(one_process.stdout).unwrap());
        for key in [
            "rmse_mpa",
            "stop_distance_m",
            "mean_decel_mps2",
            "energy_recovered_wh",
            "steps",
            "events",
        ] {
            assert_eq!(over_udp[key], one_process[key], "{controller}: {key}");
        }
        let read = |f: &str| std::fs::read(dir.path().join(f)).unwrap();
        assert!(
            read("plant.csv") == read("hil.csv"),
            "{controller}: the same trace, byte for byte"
        );
        let stats = json(&String::from_utf8(read("stats.json")).unwrap());
        assert_eq!(stats["counters"]["received"], stats["counters"]["steps"]);
        // The log re-runs the plant offline to the same trace.
        let replay = Command::new(PDL)
            .current_dir(dir.path())
            .args([
                "hil",
                "--replay",
                "messages.csv",
                "--out",
                "replay.csv",
                "--summary",
                "json",
            ])
            .output()
            .unwrap();
        assert!(replay.status.success(), "{}", String::from_utf8_lossy(&replay.stderr));
        assert!(
            read("replay.csv") == read("hil.csv"),
            "{controller}: the replay is the trace"
        );
        println!(
            "{controller}: RMSE {} MPa over UDP and in one process",
            over_udp["rmse_mpa"]
        );
    }
}

#[test]
fn the_ecu_killed_at_3_s_leaves_the_plant_safe_within_its_watchdog_and_the_car_stops() {
    let dir = tempfile::tempdir().unwrap();
    let mut plant = plant(
        dir.path(),
        &[
            "--stats",
            "stats.json",
            "--summary",
            "json",
            "--command-timeout-s",
            "0.1",
        ],
    );
    let mut ecu = Command::new(PDL)
        .args(["ecu", "--udp", &plant.addr])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // The plant's progress line for t = 3 s, then SIGKILL (`Child::kill`).
    let mut line = String::new();
    while plant.stderr.read_line(&mut line).unwrap() > 0 {
        if line.contains("t = 3.000 s") {
            break;
        }
        line.clear();
    }
    assert!(line.contains("t = 3.000 s"), "the plant reached 3 s: {line}");
    ecu.kill().unwrap();
    ecu.wait().unwrap();
    let (status, out, err) = plant.finish();
    assert!(status.success(), "{err}");
    let summary = json(&out);
    let stats = json(&std::fs::read_to_string(dir.path().join("stats.json")).unwrap());
    let last = stats["last_received_s"].as_f64().unwrap();
    let safe = stats["first_safe_s"].as_f64().unwrap();
    println!(
        "ECU killed after the 3 s line: last command {last:.3} s, safe from {safe:.3} s, stop distance {} m, counters {}",
        summary["stop_distance_m"], stats["counters"]
    );
    // The plant prints its 3 s line as it sends the sensors of 3.000 s: the ECU may die before
    // it answers them.
    assert!(last >= 2.999 - 1e-9, "killed after the plant reached 3 s: {last}");
    assert!(
        safe - last <= 0.010 + 1e-9,
        "within the 10 ms watchdog: {safe} − {last}"
    );
    assert_eq!(summary["stopped"], true);
    assert!(summary["stop_distance_m"].as_f64().unwrap() < 130.0);
    assert_eq!(stats["counters"]["watchdog_trips"], 1);
}

#[test]
fn bad_hil_input_exits_2_and_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [&[&str]; 6] = [
        &["plant", "--udp", "localhost", "--out", "t.csv"],
        &["plant", "--udp", "127.0.0.1:0", "--pacing", "fast", "--out", "t.csv"],
        &[
            "plant",
            "--udp",
            "127.0.0.1:0",
            "--watchdog-periods",
            "0",
            "--out",
            "t.csv",
        ],
        &[
            "plant",
            "--udp",
            "127.0.0.1:0",
            "--command-timeout-s",
            "nan",
            "--out",
            "t.csv",
        ],
        &["ecu", "--udp", "127.0.0.1:99999"],
        &["hil", "--replay", "missing.csv", "--out", "t.csv"],
    ];
    for args in cases {
        let o = Command::new(PDL).current_dir(dir.path()).args(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: one line: {err}");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            0,
            "{args:?} left a file"
        );
    }
    std::fs::write(dir.path().join("bad.csv"), "seq,t_s\n0,0\n").unwrap();
    let o = Command::new(PDL)
        .current_dir(dir.path())
        .args(["hil", "--replay", "bad.csv", "--out", "t.csv"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a pdl message log"));
    assert!(!dir.path().join("t.csv").exists());
}

/// `examples/hil/ecu.c`, a single-file ECU in C, built here with the system's C compiler: it
/// speaks the protocol from C and brakes the car.
#[test]
fn the_c_example_ecu_brakes_the_car() {
    let dir = tempfile::tempdir().unwrap();
    let src = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/hil/ecu.c");
    let exe = dir.path().join("ecu");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".to_string());
    let built = Command::new(&cc)
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-o"])
        .arg(&exe)
        .arg(src)
        .output()
        .expect("a C compiler (the Rust toolchain links with one)");
    assert!(built.status.success(), "{}", String::from_utf8_lossy(&built.stderr));
    let plant = plant(dir.path(), &["--summary", "json", "--quiet", "--stats", "stats.json"]);
    let (host, port) = plant.addr.rsplit_once(':').unwrap();
    let ecu = Command::new(&exe).args([host, port]).output().unwrap();
    assert!(ecu.status.success(), "{}", String::from_utf8_lossy(&ecu.stderr));
    let (status, out, err) = plant.finish();
    assert!(status.success(), "{err}");
    let summary = json(&out);
    let stats = json(&std::fs::read_to_string(dir.path().join("stats.json")).unwrap());
    println!(
        "C ECU: stop distance {} m, RMSE {} MPa, regen share {}, counters {}",
        summary["stop_distance_m"], summary["rmse_mpa"], summary["regen_share"], stats["counters"]
    );
    assert_eq!(summary["stopped"], true);
    assert_eq!(
        stats["counters"]["malformed"], 0,
        "the C ECU's datagrams are well formed"
    );
    assert_eq!(stats["counters"]["received"], stats["counters"]["steps"]);
    // It regenerates: its torque request reaches the motor.
    assert!(summary["regen_share"].as_f64().unwrap() > 0.2);
}

#[test]
fn sigterm_ends_the_plant_between_periods_and_writes_the_run_so_far() {
    let dir = tempfile::tempdir().unwrap();
    let mut plant = plant(
        dir.path(),
        &[
            "--out",
            "plant.csv",
            "--messages",
            "messages.csv",
            "--stats",
            "stats.json",
        ],
    );
    let ecu = Command::new(PDL)
        .args(["ecu", "--udp", &plant.addr])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    while plant.stderr.read_line(&mut line).unwrap() > 0 && !line.contains("t = 2.000 s") {
        line.clear();
    }
    let pid = plant.child.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let (status, _, err) = plant.finish();
    assert_eq!(status.code(), Some(143), "{err}");
    assert!(err.contains("SIGTERM"), "{err}");
    let ecu = ecu.wait_with_output().unwrap();
    assert!(ecu.status.success(), "the ECU sees the plant's end");
    let stats = json(&std::fs::read_to_string(dir.path().join("stats.json")).unwrap());
    assert_eq!(stats["interrupted"], true);
    let rows = std::fs::read_to_string(dir.path().join("plant.csv"))
        .unwrap()
        .lines()
        .count();
    let logged = std::fs::read_to_string(dir.path().join("messages.csv"))
        .unwrap()
        .lines()
        .count();
    let steps = stats["counters"]["steps"].as_u64().unwrap() as usize;
    println!("SIGTERM after 2 s: {steps} steps, {rows} trace lines, {logged} log lines");
    assert!((2000..10_000).contains(&steps), "{steps}");
    // The header and one line per period, in both.
    assert_eq!(logged, steps + 1);
    assert!(rows >= steps, "{rows} vs {steps}");
}

#[test]
fn a_plant_without_an_ecu_gives_up_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(PDL)
        .current_dir(dir.path())
        .args([
            "plant",
            "--udp",
            "127.0.0.1:0",
            "--connect-timeout-s",
            "0.2",
            "--out",
            "t.csv",
            "--stats",
            "s.json",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no ECU said hello within --connect-timeout-s = 0.2 s"),
        "{err}"
    );
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "no file");
}
