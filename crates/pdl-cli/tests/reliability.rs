//! Every bad input of `docs/reliability.md`, tried: each case is a row there with the same id, and
//! a test here fails if the two lists drift apart. A rejected input must give exit status 2, one
//! line on stderr that names the field or flag and the value, nothing on stdout, and no file left
//! behind.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn pdl_in(dir: &Path, args: &[String]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pdl"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("pdl runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn entries(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect()
}

/// One bad input: the files it needs, the command line, and a piece of the expected message.
struct Case {
    id: &'static str,
    files: &'static [(&'static str, &'static str)],
    args: &'static str,
    needle: &'static str,
}

const MC: &str = "mc --tol ks=norm:5% --progress off";

/// The cases a plain run can show.
const CASES: &[Case] = &[
    // The FMU (issue 19): refused before a byte is written.
    Case {
        id: "fmu-unknown-model",
        files: &[],
        args: "fmu --model brake --out v.fmu",
        needle: "--model brake: must be valve or braking",
    },
    Case {
        id: "fmu-scenario-for-the-valve",
        files: &[],
        args: "fmu --model valve --scenario mild --out v.fmu",
        needle: "--scenario: the valve FMU takes its pressure and current from the host",
    },
    Case {
        id: "fmu-unknown-version",
        files: &[],
        args: "fmu --fmi-version 4 --out v.fmu",
        needle: "--fmi-version 4: must be 2 or 3",
    },
    Case {
        id: "fmu-unknown-scenario",
        files: &[],
        args: "fmu --model braking --scenario gentle --out b.fmu",
        needle: "gentle",
    },
    Case {
        id: "fmu-wrong-extension",
        files: &[],
        args: "fmu --out v.zip",
        needle: "--out v.zip: must end in .fmu",
    },
    Case {
        id: "fmu-missing-library",
        files: &[],
        args: "fmu --out v.fmu --library missing.so",
        needle: "--library missing.so: No such file",
    },
    Case {
        id: "fmu-bad-parameter",
        files: &[],
        args: "fmu --out v.fmu --set valve.ks=-1",
        needle: "valve.ks = -1: must be > 0 N/m",
    },
    // The HIL plant and ECU (issue 18): each refused by name before a socket is bound, exit 2,
    // no file.
    Case {
        id: "plant-bad-address",
        files: &[],
        args: "plant --udp localhost --out t.csv",
        needle: "--udp localhost: must be IP:PORT",
    },
    Case {
        id: "plant-bad-pacing",
        files: &[],
        args: "plant --udp 127.0.0.1:0 --pacing fast --out t.csv",
        needle: "must be lockstep or realtime",
    },
    Case {
        id: "plant-zero-watchdog",
        files: &[],
        args: "plant --udp 127.0.0.1:0 --watchdog-periods 0 --out t.csv",
        needle: "--watchdog-periods = 0: must be from 1 to 1000000",
    },
    Case {
        id: "plant-nan-timeout",
        files: &[],
        args: "plant --udp 127.0.0.1:0 --command-timeout-s nan --out t.csv",
        needle: "--command-timeout-s = NaN: must be in (0, 3600] s",
    },
    Case {
        id: "plant-cannot-bind",
        files: &[],
        args: "plant --udp 10.255.255.1:9000 --out t.csv",
        needle: "--udp 10.255.255.1:9000: cannot bind it",
    },
    Case {
        id: "ecu-bad-port",
        files: &[],
        args: "ecu --udp 127.0.0.1:99999",
        needle: "--udp 127.0.0.1:99999: must be IP:PORT",
    },
    Case {
        id: "ecu-zero-timeout",
        files: &[],
        args: "ecu --udp 127.0.0.1:9 --timeout-s 0",
        needle: "--timeout-s = 0: must be in (0, 86400] s",
    },
    Case {
        id: "replay-missing-file",
        files: &[],
        args: "hil --replay missing.csv --out t.csv",
        needle: "--replay missing.csv: No such file",
    },
    Case {
        id: "replay-not-a-log",
        files: &[("m.csv", "seq,t_s\n0,0\n")],
        args: "hil --replay m.csv --out t.csv",
        needle: "line 1: not a pdl message log",
    },
    // The coil's driver (issue 17): an unknown driver, and a regulator time constant of 0 in
    // `tune-pwm`'s list, refused before any run.
    Case {
        id: "coil-unknown-driver",
        files: &[],
        args: "braking --set coil.driver=pwm --out b.csv",
        needle: "expected `voltage` or `current`",
    },
    Case {
        id: "pdl-feedback-unknown",
        files: &[],
        args: "braking --set control.pdl_feedback=on --out b.csv",
        needle: "unknown variant `on`, expected `off` or `measured`",
    },
    Case {
        id: "tune-pwm-zero-tau",
        files: &[],
        args: "tune-pwm --tau-ms 0 --progress off",
        needle: "--tau-ms coil.regulator_tau_s = 0: must be > 0 s",
    },
    // `pdl compare` over tolerances (issue 17): a study's flags without tolerances, and a
    // tolerance of an unknown parameter, refused before any run, no file.
    Case {
        id: "compare-out-without-tolerances",
        files: &[],
        args: "compare --out u.csv",
        needle: "--out applies to a study over tolerances",
    },
    Case {
        id: "compare-unknown-tolerance",
        files: &[],
        args: "compare --tol valve.kj=norm:5% --samples 2 --out u.csv",
        needle: "valve.kj",
    },
    Case {
        id: "compare-zero-units",
        files: &[],
        args: "compare --tol valve.ki=norm:5% --samples 0 --out u.csv",
        needle: "samples = 0",
    },
    // `pdl fit --static` input (issue 17): each refused by name, exit 2, no calibration file.
    Case {
        id: "fit-too-few-points",
        files: &[("s.csv", "i_ma,dp_mpa\n130,0.9\n190,2.3\n")],
        args: "fit --static s.csv --out e.toml",
        needle: "at least 3 points",
    },
    Case {
        id: "fit-nan",
        files: &[("s.csv", "i_ma,dp_mpa\n130,0.9\n160,nan\n190,2.3\n")],
        args: "fit --static s.csv --out e.toml",
        needle: "line 3: dp_mpa `nan` is not a finite number",
    },
    Case {
        id: "fit-one-current",
        files: &[("s.csv", "i_ma,dp_mpa\n150,1.3\n150,1.31\n150,1.29\n")],
        args: "fit --static s.csv --out e.toml",
        needle: "same current",
    },
    Case {
        id: "fit-missing-column",
        files: &[("s.csv", "i_ma\n130\n160\n190\n")],
        args: "fit --static s.csv --out e.toml",
        needle: "header must be `i_ma,dp_mpa`",
    },
    Case {
        id: "fit-short-row",
        files: &[("s.csv", "i_ma,dp_mpa\n130,0.9\n160\n190,2.3\n")],
        args: "fit --static s.csv --out e.toml",
        needle: "line 3: expected 2 columns",
    },
    Case {
        id: "fit-bad-ecu-geometry",
        files: &[("s.csv", "i_ma,dp_mpa\n130,0.9\n160,1.6\n190,2.3\n")],
        args: "fit --static s.csv --set ecu.ks=-1 --out e.toml",
        needle: "ecu.ks",
    },
    // `pdl fit --traces` input (issue 17): each refused by name before any run, no file.
    Case {
        id: "fit-trace-too-few-rows",
        files: &[(
            "t.csv",
            "t_s,pm_mpa,i_ma,pw_mpa\n0,1,140,0.5\n0.01,1,140,0.5\n0.02,1,140,0.5\n0.03,1,140,0.5\n0.04,1,140,0.5\n",
        )],
        args: "fit --traces t.csv --fit valve.ki --out f.toml",
        needle: "5 rows; a trace needs at least 10",
    },
    Case {
        id: "fit-trace-missing-column",
        files: &[(
            "t.csv",
            "t_s,pm_mpa,pw_mpa\n0,1,0.5\n0.01,1,0.5\n0.02,1,0.5\n0.03,1,0.5\n0.04,1,0.5\n0.05,1,0.5\n0.06,1,0.5\n0.07,1,0.5\n0.08,1,0.5\n0.09,1,0.5\n0.1,1,0.5\n0.11,1,0.5\n",
        )],
        args: "fit --traces t.csv --fit valve.ki --out f.toml",
        needle: "no column `i_ma`",
    },
    Case {
        id: "fit-trace-nan",
        files: &[(
            "t.csv",
            "t_s,pm_mpa,i_ma,pw_mpa\n0,0,140,0\n0.01,0.5,140,0.3\n0.02,1,140,0.6\n0.03,1.5,140,0.9\n0.04,2,140,nan\n0.05,2.5,140,1.5\n0.06,3,140,1.8\n0.07,3,140,2\n0.08,3,140,2\n0.09,3,140,2\n0.1,3,140,2\n0.11,3,140,2\n",
        )],
        args: "fit --traces t.csv --fit valve.ki --out f.toml",
        needle: "line 6: pw_mpa `nan` is not a finite number",
    },
    Case {
        id: "fit-unknown-parameter",
        files: &[(
            "t.csv",
            "t_s,pm_mpa,i_ma,pw_mpa\n0,0,140,0\n0.01,0.5,140,0.3\n0.02,1,140,0.6\n0.03,1.5,140,0.9\n0.04,2,140,1.2\n0.05,2.5,140,1.5\n0.06,3,140,1.8\n0.07,3,140,2\n0.08,3,140,2\n0.09,3,140,2\n0.1,3,140,2\n0.11,3,140,2\n",
        )],
        args: "fit --traces t.csv --fit valve.kii --out f.toml",
        needle: "--fit valve.kii: no such parameter; closest: valve.ki",
    },
    Case {
        id: "fit-not-the-plant",
        files: &[(
            "t.csv",
            "t_s,pm_mpa,i_ma,pw_mpa\n0,0,140,0\n0.01,0.5,140,0.3\n0.02,1,140,0.6\n0.03,1.5,140,0.9\n0.04,2,140,1.2\n0.05,2.5,140,1.5\n0.06,3,140,1.8\n0.07,3,140,2\n0.08,3,140,2\n0.09,3,140,2\n0.1,3,140,2\n0.11,3,140,2\n",
        )],
        args: "fit --traces t.csv --fit vehicle.mass --out f.toml",
        needle: "--fit vehicle.mass: a dynamic fit fits the valve run's plant",
    },
    Case {
        id: "fit-bounds-inverted",
        files: &[(
            "t.csv",
            "t_s,pm_mpa,i_ma,pw_mpa\n0,0,140,0\n0.01,0.5,140,0.3\n0.02,1,140,0.6\n0.03,1.5,140,0.9\n0.04,2,140,1.2\n0.05,2.5,140,1.5\n0.06,3,140,1.8\n0.07,3,140,2\n0.08,3,140,2\n0.09,3,140,2\n0.1,3,140,2\n0.11,3,140,2\n",
        )],
        args: "fit --traces t.csv --fit valve.ki --bounds ki=14:12 --out f.toml",
        needle: "--bounds valve.ki = 14:12: bounds inverted",
    },
    Case {
        id: "fit-bounds-not-fitted",
        files: &[(
            "t.csv",
            "t_s,pm_mpa,i_ma,pw_mpa\n0,0,140,0\n0.01,0.5,140,0.3\n0.02,1,140,0.6\n0.03,1.5,140,0.9\n0.04,2,140,1.2\n0.05,2.5,140,1.5\n0.06,3,140,1.8\n0.07,3,140,2\n0.08,3,140,2\n0.09,3,140,2\n0.1,3,140,2\n0.11,3,140,2\n",
        )],
        args: "fit --traces t.csv --fit valve.ki --bounds x0=3mm:3.2mm --out f.toml",
        needle: "--bounds valve.x0: is not a fitted parameter",
    },
    Case {
        id: "fit-starts-without-spread",
        files: &[(
            "t.csv",
            "t_s,pm_mpa,i_ma,pw_mpa\n0,0,140,0\n0.01,0.5,140,0.3\n0.02,1,140,0.6\n0.03,1.5,140,0.9\n0.04,2,140,1.2\n0.05,2.5,140,1.5\n0.06,3,140,1.8\n0.07,3,140,2\n0.08,3,140,2\n0.09,3,140,2\n0.1,3,140,2\n0.11,3,140,2\n",
        )],
        args: "fit --traces t.csv --fit valve.ki --starts 4 --out f.toml",
        needle: "--starts 4: drawing starts needs a spread or both bounds for valve.ki",
    },
    Case {
        id: "fit-traces-without-names",
        files: &[(
            "t.csv",
            "t_s,pm_mpa,i_ma,pw_mpa\n0,0,140,0\n0.01,0.5,140,0.3\n0.02,1,140,0.6\n0.03,1.5,140,0.9\n0.04,2,140,1.2\n0.05,2.5,140,1.5\n0.06,3,140,1.8\n0.07,3,140,2\n0.08,3,140,2\n0.09,3,140,2\n0.1,3,140,2\n0.11,3,140,2\n",
        )],
        args: "fit --traces t.csv --out f.toml",
        needle: "--fit <PATHS>",
    },
    // Parameter files.
    Case {
        id: "params-malformed-toml",
        files: &[("p.toml", "[valve\nks = 1")],
        args: "valve --params p.toml --out o.csv",
        needle: "p.toml",
    },
    Case {
        id: "params-unknown-field",
        files: &[("p.toml", "[valve]\nkss = 400.0\n")],
        args: "valve --params p.toml --out o.csv",
        needle: "kss",
    },
    Case {
        id: "params-wrong-type",
        files: &[("p.toml", "[valve]\nks = \"stiff\"\n")],
        args: "valve --params p.toml --out o.csv",
        needle: "ks",
    },
    Case {
        id: "params-bool-for-number",
        files: &[("p.toml", "[valve]\nks = true\n")],
        args: "valve --params p.toml --out o.csv",
        needle: "ks",
    },
    Case {
        id: "params-nan",
        files: &[("p.toml", "[fluid]\nrho = nan\n")],
        args: "valve --params p.toml --out o.csv",
        needle: "fluid.rho = NaN",
    },
    Case {
        id: "params-infinity",
        files: &[("p.toml", "[fluid]\nrho = inf\n")],
        args: "valve --params p.toml --out o.csv",
        needle: "fluid.rho = inf: must be a finite number",
    },
    Case {
        id: "params-negative-mass",
        files: &[("p.toml", "[valve]\nm = -2.1e-3\n")],
        args: "valve --params p.toml --out o.csv",
        needle: "valve.m = -0.0021",
    },
    Case {
        id: "params-zero-stroke",
        files: &[("p.toml", "[valve]\nxm = 0.0\n")],
        args: "valve --params p.toml --out o.csv",
        needle: "valve.xm = 0",
    },
    Case {
        id: "params-1km-stroke",
        files: &[("p.toml", "[valve]\nxm = 1000.0\n")],
        args: "valve --params p.toml --out o.csv",
        needle: "valve.xm = 1000: must be < 0.1 m",
    },
    Case {
        id: "params-negative-rtol",
        files: &[("p.toml", "[solver]\nrtol = -1e-6\n")],
        args: "valve --params p.toml --out o.csv",
        needle: "solver.rtol",
    },
    Case {
        id: "params-ramp-reversed",
        files: &[(
            "p.toml",
            "[inputs.pm_pa]\nkind = \"ramp\"\nt_start_s = 0.6\nt_end_s = 0.1\nfrom = 0.0\nto = 3.5e6\n",
        )],
        args: "valve --params p.toml --out o.csv",
        needle: "t_end_s = 0.1: must be after t_start_s",
    },
    Case {
        id: "params-pv-table-not-increasing",
        files: &[(
            "p.toml",
            "[caliper]\npv_table_m3_pa = [[0.0, 0.0], [2e-7, 1e6], [1e-7, 2e6]]\n",
        )],
        args: "valve --params p.toml --out o.csv",
        needle: "pv_table_m3_pa[2]",
    },
    Case {
        id: "params-missing-file",
        files: &[],
        args: "valve --params missing.toml --out o.csv",
        needle: "missing.toml",
    },
    Case {
        id: "params-is-a-directory",
        files: &[("d/keep", "")],
        args: "valve --params d --out o.csv",
        needle: "--params d",
    },
    // Flags.
    Case {
        id: "flag-t-end-zero",
        files: &[],
        args: "valve --t-end-s 0 --out o.csv",
        needle: "--t-end-s",
    },
    Case {
        id: "flag-negative-pressure",
        files: &[],
        args: "valve --pm-mpa -1 --out o.csv",
        needle: "--pm-mpa",
    },
    Case {
        id: "flag-current-nan",
        files: &[],
        args: "valve --current-ma nan --out o.csv",
        needle: "--current-ma",
    },
    Case {
        id: "flag-rtol-zero",
        files: &[],
        args: "valve --rtol 0 --out o.csv",
        needle: "--rtol",
    },
    Case {
        id: "flag-rtol-negative-exponent",
        files: &[],
        args: "valve --rtol -1e-6 --out o.csv",
        needle: "solver.rtol = -0.000001: must be in [1e-13, 1e-2]",
    },
    Case {
        id: "flag-rtol-one",
        files: &[],
        args: "valve --rtol 1 --out o.csv",
        needle: "must be in [1e-13, 1e-2]",
    },
    Case {
        id: "flag-unknown-method",
        files: &[],
        args: "valve --method euler --out o.csv",
        needle: "rodas4, rosenbrock23, dp5, tsit5, bs3, dop853, auto",
    },
    Case {
        id: "flag-output-step-zero",
        files: &[],
        args: "valve --dt-out-s 0 --out o.csv",
        needle: "--dt-out-s",
    },
    Case {
        id: "flag-scenario-with-pressure",
        files: &[],
        args: "valve --scenario fig7 --pm-mpa 2",
        needle: "cannot be used with '--pm-mpa",
    },
    Case {
        id: "flag-samples-negative",
        files: &[],
        args: "mc --tol ks=norm:5% --samples -5 --out r.csv",
        needle: "invalid value '-5' for '--samples",
    },
    Case {
        id: "flag-samples-zero",
        files: &[],
        args: "mc --tol ks=norm:5% --samples 0 --out r.csv",
        needle: "at least 1",
    },
    Case {
        id: "flag-jobs-zero",
        files: &[],
        args: "mc --tol ks=norm:5% --jobs 0 --out r.csv",
        needle: "--jobs = 0: need at least 1",
    },
    Case {
        id: "flag-resume-with-force",
        files: &[],
        args: "mc --tol ks=norm:5% --out r.csv --resume --force",
        needle: "'--resume' cannot be used with '--force'",
    },
    Case {
        id: "flag-values-with-range",
        files: &[],
        args: "sweep --param ks --values 1,2 --from 1 --to 2 --out s.csv",
        needle: "cannot be used with: --from <FROM>, --to <TO>",
    },
    // Outputs.
    Case {
        id: "out-missing-directory",
        files: &[],
        args: "valve --out no/such/dir/o.csv",
        needle: "--out no/such/dir/o.csv",
    },
    Case {
        id: "out-is-a-directory",
        files: &[("d/keep", "")],
        args: "valve --out d",
        needle: "is a directory",
    },
    Case {
        id: "out-below-a-file",
        files: &[("f", "x")],
        args: "valve --out f/o.csv",
        needle: "Not a directory",
    },
    Case {
        id: "out-wrong-extension",
        files: &[],
        args: "sweep --param ks --out r.json",
        needle: "must end in .csv or .parquet",
    },
    Case {
        id: "out-plot-wrong-extension",
        files: &[],
        args: "hil --plot x.jpg",
        needle: "--plot x.jpg: must end in .png",
    },
    Case {
        id: "out-study-exists",
        files: &[("r.csv", "run,stream\n")],
        args: "mc --tol ks=norm:5% --out r.csv",
        needle: "--resume",
    },
    // Parameter names, values and units in studies.
    Case {
        id: "study-unknown-name",
        files: &[],
        args: "sweep --param kss --out s.csv",
        needle: "closest: valve.ks",
    },
    Case {
        id: "study-ambiguous-name",
        files: &[],
        args: "sweep --param cd --out s.csv",
        needle: "ambiguous; it could be valve.cd, check_valve.cd, outlet.cd",
    },
    Case {
        id: "study-bad-range",
        files: &[],
        args: "sweep --param ks=1:2 --out s.csv",
        needle: "FROM:TO:STEPS",
    },
    Case {
        id: "study-wrong-unit",
        files: &[],
        args: "sweep --param x0=3kg,4kg --out s.csv",
        needle: "does not fit valve.x0 [m]",
    },
    Case {
        id: "study-nan-value",
        files: &[],
        args: "sweep --param ks=nan,1 --out s.csv",
        needle: "valve.ks = nan: must be a finite number",
    },
    Case {
        id: "study-not-a-number",
        files: &[],
        args: "sweep --param ks=abc --out s.csv",
        needle: "must start with a number",
    },
    Case {
        id: "study-metric-of-other-scenario",
        files: &[],
        args: "sweep --param ks --metric rmse_mpa --out s.csv",
        needle: "valve runs report dp_final_mpa",
    },
    Case {
        id: "study-unknown-scenario",
        files: &[],
        args: "sweep --param ks --scenario fig8 --out s.csv",
        needle: "must be one of valve",
    },
    Case {
        id: "mc-no-tolerances",
        files: &[],
        args: "mc --out r.csv",
        needle: "no tolerances",
    },
    Case {
        id: "mc-tolerance-wrong-unit",
        files: &[],
        args: "mc --tol ks=norm:5mm --out r.csv",
        needle: "does not fit valve.ks [N/m]",
    },
    Case {
        id: "mc-tolerance-nan",
        files: &[],
        args: "mc --tol ks=norm:nan% --out r.csv",
        needle: "the tolerance must be a finite number",
    },
    Case {
        id: "mc-tolerance-zero",
        files: &[],
        args: "mc --tol ks=norm:0% --out r.csv",
        needle: "the tolerance must be > 0",
    },
    Case {
        id: "mc-unknown-distribution",
        files: &[],
        args: "mc --tol ks=gauss:5% --out r.csv",
        needle: "unknown distribution",
    },
    Case {
        id: "mc-spec-unknown-metric",
        files: &[],
        args: "mc --tol ks=norm:5% --spec rmse_in_1_2 --out r.csv",
        needle: "--spec",
    },
    Case {
        id: "mc-tolerance-file-typo",
        files: &[("t.toml", "[tolerances]\n\"valve.kss\" = \"norm:5%\"\n")],
        args: "mc --tolerances t.toml --out r.csv",
        needle: "valve.ks",
    },
    Case {
        id: "mc-tolerance-file-empty",
        files: &[("t.toml", "")],
        args: "mc --tolerances t.toml --out r.csv",
        needle: "expected a [tolerances] table",
    },
    Case {
        id: "mc-tolerance-file-malformed",
        files: &[("t.toml", "[tolerances\n")],
        args: "mc --tolerances t.toml --out r.csv",
        needle: "t.toml",
    },
    // Pedal files.
    Case {
        id: "pedal-empty",
        files: &[("p.csv", "")],
        args: "hil --scenario p.csv",
        needle: "empty file",
    },
    Case {
        id: "pedal-not-a-number",
        files: &[("p.csv", "t_s,pm_mpa\n0,0\n1,x\n")],
        args: "hil --scenario p.csv",
        needle: "line 3: pm_mpa `x` is not a finite number",
    },
    Case {
        id: "pedal-time-not-increasing",
        files: &[("p.csv", "t_s,pm_mpa\n0,0\n1,2\n0.5,1\n")],
        args: "hil --scenario p.csv",
        needle: "line 4: t_s 0.5 must be after",
    },
    Case {
        id: "pedal-missing-file",
        files: &[],
        args: "hil --scenario nofile.csv",
        needle: "no such pedal file",
    },
    // Issue 14: resources, checked before any work starts.
    Case {
        id: "trace-too-large",
        files: &[],
        args: "valve --dt-out-s 1e-12 --out o.csv",
        needle: "--dt-out-s = 1e-12: the trajectory would hold 1.500e12 rows, 218.3 TiB in memory",
    },
    Case {
        id: "hil-trace-too-large",
        files: &[("p.toml", "[control]\nsample_hz = 900000.0\n")],
        args: "hil --params p.toml --out o.csv",
        needle: "control.sample_hz = 900000: the trajectory would hold 5.400e7 rows",
    },
    Case {
        id: "sweep-steps-too-many",
        files: &[],
        args: "sweep --param ks --from 300 --to 380 --steps 1000000000000",
        needle: "an axis has at most 10000000 points",
    },
    Case {
        id: "grid-overflows",
        files: &[],
        args: "sweep --param ks=300:380:4194304 --param x0=3mm:3.2mm:4194304 --param ki=12:13:4194304",
        needle: "grid = 4194304 × 4194304 × 4194304: a study has at most 2^40",
    },
    Case {
        id: "mc-samples-too-many",
        files: &[],
        args: "mc --tol ks=norm:5% --samples 18446744073709551615",
        needle: "samples = 18446744073709551615: a study has at most 2^40",
    },
    Case {
        id: "mc-summary-too-large",
        files: &[],
        args: "mc --tol ks=norm:5% --samples 1000000000000",
        needle: "runs = 1000000000000: the summary keeps every KPI value for exact percentiles",
    },
    Case {
        id: "jobs-too-many",
        files: &[],
        args: "mc --samples 100 --tol ks=norm:5% --jobs 10000",
        needle: "--jobs = 10000: at most",
    },
    Case {
        id: "params-device",
        files: &[],
        args: "params --params /dev/zero",
        needle: "--params /dev/zero: is not a regular file",
    },
    Case {
        id: "pedal-device",
        files: &[],
        args: "hil --scenario /dev/urandom",
        needle: "is not a regular file",
    },
    Case {
        id: "tolerances-device",
        files: &[],
        args: "mc --tolerances /dev/zero",
        needle: "--tolerances /dev/zero: is not a regular file",
    },
    // Issue 15: --set.
    Case {
        id: "set-unknown-name",
        files: &[],
        args: "valve --set kss=3 --out o.csv",
        needle: "--set kss=3: no such parameter; closest: valve.ks",
    },
    Case {
        id: "set-wrong-unit",
        files: &[],
        args: "valve --set x0=3kg --out o.csv",
        needle: "--set x0=3kg: valve.x0 = 3kg: unit `kg` does not fit valve.x0 [m]",
    },
    Case {
        id: "set-no-value",
        files: &[],
        args: "valve --set ks --out o.csv",
        needle: "--set ks: assignment = ks: expected PATH=VALUE",
    },
    Case {
        id: "set-out-of-range",
        files: &[],
        args: "hil --set valve.ks=-1 --out o.csv",
        needle: "--set (valve.ks = -1: must be > 0 N/m)",
    },
    Case {
        id: "set-unknown-option",
        files: &[],
        args: "valve --set valve.magnet=electret",
        needle: "unknown variant `electret`, expected `linear` or `reluctance`",
    },
    // Issue 14: plausibility.
    Case {
        id: "flag-rtol-loose",
        files: &[],
        args: "valve --rtol 0.9",
        needle: "solver.rtol = 0.9: must be in [1e-13, 1e-2]",
    },
    Case {
        id: "params-ks-absurd",
        files: &[("k.toml", "[valve]\nks = 1e300\n")],
        args: "valve --params k.toml",
        needle: "valve.ks = 1e300: must be < 100000 N/m",
    },
    Case {
        id: "sweep-values-beside-inline",
        files: &[],
        args: "sweep --param ks=1,2 --values 3,4",
        needle: "--param ks=1,2: gives its values after `=`",
    },
    Case {
        id: "sobol-too-many",
        files: &[],
        args: "mc --tol ks=norm:5% --sampling sobol --samples 4294967297",
        needle: "samples = 4294967297: sobol supports at most 2^32 runs",
    },
    Case {
        id: "tolerance-file-names-no-flag",
        files: &[("t.toml", "[tolerances]\n\"valve.ks\" = \"norm:0%\"\n")],
        args: "mc --tolerances t.toml",
        needle: "--tolerances t.toml: valve.ks = norm:0%: the tolerance must be > 0",
    },
];

