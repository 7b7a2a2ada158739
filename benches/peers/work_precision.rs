//! Work-precision of pdl's methods and of diffsol's on the same model: for each tolerance, the
//! time per trajectory (min / median / max over repeats) and the error against a tight reference
//! on the quantities users read (`p_w(t)` RMS on a 1 ms grid, final `Δp`, valve openings and their
//! times, stopping distance). One JSON object per line on stdout, read by
//! `benches/peers/work_precision.py`, which adds scipy and writes the table and the plot.
//!
//! `cargo run --release -p pdl-benches --bin pdl-peers -- --case fig7 --repeats 20`

use std::time::Instant;

use pdl_benches::diffsol_peer::{self, DiffsolMethod, Tolerance};
use pdl_core::params::{Method, Params, SolverParams};
use pdl_core::scenario::BrakingScenario;
use pdl_core::solver::{self, DenseOutput, Recorder};
use pdl_core::system::braking::{BrakingSystem, N as HIL_N, ix as hil_state};
use pdl_core::system::valve::{VW, ValveSystem, event};
use pdl_core::system::{HybridSystem, Vector};

/// What one run gave, reduced to what is compared.
struct Outcome {
    /// `p_w` on the sample grid (Pa), as far as the run reached.
    pw_pa: Vec<f64>,
    /// Lift-off times (s).
    lift_offs_s: Vec<f64>,
    /// Final `p_m − p_w` (Pa).
    dp_final_pa: f64,
    /// Final distance travelled (m); NaN for the valve.
    distance_m: f64,
    /// Accepted steps.
    steps: u64,
}

/// A solver under test.
#[derive(Clone, Copy)]
enum Solver {
    Pdl(Method),
    Diffsol(DiffsolMethod),
}

impl Solver {
    fn name(self) -> String {
        match self {
            Solver::Pdl(m) => format!("pdl-{}", m.name()),
            Solver::Diffsol(m) => m.name().to_string(),
        }
    }
}

/// The two benchmark cases behind one interface.
trait Case<const N: usize>: HybridSystem<N> {
    fn pw_pa(&self, t: f64, y: &Vector<N>, mode: &Self::Mode) -> f64;
    fn pm_at(&self, t: f64) -> f64;
    fn distance_m(&self, y: &Vector<N>) -> f64;
}

impl Case<4> for ValveSystem {
    fn pw_pa(&self, _t: f64, y: &Vector<4>, mode: &Self::Mode) -> f64 {
        ValveSystem::pw_pa(self, y[VW], mode.segment)
    }
    fn pm_at(&self, t: f64) -> f64 {
        self.pm_pa(t)
    }
    fn distance_m(&self, _y: &Vector<4>) -> f64 {
        f64::NAN
    }
}

impl Case<HIL_N> for BrakingSystem {
    fn pw_pa(&self, t: f64, y: &Vector<HIL_N>, mode: &Self::Mode) -> f64 {
        self.snapshot(t, y, mode).pw_pa
    }
    fn pm_at(&self, t: f64) -> f64 {
        self.pm_pa(t)
    }
    fn distance_m(&self, y: &Vector<HIL_N>) -> f64 {
        y[hil_state::DIST]
    }
}

/// Samples `p_w` on the grid from pdl's dense output and logs lift-offs.
struct Sampler<'a, C> {
    case: &'a C,
    grid: &'a [f64],
    next: usize,
    pw_pa: Vec<f64>,
    lift_offs_s: Vec<f64>,
}

impl<C: Case<N>, const N: usize> Recorder<N, C::Mode> for Sampler<'_, C> {
    fn on_start(&mut self, t: f64, y: &Vector<N>, mode: &C::Mode) {
        while self.next < self.grid.len() && self.grid[self.next] <= t {
            self.pw_pa.push(self.case.pw_pa(t, y, mode));
            self.next += 1;
        }
    }
    fn on_step(&mut self, mode: &C::Mode, dense: &dyn DenseOutput<N>) {
        while self.next < self.grid.len() && self.grid[self.next] <= dense.t1() {
            let t = self.grid[self.next];
            self.pw_pa.push(self.case.pw_pa(t, &dense.eval(t), mode));
            self.next += 1;
        }
    }
    fn on_event(&mut self, t: f64, kind: usize, _: &Vector<N>, _: &Vector<N>, _: &C::Mode) {
        if kind == event::LIFT_OFF {
            self.lift_offs_s.push(t);
        }
    }
}

