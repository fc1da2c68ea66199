//! Graceful shutdown from outside the process: SIGINT and SIGTERM cancel the daemon's
//! [`CancellationToken`]. Callers that embed the daemon cancel the token themselves.

use tokio_util::sync::CancellationToken;

/// Cancels `token` on SIGINT or SIGTERM. The handlers are installed before this returns (a
/// signal that arrives afterwards is never missed); the wait is spawned onto the current
/// runtime, which must be running.
pub fn cancel_on_signals(token: CancellationToken) {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        let (Ok(mut term), Ok(mut int)) = (
            signal(SignalKind::terminate()),
            signal(SignalKind::interrupt()),
        ) else {
            tracing::error!("cannot install signal handlers; stop with the deadline only");
            return;
        };
        tokio::spawn(async move {
            tokio::select! {
                _ = term.recv() => tracing::info!("SIGTERM: shutting down"),
                _ = int.recv() => tracing::info!("SIGINT: shutting down"),
                () = token.cancelled() => return,
            }
            token.cancel();
        });
    }
    #[cfg(not(unix))]
    tokio::spawn(async move {
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            () = token.cancelled() => return,
        }
        token.cancel();
    });
}
