//! One writer per directory: a lock that a process holds on a directory it writes (a
//! training run, a sweep's output) so that a second process refuses at once instead of
//! interleaving its files with the first one's.
//!
//! The lock is an `flock` on the file [`LOCK_FILE`] inside the directory, holding the
//! holder's pid (for the refusal's message only). The kernel releases an `flock` when its
//! process ends, however it ends, so a lock left by a killed process is stale by
//! construction: the next [`DirLock::acquire`] takes it over without asking anyone.
//! Released normally, the lock file is removed (a finished run leaves no trace of it); a
//! process that opened the file just before that removal notices that the path no longer
//! names its file and opens the new one, so two holders can never both succeed.
//! `tools/sweep.py` takes its output directory's lock by the same rules (Python's
//! `fcntl.flock`).
//!
//! Scope: processes on one machine, or on a file system whose `flock` is shared between
//! machines (local disks, NFS v4). It does not decide what a directory holds or whether it
//! may be replaced: the commands that write runs do.

use std::fs::File;
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The lock file's name inside the locked directory.
pub const LOCK_FILE: &str = ".lock";

/// Why a directory could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another live process holds the lock.
    #[error("{}: in use by another process{}: wait for it to end (a lock left by a process that died is taken over)", dir.display(), holder.map(|p| format!(" (pid {p})")).unwrap_or_default())]
    Busy {
        /// The directory.
        dir: PathBuf,
        /// The holder's pid, when its lock file says.
        holder: Option<u32>,
    },
    /// The directory or its lock file could not be created, opened or locked.
    #[error("{}: cannot lock: {source}", path.display())]
    Io {
        /// The lock file (or the directory).
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

impl LockError {
    /// Whether `e` is [`LockError::Busy`] (a caller checks each link of its error chain).
    pub fn is_busy(e: &(dyn std::error::Error + 'static)) -> bool {
        matches!(e.downcast_ref::<LockError>(), Some(LockError::Busy { .. }))
    }
}

/// A held directory lock, released (and its file removed) when dropped or when the process
/// ends.
#[derive(Debug)]
pub struct DirLock {
    file: File,
    path: PathBuf,
}

/// Whether two metadata describe the same file.
#[cfg(unix)]
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    (a.dev(), a.ino()) == (b.dev(), b.ino())
}

/// Tries the lock without waiting: `Ok(false)` when another open file holds it.
#[cfg(unix)]
fn try_lock(file: &File) -> std::io::Result<bool> {
    use rustix::fs::{flock, FlockOperation};
    match flock(file, FlockOperation::NonBlockingLockExclusive) {
        Ok(()) => Ok(true),
        Err(e) if e == rustix::io::Errno::WOULDBLOCK => Ok(false),
        Err(e) => Err(e.into()),
    }
}

/// The lock file's path in `dir`, the directory created if missing.
fn lock_file_in(dir: &Path) -> Result<PathBuf, LockError> {
    std::fs::create_dir_all(dir).map_err(|source| LockError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    Ok(dir.join(LOCK_FILE))
}

impl DirLock {
    /// Locks `dir` (created if missing) for this process, or says who holds it.
    #[cfg(unix)]
    pub fn acquire(dir: &Path) -> Result<DirLock, LockError> {
        let path = lock_file_in(dir)?;
        let io = |source| LockError::Io {
            path: path.clone(),
            source,
        };
        // A holder that releases removes the file: whoever opened it just before must
        // open the new one. Each pass either locks the file the path names, finds it
        // held, or saw it removed; a few passes settle any race between live processes.
        for _ in 0..64 {
            let mut file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(io)?;
            if !try_lock(&file).map_err(io)? {
                let mut text = String::new();
                let _ = (&file).take(32).read_to_string(&mut text);
                return Err(LockError::Busy {
                    dir: dir.to_path_buf(),
                    holder: text.trim().parse().ok(),
                });
            }
            let held = file.metadata().map_err(io)?;
            match std::fs::symlink_metadata(&path) {
                Ok(named) if same_file(&held, &named) => {
                    file.set_len(0).map_err(io)?;
                    file.rewind().map_err(io)?;
                    writeln!(file, "{}", std::process::id()).map_err(io)?;
                    return Ok(DirLock { file, path });
                }
                // Removed (or replaced) by the holder that released it: try again.
                _ => continue,
            }
        }
        Err(io(std::io::Error::other(
            "the lock file keeps being replaced",
        )))
    }

    /// Without `flock` (not unix): a lock file created exclusively; a stale one must be
    /// removed by hand.
    #[cfg(not(unix))]
    pub fn acquire(dir: &Path) -> Result<DirLock, LockError> {
        let path = lock_file_in(dir)?;
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
        {
            Ok(mut file) => {
                let _ = writeln!(file, "{}", std::process::id());
                Ok(DirLock { file, path })
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(LockError::Busy {
                dir: dir.to_path_buf(),
                holder: None,
            }),
            Err(source) => Err(LockError::Io { path, source }),
        }
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        // Removed while still held, then released when `file` closes (see the module doc).
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.flush();
    }
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("world-lock-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    /// Locks `d` and checks that the lock file names this process.
    fn acquire_as_me(d: &Path) -> DirLock {
        let l = DirLock::acquire(d).unwrap();
        let pid = std::fs::read_to_string(l.path()).unwrap();
        assert_eq!(pid.trim(), std::process::id().to_string());
        l
    }

    #[test]
    fn a_second_holder_is_refused_until_the_first_releases_or_dies() {
        let d = scratch("twice");
        let first = acquire_as_me(&d);
        let e = DirLock::acquire(&d).unwrap_err();
        assert!(
            matches!(&e, LockError::Busy { holder: Some(p), .. } if *p == std::process::id()),
            "{e:?}"
        );
        assert!(LockError::is_busy(&e));
        let msg = e.to_string();
        assert!(
            msg.contains(&d.display().to_string()) && msg.contains("in use"),
            "{msg}"
        );
        drop(first);
        assert!(
            !d.join(LOCK_FILE).exists(),
            "released: the lock file is removed"
        );
        drop(acquire_as_me(&d));
        // A process that died holding the lock leaves its file with its pid; the kernel
        // dropped its flock, so the file alone does not block: it is taken over.
        std::fs::write(d.join(LOCK_FILE), "999999999\n").unwrap();
        drop(acquire_as_me(&d));
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_lock_held_by_another_process_refuses_and_dies_with_it() {
        // A shell locks the file with flock(1) on its descriptor 9, then becomes `sleep`,
        // which keeps the descriptor: one process holds the lock until it is killed.
        let d = scratch("child");
        std::fs::create_dir_all(&d).unwrap();
        let script = format!(
            "exec 9>'{}' && flock 9 && echo held && exec sleep 600",
            d.join(LOCK_FILE).display()
        );
        let mut child = std::process::Command::new("sh")
            .args(["-c", &script])
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        let mut out = std::io::BufReader::new(child.stdout.take().unwrap());
        std::io::BufRead::read_line(&mut out, &mut line).unwrap();
        if line.trim() != "held" {
            // No flock(1) on this machine: the other tests cover the rules.
            let _ = child.kill();
            let _ = child.wait();
            return;
        }
        assert!(matches!(
            DirLock::acquire(&d),
            Err(LockError::Busy { holder: None, .. })
        ));
        child.kill().unwrap();
        child.wait().unwrap();
        drop(acquire_as_me(&d));
        std::fs::remove_dir_all(&d).unwrap();
    }
}
