//! The soak's traffic offline (issue 22): the first simulated minutes of `make soak`'s scene
//! (the merge scene at 16 + 4 vehicles per minute, no scripted test vehicle, its radar as
//! decoded ARS548 datagrams) through the pipeline in memory, no daemon, no sockets, no clock:
//! every vehicle that crossed the field of view comes out exactly once, judged as the soak
//! judges it (one trajectory within 2 m over more than 10 % of the vehicle's 35-135 m zone,
//! covering more than 90 % of it).
//!
//! The first 600 s hold one of the soak's duplicates: vehicle 128 at 430 s, whose full
//! trajectory had a second, shorter one beside it (cover 0.30), started by a camera false
//! positive 1.6 m beside the car that then took the car's radar measurements (see
//! `trajx_track::FusionTracker`'s "confirmed tracks first"). On failure the trajectories of
//! each vehicle are printed with how their tracks started (time, sensor, position), which is
//! how that cause was found. `TRAJX_SOAK_OFFLINE_SECS` runs a longer stretch (3600 s: the
//! soak's first hour, 1,133 vehicles, a few seconds in release; 14400 s, 4,728 vehicles, about
//! 30 s in release on the loaded VM; 86400 s holds every record in memory and ran over 5 min).
//! Before the tracker's track-to-track merge three vehicles of those 4 h (736, 2304, 3893)
//! were not once: a radar split object whose own track took the camera (see
//! `trajx_track::FusionTracker`'s "track-to-track merge").
//!
//! `TRAJX_SOAK_OFFLINE_CHUNK=k` runs the soak's chunk `k` instead (its hour `k`: the seed and
//! start time `soak.rs` gives it, 3600 s unless `TRAJX_SOAK_OFFLINE_SECS` says otherwise), so
//! a vehicle the 24 h soak names ("chunk 22 vehicle 246") is reproduced in about 8 s in
//! release, without the other 23 hours in memory. Chunk 22 held the 24 h soak's last vehicle
//! not once (truck 246, 774.8 s into the chunk): a split object's track that had taken the
//! camera then took the truck's radar from the truck's own radar track (see
//! `trajx_track::FusionTracker`'s "confirmed tracks first"); each of the 24 chunks passes
//! since. Not in `make test` (27 s in a debug build on the loaded VM);
//! `tests/confirmed_first.rs`, `tests/split_merge.rs` and `tests/radar_fed_first.rs` of
//! trajx-track are the fast reproductions there. On demand, about 1 s:
//!
//! ```text
//! cargo nextest run --release -p trajx-benches --test soak_offline --run-ignored only
//! TRAJX_SOAK_OFFLINE_CHUNK=22 cargo nextest run --release -p trajx-benches --test soak_offline --run-ignored only
//! ```

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::collections::BTreeMap;

use trajx_core::{RawRecord, Trajectory};
use trajx_pipeline::{Output, Pipeline, PipelineConfig};
use trajx_sim::{RadarOutput, Scenario, SimEventKind, Simulation};

/// The evaluation zone along Setup `x`, metres (as the soak's).
const ZONE_M: (f64, f64) = (35.0, 135.0);

/// The soak's chunk length, seconds (`TRAJX_SOAK_CHUNK_SECS`'s default in
/// `crates/trajx-daemon/tests/soak.rs`).
const SOAK_CHUNK_SECS: i64 = 3600;

/// The first `secs` of the soak's chunk `chunk` (`crates/trajx-daemon/tests/soak.rs`'s
/// `scenario(chunk, 3600.0)`: the seed moves on by one and the start by an hour per chunk).
fn scenario(chunk: usize, secs: f64) -> Scenario {
    let mut s =
        Scenario::load(&trajx_core::support::fixture("scenarios/merge_short.toml")).unwrap();
    s.radar.output = RadarOutput::Both;
    s.test_vehicle.runs.clear();
    s.duration_secs = secs;
    s.seed += chunk as u64;
    s.start_unix_secs += chunk as i64 * SOAK_CHUNK_SECS;
    s.truth_interval_secs = 0.1;
    s
}

