//! The database file: a fixed 64-byte header, then the rkyv archive of [`ExperienceData`].
//!
//! ```text
//!  0  magic "TGRASPDB"        32  models u32
//!  8  format version u32      36  stable grasps u32
//! 12  header length u32 (64)  40  local entries u64
//! 16  schema hash u64         48  payload length u64
//! 24  build-config hash u64   56  payload CRC-32 u32
//!                             60  header CRC-32 u32 (of bytes 0-59)
//! ```
//!
//! The header's own checksum (from version 4 on; bytes 60-63 were reserved, zero, before)
//! lets a reader tell a file of an older format, which may be rebuilt, from a damaged one,
//! which must not be: a bit flipped in the version field is damage, not age.
//!
//! Written to a temporary file beside the target, synced, renamed into place: a reader never
//! sees half a file, and a mapping of the old file stays valid. Opening maps the file, checks
//! the header, then validates the archive's structure with bytecheck: over flat arrays of
//! numbers that costs microseconds and means no damaged file can lead to undefined
//! behaviour. `open` also verifies the checksum over every byte, the build-config hash and
//! the contact offsets, so that nothing damaged is served (`open_unverified` skips those,
//! for the open benchmark).

use crate::schema::{ArchivedExperienceData, ExperienceData, SCHEMA_DESCRIPTION};
use memmap2::Mmap;
use std::fs::File;
use std::path::{Path, PathBuf};

pub const MAGIC: [u8; 8] = *b"TGRASPDB";
/// Version 3: the hand's proximal offset and fingertip rows 5-7 follow GraspIt!'s files
/// (cells moved, so every stored contact did). Version 4: the header's own CRC-32.
/// Version 5: 64-bit relative pointers (rkyv's `pointer_width_64`), so that a database past
/// 2 GiB of arrays can be written (version 4's 32-bit offsets stopped at 4x the default).
pub const FORMAT_VERSION: u32 = 5;
/// The first version whose header carries its own CRC-32 in bytes 60-63.
const HEADER_CRC_SINCE: u32 = 4;
pub const HEADER_LEN: usize = 64;

/// A database file that cannot be used, and why.
#[derive(Debug, thiserror::Error)]
pub enum DbError {
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}: is a directory, not a database file")]
    NotAFile { path: PathBuf },
    #[error("{path}: empty file, not a database")]
    Empty { path: PathBuf },
    #[error("{path}: truncated: {actual} bytes, the header says {expected}")]
    Truncated {
        path: PathBuf,
        expected: u64,
        actual: u64,
    },
    #[error("{path}: not a tactile experience database (bad magic)")]
    BadMagic { path: PathBuf },
    #[error("{path}: format version {found} is newer than this build reads ({supported}); rebuild the database or update tgrasp")]
    NewerVersion {
        path: PathBuf,
        found: u32,
        supported: u32,
    },
    #[error("{path}: format version {found} is older than this build reads ({supported}); rebuild the database")]
    OlderVersion {
        path: PathBuf,
        found: u32,
        supported: u32,
    },
    #[error("{path}: written with another schema (hash {found:#018x}, expected {expected:#018x}); rebuild the database")]
    SchemaMismatch {
        path: PathBuf,
        found: u64,
        expected: u64,
    },
    #[error("{path}: damaged header: {why}")]
    BadHeader { path: PathBuf, why: String },
    #[error("{path}: damaged archive: {why}")]
    Corrupt { path: PathBuf, why: String },
    /// The archive is well-formed but its arrays disagree with one another.
    #[error("{path}: damaged archive: {problem}; rebuild the database")]
    Inconsistent {
        path: PathBuf,
        problem: crate::reader::ShapeError,
    },
    /// The header's build-config hash is not the hash of the build config in the archive.
    #[error("{path}: build-config hash mismatch (stored {stored:#018x}, computed {computed:#018x}): the file is damaged")]
    BuildHashMismatch {
        path: PathBuf,
        stored: u64,
        computed: u64,
    },
    #[error("{path}: checksum mismatch (stored {stored:#010x}, computed {computed:#010x}): the file is damaged")]
    ChecksumMismatch {
        path: PathBuf,
        stored: u32,
        computed: u32,
    },
}

/// FNV-1a, for the schema and build-config hashes (stable across builds and platforms).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

pub fn schema_hash() -> u64 {
    fnv1a(SCHEMA_DESCRIPTION.as_bytes()) ^ FORMAT_VERSION as u64
}

/// The parsed header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    pub format_version: u32,
    pub schema_hash: u64,
    pub build_hash: u64,
    pub models: u32,
    pub stable_grasps: u32,
    pub local_entries: u64,
    pub payload_len: u64,
    pub checksum: u32,
}

const _: () = assert!(
    HEADER_LEN.is_multiple_of(16),
    "the payload must stay 16-byte aligned"
);

