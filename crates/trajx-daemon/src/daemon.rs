//! The live daemon: one task per sensor, a time-ordering pipeline task in front of the tracker,
//! the MCAP writer on its own thread, bounded channels everywhere, graceful shutdown.
//!
//! Shape (after mini-redis): [`run`] takes the configuration and a [`CancellationToken`] and
//! returns when the token is cancelled and every open track has been finished, smoothed and
//! written.

use std::collections::BTreeMap;
use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use tokio::sync::{mpsc, oneshot};
use tokio_util::sync::CancellationToken;
use trajx_core::{SensorId, SensorKind, Timestamp, secs_duration};
use trajx_log::{
    ClockOffset, Diagnostics, HealthStatus, LogRecord, LogSender, LogWriter, SensorHealth,
    WriteSummary,
};
use trajx_pipeline::{Output, Pipeline, PipelineStats, RawRecord};
use trajx_sensors::can::{SocketCanConfig, SocketCanReceiver};
use trajx_sensors::udp::{
    Deliver, DetectionReceiver, MulticastConfig, Received, Receiver, ReceiverConfig, ReceiverStats,
    StatsSnapshot, count_delivery,
};

use crate::camera::FramesError;
use crate::check::CheckError;
use crate::config::{CameraSource, PipelineSection, RadarFormatName, SiteConfig};
use crate::record::{Mapped, log_record, send_to_log};

mod clock;
mod finish;
mod salvage;
use clock::{ClockGate, Verdict};
pub use finish::UnfinishedRecording;

/// Why the daemon cannot start or finish its recording. Errors of a running sensor are logged
/// and the sensor restarted instead.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The site does not pass its check ([`crate::check::prepare`]).
    #[error(transparent)]
    Check {
        /// Why (names the key or the file).
        #[from]
        source: CheckError,
    },
    /// The Foxglove WebSocket does not start.
    #[error(transparent)]
    Foxglove {
        /// Why.
        #[from]
        source: crate::foxglove_ws::LiveError,
    },
    /// The MCAP writer does not start.
    #[error("cannot start the MCAP writer: {source}")]
    StartWriter {
        /// Why (names the folder or file).
        #[source]
        source: trajx_log::LogError,
    },
    /// A sensor's address cannot be bound.
    #[error("{kind} {sensor}: cannot listen on {listen}: {source}")]
    Listen {
        /// `radar` or `camera`.
        kind: &'static str,
        /// The sensor id.
        sensor: u16,
        /// The configured address.
        listen: SocketAddr,
        /// The receiver's error.
        #[source]
        source: trajx_sensors::udp::ReceiverError,
    },
    /// A bound socket's address cannot be read.
    #[error("{kind} {sensor}: cannot read the bound address: {source}")]
    LocalAddr {
        /// `radar` or `camera`.
        kind: &'static str,
        /// The sensor id.
        sensor: u16,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP file cannot be finished.
    #[error("cannot finish the MCAP file: {source}")]
    FinishWriter {
        /// Why.
        #[source]
        source: trajx_log::LogError,
    },
}

/// Why a sensor task stopped (logged by its supervisor, which restarts it).
#[derive(Debug, thiserror::Error)]
enum SensorTaskError {
    /// A UDP receiver (radar, camera detection frames) cannot bind or read.
    #[error("{source}")]
    Udp {
        #[from]
        source: trajx_sensors::udp::ReceiverError,
    },
    /// A SocketCAN radar cannot open or read its interface.
    #[error("{source}")]
    SocketCan {
        #[from]
        source: trajx_sensors::can::SocketCanError,
    },
    /// A detecting camera's blocking thread panicked or was cancelled.
    #[error("camera task: {source}")]
    Join { source: tokio::task::JoinError },
    /// A detecting camera's detector or source does not open.
    #[error("{source}")]
    Frames {
        #[from]
        source: FramesError,
    },
    /// A detecting camera's source fails on a frame.
    #[error("{source}")]
    Frame {
        #[from]
        source: trajx_detect::SourceError,
    },
    /// A camera whose source is not frames reached the frame loop.
    #[error("not a frame source")]
    NotFrames,
    /// A frames camera with both or neither of `path` and `live`.
    #[error("give exactly one of `path` and `live`")]
    SourceChoice,
    /// A live stream ended (it is reopened).
    #[error("live stream ended after {frames} frames")]
    LiveEnded {
        /// Frames received from the camera so far.
        frames: u64,
    },
}

