//! Writes a file so that a reader, or a crash, sees the old file or the whole new one, never
//! a part: the bytes go to a temporary file beside it (same folder, so the rename stays on
//! one file system), which is synced, renamed over the path, and the folder synced so the
//! rename itself survives a power cut. The experience database and the stability model are
//! written this way.

use std::fs::File;
use std::io::Write;
use std::path::Path;

/// Writes `parts`, one after another, as the whole content of `path`, creating its folder
/// if need be. On an error the temporary file is removed and `path` is as it was.
pub fn write_atomically(path: &Path, parts: &[&[u8]]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .map_or("file".into(), |n| n.to_string_lossy().into_owned());
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = File::create(&tmp)?;
        for part in parts {
            f.write_all(part)?;
        }
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        File::open(dir)?.sync_all()
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::write_atomically;

    #[test]
    fn the_file_holds_all_parts_and_no_temporary_is_left() {
        let dir = std::env::temp_dir().join(format!("atomic-file-{}", std::process::id()));
        let path = dir.join("nested").join("out.bin");
        write_atomically(&path, &[b"head", b"", b"payload"]).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"headpayload");
        write_atomically(&path, &[b"new"]).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        let left: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, vec![std::ffi::OsString::from("out.bin")]);
        // A path whose folder cannot be made: an error, nothing written.
        let blocked = path.join("under-a-file");
        assert!(write_atomically(&blocked, &[b"x"]).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
