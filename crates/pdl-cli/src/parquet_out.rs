//! Parquet output of a study: the finished CSV journal converted column by column.
//!
//! A Parquet file is only valid once its footer is written, so a study that may be killed
//! streams its rows to a CSV journal (`FILE.parquet.partial.csv`, resumable like any CSV
//! table) and becomes `FILE.parquet` when the last run is done: written beside it in row groups
//! of 65 536 rows (bounded memory), then renamed into place.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::sync::Arc;

use parquet::data_type::{ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::parser::parse_message_type;
use pdl_core::batch::{Design, Study};

use crate::CliError;

const ROW_GROUP: usize = 65_536;

/// The columns of one row group.
#[derive(Default)]
struct Columns {
    run: Vec<i64>,
    status: Vec<ByteArray>,
    inputs: Vec<Vec<f64>>,
    metrics: Vec<Vec<f64>>,
    metric_def: Vec<Vec<i16>>,
    error: Vec<ByteArray>,
    error_def: Vec<i16>,
}

fn schema(study: &Study) -> String {
    let mut s = String::from("message study { required int64 run; ");
    if matches!(study.design, Design::MonteCarlo(_)) {
        s.push_str("required int64 stream; ");
    }
    s.push_str("required binary status (UTF8); ");
    for p in study.design.params() {
        s.push_str(&format!("required double {}; ", quote(p.path)));
    }
    for m in &study.metrics {
        s.push_str(&format!("optional double {m}; "));
    }
    s.push_str("optional binary error (UTF8); }");
    s
}

/// The schema parser takes plain identifiers: dots become `__` there and are restored after.
fn quote(path: &str) -> String {
    path.replace('.', "__")
}

/// Convert the CSV `journal` of `study` into the Parquet file `target` (atomically).
pub fn convert(study: &Study, journal: &Path, target: &Path) -> Result<(), CliError> {
    let bad = |why: String| CliError::Simulation(format!("--out {}: {why}", target.display()));
    let mut message = parse_message_type(&schema(study)).map_err(|e| bad(e.to_string()))?;
    // Restore the dotted parameter names.
    if let parquet::schema::types::Type::GroupType { fields, .. } = &mut message {
        for f in fields.iter_mut() {
            let name = f.name().replace("__", ".");
            if name != f.name() {
                let old = Arc::get_mut(f).expect("fresh schema");
                let builder = parquet::schema::types::Type::primitive_type_builder(&name, old.get_physical_type())
                    .with_repetition(old.get_basic_info().repetition());
                *old = builder.build().map_err(|e| bad(e.to_string()))?;
            }
        }
    }
    let tmp = crate::atomic_file::temp_beside(target, "--out", ".parquet")?;
    let props = Arc::new(WriterProperties::builder().build());
    let mut writer = SerializedFileWriter::new(tmp.reopen().map_err(|e| bad(e.to_string()))?, Arc::new(message), props)
        .map_err(|e| bad(e.to_string()))?;
    let reader = BufReader::new(std::fs::File::open(journal).map_err(|e| bad(e.to_string()))?);
    let mc = matches!(study.design, Design::MonteCarlo(_));
    let (n_in, n_m) = (study.design.params().len(), study.metrics.len());
    let lead = if mc { 3 } else { 2 };
    let n_cols = lead + n_in + n_m + 1;
    let mut cols = Columns {
        inputs: vec![Vec::new(); n_in],
        metrics: vec![Vec::new(); n_m],
        metric_def: vec![Vec::new(); n_m],
        ..Default::default()
    };
    let mut rows = 0usize;
    for (k, line) in reader.lines().enumerate().skip(1) {
        let line = line.map_err(|e| bad(e.to_string()))?;
        let f: Vec<&str> = line.splitn(n_cols, ',').collect();
        let corrupt = || bad(format!("journal line {} is malformed", k + 1));
        if f.len() != n_cols {
            return Err(corrupt());
        }
        cols.run.push(f[0].parse().map_err(|_| corrupt())?);
        cols.status.push(ByteArray::from(f[lead - 1]));
        for (c, v) in cols.inputs.iter_mut().zip(&f[lead..lead + n_in]) {
            c.push(v.parse().map_err(|_| corrupt())?);
        }
        for ((c, d), v) in cols
            .metrics
            .iter_mut()
            .zip(cols.metric_def.iter_mut())
            .zip(&f[lead + n_in..lead + n_in + n_m])
        {
            if v.is_empty() {
                d.push(0);
            } else {
                c.push(v.parse().map_err(|_| corrupt())?);
                d.push(1);
            }
        }
        let err = f[n_cols - 1];
        if err.is_empty() {
            cols.error_def.push(0);
        } else {
            let inner = err.trim_matches('"').replace("\"\"", "\"");
            cols.error.push(ByteArray::from(inner.as_str()));
            cols.error_def.push(1);
        }
        rows += 1;
        if rows == ROW_GROUP {
            write_group(&mut writer, &mut cols, mc).map_err(|e| bad(e.to_string()))?;
            rows = 0;
        }
    }
    if rows > 0 || cols.run.is_empty() {
        write_group(&mut writer, &mut cols, mc).map_err(|e| bad(e.to_string()))?;
    }
    writer.close().map_err(|e| bad(e.to_string()))?;
    tmp.as_file().sync_all().map_err(|e| bad(e.to_string()))?;
    tmp.persist(target)
        .map_err(|e| bad(format!("cannot rename into place ({})", e.error)))?;
    crate::atomic_file::readable_by_all(target);
    Ok(())
}

fn write_group(
    writer: &mut SerializedFileWriter<std::fs::File>,
    cols: &mut Columns,
    mc: bool,
) -> Result<(), parquet::errors::ParquetError> {
    let mut group = writer.next_row_group()?;
    let mut k = 0usize;
    let n_in = cols.inputs.len();
    let n_m = cols.metrics.len();
    while let Some(mut col) = group.next_column()? {
        let lead = if mc { 2 } else { 1 };
        if k == 0 || (mc && k == 1) {
            col.typed::<Int64Type>().write_batch(&cols.run, None, None)?;
        } else if k == lead {
            col.typed::<ByteArrayType>().write_batch(&cols.status, None, None)?;
        } else if k < lead + 1 + n_in {
            col.typed::<DoubleType>()
                .write_batch(&cols.inputs[k - lead - 1], None, None)?;
        } else if k < lead + 1 + n_in + n_m {
            let m = k - lead - 1 - n_in;
            col.typed::<DoubleType>()
                .write_batch(&cols.metrics[m], Some(&cols.metric_def[m]), None)?;
        } else {
            col.typed::<ByteArrayType>()
                .write_batch(&cols.error, Some(&cols.error_def), None)?;
        }
        col.close()?;
        k += 1;
    }
    group.close()?;
    *cols = Columns {
        inputs: vec![Vec::new(); n_in],
        metrics: vec![Vec::new(); n_m],
        metric_def: vec![Vec::new(); n_m],
        ..Default::default()
    };
    Ok(())
}