impl Header {
    pub fn to_bytes(&self) -> [u8; HEADER_LEN] {
        let mut b = [0u8; HEADER_LEN];
        b[0..8].copy_from_slice(&MAGIC);
        b[8..12].copy_from_slice(&self.format_version.to_le_bytes());
        b[12..16].copy_from_slice(&(HEADER_LEN as u32).to_le_bytes());
        b[16..24].copy_from_slice(&self.schema_hash.to_le_bytes());
        b[24..32].copy_from_slice(&self.build_hash.to_le_bytes());
        b[32..36].copy_from_slice(&self.models.to_le_bytes());
        b[36..40].copy_from_slice(&self.stable_grasps.to_le_bytes());
        b[40..48].copy_from_slice(&self.local_entries.to_le_bytes());
        b[48..56].copy_from_slice(&self.payload_len.to_le_bytes());
        b[56..60].copy_from_slice(&self.checksum.to_le_bytes());
        let crc = crc32fast::hash(&b[0..60]);
        b[60..64].copy_from_slice(&crc.to_le_bytes());
        b
    }

    /// Parses and checks a header against this build; `file_len` is the whole file's size.
    pub fn parse(bytes: &[u8], file_len: u64, path: &Path) -> Result<Header, DbError> {
        let path = || path.to_path_buf();
        if bytes.is_empty() {
            return Err(DbError::Empty { path: path() });
        }
        if bytes.len() < 8 || bytes[0..8] != MAGIC {
            return Err(DbError::BadMagic { path: path() });
        }
        if bytes.len() < HEADER_LEN {
            return Err(DbError::Truncated {
                path: path(),
                expected: HEADER_LEN as u64,
                actual: file_len,
            });
        }
        let u32_at =
            |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        let u64_at = |i: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&bytes[i..i + 8]);
            u64::from_le_bytes(a)
        };
        let format_version = u32_at(8);
        // Is the header intact? Checked before the version is believed: only an intact
        // header of an older version is "older" (and may be rebuilt over).
        let damaged = |why: String| DbError::BadHeader { path: path(), why };
        if format_version >= HEADER_CRC_SINCE {
            let (stored, computed) = (u32_at(60), crc32fast::hash(&bytes[0..60]));
            if stored != computed {
                return Err(damaged(format!(
                    "header checksum mismatch (stored {stored:#010x}, computed {computed:#010x}; version field reads {format_version})"
                )));
            }
        } else if format_version == 0 {
            return Err(damaged("format version 0, which never existed".into()));
        } else if u32_at(60) != 0 {
            return Err(damaged(format!(
                "format version {format_version} with nonzero reserved bytes 60-63 ({:#010x}): a version that old kept them zero",
                u32_at(60)
            )));
        }
        if format_version > FORMAT_VERSION {
            return Err(DbError::NewerVersion {
                path: path(),
                found: format_version,
                supported: FORMAT_VERSION,
            });
        }
        if format_version < FORMAT_VERSION {
            return Err(DbError::OlderVersion {
                path: path(),
                found: format_version,
                supported: FORMAT_VERSION,
            });
        }
        if u32_at(12) as usize != HEADER_LEN {
            return Err(DbError::BadHeader {
                path: path(),
                why: format!("header length {} (expected {HEADER_LEN})", u32_at(12)),
            });
        }
        let header = Header {
            format_version,
            schema_hash: u64_at(16),
            build_hash: u64_at(24),
            models: u32_at(32),
            stable_grasps: u32_at(36),
            local_entries: u64_at(40),
            payload_len: u64_at(48),
            checksum: u32_at(56),
        };
        if header.schema_hash != schema_hash() {
            return Err(DbError::SchemaMismatch {
                path: path(),
                found: header.schema_hash,
                expected: schema_hash(),
            });
        }
        let expected = HEADER_LEN as u64 + header.payload_len;
        if file_len < expected {
            return Err(DbError::Truncated {
                path: path(),
                expected,
                actual: file_len,
            });
        }
        if file_len > expected {
            return Err(DbError::BadHeader {
                path: path(),
                why: format!(
                    "{} bytes past the payload length {}",
                    file_len - expected,
                    header.payload_len
                ),
            });
        }
        Ok(header)
    }
}

/// Writes the database atomically: temporary file, fsync, rename, fsync of the folder.
pub fn write_database(data: &ExperienceData, path: &Path) -> Result<Header, DbError> {
    let io = |error| DbError::Io {
        path: path.to_path_buf(),
        error,
    };
    let payload =
        rkyv::to_bytes::<rkyv::rancor::BoxedError>(data).map_err(|e| DbError::Corrupt {
            path: path.to_path_buf(),
            why: format!("cannot serialise: {e}"),
        })?;
    let header = Header {
        format_version: FORMAT_VERSION,
        schema_hash: schema_hash(),
        build_hash: fnv1a(data.build_config.as_bytes()),
        models: data.models.len() as u32,
        stable_grasps: data.stable.len() as u32,
        local_entries: data.local_entries() as u64,
        payload_len: payload.len() as u64,
        checksum: crc32fast::hash(&payload),
    };
    atomic_file::write_atomically(path, &[&header.to_bytes(), &payload]).map_err(io)?;
    Ok(header)
}

