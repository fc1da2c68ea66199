//! The one mapping from the pipeline's output to log records. The live daemon
//! ([`crate::daemon::run`]) and the offline run ([`crate::offline::run_offline`], behind
//! `replay`, `demo --offline` and `sim record --track`) both call [`log_record`], so a replay
//! writes what the live run wrote.
//!
//! The live run queues its records with [`send_to_log`]: the MCAP writer (its own thread,
//! behind a bounded queue) back-pressures the pipeline task for a bounded time before a record
//! is dropped, see there.

use std::time::Duration;

use trajx_core::{RawRecord, Timestamp, Trajectory};
use trajx_log::{
    GeoPosition, LogRecord, LogSender, Refused, SendFailure, TrackStates, TrajectoryRecord,
};
use trajx_pipeline::{MapSite, Output};

/// Queues a record for the MCAP writer. When the writer's queue is full, the calling task
/// waits for room, at most `max_wait` (`output.writer_wait_max_secs`, wall-clock time), on a
/// blocking thread (the runtime's other tasks, the sensor receivers among them, go on); then
/// the record is dropped and counted ([`LogSender::dropped`]), and the following ones are
/// dropped at once until the writer takes a record again ([`LogSender::writer_stalled`]): a
/// stalled disk costs the pipeline one wait, after which it runs on without a recording,
/// as before. `max_wait` zero never waits.
///
/// Under a paused tokio clock (the soak and the in-process daemon tests, virtual time) a
/// blocking task stops the clock's auto-advance (tokio's `test-util`, current-thread
/// runtime) until it ends: while the pipeline waits for the writer, virtual time stands
/// still, so no sensor sends ahead and a run at any speed-up loses nothing to a writer
/// that is slower than the speed-up. A wait on a timer instead would let the clock jump to
/// the timer and the stream run on. In real time the wait is bounded, as above.
///
/// # Errors
/// [`SendFailure`] when the record was dropped (counted): no room in time, or the writer has
/// stopped. A runtime shutting down while a wait is set up drops the record uncounted
/// ([`SendFailure::WriterGone`]).
pub async fn send_to_log(
    log: &LogSender,
    record: LogRecord,
    received: Option<Timestamp>,
    max_wait: Duration,
) -> Result<(), SendFailure> {
    match log.try_send_or_return(record, received) {
        Ok(()) => Ok(()),
        Err(Refused::WriterGone) => Err(SendFailure::WriterGone),
        // no wait: returns at once (a stalled writer, or waiting off)
        Err(Refused::Full(back)) if log.writer_stalled() || max_wait.is_zero() => {
            log.send_waiting(back, max_wait)
        }
        Err(Refused::Full(back)) => {
            let log = log.clone();
            tokio::task::spawn_blocking(move || log.send_waiting(back, max_wait))
                .await
                .unwrap_or(Err(SendFailure::WriterGone))
        }
    }
}

/// What becomes of one pipeline output.
#[derive(Debug, Clone)]
pub enum Mapped {
    /// Log this record.
    Log(LogRecord),
    /// A raw record the ordering buffer refused as late: it never reached the tracker, so it is
    /// not logged (replay would otherwise see a record the live tracker never did).
    Late(RawRecord),
}

/// The log record of one pipeline output: released raw records on their raw channels (what
/// replay re-reads), track states on `/tracks`, trajectories with their Map (and WGS84, when
/// the map is georeferenced) coordinates.
#[must_use]
pub fn log_record(output: Output, map: Option<&MapSite>) -> Mapped {
    Mapped::Log(match output {
        Output::Consumed(r) => raw_record(r),
        Output::Late(r) => return Mapped::Late(r),
        Output::States { t, states } => LogRecord::Tracks(TrackStates { t, tracks: states }),
        Output::Trajectory(tr) => LogRecord::Trajectory(trajectory_record(tr, map)),
    })
}

/// The log record of a raw record, on `/camera/detections` or `/radar/objects`.
#[must_use]
pub fn raw_record(r: RawRecord) -> LogRecord {
    match r {
        RawRecord::Camera(f) => LogRecord::Detections(f),
        RawRecord::Radar(f) => LogRecord::Radar(f),
    }
}

/// The logged form of a trajectory: with Map coordinates, and WGS84 ones when the map is
/// georeferenced.
#[must_use]
pub fn trajectory_record(tr: Trajectory, map: Option<&MapSite>) -> TrajectoryRecord {
    let mut rec = TrajectoryRecord::new(tr);
    if let Some(m) = map {
        let pts: Vec<[f64; 2]> = rec
            .trajectory
            .points
            .iter()
            .map(|p| m.map_from_setup.transform_point(p.position_m))
            .collect();
        if let Ok(geo) = m.map.geo_reference() {
            let wgs: Option<Vec<GeoPosition>> = pts
                .iter()
                .map(|p| {
                    geo.wgs84_from_map(*p).ok().map(|w| GeoPosition {
                        latitude_deg: w.lat_deg,
                        longitude_deg: w.lon_deg,
                        altitude_m: w.height_m,
                    })
                })
                .collect();
            rec.wgs84 = wgs;
        }
        rec.map_positions_m = Some(pts);
    }
    rec
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use trajx_core::Timestamp;
    use trajx_log::{Diagnostics, DiskStallSwitch, LogConfig, LogRecord, LogWriter};

    use super::send_to_log;

    fn record(k: i64) -> LogRecord {
        LogRecord::Diagnostics(Diagnostics {
            t: Timestamp::from_nanos(1_000_000_000 + k),
            ..Diagnostics::default()
        })
    }

    /// Under a paused clock, a task waiting for the writer holds virtual time: a timer due in
    /// one virtual second does not fire while the writer (on its stalled disk) is behind, and
    /// nothing is dropped. A wait on a tokio timer would let the clock jump to that timer.
    #[tokio::test(start_paused = true)]
    async fn waiting_for_the_writer_holds_virtual_time_and_drops_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let disk = DiskStallSwitch::new();
        let mut cfg = LogConfig::new(dir.path());
        cfg.queue_capacity = 2;
        cfg.foxglove = false;
        cfg.storage = std::sync::Arc::new(disk.clone());
        disk.set_stalled(true);
        let writer = LogWriter::spawn(cfg).unwrap();
        let log = writer.sender();
        // the disk is released once the writer is stuck on it and a record waits for room (no
        // wall-clock time involved)
        let release = {
            let (log, disk) = (log.clone(), disk.clone());
            std::thread::spawn(move || {
                while log.waits() == 0 || disk.blocked() == 0 {
                    std::thread::yield_now();
                }
                disk.set_stalled(false);
            })
        };
        let start = tokio::time::Instant::now();
        let n = 200;
        let producer = async {
            for k in 0..n {
                send_to_log(&log, record(k), None, Duration::from_secs(3600))
                    .await
                    .unwrap();
            }
        };
        tokio::select! {
            biased;
            () = producer => {}
            () = tokio::time::sleep(Duration::from_secs(1)) => {
                panic!("virtual time ran on while the producer waited for the writer")
            }
        }
        assert_eq!(tokio::time::Instant::now(), start);
        release.join().unwrap();
        assert!(log.waits() > 0 && disk.blocked() > 0);
        assert_eq!((log.dropped(), log.wait_timeouts()), (0, 0));
        let s = writer.finish().unwrap();
        assert_eq!(s.messages(), u64::try_from(n).unwrap());
    }
}
