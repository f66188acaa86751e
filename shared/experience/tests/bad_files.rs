//! Damaged database files: every kind gives an error naming the file and the problem, never
//! a panic; random corruption never panics the reader.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

mod common;

use experience::{DbError, ExperienceDb};
use proptest::prelude::*;
use std::path::PathBuf;
use std::sync::OnceLock;

/// One good file's bytes, built once per test binary.
fn good_bytes() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        let path = scratch("good");
        common::build_to(common::TINY_CONFIG, &path, 2);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        bytes
    })
}

fn scratch(tag: &str) -> PathBuf {
    let thread =
        format!("{:?}", std::thread::current().id()).replace(|c: char| !c.is_ascii_digit(), "");
    std::env::temp_dir().join(format!(
        "tgrasp-bad-{}-{tag}-{thread}.rkyv",
        std::process::id()
    ))
}

/// Opens a file with these bytes (`open` verifies the checksum, the build hash and the
/// offsets itself).
fn open_bytes(tag: &str, bytes: &[u8]) -> Result<ExperienceDb, DbError> {
    let path = scratch(tag);
    std::fs::write(&path, bytes).unwrap();
    let result = ExperienceDb::open(&path);
    std::fs::remove_file(&path).unwrap();
    result
}

fn message(tag: &str, bytes: &[u8]) -> String {
    let e = open_bytes(tag, bytes).expect_err("a damaged file must not open and verify");
    let text = e.to_string();
    assert!(
        text.contains(&format!("-{tag}-")),
        "error does not name the file: {text}"
    );
    assert!(!text.contains('\n'), "one line: {text}");
    text
}

#[test]
fn good_file_opens_and_verifies() {
    let db = open_bytes("good-open", good_bytes()).unwrap();
    assert_eq!(db.data().entry_count(), 4 * 3);
    // Every 4 KiB page of the map, the partial last one included.
    assert_eq!(db.prefault() as u64, db.file_len().div_ceil(4096));
    assert!(db.file_len() > 4096, "the test file spans several pages");
}

#[test]
fn truncated_file() {
    let b = good_bytes();
    assert!(message("truncated", &b[..b.len() - 100]).contains("truncated"));
    assert!(message("truncated-header", &b[..40]).contains("truncated"));
}

