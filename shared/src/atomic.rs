//! Whole-file writes that a reader never sees half done: the bytes go to `<path>.tmp` in the same
//! folder (created new, so never through a symbolic link), are synced, and the temporary file is
//! renamed over `path` (atomic on one file system; a link at `path` is replaced, not followed).

use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The temporary name `write_atomic` writes `path` to first: `<path>.tmp`.
pub fn temporary_path(path: &Path) -> PathBuf {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    PathBuf::from(tmp)
}

/// Writes `bytes` to `path` atomically: to `<path>.tmp`, synced, then renamed over `path`. On an
/// error the temporary file is removed and the error names the file it concerns.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let tmp = temporary_path(path);
    let named =
        |what: &str, p: &Path, e: io::Error| io::Error::new(e.kind(), format!("cannot {what} {}: {e}", p.display()));
    // Created new (O_EXCL): a symbolic link or anything else planted at the temporary name is
    // removed (a link itself, never its target) and, planted again in between, makes the create
    // fail instead of being written through; the rename replaces a link at `path` itself.
    match std::fs::remove_file(&tmp) {
        Err(e) if e.kind() != io::ErrorKind::NotFound => return Err(named("replace", &tmp, e)),
        _ => {}
    }
    let written = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp).and_then(|mut f| {
        f.write_all(bytes)?;
        f.sync_all()
    });
    let result = match written {
        Ok(()) => std::fs::rename(&tmp, path).map_err(|e| named("rename to", path, e)),
        Err(e) => Err(named("write", &tmp, e)),
    };
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("marlas-atomic-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn replaces_the_file_and_leaves_no_temporary_file() {
        let dir = scratch("replace");
        let path = dir.join("table.md");
        std::fs::write(&path, b"old and longer").unwrap();
        write_atomic(&path, b"new").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        let names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, vec![std::ffi::OsString::from("table.md")]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn links_at_the_file_or_its_temporary_name_are_replaced_not_followed() {
        let dir = scratch("links");
        let (a, b) = (dir.join("a-target"), dir.join("b-target"));
        std::fs::write(&a, b"mine").unwrap();
        std::fs::write(&b, b"mine").unwrap();
        let path = dir.join("summary.json");
        std::os::unix::fs::symlink(&a, &path).unwrap();
        std::os::unix::fs::symlink(&b, temporary_path(&path)).unwrap();
        write_atomic(&path, b"new").unwrap();
        assert_eq!((std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap()), (b"mine".to_vec(), b"mine".to_vec()));
        assert!(std::fs::symlink_metadata(&path).unwrap().is_file());
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn files_differing_only_in_extension_get_their_own_temporary_names() {
        assert_eq!(temporary_path(Path::new("a/results.csv")), Path::new("a/results.csv.tmp"));
        assert_ne!(temporary_path(Path::new("results.csv")), temporary_path(Path::new("results.json")));
    }

    #[test]
    fn a_missing_folder_is_an_error_naming_the_file_and_leaves_nothing() {
        let dir = scratch("missing");
        let path = dir.join("no/such/x.png");
        let e = write_atomic(&path, b"x").unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
        assert!(e.to_string().contains("x.png.tmp"), "{e}");
        assert!(!dir.join("no").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_failed_rename_removes_the_temporary_file() {
        // A folder where the file should go: the rename fails, the old folder stays.
        let dir = scratch("rename");
        let path = dir.join("out");
        std::fs::create_dir_all(path.join("inside")).unwrap();
        let e = write_atomic(&path, b"x").unwrap_err();
        assert!(e.to_string().contains("cannot rename to"), "{e}");
        assert!(!temporary_path(&path).exists());
        assert!(path.join("inside").is_dir());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
