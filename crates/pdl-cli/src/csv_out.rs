//! The valve trajectory as CSV: rows on a fixed grid from the dense output, plus a row at every
//! event (the state just after its reset).

use std::io::Write;

use pdl_core::solver::{DenseOutput, Recorder};
use pdl_core::system::Vector;
use pdl_core::system::valve::{V, VW, ValveMode, ValveSystem, X};

/// Column names, in order.
pub const HEADER: &str = "t_s,x_mm,v_mm_s,pm_mpa,pw_mpa,dp_mpa,q_cm3_s,i_ma,mode";

/// Streams trajectory rows to a writer; the first I/O error is kept and reported at the end.
pub struct CsvRecorder<'a, W: Write> {
    sys: &'a ValveSystem,
    out: &'a mut W,
    /// Prefix of every row (the case label and a comma), empty for a single run.
    prefix: String,
    dt_s: f64,
    next_index: u64,
    t_origin: f64,
    pub error: Option<std::io::Error>,
}

impl<'a, W: Write> CsvRecorder<'a, W> {
    /// A recorder sampling every `dt_s` seconds; `case` labels rows of a multi-case file.
    pub fn new(sys: &'a ValveSystem, out: &'a mut W, dt_s: f64, case: Option<&str>) -> Self {
        CsvRecorder {
            sys,
            out,
            prefix: case.map(|c| format!("{c},")).unwrap_or_default(),
            dt_s,
            next_index: 0,
            t_origin: 0.0,
            error: None,
        }
    }

    fn row(&mut self, t: f64, y: &Vector<4>, mode: &ValveMode) {
        if self.error.is_some() {
            return;
        }
        let pm = self.sys.pm_pa(t);
        let pw = self.sys.pw_pa(y[VW], mode.segment);
        let q = self.sys.flow_m3_s(t, y, mode);
        let i = self.sys.current_a(t);
        let r = writeln!(
            self.out,
            "{}{},{},{},{},{},{},{},{},{}",
            self.prefix,
            t,
            y[X] * 1e3,
            y[V] * 1e3,
            pm * 1e-6,
            pw * 1e-6,
            (pm - pw) * 1e-6,
            q * 1e6,
            i * 1e3,
            mode.core_name()
        );
        if let Err(e) = r {
            self.error = Some(e);
        }
    }

    fn next_sample_t(&self) -> f64 {
        // Multiply rather than accumulate, so the grid does not drift.
        self.t_origin + self.next_index as f64 * self.dt_s
    }
}

impl<W: Write> Recorder<4, ValveMode> for CsvRecorder<'_, W> {
    fn on_start(&mut self, t: f64, _y: &Vector<4>, _mode: &ValveMode) {
        self.t_origin = t;
        self.next_index = 0;
    }

    fn on_step(&mut self, mode: &ValveMode, dense: &dyn DenseOutput<4>) {
        loop {
            let t = self.next_sample_t();
            if t > dense.t1() {
                break;
            }
            let y = dense.eval(t);
            self.row(t, &y, mode);
            self.next_index += 1;
        }
    }

    fn on_event(&mut self, t: f64, _kind: usize, _before: &Vector<4>, after: &Vector<4>, mode: &ValveMode) {
        self.row(t, after, mode);
    }
}
