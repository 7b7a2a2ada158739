//! A run's summary on stdout: JSON, or an aligned table with each key's unit and meaning, both
//! from the core's vocabulary ([`pdl_core::metrics::keys`]).

use pdl_core::metrics::keys::{Key, Summary, Value};
use serde_json::{Map, Value as Json, json};

/// The summary as a JSON object; a real that is not finite is `null`.
pub fn to_json(summary: &Summary) -> Json {
    let mut m = Map::new();
    for (key, value) in summary {
        m.insert((*key).to_string(), value_json(value));
    }
    Json::Object(m)
}

fn value_json(v: &Value) -> Json {
    match v {
        Value::Real(x) if x.is_finite() => json!(x),
        Value::Real(_) => Json::Null,
        Value::Count(n) => json!(n),
        Value::Flag(b) => json!(b),
        Value::Text(s) => json!(s),
        Value::Counts(c) => Json::Object(c.iter().map(|(k, n)| ((*k).to_string(), json!(n))).collect()),
    }
}

/// Print the summary as aligned `key value unit meaning` lines, the unit and meaning from
/// `table` (a label such as `case` or `scenario`, not in it, is text).
pub fn print_table<R>(summary: &Summary, table: &[Key<R>]) {
    let width = summary.iter().map(|(k, _)| k.chars().count()).max().unwrap_or(0);
    let cells: Vec<String> = summary.iter().map(|(_, v)| value_text(v)).collect();
    let value_width = cells
        .iter()
        .zip(summary)
        .filter(|(_, (_, v))| !matches!(v, Value::Counts(_)))
        .map(|(c, _)| c.chars().count())
        .max()
        .unwrap_or(0);
    for ((key, value), cell) in summary.iter().zip(&cells) {
        let (unit, meaning) = table
            .iter()
            .find(|k| k.name == *key)
            .map_or(("text", "what the run simulated"), |k| (k.unit, k.meaning));
        match value {
            // Event counts are a list: on their own line's end, after the unit.
            Value::Counts(_) => outln!("{key:<width$}  {:<value_width$}  {unit:<5}  {meaning}: {cell}", ""),
            _ => outln!("{key:<width$}  {cell:<value_width$}  {unit:<5}  {meaning}"),
        }
    }
}

fn value_text(v: &Value) -> String {
    match v {
        Value::Real(x) if x.is_nan() => "none".into(),
        Value::Real(x) if *x != 0.0 && !(1e-3..1e6).contains(&x.abs()) => format!("{x:.4e}"),
        Value::Real(x) => format!("{x:.6}"),
        Value::Count(n) => n.to_string(),
        Value::Flag(b) => b.to_string(),
        Value::Text(s) => s.clone(),
        Value::Counts(c) => c
            .iter()
            .filter(|(_, n)| *n != 0)
            .map(|(k, n)| format!("{k} {n}"))
            .collect::<Vec<_>>()
            .join(", "),
    }
}

/// Print several summaries as one aligned table, a row each, of the keys `columns` (a key a
/// summary lacks is blank).
pub fn print_columns(summaries: &[Summary], columns: &[&str]) {
    let rows: Vec<Vec<String>> = summaries
        .iter()
        .map(|s| {
            columns
                .iter()
                .map(|c| {
                    s.iter()
                        .find(|(k, _)| k == c)
                        .map_or_else(String::new, |(_, v)| cell_text(v))
                })
                .collect()
        })
        .collect();
    let widths: Vec<usize> = columns
        .iter()
        .enumerate()
        .map(|(j, c)| {
            rows.iter()
                .map(|r| r[j].chars().count())
                .fold(c.chars().count(), usize::max)
        })
        .collect();
    let line = |cells: &mut dyn Iterator<Item = (usize, String)>| {
        cells
            .map(|(j, c)| {
                if j == 0 {
                    format!("{c:<w$}", w = widths[j])
                } else {
                    format!("{c:>w$}", w = widths[j])
                }
            })
            .collect::<Vec<_>>()
            .join("  ")
    };
    outln!("{}", line(&mut columns.iter().map(|c| c.to_string()).enumerate()));
    for r in rows {
        outln!("{}", line(&mut r.into_iter().enumerate()));
    }
}

/// A value in a table's cell: reals to four decimals (or four significant digits).
fn cell_text(v: &Value) -> String {
    match v {
        Value::Real(x) if x.is_finite() && *x != 0.0 && !(1e-3..1e6).contains(&x.abs()) => format!("{x:.3e}"),
        Value::Real(x) if x.is_finite() => format!("{x:.4}"),
        other => value_text(other),
    }
}
