//! The numeric CSV files a user gives pdl (a pedal trace `t_s,pm_mpa`, a static curve
//! `i_ma,dp_mpa`, a measured trace `t_s,pm_mpa,i_ma,pw_mpa`): one reader, so every such file is
//! refused alike, by line and column.

use crate::error::ParamError;

/// The rows of a CSV of finite numbers under the header `columns` (exactly, in order), with the
/// line number of each; blank lines are skipped. Errors are [`ParamError::Parse`] naming
/// `source_name` and the line. What the numbers must satisfy is the caller's to check.
pub fn numeric_rows(text: &str, source_name: &str, columns: &[&str]) -> Result<Vec<(usize, Vec<f64>)>, ParamError> {
    read(text, source_name, columns, true)
}

/// The rows of the columns named `columns` (in that order) of a CSV whose header holds them
/// among others, in any order: a trajectory `pdl valve --out` wrote, or a bench's log. The
/// other columns are not read (they may hold text); every row must have the header's number of
/// fields. Errors as [`numeric_rows`]', naming a missing column.
pub fn named_columns(text: &str, source_name: &str, columns: &[&str]) -> Result<Vec<(usize, Vec<f64>)>, ParamError> {
    read(text, source_name, columns, false)
}

fn read(text: &str, source_name: &str, columns: &[&str], exact: bool) -> Result<Vec<(usize, Vec<f64>)>, ParamError> {
    let header_text = columns.join(",");
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let Some((k0, header)) = lines.next() else {
        return Err(parse_error(
            source_name,
            format!("empty file; expected a header `{header_text}` and rows"),
        ));
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let picked: Vec<usize> = if exact {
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
        (0..columns.len()).collect()
    } else {
        columns
            .iter()
            .map(|want| {
                cols.iter().position(|c| c == want).ok_or_else(|| {
                    parse_error(
                        source_name,
                        format!(
                            "line {}: no column `{want}`; the header must hold `{header_text}` (found `{}`)",
                            k0 + 1,
                            crate::limits::echo(header.trim())
                        ),
                    )
                })
            })
            .collect::<Result<_, _>>()?
    };
    let mut rows = Vec::new();
    for (k, line) in lines {
        let lineno = k + 1;
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != cols.len() {
            return Err(parse_error(
                source_name,
                format!("line {lineno}: expected {} columns, found {}", cols.len(), fields.len()),
            ));
        }
        let values = picked
            .iter()
            .zip(columns)
            .map(|(&c, what)| {
                let s = fields[c];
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_columns_are_picked_from_a_wider_header_in_any_order() {
        let text = "mode,pw_mpa,t_s\nfree,1.5,0\nopen,2.5,0.1\n";
        let rows = named_columns(text, "f", &["t_s", "pw_mpa"]).unwrap();
        assert_eq!(rows, vec![(2, vec![0.0, 1.5]), (3, vec![0.1, 2.5])]);
        let e = named_columns(text, "f", &["t_s", "i_ma"]).unwrap_err().to_string();
        assert!(e.contains("no column `i_ma`"), "{e}");
        // The strict reader refuses the same file.
        assert!(numeric_rows(text, "f", &["t_s", "pw_mpa"]).is_err());
        let e = named_columns("t_s,pw_mpa\n0\n", "f", &["t_s", "pw_mpa"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("expected 2 columns, found 1"), "{e}");
    }
}
