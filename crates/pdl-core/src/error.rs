//! Structured errors: what a user needs to fix an input or understand a failed run.

use thiserror::Error;

/// A parameter set or input file that cannot be simulated.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamError {
    /// A field holds a value outside its physical range.
    #[error("{path} = {value}: {allowed}")]
    Invalid {
        /// Dotted path of the field, e.g. `valve.ks`.
        path: String,
        /// The offending value as the user wrote it.
        value: String,
        /// What is allowed, with the unit, e.g. `must be > 0 N/m`.
        allowed: String,
    },
    /// A parameter file that is not valid TOML or names an unknown field.
    #[error("{source_name}: {message}")]
    Parse {
        /// Where the text came from (a file path, or `<string>`).
        source_name: String,
        /// The parser's message, one line.
        message: String,
    },
}

impl ParamError {
    /// An `Invalid` error for `path` holding `value`.
    pub fn invalid(path: &str, value: impl std::fmt::Display, allowed: impl Into<String>) -> Self {
        ParamError::Invalid {
            path: path.to_string(),
            value: shown_value(&value.to_string()),
            allowed: allowed.into(),
        }
    }
}

/// A value as a message quotes it: a number whose plain decimal form runs long (`1e300` has
/// 301 digits, `1e-12` fourteen) in scientific notation; a whole number of up to 20 digits
/// (any `u64`) as written; other text cut to a readable length.
fn shown_value(text: &str) -> String {
    let digits = text.trim_start_matches('-');
    let whole = !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit());
    match text.parse::<f64>() {
        Ok(x) if x.is_finite() && x != 0.0 => {
            let long = if whole {
                digits.len() > 20
            } else {
                x.abs() < 1e-9 || x.abs() >= 1e16
            };
            if long { format!("{x:e}") } else { text.to_string() }
        }
        _ => echo(text),
    }
}

/// Why an integration stopped before its end time.
///
/// Each variant carries the simulation time `t_s` (s) at which it happened, so a study can count
/// failures by kind and a user can find the moment in the trajectory.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SolverError {
    /// The step-size controller asked for a step below `solver.h_min_s`.
    #[error("step size {h_s:e} s fell below the minimum at t = {t_s} s")]
    StepSizeTooSmall {
        /// Time of the failure (s).
        t_s: f64,
        /// The step size that was rejected (s).
        h_s: f64,
    },
    /// More than `solver.max_steps` steps were taken.
    #[error("more than {max_steps} steps before t = {t_s} s")]
    MaxStepsExceeded {
        /// Time reached (s).
        t_s: f64,
        /// The limit that was hit.
        max_steps: u64,
    },
    /// More than `solver.max_events` events (a chattering, Zeno-like run).
    #[error("more than {max_events} events before t = {t_s} s (event storm)")]
    EventStorm {
        /// Time reached (s).
        t_s: f64,
        /// The limit that was hit.
        max_events: u64,
    },
    /// More than `solver.max_events_per_s` events per second of simulated time, over a 1 ms
    /// window (chatter: a guard crossed back and forth faster than any physics here).
    #[error("more than {max_per_s} events per second of simulated time around t = {t_s} s (event chatter)")]
    EventRate {
        /// Time reached (s).
        t_s: f64,
        /// The limit that was hit (1/s).
        max_per_s: f64,
    },
    /// The right-hand side or the state became NaN or infinite.
    #[error("non-finite state or derivative at t = {t_s} s")]
    NonFinite {
        /// Time of the failure (s).
        t_s: f64,
    },
    /// The Newton/Rosenbrock matrix `I/(h γ) − J` could not be factorised.
    #[error("singular iteration matrix at t = {t_s} s")]
    SingularMatrix {
        /// Time of the failure (s).
        t_s: f64,
    },
    /// The caller asked the run to stop (Ctrl-C, SIGTERM, SIGHUP), checked before every step.
    #[error("interrupted at t = {t_s} s")]
    Interrupted {
        /// Time reached (s).
        t_s: f64,
    },
    /// The run finished but its result breaks a law the physics cannot break (the wheel
    /// pressure above the inlet's, the core outside its stroke): the tolerances were too loose
    /// for the result to mean anything (docs/reliability.md, "Plausibility").
    #[error("the result breaks a physical invariant at t = {t_s} s: {what}")]
    Invariant {
        /// Time at which it was found (s).
        t_s: f64,
        /// What was broken, with the numbers.
        what: String,
    },
}

impl SolverError {
    /// The simulated time at which the run stopped (s).
    pub fn t_s(&self) -> f64 {
        match *self {
            SolverError::StepSizeTooSmall { t_s, .. }
            | SolverError::MaxStepsExceeded { t_s, .. }
            | SolverError::EventStorm { t_s, .. }
            | SolverError::EventRate { t_s, .. }
            | SolverError::NonFinite { t_s }
            | SolverError::SingularMatrix { t_s }
            | SolverError::Interrupted { t_s }
            | SolverError::Invariant { t_s, .. } => t_s,
        }
    }

    /// Every value [`SolverError::kind`] can return.
    pub const KINDS: [&'static str; 8] = [
        "step_size_too_small",
        "max_steps_exceeded",
        "event_storm",
        "event_rate",
        "non_finite",
        "singular_matrix",
        "interrupted",
        "invariant_violated",
    ];

    /// A short machine-readable name of the kind, for tables and JSON (one of [`Self::KINDS`]).
    pub fn kind(&self) -> &'static str {
        Self::KINDS[match self {
            SolverError::StepSizeTooSmall { .. } => 0,
            SolverError::MaxStepsExceeded { .. } => 1,
            SolverError::EventStorm { .. } => 2,
            SolverError::EventRate { .. } => 3,
            SolverError::NonFinite { .. } => 4,
            SolverError::SingularMatrix { .. } => 5,
            SolverError::Interrupted { .. } => 6,
            SolverError::Invariant { .. } => 7,
        }]
    }
}

/// Any error of the engine.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PdlError {
    /// Bad parameters or input.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The solver could not finish the run.
    #[error(transparent)]
    Solver(#[from] SolverError),
}

/// Longest piece of user input quoted in a message (characters); longer is cut with `…`.
pub const MAX_ECHO_CHARS: usize = 80;

/// `text` as it may be quoted in a message: at most [`MAX_ECHO_CHARS`] characters, control
/// characters escaped, a longer text cut with `…` and its length.
pub fn echo(text: &str) -> String {
    cut(text, MAX_ECHO_CHARS)
}

/// [`echo`] with another length.
pub fn cut(text: &str, max_chars: usize) -> String {
    let n = text.chars().count();
    let mut out: String = text
        .chars()
        .take(max_chars)
        .flat_map(|c| {
            if c.is_control() {
                c.escape_default().collect::<Vec<_>>()
            } else {
                vec![c]
            }
        })
        .collect();
    if n > max_chars {
        out.push_str(&format!("… ({n} characters)"));
    }
    out
}
