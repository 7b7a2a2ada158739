//! Measured valve traces for the dynamic fit (docs/model.md §10.7): the inlet pressure and coil
//! current a bench applied and the wheel pressure it measured, and the valve simulated on the
//! same inputs, sampled at the same instants.

use crate::error::{ParamError, PdlError};
use crate::params::{Params, Profile};
use crate::solver::{DenseOutput, Recorder};
use crate::system::Vector;
use crate::system::valve::{VW, ValveMode, ValveSystem};

/// The columns a trace file must hold (others, e.g. everything `pdl valve --out` writes, are
/// ignored).
pub const TRACE_COLUMNS: [&str; 4] = ["t_s", "pm_mpa", "i_ma", "pw_mpa"];

/// Fewest rows a trace may have: a fit of a handful of parameters on fewer samples is not one.
pub const MIN_TRACE_ROWS: usize = 10;

/// Most rows all traces of one fit may hold together: the fit keeps a residual per row for every
/// point of a Jacobian (up to [`super::MAX_FIT_PARAMS`] + 1), 2·10⁶ rows are 270 MB.
pub const MAX_TRACE_ROWS: usize = 2_000_000;

/// The identification experiments of docs/model.md §10.7, on `base`'s valve: the fig7 ramp at
/// 140 mA, fig9's 3 MPa at 190 mA, and 4 MPa with the current ramped down from 200 to 150 mA at
/// 0.9-1.0 s (the core re-seats and modulates again); 1.5 s each. Together they set the static
/// law at three currents (`K_i` and `x_0` apart) and excite the core's dynamics.
pub fn identification_experiments(base: &Params) -> Vec<Params> {
    let with = |pm_pa: f64, current_a: Profile| {
        let mut p = base.clone();
        p.inputs.pm_pa = Profile::paper_ramp(pm_pa);
        p.inputs.current_a = current_a;
        p.inputs.t_end_s = 1.5;
        p
    };
    vec![
        with(3.5e6, Profile::Constant { value: 0.14 }),
        with(3e6, Profile::Constant { value: 0.19 }),
        with(
            4e6,
            Profile::Ramp {
                t_start_s: 0.9,
                t_end_s: 1.0,
                from: 0.2,
                to: 0.15,
            },
        ),
    ]
}

/// One measured trace: what the bench applied (`p_m(t)`, `I(t)`) and measured (`p_w(t)`).
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredTrace {
    /// Where it came from (a file name, or `trace 0`), for messages and reports.
    pub name: String,
    /// Sample times (s), from 0 on, non-decreasing (an instant may repeat, as at an event row of
    /// `pdl valve --out`).
    pub t_s: Vec<f64>,
    /// Inlet (master-cylinder) pressure applied (Pa).
    pub pm_pa: Vec<f64>,
    /// Coil current applied (A).
    pub current_a: Vec<f64>,
    /// Wheel pressure measured (Pa).
    pub pw_pa: Vec<f64>,
}

