//! Team, robot and label names: one Zenoh key chunk each, and part of
//! recording file names.

/// Longest name, characters.
pub const MAX_NAME_LEN: usize = 64;

/// A name that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("'{name}' must be 1-{MAX_NAME_LEN} letters, digits, '-' or '_'")]
pub struct NameError {
    /// The name refused.
    pub name: String,
}

/// Checks that `name` is 1-64 ASCII letters, digits, `-` or `_`: no key
/// separator or wildcard, nothing a file name would mangle.
pub fn check_name(name: &str) -> Result<(), NameError> {
    let fine = !name.is_empty()
        && name.len() <= MAX_NAME_LEN
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if fine {
        Ok(())
    } else {
        Err(NameError {
            name: name.to_owned(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_names_pass_and_the_rest_are_named() {
        for good in ["r1", "iseporto", "goal-keeper_2", &"a".repeat(64)] {
            assert_eq!(check_name(good), Ok(()), "{good}");
        }
        for bad in ["", "r/1", "*", "r 1", "..", "é", &"a".repeat(65)] {
            let err = check_name(bad).expect_err(bad);
            assert!(err.to_string().starts_with(&format!("'{bad}'")), "{err}");
        }
    }
}