/// The addresses the sensors listen on, once bound (useful with port 0).
#[derive(Debug, Clone, Default)]
pub struct Ready {
    /// Radar id and its bound address.
    pub radars: Vec<(SensorId, SocketAddr)>,
    /// Camera id and its bound address.
    pub cameras: Vec<(SensorId, SocketAddr)>,
    /// The Foxglove WebSocket's bound address (`[output] foxglove_ws`; `None`: off).
    pub foxglove_ws: Option<SocketAddr>,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// Files written.
    pub files: Vec<std::path::PathBuf>,
    /// Pipeline counters.
    pub stats: PipelineStats,
    /// Records dropped because the pipeline channel was full.
    pub channel_drops: u64,
    /// Records the log writer dropped (its queue full after the longest wait,
    /// `output.writer_wait_max_secs`, or the writer gone).
    pub log_drops: u64,
    /// Times the pipeline waited for room in the writer's queue.
    pub log_waits: u64,
    /// Of those, waits that ended without room (each dropped its record).
    pub log_wait_timeouts: u64,
    /// The writer's largest backlog, records queued at once (its queue holds 4096).
    pub log_backlog_peak: usize,
    /// Records not recorded because recording was stopped after a write error (a full disk).
    pub log_stopped_drops: u64,
    /// The recording's write errors (the first 100): the file and the cause in plain words.
    /// The run went on through them; `trajx-rs run` prints them after its summary and exits
    /// with 1.
    pub recording_failures: Vec<trajx_log::WriteFailure>,
    /// Write errors of the recording (all of them).
    pub recording_write_errors: u64,
    /// The files a write error left unfinished that the daemon finished afterwards (once a
    /// new file could be created, or at shutdown), with what each kept and lost (trajx-log's
    /// recovery: every intact chunk, the torn tail skipped); `output` is the file itself,
    /// replaced by its finished form. They are in `files` too.
    pub salvaged: Vec<trajx_log::RecoverSummary>,
    /// Salvages that failed (the disk full again: the file stays unfinished and is tried
    /// again later).
    pub salvage_failures: u64,
    /// Files a write error left unfinished and still unfinished at the end (their salvage
    /// failed, or did not end within `output.finish_wait_max_secs`); `trajx-rs recover`
    /// finishes a copy. Not in `files`.
    pub unfinished_files: Vec<std::path::PathBuf>,
    /// Malformed datagrams, per sensor id.
    pub malformed: BTreeMap<u16, u64>,
    /// Datagrams from a source outside the sensor's allow-list, per sensor id.
    pub rejected: BTreeMap<u16, u64>,
    /// Datagrams the kernel dropped before the daemon read them (socket receive buffer full),
    /// per sensor id (Linux, from `/proc/net/udp`; 0 elsewhere and for non-UDP sources).
    pub kernel_dropped: BTreeMap<u16, u64>,
    /// Datagrams received, per sensor id.
    pub received: BTreeMap<u16, u64>,
    /// Restarts of a failed sensor task, per sensor id.
    pub restarts: BTreeMap<u16, u64>,
    /// Frames refused because their time stamp ran ahead of the sensor's clock by more than
    /// `pipeline.clock_tolerance_secs`, per sensor id.
    pub clock_refused: BTreeMap<u16, u64>,
    /// Processing latency from datagram receipt (before decoding; system clock) to the tracker
    /// step that consumed it: median and 99th percentile, seconds (includes the time-ordering
    /// window).
    pub latency_p50_secs: f64,
    /// See `latency_p50_secs`.
    pub latency_p99_secs: f64,
    /// The 99th percentile of `latency_p50_secs`'s samples per sensor kind (radar object
    /// lists, camera detection frames), seconds; 0 for a kind with no frames.
    pub latency_p99_by_kind_secs: BTreeMap<SensorKind, f64>,
    /// Messages the Foxglove WebSocket dropped because a viewer's queue was full.
    pub foxglove_ws_drops: u64,
    /// The recording was not finished at shutdown: the MCAP writer did not finish within
    /// `output.finish_wait_max_secs` (a disk that stopped answering). `files` then lists the
    /// files the run created, the last one unfinished; `recording_failures` and
    /// `recording_write_errors` are empty (they are the writer's, which did not return) and
    /// `log_stopped_drops` is the count so far. `trajx-rs run` prints it after its summary
    /// and exits with 1.
    pub recording_unfinished: Option<UnfinishedRecording>,
}

/// Arrival instant and receipt time of the records the ordering buffer holds, by
/// `(time, sensor)`.
type Arrivals = BTreeMap<(Timestamp, SensorId), (Instant, Timestamp)>;

/// One record from a sensor task, stamped at receipt.
#[derive(Debug)]
struct Ingest {
    record: RawRecord,
    received: Timestamp,
    arrived: Instant,
}

/// Per-sensor counters shared with the health reporter.
#[derive(Debug)]
struct SensorCounters {
    kind: SensorKind,
    received: AtomicU64,
    /// Datagrams from a source outside the sensor's allow-list.
    rejected: AtomicU64,
    /// Datagrams the kernel dropped (socket receive buffer full), over the sensor's sockets.
    kernel_dropped: AtomicU64,
    /// The running receiver's counters, for the health reporter to refresh its kernel drops.
    live: std::sync::Mutex<Option<Arc<ReceiverStats>>>,
    malformed: AtomicU64,
    dropped: AtomicU64,
    restarts: AtomicU64,
    /// Frames refused by the clock check (time stamp too far ahead).
    clock_refused: AtomicU64,
    /// The sensor's clock check, holding its first frames until they agree (one receiver at
    /// a time uses it: never contended).
    clock: std::sync::Mutex<ClockGate<Ingest>>,
    /// Data time of the last accepted frame, ns (0: none yet).
    last_frame_ns: AtomicI64,
    /// Sensor time minus receipt time of the last accepted frame, ns.
    clock_offset_ns: AtomicI64,
}

impl SensorCounters {
    /// The received / malformed / rejected counts before a (re)started receiver, to add its
    /// own to.
    fn snapshot_base(&self) -> CounterBase {
        CounterBase {
            received: self.received.load(Ordering::Relaxed),
            malformed: self.malformed.load(Ordering::Relaxed),
            rejected: self.rejected.load(Ordering::Relaxed),
            kernel_dropped: self.kernel_dropped.load(Ordering::Relaxed),
        }
    }

    /// Mirrors a receiver's counters (rejected sources and malformed datagrams apart).
    fn mirror(&self, base: CounterBase, s: &StatsSnapshot) {
        self.received
            .store(base.received + s.received, Ordering::Relaxed);
        self.malformed
            .store(base.malformed + s.malformed, Ordering::Relaxed);
        self.rejected
            .store(base.rejected + s.rejected, Ordering::Relaxed);
        self.kernel_dropped
            .store(base.kernel_dropped + s.kernel_dropped, Ordering::Relaxed);
    }

    /// Checks a frame against the sensor's clock ([`ClockGate`]); `decided` gets each frame
    /// the check has decided on now (this one, none while it is held, or the held frames it
    /// releases) with whether it is accepted. A refused frame is counted and logged at debug
    /// (the health tick reports the count).
    fn check_clock(&self, ingest: Ingest, mut decided: impl FnMut(Ingest, bool)) {
        let (t, received) = (ingest.record.t(), ingest.received);
        let mut out = |ingest: Ingest, verdict| {
            let accepted = self.clock_verdict(ingest.record.sensor(), ingest.record.t(), verdict);
            decided(ingest, accepted);
        };
        match self.clock.lock() {
            Ok(mut gate) => gate.check(t, received, ingest, &mut out),
            Err(_) => out(ingest, Verdict::Accepted),
        }
    }

    /// The end of the run: the frames the clock check still holds are decided
    /// ([`ClockGate::finish`]); returns those accepted.
    fn finish_clock(&self) -> Vec<Ingest> {
        let mut accepted = Vec::new();
        let mut out = |ingest: Ingest, verdict| {
            if self.clock_verdict(ingest.record.sensor(), ingest.record.t(), verdict) {
                accepted.push(ingest);
            }
        };
        if let Ok(mut gate) = self.clock.lock() {
            gate.finish(&mut out);
        }
        accepted
    }

