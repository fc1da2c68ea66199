//! The road from an OpenDRIVE map (`fixtures/scenarios/merge_xodr.toml` on esmini's
//! `highway_merge.xodr`): vehicles drive on the map's lane centre lines as trajx-map locates
//! them, ramp vehicles merge into the through lanes, and a seed fixes every byte.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};

use trajx_geometry::Pose2;
use trajx_map::{LaneType, Map};
use trajx_sim::road::Road;
use trajx_sim::{LaneRef, Scenario, SimError, Simulation, VehicleTruth};

fn scene() -> Scenario {
    let p = trajx_core::support::fixture("scenarios/merge_xodr.toml");
    Scenario::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn map_of(s: &Scenario) -> Map {
    let od = s.road.opendrive.as_ref().expect("an OpenDRIVE scenario");
    Map::from_file(&od.path).unwrap_or_else(|e| panic!("{}: {e}", od.path.display()))
}

fn run(s: &Scenario) -> (Vec<VehicleTruth>, Road, u64) {
    let mut sim = Simulation::new(s).unwrap();
    let mut h = DefaultHasher::new();
    for ev in sim.by_ref() {
        serde_json::to_vec(&ev).unwrap().hash(&mut h);
    }
    serde_json::to_vec(sim.ground_truth()).unwrap().hash(&mut h);
    serde_json::to_vec(sim.site()).unwrap().hash(&mut h);
    (sim.ground_truth().to_vec(), sim.road().clone(), h.finish())
}

/// The copy in fixtures/ is the file in ../shared/data (MPL-2.0, copied unmodified).
#[test]
fn the_fixture_map_is_the_shared_one() {
    let shared = trajx_core::support::shared_data("opendrive/highway_merge.xodr")
        .expect("../shared/data/opendrive/highway_merge.xodr");
    let ours = trajx_core::support::fixture("sim/highway_merge.xodr");
    assert_eq!(std::fs::read(shared).unwrap(), std::fs::read(ours).unwrap());
}

#[test]
fn vehicles_drive_on_the_maps_lane_centre_lines() {
    let s = scene();
    let od = s.road.opendrive.clone().unwrap();
    let map = map_of(&s);
    let (truth, road, _) = run(&s);
    assert!(road.is_map());
    let map_from_setup = road.map_from_setup().unwrap();
    let pose = &od.setup_in_map;
    assert_eq!(
        map_from_setup,
        Pose2::new(pose.x_m, pose.y_m, pose.yaw_deg.to_radians())
    );
    let chains: Vec<Vec<LaneRef>> = od
        .through_lanes
        .iter()
        .cloned()
        .chain(std::iter::once(od.accel_lane.clone()))
        .collect();
    let change_ns = (s.traffic.mobil.lane_change_secs * 1e9) as i64 + 20_000_000;
    let (mut steady, mut on_road, mut max_off, mut max_dh) = (0usize, 0usize, 0.0f64, 0.0f64);
    for v in &truth {
        let switches: Vec<i64> = v
            .samples
            .windows(2)
            .filter(|w| w[0].lane != w[1].lane)
            .map(|w| w[1].t.as_nanos())
            .collect();
        for p in v.samples.iter().step_by(5) {
            // the map ends at Setup x = 0: vehicles leave over their own length beyond it
            if p.position_m[0] < 0.5 {
                continue;
            }
            let q = map_from_setup.transform_point(p.position_m);
            let heading = map_from_setup.transform_heading(p.heading_rad);
            let loc = map
                .locate_with_heading(q, Some(heading))
                .unwrap_or_else(|| {
                    panic!("vehicle {} off the map at {:?} (Setup)", v.id, p.position_m)
                });
            assert_eq!(
                map.lane_type(&loc),
                Some(&LaneType::Driving),
                "vehicle {}",
                v.id
            );
            on_road += 1;
            let t = p.t.as_nanos();
            if switches.iter().any(|&ts| t >= ts && t - ts < change_ns) {
                continue; // changing lanes: between two centre lines
            }
            steady += 1;
            // the map lane is one of the simulator lane's chain
            let key = LaneRef {
                road: map.road_id(&loc).to_owned(),
                lane: loc.lane_id,
            };
            assert!(
                chains[usize::from(p.lane)].contains(&key),
                "vehicle {} in lane {} located in road {} lane {} at {:?}",
                v.id,
                p.lane,
                key.road,
                key.lane,
                p.position_m
            );
            max_off = max_off.max(loc.offset_from_center_m.abs());
            if v.samples.len() > 1 && p.velocity_mps[0].hypot(p.velocity_mps[1]) > 1.0 {
                let dh = trajx_geometry::wrap_angle(heading - loc.lane_heading_rad).abs();
                max_dh = max_dh.max(dh);
            }
        }
    }
    assert!(steady > 1000, "{steady} samples off lane changes");
    assert!(on_road >= steady);
    // centre lines are 0.5 m polylines of the map's curves: millimetres off the true centre
    assert!(
        max_off < 0.02,
        "largest offset from the lane centre {max_off} m"
    );
    assert!(
        max_dh < 0.02,
        "largest heading error against the lane {max_dh} rad"
    );
}

#[test]
fn speed_over_ground_is_the_drivers_speed_on_curved_and_slanted_lanes() {
    // Positions differentiated over 0.02 s agree with the reported velocity: the metric converts
    // the lane's own length into `s` (on the ramp 1.24 m of lane per metre of `s`; forgetting it
    // would put the finite differences 20 % above the speed).
    let mut s = scene();
    s.duration_secs = 30.0;
    let (truth, _, _) = run(&s);
    let mut errs = Vec::new();
    for v in &truth {
        for w in v.samples.windows(3).step_by(7) {
            let (a, b) = (&w[0], &w[2]);
            if a.lane != b.lane || b.position_m[0] < 1.0 {
                continue;
            }
            let dt = (b.t.as_nanos() - a.t.as_nanos()) as f64 * 1e-9;
            let fd =
                (b.position_m[0] - a.position_m[0]).hypot(b.position_m[1] - a.position_m[1]) / dt;
            let m = &w[1];
            let sp = m.velocity_mps[0].hypot(m.velocity_mps[1]);
            errs.push((fd - sp).abs());
        }
    }
    assert!(errs.len() > 500, "{}", errs.len());
    errs.sort_by(f64::total_cmp);
    let p99 = errs[errs.len() * 99 / 100];
    let worst = errs[errs.len() - 1];
    assert!(
        p99 < 0.02,
        "99 % of finite-difference speeds within {p99} m/s"
    );
    // Where road 2 starts, the map's curvature jumps from 0.02 /m to 0 (the junction's
    // clothoid ends at 50 m radius), so the metric of the lanes beside the reference jumps by
    // up to 12 %; a 10 ms step that straddles the jump is off by a fraction of that.
    assert!(
        worst < 0.2,
        "finite-difference speed differs by up to {worst} m/s"
    );
}

#[test]
fn ramp_vehicles_merge_into_the_through_lanes_and_nobody_collides() {
    let mut s = scene();
    s.duration_secs = 120.0;
    let (truth, road, _) = run(&s);
    assert_eq!(road.main_lanes(), 2);
    let acc = road.accel_lane();
    // the acceleration lane is road 2's lane -3: from the junction's end to the map's end
    assert!(
        (road.accel_start_s() - 130.0).abs() < 3.0,
        "{}",
        road.accel_start_s()
    );
    assert!(road.accel_end_s() > 225.0, "{}", road.accel_end_s());
    let (mut merges, mut ramp) = (0, 0);
    for v in &truth {
        if v.samples[0].lane != acc {
            continue;
        }
        ramp += 1;
        let left = v.samples.iter().position(|p| p.lane != acc);
        if let Some(i) = left {
            merges += 1;
            assert_eq!(
                v.samples[i].lane,
                acc - 1,
                "a merge goes to the adjacent lane"
            );
            // it merges from the acceleration lane, not from the ramp upstream of it
            let x = v.samples[i].position_m[0];
            assert!(
                x <= road.x_of_s(road.accel_start_s()) + 1.0,
                "vehicle {} merged at x {x}",
                v.id
            );
        }
    }
    assert!(ramp >= 5, "{ramp} ramp vehicles");
    // the scripted highway entry merges in the camera's view (35-135 m)
    let tv = truth.iter().find(|v| v.test_run == Some(0)).unwrap();
    let i = tv.samples.iter().position(|p| p.lane != acc).unwrap();
    let x = tv.samples[i].position_m[0];
    assert!(
        (35.0..135.0).contains(&x),
        "the test vehicle merged at x {x}"
    );
    // most ramp drivers merge in the map (the rest drive on in the lane, which the map
    // continues to its end and the scenario 100 m beyond: they merge behind the sensors)
    assert!(
        merges >= 4 && 2 * merges >= ramp,
        "{merges} merges of {ramp} ramp vehicles"
    );
    // no overlaps in a lane: along-road gaps between vehicles sharing a lane at one time
    let mut by_t: std::collections::BTreeMap<i64, Vec<(u8, [f64; 2], f64)>> = Default::default();
    for v in &truth {
        for p in v.samples.iter().step_by(10) {
            by_t.entry(p.t.as_nanos())
                .or_default()
                .push((p.lane, p.position_m, v.length_m));
        }
    }
    for vs in by_t.values() {
        for (i, a) in vs.iter().enumerate() {
            for b in &vs[i + 1..] {
                if a.0 == b.0 {
                    let d = (a.1[0] - b.1[0]).hypot(a.1[1] - b.1[1]);
                    assert!(
                        d > 0.5 * a.2.min(b.2),
                        "vehicles {d} m apart in lane {}",
                        a.0
                    );
                }
            }
        }
    }
}

#[test]
fn same_seed_same_bytes_different_seed_different_traffic() {
    let mut s = scene();
    s.duration_secs = 20.0;
    let (ta, _, a) = run(&s);
    let (_, _, b) = run(&s);
    assert_eq!(a, b);
    s.seed += 1;
    let (tc, _, c) = run(&s);
    assert_ne!(a, c);
    let pos = |t: &[VehicleTruth]| -> Vec<u64> {
        t.iter()
            .map(|v| v.samples[v.samples.len() / 2].position_m[0].to_bits())
            .collect()
    };
    assert_ne!(
        pos(&ta),
        pos(&tc),
        "a different seed gives different traffic"
    );
}

#[test]
fn broken_lane_descriptions_are_errors_with_evidence() {
    let base = scene();
    let mut s = base.clone();
    s.road.opendrive.as_mut().unwrap().accel_lane[1].road = "99".into();
    match Simulation::new(&s) {
        Err(SimError::Map { detail, .. }) => assert!(detail.contains("\"99\""), "{detail}"),
        other => panic!("{other:?}"),
    }
    // a chain that skips the junction does not continue
    let mut s = base.clone();
    s.road.opendrive.as_mut().unwrap().through_lanes[0].remove(1);
    match Simulation::new(&s) {
        Err(SimError::Map { detail, .. }) => {
            assert!(detail.contains("does not continue"), "{detail}");
        }
        other => panic!("{other:?}"),
    }
    // lanes right to left
    let mut s = base.clone();
    s.road.opendrive.as_mut().unwrap().through_lanes.swap(0, 1);
    match Simulation::new(&s) {
        Err(SimError::Map { detail, .. }) => assert!(detail.contains("not ordered"), "{detail}"),
        other => panic!("{other:?}"),
    }
    // a missing file names itself
    let mut s = base;
    s.road.opendrive.as_mut().unwrap().path = "/nonexistent/road.xodr".into();
    match Simulation::new(&s) {
        Err(SimError::Map { path, .. }) => {
            assert_eq!(path, std::path::Path::new("/nonexistent/road.xodr"));
        }
        other => panic!("{other:?}"),
    }
    // source = "opendrive" without the table
    let text = "[road]\nsource = \"opendrive\"\n";
    assert!(matches!(
        Scenario::from_toml_str(text),
        Err(SimError::InvalidScenario {
            field: "road.opendrive",
            ..
        })
    ));
}

#[test]
fn the_site_survey_lies_on_the_maps_lane_lines() {
    let s = scene();
    let map = map_of(&s);
    let sim = Simulation::new(&s).unwrap();
    let site = sim.site();
    let pose = site
        .map_from_setup
        .expect("map_from_setup in the site description");
    let map_from_setup = Pose2::new(pose[0], pose[1], pose[2]);
    assert!(
        site.homography_points.len() >= 20,
        "{}",
        site.homography_points.len()
    );
    for p in &site.homography_points {
        // the outer edges are the map's edges: look 0.2 m inside (towards Setup y = 0, across
        // road 2, which runs along Setup x)
        let inside = [p.road_m[0], p.road_m[1] - 0.2 * p.road_m[1].signum()];
        let q = map_from_setup.transform_point(p.road_m);
        let loc = map
            .locate(q)
            .or_else(|| map.locate(map_from_setup.transform_point(inside)))
            .unwrap_or_else(|| panic!("{:?} off the map", p.road_m));
        let q = map_from_setup.transform_point(p.road_m);
        let loc = trajx_map::Location {
            offset_from_center_m: {
                let road = &map.roads()[loc.road];
                let t_c = road.lane_center_t(loc.s_m, loc.lane_id).unwrap();
                let pose = road.reference_pose(loc.s_m);
                let (sh, ch) = pose.hdg_rad.sin_cos();
                // lateral coordinate of q in the road's frame
                let t_q = -(q[0] - pose.x_m) * sh + (q[1] - pose.y_m) * ch;
                t_q - t_c
            },
            ..loc
        };
        // on a lane boundary: half a lane width from the centre (survey noise 2 cm)
        let off = loc.offset_from_center_m.abs() - 0.5 * loc.lane_width_m;
        assert!(off.abs() < 0.1, "{:?}: {off} m from a lane line", p.road_m);
    }
}
