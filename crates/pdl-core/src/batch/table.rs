//! The results table of a study (CSV, one row per run, in index order) and resuming from it.
//!
//! Rows are written a chunk at a time, so after an interruption, even `kill -9`, the file holds
//! a prefix of the runs, possibly ending in a torn line. [`scan`] checks a file against the
//! study before it is continued: the header must match, every complete row must carry the next
//! run index and the right number of fields, and only a torn *last* line is dropped; anything
//! else is corruption and is reported, never silently used.

use std::io::{BufRead, Write};

use super::{Design, RunRecord, Study};

/// The header line (without newline).
pub fn header(study: &Study) -> String {
    let mut cols = vec!["run".to_string()];
    if matches!(study.design, Design::MonteCarlo(_)) {
        cols.push("stream".into());
    }
    cols.push("status".into());
    cols.extend(study.design.params().iter().map(|p| p.path.to_string()));
    cols.extend(study.metrics.iter().cloned());
    cols.push("error".into());
    cols.join(",")
}

/// Append the rows of `records` to `out`. Numbers use Rust's shortest round-trip form, so a
/// value read back is bit-identical; a failed run leaves its KPIs empty and quotes its error.
pub fn format_rows(study: &Study, records: &[RunRecord], out: &mut String) {
    use std::fmt::Write as _;
    let mc = matches!(study.design, Design::MonteCarlo(_));
    for r in records {
        let _ = write!(out, "{}", r.index);
        if mc {
            let _ = write!(out, ",{}", r.index);
        }
        match &r.outcome {
            Ok(_) => out.push_str(",ok"),
            Err(f) => {
                let _ = write!(out, ",{}", f.kind);
            }
        }
        for v in &r.inputs {
            let _ = write!(out, ",{v}");
        }
        match &r.outcome {
            Ok(values) => {
                for v in values {
                    let _ = write!(out, ",{v}");
                }
                out.push_str(",\n");
            }
            Err(f) => {
                for _ in &study.metrics {
                    out.push(',');
                }
                let _ = writeln!(out, ",\"{}\"", f.message.replace('"', "\"\"").replace('\n', " "));
            }
        }
    }
}

/// Everything that defines a study's results, as text: written beside the table
/// (`FILE.study.toml`) and compared on resume.
pub fn fingerprint(study: &Study) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# pdl {} study: the definition of the runs in the table beside this file",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(s, "[study]\nscenario = \"{}\"", study.scenario.name());
    let _ = writeln!(s, "metrics = {:?}", study.metrics);
    match &study.design {
        Design::Sweep(g) => {
            let _ = writeln!(s, "design = \"sweep\"");
            for a in &g.axes {
                let _ = writeln!(
                    s,
                    "[[study.axis]]\nparam = \"{}\"\nvalues = {:?}",
                    a.param.path, a.values
                );
            }
        }
        Design::MonteCarlo(m) => {
            let _ = writeln!(
                s,
                "design = \"monte_carlo\"\nsamples = {}\nseed = {}\nsampling = \"{}\"",
                m.samples,
                m.seed,
                m.sampling.name()
            );
            for t in &m.tolerances {
                let _ = writeln!(
                    s,
                    "[[study.tolerance]]\nparam = \"{}\"\nspec = \"{}\"\ndist = \"{:?}\"",
                    t.param.path, t.spec, t.dist
                );
            }
        }
        Design::Points { params, rows } => {
            let names: Vec<&str> = params.iter().map(|p| p.path).collect();
            let _ = writeln!(s, "design = \"points\"\nparams = {names:?}\nrows = {rows:?}");
        }
    }
    let _ = writeln!(s, "\n# nominal parameters\n[nominal]");
    let nominal = study.nominal.to_toml_string();
    for line in nominal.lines() {
        // Sections nest under [nominal] so the file stays one valid TOML document.
        if let Some(sec) = line.strip_prefix('[') {
            let _ = writeln!(s, "[nominal.{sec}");
        } else {
            let _ = writeln!(s, "{line}");
        }
    }
    s
}

/// What a results file on disk holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Existing {
    /// Complete rows: runs `0..rows` are done.
    pub rows: u64,
    /// Byte length of the header and the complete rows (a torn last line starts here).
    pub good_len: u64,
    /// Whether a torn last line was found (and will be dropped).
    pub torn: bool,
}