    /// Counts and logs a clock verdict; whether the frame is accepted.
    fn clock_verdict(&self, sensor: SensorId, t: Timestamp, verdict: Verdict) -> bool {
        match verdict {
            Verdict::Accepted => true,
            Verdict::Relearned { step_secs } => {
                tracing::warn!(%sensor, step_secs, "sensor clock changed for good: following its new offset");
                true
            }
            Verdict::Refused { ahead_secs } => {
                self.clock_refused.fetch_add(1, Ordering::Relaxed);
                tracing::debug!(%sensor, %t, ahead_secs, "frame refused: its time stamp runs ahead of the sensor's clock");
                false
            }
            Verdict::Disagreed { off_secs } => {
                self.clock_refused.fetch_add(1, Ordering::Relaxed);
                tracing::debug!(%sensor, %t, off_secs, "frame refused: one of the sensor's first frames, the others do not agree with its time stamp");
                false
            }
        }
    }

    /// Kernel drops so far: the finished sockets' plus the running receiver's, read now.
    fn kernel_dropped_now(&self) -> u64 {
        let finished = self.kernel_dropped.load(Ordering::Relaxed);
        let live = self
            .live
            .lock()
            .ok()
            .and_then(|l| l.as_ref().and_then(|s| s.refresh_kernel_drops()));
        finished + live.unwrap_or(0)
    }

    fn new(kind: SensorKind, p: &PipelineSection) -> Self {
        Self {
            kind,
            received: AtomicU64::new(0),
            rejected: AtomicU64::new(0),
            kernel_dropped: AtomicU64::new(0),
            live: std::sync::Mutex::new(None),
            malformed: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            restarts: AtomicU64::new(0),
            clock_refused: AtomicU64::new(0),
            clock: std::sync::Mutex::new(ClockGate::new(
                p.clock_tolerance_secs,
                p.clock_relearn_secs,
                p.clock_confirm_frames,
            )),
            last_frame_ns: AtomicI64::new(0),
            clock_offset_ns: AtomicI64::new(0),
        }
    }
}

/// Runs the daemon until `shutdown` is cancelled, sending the bound sensor addresses to `ready`
/// once every sensor listens. A run whose sensors are all files (video files, image folders)
/// also ends when the last file has ended.
///
/// # Errors
/// [`RunError`] when the site cannot be set up (homography fit, sockets, output folder) or the
/// MCAP file not finished; errors of a running sensor are logged and the sensor restarted
/// instead.
pub async fn run(
    cfg: SiteConfig,
    shutdown: CancellationToken,
    ready: Option<oneshot::Sender<Ready>>,
) -> Result<RunSummary, RunError> {
    run_with_storage(cfg, shutdown, ready, trajx_log::FileSystem::shared()).await
}

