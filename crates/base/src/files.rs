//! Files written whole or not at all.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Write `bytes` to `path` atomically: the bytes go to a temporary file next to it, which is
/// flushed to disk (fsync) and renamed over `path`, and the folder is flushed so the rename
/// lasts; at every moment `path` is either its old content or the new one, whatever happens
/// to the process. Creates the folder when missing. A failed write removes its temporary file
/// and leaves `path` as it was.
///
/// The temporary file is `.NAME.PID.N.tmp` (`NAME` the file name, `PID` this process, `N` a
/// counter), unique per process and write. One that a process killed mid-write left is
/// removed by the next write to the same `path` from another process, so such leftovers
/// never pile up. (Two processes writing the same `path` at once: one of them may fail with an
/// error; `path` is always one complete file.)
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    static WRITES: AtomicU64 = AtomicU64::new(0);
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: cannot create folder: {e}", dir.display()))?;
    let file_name = path
        .file_name()
        .ok_or_else(|| format!("{}: not a file name", path.display()))?
        .to_string_lossy()
        .into_owned();
    let pid = std::process::id();
    remove_stale_temps(&dir, &file_name, pid);
    let tmp = dir.join(temp_name(&file_name, pid, WRITES.fetch_add(1, Ordering::Relaxed)));
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)?;
        // Make the rename durable where the platform allows opening a folder.
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("{}: cannot write: {e}", path.display())
    })
}

/// The temporary file name of write `n` of process `pid` to `file_name`.
fn temp_name(file_name: &str, pid: u32, n: u64) -> String {
    format!(".{file_name}.{pid}.{n}.tmp")
}

/// Remove the temporary files of `file_name` (see [`temp_name`]) in `dir` that processes
/// other than `pid` left; best effort. Names of other files never match: the part between
/// `.NAME.` and `.tmp` must be exactly two whole numbers.
fn remove_stale_temps(dir: &Path, file_name: &str, pid: u32) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let prefix = format!(".{file_name}.");
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(middle) = name.to_str().and_then(|n| n.strip_prefix(&prefix)?.strip_suffix(".tmp")) else {
            continue;
        };
        let Some((owner, n)) = middle.split_once('.') else { continue };
        if owner.parse::<u32>().is_ok_and(|o| o != pid) && n.parse::<u64>().is_ok() {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_write_removes_the_temporary_files_killed_writers_left() {
        let dir = std::env::temp_dir().join(format!("lpt-files-temps-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let pid = std::process::id();
        let other = pid.wrapping_add(1);
        let stale = dir.join(temp_name("a.json", other, 0));
        let kept = [
            dir.join(temp_name("b.json", other, 0)),   // another destination's
            dir.join(temp_name("a.json", pid, 9_999)), // this process's (a write in flight)
            dir.join(".a.json.x.tmp"),                 // not a name writes use
            dir.join(".a.json.5.6.7.tmp"),
        ];
        for p in kept.iter().chain([&stale]) {
            std::fs::write(p, b"junk").unwrap();
        }
        let dest = dir.join("a.json");
        write_atomic(&dest, b"one").unwrap();
        assert_eq!(std::fs::read(&dest).unwrap(), b"one");
        assert!(!stale.exists());
        assert!(kept.iter().all(|p| p.exists()));
        // Over an existing file, and nothing of this write is left behind.
        write_atomic(&dest, b"two").unwrap();
        assert_eq!(std::fs::read(&dest).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), kept.len() + 1);
        // A write that cannot rename (the destination is a folder) leaves nothing either.
        let folder = dir.join("c.json");
        std::fs::create_dir(&folder).unwrap();
        assert!(write_atomic(&folder, b"x").unwrap_err().contains("cannot write"));
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), kept.len() + 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
