//! Issue 15, item 6: `--set PATH=VALUE` on every command that runs a model, with the path
//! resolution, units and suggestions of `pdl sweep --param`; precedence defaults < `--params` <
//! `--set` < the dedicated flags.

use std::path::Path;
use std::process::{Command, Output};

fn pdl_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pdl"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("pdl runs")
}

fn json(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    v.as_object_mut().unwrap().remove("wall_s");
    v
}

#[test]
fn set_gives_the_run_a_parameter_file_gives() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("p.toml"), "[valve]\nks = 320.0\nx0 = 3.05e-3\n").unwrap();
    let by_file = json(&pdl_in(d, &["valve", "--params", "p.toml", "--summary", "json"]));
    let by_set = json(&pdl_in(
        d,
        &[
            "valve",
            "--set",
            "valve.ks=320",
            "--set",
            "x0=3.05mm",
            "--summary",
            "json",
        ],
    ));
    assert_eq!(by_file, by_set);
    let default = json(&pdl_in(d, &["valve", "--summary", "json"]));
    assert_ne!(default["dp_final_mpa"], by_set["dp_final_mpa"], "--set changed nothing");
}

#[test]
fn set_comes_after_the_file_and_before_the_dedicated_flags() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("p.toml"), "[valve]\nks = 300.0\n").unwrap();
    let o = pdl_in(d, &["params", "--params", "p.toml", "--set", "ks=320"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("ks = 320.0"));
    let v = json(&pdl_in(
        d,
        &[
            "valve",
            "--set",
            "inputs.current_a.value=200mA",
            "--current-ma",
            "150",
            "--summary",
            "json",
        ],
    ));
    assert_eq!(v["current_ma"], 150.0);
    let v = json(&pdl_in(
        d,
        &["valve", "--set", "inputs.current_a.value=200mA", "--summary", "json"],
    ));
    assert_eq!(v["current_ma"], 200.0);
}

#[test]
fn set_reaches_choice_fields_braking_runs_and_studies() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = pdl_in(
        d,
        &["params", "--set", "valve.magnet=reluctance", "--set", "valve.l0=3mm"],
    );
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        text.contains("magnet = \"reluctance\"") && text.contains("l0 = 0.003"),
        "{text}"
    );
    let heavy = json(&pdl_in(
        d,
        &["hil", "--set", "vehicle.mass=1800kg", "--summary", "json"],
    ));
    let light = json(&pdl_in(d, &["hil", "--summary", "json"]));
    assert!(heavy["stop_distance_m"].as_f64() != light["stop_distance_m"].as_f64());
    let o = pdl_in(
        d,
        &["sweep", "--param", "ks", "--set", "x0=3.05mm", "--summary", "json"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = pdl_in(
        d,
        &[
            "mc",
            "--tol",
            "ks=norm:5%",
            "--samples",
            "20",
            "--set",
            "ki=13N/A",
            "--progress",
            "off",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Issue 15, item 5: a mistyped subcommand or flag gets clap's suggestion on its one line.
#[test]
fn a_typo_is_answered_with_the_nearest_command_or_flag() {
    let dir = tempfile::tempdir().unwrap();
    for (args, tip) in [
        (&["valv"][..], "tip: a similar subcommand exists: 'valve'"),
        (
            &["valve", "--methd", "dp5"][..],
            "tip: a similar argument exists: '--method'",
        ),
    ] {
        let o = pdl_in(dir.path(), args);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(tip), "{args:?}: {err}");
    }
}

/// Issue 15, item 5: `pdl valve --help` lists every integration method the core has.
#[test]
fn the_method_help_lists_every_method() {
    let dir = tempfile::tempdir().unwrap();
    let o = pdl_in(dir.path(), &["valve", "--help"]);
    let help = String::from_utf8_lossy(&o.stdout).to_string();
    for m in pdl_core::params::Method::ALL {
        assert!(help.contains(m.name()), "{} missing from --help", m.name());
    }
}
