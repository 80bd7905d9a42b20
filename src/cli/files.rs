//! Shell-side file handling shared by the CLI and the service: finding scenarios by bundled name
//! or path, and writing files atomically. (The core modules never touch the file system.)

use crate::model::scenario::{Scenario, BUNDLED};
use anyhow::{bail, Context, Result};
use std::fs;
use std::io::Write;
use std::path::Path;

/// A scenario by bundled name, or by path (anything with a `/`, or ending in `.json`, or an
/// existing file). `None` gives the embedded default.
pub fn load_scenario(spec: Option<&str>) -> Result<Scenario> {
    let Some(spec) = spec else {
        return Ok(Scenario::embedded_default());
    };
    let looks_like_path =
        spec.contains('/') || spec.ends_with(".json") || Path::new(spec).is_file();
    if !looks_like_path {
        if let Some(s) = Scenario::bundled(spec) {
            return Ok(s);
        }
        let names: Vec<&str> = BUNDLED.iter().map(|(n, _)| *n).collect();
        bail!(
            "unknown scenario {spec:?}: not a bundled name ({}) and no such file",
            names.join(", ")
        );
    }
    let text =
        fs::read_to_string(spec).with_context(|| format!("cannot read scenario file {spec}"))?;
    Ok(Scenario::from_json(&text, spec)?)
}

/// The `*.safetensors` files directly in `dir`, in name order (policy directories).
pub fn policy_paths(dir: &Path) -> Result<Vec<std::path::PathBuf>> {
    let entries = fs::read_dir(dir)
        .with_context(|| format!("cannot read policy directory {}", dir.display()))?;
    let mut paths: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "safetensors") && p.is_file())
        .collect();
    paths.sort();
    Ok(paths)
}

/// Write `bytes` to `path` so that a crash at any moment leaves either the old file or the new
/// one, never a torn or zero-filled file: temp file beside it, fsync, rename, fsync the directory.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    fs::create_dir_all(dir)
        .with_context(|| format!("cannot create directory {}", dir.display()))?;
    let name = path
        .file_name()
        .with_context(|| format!("{} has no file name", path.display()))?;
    let tmp = dir.join(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> Result<()> {
        let mut f =
            fs::File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, path).with_context(|| format!("cannot rename into {}", path.display()))?;
        // The rename itself must reach the disk.
        if let Ok(d) = fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}
