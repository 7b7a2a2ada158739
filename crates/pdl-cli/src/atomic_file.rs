//! Output files that appear whole or not at all: written to a temporary file beside the target
//! and renamed over it only when everything succeeded.

use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::CliError;

/// A buffered writer to a temporary file that becomes `target` on [`AtomicFile::commit`].
pub struct AtomicFile {
    target: PathBuf,
    writer: BufWriter<tempfile::NamedTempFile>,
}

impl AtomicFile {
    /// Create the temporary file now, so an unwritable target fails before any work is done.
    pub fn create(target: &Path) -> Result<Self, CliError> {
        let bad = |why: String| CliError::Input(format!("--out {}: {why}", target.display()));
        if target.is_dir() {
            return Err(bad("is a directory".into()));
        }
        let dir = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let tmp = tempfile::Builder::new()
            .prefix(".pdl-partial-")
            .tempfile_in(dir)
            .map_err(|e| {
                // tempfile names its own random path; the user only needs the reason.
                let reason = e.to_string();
                bad(format!(
                    "cannot write there ({})",
                    reason.split(" at path").next().unwrap_or(&reason)
                ))
            })?;
        Ok(AtomicFile {
            target: target.to_path_buf(),
            writer: BufWriter::with_capacity(1 << 16, tmp),
        })
    }

    /// The writer, for streaming rows.
    pub fn writer(&mut self) -> &mut BufWriter<tempfile::NamedTempFile> {
        &mut self.writer
    }

    /// Flush, sync and rename into place.
    pub fn commit(self) -> Result<(), CliError> {
        let target = self.target;
        let bad = |why: String| CliError::Input(format!("--out {}: {why}", target.display()));
        let tmp = self
            .writer
            .into_inner()
            .map_err(|e| bad(format!("write failed ({})", e.error())))?;
        tmp.as_file()
            .sync_all()
            .map_err(|e| bad(format!("write failed ({e})")))?;
        tmp.persist(&target)
            .map_err(|e| bad(format!("cannot rename into place ({})", e.error)))?;
        Ok(())
    }
}
