//! File I/O that loses nothing and trusts nothing: atomic writes (a crash leaves the old
//! file or the new one, never half of one) and size-capped reads (a hostile or mistaken
//! input such as `/dev/zero` given as a scenario file is refused after `max_bytes + 1`
//! bytes instead of exhausting memory).
//!
//! It does not parse: callers check the bytes they get.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// Why [`read_capped`] gave no bytes.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file could not be opened or read.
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

/// Reads all of `path` if it holds at most `max_bytes` bytes.
///
/// At most `max_bytes + 1` bytes are read (the one extra byte tells "exactly at the cap"
/// from "over it"), whatever the file claims its size is, so endless or huge inputs
/// (`/dev/zero`, a pipe, a mistaken multi-gigabyte file) cost bounded memory and time.
/// The length is not taken from metadata: special files report 0 and files can grow.
pub fn read_capped(path: &Path, max_bytes: u64) -> Result<Vec<u8>, FileError> {
    let read_err = |source| FileError::Read {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(read_err)?;
    let mut bytes = Vec::new();
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(read_err)?;
    if bytes.len() as u64 > max_bytes {
        return Err(FileError::TooLarge {
            path: path.to_path_buf(),
            max_bytes,
        });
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
    }

    #[test]
    fn read_capped_missing_file_names_it() {
        let e = read_capped(Path::new("/nonexistent/world/x.toml"), 10).unwrap_err();
        assert!(matches!(e, FileError::Read { .. }));
        assert!(e.to_string().contains("/nonexistent/world/x.toml"));
    }

    #[cfg(unix)]
    #[test]
    fn read_capped_stops_on_endless_input() {
        let e = read_capped(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert!(
            matches!(
                e,
                FileError::TooLarge {
                    max_bytes: 1048576,
                    ..
                }
            ),
            "{e:?}"
        );
    }
}