fn run<C: Case<N>, const N: usize>(
    case: &C,
    y0: Vector<N>,
    t_end: f64,
    base: &SolverParams,
    solver: Solver,
    rtol: f64,
    grid: &[f64],
) -> Result<Outcome, String> {
    match solver {
        Solver::Pdl(method) => {
            let opts = SolverParams {
                method,
                rtol,
                atol: rtol,
                ..base.clone()
            };
            let mut rec = Sampler {
                case,
                grid,
                next: 0,
                pw_pa: Vec::with_capacity(grid.len()),
                lift_offs_s: Vec::new(),
            };
            let sol = solver::integrate(case, 0.0, y0, t_end, &opts, &mut rec).map_err(|f| f.error.to_string())?;
            Ok(Outcome {
                dp_final_pa: case.pm_at(sol.t) - case.pw_pa(sol.t, &sol.y, &sol.mode),
                distance_m: case.distance_m(&sol.y),
                pw_pa: rec.pw_pa,
                lift_offs_s: rec.lift_offs_s,
                steps: sol.stats.accepted,
            })
        }
        Solver::Diffsol(method) => {
            let r = diffsol_peer::integrate(case, 0.0, y0, t_end, Tolerance { rtol, atol: rtol }, method, grid)?;
            Ok(Outcome {
                dp_final_pa: case.pm_at(r.t) - case.pw_pa(r.t, &r.y, &r.mode),
                distance_m: case.distance_m(&r.y),
                pw_pa: r
                    .samples
                    .iter()
                    .zip(grid)
                    .map(|((y, m), &t)| case.pw_pa(t, y, m))
                    .collect(),
                lift_offs_s: r
                    .event_log
                    .iter()
                    .filter(|(_, k)| *k == event::LIFT_OFF)
                    .map(|(t, _)| *t)
                    .collect(),
                steps: r.steps as u64,
            })
        }
    }
}

fn rms_diff(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()).max(1);
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / n as f64).sqrt()
}

/// The largest gap between matched lift-off times, or NaN when the counts differ.
fn lift_off_error_s(a: &[f64], b: &[f64]) -> f64 {
    if a.len() != b.len() {
        return f64::NAN;
    }
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

struct Args {
    case: String,
    /// Where to write the reference `p_w` on the grid (`t_s,pw_pa`), for the Python peers.
    reference_out: Option<String>,
    rtols: Vec<f64>,
    repeats: usize,
    solvers: Vec<Solver>,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        case: "fig7".into(),
        reference_out: None,
        rtols: vec![1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9],
        repeats: 10,
        solvers: Method::ALL
            .iter()
            .map(|&m| Solver::Pdl(m))
            .chain(DiffsolMethod::ALL.iter().map(|&m| Solver::Diffsol(m)))
            .collect(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--case" => args.case = value()?,
            "--reference-out" => args.reference_out = Some(value()?),
            "--repeats" => args.repeats = value()?.parse().map_err(|e| format!("--repeats: {e}"))?,
            "--rtols" => {
                args.rtols = value()?
                    .split(',')
                    .map(|s| s.parse().map_err(|e| format!("--rtols {s}: {e}")))
                    .collect::<Result<_, _>>()?
            }
            "--solvers" => {
                let names = value()?;
                let all = args.solvers.clone();
                args.solvers = names
                    .split(',')
                    .map(|n| {
                        all.iter()
                            .copied()
                            .find(|s| s.name() == n)
                            .ok_or(format!("--solvers: unknown `{n}`"))
                    })
                    .collect::<Result<_, _>>()?;
            }
            other => {
                return Err(format!(
                    "unknown flag `{other}` (allowed: --case fig7|mild, --rtols, --repeats, --solvers, --reference-out)"
                ));
            }
        }
    }
    Ok(args)
}

