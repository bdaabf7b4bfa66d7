//! Atomic file output: a reader never sees a half-written file, and a
//! write never replaces anything but a regular file.

use std::fs;
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` through a temporary file in the same folder,
/// synced and then renamed over the target. Refuses a target that exists
/// and is not a regular file (a folder, a symlink, a device).
pub fn atomic_write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    check_replaceable(path)?;
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    fs::rename(&tmp, path).inspect_err(|_| {
        let _ = fs::remove_file(&tmp);
    })
}

/// Ok when `path` is absent or a regular file (not followed if a symlink).
pub fn check_replaceable(path: &Path) -> std::io::Result<()> {
    match fs::symlink_metadata(path) {
        Ok(m) if !m.file_type().is_file() => Err(std::io::Error::other(
            "exists and is not a regular file (a folder, symlink or device); refusing to replace it",
        )),
        _ => Ok(()),
    }
}

/// Appends `bytes` to `path` in one write, creating it; refuses a target
/// that is not a regular file, as [`atomic_write`] does.
pub fn append(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    check_replaceable(path)?;
    fs::OpenOptions::new().create(true).append(true).open(path)?.write_all(bytes)
}

/// True for the name of a temporary file of [`atomic_write`]: `.NAME.tmpPID`.
fn is_temporary(name: &str) -> bool {
    name.starts_with('.')
        && name.rsplit_once(".tmp").is_some_and(|(_, pid)| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
}

/// Removes the temporary files an interrupted [`atomic_write`] left in `dir`;
/// returns how many.
pub fn remove_stale_temporaries(dir: &Path) -> usize {
    let Ok(entries) = fs::read_dir(dir) else { return 0 };
    entries
        .flatten()
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()) && is_temporary(&e.file_name().to_string_lossy()))
        .filter(|e| fs::remove_file(e.path()).is_ok())
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_refuse_anything_but_a_regular_file_and_stale_temporaries_go() {
        let dir = std::env::temp_dir().join(format!("dem-core-io-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(dir.join("sub")).unwrap();
        atomic_write(&dir.join("a.txt"), b"one").unwrap();
        atomic_write(&dir.join("a.txt"), b"two").unwrap();
        assert_eq!(fs::read(dir.join("a.txt")).unwrap(), b"two");
        assert!(atomic_write(&dir.join("sub"), b"x").is_err());
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(dir.join("a.txt"), dir.join("link")).unwrap();
            assert!(atomic_write(&dir.join("link"), b"x").is_err());
            assert_eq!(fs::read(dir.join("a.txt")).unwrap(), b"two");
        }
        fs::write(dir.join(".a.txt.tmp123"), b"half").unwrap();
        fs::write(dir.join(".keep.tmpx"), b"not ours").unwrap();
        assert_eq!(remove_stale_temporaries(&dir), 1);
        assert!(dir.join(".keep.tmpx").exists() && !dir.join(".a.txt.tmp123").exists());
        let _ = fs::remove_dir_all(&dir);
    }
}
