//! File I/O that loses nothing and trusts nothing: atomic writes (a crash leaves the old
//! file or the new one, never half of one) and the one read of every input file (blobs,
//! checkpoints, configs, reward files, scenarios, bench suites, keys): size-capped and of
//! regular files only, so a hostile or mistaken input (`/dev/zero`, a FIFO, a directory, a
//! gigabyte where a kilobyte belongs) is refused with one line instead of exhausting memory
//! or blocking forever.
//!
//! Each caller passes the cap of its format, kept beside the format and listed in
//! docs/spec.md's file section: [`MAX_BLOB_BYTES`] here (the runtime has no files),
//! `world::scenario::MAX_SCENARIO_FILE_BYTES`, the trainer's config and checkpoint caps,
//! firmware-sim's key-file cap.
//!
//! It does not parse: callers check the bytes they get.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// The largest model blob read. The largest one this runtime loads (4 layers of at most 64
/// units over the 158 observation features, f32 weights) is about 75 KB; 1 MiB leaves
/// room for every later layout without letting a mistaken file in.
pub const MAX_BLOB_BYTES: u64 = 1 << 20;

/// Why [`read_capped`] gave no bytes.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file could not be opened or read, or is not a regular file (a FIFO, a device, a
    /// socket or a directory: refused before any byte is read, with
    /// [`std::io::ErrorKind::InvalidInput`] and a message naming what it is).
    #[error("{}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file holds more than the cap allows.
    #[error("{}: larger than the cap of {max_bytes} bytes, refused", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// The cap, bytes.
        max_bytes: u64,
    },
}

impl FileError {
    /// What is wrong, without the path (for callers whose own message names the file).
    pub fn why(&self) -> String {
        match self {
            FileError::Read { source, .. } => source.to_string(),
            FileError::TooLarge { max_bytes, .. } => {
                format!("larger than the cap of {max_bytes} bytes, refused")
            }
        }
    }
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, synced, then renamed,
/// so a crash leaves either the old file or the new one, never half of one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// Opens `path` for reading without blocking on a FIFO (`O_NONBLOCK`: a FIFO with no
/// writer opens at once instead of waiting for one; on a regular file the flag changes
/// nothing).
#[cfg(unix)]
fn open_for_reading(path: &Path) -> std::io::Result<std::fs::File> {
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32)
        .open(path)
}

#[cfg(not(unix))]
fn open_for_reading(path: &Path) -> std::io::Result<std::fs::File> {
    std::fs::File::open(path)
}

/// What a file that is not a regular file is, for the refusal.
fn kind_of(t: std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a directory"
    } else {
        "not a regular file"
    }
}

