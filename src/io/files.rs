//! Shell-side file handling shared by the CLI, the service and batch runs: finding scenarios by bundled name
//! or path, and writing files atomically. (The core modules never touch the file system.)

use crate::model::scenario::{Scenario, BUNDLED};
use anyhow::{bail, Context, Result};
use std::fs;
use std::io::Write;
use std::path::Path;

/// Largest scenario file read (bytes): a scenario at every limit of docs/model.md (10 000
/// basis functions, 10 000 no-fly zones, 1000 start positions) is about 3 MB.
pub const MAX_SCENARIO_BYTES: u64 = 64 << 20;
/// Largest policy file read (bytes).
pub const MAX_POLICY_BYTES: u64 = 256 << 20;
/// Largest training checkpoint read (bytes): a full replay buffer of 1e6 transitions at N = 20
/// is about 650 MB.
pub const MAX_CHECKPOINT_BYTES: u64 = 8 << 30;

/// A scenario by bundled name, or by path (anything with a `/`, or ending in `.json`, or an
/// existing path). `None` gives the embedded default.
pub fn load_scenario(spec: Option<&str>) -> Result<Scenario> {
    let Some(spec) = spec else {
        return Ok(Scenario::embedded_default());
    };
    let looks_like_path = spec.contains('/') || spec.ends_with(".json") || Path::new(spec).exists();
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
    let text = read_text(Path::new(spec), MAX_SCENARIO_BYTES, "scenario file")?;
    Ok(Scenario::from_json(&text, spec)?)
}

/// Read a regular file of at most `max` bytes. A directory, a device, a FIFO or a socket is
/// refused by name (opened without blocking, so a FIFO with no writer cannot hang the read), and
/// so is a file over the cap (read no further than the cap).
pub fn read_regular(path: &Path, max: u64, what: &str) -> Result<Vec<u8>> {
    use std::io::Read;
    use std::os::unix::fs::OpenOptionsExt;
    let f = fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .with_context(|| format!("cannot read {what} {}", path.display()))?;
    let meta = f
        .metadata()
        .with_context(|| format!("cannot read {what} {}", path.display()))?;
    if !meta.is_file() {
        bail!(
            "cannot read {what} {}: it is {}, not a regular file",
            path.display(),
            kind_of(&meta.file_type())
        );
    }
    let mut bytes = Vec::with_capacity(meta.len().min(max) as usize);
    f.take(max + 1)
        .read_to_end(&mut bytes)
        .with_context(|| format!("cannot read {what} {}", path.display()))?;
    if bytes.len() as u64 > max {
        bail!(
            "{what} {} is larger than {max} bytes; refusing to read it",
            path.display()
        );
    }
    Ok(bytes)
}

/// [`read_regular`] as UTF-8 text.
pub fn read_text(path: &Path, max: u64, what: &str) -> Result<String> {
    String::from_utf8(read_regular(path, max, what)?)
        .map_err(|_| anyhow::anyhow!("{what} {} is not UTF-8 text", path.display()))
}

/// What a file type is, for messages.
fn kind_of(t: &fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_dir() {
        "a directory"
    } else if t.is_symlink() {
        "a symbolic link"
    } else if t.is_fifo() {
        "a FIFO (named pipe)"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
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

/// Refuse to write at `path` when something other than a regular file is there: a symbolic link
/// (the write would replace the link, or with another writer follow it), a directory, a device,
/// a FIFO or a socket.
pub fn check_writable(path: &Path) -> Result<()> {
    match fs::symlink_metadata(path) {
        Ok(m) if !m.file_type().is_file() => bail!(
            "refusing to write {}: it is {}; remove it or choose another path",
            path.display(),
            kind_of(&m.file_type())
        ),
        _ => Ok(()),
    }
}

/// Write `bytes` to `path` so that a crash at any moment leaves either the old file or the new
/// one, never a torn or zero-filled file: temp file beside it, fsync, rename, fsync the directory.
/// Refuses (see [`check_writable`]) to write over anything but a regular file; the temp file is
/// created exclusively, so nothing planted at its name is followed.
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
    check_writable(path)?;
    let (tmp, mut f) = (0..64)
        .find_map(|k| {
            let tmp = dir.join(format!(
                ".{}.{}.{k}.tmp",
                name.to_string_lossy(),
                std::process::id()
            ));
            fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&tmp)
                .ok()
                .map(|f| (tmp, f))
        })
        .with_context(|| format!("cannot create a temporary file in {}", dir.display()))?;
    let result = (|| -> Result<()> {
        f.write_all(bytes)?;
        f.sync_all()?;
        // Checked again just before the rename, which replaces whatever is at `path` now.
        check_writable(path)?;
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

/// Whether two paths name the same place once resolved (`.`, `..`, symbolic links, relative
/// or absolute spellings). A path that does not exist yet is compared through its nearest
/// existing ancestor.
pub fn same_path(a: &Path, b: &Path) -> bool {
    match (resolve(a), resolve(b)) {
        (Some(x), Some(y)) => x == y,
        _ => false,
    }
}

/// `p` made absolute and canonical, component by component: every existing prefix with its
/// links resolved, `.` dropped and `..` taken from the resolved prefix.
pub fn resolve(p: &Path) -> Option<std::path::PathBuf> {
    use std::path::Component;
    let abs = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir().ok()?.join(p)
    };
    let mut out = std::path::PathBuf::new();
    for c in abs.components() {
        match c {
            Component::Prefix(_) | Component::RootDir => out.push(c),
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            Component::Normal(x) => {
                out.push(x);
                if let Ok(canon) = out.canonicalize() {
                    out = canon;
                }
            }
        }
    }
    Some(out)
}
