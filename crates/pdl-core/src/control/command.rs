//! What the ECU sends the plant at each sample (docs/model.md §10.9): the actuators' commands for
//! the coming ECU period and the ECU's report. The plant's side of the split reads nothing else
//! of the ECU, whether the ECU runs in the plant's process or across a bus (docs/hil.md).

/// Most timed changes a valve's command carries within one ECU period: a PWM edge, or the two
/// edges of an outlet pulse shorter than a period.
pub const MAX_EDGES: usize = 2;

/// A valve's electrical command over one ECU period: its level from the sample on, then up to
/// [`MAX_EDGES`] changes at given times within the period, in time order (the edges an ECU's
/// output-compare timers produce, which a HIL bench's I/O time-stamps).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timed<T> {
    /// Level from the sample on.
    pub level: T,
    /// `(time (s), level after it)`; the first `count` are used.
    pub edges: [(f64, T); MAX_EDGES],
    /// How many of `edges` are used.
    pub count: usize,
}

impl<T: Copy + PartialEq> Timed<T> {
    /// A level held over the whole period.
    pub fn steady(level: T) -> Self {
        Timed {
            level,
            edges: [(f64::INFINITY, level); MAX_EDGES],
            count: 0,
        }
    }

    /// The used edges.
    pub fn edges(&self) -> &[(f64, T)] {
        &self.edges[..self.count]
    }

    /// Append an edge at `t_s` to `level`; `false` if the command already holds [`MAX_EDGES`].
    pub fn push(&mut self, t_s: f64, level: T) -> bool {
        if self.count == MAX_EDGES {
            return false;
        }
        self.edges[self.count] = (t_s, level);
        self.count += 1;
        true
    }

    /// The level at the end of the period, after every edge.
    pub fn final_level(&self) -> T {
        self.edges().last().map_or(self.level, |e| e.1)
    }
}

/// One ECU period's command and report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Inlet coil current command (A): 0 de-energises the normally open inlet.
    pub inlet_current_a: Timed<f64>,
    /// Outlet valve command (true = energised, open); it acts `outlet.delay_s` later.
    pub outlet_open: Timed<bool>,
    /// Motor regenerative torque request on the motor shaft (N·m, ≥ 0).
    pub torque_request_nm: f64,
    /// The return pump runs.
    pub pump_on: bool,
    /// The ECU's report, for the plant's KPIs only: its estimate of the wheel pressure (Pa),
    /// NaN if it keeps none.
    pub pw_estimate_pa: f64,
    /// The ECU's report: it is releasing pressure through the outlet (the inlet current then
    /// holds the inlet shut and is not a modulating one).
    pub releasing: bool,
}

impl Command {
    /// The valves' and the motor's safe state (docs/hil.md): inlet de-energised (open), outlet
    /// shut, no motor torque, pump off: the driver brakes through the hydraulics alone.
    pub const SAFE: Command = Command {
        inlet_current_a: Timed {
            level: 0.0,
            edges: [(f64::INFINITY, 0.0); MAX_EDGES],
            count: 0,
        },
        outlet_open: Timed {
            level: false,
            edges: [(f64::INFINITY, false); MAX_EDGES],
            count: 0,
        },
        torque_request_nm: 0.0,
        pump_on: false,
        pw_estimate_pa: f64::NAN,
        releasing: false,
    };

    /// The command held over a further period: every level where this one ends, no edges (what
    /// a plant applies while a command is missing, before its watchdog acts).
    pub fn held(&self) -> Command {
        Command {
            inlet_current_a: Timed::steady(self.inlet_current_a.final_level()),
            outlet_open: Timed::steady(self.outlet_open.final_level()),
            ..*self
        }
    }

    /// Check a command for the period `[t_s, t_next_s)`: finite values, a current within
    /// `[0, i_max_a]`, a torque within `[0, t_max_nm]`, edges in time order strictly inside the
    /// period. The error names the field, its value and what is allowed.
    pub fn check(&self, t_s: f64, t_next_s: f64, i_max_a: f64, t_max_nm: f64) -> Result<(), String> {
        let current = |name: &str, i: f64| {
            if i.is_finite() && (0.0..=i_max_a).contains(&i) {
                Ok(())
            } else {
                Err(format!("{name} = {i} A: must be in [0, {i_max_a}] A"))
            }
        };
        current("inlet_current_a", self.inlet_current_a.level)?;
        for &(_, i) in self.inlet_current_a.edges() {
            current("inlet edge current", i)?;
        }
        let edges = |name: &str, times: &mut dyn Iterator<Item = f64>| {
            let mut last = t_s;
            for t in times {
                if !(t > last && t < t_next_s) {
                    return Err(format!(
                        "{name} edge at {t} s: must be after {last} s and before the next sample at {t_next_s} s"
                    ));
                }
                last = t;
            }
            Ok(())
        };
        edges("inlet", &mut self.inlet_current_a.edges().iter().map(|e| e.0))?;
        edges("outlet", &mut self.outlet_open.edges().iter().map(|e| e.0))?;
        if !(self.torque_request_nm.is_finite() && (0.0..=t_max_nm).contains(&self.torque_request_nm)) {
            return Err(format!(
                "torque_request_nm = {} N·m: must be in [0, {t_max_nm}] N·m",
                self.torque_request_nm
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn held_keeps_the_final_levels_without_edges() {
        let mut c = Command::SAFE;
        c.inlet_current_a = Timed::steady(0.0);
        assert!(c.inlet_current_a.push(0.0105, 1.5));
        assert!(c.outlet_open.push(0.0102, true));
        assert!(c.outlet_open.push(0.0107, false));
        assert!(!c.outlet_open.push(0.0108, true), "a third edge does not fit");
        let h = c.held();
        assert_eq!(h.inlet_current_a.level, 1.5);
        assert_eq!(h.inlet_current_a.count, 0);
        assert!(!h.outlet_open.level);
        assert_eq!(h.outlet_open.count, 0);
    }

    #[test]
    fn check_names_what_is_wrong() {
        let ok = Command::SAFE;
        assert!(ok.check(0.01, 0.011, 2.0, 100.0).is_ok());
        let mut c = ok;
        c.inlet_current_a.level = f64::NAN;
        assert!(
            c.check(0.01, 0.011, 2.0, 100.0)
                .unwrap_err()
                .contains("inlet_current_a")
        );
        let mut c = ok;
        c.outlet_open.push(0.011, true);
        assert!(c.check(0.01, 0.011, 2.0, 100.0).unwrap_err().contains("outlet edge"));
        let mut c = ok;
        c.outlet_open.push(0.0106, true);
        c.outlet_open.push(0.0104, false);
        assert!(c.check(0.01, 0.011, 2.0, 100.0).is_err(), "edges out of order");
        let mut c = ok;
        c.torque_request_nm = -1.0;
        assert!(c.check(0.01, 0.011, 2.0, 100.0).unwrap_err().contains("torque"));
    }
}
