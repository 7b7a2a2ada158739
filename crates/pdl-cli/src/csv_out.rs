//! Trajectories as CSV: the columns of [`pdl_core::trace::VALVE_COLUMNS`] and
//! [`pdl_core::trace::BRAKING_COLUMNS`], in their order and under their names, one row per
//! sample (and per event for the valve), formatted after the run so its `wall_s` measures the
//! simulation only.

use std::io::Write;

use pdl_core::metrics::keys::Column;
use pdl_core::trace::{BrakingColumns, ColumnValues, ValveColumns};

/// The header line of `columns`, `case,` first when the rows carry a scenario's case.
pub fn header(columns: &[Column], case: bool) -> String {
    let names: Vec<&str> = columns.iter().map(|c| c.name).collect();
    format!("{}{}", if case { "case," } else { "" }, names.join(","))
}

/// Write the valve rows, each prefixed by `case,` when `case` is given.
pub fn write_valve<W: Write>(c: &ValveColumns, out: &mut W, case: Option<&str>) -> std::io::Result<()> {
    let named = c.named();
    let mut line = String::new();
    for k in 0..c.len() {
        line.clear();
        if let Some(case) = case {
            line.push_str(case);
            line.push(',');
        }
        for (j, (_, values)) in named.iter().enumerate() {
            if j > 0 {
                line.push(',');
            }
            match values {
                ColumnValues::Real(v) => push_number(&mut line, v[k]),
                ColumnValues::Text(v) => line.push_str(v[k]),
            }
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}

/// Write the braking rows under their header; a flag column (`outlet_open`) is written 0/1.
pub fn write_braking<W: Write>(c: &BrakingColumns, out: &mut W) -> std::io::Result<()> {
    writeln!(out, "{}", header(&pdl_core::trace::BRAKING_COLUMNS, false))?;
    let named = c.named();
    let mut line = String::new();
    for k in 0..c.t_s.len() {
        line.clear();
        for (j, (column, values)) in named.iter().enumerate() {
            if j > 0 {
                line.push(',');
            }
            if column.unit == "flag" {
                line.push_str(if values[k] > 0.5 { "1" } else { "0" });
            } else {
                push_number(&mut line, values[k]);
            }
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}

/// A number as Rust's shortest round-trip text (what `{}` prints).
fn push_number(line: &mut String, x: f64) {
    use std::fmt::Write as _;
    let _ = write!(line, "{x}");
}