fn write_files(dir: &Path, files: &[(&str, &str)]) {
    for (name, body) in files {
        let p = dir.join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, body).unwrap();
    }
}

fn split(args: &str) -> Vec<String> {
    args.split_whitespace().map(str::to_string).collect()
}

#[test]
fn every_bad_input_is_one_line_exit_2_and_leaves_nothing() {
    for case in CASES {
        let dir = tempfile::tempdir().unwrap();
        write_files(dir.path(), case.files);
        let before = entries(dir.path());
        let o = pdl_in(dir.path(), &split(case.args));
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{}: {err}", case.id);
        assert_eq!(err.trim_end().lines().count(), 1, "{}: one line, got {err}", case.id);
        assert!(
            err.contains(case.needle),
            "{}: `{}` should contain `{}`",
            case.id,
            err.trim_end(),
            case.needle
        );
        assert!(o.stdout.is_empty(), "{}: stdout {}", case.id, text(&o.stdout));
        assert_eq!(entries(dir.path()), before, "{}: files left behind", case.id);
    }
}

/// An output path that names a device is refused, and the device is still a device afterwards
/// (before this, the final rename replaced `/dev/full` with a regular file).
#[test]
#[cfg(unix)]
fn out_device_is_refused_and_left_alone() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    for dev in ["/dev/null", "/dev/full"] {
        if !Path::new(dev).exists() {
            continue;
        }
        let o = pdl_in(dir.path(), &split(&format!("valve --out {dev}")));
        assert_eq!(o.status.code(), Some(2), "{dev}");
        assert!(text(&o.stderr).contains("is not a regular file"), "{}", text(&o.stderr));
        assert!(
            std::fs::metadata(dev).unwrap().file_type().is_char_device(),
            "{dev} was replaced"
        );
    }
    // A named pipe as a study's results file.
    let fifo = dir.path().join("results.csv");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let o = pdl_in(dir.path(), &split(&format!("{MC} --samples 3 --out results.csv")));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("is not a regular file"), "{}", text(&o.stderr));
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    assert_eq!(entries(dir.path()), BTreeSet::from(["results.csv".to_string()]));
}