impl MeasuredTrace {
    /// A trace from columns in the file's units (s, MPa, mA, MPa), checked: at least
    /// [`MIN_TRACE_ROWS`] rows of equal length, finite, time from ≥ 0 and non-decreasing over a
    /// span > 0, pressures within ±100 MPa (inlet ≥ 0), current in [0, 10 A]. Errors name the
    /// trace and the row (0-based).
    pub fn from_columns(
        name: &str,
        t_s: &[f64],
        pm_mpa: &[f64],
        i_ma: &[f64],
        pw_mpa: &[f64],
    ) -> Result<MeasuredTrace, ParamError> {
        let bad = |row: Option<usize>, message: String| {
            let at = row.map_or(String::new(), |r| format!("row {r}: "));
            crate::csv_in::parse_error(name, format!("{at}{message}"))
        };
        let n = t_s.len();
        for (column, len) in [("pm_mpa", pm_mpa.len()), ("i_ma", i_ma.len()), ("pw_mpa", pw_mpa.len())] {
            if len != n {
                return Err(bad(
                    None,
                    format!("{column} has {len} values, t_s {n}; they must be equally long"),
                ));
            }
        }
        if n < MIN_TRACE_ROWS {
            return Err(bad(
                None,
                format!("{n} rows; a trace needs at least {MIN_TRACE_ROWS} samples of t_s,pm_mpa,i_ma,pw_mpa"),
            ));
        }
        for k in 0..n {
            let row = [t_s[k], pm_mpa[k], i_ma[k], pw_mpa[k]];
            if let Some(c) = row.iter().position(|v| !v.is_finite()) {
                return Err(bad(
                    Some(k),
                    format!("{} is {}, not a finite number", TRACE_COLUMNS[c], row[c]),
                ));
            }
            if t_s[k] < 0.0 || (k > 0 && t_s[k] < t_s[k - 1]) {
                return Err(bad(
                    Some(k),
                    format!("t_s {} must be ≥ 0 and not before the previous row's", t_s[k]),
                ));
            }
            if !(0.0..=100.0).contains(&pm_mpa[k]) {
                return Err(bad(Some(k), format!("pm_mpa {} must be in [0, 100] MPa", pm_mpa[k])));
            }
            if !(0.0..=1e4).contains(&i_ma[k]) {
                return Err(bad(Some(k), format!("i_ma {} must be in [0, 10000] mA", i_ma[k])));
            }
            if pw_mpa[k].abs() > 100.0 {
                return Err(bad(Some(k), format!("pw_mpa {} must be within ±100 MPa", pw_mpa[k])));
            }
        }
        if t_s[n - 1] <= t_s[0] {
            return Err(bad(None, format!("t_s spans no time ({} s throughout)", t_s[0])));
        }
        Ok(MeasuredTrace {
            name: name.to_string(),
            t_s: t_s.to_vec(),
            pm_pa: pm_mpa.iter().map(|v| v * 1e6).collect(),
            current_a: i_ma.iter().map(|v| v * 1e-3).collect(),
            pw_pa: pw_mpa.iter().map(|v| v * 1e6).collect(),
        })
    }

    /// Parse a trace file: a header holding `t_s,pm_mpa,i_ma,pw_mpa` (in any order, other
    /// columns ignored), then rows; checked as [`MeasuredTrace::from_columns`], errors naming
    /// `source_name` and the line.
    pub fn from_csv(text: &str, source_name: &str) -> Result<MeasuredTrace, ParamError> {
        Ok(Self::read_csv(text, source_name)?.1)
    }

    /// [`MeasuredTrace::from_csv`], with the file's four columns as written (s, MPa, mA, MPa).
    pub fn read_csv(text: &str, source_name: &str) -> Result<([Vec<f64>; 4], MeasuredTrace), ParamError> {
        let rows = crate::csv_in::named_columns(text, source_name, &TRACE_COLUMNS)?;
        let column = |c: usize| rows.iter().map(|(_, r)| r[c]).collect::<Vec<f64>>();
        let columns = [column(0), column(1), column(2), column(3)];
        let trace = MeasuredTrace::from_columns(source_name, &columns[0], &columns[1], &columns[2], &columns[3])
            .map_err(|e| match e {
                // Rows are counted from the header on in a file: name the line, as every reader does.
                ParamError::Parse { source_name, message } => {
                    let message = match message.strip_prefix("row ").and_then(|m| m.split_once(": ")) {
                        Some((k, rest)) => match k.parse::<usize>() {
                            Ok(k) => format!("line {}: {rest}", rows[k].0),
                            Err(_) => message,
                        },
                        None => message,
                    };
                    ParamError::Parse { source_name, message }
                }
                other => other,
            })?;
        Ok((columns, trace))
    }

