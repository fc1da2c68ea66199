//! Camera-only tracking on the simulator's short highway-merge scene, scored as `trajx-rs demo`
//! scores it (CLEAR-MOT on road points, 35-135 m, 10 Hz grid, pairs within 2 m), and the fused
//! mode on the same scene as a guard.
//!
//! The paper (III-C) reports that with its keep-alive of 0.5 s and the Kalman prediction
//! "neither track fragmentation nor identity switches occurred", and (V) that a tracked object
//! was never missed for more than 0.3 s. The simulator's camera misses in bursts of at most 7
//! frames (0.28 s), so a camera-only tracker that honours the paper must not lose the test
//! vehicle and must keep identity switches and fragmentations rare. Before the footpoint
//! heading was taken from the track's history (`trajx_pipeline::heading`) with its uncertainty
//! in the covariance (`FootpointPolicy`), this scene gave 8 identity switches and 3
//! fragmentations camera-only (MOTA 0.526, IDF1 0.679), the test vehicle's detections spread
//! over 18 track segments (example `camera_coverage`).

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

#[path = "support/sim_site.rs"]
mod sim_site;

use trajx_core::{Timestamp, Trajectory};
use trajx_eval::mot::{Matching, MotSequence, MotSummary, evaluate};
use trajx_track::{FusionConfig, SensorMode};

fn grid(scene: &sim_site::Scene) -> Vec<Timestamp> {
    let n = (scene.duration_secs * 10.0).floor() as u64;
    (0..=n)
        .map(|k| scene.start.add_secs(k as f64 / 10.0))
        .collect()
}

fn mot(scene: &sim_site::Scene, tracks: &[Trajectory]) -> MotSummary {
    let times = grid(scene);
    let truth: Vec<Trajectory> = scene
        .truth
        .iter()
        .map(|v| sim_site::clip(&v.to_trajectory()))
        .collect();
    let hyp: Vec<Trajectory> = tracks.iter().map(sim_site::clip).collect();
    evaluate(
        &MotSequence::from_trajectories(&truth, &times),
        &MotSequence::from_trajectories(&hyp, &times),
        Matching::Distance {
            max_distance_m: 2.0,
        },
    )
    .unwrap()
}

/// For each grid time the test vehicle is in the zone: the trajectories within 2 m of it.
fn test_vehicle_cover(scene: &sim_site::Scene, tracks: &[Trajectory]) -> (usize, Vec<u64>) {
    let tv = scene
        .truth
        .iter()
        .find(|v| v.test_run.is_some())
        .expect("merge_short has a test-vehicle run");
    let truth = sim_site::clip(&tv.to_trajectory());
    let (mut in_zone, mut ids) = (0, Vec::new());
    for t in grid(scene) {
        let Some(p) = truth.interpolate(t) else {
            continue;
        };
        if !sim_site::zone().contains(&p.position_m[0]) {
            continue;
        }
        in_zone += 1;
        for tr in tracks {
            if let Some(q) = tr.interpolate(t)
                && (q.position_m[0] - p.position_m[0]).hypot(q.position_m[1] - p.position_m[1])
                    <= 2.0
            {
                ids.push(tr.track_id.0);
            }
        }
    }
    (in_zone, ids)
}

#[test]
fn camera_only_keeps_one_track_per_vehicle_on_the_merge_scene() {
    let scene = sim_site::scene("merge_short.toml");
    let cam = sim_site::run(&scene, SensorMode::CameraOnly, FusionConfig::default());
    let m = mot(&scene, &cam);
    eprintln!(
        "camera-only: {} trajectories, MOTA {:.3}, IDF1 {:.3}, {} ID switches, {} fragmentations, mostly tracked {}/{}",
        cam.len(),
        m.mota,
        m.idf1,
        m.num_switches,
        m.num_fragmentations,
        m.mostly_tracked,
        m.num_unique_objects
    );
    // One break per vehicle on average would be a tracker that does not do what the paper
    // reports; allow one event in the whole 45 s scene (9 vehicles in view) for the rare
    // double detection or false positive next to a vehicle, no more.
    assert!(
        m.num_switches + m.num_fragmentations <= 1,
        "{} ID switches, {} fragmentations",
        m.num_switches,
        m.num_fragmentations
    );
    // (MOTA and IDF1 stay below the fused mode's: the camera footpoint of a truck or bus lies
    // 1.4-2.7 m behind its front centre, near the 2 m matching distance)
    assert!(m.mota >= 0.8, "MOTA {}", m.mota);
    assert!(m.idf1 >= 0.9, "IDF1 {}", m.idf1);
    // the test vehicle: one trajectory over the whole zone, none beside it
    let (in_zone, mut ids) = test_vehicle_cover(&scene, &cam);
    let covered = ids.len();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), 1, "test vehicle covered by tracks {ids:?}");
    assert!(
        covered * 100 >= in_zone * 95,
        "test vehicle covered at {covered} of {in_zone} grid times"
    );
}

#[test]
fn fused_mode_keeps_its_identities_on_the_merge_scene() {
    let scene = sim_site::scene("merge_short.toml");
    let fused = sim_site::run(&scene, SensorMode::Fused, FusionConfig::default());
    let m = mot(&scene, &fused);
    eprintln!(
        "fused: {} trajectories, MOTA {:.3}, IDF1 {:.3}, {} ID switches, {} fragmentations",
        fused.len(),
        m.mota,
        m.idf1,
        m.num_switches,
        m.num_fragmentations
    );
    assert_eq!(m.num_switches, 0);
    assert_eq!(m.num_fragmentations, 0);
    assert!(m.mota >= 0.94, "MOTA {}", m.mota);
    let (_, mut ids) = test_vehicle_cover(&scene, &fused);
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), 1, "test vehicle covered by tracks {ids:?}");
}
