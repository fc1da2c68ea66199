//! The soak (issue 22): simulated hours of traffic at 20 vehicles per minute through the live
//! daemon over loopback UDP, in process with a paused tokio clock (virtual time: the clock only
//! moves on when every task is idle, so nothing is lost to the machine's load and the run takes
//! as long as the work does). Not part of `make test`: `make soak` runs it (24 simulated hours
//! by default; `TRAJX_SOAK_HOURS=0.5` for a short one).
//!
//! The scene is streamed in chunks of `TRAJX_SOAK_CHUNK_SECS` (default one hour), each a fresh
//! simulation with its own seed starting where the previous one ended, into one daemon that
//! runs throughout (the recording rotates every 128 MiB). After each chunk the process's
//! resident memory and open file descriptors are sampled; the daemon's open tracks come from
//! its `/diagnostics` (`tracker.live_tracks`, every health tick). At the end every vehicle that
//! crossed the field of view must have exactly one trajectory, as in `loopback.rs`'s
//! `every_crossing_vehicle_has_exactly_one_trajectory`, and memory, open tracks and file
//! descriptors must stay flat. The figures go to standard output and, with
//! `TRAJX_SOAK_REPORT=<path>`, into a JSON file.
//!
//! At this speed-up (about 170x real time in release) the MCAP writer thread is slower than
//! the simulated traffic, and in virtual time nothing would hold the pipeline back: its queue
//! used to drop records (97,405 over the day). The daemon's back-pressure holds it instead
//! ([`trajx_daemon::record::send_to_log`]): when the writer's queue is full the pipeline task
//! waits for room on a blocking thread, and a running blocking task stops the paused clock's
//! auto-advance, so virtual time stands still, and no datagram is sent, until the writer has
//! caught up. The wait is bounded in wall-clock time (`output.writer_wait_max_secs`); the soak
//! gives it 30 s instead of the live default of 1 s so that a loaded machine's slow writer
//! never turns into drops: the soak measures the pipeline, not this machine's disk. The
//! writer's waits and backlog peak are reported; drops must be 0.

#![expect(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test code: a failed step should stop the test"
)]

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use tokio_util::sync::CancellationToken;
use trajx_core::Trajectory;
use trajx_daemon::sim::{site_config, stream_scene};
use trajx_log::LogReader;
use trajx_sim::{RadarOutput, Scenario, Simulation};

/// Size of each recording file, bytes.
const ROTATE_BYTES: u64 = 128 << 20;

/// The evaluation zone along Setup `x`, metres (as `trajx_eval`'s defaults).
const ZONE_M: (f64, f64) = (35.0, 135.0);

/// A vehicle that crossed the view: its chunk, simulator id, and truth in the zone
/// `(t_ns, x_m, y_m)`.
#[derive(Debug, Serialize, Deserialize)]
struct Crossing {
    chunk: usize,
    id: u64,
    zone: Vec<(i64, f64, f64)>,
}

/// What is sampled after each chunk.
#[derive(Debug, Clone, Serialize)]
struct Sample {
    simulated_hours: f64,
    rss_mib: f64,
    open_fds: usize,
    vehicles_crossed: usize,
}

fn env_f64(key: &str, default: f64) -> f64 {
    std::env::var(key)
        .ok()
        .map_or(default, |v| v.parse().expect("a number"))
}

fn rss_mib() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let kib: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap();
    kib / 1024.0
}

fn open_fds() -> usize {
    std::fs::read_dir("/proc/self/fd").unwrap().count()
}

fn scenario(chunk: usize, chunk_secs: f64) -> Scenario {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/scenarios/merge_short.toml");
    let mut s = Scenario::load(&path).unwrap();
    s.radar.output = RadarOutput::Both;
    // 16 + 4 vehicles per minute (merge_short.toml), no scripted test vehicle
    s.test_vehicle.runs.clear();
    s.duration_secs = chunk_secs;
    s.seed += chunk as u64;
    {
        s.start_unix_secs += (chunk as f64 * chunk_secs) as i64;
    }
    // truth at 10 Hz is plenty for the match and keeps the simulator's own memory small
    s.truth_interval_secs = 0.1;
    s
}

