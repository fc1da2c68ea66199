//! CLEAR-MOT of the three sensor modes on a shipped scenario, scored as `trajx-rs demo` scores
//! it (road points 35-135 m, 10 Hz grid, pairs within 2 m), through the pipeline as the demo
//! configures it (typed radar frames instead of decoded ARS548 datagrams).
//!
//! With `MOT_GHOSTS` set, trajectories with points farther than 2 m from every vehicle are
//! listed.
//!
//! ```text
//! cargo run --release -p trajx-pipeline --example mot_modes -- [scenario.toml] [max_heading_std_rad] [unknown_heading_std_rad]
//! ```

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

#[path = "../tests/support/sim_site.rs"]
mod sim_site;

use trajx_core::{Timestamp, Trajectory};
use trajx_eval::mot::{Matching, MotSequence, evaluate};
use trajx_pipeline::FootpointPolicy;
use trajx_track::{FusionConfig, SensorMode};

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args
        .next()
        .unwrap_or_else(|| "paper_experiment.toml".to_owned());
    let mut policy = FootpointPolicy::default();
    if let Some(s) = args.next() {
        policy.max_heading_std_rad = s.parse().expect("a number");
    }
    if let Some(s) = args.next() {
        policy.unknown_heading_std_rad = s.parse().expect("a number");
    }
    let ghosts = std::env::var_os("MOT_GHOSTS").is_some();
    let scene = sim_site::scene(&name);
    let n = (scene.duration_secs * 10.0).floor() as u64;
    let times: Vec<Timestamp> = (0..=n)
        .map(|k| scene.start.add_secs(k as f64 / 10.0))
        .collect();
    let truth: Vec<Trajectory> = scene
        .truth
        .iter()
        .map(|v| sim_site::clip(&v.to_trajectory()))
        .collect();
    let gt = MotSequence::from_trajectories(&truth, &times);
    println!(
        "| mode | trajectories | MOTA | IDF1 | ID switches | fragmentations | FP | misses | mostly tracked |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for mode in [
        SensorMode::Fused,
        SensorMode::CameraOnly,
        SensorMode::RadarOnly,
    ] {
        let trs = sim_site::run_with(&scene, mode, FusionConfig::default(), |p| {
            p.with_footpoint_policy(policy)
                .expect("a valid footpoint policy")
        });
        let hyp: Vec<Trajectory> = trs.iter().map(sim_site::clip).collect();
        if ghosts {
            print_ghosts(mode, &hyp, &truth, &times);
            print_duplicates(mode, &hyp, &truth, &times);
        }
        let m = evaluate(
            &gt,
            &MotSequence::from_trajectories(&hyp, &times),
            Matching::Distance {
                max_distance_m: 2.0,
            },
        )
        .unwrap();
        println!(
            "| {mode:?} | {} | {:.3} | {:.3} | {} | {} | {} | {} | {}/{} |",
            trs.len(),
            m.mota,
            m.idf1,
            m.num_switches,
            m.num_fragmentations,
            m.num_false_positives,
            m.num_misses,
            m.mostly_tracked,
            m.num_unique_objects
        );
    }
}

/// Pairs of trajectories within 2 m of the same vehicle at the same grid time (duplicates).
fn print_duplicates(
    mode: SensorMode,
    hyp: &[Trajectory],
    truth: &[Trajectory],
    times: &[Timestamp],
) {
    let mut pairs: std::collections::BTreeMap<(u64, u64, u64), (usize, f64, f64)> =
        std::collections::BTreeMap::new();
    for &t in times {
        for g in truth {
            let Some(p) = g.interpolate(t) else { continue };
            let near: Vec<&Trajectory> = hyp
                .iter()
                .filter(|h| {
                    h.interpolate(t).is_some_and(|q| {
                        (p.position_m[0] - q.position_m[0]).hypot(p.position_m[1] - q.position_m[1])
                            <= 2.0
                    })
                })
                .collect();
            for i in 0..near.len() {
                for j in i + 1..near.len() {
                    let e = pairs
                        .entry((g.track_id.0, near[i].track_id.0, near[j].track_id.0))
                        .or_insert((0, p.position_m[0], 0.0));
                    e.0 += 1;
                    e.2 = p.position_m[0];
                }
            }
        }
    }
    for ((g, a, b), (n, x0, x1)) in pairs {
        let sensors = |id: u64| {
            hyp.iter().find(|h| h.track_id.0 == id).map_or((0, 0), |h| {
                (
                    h.points.iter().filter(|p| p.sensors.camera).count(),
                    h.points.iter().filter(|p| p.sensors.radar).count(),
                )
            })
        };
        println!(
            "  {mode:?} duplicate: vehicle {g} tracks {a} {:?} and {b} {:?} (camera, radar samples) at {n} grid times, x {x0:.0} -> {x1:.0} m",
            sensors(a),
            sensors(b)
        );
    }
}

/// Trajectories with grid points farther than 2 m from every vehicle (false positives of the
/// MOT score): how many such points, the sensors of the trajectory, where they lie.
fn print_ghosts(mode: SensorMode, hyp: &[Trajectory], truth: &[Trajectory], times: &[Timestamp]) {
    for tr in hyp {
        let (mut far, mut n) = (0, 0);
        let mut where_m = Vec::new();
        for &t in times {
            let Some(q) = tr.interpolate(t) else { continue };
            n += 1;
            let near = truth
                .iter()
                .filter_map(|g| g.interpolate(t).map(|p| (g, p)))
                .map(|(g, p)| {
                    let d = [
                        p.position_m[0] - q.position_m[0],
                        p.position_m[1] - q.position_m[1],
                    ];
                    (d[0].hypot(d[1]), d, g.track_id, g.class)
                })
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((d, dxy, id, class)) = near
                && d > 2.0
            {
                far += 1;
                where_m.push((q.position_m[0], q.position_m[1], d, dxy, id, class));
            }
        }
        if far > 0 {
            let cam = tr.points.iter().filter(|p| p.sensors.camera).count();
            let radar = tr.points.iter().filter(|p| p.sensors.radar).count();
            let (x0, y0, d0, dxy, id, class) = where_m[0];
            println!(
                "  {mode:?} {}: {far}/{n} grid points > 2 m from every vehicle; {} samples ({cam} camera, {radar} radar); first at ({x0:.1}, {y0:.2}) m, {d0:.1} m off (nearest vehicle {id} {class:?}, ahead by ({:.1}, {:.1}) m)",
                tr.track_id,
                tr.points.len(),
                dxy[0],
                dxy[1]
            );
        }
    }
}