/// As [`run`], with the recording's files created by `storage` (a test's disk that fills up
/// and is freed again, [`trajx_log::DiskFullSwitch`]). A write error (a full disk) never
/// stops the run: the file is abandoned, tracking goes on, the health line says
/// `recording=stopped`, and a new file is tried after `output.retry_initial_secs` (doubling
/// up to `output.retry_max_secs`); the errors are in [`RunSummary::recording_failures`].
///
/// # Errors
/// As [`run`].
pub async fn run_with_storage(
    cfg: SiteConfig,
    shutdown: CancellationToken,
    ready: Option<oneshot::Sender<Ready>>,
    storage: Arc<dyn trajx_log::LogStorage>,
) -> Result<RunSummary, RunError> {
    let crate::check::Prepared {
        mut pipeline, map, ..
    } = crate::check::prepare(&cfg, cfg.tracker.mode)?;

    let mut log_cfg = crate::site::log_config(&cfg, &cfg.output.dir, &cfg.output.prefix);
    let storage = salvage::RunStorage::new(storage);
    log_cfg.storage = Arc::clone(&storage) as Arc<dyn trajx_log::LogStorage>;
    log_cfg.retry = Some(trajx_log::RetryPolicy {
        initial_secs: cfg.output.retry_initial_secs,
        max_secs: cfg.output.retry_max_secs,
    });
    // the live view is fed by the pipeline task, not through the writer (no tap): it goes on
    // while the recording is stopped or stalled
    let live = crate::foxglove_ws::start(&cfg.output, &log_cfg).await?;
    let writer = LogWriter::spawn(log_cfg).map_err(|source| RunError::StartWriter { source })?;
    let log = writer.sender();

    let (tx, mut rx) = mpsc::channel::<Ingest>(cfg.pipeline.channel_capacity);
    let mut counters: BTreeMap<u16, Arc<SensorCounters>> = BTreeMap::new();
    let mut bound = Ready::default();
    let mut tasks = Vec::new();
    let backoff = (
        secs_duration(cfg.pipeline.restart_backoff_initial_secs),
        secs_duration(cfg.pipeline.restart_backoff_max_secs),
    );

    for r in &cfg.radar {
        let id = SensorId(r.id);
        let Some(listen) = r.listen else {
            // SocketCAN (validated: the interface is given). Opening fails on a host without
            // the interface or without AF_CAN; the supervisor reports it and retries.
            let c = Arc::new(SensorCounters::new(SensorKind::Radar, &cfg.pipeline));
            counters.insert(r.id, Arc::clone(&c));
            let can = SocketCanConfig::new(
                r.can_interface.as_deref().unwrap_or_default(),
                r.can_sensor_id,
                id,
            );
            let tx = tx.clone();
            tasks.push(tokio::spawn(supervise(
                format!("radar {}", r.id),
                shutdown.clone(),
                backoff,
                Arc::clone(&c),
                None::<()>,
                move |_: Option<()>, shutdown| {
                    let (tx, c, can) = (tx.clone(), Arc::clone(&c), can.clone());
                    async move {
                        let rx = SocketCanReceiver::open(can)?;
                        receive(&tx, &c, rx.stats(), |sink| {
                            rx.run(sink, shutdown.cancelled_owned())
                        })
                        .await
                    }
                },
            )));
            continue;
        };
        let mut rcfg = ReceiverConfig::ars548(id);
        rcfg.bind = listen;
        rcfg.multicast = r.multicast_group.map(|group| MulticastConfig {
            group,
            interface: std::net::Ipv4Addr::UNSPECIFIED,
        });
        rcfg.allowed_sources.clone_from(&r.allowed_sources);
        rcfg.format = radar_format(r.format, r.can_sensor_id);
        let receiver = Receiver::bind(rcfg.clone()).map_err(|source| RunError::Listen {
            kind: "radar",
            sensor: r.id,
            listen,
            source,
        })?;
        let addr = receiver
            .local_addr()
            .map_err(local_addr_err("radar", r.id))?;
        // a restart rebinds the address actually bound (an ephemeral port stays the same)
        rcfg.bind = addr;
        bound.radars.push((id, addr));
        let c = Arc::new(SensorCounters::new(SensorKind::Radar, &cfg.pipeline));
        counters.insert(r.id, Arc::clone(&c));
        let tx = tx.clone();
        tasks.push(tokio::spawn(supervise(
            format!("radar {}", r.id),
            shutdown.clone(),
            backoff,
            Arc::clone(&c),
            Some(receiver),
            move |receiver: Option<Receiver>, shutdown| {
                let (tx, c, rcfg) = (tx.clone(), Arc::clone(&c), rcfg.clone());
                async move {
                    let receiver = match receiver {
                        Some(r) => r,
                        None => Receiver::bind(rcfg)?,
                    };
                    receive(&tx, &c, receiver.stats(), |sink| {
                        receiver.run(sink, shutdown.cancelled_owned())
                    })
                    .await
                }
            },
        )));
    }
    for cam in &cfg.camera {
        let (listen, allowed_sources) = match &cam.source {
            CameraSource::DetectionsUdp {
                listen,
                allowed_sources,
            } => (listen, allowed_sources.clone()),
            CameraSource::Frames { .. } => {
                let c = Arc::new(SensorCounters::new(SensorKind::Camera, &cfg.pipeline));
                counters.insert(cam.id, Arc::clone(&c));
                let (id, source, tx) = (SensorId(cam.id), cam.source.clone(), tx.clone());
                tasks.push(tokio::spawn(supervise(
                    format!("camera {}", cam.id),
                    shutdown.clone(),
                    backoff,
                    Arc::clone(&c),
                    None::<()>,
                    move |_: Option<()>, shutdown| {
                        let (tx, c, source) = (tx.clone(), Arc::clone(&c), source.clone());
                        async move {
                            tokio::task::spawn_blocking(move || {
                                frames_task(&source, id, &tx, &c, &shutdown)
                            })
                            .await
                            .map_err(|source| SensorTaskError::Join { source })?
                        }
                    },
                )));
                continue;
            }
        };
        let id = SensorId(cam.id);
        let receiver = DetectionReceiver::bind(*listen, id)
            .await
            .map_err(|source| RunError::Listen {
                kind: "camera",
                sensor: cam.id,
                listen: *listen,
                source,
            })?
            .with_allowed_sources(allowed_sources.clone());
        // a restart rebinds the address actually bound (an ephemeral port stays the same)
        let addr = receiver
            .local_addr()
            .map_err(local_addr_err("camera", cam.id))?;
        bound.cameras.push((SensorId(cam.id), addr));
        let c = Arc::new(SensorCounters::new(SensorKind::Camera, &cfg.pipeline));
        counters.insert(cam.id, Arc::clone(&c));
        let tx = tx.clone();
        tasks.push(tokio::spawn(supervise(
            format!("camera {}", cam.id),
            shutdown.clone(),
            backoff,
            Arc::clone(&c),
            Some(receiver),
            move |receiver: Option<DetectionReceiver>, shutdown| {
                let (tx, c, allowed) = (tx.clone(), Arc::clone(&c), allowed_sources.clone());
                async move {
                    let receiver = match receiver {
                        Some(r) => r,
                        None => DetectionReceiver::bind(addr, id)
                            .await?
                            .with_allowed_sources(allowed),
                    };
                    receive(&tx, &c, receiver.stats(), |sink| {
                        receiver.run(sink, shutdown.cancelled_owned())
                    })
                    .await
                }
            },
        )));
    }
    drop(tx);
    if let Some(ready) = ready {
        bound.foxglove_ws = live
            .as_ref()
            .map(crate::foxglove_ws::LiveServer::local_addr);
        let _ = ready.send(bound);
    }
    tracing::info!(
        radars = cfg.radar.len(),
        cameras = cfg.camera.len(),
        "daemon running"
    );

    let writer_wait = secs_duration(cfg.output.writer_wait_max_secs);
    let mut health = tokio::time::interval(secs_duration(cfg.pipeline.health_interval_secs));
    health.tick().await;
    let mut reporter = Health {
        interval_secs: cfg.pipeline.health_interval_secs,
        previous: BTreeMap::new(),
        previous_refused: BTreeMap::new(),
        live: live.as_ref().map(crate::foxglove_ws::LiveServer::stats),
        storage: Arc::clone(&storage),
    };
    let mut arrivals: Arrivals = BTreeMap::new();
    let mut latencies = Latencies::default();
    loop {
        tokio::select! {
            biased;
            () = shutdown.cancelled() => break,
            msg = rx.recv() => {
                let Some(ingest) = msg else { break };
                let (arr, lat) = (&mut arrivals, &mut latencies);
                let out = Outlets { log: &log, writer_wait, live: live.as_ref() };
                handle(&mut pipeline, ingest, out, map.as_ref(), arr, lat).await;
            }
            _ = health.tick() => {
                let d = reporter.report(&pipeline, &counters, &log, &latencies);
                let out = Outlets { log: &log, writer_wait, live: live.as_ref() };
                publish_health(d, out).await;
            }
        }
    }
    tracing::info!("shutting down: finishing open tracks");
    for t in tasks {
        let _ = t.await;
    }
    let out = Outlets {
        log: &log,
        writer_wait,
        live: live.as_ref(),
    };
    while let Ok(ingest) = rx.try_recv() {
        handle(
            &mut pipeline,
            ingest,
            out,
            map.as_ref(),
            &mut arrivals,
            &mut latencies,
        )
        .await;
    }
    // a sensor's first frames still held by its clock check: decided now
    for c in counters.values() {
        for ingest in c.finish_clock() {
            accepted_frame(c, &ingest);
            let (arr, lat) = (&mut arrivals, &mut latencies);
            handle(&mut pipeline, ingest, out, map.as_ref(), arr, lat).await;
        }
    }
    let outputs = pipeline.finish();
    let lat = &mut latencies;
    route(outputs, out, map.as_ref(), &mut arrivals, lat).await;
    let d = reporter.report(&pipeline, &counters, &log, &latencies);
    publish_health(d, out).await;
    let log_drops = log.dropped();
    let (log_waits, log_wait_timeouts) = (log.waits(), log.wait_timeouts());
    let log_backlog_peak = log.backlog_peak();
    let finish_wait = secs_duration(cfg.output.finish_wait_max_secs);
    let (files, recording_failures, recording_write_errors, log_stopped_drops, unfinished) =
        match finish::finish_within(writer, finish_wait).await {
            finish::Finished::Done(summary) => {
                let WriteSummary {
                    files,
                    failures,
                    write_errors,
                    dropped_recording_stopped,
                    ..
                } = summary.map_err(|source| RunError::FinishWriter { source })?;
                let mut files: Vec<_> = files.into_iter().map(|f| f.path).collect();
                // the disk answered: the files left unfinished are finished now, then listed
                // with the writer's in the order created
                storage.salvage_pending();
                let idle = {
                    let storage = Arc::clone(&storage);
                    tokio::task::spawn_blocking(move || storage.wait_idle(finish_wait))
                        .await
                        .unwrap_or(false)
                };
                if !idle {
                    tracing::warn!(
                        waited_secs = finish_wait.as_secs_f64(),
                        "a log file left unfinished was not finished in time"
                    );
                }
                let salvaged = storage.report().salvaged;
                let finished = |p: &std::path::PathBuf| {
                    files.contains(p) || salvaged.iter().any(|s| &s.output == p)
                };
                files = storage.files().into_iter().filter(finished).collect();
                (
                    files,
                    failures,
                    write_errors,
                    dropped_recording_stopped,
                    None,
                )
            }
            finish::Finished::TimedOut => {
                let files = storage.files();
                let unfinished = UnfinishedRecording {
                    path: files.last().cloned(),
                    unwritten_records: log.backlog() as u64,
                    waited_secs: finish_wait.as_secs_f64(),
                };
                tracing::error!(
                    path = %unfinished.path.as_deref().map(|p| p.display().to_string()).unwrap_or_default(),
                    unwritten_records = unfinished.unwritten_records,
                    waited_secs = unfinished.waited_secs,
                    "the MCAP writer did not finish the recording in time (the disk does not \
                     answer): the file is left unfinished (`trajx-rs recover` finishes a copy of \
                     what reached the disk) and the queued records are not written"
                );
                let stopped = log.dropped_while_stopped();
                (files, Vec::new(), 0, stopped, Some(unfinished))
            }
        };
    // after the writer: a viewer gets every message written, then the close
    let foxglove_ws_drops = match live {
        Some(l) => l.shutdown().await.dropped(),
        None => 0,
    };
    let salvage = storage.report();
    let summary = RunSummary {
        files,
        salvaged: salvage.salvaged,
        salvage_failures: salvage.failures,
        unfinished_files: salvage.unfinished,
        stats: pipeline.stats().clone(),
        channel_drops: counters
            .values()
            .map(|c| c.dropped.load(Ordering::Relaxed))
            .sum(),
        log_drops,
        log_waits,
        log_wait_timeouts,
        log_backlog_peak,
        log_stopped_drops,
        recording_failures,
        recording_write_errors,
        malformed: per_sensor(&counters, |c| &c.malformed),
        rejected: per_sensor(&counters, |c| &c.rejected),
        kernel_dropped: per_sensor(&counters, |c| &c.kernel_dropped),
        received: per_sensor(&counters, |c| &c.received),
        restarts: per_sensor(&counters, |c| &c.restarts),
        clock_refused: per_sensor(&counters, |c| &c.clock_refused),
        latency_p50_secs: latencies.quantile(0.5),
        latency_p99_secs: latencies.quantile(0.99),
        latency_p99_by_kind_secs: [SensorKind::Radar, SensorKind::Camera]
            .into_iter()
            .map(|k| (k, latencies.quantile_of(k, 0.99)))
            .collect(),
        foxglove_ws_drops,
        recording_unfinished: unfinished,
    };
    tracing::info!(
        trajectories = summary.stats.trajectories,
        malformed = summary.malformed.values().sum::<u64>(),
        rejected = summary.rejected.values().sum::<u64>(),
        kernel_dropped = summary.kernel_dropped.values().sum::<u64>(),
        clock_refused = summary.clock_refused.values().sum::<u64>(),
        channel_drops = summary.channel_drops,
        recording_write_errors = summary.recording_write_errors,
        salvaged_files = summary.salvaged.len(),
        unfinished_files = summary.unfinished_files.len(),
        log_stopped_drops = summary.log_stopped_drops,
        foxglove_ws_drops = summary.foxglove_ws_drops,
        recording_unfinished = summary.recording_unfinished.is_some(),
        "daemon stopped"
    );
    Ok(summary)
}

