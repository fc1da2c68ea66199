//! Graceful shutdown from outside the process: SIGINT and SIGTERM cancel the daemon's
//! [`CancellationToken`]. Callers that embed the daemon cancel the token themselves.

use tokio_util::sync::CancellationToken;

/// Cancels `token` on SIGINT or SIGTERM (spawned onto the current runtime).
pub fn cancel_on_signals(token: CancellationToken) {
    tokio::spawn(async move {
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
            tokio::select! {
                _ = term.recv() => tracing::info!("SIGTERM: shutting down"),
                _ = int.recv() => tracing::info!("SIGINT: shutting down"),
                () = token.cancelled() => return,
            }
        }
        #[cfg(not(unix))]
        {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                () = token.cancelled() => return,
            }
        }
        token.cancel();
    });
}
