//! Output files that are never half-written: everything goes to a temporary file beside the
//! target and is renamed over it only once complete, so an interrupted run leaves either the
//! old file or the new one, never a truncated one. A run killed before its rename leaves its
//! hidden temporary behind; the next run that writes into the same directory removes it (the
//! temporary names the host and process that made it, and that process is gone). The host is
//! in the name because a directory may be shared between machines (a cluster's file system):
//! a process id is only looked up on the host that made it.

use std::collections::BTreeSet;
use std::fs;
use std::io::{self, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

/// Writes `path` atomically: `write` fills a buffered temporary file in the same directory,
/// which is flushed, synced and renamed over `path`. On any error the temporary file is removed.
pub fn write_atomically<F>(path: &Path, write: F) -> io::Result<()>
where
    F: FnOnce(&mut BufWriter<fs::File>) -> io::Result<()>,
{
    let tmp = temporary_sibling(path);
    remove_dead_temporaries(path);
    let result = (|| {
        let file = fs::File::create(&tmp)?;
        let mut out = BufWriter::new(file);
        write(&mut out)?;
        out.flush()?;
        out.get_ref().sync_all()?;
        drop(out);
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Writes bytes atomically (see [`write_atomically`]).
pub fn write_bytes_atomically(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomically(path, |out| out.write_all(bytes))
}

/// `dir/.name.tmp-<host>-<pid>`: hidden, in the same directory (so the rename cannot cross
/// file systems), and distinct per host and process so two runs never write into each other's
/// file.
pub fn temporary_sibling(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".to_owned());
    let tmp_name = format!(
        ".{name}{TEMPORARY_MARK}{}-{}",
        host_name(),
        std::process::id()
    );
    parent_dir(path).join(tmp_name)
}

/// What separates an output's name from the host and process in its temporary's name.
const TEMPORARY_MARK: &str = ".tmp-";

/// The directory `path` is in (`.` for a bare file name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    }
}

/// This machine's host name as temporaries carry it: the kernel's, with anything but
/// `[A-Za-z0-9_-]` replaced by `_` (`localhost` where it cannot be read).
pub fn host_name() -> &'static str {
    static HOST: OnceLock<String> = OnceLock::new();
    HOST.get_or_init(|| {
        let name = fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
        let name: String = name
            .trim()
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        if name.is_empty() {
            "localhost".to_owned()
        } else {
            name
        }
    })
}

/// Removes the temporaries in `path`'s directory that this host's dead processes left
/// (`.name.tmp-<host>-<pid>` with no process `pid`): what killed runs left, of any output.
/// Each directory is scanned once per process, so writing many files into one directory costs
/// one scan. Best effort: a temporary that cannot be removed is left as it was.
fn remove_dead_temporaries(path: &Path) {
    static SCANNED: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());
    let dir = parent_dir(path);
    let key = fs::canonicalize(dir).unwrap_or_else(|_| dir.to_owned());
    if !SCANNED
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .insert(key)
    {
        return;
    }
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(dead_temporary_pid) else {
            continue;
        };
        if pid != std::process::id() && !process_is_running(pid) {
            let _ = fs::remove_file(entry.path());
        }
    }
}

/// The process id in `name` if it is a hidden temporary made on this host
/// (`.name.tmp-<host>-<pid>`).
fn dead_temporary_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix('.')?;
    let (_, made_by) = rest.rsplit_once(TEMPORARY_MARK)?;
    let (made_on, pid) = made_by.rsplit_once('-')?;
    (made_on == host_name()).then(|| pid.parse().ok())?
}

/// Whether process `pid` runs on this machine (Linux: it has a `/proc` entry). Where `/proc`
/// is missing, every process counts as running, so nothing is removed.
fn process_is_running(pid: u32) -> bool {
    !Path::new("/proc/self").exists() || Path::new(&format!("/proc/{pid}")).exists()
}

/// The bytes of a regular file of at most `limit` bytes: a device such as `/dev/zero`, a pipe
/// or a huge file is refused before it is read, not read until memory ends. `what` names the
/// kind of file in the error ("weave file or draft", "bake file").
pub fn read_bounded(path: &Path, limit: u64, what: &str) -> io::Result<Vec<u8>> {
    let file = fs::File::open(path)?;
    let meta = file.metadata()?;
    if !meta.is_file() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "not a regular file",
        ));
    }
    let too_large = |bytes: u64| {
        io::Error::new(
            io::ErrorKind::FileTooLarge,
            format!("{bytes} bytes: larger than any {what} (the limit is {limit} bytes)"),
        )
    };
    if meta.len() > limit {
        return Err(too_large(meta.len()));
    }
    // The file may grow between the check and the read: never read past the limit.
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_old_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        fs::write(&path, b"old").unwrap();
        let err = write_atomically(&path, |out| {
            out.write_all(b"partial")?;
            Err(io::Error::other("interrupted"))
        });
        assert!(err.is_err());
        assert_eq!(fs::read(&path).unwrap(), b"old");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_dead_run_s_temporaries_are_removed_and_live_or_other_hosts_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        let tmp = |name: &str, host: &str, pid: u32| {
            let path = dir.path().join(format!(".{name}.tmp-{host}-{pid}"));
            fs::write(&path, b"partial").unwrap();
            path
        };
        // No process has pid u32::MAX - 1 (Linux's pid_max is at most 2^22); init always runs.
        let dead = u32::MAX - 1;
        let dead_same = tmp("out.bin", host_name(), dead);
        let dead_other_output = tmp("other.bin", host_name(), dead);
        let live = tmp("out.bin", host_name(), 1);
        let other_host = tmp("out.bin", "another-host", dead);
        let user_file = dir.path().join(".notes.tmp-x");
        fs::write(&user_file, b"mine").unwrap();
        let path = dir.path().join("out.bin");
        write_bytes_atomically(&path, b"new").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"new");
        assert!(!dead_same.exists() && !dead_other_output.exists());
        assert!(live.exists() && other_host.exists() && user_file.exists());
    }

    #[test]
    fn a_temporary_names_this_host_and_process() {
        let tmp = temporary_sibling(Path::new("dir/out.exr"));
        let name = tmp.file_name().unwrap().to_str().unwrap();
        assert_eq!(tmp.parent(), Some(Path::new("dir")));
        assert_eq!(
            name,
            format!(".out.exr.tmp-{}-{}", host_name(), std::process::id())
        );
        assert_eq!(dead_temporary_pid(name), Some(std::process::id()));
        assert_eq!(dead_temporary_pid("out.exr.tmp-h-1"), None, "not hidden");
    }

    #[test]
    fn successful_write_replaces_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        fs::write(&path, b"old").unwrap();
        write_bytes_atomically(&path, b"new").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"new");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