/// Where the pipeline task's records go: the MCAP writer's queue (with the longest wait for
/// room in it, `output.writer_wait_max_secs`, [`send_to_log`]) and the live viewers.
#[derive(Clone, Copy)]
struct Outlets<'a> {
    log: &'a LogSender,
    writer_wait: Duration,
    live: Option<&'a crate::foxglove_ws::LiveServer>,
}

impl Outlets<'_> {
    /// Hands `record` to the live viewers (whether or not the file can take it: a stopped or
    /// stalled recording), then queues it for the writer.
    async fn send(
        self,
        record: LogRecord,
        received: Option<Timestamp>,
    ) -> Result<(), trajx_log::SendFailure> {
        if let Some(live) = self.live {
            live.publish(&record);
        }
        send_to_log(self.log, record, received, self.writer_wait).await
    }
}

/// Sends a health report to the live viewers and the writer.
async fn publish_health(d: Option<LogRecord>, out: Outlets<'_>) {
    if let Some(d) = d {
        let _ = out.send(d, None).await;
    }
}

/// [`RunError::LocalAddr`] of a sensor.
fn local_addr_err(kind: &'static str, sensor: u16) -> impl FnOnce(std::io::Error) -> RunError {
    move |source| RunError::LocalAddr {
        kind,
        sensor,
        source,
    }
}