/// Why a file cannot be resumed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ResumeError {
    /// The file could not be read.
    #[error("{0}")]
    Io(String),
    /// It is not this study's table.
    #[error("the header differs from this study's: found `{found}`, expected `{expected}`")]
    Header {
        /// Header on disk.
        found: String,
        /// This study's header.
        expected: String,
    },
    /// A complete row that cannot be this study's.
    #[error("corrupted at line {line}: {why}")]
    Corrupt {
        /// 1-based line number.
        line: u64,
        /// What is wrong.
        why: String,
    },
}

/// One row read back: its KPIs, or its failure kind.
pub type RowOutcome<'a> = Result<&'a [f64], &'a str>;

/// Check `reader` (a results file) against `study`, feeding each complete row's outcome to
/// `row` in order.
pub fn scan<R: BufRead>(
    study: &Study,
    mut reader: R,
    row: &mut dyn FnMut(RowOutcome<'_>),
) -> Result<Existing, ResumeError> {
    let expected = header(study);
    let mut line = Vec::new();
    let io = |e: std::io::Error| ResumeError::Io(e.to_string());
    let n = reader.read_until(b'\n', &mut line).map_err(io)?;
    if line.ends_with(b"\r\n") {
        return Err(ResumeError::Corrupt {
            line: 1,
            why: "lines end in CR LF (the file was converted to Windows line endings; convert it back, e.g. with dos2unix)"
                .into(),
        });
    }
    let head = String::from_utf8_lossy(&line);
    if n == 0 || !line.ends_with(b"\n") || head.trim_end_matches('\n') != expected {
        return Err(ResumeError::Header {
            found: crate::limits::echo(head.trim_end()),
            expected: crate::limits::echo(&expected),
        });
    }
    let mc = matches!(study.design, Design::MonteCarlo(_));
    let params = study.design.params();
    let n_inputs = params.len();
    let n_metrics = study.metrics.len();
    let lead = if mc { 3 } else { 2 };
    let n_cols = lead + n_inputs + n_metrics + 1;
    let mut good_len = n as u64;
    let mut rows = 0u64;
    let mut values = vec![0.0; n_metrics];
    loop {
        line.clear();
        let n = reader.read_until(b'\n', &mut line).map_err(io)?;
        if n == 0 {
            return Ok(Existing {
                rows,
                good_len,
                torn: false,
            });
        }
        if !line.ends_with(b"\n") {
            return Ok(Existing {
                rows,
                good_len,
                torn: true,
            });
        }
        let lineno = rows + 2;
        let corrupt = |why: String| ResumeError::Corrupt { line: lineno, why };
        if rows >= study.len() {
            return Err(corrupt(format!("more rows than the study's {} runs", study.len())));
        }
        let text = std::str::from_utf8(&line[..line.len() - 1]).map_err(|_| corrupt("not UTF-8".into()))?;
        if text.ends_with('\r') {
            return Err(corrupt("ends in CR LF (Windows line endings)".into()));
        }
        // The error column is last and may hold commas inside its quotes: split the others off.
        let fields: Vec<&str> = text.splitn(n_cols, ',').collect();
        if fields.len() != n_cols {
            return Err(corrupt(format!("{} fields, expected {n_cols}", fields.len())));
        }
        let shown = |f: &str| crate::limits::echo(f);
        if fields[0] != rows.to_string() {
            return Err(corrupt(format!("run `{}` where run {rows} belongs", shown(fields[0]))));
        }
        if mc && fields[1] != rows.to_string() {
            return Err(corrupt(format!(
                "stream `{}` in run {rows}, whose stream is {rows}",
                shown(fields[1])
            )));
        }
        let status = fields[lead - 1];
        let metric_fields = &fields[lead + n_inputs..lead + n_inputs + n_metrics];
        let error_field = fields[n_cols - 1];
        // Every input must be the one this study gives that run, to the bit: a tampered value,
        // or NaN, is not a result of this study.
        let point = study.design.point(rows);
        for ((f, want), p) in fields[lead..lead + n_inputs].iter().zip(&point).zip(&params) {
            let v: f64 = f
                .parse()
                .map_err(|_| corrupt(format!("input `{}` is not a number", shown(f))))?;
            if v.to_bits() != want.to_bits() {
                return Err(corrupt(format!(
                    "{} = {} in run {rows}, whose value in this study is {want}",
                    p.path,
                    shown(f)
                )));
            }
        }
        if status == "ok" {
            for (v, f) in values.iter_mut().zip(metric_fields) {
                *v = f
                    .parse()
                    .map_err(|_| corrupt(format!("value `{}` is not a number", shown(f))))?;
            }
            if !error_field.is_empty() {
                return Err(corrupt(format!(
                    "an ok run with an error message or extra fields (`{}`)",
                    shown(error_field)
                )));
            }
            row(Ok(&values));
        } else if !is_failure_kind(status) {
            return Err(corrupt(format!(
                "status `{}` is not ok, {} or a solver error kind",
                shown(status),
                super::INVALID_PARAMETERS
            )));
        } else if metric_fields.iter().any(|f| !f.is_empty()) {
            return Err(corrupt(format!("status `{status}` with values")));
        } else if !is_quoted_field(error_field) {
            return Err(corrupt(format!(
                "the error message is not one quoted field (`{}`)",
                shown(error_field)
            )));
        } else {
            row(Err(status));
        }
        rows += 1;
        good_len += n as u64;
    }
}

/// Whether `status` names a failure [`Study::run`] can record.
fn is_failure_kind(status: &str) -> bool {
    status == super::INVALID_PARAMETERS || crate::error::SolverError::KINDS.contains(&status)
}

/// Whether `field` is one CSV field in double quotes, inner quotes doubled, as
/// [`format_rows`] writes an error message.
fn is_quoted_field(field: &str) -> bool {
    let Some(inner) = field.strip_prefix('"').and_then(|f| f.strip_suffix('"')) else {
        return false;
    };
    let mut chars = inner.chars();
    while let Some(c) = chars.next() {
        if c == '"' && chars.next() != Some('"') {
            return false;
        }
    }
    true
}

/// Write `text` to `out` and flush it to the operating system (it survives `kill -9`).
pub fn append(out: &mut impl Write, text: &str) -> std::io::Result<()> {
    out.write_all(text.as_bytes())?;
    out.flush()
}

/// Where a study's definition is kept beside its results: `FILE.study.toml` (the
/// [`fingerprint`]), so a resumed study can be checked to be the same one.
pub fn definition_path(out: &std::path::Path) -> std::path::PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".study.toml");
    std::path::PathBuf::from(s)
}

