//! The in-process live daemon of the disk and clock tests: started on port-0 loopback sockets
//! for a simulated scene, recording through a given storage (a disk that fills up or stalls),
//! the scene streamed into it in virtual time (the tests run under a paused tokio clock).
//!
//! Included as `#[path = "common/live.rs"] mod live;` by the tests that use it (not through
//! `common/mod.rs`, whose every item each including test binary must use); the scenes come
//! from `common::merge_short`.

use std::sync::Arc;
use std::time::Duration;

use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;
use trajx_daemon::sim::{Streamed, site_config, stream_scene_with};
use trajx_daemon::{Ready, RunError, RunSummary, SiteConfig};
use trajx_log::LogStorage;
use trajx_sim::{Scenario, SimEvent, Simulation};

/// A running daemon and the simulation that feeds it.
pub struct Live {
    /// The scene (its ground truth once streamed).
    pub sim: Simulation,
    /// The daemon's bound addresses.
    pub ready: Ready,
    /// The recording's folder (removed when dropped).
    pub dir: tempfile::TempDir,
    stop: CancellationToken,
    daemon: JoinHandle<Result<RunSummary, RunError>>,
}

/// Starts the daemon on `scenario`'s site, its files created by `storage`, with `edit`
/// applied to the site's configuration first; returns once every sensor listens.
///
/// # Panics
/// When the scene or the daemon does not start.
pub async fn start(
    scenario: &Scenario,
    storage: Arc<dyn LogStorage>,
    edit: impl FnOnce(&mut SiteConfig),
) -> Live {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let sim = Simulation::new(scenario).expect("the scene starts");
    let mut cfg = site_config(sim.site(), &dir.path().join("live"));
    edit(&mut cfg);
    let stop = CancellationToken::new();
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let daemon = tokio::spawn(trajx_daemon::daemon::run_with_storage(
        cfg,
        stop.clone(),
        Some(ready_tx),
        storage,
    ));
    let ready = ready_rx.await.expect("the daemon reports ready");
    Live {
        sim,
        ready,
        dir,
        stop,
        daemon,
    }
}

impl Live {
    /// Streams the whole scene at its own pace in virtual time, `edit` applied to every event
    /// sent, then lets the daemon take it (virtual time moves on once every task is idle).
    ///
    /// # Panics
    /// When a datagram cannot be sent.
    pub async fn stream(&mut self, edit: impl FnMut(&mut SimEvent)) -> Streamed {
        let streamed = stream_scene_with(&mut self.sim, &self.ready, 1.0, edit)
            .await
            .expect("the scene is sent");
        tokio::time::sleep(Duration::from_secs(1)).await;
        streamed
    }

    /// Stops the daemon (as SIGTERM does) and returns its summary with the recording's folder
    /// and the scene.
    ///
    /// # Panics
    /// When the daemon's task fails or it returns an error instead of its summary.
    pub async fn stop(self) -> (RunSummary, tempfile::TempDir, Simulation) {
        self.stop.cancel();
        let summary = self
            .daemon
            .await
            .expect("the daemon's task")
            .expect("the daemon's summary");
        (summary, self.dir, self.sim)
    }
}