/// One counter of every sensor, by sensor id.
fn per_sensor(
    counters: &BTreeMap<u16, Arc<SensorCounters>>,
    counter: impl Fn(&SensorCounters) -> &AtomicU64,
) -> BTreeMap<u16, u64> {
    counters
        .iter()
        .map(|(k, c)| (*k, counter(c).load(Ordering::Relaxed)))
        .collect()
}

async fn handle(
    pipeline: &mut Pipeline,
    ingest: Ingest,
    out: Outlets<'_>,
    map: Option<&trajx_pipeline::MapSite>,
    arrivals: &mut Arrivals,
    latencies: &mut Latencies,
) {
    arrivals.insert(
        (ingest.record.t(), ingest.record.sensor()),
        (ingest.arrived, ingest.received),
    );
    let outputs = pipeline.push(ingest.record);
    route(outputs, out, map, arrivals, latencies).await;
}

async fn route(
    outputs: Vec<Output>,
    out: Outlets<'_>,
    map: Option<&trajx_pipeline::MapSite>,
    arrivals: &mut Arrivals,
    latencies: &mut Latencies,
) {
    for o in outputs {
        // the receipt time of a released raw record becomes its message's publish time
        let received = match &o {
            Output::Consumed(r) => {
                arrivals.remove(&(r.t(), r.sensor())).map(|(_, received)| {
                    // from the datagram's receipt, its decoding included
                    let kind = match r {
                        RawRecord::Radar(_) => SensorKind::Radar,
                        RawRecord::Camera(_) => SensorKind::Camera,
                    };
                    latencies.push(kind, Timestamp::now().secs_since(received).max(0.0));
                    received
                })
            }
            Output::Late(r) => {
                arrivals.remove(&(r.t(), r.sensor()));
                None
            }
            Output::States { .. } | Output::Trajectory(_) => None,
        };
        let sent = match log_record(o, map) {
            Mapped::Log(record) => out.send(record, received).await,
            Mapped::Late(_) => Ok(()),
        };
        if let Err(e) = sent {
            tracing::warn!(error = %e, "log record dropped");
        }
    }
}

struct Health {
    interval_secs: f64,
    previous: BTreeMap<u16, u64>,
    /// Clock-refused frames per sensor at the previous report.
    previous_refused: BTreeMap<u16, u64>,
    /// The Foxglove WebSocket's counters, when it runs.
    live: Option<Arc<crate::foxglove_ws::LiveStats>>,
    /// The recording's files: those finished after a write error left them unfinished.
    storage: Arc<salvage::RunStorage>,
}

impl Health {
    /// Logs the health line and returns the diagnostics record to log (none before the first
    /// sensor frame).
    fn report(
        &mut self,
        pipeline: &Pipeline,
        counters: &BTreeMap<u16, Arc<SensorCounters>>,
        log: &LogSender,
        latencies: &Latencies,
    ) -> Option<LogRecord> {
        let s = pipeline.stats();
        // Stamped in the data's time (the newest sensor time), like every channel, so the
        // file spans its data; the host's clock goes into a field.
        let data_time = counters
            .values()
            .map(|c| c.last_frame_ns.load(Ordering::Relaxed))
            .filter(|ns| *ns != 0)
            .max()
            .map(Timestamp::from_nanos);
        let mut d = Diagnostics {
            t: data_time.unwrap_or_default(),
            wall_time: Some(Timestamp::now()),
            ..Diagnostics::default()
        };
        d.counters.insert("pipeline.late".into(), s.reorder.late);
        d.counters
            .insert("pipeline.released".into(), s.reorder.released);
        d.counters
            .insert("pipeline.unknown_sensor".into(), s.unknown_sensor);
        d.counters
            .insert("pipeline.trajectories".into(), s.trajectories);
        d.counters
            .insert("pipeline.tracker_errors".into(), s.tracker_errors);
        d.counters
            .insert("pipeline.finalise_errors".into(), s.finalise_errors);
        d.counters.insert("log.dropped".into(), log.dropped());
        d.counters.insert(
            "log.dropped_recording_stopped".into(),
            log.dropped_while_stopped(),
        );
        d.gauges.insert(
            "log.recording".into(),
            if log.recording_stopped() { 0.0 } else { 1.0 },
        );
        // the writer's backlog (records queued), and how often the pipeline waited for room
        d.gauges.insert("log.backlog".into(), log.backlog() as f64);
        d.counters.insert("log.waits".into(), log.waits());
        d.counters
            .insert("log.wait_timeouts".into(), log.wait_timeouts());
        // files a write error left unfinished: finished since, failed tries, unfinished now
        let (salvaged, salvage_failures, unfinished) = self.storage.counts();
        d.counters.insert("log.salvaged_files".into(), salvaged);
        d.counters
            .insert("log.salvage_failures".into(), salvage_failures);
        d.gauges
            .insert("log.unfinished_files".into(), unfinished as f64);
        let ws_dropped = self.live.as_ref().map_or(0, |l| l.dropped());
        if let Some(l) = &self.live {
            d.counters.insert("foxglove_ws.dropped".into(), ws_dropped);
            d.gauges
                .insert("foxglove_ws.viewers".into(), l.viewers() as f64);
        }
        d.gauges
            .insert("tracker.live_tracks".into(), pipeline.live_tracks() as f64);
        d.gauges
            .insert("pipeline.latency_p50_secs".into(), latencies.quantile(0.5));
        d.gauges
            .insert("pipeline.latency_p99_secs".into(), latencies.quantile(0.99));
        let mut rates = Vec::new();
        let mut statuses = Vec::new();
        for (id, c) in counters {
            let received = c.received.load(Ordering::Relaxed);
            let malformed = c.malformed.load(Ordering::Relaxed);
            let rejected = c.rejected.load(Ordering::Relaxed);
            let kernel_dropped = c.kernel_dropped_now();
            let dropped = c.dropped.load(Ordering::Relaxed);
            let clock_refused = c.clock_refused.load(Ordering::Relaxed);
            let refused_now = clock_refused
                - self
                    .previous_refused
                    .insert(*id, clock_refused)
                    .unwrap_or(0);
            for (k, v) in [
                ("received", received),
                ("rejected", rejected),
                ("kernel_dropped", kernel_dropped),
                ("malformed", malformed),
                ("dropped", dropped),
                ("restarts", c.restarts.load(Ordering::Relaxed)),
                ("clock_refused", clock_refused),
                (
                    "rejected_measurements",
                    s.rejected_measurements.get(id).copied().unwrap_or(0),
                ),
            ] {
                d.counters.insert(format!("sensor.{id}.{k}"), v);
            }
            let before = self.previous.insert(*id, received).unwrap_or(0);
            let rate_hz = (received - before) as f64 / self.interval_secs;
            let last = c.last_frame_ns.load(Ordering::Relaxed);
            let status = if rate_hz <= 0.0 {
                HealthStatus::Lost
            } else if malformed > 0 || dropped > 0 || kernel_dropped > 0 || refused_now > 0 {
                HealthStatus::Degraded
            } else {
                HealthStatus::Ok
            };
            rates.push(format!("{id}:{rate_hz:.1}Hz"));
            statuses.push(format!(
                "{id}:{}",
                match status {
                    HealthStatus::Ok => "ok",
                    HealthStatus::Degraded if refused_now > 0 => "degraded (clock)",
                    HealthStatus::Degraded => "degraded",
                    HealthStatus::Lost => "lost",
                }
            ));
            d.sensors.push(SensorHealth {
                sensor: SensorId(*id),
                kind: c.kind,
                status,
                last_frame: (last != 0).then(|| Timestamp::from_nanos(last)),
                rate_hz: Some(rate_hz),
                detail: format!(
                    "received {received}, rejected {rejected}, malformed {malformed}, \
                     dropped {dropped}, kernel dropped {kernel_dropped}, clock refused \
                     {clock_refused} ({refused_now} in the last interval)"
                ),
            });
            if last != 0 {
                d.clock_offsets.push(ClockOffset {
                    sensor: SensorId(*id),
                    offset_secs: c.clock_offset_ns.load(Ordering::Relaxed) as f64 * 1e-9,
                });
            }
        }
        tracing::info!(
            live_tracks = pipeline.live_tracks(),
            trajectories = s.trajectories,
            late = s.reorder.late,
            log_dropped = log.dropped(),
            log_backlog = log.backlog(),
            ws_dropped,
            latency_p99_ms = latencies.quantile(0.99) * 1e3,
            rates = %rates.join(" "),
            sensors = %statuses.join(" "),
            recording = %if log.recording_stopped() { "stopped" } else { "ok" },
            "health"
        );
        // Before the first sensor frame there is no data time to stamp it with.
        data_time.map(|_| LogRecord::Diagnostics(d))
    }
}