    /// A synthetic measurement: the valve run of `params` (its inputs, its valve) sampled every
    /// `dt_s` and at every event, `p_w` with Gaussian noise of `noise_pa` (one standard deviation)
    /// drawn from stream `i` of `seed` for sample `i`. What an identification experiment would
    /// record of a known valve: the way to learn what a fit can recover before a bench is booked.
    pub fn synthetic(
        name: &str,
        params: &Params,
        dt_s: f64,
        noise_pa: f64,
        seed: u64,
    ) -> Result<MeasuredTrace, PdlError> {
        if !(noise_pa.is_finite() && noise_pa >= 0.0) {
            return Err(ParamError::invalid("noise", noise_pa, "must be a finite number ≥ 0 Pa").into());
        }
        crate::trace::ValveTrace::check_size(
            dt_s,
            params.inputs.t_end_s,
            crate::limits::MAX_TRACE_BYTES,
            "dt_s",
            "a coarser dt_s",
        )?;
        let run = crate::valve_run::simulate_traced(params, dt_s, &mut ());
        run.run?;
        let c = &run.columns;
        let normal = crate::batch::design::Distribution::Norm {
            mean: 0.0,
            sd: noise_pa * 1e-6,
        };
        let n = c.t_s.len() as u64;
        let pw: Vec<f64> = (0..n)
            .map(|i| {
                let u = crate::batch::sampling::unit_point(crate::batch::Sampling::Random, seed, i, n, 1)[0];
                c.pw_mpa[i as usize] + if noise_pa > 0.0 { normal.quantile(u) } else { 0.0 }
            })
            .collect();
        Ok(MeasuredTrace::from_columns(name, &c.t_s, &c.pm_mpa, &c.i_ma, &pw)?)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether there are no samples (never, once checked).
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// `base` driven by this trace's inputs: `p_m(t)` and `I(t)` as linear tables through the
    /// samples (an instant that repeats keeps its first row), held before the first and after
    /// the last; the run ends at the last sample. The valve starts from the model's initial
    /// state (core on its seat, caliper empty) at t = 0, so a trace should start at rest.
    pub fn params(&self, base: &Params) -> Params {
        let table = |values: &[f64]| {
            let mut points: Vec<[f64; 2]> = Vec::with_capacity(values.len());
            for (&t, &v) in self.t_s.iter().zip(values) {
                if points.last().is_none_or(|last| t > last[0]) {
                    points.push([t, v]);
                }
            }
            Profile::Table { points }
        };
        let mut p = base.clone();
        p.inputs.pm_pa = table(&self.pm_pa);
        p.inputs.current_a = table(&self.current_a);
        p.inputs.t_end_s = self.t_s[self.len() - 1];
        p
    }

    /// The wheel pressure of the valve `params` describes, driven by this trace's inputs
    /// ([`MeasuredTrace::params`]), at each of the trace's instants (Pa).
    pub fn simulate_pw_pa(&self, params: &Params) -> Result<Vec<f64>, PdlError> {
        let p = self.params(params);
        p.validate()?;
        let sys = ValveSystem::new(&p);
        let mut at = SampleAt {
            sys: &sys,
            times: &self.t_s,
            pw_pa: Vec::with_capacity(self.len()),
        };
        crate::valve_run::simulate_system(&sys, &p, &mut at)?;
        // The run ends on the last instant, so every instant has been sampled.
        debug_assert_eq!(at.pw_pa.len(), self.len());
        Ok(at.pw_pa)
    }
}

/// Samples `p_w` at given instants from the solver's dense output.
struct SampleAt<'a> {
    sys: &'a ValveSystem,
    times: &'a [f64],
    pw_pa: Vec<f64>,
}