/// Where the rows go while a study runs: the CSV itself, or for a Parquet file its journal
/// `FILE.parquet.partial.csv` (converted once the study is done).
pub fn rows_path(out: &std::path::Path) -> std::path::PathBuf {
    if is_parquet(out) {
        let mut s = out.as_os_str().to_owned();
        s.push(".partial.csv");
        std::path::PathBuf::from(s)
    } else {
        out.to_path_buf()
    }
}

/// Whether the results file is Parquet (else CSV).
pub fn is_parquet(out: &std::path::Path) -> bool {
    out.extension().and_then(|e| e.to_str()) == Some("parquet")
}

/// Check the definition kept on disk against this study's: `Err` says the first line that
/// differs (`` `a` on disk, `b` now ``), or that the lengths do.
pub fn check_definition(on_disk: &str, study: &Study) -> Result<(), String> {
    let now = fingerprint(study);
    if on_disk == now {
        return Ok(());
    }
    Err(on_disk.lines().zip(now.lines()).find(|(a, b)| a != b).map_or_else(
        || "its length".to_string(),
        |(a, b)| format!("`{a}` on disk, `{b}` now"),
    ))
}

/// Open the rows file `path` of `study` to continue it: check every row ([`scan`], feeding
/// each outcome to `row`), cut a torn last line, and return the file positioned to append
/// after the last complete row, with what it holds.
pub fn resume(
    study: &Study,
    path: &std::path::Path,
    row: &mut dyn FnMut(RowOutcome<'_>),
) -> Result<(std::fs::File, Existing), ResumeError> {
    use std::fs::{File, OpenOptions};
    let io = |e: std::io::Error| ResumeError::Io(e.to_string());
    let existing = scan(study, std::io::BufReader::new(File::open(path).map_err(io)?), row)?;
    OpenOptions::new()
        .write(true)
        .open(path)
        .and_then(|f| f.set_len(existing.good_len))
        .map_err(io)?;
    let file = OpenOptions::new().append(true).open(path).map_err(io)?;
    Ok((file, existing))
}

/// Start the rows file `path` of `study`: created (truncated), its header written and flushed.
pub fn start(study: &Study, path: &std::path::Path) -> std::io::Result<std::fs::File> {
    let mut file = std::fs::File::create(path)?;
    append(&mut file, &format!("{}\n", header(study)))?;
    Ok(file)
}
