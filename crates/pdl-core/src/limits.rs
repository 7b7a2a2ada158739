//! The resource policy: every size a user can ask for is checked here, before any work starts
//! (docs/reliability.md, "Resources"). Each limit is a documented constant; the one a
//! legitimate large job can need past its default (the trajectory held in memory) is a
//! parameter of the call that checks it, so the CLI and Python can let the user raise it.

use std::io::Read;
use std::path::Path;

use crate::error::ParamError;

/// Default cap on one run's trajectory in memory (bytes): 2 GiB, about 15 million valve rows
/// (25 min of simulated time at the default 10⁻⁴ s grid). `--max-trace-bytes` /
/// `max_trace_bytes=` raise it.
pub const MAX_TRACE_BYTES: u64 = 2 << 30;

/// Default cap on what a study's summary keeps in memory (bytes): 8 GiB, a third of these
/// machines. Exact percentiles need every KPI value, 8 bytes per run and KPI: 10⁸ runs of ten
/// KPIs. `--max-summary-bytes` raises it.
pub const MAX_SUMMARY_BYTES: u64 = 8 << 30;

/// Check that a study summary of `runs` runs and `kpis` KPIs (8 bytes each) fits `limit_bytes`.
pub fn check_summary(runs: u64, kpis: usize, limit_bytes: u64, raise: &str) -> Result<(), ParamError> {
    let what = format!("the summary keeps every KPI value for exact percentiles: {runs} runs × {kpis} KPIs =");
    within("runs", runs, &what, runs as f64 * kpis as f64 * 8.0, limit_bytes, raise)
}

/// Default cap on a study's table held in memory by a caller that does not stream it to a file
/// (Python's `sweep`, `monte_carlo`, `evaluate`): 2 GiB.
pub const MAX_TABLE_BYTES: u64 = 2 << 30;

/// Check that a table of `runs` rows of `columns` numbers (8 bytes each, plus about 48 for the
/// status and error of a row) fits [`MAX_TABLE_BYTES`].
pub fn check_table(runs: u64, columns: usize, raise: &str) -> Result<(), ParamError> {
    let bytes = runs as f64 * (8 * columns + 48) as f64;
    within("runs", runs, "the table would take", bytes, MAX_TABLE_BYTES, raise)
}

/// `Ok` if `bytes` fit `limit_bytes`; else an error on `field = value`: `{what} {size} in
/// memory, over the limit of {limit} ({raise})`. The one wording of every memory limit.
fn within(
    field: &str,
    value: impl std::fmt::Display,
    what: &str,
    bytes: f64,
    limit_bytes: u64,
    raise: &str,
) -> Result<(), ParamError> {
    if bytes.is_finite() && bytes <= limit_bytes as f64 {
        return Ok(());
    }
    Err(ParamError::invalid(
        field,
        value,
        format!(
            "{what} {} in memory, over the limit of {} ({raise})",
            human_bytes(bytes),
            human_bytes(limit_bytes as f64)
        ),
    ))
}

/// Most runs one study may have: 2⁴⁰ ≈ 1.1·10¹², more than any study finishes (at 10⁵ runs/s,
/// four months); a larger count is a typo, and checked arithmetic refuses it rather than wrap.
pub const MAX_STUDY_RUNS: u64 = 1 << 40;

/// Most values on one sweep axis: 10⁷ (each value is held in memory, 8 bytes).
pub const MAX_AXIS_POINTS: u64 = 10_000_000;

/// Most worker threads per core: more only adds scheduling and memory (each thread keeps its
/// own stack and chunk), never speed.
pub const MAX_JOBS_PER_CORE: usize = 4;

/// Largest input file read (parameters, pedal, tolerances): 64 MiB, a pedal of 4 million rows.
pub const MAX_INPUT_BYTES: u64 = 64 << 20;

pub use crate::error::{MAX_ECHO_CHARS, cut, echo};

/// Cores of this machine (1 if unknown).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Most worker threads a study may ask for here: [`MAX_JOBS_PER_CORE`] per core.
pub fn max_jobs() -> usize {
    MAX_JOBS_PER_CORE * cores()
}

/// The worker threads to use: `jobs`, or all cores when `None`; refused when 0 or above
/// [`max_jobs`]. `field` names the flag or argument in the error.
pub fn check_jobs(field: &str, jobs: Option<u64>) -> Result<usize, ParamError> {
    let most = max_jobs();
    match jobs {
        None => Ok(cores()),
        Some(0) => Err(ParamError::invalid(field, 0, "need at least 1")),
        Some(n) if n > most as u64 => Err(ParamError::invalid(
            field,
            n,
            format!(
                "at most {most} ({MAX_JOBS_PER_CORE} per core on these {} cores)",
                cores()
            ),
        )),
        Some(n) => Ok(n as usize),
    }
}

/// Check that a trajectory of `rows` rows of `row_bytes` each fits in `limit_bytes`; the error
/// names `field`, says the size it would have been, and how to raise the limit (`raise`).
pub fn check_trace(
    field: &str,
    value: f64,
    rows: f64,
    row_bytes: usize,
    limit_bytes: u64,
    raise: &str,
) -> Result<(), ParamError> {
    let what = format!("the trajectory would hold {rows:.3e} rows,");
    within(field, value, &what, rows * row_bytes as f64, limit_bytes, raise)
}