/// A symbolic link as `--out` is written through: the link stays, its target gets the file.
#[test]
#[cfg(unix)]
fn out_symlink_writes_the_target_and_keeps_the_link() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("real.csv"), "old").unwrap();
    std::os::unix::fs::symlink("real.csv", d.join("link.csv")).unwrap();
    let o = pdl_in(d, &split("valve --out link.csv"));
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        std::fs::symlink_metadata(d.join("link.csv"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(std::fs::read_to_string(d.join("real.csv")).unwrap().starts_with("t_s,"));
}

/// A full disk, simulated by a file-size limit (`ulimit -f`, with SIGXFSZ ignored so the write
/// fails with EFBIG as it would with ENOSPC): a run's output is not left half-written, and a
/// study stops with exit 2, keeps the rows already written and says how to go on.
#[test]
#[cfg(unix)]
fn disk_full_is_exit_2_without_a_half_written_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run = |limit_blocks: u32, args: &str| {
        let script = format!(
            "trap '' XFSZ; ulimit -f {limit_blocks}; exec \"{}\" {args}",
            env!("CARGO_BIN_EXE_pdl")
        );
        Command::new("sh")
            .current_dir(d)
            .args(["-c", &script])
            .output()
            .unwrap()
    };
    let o = run(8, "valve --dt-out-s 1e-4 --out big.csv");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(
        err.contains("--out big.csv: write failed") && err.contains("nothing was written"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(entries(d).is_empty(), "left {:?}", entries(d));

    let o = run(40, &format!("{MC} --samples 20000 --out study.csv"));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(err.contains("write failed") && err.contains("--resume"), "{err}");
    // What was written is whole rows a resume can use.
    let o = pdl_in(d, &split(&format!("{MC} --samples 20000 --out study.csv --resume")));
    assert!(o.status.success(), "{}", text(&o.stderr));
    let rows = std::fs::read_to_string(d.join("study.csv")).unwrap().lines().count();
    assert_eq!(rows, 20001);
}

/// A results file damaged between a study and its resume is reported, not silently used.
#[test]
fn damaged_results_are_detected_on_resume() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = pdl_in(d, &split(&format!("{MC} --samples 40 --out r.csv")));
    assert!(o.status.success(), "{}", text(&o.stderr));
    let full = std::fs::read_to_string(d.join("r.csv")).unwrap();
    let part: Vec<&str> = full.lines().take(21).collect();
    fn value(l: &[&str]) -> String {
        let mut v: Vec<String> = l.iter().map(|s| s.to_string()).collect();
        let f: Vec<&str> = l[5].split(',').collect();
        v[5] = format!("{},{},{},xyz,{}", f[0], f[1], f[2], f[4..].join(","));
        v.join("\n") + "\n"
    }
    fn row(l: &[&str]) -> String {
        let mut v = l.to_vec();
        v.remove(9);
        v.join("\n") + "\n"
    }
    fn header(l: &[&str]) -> String {
        l[1..].join("\n") + "\n"
    }
    fn torn(l: &[&str]) -> String {
        l[..3].join("\n") + "\n3,3,ok"
    }
    type Damage = fn(&[&str]) -> String;
    let damage: [(&str, Damage, &str); 4] = [
        ("value", value, "corrupted at line 6"),
        ("row", row, "corrupted at line 10"),
        ("header", header, "the header differs"),
        ("truncated", torn, ""),
    ];
    for (what, make, needle) in damage {
        std::fs::write(d.join("r.csv"), make(&part)).unwrap();
        let o = pdl_in(d, &split(&format!("{MC} --samples 40 --out r.csv --resume")));
        if needle.is_empty() {
            // A torn last line (a kill during a write) is dropped with a note and redone.
            assert!(o.status.success(), "{what}: {}", text(&o.stderr));
            assert!(text(&o.stderr).contains("dropped a torn last line"), "{what}");
            assert_eq!(std::fs::read_to_string(d.join("r.csv")).unwrap(), full, "{what}");
        } else {
            assert_eq!(o.status.code(), Some(2), "{what}: {}", text(&o.stderr));
            assert!(text(&o.stderr).contains(needle), "{what}: {}", text(&o.stderr));
        }
    }
    // The definition beside it is checked too.
    std::fs::write(d.join("r.csv"), part.join("\n") + "\n").unwrap();
    let o = pdl_in(
        d,
        &split("mc --tol ks=norm:6% --samples 40 --progress off --out r.csv --resume"),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("a different study"), "{}", text(&o.stderr));
    std::fs::remove_file(d.join("r.csv.study.toml")).unwrap();
    let o = pdl_in(d, &split(&format!("{MC} --samples 40 --out r.csv --resume")));
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("r.csv.study.toml is missing"),
        "{}",
        text(&o.stderr)
    );
}

