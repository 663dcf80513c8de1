//! Process-level plumbing both binaries share (the agent and the server):
//! logs to standard error, filtered by `RUST_LOG`, and SIGINT or SIGTERM
//! turned into one cancellation token. Only `main` calls these.

use tokio_util::sync::CancellationToken;
use tracing::info;

/// Logs to standard error at `info` (Zenoh's own at `warn`) unless
/// `RUST_LOG` says otherwise; colours only on a terminal.
pub fn init_logging() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,zenoh=warn".into()),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
}

/// Cancels `token` on the first SIGINT or SIGTERM. Needs a tokio runtime.
pub fn cancel_on_signals(token: CancellationToken) {
    tokio::spawn(async move {
        let terminate = async {
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(mut sigterm) => {
                    sigterm.recv().await;
                }
                Err(_) => std::future::pending().await,
            }
        };
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            () = terminate => {}
        }
        info!("signal received: shutting down");
        token.cancel();
    });
}
