//! `tgrasp-db build / inspect / verify` as a user runs them, on a tiny config.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tgrasp_db(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tgrasp-db"))
        .args(args)
        .output()
        .expect("run tgrasp-db")
}

fn tiny_config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/db-tiny.toml")
}

fn built(tag: &str) -> PathBuf {
    let out = std::env::temp_dir().join(format!("tgrasp-cli-{}-{tag}.rkyv", std::process::id()));
    let r = tgrasp_db(&[
        "build",
        "--config",
        tiny_config().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    out
}

#[test]
fn build_inspect_verify_round_trip() {
    let path = built("ok");
    let r = tgrasp_db(&["inspect", path.to_str().unwrap(), "--json"]);
    assert!(r.status.success());
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(v["models"], 4);
    assert_eq!(v["stable_grasps"], 4);
    assert_eq!(v["local_entries"], 12);
    assert!(v["contacts_per_entry_mean"].as_f64().unwrap() > 3.0);
    assert!(v["build_config"].as_str().unwrap().contains("[grid]"));
    let r = tgrasp_db(&["verify", path.to_str().unwrap()]);
    assert!(r.status.success());
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(stdout.contains(": ok"), "{stdout}");
    // Each of the 4 stable grasps closed again, with one of its entries.
    assert!(
        stdout.contains(": 8 sampled grasps simulated again, each as stored"),
        "{stdout}"
    );
    std::fs::remove_file(&path).unwrap();
}

fn damaged(tag: &str, damage: impl FnOnce(&mut Vec<u8>)) -> PathBuf {
    let path = built(tag);
    let mut bytes = std::fs::read(&path).unwrap();
    damage(&mut bytes);
    std::fs::write(&path, bytes).unwrap();
    path
}

fn refuses(command: &str, path: &Path, needle: &str) {
    let r = tgrasp_db(&[command, path.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{command}: {err}");
    assert!(
        err.contains(needle) && err.contains(path.to_str().unwrap()),
        "{command}: {err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(!err.contains("panicked"));
}

#[test]
fn bad_files_exit_1_with_a_one_line_error() {
    let truncated = damaged("trunc", |b| b.truncate(b.len() / 2));
    let magic = damaged("magic", |b| b[0] = b'X');
    // A version field changed without the header's CRC: damage, not a newer file.
    let version = damaged("version", |b| b[8] = 7);
    let checksum = damaged("sum", |b| b[57] ^= 1);
    // In the middle of the payload: inside the arrays' numbers, which only the checksum
    // can tell from good ones (near the end lie the archive's pointers, whose damage the
    // structure check names first).
    let flipped = damaged("flip", |b| {
        let i = 64 + (b.len() - 64) / 2;
        b[i] ^= 0x01;
    });
    let empty = damaged("empty", |b| b.clear());
    for command in ["inspect", "verify"] {
        refuses(command, &truncated, "truncated");
        refuses(command, &magic, "bad magic");
        refuses(command, &version, "damaged header");
        refuses(command, &empty, "empty file");
    }
    refuses("verify", &checksum, "checksum mismatch");
    // A flipped bit in the archive: inspect may or may not notice (it reads the header and
    // the structure), verify always does.
    let r = tgrasp_db(&["verify", flipped.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(1));
    // `query` opens the database as a service does, checksum included: the flipped bit is
    // refused before any answer (it once answered y = 5.6e19 mm with exit 0).
    let r = tgrasp_db(&[
        "query",
        "--db",
        flipped.to_str().unwrap(),
        "--object",
        "cylinder:diameter=60,height=150",
        "--pose-error",
        "10,0,0",
    ]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(err.contains("checksum mismatch"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(r.stdout.is_empty());
    let dir = std::env::temp_dir();
    refuses("verify", &dir, "is a directory");
    for p in [truncated, magic, version, checksum, flipped, empty] {
        std::fs::remove_file(p).unwrap();
    }
}

/// `tgrasp-db build` of `config`, out to a file that must never appear.
fn build_refused(config: &Path) -> std::process::Output {
    tgrasp_db(&[
        "build",
        "--config",
        config.to_str().unwrap(),
        "--out",
        "/tmp/never.rkyv",
        "--quiet",
    ])
}

#[test]
fn bad_build_config_names_the_field() {
    let bad = std::env::temp_dir().join(format!("tgrasp-cli-{}-bad.toml", std::process::id()));
    let text = std::fs::read_to_string(tiny_config())
        .unwrap()
        .replace("step = 10 }", "step = -1 }");
    std::fs::write(&bad, text).unwrap();
    let r = build_refused(&bad);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1));
    assert!(
        err.contains("grid.x_mm") && err.contains("step must be positive"),
        "{err}"
    );
    std::fs::write(&bad, "[primitives]\nbox_widths_mm = 3\n").unwrap();
    let r = build_refused(&bad);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("box_widths_mm") && err.contains("bad.toml"),
        "{err}"
    );
    std::fs::remove_file(&bad).unwrap();
    assert!(!Path::new("/tmp/never.rkyv").exists());
}