/// An empty parameter file is a valid file that sets nothing: the run is the default one.
#[test]
fn empty_params_file_means_defaults() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("e.toml"), "").unwrap();
    let a = pdl_in(dir.path(), &split("valve --params e.toml --summary json"));
    let b = pdl_in(dir.path(), &split("valve --summary json"));
    assert!(a.status.success());
    let strip = |o: &Output| -> String { text(&o.stdout).lines().filter(|l| !l.contains("wall_s")).collect() };
    assert_eq!(strip(&a), strip(&b));
}

/// The table in docs/reliability.md lists exactly the cases tried here.
#[test]
fn docs_table_lists_every_case_and_only_those() {
    let doc =
        std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../docs/reliability.md")).unwrap();
    let in_doc: BTreeSet<&str> = doc
        .lines()
        .filter_map(|l| l.strip_prefix("| `"))
        .filter_map(|l| l.split('`').next())
        .collect();
    let special = [
        "out-device",
        "out-study-fifo",
        "out-symlink",
        "disk-full-run",
        "disk-full-study",
        "resume-damaged-value",
        "resume-missing-row",
        "resume-header-gone",
        "resume-torn-line",
        "resume-other-study",
        "resume-definition-missing",
        "params-empty-file",
        // Issue 14, tried by tests/issue_14_hardening.rs, the core's limits tests and Python.
        "params-not-utf8",
        "input-fifo",
        "stdout-closed",
        "signal-single-run",
        "signal-study",
        "pedal-header-huge",
        "spec-infinite",
        "resume-extra-field",
        "resume-unterminated-quote",
        "resume-nan-input",
        "resume-tampered-input",
        "resume-tampered-stream",
        "resume-unknown-status",
        "resume-crlf",
        "parquet-disk-full-at-finalisation",
        "invariant-broken",
        // Issue 18, tried by crates/pdl-cli/tests/hil.rs and crates/pdl-hil/tests/udp.rs.
        "hil-no-ecu",
        "hil-ecu-killed",
        "hil-sigterm",
        "hil-datagram-flood",
        // Issue 19, tried through FMPy by crates/pdl-py/tests/test_issue_19_fmu.py.
        "fmu-api-bad-calls",
        "fmu-braking-api-bad-calls",
        "fmu3-api-bad-calls",
    ];
    let tested: BTreeSet<&str> = CASES.iter().map(|c| c.id).chain(special).collect();
    let missing: Vec<_> = tested.difference(&in_doc).collect();
    let untested: Vec<_> = in_doc.difference(&tested).collect();
    assert!(missing.is_empty(), "cases not in docs/reliability.md: {missing:?}");
    assert!(
        untested.is_empty(),
        "rows of docs/reliability.md without a test: {untested:?}"
    );
}

