//! A framed file as the experience database has one: a fixed 32-byte header, then the
//! payload.
//!
//! ```text
//!  0  magic (8 bytes, names the kind of file)
//!  8  format version u32
//! 12  header length u32 (32)
//! 16  payload length u64
//! 24  payload CRC-32 u32, then 4 reserved bytes
//! ```
//!
//! Written to a temporary file beside the target, synced, renamed into place. Reading checks
//! the magic, the version, the length and the checksum before the payload is decoded, so a
//! damaged file is refused with what is wrong with it and never half read.

use std::path::{Path, PathBuf};

pub const HEADER_LEN: usize = 32;

/// A kind of framed file: its magic, the version this build reads and writes, and what to
/// call it in errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FileKind {
    pub magic: [u8; 8],
    pub version: u32,
    pub what: &'static str,
}

/// A framed file that cannot be used, and why.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}: empty file, not a {what}")]
    Empty { path: PathBuf, what: &'static str },
    #[error("{path}: not a {what} (bad magic)")]
    BadMagic { path: PathBuf, what: &'static str },
    #[error("{path}: {what} format version {found}, this build reads {supported}; regenerate it")]
    Version {
        path: PathBuf,
        what: &'static str,
        found: u32,
        supported: u32,
    },
    #[error("{path}: truncated: {actual} bytes, the header says {expected}")]
    Truncated {
        path: PathBuf,
        expected: u64,
        actual: u64,
    },
    #[error("{path}: damaged header: {why}")]
    BadHeader { path: PathBuf, why: String },
    #[error("{path}: checksum mismatch (stored {stored:#010x}, computed {computed:#010x}): the file is damaged")]
    ChecksumMismatch {
        path: PathBuf,
        stored: u32,
        computed: u32,
    },
}

fn header(kind: &FileKind, payload: &[u8]) -> [u8; HEADER_LEN] {
    let mut b = [0u8; HEADER_LEN];
    b[0..8].copy_from_slice(&kind.magic);
    b[8..12].copy_from_slice(&kind.version.to_le_bytes());
    b[12..16].copy_from_slice(&(HEADER_LEN as u32).to_le_bytes());
    b[16..24].copy_from_slice(&(payload.len() as u64).to_le_bytes());
    b[24..28].copy_from_slice(&crc32fast::hash(payload).to_le_bytes());
    b
}

/// Writes header and payload atomically (`atomic_file`).
pub fn write(path: &Path, kind: &FileKind, payload: &[u8]) -> Result<(), FileError> {
    let io = |error| FileError::Io {
        path: path.to_path_buf(),
        error,
    };
    atomic_file::write_atomically(path, &[&header(kind, payload), payload]).map_err(io)
}

/// Reads a framed file and returns its payload once header and checksum are good.
pub fn read(path: &Path, kind: &FileKind) -> Result<Vec<u8>, FileError> {
    let bytes = std::fs::read(path).map_err(|error| FileError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    check(&bytes, path, kind).map(|payload| payload.to_vec())
}

/// Checks a framed file's bytes; the payload on success.
pub fn check<'a>(bytes: &'a [u8], path: &Path, kind: &FileKind) -> Result<&'a [u8], FileError> {
    let path = || path.to_path_buf();
    if bytes.is_empty() {
        return Err(FileError::Empty {
            path: path(),
            what: kind.what,
        });
    }
    if bytes.len() < 8 || bytes[0..8] != kind.magic {
        return Err(FileError::BadMagic {
            path: path(),
            what: kind.what,
        });
    }
    if bytes.len() < HEADER_LEN {
        return Err(FileError::Truncated {
            path: path(),
            expected: HEADER_LEN as u64,
            actual: bytes.len() as u64,
        });
    }
    let u32_at =
        |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    let version = u32_at(8);
    if version != kind.version {
        return Err(FileError::Version {
            path: path(),
            what: kind.what,
            found: version,
            supported: kind.version,
        });
    }
    if u32_at(12) as usize != HEADER_LEN {
        return Err(FileError::BadHeader {
            path: path(),
            why: format!("header length {} (expected {HEADER_LEN})", u32_at(12)),
        });
    }
    if u32_at(28) != 0 {
        return Err(FileError::BadHeader {
            path: path(),
            why: format!("reserved bytes 28-31 are {:#010x}, not zero", u32_at(28)),
        });
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&bytes[16..24]);
    let expected = HEADER_LEN as u64 + u64::from_le_bytes(len);
    let actual = bytes.len() as u64;
    if actual < expected {
        return Err(FileError::Truncated {
            path: path(),
            expected,
            actual,
        });
    }
    if actual > expected {
        return Err(FileError::BadHeader {
            path: path(),
            why: format!("{} bytes past the payload", actual - expected),
        });
    }
    let payload = &bytes[HEADER_LEN..];
    let (stored, computed) = (u32_at(24), crc32fast::hash(payload));
    if stored != computed {
        return Err(FileError::ChecksumMismatch {
            path: path(),
            stored,
            computed,
        });
    }
    Ok(payload)
}
