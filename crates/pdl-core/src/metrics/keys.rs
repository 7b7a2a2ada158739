//! The vocabulary of results: every summary key and trace column a user sees, with its unit and
//! meaning. Each run kind has one table of each ([`crate::valve_run::SUMMARY`],
//! [`crate::braking_run::SUMMARY`], [`crate::trace::VALVE_COLUMNS`],
//! [`crate::trace::BRAKING_COLUMNS`]); the CLI's table and JSON, the CSV headers, Python's dicts,
//! the study columns and `docs/keys.md` are all made from them, so a name cannot drift between
//! surfaces.

use std::fmt::Write as _;

/// One value of a summary, in the unit its key names.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A real number; not finite means "none" (a period with fewer than two openings), shown
    /// as JSON `null` and Python `None`.
    Real(f64),
    /// A count.
    Count(u64),
    /// Yes or no.
    Flag(bool),
    /// A name: a mode, a method, a controller, a scenario.
    Text(String),
    /// Counts by name, e.g. events by kind.
    Counts(Vec<(&'static str, u64)>),
}

impl Value {
    /// The value as a number for a study's column: a real, a count, a flag as 1 or 0; `None`
    /// for a name or a set of counts.
    pub fn number(&self) -> Option<f64> {
        match self {
            Value::Real(x) => Some(*x),
            Value::Count(n) => Some(*n as f64),
            Value::Flag(b) => Some(f64::from(u8::from(*b))),
            Value::Text(_) | Value::Counts(_) => None,
        }
    }
}

/// A summary key of the run kind `R`: its name (the unit in it), unit, meaning and value.
pub struct Key<R> {
    /// The name every surface uses, e.g. `dp_final_mpa`.
    pub name: &'static str,
    /// Its unit as written in tables (`MPa`, `s`, `-` for a ratio, `count`, `text`).
    pub unit: &'static str,
    /// What it is, and from when a time counts.
    pub meaning: &'static str,
    /// Its value in a finished run.
    pub value: fn(&R) -> Value,
    /// A study may report it: a number that the same parameters always give again (not the
    /// wall time, not a name).
    pub study: bool,
    /// A sweep's least-squares slope means something: a continuous KPI that moves smoothly
    /// with a parameter (not a count, a flag, a closure error or a settling time that jumps
    /// where the band is crossed by another oscillation).
    pub slope: bool,
}

// By hand: derived, they would ask `R` to be `Clone`, `Copy` and `Debug`, which a key never needs.
impl<R> Clone for Key<R> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<R> Copy for Key<R> {}

impl<R> std::fmt::Debug for Key<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Key({} [{}])", self.name, self.unit)
    }
}

/// `a` then `b` as one table (`C = A + B`), so a run kind's table can end with the
/// [`solver_keys`] every run kind shares and still be a constant.
pub(crate) const fn join<R, const A: usize, const B: usize, const C: usize>(
    a: [Key<R>; A],
    b: [Key<R>; B],
) -> [Key<R>; C] {
    assert!(A > 0 && A + B == C, "C must be A + B");
    let mut out = [a[0]; C];
    let mut i = 0;
    while i < C {
        out[i] = if i < A { a[i] } else { b[i - A] };
        i += 1;
    }
    out
}

/// A column of a trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Column {
    /// The name every surface uses, e.g. `pw_mpa`.
    pub name: &'static str,
    /// Its unit as written in tables.
    pub unit: &'static str,
    /// What it is.
    pub meaning: &'static str,
}

/// A finished run's summary: `(key, value)` in table order.
pub type Summary = Vec<(&'static str, Value)>;

/// Every key of `table` with its value in `run`, after the label `(key, text)` if given (a
/// valve scenario's `case`, a braking run's `scenario`).
pub fn summarise<R>(label: Option<(&'static str, &str)>, table: &[Key<R>], run: &R) -> Summary {
    let mut s = Summary::with_capacity(table.len() + 1);
    if let Some((key, text)) = label {
        s.push((key, Value::Text(text.to_string())));
    }
    s.extend(table.iter().map(|k| (k.name, (k.value)(run))));
    s
}

/// The key of `table` called `name`.
pub fn find<'a, R>(table: &'a [Key<R>], name: &str) -> Option<&'a Key<R>> {
    table.iter().find(|k| k.name == name)
}

