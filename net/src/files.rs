//! Saving a file so that a crash leaves the old one or the new one, never
//! half of either.

use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` through a side file that is synced and then
/// renamed over it; makes the directory if there is none.
pub fn save_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let mut side = path.as_os_str().to_owned();
    side.push(".tmp");
    let side = std::path::PathBuf::from(side);
    let mut file = std::fs::File::create(&side)?;
    file.write_all(bytes)?;
    file.sync_all()?;
    std::fs::rename(&side, path)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_save_replaces_the_file_and_leaves_no_side_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("new/dir/set.json");
        save_atomically(&path, b"one").unwrap();
        save_atomically(&path, b"two").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["set.json"]);
    }

    #[test]
    fn a_save_where_no_file_can_be_fails_and_says_so() {
        let dir = tempfile::tempdir().unwrap();
        let blocker = dir.path().join("a_file");
        std::fs::write(&blocker, b"").unwrap();
        assert!(save_atomically(&blocker.join("set.json"), b"x").is_err());
    }
}
