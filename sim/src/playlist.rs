//! A robot's scenarios played one after another in a loop, each run with the
//! next seed: the demo gives every robot a role's own sequence. Every
//! scenario of a playlist drives the same robot, so whatever the robot's
//! model learnt in one play holds in the next.

use crate::scenario::{Scenario, ScenarioError};

/// Scenarios in the order they are played, and the one playing now.
#[derive(Debug, Clone, PartialEq)]
pub struct Playlist {
    scenarios: Vec<Scenario>,
    index: usize,
    seed: u64,
}

impl Playlist {
    /// `scenarios` played in order from the first, which runs with `seed`.
    ///
    /// # Errors
    /// The list is empty, or its scenarios describe different robots.
    pub fn new(scenarios: Vec<Scenario>, seed: u64) -> Result<Self, ScenarioError> {
        let Some(first) = scenarios.first() else {
            return Err(ScenarioError::Invalid {
                field: "playlist".to_owned(),
                reason: "holds no scenario".to_owned(),
            });
        };
        if let Some(other) = scenarios.iter().find(|s| s.robot != first.robot) {
            return Err(ScenarioError::Invalid {
                field: "playlist".to_owned(),
                reason: format!(
                    "'{}' describes another robot than '{}': a playlist drives one robot",
                    other.name, first.name
                ),
            });
        }
        Ok(Self {
            scenarios,
            index: 0,
            seed,
        })
    }

    /// One scenario repeated.
    pub fn repeat(scenario: &Scenario, seed: u64) -> Self {
        Self {
            scenarios: vec![scenario.clone()],
            index: 0,
            seed,
        }
    }

    /// The scenario playing now.
    pub fn current(&self) -> &Scenario {
        &self.scenarios[self.index]
    }

    /// The seed of the play now.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// On to the next scenario (the first after the last), with the next seed.
    pub fn advance(&mut self) {
        self.index = (self.index + 1) % self.scenarios.len();
        self.seed += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::builtin;

    #[test]
    fn plays_in_order_and_starts_over_with_ever_new_seeds() {
        let names = ["braking", "pushed", "reversal"];
        let scenarios = names.iter().map(|n| builtin(n).unwrap()).collect();
        let mut list = Playlist::new(scenarios, 10).unwrap();
        let mut played = Vec::new();
        for _ in 0..4 {
            played.push((list.current().name.clone(), list.seed()));
            list.advance();
        }
        assert_eq!(
            played,
            [
                ("braking".to_owned(), 10),
                ("pushed".to_owned(), 11),
                ("reversal".to_owned(), 12),
                ("braking".to_owned(), 13)
            ]
        );
    }

    #[test]
    fn an_empty_list_or_two_robots_are_refused() {
        let err = Playlist::new(Vec::new(), 1).unwrap_err();
        assert_eq!(err.to_string(), "playlist: holds no scenario");
        let braking = builtin("braking").unwrap();
        let mut heavy = builtin("pushed").unwrap();
        heavy.robot.chassis.mass_kg += 5.0;
        let err = Playlist::new(vec![braking, heavy], 1).unwrap_err();
        assert!(
            err.to_string().contains("'pushed' describes another robot"),
            "{err}"
        );
    }
}
