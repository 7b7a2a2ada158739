//! The numeric CSV files a user gives pdl (a pedal trace `t_s,pm_mpa`, a static curve
//! `i_ma,dp_mpa`): one reader, so every such file is refused alike, by line and column.

use crate::error::ParamError;

/// The rows of a CSV of finite numbers under the header `columns` (exactly, in order), with the
/// line number of each; blank lines are skipped. Errors are [`ParamError::Parse`] naming
/// `source_name` and the line. What the numbers must satisfy is the caller's to check.
pub fn numeric_rows(text: &str, source_name: &str, columns: &[&str]) -> Result<Vec<(usize, Vec<f64>)>, ParamError> {
    let header_text = columns.join(",");
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let Some((k0, header)) = lines.next() else {
        return Err(parse_error(
            source_name,
            format!("empty file; expected a header `{header_text}` and rows"),
        ));
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if cols != columns {
        return Err(parse_error(
            source_name,
            format!(
                "line {}: header must be `{header_text}`, found `{}`",
                k0 + 1,
                crate::limits::echo(header.trim())
            ),
        ));
    }
    let mut rows = Vec::new();
    for (k, line) in lines {
        let lineno = k + 1;
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != columns.len() {
            return Err(parse_error(
                source_name,
                format!(
                    "line {lineno}: expected {} columns, found {}",
                    columns.len(),
                    fields.len()
                ),
            ));
        }
        let values = fields
            .iter()
            .zip(columns)
            .map(|(s, what)| {
                s.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                    parse_error(
                        source_name,
                        format!(
                            "line {lineno}: {what} `{}` is not a finite number",
                            crate::limits::echo(s)
                        ),
                    )
                })
            })
            .collect::<Result<Vec<f64>, ParamError>>()?;
        rows.push((lineno, values));
    }
    Ok(rows)
}

/// A parse error of `source_name`.
pub fn parse_error(source_name: &str, message: String) -> ParamError {
    ParamError::Parse {
        source_name: source_name.to_string(),
        message,
    }
}
