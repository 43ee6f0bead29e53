#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

use std::fs::File;
use std::io::{self, Write};
use std::path::Path;

use tempfile::NamedTempFile;

/// Replaces the file at `path` with `bytes`, atomically and durably (see the crate docs).
pub fn write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut tmp = temporary_beside(path)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    commit(tmp, path)
}

/// Replaces the file at `path` with what `fill` writes to the temporary path it is given,
/// atomically and durably, for producers that open a path themselves (plotters'
/// `BitMapBackend`, which picks the image format from the extension: the temporary path
/// has the target's extension). `fill` must write the file in place at that path, not
/// replace it. If `fill` fails, the target is untouched and its error is returned.
pub fn write_via_path<E: From<io::Error>>(
    path: &Path,
    fill: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), E> {
    let tmp = temporary_beside(path)?;
    fill(tmp.path())?;
    // The producer wrote through a handle of its own: sync the file by its path.
    File::open(tmp.path())?.sync_all()?;
    Ok(commit(tmp, path)?)
}

/// The directory `path` is in ("." for a bare file name).
fn directory_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// A new temporary file in `path`'s directory, named `.<name>.<random>.<extension>`.
fn temporary_beside(path: &Path) -> io::Result<NamedTempFile> {
    let mut prefix = std::ffi::OsString::from(".");
    if let Some(name) = path.file_stem() {
        prefix.push(name);
        prefix.push(".");
    }
    let mut suffix = std::ffi::OsString::new();
    if let Some(ext) = path.extension() {
        suffix.push(".");
        suffix.push(ext);
    }
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(&suffix);
    // tempfile creates 0600 files; a replaced file keeps its mode, a new one gets what
    // `File::create` would give it (0666 less the umask), not a private file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(path).map_or(0o666, |m| m.permissions().mode() & 0o7777);
        builder.permissions(std::fs::Permissions::from_mode(mode));
    }
    builder.tempfile_in(directory_of(path))
}

/// Renames the synced temporary file over `path`, then syncs the directory so that the
/// rename is on disk too.
fn commit(tmp: NamedTempFile, path: &Path) -> io::Result<()> {
    tmp.persist(path).map_err(|e| e.error)?;
    sync_directory(directory_of(path))
}

#[cfg(unix)]
fn sync_directory(dir: &Path) -> io::Result<()> {
    File::open(dir)?.sync_all()
}

/// Windows cannot open a directory as a file without extra flags, and its renames are
/// journaled by NTFS; nothing to do there.
#[cfg(not(unix))]
fn sync_directory(_: &Path) -> io::Result<()> {
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(unix)]
    #[test]
    fn files_get_the_mode_file_create_gives_and_keep_their_own() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o7777;
        let plain = dir.path().join("plain");
        File::create(&plain).unwrap();
        let new = dir.path().join("new.json");
        write(&new, b"1").unwrap();
        assert_eq!(mode(&new), mode(&plain), "a new file is not private");
        let png = dir.path().join("new.png");
        write_via_path(&png, |p| std::fs::write(p, b"png")).unwrap();
        assert_eq!(mode(&png), mode(&plain));
        std::fs::set_permissions(&new, std::fs::Permissions::from_mode(0o640)).unwrap();
        write(&new, b"2").unwrap();
        assert_eq!(mode(&new), 0o640, "a replaced file keeps its mode");
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn write_creates_then_replaces_and_leaves_no_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("checkpoint.json");
        write(&path, b"one").unwrap();
        write(&path, b"two, longer").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two, longer");
        assert_eq!(names(dir.path()), ["checkpoint.json"]);
    }

    #[test]
    fn a_failing_producer_leaves_the_old_file_and_no_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("fitness.png");
        write(&path, b"old").unwrap();
        let r: io::Result<()> = write_via_path(&path, |tmp| {
            std::fs::write(tmp, b"half")?;
            Err(io::Error::other("the plot failed"))
        });
        assert_eq!(r.unwrap_err().to_string(), "the plot failed");
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        assert_eq!(names(dir.path()), ["fitness.png"]);
    }

    #[test]
    fn the_producer_gets_a_path_beside_the_target_with_its_extension() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("strip.png");
        write_via_path(&path, |tmp| {
            assert_eq!(tmp.parent(), Some(dir.path()));
            assert_eq!(tmp.extension().unwrap(), "png");
            assert!(
                tmp.file_name()
                    .unwrap()
                    .to_string_lossy()
                    .starts_with(".strip.")
            );
            std::fs::write(tmp, b"new")
        })
        .unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
    }

    #[test]
    fn a_missing_directory_is_an_error_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no/such/dir/best.bin");
        let e = write(&path, b"x").unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
        assert!(!path.exists());
    }

    #[test]
    fn a_bare_file_name_is_written_in_the_current_directory() {
        assert_eq!(directory_of(Path::new("best.json")), Path::new("."));
        assert_eq!(
            directory_of(Path::new("runs/a/best.json")),
            Path::new("runs/a")
        );
    }
}
