//! What a command writes besides its results: one-line messages on standard error, and the
//! check, before a long job, that its output paths can be written at its end.
//!
//! Every binary and the supervisor's children share these, so that a line is never torn
//! and a path that cannot be written is refused before minutes of work, not after.

use std::path::{Path, PathBuf};

/// Writes one line to standard error in a single write: `eprintln!` writes its pieces one
/// by one, and the lines of processes that share one stderr (a supervisor's children) then
/// interleave mid-line.
pub fn eprint_line(line: &str) {
    use std::io::Write;
    let mut text = String::with_capacity(line.len() + 1);
    text.push_str(line);
    text.push('\n');
    let _ = std::io::stderr().write_all(text.as_bytes());
}

/// Why an output path cannot be written. All of them are bad input: the path was given.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{}: is a folder; the output must be a file", path.display())]
    IsFolder { path: PathBuf },
    #[error("{}: there is no folder {}", path.display(), folder.display())]
    NoFolder { path: PathBuf, folder: PathBuf },
    #[error("{}: cannot write the file: {source}", path.display())]
    CannotWrite {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: cannot write in {}: {source}", path.display(), folder.display())]
    CannotWriteIn {
        path: PathBuf,
        folder: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: cannot create the folder: {source}", path.display())]
    CannotCreateFolder {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: cannot write in the folder", path.display())]
    FolderNotWritable {
        path: PathBuf,
        #[source]
        source: Box<OutputError>,
    },
}

/// Checks, before a long job, that its output file `path` can be written at its end: the
/// path is not a folder, its folder exists and takes a new file (a probe file, created and
/// removed: permissions, read-only file systems and full disks alike), and an existing file
/// opens for writing. `-` (standard output) always can.
pub fn check_output_file(path: &Path) -> Result<(), OutputError> {
    if path.as_os_str() == "-" {
        return Ok(());
    }
    if path.is_dir() {
        return Err(OutputError::IsFolder {
            path: path.to_path_buf(),
        });
    }
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !folder.is_dir() {
        return Err(OutputError::NoFolder {
            path: path.to_path_buf(),
            folder: folder.to_path_buf(),
        });
    }
    if path.exists() {
        return std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map(drop)
            .map_err(|source| OutputError::CannotWrite {
                path: path.to_path_buf(),
                source,
            });
    }
    let probe = folder.join(format!(".fleet-probe-{}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(source) => Err(OutputError::CannotWriteIn {
            path: path.to_path_buf(),
            folder: folder.to_path_buf(),
            source,
        }),
    }
}

/// [`check_output_file`] for an output folder: creates it (and its parents) if need be and
/// checks that it takes a new file.
pub fn check_output_folder(dir: &Path) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| OutputError::CannotCreateFolder {
        path: dir.to_path_buf(),
        source,
    })?;
    check_output_file(&dir.join("probe")).map_err(|e| OutputError::FolderNotWritable {
        path: dir.to_path_buf(),
        source: Box::new(e),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_output_path_that_cannot_be_written_is_named_before_the_work() {
        let base = std::env::temp_dir().join(format!("fleet-output-check-{}", std::process::id()));
        std::fs::create_dir_all(&base).unwrap();
        assert!(check_output_file(Path::new("-")).is_ok());
        assert!(check_output_file(&base.join("new.json")).is_ok());
        assert!(!base.join("new.json").exists(), "the check leaves no file");
        let missing = check_output_file(&base.join("no/such/dir/x.json")).unwrap_err();
        assert!(matches!(missing, OutputError::NoFolder { .. }), "{missing}");
        assert!(
            missing.to_string().contains("there is no folder"),
            "{missing}"
        );
        let folder = check_output_file(&base).unwrap_err();
        assert!(folder.to_string().contains("is a folder"), "{folder}");
        assert!(check_output_folder(&base.join("figs/a")).is_ok());
        assert!(base.join("figs/a").is_dir());
        let under_a_file = base.join("file");
        std::fs::write(&under_a_file, "x").unwrap();
        assert!(
            check_output_file(&under_a_file).is_ok(),
            "an existing file is rewritten"
        );
        assert!(matches!(
            check_output_folder(&under_a_file.join("figs")),
            Err(OutputError::CannotCreateFolder { .. })
        ));
        assert!(check_output_file(&under_a_file.join("x.json")).is_err());
        assert_eq!(std::fs::read_to_string(&under_a_file).unwrap(), "x");
        std::fs::remove_dir_all(&base).unwrap();
    }
}