/// A run the solver cannot finish exits 1 with a typed message and keeps the trajectory it
/// computed, up to the last accepted step, in `--out`.
#[test]
fn solver_fault_keeps_the_partial_trajectory() {
    for (command, steps, header) in [("valve", 60, "t_s,x_mm"), ("hil", 500, "t_s,v_kmh")] {
        solver_fault_keeps_the_partial_trajectory_of(command, steps, header);
    }
}

fn solver_fault_keeps_the_partial_trajectory_of(command: &str, steps: u64, header: &str) {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("p.toml"), format!("[solver]\nmax_steps = {steps}\n")).unwrap();
    let o = pdl_in(d, &split(&format!("{command} --params p.toml --out o.csv")));
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(err.contains(&format!("more than {steps} steps before t = ")), "{err}");
    assert!(
        err.contains("the trajectory up to t = ") && err.contains("is in o.csv"),
        "{err}"
    );
    let t_fail: f64 = err
        .split("before t = ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .trim_end_matches(';')
        .parse()
        .unwrap();
    let csv = std::fs::read_to_string(d.join("o.csv")).unwrap();
    assert!(csv.starts_with(header), "{command}: {}", &csv[..40]);
    let last_t: f64 = csv.lines().last().unwrap().split(',').next().unwrap().parse().unwrap();
    assert!(
        last_t > 0.1 && last_t <= t_fail + 1e-12,
        "last row at {last_t} s, failure at {t_fail} s"
    );
    assert_eq!(entries(d), BTreeSet::from(["o.csv".to_string(), "p.toml".to_string()]));
}
