//! The thresholds the coach set: team defaults and per-robot overrides,
//! each with the server's version, persisted by write and rename so a crash
//! never leaves half a file, and each robot's last answer (`applied`,
//! `rejected`, or `pending` while it is offline).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use datcos_core::thresholds::Thresholds;
use serde::{Deserialize, Serialize};

/// How a robot took the set meant for it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "result", rename_all = "snake_case")]
pub enum RobotResult {
    /// It runs this version.
    Applied {
        /// The version it runs.
        version: u32,
    },
    /// It refused the set and runs its previous one.
    Rejected {
        /// The refused version.
        version: u32,
        /// The agent's reason.
        reason: String,
        /// The field at fault, if one.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        field: Option<String>,
    },
    /// Offline (or not answering): it gets the set when it comes back.
    Pending {
        /// The version waiting for it.
        version: u32,
    },
}

/// What is persisted.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Persisted {
    team: Option<Thresholds>,
    robots: BTreeMap<String, Thresholds>,
    results: BTreeMap<String, RobotResult>,
}

/// The book.
#[derive(Debug, Clone)]
pub struct ThresholdsBook {
    path: PathBuf,
    data: Persisted,
}

/// The book could not be read or written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {reason}")]
pub struct BookError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong.
    pub reason: String,
}

/// Lays each saved set of a book over the defaults, so a set saved before
/// a field existed still reads, with that field's default.
fn over_defaults(book: &mut serde_json::Value) -> Result<(), String> {
    let Some(book) = book.as_object_mut() else {
        return Ok(());
    };
    let mut sets: Vec<&mut serde_json::Value> = Vec::new();
    for (key, value) in book.iter_mut() {
        match (key.as_str(), value) {
            ("team", team) if !team.is_null() => sets.push(team),
            ("robots", serde_json::Value::Object(robots)) => sets.extend(robots.values_mut()),
            _ => {}
        }
    }
    for set in sets {
        let read = Thresholds::over_defaults(&set.to_string()).map_err(|e| e.to_string())?;
        *set = serde_json::to_value(read).map_err(|e| e.to_string())?;
    }
    Ok(())
}