/// Check a study's run count against [`MAX_STUDY_RUNS`]; `None` means the count overflowed.
pub fn check_runs(field: &str, runs: Option<u64>, shown: &str) -> Result<u64, ParamError> {
    match runs {
        Some(n) if n <= MAX_STUDY_RUNS => Ok(n),
        _ => Err(ParamError::invalid(
            field,
            shown,
            format!("a study has at most 2^40 = {MAX_STUDY_RUNS} runs"),
        )),
    }
}

/// Check the length of one sweep axis against [`MAX_AXIS_POINTS`].
pub fn check_axis_points(field: &str, points: u64) -> Result<(), ParamError> {
    if points <= MAX_AXIS_POINTS {
        Ok(())
    } else {
        Err(ParamError::invalid(
            field,
            format!("{points} points"),
            format!("an axis has at most {MAX_AXIS_POINTS} points"),
        ))
    }
}

/// Read an input file as text: a regular file (not a pipe, device or socket, which could
/// block or never end) of at most [`MAX_INPUT_BYTES`], in UTF-8. Errors are
/// `ParamError::Parse` with `field` (e.g. `--params p.toml`) as their source.
pub fn read_input(path: &Path, field: &str) -> Result<String, ParamError> {
    let bad = |message: String| ParamError::Parse {
        source_name: field.to_string(),
        message,
    };
    // `metadata` follows links and never opens the file, so a FIFO with no writer cannot block.
    let meta = std::fs::metadata(path).map_err(|e| bad(e.to_string()))?;
    if !meta.is_file() && !meta.is_dir() {
        return Err(bad("is not a regular file (a device, pipe or socket)".into()));
    }
    if meta.len() > MAX_INPUT_BYTES {
        return Err(bad(format!(
            "is {}; input files are at most {}",
            human_bytes(meta.len() as f64),
            human_bytes(MAX_INPUT_BYTES as f64)
        )));
    }
    let file = std::fs::File::open(path).map_err(|e| bad(e.to_string()))?;
    let mut bytes = Vec::new();
    // The cap again while reading: a file may grow after the check.
    file.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| bad(e.to_string()))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(bad(format!(
            "grew past {} while being read",
            human_bytes(MAX_INPUT_BYTES as f64)
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        bad(format!(
            "is not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ))
    })
}

/// A byte count for people: `1.5 GiB`.
pub fn human_bytes(b: f64) -> String {
    const UNITS: [&str; 7] = ["bytes", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    if !b.is_finite() {
        return "an unbounded size".into();
    }
    let mut x = b;
    let mut k = 0;
    while x >= 1024.0 && k + 1 < UNITS.len() {
        x /= 1024.0;
        k += 1;
    }
    if k == 0 {
        format!("{b:.0} bytes")
    } else if x >= 1e4 {
        format!("{:.2e} {}", x, UNITS[k])
    } else {
        format!("{x:.1} {}", UNITS[k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jobs_above_the_cap_or_zero_are_refused() {
        assert_eq!(check_jobs("--jobs", Some(1)).unwrap(), 1);
        assert!(check_jobs("--jobs", Some(0)).is_err());
        let e = check_jobs("--jobs", Some(max_jobs() as u64 + 1))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("--jobs = "), "{e}");
        assert!(e.contains("per core"), "{e}");
    }

    #[test]
    fn a_trace_too_large_names_its_size() {
        let e = check_trace("dt_out_s", 1e-12, 1.5e12, 136, MAX_TRACE_BYTES, "raise it")
            .unwrap_err()
            .to_string();
        assert!(e.contains("1.500e12 rows"), "{e}");
        assert!(e.contains("TiB"), "{e}");
        assert!(check_trace("dt_out_s", 1e-4, 15_001.0, 136, MAX_TRACE_BYTES, "").is_ok());
        assert!(check_trace("dt_out_s", 0.0, f64::INFINITY, 136, MAX_TRACE_BYTES, "").is_err());
    }

    #[test]
    fn echo_cuts_long_input_and_escapes_control_characters() {
        assert_eq!(echo("t_s,pm_mpa"), "t_s,pm_mpa");
        let long = "x".repeat(10_000);
        let e = echo(&long);
        assert!(e.len() < 120 && e.ends_with("(10000 characters)"), "{e}");
        assert_eq!(echo("a\u{1b}[31mb"), "a\\u{1b}[31mb");
    }

    #[test]
    fn non_regular_inputs_are_refused_without_opening_them() {
        let e = read_input(Path::new("/dev/zero"), "--params /dev/zero").unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let dir = std::env::temp_dir();
        assert!(read_input(&dir, "--params d").is_err());
    }

    #[test]
    fn a_file_that_is_not_utf8_is_refused_with_the_offset() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.toml");
        std::fs::write(&path, b"[valve]\nks = 3\xff\n").unwrap();
        let e = read_input(&path, "--params p.toml").unwrap_err().to_string();
        assert_eq!(e, "--params p.toml: is not UTF-8 text (invalid byte at offset 14)");
        std::fs::write(&path, b"[valve]\nks = 3\n").unwrap();
        assert_eq!(read_input(&path, "x").unwrap(), "[valve]\nks = 3\n");
    }

    #[test]
    fn human_sizes() {
        assert_eq!(human_bytes(512.0), "512 bytes");
        assert_eq!(human_bytes(1536.0), "1.5 KiB");
        assert_eq!(human_bytes(2.0 * 1024f64.powi(3)), "2.0 GiB");
    }
}