/// Keeps the latest latency samples (with their sensor kind) for quantiles.
#[derive(Debug, Default)]
struct Latencies {
    samples: std::collections::VecDeque<(SensorKind, f64)>,
}

impl Latencies {
    const KEEP: usize = 100_000;
    fn push(&mut self, kind: SensorKind, secs: f64) {
        if self.samples.len() == Self::KEEP {
            self.samples.pop_front();
        }
        self.samples.push_back((kind, secs));
    }
    fn quantile(&self, q: f64) -> f64 {
        Self::quantile_in(self.samples.iter().map(|&(_, s)| s).collect(), q)
    }
    /// The quantile of one sensor kind's samples (0 when it has none).
    fn quantile_of(&self, kind: SensorKind, q: f64) -> f64 {
        let v = self.samples.iter().filter(|s| s.0 == kind).map(|s| s.1);
        Self::quantile_in(v.collect(), q)
    }
    fn quantile_in(mut v: Vec<f64>, q: f64) -> f64 {
        if v.is_empty() {
            return 0.0;
        }
        v.sort_by(f64::total_cmp);
        let i = ((v.len() - 1) as f64 * q).round() as usize;
        v[i.min(v.len() - 1)]
    }
}

/// The daemon's end of a `trajx_sensors` receiver (radar over UDP or SocketCAN, camera
/// detection frames over UDP): each frame goes straight into the pipeline channel, stamped
/// and counted, with the receiver's counters mirrored into the sensor's.
struct SensorSink {
    tx: mpsc::Sender<Ingest>,
    c: Arc<SensorCounters>,
    /// The sensor's counts before this receiver started (a restart adds its own to them).
    base: CounterBase,
}

impl SensorSink {
    fn new(tx: &mpsc::Sender<Ingest>, c: &Arc<SensorCounters>) -> Self {
        Self {
            tx: tx.clone(),
            c: Arc::clone(c),
            base: c.snapshot_base(),
        }
    }
}

impl<T: Received> Deliver<T> for SensorSink {
    fn deliver(&mut self, item: T, stats: &ReceiverStats, _sensor: SensorId) -> bool {
        self.c.mirror(self.base, &stats.snapshot());
        let (record, received) = item.into_record();
        let taken = send(&self.tx, &self.c, record, received);
        count_delivery(stats, taken);
        true
    }
}

/// A sensor's counts before its current receiver started (restarts add up).
#[derive(Debug, Clone, Copy)]
struct CounterBase {
    received: u64,
    malformed: u64,
    rejected: u64,
    kernel_dropped: u64,
}

/// Runs a receiver (`run` into a [`SensorSink`] of the sensor, `stats` its counters) until
/// shutdown, then mirrors its final counts (datagrams rejected or malformed after the last
/// frame included).
async fn receive<E, Fut>(
    tx: &mpsc::Sender<Ingest>,
    c: &Arc<SensorCounters>,
    stats: Arc<ReceiverStats>,
    run: impl FnOnce(SensorSink) -> Fut,
) -> Result<Exit, SensorTaskError>
where
    Fut: Future<Output = Result<(), E>>,
    E: Into<SensorTaskError>,
{
    let sink = SensorSink::new(tx, c);
    let base = sink.base;
    if let Ok(mut live) = c.live.lock() {
        *live = Some(Arc::clone(&stats));
    }
    let result = run(sink).await;
    if let Ok(mut live) = c.live.lock() {
        *live = None;
    }
    c.mirror(base, &stats.snapshot());
    result.map_err(Into::into)?;
    Ok(Exit::Again)
}

