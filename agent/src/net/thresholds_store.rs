//! The last applied thresholds on the robot's disk, so a robot that boots
//! with no coach in reach runs the set it last played with. Written to a
//! temporary file and renamed, so a crash never leaves half a file.

use std::path::{Path, PathBuf};

use datcos_core::thresholds::Thresholds;

/// The saved set could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The file system refused.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file holds no valid set.
    #[error("{path}: {reason}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the field.
        reason: String,
    },
}

/// Where a robot's applied thresholds live.
#[derive(Debug, Clone)]
pub struct ThresholdsStore {
    path: PathBuf,
}

impl ThresholdsStore {
    /// The store of `robot` of `team` under `dir`.
    pub fn new(dir: &Path, team: &str, robot: &str) -> Self {
        Self {
            path: dir.join(format!("thresholds-{team}-{robot}.json")),
        }
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The saved set; `Ok(None)` when none was ever saved.
    pub fn load(&self) -> Result<Option<Thresholds>, StoreError> {
        let text = match std::fs::read_to_string(&self.path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => {
                return Err(StoreError::Io {
                    path: self.path.clone(),
                    source,
                });
            }
        };
        // Over the defaults: a set saved before a field existed still reads.
        Thresholds::over_defaults(&text)
            .map(Some)
            .map_err(|e| StoreError::Invalid {
                path: self.path.clone(),
                reason: e.to_string(),
            })
    }

    /// Saves `thresholds`, replacing the saved set in one rename.
    pub fn save(&self, thresholds: &Thresholds) -> Result<(), StoreError> {
        let io = |source| StoreError::Io {
            path: self.path.clone(),
            source,
        };
        let json = serde_json::to_vec_pretty(thresholds).map_err(|e| io(e.into()))?;
        datcos_net::files::save_atomically(&self.path, &json).map_err(io)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use datcos_testkit::temp_dir;

    #[test]
    fn a_saved_set_comes_back_and_none_saved_is_none() {
        let dir = temp_dir("store");
        // A directory not made yet: the save makes it.
        let store = ThresholdsStore::new(&dir.path().join("state"), "t", "r1");
        assert!(store.load().unwrap().is_none());
        let mut set = Thresholds {
            version: 9,
            ..Thresholds::default()
        };
        set.events.slip_index_on = 0.4;
        store.save(&set).unwrap();
        assert_eq!(store.load().unwrap(), Some(set));
        assert!(!store.path().with_extension("json.tmp").exists());
    }

    #[test]
    fn a_set_saved_before_a_field_existed_reads_with_its_default() {
        let dir = temp_dir("store");
        let store = ThresholdsStore::new(dir.path(), "t", "r1");
        let mut saved = serde_json::to_value(Thresholds::default()).unwrap();
        saved["version"] = 9.into();
        saved["robot"]
            .as_object_mut()
            .unwrap()
            .remove("field_grip_mu");
        std::fs::write(store.path(), saved.to_string()).unwrap();
        let set = store.load().unwrap().expect("a set");
        assert_eq!(set.version, 9, "what was saved is kept");
        assert_eq!(
            set.robot.field_grip_mu,
            Thresholds::default().robot.field_grip_mu
        );
    }

    #[test]
    fn a_damaged_file_is_refused_with_its_path() {
        let dir = temp_dir("store");
        let store = ThresholdsStore::new(dir.path(), "t", "r1");
        std::fs::write(store.path(), "{\"version\": 3,").unwrap();
        let err = store.load().unwrap_err().to_string();
        assert!(err.contains("thresholds-t-r1.json"), "{err}");
    }
}