/// Mean distance to the truth over the zone samples the trajectory covers, and the share it
/// covers (as `loopback.rs`'s `fit`).
fn fit(tr: &Trajectory, v: &Crossing) -> (f64, f64) {
    let (mut sum, mut n) = (0.0, 0usize);
    for &(t, x, y) in &v.zone {
        if let Some(p) = tr.interpolate(trajx_core::Timestamp::from_nanos(t)) {
            sum += (p.position_m[0] - x).hypot(p.position_m[1] - y);
            n += 1;
        }
    }
    if n == 0 {
        return (f64::INFINITY, 0.0);
    }
    (sum / n as f64, n as f64 / v.zone.len().max(1) as f64)
}

#[tokio::test(start_paused = true)]
#[ignore = "the soak takes minutes to hours: `make soak`"]
async fn a_day_of_traffic_keeps_memory_tracks_and_files_flat_and_every_vehicle_once() {
    let hours = env_f64("TRAJX_SOAK_HOURS", 24.0);
    let chunk_secs = env_f64("TRAJX_SOAK_CHUNK_SECS", 3600.0).min(hours * 3600.0);
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a small positive count"
    )]
    let chunks = ((hours * 3600.0 / chunk_secs).round() as usize).max(1);
    let dir = tempfile::tempdir().unwrap();
    let wall = std::time::Instant::now();

    let first = Simulation::new(&scenario(0, chunk_secs)).unwrap();
    let mut cfg = site_config(first.site(), &dir.path().join("rec"));
    // rotation by size: the files are read back one at a time at the end
    cfg.output.rotate_bytes = Some(ROTATE_BYTES);
    // see the module's docs: the writer is slower than 170x real time
    cfg.output.writer_wait_max_secs = 30.0;
    drop(first);
    let stop = CancellationToken::new();
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let daemon = tokio::spawn(trajx_daemon::run(cfg, stop.clone(), Some(ready_tx)));
    let ready = ready_rx.await.unwrap();

    let mut samples = Vec::new();
    let (mut sent, mut crossed_total) = (0u64, 0usize);
    let truth_path = |k: usize| dir.path().join(format!("truth-{k}.json"));
    for k in 0..chunks {
        let mut sim = Simulation::new(&scenario(k, chunk_secs)).unwrap();
        let streamed = stream_scene(&mut sim, &ready, 1.0).await.unwrap();
        sent += streamed.radar_datagrams + streamed.camera_frames;
        let crossed: Vec<Crossing> = sim
            .ground_truth()
            .iter()
            .filter(|v| {
                v.samples.iter().any(|s| s.position_m[0] > 130.0)
                    && v.samples.iter().any(|s| s.position_m[0] < 40.0)
            })
            .map(|v| Crossing {
                chunk: k,
                id: v.id,
                zone: v
                    .samples
                    .iter()
                    .filter(|s| (ZONE_M.0..=ZONE_M.1).contains(&s.position_m[0]))
                    .map(|s| (s.t.as_nanos(), s.position_m[0], s.position_m[1]))
                    .collect(),
            })
            .collect();
        crossed_total += crossed.len();
        std::fs::write(truth_path(k), serde_json::to_vec(&crossed).unwrap()).unwrap();
        drop((sim, crossed));
        // let the daemon take every datagram and finish the chunk's last tracks
        tokio::time::sleep(Duration::from_secs(2)).await;
        let s = Sample {
            simulated_hours: (k + 1) as f64 * chunk_secs / 3600.0,
            rss_mib: rss_mib(),
            open_fds: open_fds(),
            vehicles_crossed: crossed_total,
        };
        println!(
            "soak: {:.2} h simulated, RSS {:.1} MiB, {} fds, {} vehicles crossed, {:.0} s wall",
            s.simulated_hours,
            s.rss_mib,
            s.open_fds,
            s.vehicles_crossed,
            wall.elapsed().as_secs_f64()
        );
        samples.push(s);
    }
    stop.cancel();
    let summary = daemon.await.unwrap().unwrap();
    let run_wall_secs = wall.elapsed().as_secs_f64();

    // every crossing vehicle, by its time in the zone
    let mut vehicles: Vec<Crossing> = (0..chunks)
        .flat_map(|k| {
            serde_json::from_slice::<Vec<Crossing>>(&std::fs::read(truth_path(k)).unwrap()).unwrap()
        })
        .filter(|v| !v.zone.is_empty())
        .collect();
    vehicles.sort_by_key(|v| v.zone[0].0);
    let starts: Vec<i64> = vehicles.iter().map(|v| v.zone[0].0).collect();
    let longest_ns = vehicles
        .iter()
        .map(|v| v.zone[v.zone.len() - 1].0 - v.zone[0].0)
        .max()
        .unwrap_or(0);
    // per vehicle: the trajectories that follow it (distance < 2 m over > 10 % of the zone)
    let mut followed: BTreeMap<usize, Vec<(u64, f64, f64)>> = BTreeMap::new();
    let (mut trajectories, mut live_tracks) = (0u64, Vec::<(f64, f64)>::new());
    let mut files_bytes = 0u64;
    let t_start = summary
        .files
        .first()
        .map(|_| starts.first().copied().unwrap_or(0));
    for file in &summary.files {
        files_bytes += std::fs::metadata(file).unwrap().len();
        let log = LogReader::open(file).unwrap();
        assert!(
            log.recovery().complete,
            "{}: {:?}",
            file.display(),
            log.recovery()
        );
        for m in log.topic(trajx_log::topics::DIAGNOSTICS) {
            let d: trajx_log::Diagnostics = m.decode().unwrap();
            if let Some(n) = d.gauges.get("tracker.live_tracks") {
                live_tracks.push((d.t.as_secs_f64(), *n));
            }
        }
        for r in log.trajectories() {
            let tr = r.unwrap().trajectory;
            trajectories += 1;
            let (Some(a), Some(b)) = (tr.points.first(), tr.points.last()) else {
                continue;
            };
            let (a, b) = (a.t.as_nanos(), b.t.as_nanos());
            // vehicles whose zone time overlaps the trajectory's
            let hi = starts.partition_point(|&s| s <= b);
            let lo = starts.partition_point(|&s| s < a - longest_ns);
            for (i, v) in vehicles.iter().enumerate().take(hi).skip(lo) {
                let (d, c) = fit(&tr, v);
                if d < 2.0 && c > 0.1 {
                    followed.entry(i).or_default().push((tr.track_id.0, d, c));
                }
            }
        }
    }
    // the failures by kind: no trajectory follows the vehicle (missing), more than one does
    // (duplicated: a second track beside the first, or one track split in two), or one that
    // covers no more than 90 % of its zone (partial)
    let (mut missing, mut duplicated, mut partial) = (0usize, 0usize, 0usize);
    for i in 0..vehicles.len() {
        let m = followed.get(&i).map_or(&[][..], Vec::as_slice);
        match m.len() {
            0 => missing += 1,
            1 if m[0].2 <= 0.9 => partial += 1,
            1 => {}
            _ => duplicated += 1,
        }
    }
    let failures: Vec<String> = vehicles
        .iter()
        .enumerate()
        .filter_map(|(i, v)| {
            let m = followed.get(&i).map_or(&[][..], Vec::as_slice);
            (m.len() != 1 || m.iter().filter(|(_, _, c)| *c > 0.9).count() != 1).then(|| {
                format!(
                    "chunk {} vehicle {} at {:.1} s: {m:?}",
                    v.chunk,
                    v.id,
                    (v.zone[0].0 - t_start.unwrap_or(0)) as f64 * 1e-9
                )
            })
        })
        .collect();

    // open tracks per hour of data time: the largest value of each hour
    let t0 = live_tracks.first().map_or(0.0, |p| p.0);
    let mut per_hour: BTreeMap<u64, f64> = BTreeMap::new();
    for &(t, n) in &live_tracks {
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "hours since the start"
        )]
        let h = ((t - t0) / 3600.0) as u64;
        let e = per_hour.entry(h).or_insert(0.0);
        *e = e.max(n);
    }
    let max_live: Vec<f64> = per_hour.values().copied().collect();
    println!(
        "soak: {chunks} chunk(s) of {chunk_secs} s, {} vehicles crossed, {trajectories} \
         trajectories, {} not tracked exactly once, {} files ({:.1} MiB), {:.0} s wall",
        vehicles.len(),
        failures.len(),
        summary.files.len(),
        files_bytes as f64 / f64::from(1 << 20),
        run_wall_secs
    );
    println!("soak: most open tracks per hour {max_live:?}");
    println!("soak: not once: {missing} missing, {duplicated} duplicated, {partial} partial");
    println!(
        "soak: dropped: pipeline channel {}, MCAP writer queue {}; the pipeline waited for the \
         writer {} times ({} timed out), writer backlog peak {} records; first failures: {:?}",
        summary.channel_drops,
        summary.log_drops,
        summary.log_waits,
        summary.log_wait_timeouts,
        summary.log_backlog_peak,
        failures.iter().take(5).collect::<Vec<_>>()
    );
    if let Ok(path) = std::env::var("TRAJX_SOAK_REPORT") {
        let report = serde_json::json!({
            "simulated_hours": chunks as f64 * chunk_secs / 3600.0,
            "chunk_secs": chunk_secs,
            "vehicles_per_min": 20,
            "vehicles_crossed": vehicles.len(),
            "trajectories": trajectories,
            "not_tracked_exactly_once": failures.len(),
            "vehicles_missing": missing,
            "vehicles_duplicated": duplicated,
            "vehicles_partial": partial,
            "datagrams_sent": sent,
            "datagrams_received": summary.received.values().sum::<u64>(),
            "records_released": summary.stats.reorder.released,
            "channel_drops": summary.channel_drops,
            "log_drops": summary.log_drops,
            "log_waits": summary.log_waits,
            "log_wait_timeouts": summary.log_wait_timeouts,
            "log_backlog_peak": summary.log_backlog_peak,
            "writer_wait_max_secs": 30.0,
            "files": summary.files.len(),
            "files_mib": files_bytes as f64 / f64::from(1 << 20),
            "wall_secs": run_wall_secs,
            "after_each_chunk": samples,
            "most_open_tracks_per_hour": max_live,
        });
        std::fs::write(&path, serde_json::to_string_pretty(&report).unwrap()).unwrap();
    }

    // the figures first (above), then what must hold
    assert_eq!(
        (summary.channel_drops, summary.log_drops),
        (0, 0),
        "nothing dropped (pipeline channel, MCAP writer queue)"
    );
    assert_eq!(
        summary.received.values().sum::<u64>(),
        sent,
        "every datagram received"
    );
    assert!(
        failures.is_empty(),
        "{} of {} vehicles not tracked exactly once:\n{}",
        failures.len(),
        vehicles.len(),
        failures
            .iter()
            .take(30)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n")
    );
    // flat: after the first chunk (warm-up: allocator pools, the map of the first files),
    // resident memory grows by less than 16 MiB and no file descriptor leaks
    if let [_, warm, .., last] = samples.as_slice() {
        assert!(
            last.rss_mib - warm.rss_mib < 16.0,
            "RSS grew from {:.1} to {:.1} MiB",
            warm.rss_mib,
            last.rss_mib
        );
        assert!(
            last.open_fds <= warm.open_fds,
            "file descriptors grew from {} to {}",
            warm.open_fds,
            last.open_fds
        );
    }
    // open tracks: no hour holds more than twice the first hour's most (a leak of tracks
    // that never finish would grow without bound)
    if let Some(&first) = max_live.first() {
        let worst = max_live.iter().copied().fold(0.0, f64::max);
        assert!(
            worst <= 2.0 * first.max(10.0),
            "open tracks grew: {max_live:?}"
        );
    }
}
