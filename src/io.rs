//! Output files that are never half-written: everything goes to a temporary file beside the
//! target and is renamed over it only once complete, so an interrupted run leaves either the
//! old file or the new one, never a truncated one. A run killed before its rename leaves its
//! hidden temporary behind; the next write to the same file removes it (the temporary names
//! the process and the host that made it, and that process is gone).
//!
//! The host is in the name because a directory shared over the network (the F cache of a
//! batch of tasks on many nodes) sees processes of other machines: two of them may have the
//! same process id, and whether one runs can only be told on its own host.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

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

/// `dir/.name.tmp-<pid>.<host>`: hidden, in the same directory (so the rename cannot cross
/// file systems), and distinct per process and host so two runs never write into each other's
/// file, even in a directory that several machines share.
pub fn temporary_sibling(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".to_owned());
    let tmp_name = format!(".{name}.tmp-{}.{}", std::process::id(), host_name());
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.join(tmp_name),
        _ => PathBuf::from(tmp_name),
    }
}

/// This machine's name as temporaries carry it: the kernel's host name with anything but
/// `[A-Za-z0-9-]` replaced by `_` (`localhost` where it cannot be read).
fn host_name() -> &'static str {
    static NAME: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    NAME.get_or_init(|| {
        let name = fs::read_to_string("/proc/sys/kernel/hostname")
            .ok()
            .map(|n| n.trim().to_owned())
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| "localhost".to_owned());
        name.chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect()
    })
}

/// Removes the temporaries of `path` (`.name.tmp-<pid>.<host>`, or `.name.tmp-<pid>` as older
/// versions wrote them) that this host's dead processes left: what a killed run left. Another
/// host's temporaries are left alone (its process may be running there). Best effort: a
/// temporary that cannot be removed is left as it was.
fn remove_dead_temporaries(path: &Path) {
    let (Some(name), dir) = (path.file_name(), path.parent()) else {
        return;
    };
    let dir = match dir {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let prefix = format!(".{}.tmp-", name.to_string_lossy());
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some((pid, host)) = file_name
            .to_str()
            .and_then(|n| n.strip_prefix(&prefix))
            .map(|rest| rest.split_once('.').unwrap_or((rest, host_name())))
        else {
            continue;
        };
        let Ok(pid) = pid.parse::<u32>() else {
            continue;
        };
        if host != host_name() {
            continue;
        }
        if pid != std::process::id() && !process_is_running(pid) {
            let _ = fs::remove_file(entry.path());
        }
    }
}

/// Whether process `pid` runs on this machine (Linux: it has a `/proc` entry). Where `/proc`
/// is missing, every process counts as running, so nothing is removed.
fn process_is_running(pid: u32) -> bool {
    !Path::new("/proc/self").exists() || Path::new(&format!("/proc/{pid}")).exists()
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
    fn a_dead_run_s_temporary_is_removed_and_a_live_one_kept() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        // No process has pid u32::MAX - 1 (Linux's pid_max is at most 2^22).
        let dead = dir.path().join(format!(".out.bin.tmp-{}", u32::MAX - 1));
        let live = dir.path().join(".out.bin.tmp-1"); // init: always running
        let other = dir.path().join(".other.bin.tmp-4294967294");
        let mine = dir
            .path()
            .join(format!(".out.bin.tmp-{}.{}", u32::MAX - 1, host_name()));
        let elsewhere = dir
            .path()
            .join(format!(".out.bin.tmp-{}.other-host", u32::MAX - 1));
        for p in [&dead, &live, &other, &mine, &elsewhere] {
            fs::write(p, b"partial").unwrap();
        }
        write_bytes_atomically(&path, b"new").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"new");
        assert!(!dead.exists() && !mine.exists());
        // Another host's temporary: its process may run there.
        assert!(live.exists() && other.exists() && elsewhere.exists());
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
