//! What the tests and benchmarks of every DATCOS crate share, dev-only:
//! loopback ports nobody listens on, Zenoh options on loopback with the
//! project's settings (explicit endpoints, multicast scouting off), and
//! temporary directories removed when dropped, even by a failing test.

use datcos_net::session::SessionOptions;

/// A loopback TCP port nobody listens on now.
///
/// # Panics
/// When the system gives no port at all.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|listener| listener.local_addr())
        .map(|address| address.port())
        .expect("a free loopback port")
}

/// The Zenoh endpoint of loopback `port`.
pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// Options of a session that listens on loopback `port`.
pub fn listening_on(port: u16) -> SessionOptions {
    SessionOptions {
        listen: vec![endpoint(port)],
        ..SessionOptions::default()
    }
}

/// Options of a session that connects to loopback `port`.
pub fn connecting_to(port: u16) -> SessionOptions {
    SessionOptions {
        connect: vec![endpoint(port)],
        ..SessionOptions::default()
    }
}

/// A fresh temporary directory whose name starts with `datcos-<name>-`,
/// removed with everything in it when the value is dropped.
///
/// # Panics
/// When the system's temporary directory is not writable.
pub fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("datcos-{name}-"))
        .tempdir()
        .expect("a writable temporary directory")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_free_port_can_be_listened_on() {
        let port = free_port();
        assert!(std::net::TcpListener::bind(("127.0.0.1", port)).is_ok());
        assert_eq!(listening_on(port).listen, [endpoint(port)]);
        assert_eq!(
            connecting_to(port).connect,
            [format!("tcp/127.0.0.1:{port}")]
        );
        assert!(!listening_on(port).multicast_scouting);
    }

    #[test]
    fn a_temporary_directory_goes_when_dropped() {
        let dir = temp_dir("testkit");
        let path = dir.path().to_owned();
        std::fs::write(path.join("file"), b"x").expect("written");
        assert!(
            path.file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .starts_with("datcos-testkit-")
        );
        drop(dir);
        assert!(!path.exists());
    }
}
