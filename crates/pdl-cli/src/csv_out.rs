//! The valve trajectory as CSV: rows on a fixed grid from the dense output, plus a row at every
//! event (the state just after its reset).
//!
//! During the run the recorder only keeps `(t, y, mode)`; rows are formatted and written after
//! it, so the run's `wall_s` measures the simulation, not the output.

use std::io::Write;

use pdl_core::solver::{DenseOutput, Recorder};
use pdl_core::system::Vector;
use pdl_core::system::valve::{V, VW, ValveMode, ValveSystem, X};

/// Column names, in order.
pub const HEADER: &str = "t_s,x_mm,v_mm_s,pm_mpa,pw_mpa,dp_mpa,q_cm3_s,i_ma,mode";

/// Collects trajectory samples for CSV output.
pub struct CsvRecorder {
    dt_s: f64,
    next_index: u64,
    t_origin: f64,
    rows: Vec<(f64, Vector<4>, ValveMode)>,
}

impl CsvRecorder {
    /// A recorder sampling every `dt_s` seconds over a run of `t_end_s` seconds.
    pub fn new(dt_s: f64, t_end_s: f64) -> Self {
        let expected = (t_end_s / dt_s).ceil().min(1e7) as usize + 16;
        CsvRecorder {
            dt_s,
            next_index: 0,
            t_origin: 0.0,
            rows: Vec::with_capacity(expected),
        }
    }

    /// Write the rows, each prefixed by `case,` when `case` is given.
    pub fn write_to<W: Write>(&self, sys: &ValveSystem, out: &mut W, case: Option<&str>) -> std::io::Result<()> {
        let prefix = case.map(|c| format!("{c},")).unwrap_or_default();
        for (t, y, mode) in &self.rows {
            let t = *t;
            let pm = sys.pm_pa(t);
            let pw = sys.pw_pa(y[VW], mode.segment);
            writeln!(
                out,
                "{prefix}{t},{},{},{},{},{},{},{},{}",
                y[X] * 1e3,
                y[V] * 1e3,
                pm * 1e-6,
                pw * 1e-6,
                (pm - pw) * 1e-6,
                sys.flow_m3_s(t, y, mode) * 1e6,
                sys.current_a(t) * 1e3,
                mode.core_name()
            )?;
        }
        Ok(())
    }
}

impl Recorder<4, ValveMode> for CsvRecorder {
    fn on_start(&mut self, t: f64, _y: &Vector<4>, _mode: &ValveMode) {
        self.t_origin = t;
        self.next_index = 0;
    }

    fn on_step(&mut self, mode: &ValveMode, dense: &dyn DenseOutput<4>) {
        loop {
            // Multiply rather than accumulate, so the grid does not drift.
            let t = self.t_origin + self.next_index as f64 * self.dt_s;
            if t > dense.t1() {
                break;
            }
            self.rows.push((t, dense.eval(t), *mode));
            self.next_index += 1;
        }
    }

    fn on_event(&mut self, t: f64, _kind: usize, _before: &Vector<4>, after: &Vector<4>, mode: &ValveMode) {
        self.rows.push((t, *after, *mode));
    }
}