fn study<C: Case<N>, const N: usize>(case: &C, y0: Vector<N>, p: &Params, args: &Args) {
    let t_end = p.inputs.t_end_s;
    let grid: Vec<f64> = (0..)
        .map(|k| k as f64 * 1e-3)
        .take_while(|t| *t <= t_end + 1e-12)
        .collect();
    let reference = run(case, y0, t_end, &p.solver, Solver::Pdl(Method::Rodas4), 1e-10, &grid).expect("reference run");
    if let Some(path) = &args.reference_out {
        let mut csv = String::from("t_s,pw_pa\n");
        for (t, pw) in grid.iter().zip(&reference.pw_pa) {
            csv.push_str(&format!("{t:e},{pw:e}\n"));
        }
        std::fs::write(path, csv).unwrap_or_else(|e| panic!("--reference-out {path}: {e}"));
    }
    // The reference cross-checked by independent integrators on the same model.
    for method in [DiffsolMethod::Bdf, DiffsolMethod::Esdirk34, DiffsolMethod::Tsit45] {
        if let Ok(check) = run(case, y0, t_end, &p.solver, Solver::Diffsol(method), 1e-10, &grid) {
            println!(
                "{{\"case\":\"{}\",\"reference_check\":\"{} 1e-10\",\"pw_rms_pa\":{:e},\"dp_final_pa\":{:e},\"distance_m\":{:e}}}",
                args.case,
                method.name(),
                rms_diff(&check.pw_pa, &reference.pw_pa),
                (check.dp_final_pa - reference.dp_final_pa).abs(),
                (check.distance_m - reference.distance_m).abs(),
            );
        }
    }
    for &solver in &args.solvers {
        for &rtol in &args.rtols {
            let name = solver.name();
            // The errors from one run sampled on the grid; the times from runs that sample
            // nothing, so they measure the solver and not the output.
            let o = match run(case, y0, t_end, &p.solver, solver, rtol, &grid) {
                Ok(o) => o,
                Err(e) => {
                    let msg = e.replace('"', "'");
                    println!(
                        "{{\"case\":\"{}\",\"solver\":\"{name}\",\"rtol\":{rtol:e},\"error\":\"{msg}\"}}",
                        args.case
                    );
                    continue;
                }
            };
            let mut times: Vec<f64> = (0..args.repeats.max(1))
                .map(|_| {
                    let start = Instant::now();
                    let r = run(case, y0, t_end, &p.solver, solver, rtol, &[]);
                    let dt = start.elapsed().as_secs_f64();
                    std::hint::black_box(r.map(|o| o.dp_final_pa).ok());
                    dt
                })
                .collect();
            times.sort_by(f64::total_cmp);
            println!(
                "{{\"case\":\"{}\",\"solver\":\"{name}\",\"rtol\":{rtol:e},\"steps\":{},\"pw_rms_pa\":{:e},\"dp_final_pa\":{:e},\
                 \"openings\":{},\"openings_ref\":{},\"lift_off_err_s\":{:e},\"distance_err_m\":{:e},\"t_min_s\":{:e},\"t_med_s\":{:e},\"t_max_s\":{:e},\"repeats\":{}}}",
                args.case,
                o.steps,
                rms_diff(&o.pw_pa, &reference.pw_pa),
                (o.dp_final_pa - reference.dp_final_pa).abs(),
                o.lift_offs_s.len(),
                reference.lift_offs_s.len(),
                lift_off_error_s(&o.lift_offs_s, &reference.lift_offs_s),
                (o.distance_m - reference.distance_m).abs(),
                times[0],
                times[times.len() / 2],
                times[times.len() - 1],
                times.len(),
            );
        }
    }
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    match args.case.as_str() {
        "fig7" => {
            let p = Params::default();
            let sys = ValveSystem::new(&p);
            study(&sys, sys.initial_state(), &p, &args);
        }
        "mild" => {
            let p = BrakingScenario::Mild.params(&Params::default());
            let sys = BrakingSystem::new(&p);
            study(&sys, sys.initial_state(), &p, &args);
        }
        other => {
            eprintln!("error: --case `{other}`: allowed fig7, mild");
            std::process::exit(2);
        }
    }
}
