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
        let target = resolve_link(target);
        let tmp = temp_beside(&target, "--out", "")?;
        Ok(AtomicFile {
            target,
            writer: BufWriter::with_capacity(1 << 16, tmp),
        })
    }

    /// The file this becomes.
    pub fn target(&self) -> &Path {
        &self.target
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
        readable_by_all(&target);
        Ok(())
    }
}

/// A temporary path beside `target` for a library that writes files by name (the plot backend);
/// renamed over `target` by [`AtomicPath::commit`], deleted if dropped.
pub struct AtomicPath {
    target: PathBuf,
    flag: &'static str,
    tmp: tempfile::TempPath,
}

impl AtomicPath {
    /// Reserve the temporary path now (ending in `suffix`, which the writer may need to pick
    /// its format), so an unwritable target fails before any work is done.
    pub fn create(target: &Path, flag: &'static str, suffix: &str) -> Result<Self, CliError> {
        let target = resolve_link(target);
        let tmp = temp_beside(&target, flag, suffix)?.into_temp_path();
        Ok(AtomicPath { target, flag, tmp })
    }

    /// Where to write.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Rename into place.
    pub fn commit(self) -> Result<(), CliError> {
        let (target, flag) = (self.target, self.flag);
        self.tmp.persist(&target).map_err(|e| {
            CliError::Input(format!(
                "{flag} {}: cannot rename into place ({})",
                target.display(),
                e.error
            ))
        })?;
        readable_by_all(&target);
        Ok(())
    }
}

/// A failed write of the `--out` file `target`: the reason, without the temporary file's name
/// (the temporary file is removed when the writer is dropped).
pub(crate) fn write_failed(target: &Path, e: std::io::Error) -> CliError {
    CliError::Input(format!(
        "--out {}: write failed ({}); nothing was written",
        target.display(),
        reason_of(&e)
    ))
}

/// An I/O error's message without tempfile's ` at path …` suffix: the user only needs the reason.
fn reason_of(e: &dyn std::fmt::Display) -> String {
    let reason = e.to_string();
    reason.split(" at path").next().unwrap_or(&reason).to_string()
}

/// Refuse an output `target` that cannot become a whole file: a directory, or an existing
/// device, pipe or socket (the final rename would replace it: `--out /dev/null` would delete the
/// device node). Errors name `flag` and the target.
pub(crate) fn check_target(target: &Path, flag: &str) -> Result<(), CliError> {
    let bad = |why: &str| Err(CliError::Input(format!("{flag} {}: {why}", target.display())));
    match std::fs::metadata(target) {
        Ok(m) if m.is_dir() => bad("is a directory"),
        Ok(m) if !m.is_file() => bad("is not a regular file (a device, pipe or socket); give a file path"),
        _ => Ok(()),
    }
}

/// The file a symbolic link points to, so that the rename replaces the file and keeps the link;
/// any other path unchanged.
pub(crate) fn resolve_link(target: &Path) -> PathBuf {
    match std::fs::symlink_metadata(target) {
        Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(target).unwrap_or_else(|_| target.to_path_buf()),
        _ => target.to_path_buf(),
    }
}

/// Temporary files are created private (0600); an output file is an ordinary one (0644).
pub(crate) fn readable_by_all(path: &Path) {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o644));
    }
}

/// A temporary file in `target`'s directory (so the final rename stays on one file system),
/// named `.pdl-partial-…suffix`; errors name `flag` and the target.
pub(crate) fn temp_beside(target: &Path, flag: &str, suffix: &str) -> Result<tempfile::NamedTempFile, CliError> {
    check_target(target, flag)?;
    let bad = |why: String| CliError::Input(format!("{flag} {}: {why}", target.display()));
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    tempfile::Builder::new()
        .prefix(".pdl-partial-")
        .suffix(suffix)
        .tempfile_in(dir)
        .map_err(|e| bad(format!("cannot write there ({})", reason_of(&e))))
}