impl Recorder<4, ValveMode> for SampleAt<'_> {
    fn on_start(&mut self, t: f64, y: &Vector<4>, mode: &ValveMode) {
        while let Some(&tk) = self.times.get(self.pw_pa.len()) {
            if tk > t {
                break;
            }
            self.pw_pa.push(self.sys.pw_pa(y[VW], mode.segment));
        }
    }

    fn on_step(&mut self, mode: &ValveMode, dense: &dyn DenseOutput<4>) {
        while let Some(&tk) = self.times.get(self.pw_pa.len()) {
            if tk > dense.t1() {
                break;
            }
            self.pw_pa.push(self.sys.pw_pa(dense.eval(tk)[VW], mode.segment));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn synthetic(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 1e-3).collect();
        let pm = t.iter().map(|&t| (t * 20.0).min(3.0)).collect();
        (t, pm, vec![140.0; n], vec![0.0; n])
    }

    #[test]
    fn a_trace_of_pdl_s_own_run_is_reproduced_at_its_instants() {
        // The valve's own run, sampled at 1 ms, then read back as a measured trace: the
        // simulation on the tabulated inputs matches it to the interpolation of the inputs.
        let p = Params::default();
        let run = crate::valve_run::simulate_traced(&p, 1e-3, &mut ());
        run.run.unwrap();
        let c = &run.columns;
        let tr = MeasuredTrace::from_columns("own", &c.t_s, &c.pm_mpa, &c.i_ma, &c.pw_mpa).unwrap();
        let pw = tr.simulate_pw_pa(&p).unwrap();
        assert_eq!(pw.len(), tr.len());
        let worst = pw.iter().zip(&tr.pw_pa).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        // The ramp's kinks fall on the 1 ms grid, so the table is the ramp: the same run but
        // for the solver's steps (the table's breakpoints every 1 ms), about rtol of 3.5 MPa.
        assert!(worst < 3e3, "worst {worst} Pa");
        // A different valve is not it.
        let mut weak = p.clone();
        weak.valve.ki *= 0.96;
        let pw_weak = tr.simulate_pw_pa(&weak).unwrap();
        let moved = pw_weak
            .iter()
            .zip(&tr.pw_pa)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(moved > 30.0 * worst.max(100.0), "moved {moved} Pa");
    }

    #[test]
    fn bad_traces_are_refused_by_row_and_column() {
        let (t, pm, i, pw) = synthetic(20);
        assert!(MeasuredTrace::from_columns("f", &t, &pm, &i, &pw).is_ok());
        let e = MeasuredTrace::from_columns("f", &t[..5], &pm[..5], &i[..5], &pw[..5]).unwrap_err();
        assert!(e.to_string().contains("at least 10"), "{e}");
        let mut back = t.clone();
        back[7] = 0.001;
        let e = MeasuredTrace::from_columns("f", &back, &pm, &i, &pw).unwrap_err();
        assert!(e.to_string().contains("row 7: t_s"), "{e}");
        let mut nan = pw.clone();
        nan[3] = f64::NAN;
        let e = MeasuredTrace::from_columns("f", &t, &pm, &i, &nan).unwrap_err();
        assert!(e.to_string().contains("row 3: pw_mpa is NaN"), "{e}");
        let e = MeasuredTrace::from_columns("f", &t, &pm, &i[..19], &pw).unwrap_err();
        assert!(e.to_string().contains("equally long"), "{e}");
        let e = MeasuredTrace::from_csv("t_s,pm_mpa,pw_mpa\n0,0,0\n", "a.csv").unwrap_err();
        assert!(e.to_string().contains("a.csv: line 1: no column `i_ma`"), "{e}");
        let mut text = String::from("t_s,pm_mpa,i_ma,pw_mpa\n");
        for k in 0..12 {
            text.push_str(&format!(
                "{},{},140,{}\n",
                k as f64 * 1e-3,
                if k == 9 { -1.0 } else { 1.0 },
                0.0
            ));
        }
        let e = MeasuredTrace::from_csv(&text, "a.csv").unwrap_err();
        assert!(e.to_string().contains("a.csv: line 11: pm_mpa -1"), "{e}");
    }
}