/// How a track started: time since the scene's start, which sensor, where.
type Birth = (f64, &'static str, [f64; 2]);

#[test]
#[ignore = "27 s in a debug build on the loaded VM, about 1 s in release: \
            `cargo nextest run --release -p trajx-benches --test soak_offline --run-ignored only`"]
fn every_crossing_vehicle_of_the_soak_scene_comes_out_once() {
    // one chunk of the soak (its hour `chunk`, 3600 s), or its first `secs`
    let chunk: Option<usize> = std::env::var("TRAJX_SOAK_OFFLINE_CHUNK")
        .ok()
        .map(|v| v.parse().unwrap());
    let secs: f64 = std::env::var("TRAJX_SOAK_OFFLINE_SECS")
        .map_or(if chunk.is_some() { 3600.0 } else { 600.0 }, |v| {
            v.parse().unwrap()
        });
    let mut sim = Simulation::new(&scenario(chunk.unwrap_or(0), secs)).unwrap();
    let (camera, radar) = trajx_benches::sites(sim.site()).unwrap();
    let mut raw = Vec::new();
    for ev in sim.by_ref() {
        match ev.kind {
            SimEventKind::CameraFrame(f) => raw.push(RawRecord::Camera(f)),
            SimEventKind::RadarDatagram { sensor, bytes } => {
                let list = trajx_sensors::ars548::decode_object_list(&bytes).unwrap();
                raw.push(RawRecord::Radar(list.to_radar_frame(sensor)));
            }
            SimEventKind::RadarFrame(_) | SimEventKind::Dgps(_) => {}
        }
    }
    raw.sort_by_key(|r| (r.t(), r.sensor()));
    let t0 = sim.start_time();
    let mut p = Pipeline::new(&PipelineConfig::default(), vec![camera], vec![radar]).unwrap();
    let mut trajectories: Vec<Trajectory> = Vec::new();
    let mut births: BTreeMap<u64, Birth> = BTreeMap::new();
    let mut take = |o: Output| match o {
        Output::Trajectory(t) => trajectories.push(t),
        Output::States { t, states } => {
            for s in states {
                births.entry(s.track_id.0).or_insert((
                    t.secs_since(t0),
                    if s.sensors.radar { "radar" } else { "camera" },
                    s.position_m,
                ));
            }
        }
        Output::Consumed(_) | Output::Late(_) => {}
    };
    for r in raw {
        p.push(r).into_iter().for_each(&mut take);
    }
    p.finish().into_iter().for_each(&mut take);

    let mut crossed = 0;
    let mut failures = Vec::new();
    for v in sim.ground_truth() {
        let crosses = v.samples.iter().any(|s| s.position_m[0] > 130.0)
            && v.samples.iter().any(|s| s.position_m[0] < 40.0);
        let zone: Vec<_> = v
            .samples
            .iter()
            .filter(|s| (ZONE_M.0..=ZONE_M.1).contains(&s.position_m[0]))
            .collect();
        if !crosses || zone.is_empty() {
            continue;
        }
        crossed += 1;
        // (trajectory, mean distance, cover) of every trajectory that follows the vehicle
        let mut following = Vec::new();
        for tr in &trajectories {
            let (mut sum, mut n) = (0.0, 0usize);
            for s in &zone {
                if let Some(q) = tr.interpolate(s.t) {
                    sum += (q.position_m[0] - s.position_m[0])
                        .hypot(q.position_m[1] - s.position_m[1]);
                    n += 1;
                }
            }
            let (d, cover) = (sum / n.max(1) as f64, n as f64 / zone.len() as f64);
            if n > 0 && d < 2.0 && cover > 0.1 {
                following.push((tr, d, cover));
            }
        }
        if following.len() == 1 && following[0].2 > 0.9 {
            continue;
        }
        let mut text = format!(
            "vehicle {} ({:?}) entering the zone at {:.1} s:",
            v.id,
            v.class,
            zone[0].t.secs_since(t0)
        );
        for (tr, d, cover) in following {
            let camera = tr.points.iter().filter(|q| q.sensors.camera).count();
            let radar = tr.points.iter().filter(|q| q.sensors.radar).count();
            text += &format!(
                "\n  track {} mean distance {d:.2} m, cover {cover:.2}, {:.2}-{:.2} s, \
                 {camera} camera / {radar} radar samples, started by {:?}",
                tr.track_id.0,
                tr.start().unwrap().secs_since(t0),
                tr.end().unwrap().secs_since(t0),
                births.get(&tr.track_id.0)
            );
        }
        failures.push(text);
    }
    println!(
        "{secs} s: {crossed} vehicles crossed, {} trajectories, {} not once",
        trajectories.len(),
        failures.len()
    );
    assert!(
        crossed > 100,
        "{crossed} vehicles crossed: the scene is not the soak's"
    );
    assert!(
        failures.is_empty(),
        "{} of {crossed} vehicles not followed by exactly one trajectory:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
