//! Issue 16 from the command line: the honest opening count in the summary, and `pdl valve
//! --plot` (one run, or a scenario's four cases in one figure).

use std::process::{Command, Output};

fn pdl_in(dir: &std::path::Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pdl"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("pdl runs")
}

#[test]
fn the_summary_counts_every_opening_and_the_time_shares() {
    let dir = tempfile::tempdir().unwrap();
    let o = pdl_in(
        dir.path(),
        &[
            "valve",
            "--set",
            "valve.magnet=linear",
            "--set",
            "valve.seat_film=none",
            "--set",
            "balance_bore_d=3mm",
            "--set",
            "valve.b=0.45",
            "--summary",
            "json",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let openings = j["openings"].as_u64().unwrap();
    assert!(openings >= 30, "{j}");
    assert!(j["events"]["lift_off"].as_u64().unwrap() <= 2, "{j}");
    assert!(j["seat_contacts"].as_u64().unwrap() >= openings);
    let period = j["modulation_period_s"].as_f64().unwrap();
    assert!((j["modulation_hz"].as_f64().unwrap() * period - 1.0).abs() < 1e-12);
    assert_eq!(j["full_open_time_s"].as_f64(), Some(0.0));
    assert!(j["throttle_time_s"].as_f64().unwrap() > 0.1);
}

#[test]
fn valve_plot_draws_a_png_and_refuses_another_format() {
    let dir = tempfile::tempdir().unwrap();
    for args in [
        &["valve", "--plot", "one.png"][..],
        &["valve", "--scenario", "fig9", "--plot", "fig9.png"][..],
    ] {
        let o = pdl_in(dir.path(), args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let png = std::fs::read(dir.path().join(args[args.len() - 1])).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
    let o = pdl_in(dir.path(), &["valve", "--plot", "run.jpg"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--plot run.jpg: must end in .png"));
    assert!(!dir.path().join("run.jpg").exists());
}
