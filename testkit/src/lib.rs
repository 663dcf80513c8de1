//! What the tests and benchmarks of every DATCOS crate share, dev-only:
//! loopback ports nobody listens on, Zenoh sessions on loopback with the
//! project's settings (explicit endpoints, multicast scouting off),
//! temporary directories removed when dropped, even by a failing test, and
//! the binaries run as processes ([`process`]).

pub mod process;

use datcos_net::session::{Mode, SessionOptions};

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

/// A Zenoh router on loopback `port`, offering compression: the coach's,
/// or a team's `zenohd`.
///
/// # Panics
/// When the port is taken.
pub async fn router(port: u16) -> zenoh::Session {
    open(
        Mode::Router,
        &SessionOptions {
            compression: true,
            ..listening_on(port)
        },
    )
    .await
}

/// A Zenoh peer connected to loopback `port`.
///
/// # Panics
/// When Zenoh refuses the configuration.
pub async fn peer(port: u16) -> zenoh::Session {
    open(Mode::Peer, &connecting_to(port)).await
}

/// A Zenoh client connected to loopback `port`: a coach-side watcher of
/// the robots' traffic, as the server is when it joins a team's router.
/// (A second peer without a listen endpoint would hear nothing of a robot's
/// peer: the router does not relay between peers.)
///
/// # Panics
/// When Zenoh refuses the configuration.
pub async fn client(port: u16) -> zenoh::Session {
    open(Mode::Client, &connecting_to(port)).await
}

async fn open(mode: Mode, options: &SessionOptions) -> zenoh::Session {
    let config = datcos_net::session::config(mode, options).expect("a loopback configuration");
    zenoh::open(config).await.expect("a loopback session")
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

    /// `subscriber` of `datcos/test` receives what `sender` puts there,
    /// within 10 s.
    async fn assert_hears(
        sender: &zenoh::Session,
        subscriber: &zenoh::pubsub::Subscriber<
            zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>,
        >,
    ) {
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        let received = loop {
            sender.put("datcos/test", "hello").await.expect("puts");
            match tokio::time::timeout(
                std::time::Duration::from_millis(200),
                subscriber.recv_async(),
            )
            .await
            {
                Ok(sample) => break sample.expect("a sample"),
                Err(_) => assert!(std::time::Instant::now() < deadline, "nothing arrived"),
            }
        };
        assert_eq!(received.payload().to_bytes().as_ref(), b"hello");
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_peer_reaches_the_router_on_loopback() {
        let port = free_port();
        let router = router(port).await;
        let subscriber = router
            .declare_subscriber("datcos/test")
            .await
            .expect("subscribes");
        let peer = peer(port).await;
        assert_hears(&peer, &subscriber).await;
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_client_hears_a_peer_through_the_router() {
        let port = free_port();
        let _router = router(port).await;
        let robot = peer(port).await;
        let watcher = client(port).await;
        let subscriber = watcher
            .declare_subscriber("datcos/test")
            .await
            .expect("subscribes");
        assert_hears(&robot, &subscriber).await;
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