impl ThresholdsBook {
    /// The book in `dir`, read back if it was saved before.
    pub fn open(dir: &Path) -> Result<Self, BookError> {
        let path = dir.join("thresholds.json");
        let error = |reason: String| BookError {
            path: path.clone(),
            reason,
        };
        let data = match std::fs::read_to_string(&path) {
            Ok(text) => {
                let mut raw: serde_json::Value =
                    serde_json::from_str(&text).map_err(|e| error(e.to_string()))?;
                // Each set is validated as it is laid over the defaults.
                over_defaults(&mut raw).map_err(error)?;
                serde_json::from_value(raw).map_err(|e| error(e.to_string()))?
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Persisted::default(),
            Err(e) => return Err(error(e.to_string())),
        };
        Ok(Self { path, data })
    }

    fn save(&self) -> Result<(), BookError> {
        let error = |e: std::io::Error| BookError {
            path: self.path.clone(),
            reason: e.to_string(),
        };
        let json = serde_json::to_vec_pretty(&self.data).map_err(|e| error(e.into()))?;
        datcos_net::files::save_atomically(&self.path, &json).map_err(error)
    }

    fn next_version(&self) -> u32 {
        self.data
            .team
            .iter()
            .chain(self.data.robots.values())
            .map(|t| t.version)
            .max()
            .unwrap_or(Thresholds::default().version)
            + 1
    }

    /// The team defaults.
    pub fn team(&self) -> Thresholds {
        self.data.team.unwrap_or_default()
    }

    /// The set `robot` should run: its override, else the team's.
    pub fn effective(&self, robot: &str) -> Thresholds {
        self.data
            .robots
            .get(robot)
            .copied()
            .unwrap_or_else(|| self.team())
    }

    /// Whether `robot` has an override.
    pub fn has_override(&self, robot: &str) -> bool {
        self.data.robots.contains_key(robot)
    }

    /// New team defaults (already validated), under the next version; saved.
    pub fn set_team(&mut self, mut set: Thresholds) -> Result<Thresholds, BookError> {
        set.version = self.next_version();
        self.data.team = Some(set);
        self.save()?;
        Ok(set)
    }

    /// A new override for `robot` (already validated), under the next version; saved.
    pub fn set_robot(&mut self, robot: &str, mut set: Thresholds) -> Result<Thresholds, BookError> {
        set.version = self.next_version();
        self.data.robots.insert(robot.to_owned(), set);
        self.save()?;
        Ok(set)
    }

    /// Records how `robot` took its set; saved.
    pub fn set_result(&mut self, robot: &str, result: RobotResult) -> Result<(), BookError> {
        self.data.results.insert(robot.to_owned(), result);
        self.save()
    }

    /// How `robot` took the last set meant for it.
    pub fn result(&self, robot: &str) -> Option<&RobotResult> {
        self.data.results.get(robot)
    }

    /// Robots with a set waiting for them.
    pub fn pending(&self) -> Vec<String> {
        self.data
            .results
            .iter()
            .filter(|(_, r)| matches!(r, RobotResult::Pending { .. }))
            .map(|(robot, _)| robot.clone())
            .collect()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn sets_are_versioned_saved_and_read_back() {
        let tmp = datcos_testkit::temp_dir("book");
        let dir = tmp.path().join("book");
        let mut book = ThresholdsBook::open(&dir).unwrap();
        assert_eq!(book.effective("r1"), Thresholds::default());
        let team = book.set_team(Thresholds::default()).unwrap();
        assert_eq!(team.version, 2);
        let mut strict = Thresholds::default();
        strict.events.slip_index_on = 0.2;
        let r1 = book.set_robot("r1", strict).unwrap();
        assert_eq!(r1.version, 3);
        book.set_result("r2", RobotResult::Pending { version: 2 })
            .unwrap();
        let again = ThresholdsBook::open(&dir).unwrap();
        assert_eq!(again.effective("r1").events.slip_index_on, 0.2);
        assert_eq!(again.effective("r2").version, 2);
        assert_eq!(again.pending(), ["r2"]);
        assert!(!dir.join("thresholds.json.tmp").exists());
        std::fs::write(dir.join("thresholds.json"), "{\"team\": 5").unwrap();
        assert!(ThresholdsBook::open(&dir).is_err());
    }

    #[test]
    fn a_book_saved_before_a_field_existed_opens_with_its_default() {
        let tmp = datcos_testkit::temp_dir("book-upgrade");
        let dir = tmp.path().join("book");
        let mut book = ThresholdsBook::open(&dir).unwrap();
        let mut strict = Thresholds::default();
        strict.events.slip_index_on = 0.2;
        book.set_robot("r1", strict).unwrap();
        // The file as an older server wrote it, without a field added since.
        let path = dir.join("thresholds.json");
        let mut saved: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        saved["robots"]["r1"]["robot"]
            .as_object_mut()
            .unwrap()
            .remove("field_grip_mu");
        std::fs::write(&path, saved.to_string()).unwrap();
        let again = ThresholdsBook::open(&dir).unwrap();
        assert_eq!(again.effective("r1").events.slip_index_on, 0.2);
        assert_eq!(
            again.effective("r1").robot.field_grip_mu,
            Thresholds::default().robot.field_grip_mu
        );
        // A saved value out of its range is still refused.
        saved["robots"]["r1"]["events"]["slip_index_on"] = (-1.0).into();
        std::fs::write(&path, saved.to_string()).unwrap();
        let err = ThresholdsBook::open(&dir).unwrap_err();
        assert!(err.reason.contains("slip_index_on"), "{err}");
    }
}