/// Reads all of `path` if it is a regular file of at most `max_bytes` bytes.
///
/// The file is opened without blocking and checked on the open handle (so it cannot be
/// swapped between the check and the read): a FIFO, device, socket or directory is refused
/// before any byte is read; a file whose size already passes the cap is refused without
/// reading it; and at most `max_bytes + 1` bytes are read whatever the size said (the one
/// extra byte tells "exactly at the cap" from "over it"; files can grow while read).
pub fn read_capped(path: &Path, max_bytes: u64) -> Result<Vec<u8>, FileError> {
    let read_err = |source| FileError::Read {
        path: path.to_path_buf(),
        source,
    };
    let too_large = || FileError::TooLarge {
        path: path.to_path_buf(),
        max_bytes,
    };
    let file = open_for_reading(path).map_err(read_err)?;
    let meta = file.metadata().map_err(read_err)?;
    if !meta.is_file() {
        let why = format!("{}, not a regular file: refused", kind_of(meta.file_type()));
        return Err(read_err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            why,
        )));
    }
    if meta.len() > max_bytes {
        return Err(too_large());
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(read_err)?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_large());
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("world-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn write_atomic_then_read_capped_round_trips() {
        let p = scratch("round.bin");
        write_atomic(&p, b"hello").unwrap();
        assert_eq!(read_capped(&p, 5).unwrap(), b"hello");
        // Replacing leaves the new contents and no temporary file beside it.
        write_atomic(&p, b"bye").unwrap();
        assert_eq!(read_capped(&p, 1024).unwrap(), b"bye");
        let leftovers = std::fs::read_dir(p.parent().unwrap())
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .contains(".tmp")
            })
            .count();
        assert_eq!(leftovers, 0);
    }

    #[test]
    fn read_capped_refuses_one_byte_over_and_names_file_and_cap() {
        let p = scratch("over.bin");
        write_atomic(&p, b"123456").unwrap();
        let e = read_capped(&p, 5).unwrap_err();
        assert!(
            matches!(e, FileError::TooLarge { max_bytes: 5, .. }),
            "{e:?}"
        );
        let msg = e.to_string();
        assert!(msg.contains("over.bin") && msg.contains('5'), "{msg}");
        assert_eq!(e.why(), "larger than the cap of 5 bytes, refused");
    }

    #[test]
    fn read_capped_missing_file_names_it() {
        let e = read_capped(Path::new("/nonexistent/world/x.toml"), 10).unwrap_err();
        assert!(matches!(e, FileError::Read { .. }));
        assert!(e.to_string().contains("/nonexistent/world/x.toml"));
    }

    /// The message of a refused special file: what it is, that it is refused.
    #[cfg(unix)]
    fn refusal(path: &Path) -> String {
        let e = read_capped(path, 1 << 20).unwrap_err();
        match &e {
            FileError::Read { source, .. } => {
                assert_eq!(source.kind(), std::io::ErrorKind::InvalidInput, "{e}")
            }
            _ => panic!("{e:?}"),
        }
        let msg = e.to_string();
        assert!(msg.contains(&path.display().to_string()), "{msg}");
        assert!(msg.contains("not a regular file"), "{msg}");
        msg
    }

    #[cfg(unix)]
    #[test]
    fn endless_devices_and_directories_are_refused_before_any_read() {
        assert!(refusal(Path::new("/dev/zero")).contains("character device"));
        assert!(refusal(Path::new("/dev/null")).contains("character device"));
        let dir = scratch("a-dir");
        std::fs::create_dir_all(&dir).unwrap();
        assert!(refusal(&dir).contains("directory"));
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_without_a_writer_is_refused_at_once_not_waited_on() {
        let p = scratch("fifo.toml");
        let _ = std::fs::remove_file(&p);
        let made = std::process::Command::new("mkfifo")
            .arg(&p)
            .status()
            .unwrap();
        assert!(made.success());
        // Through a symlink too: the check is on what the open handle reached.
        let link = scratch("fifo-link.toml");
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(&p, &link).unwrap();
        // Before, the open blocked forever waiting for a writer; a thread keeps the test
        // from hanging should that come back.
        let (tx, rx) = std::sync::mpsc::channel();
        let (a, b) = (p.clone(), link.clone());
        std::thread::spawn(move || tx.send((refusal(&a), refusal(&b))).unwrap());
        let (direct, linked) = rx
            .recv_timeout(std::time::Duration::from_secs(20))
            .expect("a FIFO must be refused, not waited on");
        assert!(direct.contains("FIFO") && linked.contains("FIFO"));
        std::fs::remove_file(&link).unwrap();
        std::fs::remove_file(&p).unwrap();
    }

    #[test]
    fn a_file_over_the_cap_is_refused_from_its_size() {
        // A sparse 1 GiB file where a blob belongs: refused from its size, not read first.
        let p = scratch("huge.bin");
        let f = std::fs::File::create(&p).unwrap();
        f.set_len(1 << 30).unwrap();
        let e = read_capped(&p, MAX_BLOB_BYTES).unwrap_err();
        assert!(
            matches!(e, FileError::TooLarge { max_bytes, .. } if max_bytes == MAX_BLOB_BYTES),
            "{e:?}"
        );
        std::fs::remove_file(&p).unwrap();
    }
}