/// How a sensor task ended without an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Exit {
    /// Shutdown was requested, or the stream ended and the sensor is reopened.
    Again,
    /// Its source has ended for good (a file): the sensor is done.
    Done,
}

/// Runs a sensor task, restarting it with exponential back-off when it fails, until shutdown
/// or until its source has ended ([`Exit::Done`]). The first run gets the resource bound at
/// start-up (so bind errors surface before the daemon reports ready); restarts bind their own.
async fn supervise<R, F, Fut>(
    name: String,
    shutdown: CancellationToken,
    (initial, max): (Duration, Duration),
    counters: Arc<SensorCounters>,
    first: Option<R>,
    task: F,
) where
    F: Fn(Option<R>, CancellationToken) -> Fut,
    Fut: Future<Output = Result<Exit, SensorTaskError>>,
{
    let mut first = first;
    let mut delay = initial;
    loop {
        let result = task(first.take(), shutdown.clone()).await;
        if shutdown.is_cancelled() {
            return;
        }
        match result {
            Ok(Exit::Done) => return,
            Ok(Exit::Again) => tracing::warn!(sensor = %name, "sensor task ended; restarting"),
            Err(e) => {
                tracing::error!(sensor = %name, error = %format!("{e:#}"), "sensor task failed; restarting");
            }
        }
        counters.restarts.fetch_add(1, Ordering::Relaxed);
        tokio::select! {
            () = tokio::time::sleep(delay) => {}
            () = shutdown.cancelled() => return,
        }
        delay = (delay * 2).min(max);
    }
}

/// Checks one record's time stamp against its sensor's clock, then stamps and queues it for
/// the pipeline (with the sensor's held first frames it releases); `false` when one was
/// dropped (channel full). A record the clock check refuses is counted as `clock_refused`
/// and not queued, one it holds is queued once released (neither is a channel drop).
fn send(
    tx: &mpsc::Sender<Ingest>,
    c: &SensorCounters,
    record: RawRecord,
    received: Timestamp,
) -> bool {
    let ingest = Ingest {
        record,
        received,
        arrived: Instant::now(),
    };
    let mut taken = true;
    c.check_clock(ingest, |ingest, accepted| {
        if accepted {
            taken &= queue(tx, c, ingest);
        }
    });
    taken
}

/// Queues a record the clock check accepted; `false` when it was dropped (channel full).
fn queue(tx: &mpsc::Sender<Ingest>, c: &SensorCounters, ingest: Ingest) -> bool {
    accepted_frame(c, &ingest);
    let taken = tx.try_send(ingest).is_ok();
    if !taken {
        // Overflow policy: drop the newest and count it; the tracker must not fall behind.
        c.dropped.fetch_add(1, Ordering::Relaxed);
    }
    taken
}

/// Notes an accepted frame's time and clock offset for the health report.
fn accepted_frame(c: &SensorCounters, ingest: &Ingest) {
    let t = ingest.record.t();
    c.last_frame_ns.store(t.as_nanos(), Ordering::Relaxed);
    c.clock_offset_ns
        .store(t.nanos_since(ingest.received), Ordering::Relaxed);
}

fn radar_format(f: RadarFormatName, can_sensor_id: u8) -> trajx_sensors::RadarFormat {
    match f {
        RadarFormatName::Ars548 => trajx_sensors::RadarFormat::Ars548,
        // SocketCAN is not a UDP format (such a radar has no listen address and never reaches
        // here); its frames are the same ARS408 frames.
        RadarFormatName::Ars408Cannelloni | RadarFormatName::Ars408Socketcan => {
            trajx_sensors::RadarFormat::Ars408Cannelloni { can_sensor_id }
        }
        RadarFormatName::Generic => trajx_sensors::RadarFormat::Generic,
    }
}

/// A camera with its detector, on a blocking thread: frames from a video file or image folder
/// at their capture pace (or as fast as possible), detected, sent as detection frames. At the
/// end of a file the camera is done ([`Exit::Done`]); a live stream that ends, or a source
/// that fails, returns and the supervisor reopens it.
fn frames_task(
    source: &CameraSource,
    sensor: SensorId,
    tx: &mpsc::Sender<Ingest>,
    c: &SensorCounters,
    shutdown: &CancellationToken,
) -> Result<Exit, SensorTaskError> {
    let CameraSource::Frames {
        path,
        live,
        live_stall_timeout_secs,
        rate_hz,
        model,
        names,
        format,
        score_threshold,
        as_fast_as_possible,
    } = source
    else {
        return Err(SensorTaskError::NotFrames);
    };
    let mut detector = crate::camera::detector(model, names, *format, *score_threshold)?;
    let start = Timestamp::now();
    let mut frames = match (path, live) {
        (Some(path), None) => crate::camera::open_source(path, *rate_hz, start)?,
        (None, Some(pipeline)) => crate::camera::open_live(pipeline, *live_stall_timeout_secs)?,
        _ => return Err(SensorTaskError::SourceChoice),
    };
    // A live stream paces itself and is stamped at capture; files are paced here.
    let paced = !as_fast_as_possible && live.is_none();
    let wall = Instant::now();
    while !shutdown.is_cancelled() {
        let Some(frame) = frames.next_frame()? else {
            if live.is_some() {
                return Err(SensorTaskError::LiveEnded {
                    frames: c.received.load(Ordering::Relaxed),
                });
            }
            // a file has ended: the camera is done, not dead
            tracing::info!(%sensor, frames = c.received.load(Ordering::Relaxed), "camera source ended");
            return Ok(Exit::Done);
        };
        if paced {
            let due = secs_duration(frame.t.secs_since(start));
            if let Some(wait) = due.checked_sub(wall.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        c.received.fetch_add(1, Ordering::Relaxed);
        match detector.detect_frame(&frame, sensor) {
            Ok(d) => {
                send(tx, c, RawRecord::Camera(d), Timestamp::now());
            }
            Err(e) => {
                c.malformed.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(%sensor, error = %e, "detection failed on a frame");
            }
        }
    }
    Ok(Exit::Again)
}
