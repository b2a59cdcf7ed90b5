//! Output files written whole or not at all: each is written beside its final name and renamed
//! into place, so an interrupted or killed run never leaves a file that looks complete.

use std::path::Path;

use anyhow::{Context, Result};

/// Write `bytes` to `path` through `path` + `.tmp` and a rename.
pub fn write_atomic(path: &Path, bytes: impl AsRef<[u8]>) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}
