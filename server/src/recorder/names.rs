//! Recording file names: made so they never collide or leave their
//! directory, and checked before the API opens one.

use std::path::Path;
use std::time::SystemTime;

/// A recording file's name: `datcos-<team>-<UTC time>[-<label>].mcap`.
pub(super) fn file_name(team: &str, label: Option<&str>) -> String {
    let stamp = humantime::format_rfc3339_seconds(SystemTime::now())
        .to_string()
        .replace(['-', ':'], "");
    match label {
        Some(label) => format!("datcos-{team}-{stamp}-{label}.mcap"),
        None => format!("datcos-{team}-{stamp}.mcap"),
    }
}

/// Whether `name` is a recording's plain file name (no path, no `..`).
pub fn is_recording_name(name: &str) -> bool {
    let plain = name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    plain
        && !name.starts_with('.')
        && !name.contains("..")
        && Path::new(name)
            .extension()
            .is_some_and(|ext| ext.eq_ignore_ascii_case("mcap"))
        && name.len() <= 200
}

/// Whether `label` can go into a file name.
pub fn is_label(label: &str) -> bool {
    datcos_net::names::check_name(label).is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_that_could_leave_the_directory_are_refused() {
        assert!(is_recording_name("datcos-t-20261213T120000Z.mcap"));
        assert!(!is_recording_name("../etc/passwd.mcap"));
        assert!(!is_recording_name("a/b.mcap"));
        assert!(!is_recording_name(".hidden.mcap"));
        assert!(!is_recording_name("x.txt"));
        assert!(is_label("vs-team-x"));
        assert!(!is_label("../x"));
        assert!(!is_label(""));
    }
}