/// The keys of `table` a study may report, in table order.
pub fn study_names<R>(table: &[Key<R>]) -> Vec<&'static str> {
    table.iter().filter(|k| k.study).map(|k| k.name).collect()
}

/// `table` as a Markdown table (`| key | unit | meaning |`), for the documentation.
pub fn markdown<R>(table: &[Key<R>]) -> String {
    let mut s = String::from("| key | unit | meaning | in studies | sweep slope |\n|---|---|---|---|---|\n");
    for k in table {
        let yes = |b: bool| if b { "yes" } else { "" };
        let _ = writeln!(
            s,
            "| `{}` | {} | {} | {} | {} |",
            k.name,
            k.unit,
            k.meaning.replace('|', "\\|"),
            yes(k.study),
            yes(k.slope)
        );
    }
    s
}

/// `columns` as a Markdown table, for the documentation.
pub fn columns_markdown(columns: &[Column]) -> String {
    let mut s = String::from("| column | unit | meaning |\n|---|---|---|\n");
    for c in columns {
        let _ = writeln!(s, "| `{}` | {} | {} |", c.name, c.unit, c.meaning.replace('|', "\\|"));
    }
    s
}

/// A key a study may report (a number), with a sweep slope if `slope`.
pub(crate) const fn real<R>(
    name: &'static str,
    unit: &'static str,
    meaning: &'static str,
    value: fn(&R) -> Value,
    slope: bool,
) -> Key<R> {
    Key {
        study: true,
        slope,
        ..shown(name, unit, meaning, value)
    }
}

/// A key that is reported but never a study column (a name, a set of counts, an input echoed,
/// the wall time).
pub(crate) const fn shown<R>(
    name: &'static str,
    unit: &'static str,
    meaning: &'static str,
    value: fn(&R) -> Value,
) -> Key<R> {
    Key {
        name,
        unit,
        meaning,
        value,
        study: false,
        slope: false,
    }
}

/// The solver's work counters and the wall time, the same keys for every run kind: `stats`
/// of the run, `events` its event counts named by `kinds`.
pub mod solver_keys {
    use super::{Key, Value, real, shown};
    use crate::solver::Stats;

    /// Where a run kind keeps its counters, events' names and wall time.
    pub trait Work {
        /// The solver's counters.
        fn stats(&self) -> &Stats;
        /// The system's event names, in the order of `Stats::events`.
        fn event_kinds(&self) -> &'static [&'static str];
        /// Wall time of the integration (s).
        fn wall_s(&self) -> f64;
        /// The integration method's name.
        fn method(&self) -> &'static str;
        /// The relative tolerance.
        fn rtol(&self) -> f64;
    }

    /// The solver's keys over a run kind `R` (appended to its own table).
    pub const fn table<R: Work>() -> [Key<R>; 10] {
        [
            shown("method", "text", "integration method (docs/model.md §8)", |r| {
                Value::Text(r.method().to_string())
            }),
            shown("rtol", "-", "relative tolerance of the integration", |r| {
                Value::Real(r.rtol())
            }),
            real(
                "steps",
                "count",
                "accepted solver steps",
                |r| Value::Count(r.stats().accepted),
                false,
            ),
            real(
                "rejected",
                "count",
                "rejected step attempts",
                |r| Value::Count(r.stats().rejected),
                false,
            ),
            real(
                "rhs_evals",
                "count",
                "right-hand-side evaluations",
                |r| Value::Count(r.stats().rhs_evals),
                false,
            ),
            real(
                "jac_evals",
                "count",
                "Jacobian evaluations",
                |r| Value::Count(r.stats().jac_evals),
                false,
            ),
            real(
                "lu_decomps",
                "count",
                "LU factorisations",
                |r| Value::Count(r.stats().lu_decomps),
                false,
            ),
            real(
                "method_switches",
                "count",
                "switches between the explicit and the stiff method (auto only)",
                |r| Value::Count(r.stats().method_switches),
                false,
            ),
            shown("events", "count", "located events by kind", |r| {
                Value::Counts(r.event_kinds().iter().copied().zip(r.stats().events).collect())
            }),
            shown(
                "wall_s",
                "s",
                "wall-clock time of the integration alone (varies run to run)",
                |r| Value::Real(r.wall_s()),
            ),
        ]
    }
}