/// An open database: the memory map and, through [`ExperienceDb::data`], the archive read in
/// place. Cheap to open whatever its size.
#[derive(Debug)]
pub struct ExperienceDb {
    path: PathBuf,
    map: Mmap,
    header: Header,
}

impl ExperienceDb {
    /// Maps the file and checks all of it before anything is served: the header, the
    /// checksum over every payload byte, the archive's structure, the build-config hash,
    /// the counts and every contact offset. A file with any bit changed since it was written
    /// is refused, with the same error `verify` gives. Costs one pass over the file (which
    /// also maps every page in; bench `db-open` has the figures).
    pub fn open(path: &Path) -> Result<Self, DbError> {
        let db = Self::open_unverified(path)?;
        db.verify()?;
        Ok(db)
    }

    /// Maps the file, checks its header and validates the archive's structure and shape, but
    /// not the checksum nor the offsets: no damaged file can cause undefined behaviour, but
    /// a changed number would be served. For the open benchmark's comparison; a service
    /// uses [`ExperienceDb::open`].
    pub fn open_unverified(path: &Path) -> Result<Self, DbError> {
        let io = |error| DbError::Io {
            path: path.to_path_buf(),
            error,
        };
        let meta = std::fs::metadata(path).map_err(io)?;
        if meta.is_dir() {
            return Err(DbError::NotAFile {
                path: path.to_path_buf(),
            });
        }
        if meta.len() == 0 {
            return Err(DbError::Empty {
                path: path.to_path_buf(),
            });
        }
        let file = File::open(path).map_err(io)?;
        let map = map_file(&file).map_err(io)?;
        let header = Header::parse(&map[..map.len().min(HEADER_LEN)], map.len() as u64, path)?;
        rkyv::access::<ArchivedExperienceData, rkyv::rancor::BoxedError>(&map[HEADER_LEN..])
            .map_err(|e| DbError::Corrupt {
                path: path.to_path_buf(),
                why: format!("the archive's structure is invalid: {e}"),
            })?;
        let db = ExperienceDb {
            path: path.to_path_buf(),
            map,
            header,
        };
        db.check_counts()?;
        Ok(db)
    }

    fn check_counts(&self) -> Result<(), DbError> {
        let d = self.data();
        let h = &self.header;
        let entries = d.local_joints.len() / crate::schema::JOINTS;
        if d.models.len() != h.models as usize
            || d.stable.len() != h.stable_grasps as usize
            || entries as u64 != h.local_entries
        {
            return Err(DbError::Corrupt {
                path: self.path.clone(),
                why: format!(
                    "counts disagree with the header ({} models, {} stable grasps, {} entries)",
                    d.models.len(),
                    d.stable.len(),
                    entries
                ),
            });
        }
        crate::reader::check_shape(d).map_err(|problem| DbError::Inconsistent {
            path: self.path.clone(),
            problem,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn header(&self) -> &Header {
        &self.header
    }

    pub fn file_len(&self) -> u64 {
        self.map.len() as u64
    }

    /// The archive, read in place (no copy).
    #[allow(unsafe_code)]
    pub fn data(&self) -> &ArchivedExperienceData {
        // SAFETY: `open` validated these bytes with `rkyv::access` and the map is read-only;
        // the bytes cannot change while `self` holds the map (see `map_file`).
        unsafe { rkyv::access_unchecked::<ArchivedExperienceData>(&self.map[HEADER_LEN..]) }
    }

    /// Reads one byte of every page of the map, so that the pages are mapped in before the
    /// first query rather than faulted in by it (a service calls this once at start: its
    /// first queries are then as fast as the rest). Returns the pages touched.
    pub fn prefault(&self) -> usize {
        const PAGE: usize = 4096;
        let touched: u64 = self.map.iter().step_by(PAGE).map(|&b| b as u64).sum();
        std::hint::black_box(touched);
        self.map.len().div_ceil(PAGE)
    }

    /// Full check: the checksum over every payload byte, the build-config hash, and every
    /// contact offset.
    pub fn verify(&self) -> Result<(), DbError> {
        let computed = crc32fast::hash(&self.map[HEADER_LEN..]);
        if computed != self.header.checksum {
            return Err(DbError::ChecksumMismatch {
                path: self.path.clone(),
                stored: self.header.checksum,
                computed,
            });
        }
        let build_hash = fnv1a(self.data().build_config.as_bytes());
        if build_hash != self.header.build_hash {
            return Err(DbError::BuildHashMismatch {
                path: self.path.clone(),
                stored: self.header.build_hash,
                computed: build_hash,
            });
        }
        crate::reader::check_offsets(self.data()).map_err(|problem| DbError::Inconsistent {
            path: self.path.clone(),
            problem,
        })
    }
}

/// Maps a database file read-only.
#[allow(unsafe_code)]
fn map_file(file: &File) -> std::io::Result<Mmap> {
    // SAFETY: the contract of a file map is that nobody changes the file while it is mapped.
    // tactile-grasp never writes a database in place: `write_database` writes a new file and
    // renames it over the old one, which leaves existing maps on the old, unchanged inode.
    // Anyone else editing the file in place breaks the contract.
    unsafe { Mmap::map(file) }
}
