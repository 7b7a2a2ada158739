//! The plant's side of the ECU's commands (docs/model.md §10.9): the valve drivers and the
//! motor's request as the plant holds them between samples. A command arrives at a sample; its
//! inlet edges act at their times (breakpoints of the integration), its outlet changes act
//! `outlet.delay_s` after theirs (the valve's response, the plant's own).

use crate::control::command::{Command, MAX_EDGES};

/// Most outlet-valve changes in flight at once (each takes `outlet.delay_s` to act).
pub const OUTLET_QUEUE: usize = 8;

/// The actuators' state, plain data (`Copy`) so it lives in the solver's mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuators {
    /// Index of the next ECU sample.
    pub sample: u64,
    /// The command in force, from the last sample.
    pub command: Command,
    /// The command the next sample applies when the ECU is outside the plant (set by the caller
    /// while the integration is paused there; `None` applies [`Command::SAFE`]).
    pub next: Option<Command>,
    /// Inlet coil current command now (A).
    pub inlet_current_a: f64,
    /// How many of the command's inlet edges have acted.
    inlet_edges_done: usize,
    /// Outlet valve command now (true = energised), before its delay.
    outlet_cmd: bool,
    /// Outlet changes not yet acted on: `(time they act, new state)`, sorted by time.
    outlet_queue: [(f64, bool); OUTLET_QUEUE],
    /// Number of entries in `outlet_queue`.
    outlet_pending: usize,
}

impl Default for Actuators {
    fn default() -> Self {
        Actuators {
            sample: 0,
            command: Command::SAFE,
            next: None,
            inlet_current_a: 0.0,
            inlet_edges_done: 0,
            outlet_cmd: false,
            outlet_queue: [(f64::INFINITY, false); OUTLET_QUEUE],
            outlet_pending: 0,
        }
    }
}

impl Actuators {
    /// Apply `command` at its sample `t` (s): the inlet takes its level, the outlet changes are
    /// queued to act `delay_s` after each.
    pub fn apply(&mut self, command: Command, t: f64, delay_s: f64) {
        self.command = command;
        self.inlet_current_a = command.inlet_current_a.level;
        self.inlet_edges_done = 0;
        self.command_outlet(command.outlet_open.level, t, delay_s);
        for &(t_edge, open) in command.outlet_open.edges() {
            self.command_outlet(open, t_edge, delay_s);
        }
    }

    /// The next inlet edge still to act (s), or +∞.
    pub fn next_inlet_edge_s(&self) -> f64 {
        let edges = self.command.inlet_current_a.edges();
        edges.get(self.inlet_edges_done).map_or(f64::INFINITY, |e| e.0)
    }

    /// Act on every inlet edge due by `t`; `true` if one did.
    pub fn take_inlet_edges(&mut self, t: f64) -> bool {
        let mut acted = false;
        let edges = self.command.inlet_current_a;
        while self.inlet_edges_done < edges.count.min(MAX_EDGES) && edges.edges[self.inlet_edges_done].0 <= t {
            self.inlet_current_a = edges.edges[self.inlet_edges_done].1;
            self.inlet_edges_done += 1;
            acted = true;
        }
        acted
    }

    /// Command the outlet valve at `t`; it acts `delay_s` later. A repeated command is a no-op.
    fn command_outlet(&mut self, open: bool, t: f64, delay_s: f64) {
        if open == self.outlet_cmd {
            return;
        }
        self.outlet_cmd = open;
        if self.outlet_pending == OUTLET_QUEUE {
            // The queue holds 8 changes, i.e. 8 switchings within one delay: drop the oldest,
            // which only shortens a pulse shorter than the valve could follow anyway.
            self.outlet_queue.copy_within(1.., 0);
            self.outlet_pending -= 1;
        }
        self.outlet_queue[self.outlet_pending] = (t + delay_s, open);
        self.outlet_pending += 1;
    }

    /// The next time a queued outlet change acts (s), or +∞.
    pub fn next_outlet_switch_s(&self) -> f64 {
        if self.outlet_pending > 0 {
            self.outlet_queue[0].0
        } else {
            f64::INFINITY
        }
    }

    /// Pop every outlet change due by `t`; returns the physical state after them, if any changed.
    pub fn take_outlet_switches(&mut self, t: f64) -> Option<bool> {
        let mut state = None;
        while self.outlet_pending > 0 && self.outlet_queue[0].0 <= t {
            state = Some(self.outlet_queue[0].1);
            self.outlet_queue.copy_within(1.., 0);
            self.outlet_pending -= 1;
            self.outlet_queue[self.outlet_pending] = (f64::INFINITY, false);
        }
        state
    }
}