#[test]
fn empty_file_and_directory() {
    assert!(message("empty", &[]).contains("empty file"));
    let dir = std::env::temp_dir().join(format!("tgrasp-bad-dir-{}.rkyv", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let e = ExperienceDb::open(&dir).unwrap_err().to_string();
    std::fs::remove_dir(&dir).unwrap();
    assert!(
        e.contains("is a directory") && e.contains("tgrasp-bad-dir"),
        "{e}"
    );
}

#[test]
fn wrong_magic() {
    let mut b = good_bytes().to_vec();
    b[0..8].copy_from_slice(b"NOTADBXX");
    assert!(message("magic", &b).contains("bad magic"));
}

/// Recomputes the header's own CRC (bytes 60-63) after a test changed a header field, as a
/// writer of those values would have: the test then reaches the check behind it.
fn reseal(b: &mut [u8]) {
    let crc = crc32fast::hash(&b[0..60]);
    b[60..64].copy_from_slice(&crc.to_le_bytes());
}

/// The good file with another version field, sealed.
fn with_version(version: u32) -> Vec<u8> {
    let mut b = good_bytes().to_vec();
    b[8..12].copy_from_slice(&version.to_le_bytes());
    reseal(&mut b);
    b
}

#[test]
fn newer_format_version() {
    let m = message("version", &with_version(99));
    assert!(m.contains("format version 99 is newer"), "{m}");
}

#[test]
fn an_older_format_is_older_only_when_its_header_is_intact() {
    // A file as version 3 wrote it: bytes 60-63 reserved, zero.
    let mut old = with_version(3);
    old[60..64].fill(0);
    assert!(matches!(
        open_bytes("old-v3", &old),
        Err(DbError::OlderVersion { found: 3, .. })
    ));
    // The same, with the reserved bytes not zero: damaged, not old.
    old[61] = 1;
    let m = message("old-reserved", &old);
    assert!(
        m.contains("damaged header") && m.contains("reserved bytes"),
        "{m}"
    );
    let m = message("version-0", &with_version(0));
    assert!(m.contains("version 0"), "{m}");
}

#[test]
fn one_bit_flipped_in_the_header_is_damage_never_an_older_version() {
    // Before the header had its own CRC, version 3 with a bit flipped read as 2 or 1,
    // counted as "older", and `tgrasp experiment` rebuilt over the file.
    let good = good_bytes();
    let mut refused_as_damaged = 0;
    for i in 0..experience::file::HEADER_LEN {
        for bit in 0..8 {
            let mut b = good.to_vec();
            b[i] ^= 1 << bit;
            match open_bytes("header-flip", &b) {
                Ok(_) => panic!("byte {i} bit {bit} flipped: opened"),
                Err(DbError::OlderVersion { found, .. }) => {
                    panic!("byte {i} bit {bit} flipped: read as older version {found}")
                }
                Err(DbError::BadHeader { .. }) => refused_as_damaged += 1,
                // The magic is checked first.
                Err(DbError::BadMagic { .. }) => assert!(i < 8, "byte {i}"),
                Err(e) => panic!("byte {i} bit {bit} flipped: {e}"),
            }
        }
    }
    assert_eq!(refused_as_damaged, (experience::file::HEADER_LEN - 8) * 8);
}

#[test]
fn checksum_mismatch() {
    let mut b = good_bytes().to_vec();
    b[56] ^= 0xff;
    reseal(&mut b);
    let m = message("checksum", &b);
    assert!(
        m.contains("checksum mismatch") && !m.contains("header"),
        "{m}"
    );
}

#[test]
fn one_bit_flipped_anywhere_in_the_payload_is_refused_at_open() {
    // Every byte of the payload, one bit of it flipped (the bit turns with the byte): `open`
    // refuses every one with the checksum error `verify` gives (CRC-32 catches every
    // single-bit error), and the unverified open would have served some of them.
    let good = good_bytes();
    let mut refused = 0;
    let mut served_unverified = 0;
    let path = scratch("flip");
    for i in experience::file::HEADER_LEN..good.len() {
        let mut b = good.to_vec();
        b[i] ^= 1 << (i % 8);
        std::fs::write(&path, &b).unwrap();
        let m = ExperienceDb::open(&path).unwrap_err().to_string();
        // The checksum, or the structure checked before it (a length or a string the flip
        // made impossible): refused either way, in one line.
        assert!(
            (m.contains("checksum mismatch") || m.contains("damaged archive")) && !m.contains('\n'),
            "{m}"
        );
        refused += 1;
        served_unverified += ExperienceDb::open_unverified(&path).is_ok() as usize;
    }
    std::fs::remove_file(&path).unwrap();
    assert_eq!(refused, good.len() - experience::file::HEADER_LEN);
    // Flips the structure does not notice (numbers changed): only the checksum sees them.
    assert!(
        served_unverified > 0,
        "some flips are structurally valid ({served_unverified} of {refused})"
    );
}

#[test]
fn a_flipped_build_config_hash_is_refused() {
    let mut b = good_bytes().to_vec();
    b[24] ^= 0x01;
    reseal(&mut b);
    let m = message("build-hash", &b);
    assert!(m.contains("build-config hash mismatch"), "{m}");
}

#[test]
fn rkyv_errors_say_what_is_wrong() {
    // A payload whose checksum is right but whose archive is not: the structural error
    // names what bytecheck found, not "failed without error information".
    let good = good_bytes();
    let mut b = good.to_vec();
    let n = b.len();
    for v in &mut b[n - 8..] {
        *v = 0xff;
    }
    let crc = crc32fast::hash(&b[experience::file::HEADER_LEN..]);
    b[56..60].copy_from_slice(&crc.to_le_bytes());
    reseal(&mut b);
    let path = scratch("rkyv");
    std::fs::write(&path, &b).unwrap();
    let m = ExperienceDb::open_unverified(&path)
        .unwrap_err()
        .to_string();
    std::fs::remove_file(&path).unwrap();
    assert!(m.contains("structure is invalid"), "{m}");
    assert!(!m.contains("without error information"), "{m}");
}

/// Writes `data` and opens it.
fn open_data(tag: &str, data: &experience::ExperienceData) -> Result<ExperienceDb, DbError> {
    let path = scratch(tag);
    experience::write_database(data, &path).unwrap();
    let result = ExperienceDb::open(&path);
    std::fs::remove_file(&path).unwrap();
    result
}

#[test]
fn inconsistent_arrays_say_which_array_and_how() {
    use experience::ShapeError;
    let good = common::build_data(common::TINY_CONFIG, 2);
    // A readings array one value short: open refuses it, naming the array and the lengths.
    let mut d = good.clone();
    d.local_readings.pop();
    let expected = good.local_readings.len();
    match open_data("short-readings", &d) {
        Err(DbError::Inconsistent { problem, .. }) => assert_eq!(
            problem,
            ShapeError::Length {
                array: "local_readings",
                len: expected - 1,
                expected,
            }
        ),
        other => panic!("{:?}", other.map(|_| ())),
    }
    // The query's index one block short (its most-contacts bound): refused at open, named.
    let mut d = good.clone();
    d.block_max_contacts.pop();
    match open_data("short-index", &d) {
        Err(DbError::Inconsistent { problem, .. }) => assert_eq!(
            problem,
            ShapeError::Length {
                array: "block_max_contacts",
                len: good.block_max_contacts.len() - 1,
                expected: good.block_max_contacts.len(),
            }
        ),
        other => panic!("{:?}", other.map(|_| ())),
    }
    // Contact offsets out of order: verify refuses them, naming the array and where.
    let mut d = good.clone();
    d.local_contact_offsets[1] = d.local_contact_offsets[2] + 1;
    let e = open_data("backwards-offsets", &d).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("damaged archive: local_contact_offsets go backwards at offset 2"),
        "{text}"
    );
    assert!(matches!(
        e,
        DbError::Inconsistent {
            problem: ShapeError::OffsetsBackwards {
                array: "local_contact_offsets",
                index: 2
            },
            ..
        }
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10_000))]
    #[test]
    fn arbitrary_bytes_are_refused_with_one_line(
        bytes in prop::collection::vec(any::<u8>(), 0..512),
        header in any::<bool>(),
    ) {
        // Arbitrary bytes, half of them behind a real header (so that the reader gets past
        // the magic and the version): never a panic, never served, one line naming the file.
        let mut b = if header { good_bytes()[..64].to_vec() } else { Vec::new() };
        b.extend_from_slice(&bytes);
        let e = open_bytes("arbitrary", &b).map(|_| ()).unwrap_err().to_string();
        prop_assert!(e.contains("-arbitrary-") && !e.contains('\n'), "{}", e);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2_000))]
    #[test]
    fn random_corruption_never_panics(flips in prop::collection::vec((any::<usize>(), any::<u8>()), 1..20), cut in any::<usize>()) {
        let mut b = good_bytes().to_vec();
        for (at, value) in flips {
            let i = at % b.len();
            b[i] = value;
        }
        if cut % 4 == 0 {
            b.truncate(cut % (b.len() + 1));
        }
        // Whatever happens, no panic; if it opens, reading every entry does not panic.
        if let Ok(db) = open_bytes("random", &b) {
            let d = db.data();
            for j in 0..d.entry_count() {
                let _ = (d.entry_contacts(j).len(), d.entry_joints(j), d.entry_adjustment(j));
            }
        }
    }
}

#[test]
fn the_archive_is_its_arrays_and_a_few_hundred_bytes() {
    let data = common::build_data(common::TINY_CONFIG, 1);
    let path = scratch("sized");
    let written = experience::write_database(&data, &path).unwrap();
    let file = std::fs::metadata(&path).unwrap().len();
    std::fs::remove_file(&path).unwrap();
    let arrays = data.array_bytes();
    assert!(
        arrays <= file && file - arrays < 4096,
        "arrays {arrays} B, file {file} B"
    );
    assert_eq!(written.local_entries, data.local_entries() as u64);
}
