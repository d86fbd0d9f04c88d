//! The data folder is the coordinator's alone.
//!
//! It holds the tokens, the database (every job's scene and its
//! submitter), the assets and the frames: nothing another user of the
//! machine should read. So whatever the process's umask, the folders the
//! coordinator makes there are 0700 and its files 0600; the data folder
//! itself is set to 0700 at every start (files from before this keep
//! their modes until rewritten). A data folder the coordinator may not
//! chmod (a volume mount point owned by root, as Kubernetes mounts one for
//! a pod's `fsGroup`) is used as it is, with a warning: the mount's owner
//! decides who may read it. SQLite creates its WAL and shared-memory
//! files with the database file's permissions, so creating that file
//! first is enough for all three.

use std::fs::{self, DirBuilder, File, OpenOptions, Permissions};
use std::io;
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt, PermissionsExt};
use std::path::Path;

/// The mode of every folder the coordinator makes in its data folder.
pub const FOLDER_MODE: u32 = 0o700;
/// The mode of every file it writes there.
pub const FILE_MODE: u32 = 0o600;

/// Creates `dir` and its missing parents as private folders.
pub fn create_dir_all(dir: &Path) -> io::Result<()> {
    DirBuilder::new()
        .recursive(true)
        .mode(FOLDER_MODE)
        .create(dir)
}

/// Creates `dir` if need be and makes it private, even if it existed;
/// a folder it may not chmod is kept as it is, with a warning.
pub fn own_folder(dir: &Path) -> io::Result<()> {
    create_dir_all(dir)?;
    let mode = fs::metadata(dir)?.permissions().mode() & 0o777;
    if mode == FOLDER_MODE {
        return Ok(());
    }
    match fs::set_permissions(dir, Permissions::from_mode(FOLDER_MODE)) {
        Err(e) if e.kind() == io::ErrorKind::PermissionDenied => {
            tracing::warn!(
                "cannot make the data folder {} private (mode {mode:o} kept): {e}; its files are still 0600",
                dir.display()
            );
            Ok(())
        }
        other => other,
    }
}

/// Creates (or truncates) `file` for writing, private.
pub fn create_file(file: &Path) -> io::Result<File> {
    OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(FILE_MODE)
        .open(file)
}

/// Makes sure `file` exists, created private if it did not.
pub fn touch(file: &Path) -> io::Result<()> {
    OpenOptions::new()
        .append(true)
        .create(true)
        .mode(FILE_MODE)
        .open(file)
        .map(drop)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mode(path: &Path) -> u32 {
        fs::metadata(path).unwrap().permissions().mode() & 0o777
    }

    #[test]
    fn folders_and_files_are_private_whatever_existed() {
        let root = std::env::temp_dir().join(format!("dusk-private-{}", std::process::id()));
        let _ = fs::remove_dir_all(&root);
        fs::create_dir_all(&root).unwrap();
        fs::set_permissions(&root, Permissions::from_mode(0o755)).unwrap();
        own_folder(&root).unwrap();
        assert_eq!(mode(&root), 0o700);
        let deep = root.join("a/b");
        create_dir_all(&deep).unwrap();
        assert_eq!((mode(&root.join("a")), mode(&deep)), (0o700, 0o700));
        let file = deep.join("f");
        create_file(&file).unwrap();
        touch(&root.join("g")).unwrap();
        assert_eq!((mode(&file), mode(&root.join("g"))), (0o600, 0o600));
        fs::remove_dir_all(&root).unwrap();
    }
}
