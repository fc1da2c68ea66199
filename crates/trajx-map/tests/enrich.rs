//! Trajectory enrichment on the real maps.

use trajx_core::support::shared_data;
use trajx_core::{
    ObjectClass, SampleKind, Sensors, Timestamp, TrackId, Trajectory, TrajectoryFrame,
    TrajectoryPoint,
};
use trajx_geometry::Pose2;
use trajx_map::{Direction, LaneEventKind, LaneType, Map, enrich};

fn load(name: &str) -> Map {
    let p = shared_data(&format!("opendrive/{name}"))
        .expect("the shared OpenDRIVE maps must be present");
    Map::from_file(p).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn point(t_s: f64, p: [f64; 2], heading_rad: f64) -> TrajectoryPoint {
    TrajectoryPoint {
        t: Timestamp::from_secs_f64(t_s),
        position_m: p,
        velocity_mps: [0.0, 0.0],
        heading_rad,
        covariance: [[0.0; 4]; 4],
        kind: SampleKind::Measured,
        sensors: Sensors::RADAR,
        lane: Some(trajx_core::LaneInfo {
            road_id: "stale".into(),
            lane_id: 99,
            s_m: 0.0,
            t_m: 0.0,
            heading_rel_rad: 0.0,
        }),
    }
}

/// A vehicle drives down road 0 of highway_exit.xodr in lane -1, changes into lane -2, and the
/// track starts and ends off the road; the trajectory is in a Setup frame rotated and shifted
/// against the map.
#[test]
fn lane_change_and_off_map_samples_on_highway_exit() {
    let map = load("highway_exit.xodr");
    let ri = map
        .roads()
        .iter()
        .position(|r| r.id == "0")
        .expect("road 0");
    let road = &map.roads()[ri];
    let map_from_setup = Pose2::new(-35.0, 12.5, 0.7);
    let setup_from_map = map_from_setup.inverse();
    let mut pts = Vec::new();
    let mut truth = Vec::new();
    // off the map, far to the side
    let far = road.point_at(5.0, 80.0);
    pts.push(point(0.0, setup_from_map.transform_point(far), 0.0));
    truth.push(None);
    for i in 0..60 {
        let s = 10.0 + f64::from(i) * 1.0;
        let t1 = road.lane_center_t(s, -1).expect("lane -1");
        let t2 = road.lane_center_t(s, -2).expect("lane -2");
        // move over between samples 25 and 35
        let w = (f64::from(i) - 25.3).clamp(0.0, 10.0) / 10.0; // never exactly on the line
        let t = t1 + w * (t2 - t1);
        let p = road.point_at(s, t);
        let h = road.reference_pose(s).hdg_rad + 0.02;
        let hit = road.lane_at(s, t).expect("on a lane");
        pts.push(point(
            0.1 * f64::from(i + 1),
            setup_from_map.transform_point(p),
            setup_from_map.transform_heading(h),
        ));
        truth.push(Some((s, t, hit.lane_id)));
    }
    let mut tr = Trajectory {
        track_id: TrackId(7),
        class: ObjectClass::Car,
        class_votes: trajx_core::ClassVotes::default(),
        length_m: None,
        width_m: None,
        height_m: None,
        frame: TrajectoryFrame::Setup,
        points: pts,
    };
    let res = enrich(&map, &mut tr, &map_from_setup);
    assert_eq!(res.off_map, vec![0]);
    assert!(
        tr.points[0].lane.is_none(),
        "stale lane info must be cleared"
    );
    for (i, (pt, tru)) in tr.points.iter().zip(&truth).enumerate() {
        let Some((s, t, lane)) = tru else { continue };
        let li = pt
            .lane
            .as_ref()
            .unwrap_or_else(|| panic!("sample {i} off the map"));
        assert_eq!(li.road_id, "0");
        assert_eq!(li.lane_id, *lane, "sample {i}");
        assert!(
            (li.s_m - s).abs() < 1e-6 && (li.t_m - t).abs() < 1e-6,
            "sample {i}: {li:?}"
        );
        // driving along the lane with a 0.02 rad yaw (less where the lane line bends)
        assert!(li.heading_rel_rad.abs() < 0.2, "sample {i}: {li:?}");
    }
    let changes: Vec<_> = res.lane_changes().collect();
    assert_eq!(changes.len(), 1, "{:?}", res.events);
    let ev = changes[0];
    assert_eq!((ev.from.lane_id, ev.to.lane_id), (-1, -2));
    assert_eq!(
        ev.kind,
        LaneEventKind::LaneChange {
            direction: Direction::Right
        }
    );
    // the first sample whose true lane is -2
    let first = truth
        .iter()
        .position(|t| t.is_some_and(|(_, _, l)| l == -2))
        .expect("reaches lane -2");
    assert_eq!(ev.index, first);
    assert_eq!(ev.t, tr.points[first].t);
}

/// Driving off the end of one Town04 road onto its successor is a road transition, not a lane
/// change.
#[test]
fn road_transition_on_town04() {
    let map = load("Town04.xodr");
    let roads = map.roads();
    // a non-junction road whose successor is another road, entered at its start
    let (a, b) = roads
        .iter()
        .enumerate()
        .find_map(|(i, r)| {
            let l = r.successor.as_ref()?;
            if r.length_m < 30.0 || l.element_type != trajx_map::model::ElementType::Road {
                return None;
            }
            if l.contact_point != Some(trajx_map::model::ContactPoint::Start) {
                return None;
            }
            let j = roads.iter().position(|o| o.id == l.element_id)?;
            (roads[j].length_m > 30.0 && roads[j].lane_center_t(1.0, -1).is_some())
                .then_some((i, j))
        })
        .expect("Town04 has road-to-road links");
    let (ra, rb) = (&roads[a], &roads[b]);
    let mut pts = Vec::new();
    for i in 0..20 {
        let s = ra.length_m - 20.0 + f64::from(i);
        let t = ra.lane_center_t(s, -1).expect("lane -1");
        pts.push(point(
            0.1 * f64::from(i),
            ra.point_at(s, t),
            ra.reference_pose(s).hdg_rad,
        ));
    }
    for i in 0..20 {
        let s = 0.5 + f64::from(i);
        let t = rb.lane_center_t(s, -1).expect("lane -1");
        pts.push(point(
            2.0 + 0.1 * f64::from(i),
            rb.point_at(s, t),
            rb.reference_pose(s).hdg_rad,
        ));
    }
    let mut tr = Trajectory {
        track_id: TrackId(1),
        class: ObjectClass::Car,
        class_votes: trajx_core::ClassVotes::default(),
        length_m: None,
        width_m: None,
        height_m: None,
        frame: TrajectoryFrame::Map,
        points: pts,
    };
    let res = enrich(&map, &mut tr, &Pose2::IDENTITY);
    assert!(res.off_map.is_empty(), "{:?}", res.off_map);
    assert_eq!(res.lane_changes().count(), 0, "{:?}", res.events);
    let tr_ev: Vec<_> = res
        .events
        .iter()
        .filter(|e| e.kind == LaneEventKind::RoadTransition)
        .collect();
    assert_eq!(tr_ev.len(), 1, "{:?}", res.events);
    assert_eq!(
        (tr_ev[0].from.road_id.as_str(), tr_ev[0].to.road_id.as_str()),
        (ra.id.as_str(), rb.id.as_str())
    );
    assert_eq!(tr_ev[0].index, 20);
}

/// Where connecting roads of a Town04 junction overlap, the vehicle's heading picks the one it
/// drives along.
#[test]
fn heading_picks_the_connecting_road_in_town04_junctions() {
    let map = load("Town04.xodr");
    let mut found = Vec::new();
    let mut checked = 0;
    for (ri, road) in map.roads().iter().enumerate() {
        if road.junction.is_none() {
            continue;
        }
        for k in 1..10 {
            let s = road.length_m * f64::from(k) / 10.0;
            let Some(t) = road.lane_center_t(s, -1) else {
                continue;
            };
            let p = road.point_at(s, t);
            map.locate_all(p, &mut found);
            let Some(mine) = found.iter().find(|l| l.road == ri).copied() else {
                continue;
            };
            // another road's drivable lane here, well inside it (within 90 % of its half width),
            // whose travel direction differs by more than 0.5 rad: with the default weight of
            // 2 per radian the heading must outweigh the lateral offsets
            let Some(other) = found
                .iter()
                .find(|l| {
                    l.road != ri
                        && trajx_map_wrap(l.lane_heading_rad - mine.lane_heading_rad).abs() > 0.5
                        && map.lane_type(l).is_some_and(LaneType::is_drivable)
                        && l.offset_from_center_m.abs() < 0.45 * l.lane_width_m
                })
                .copied()
            else {
                continue;
            };
            let a = map
                .locate_with_heading(p, Some(mine.lane_heading_rad))
                .expect("on the map");
            let b = map
                .locate_with_heading(p, Some(other.lane_heading_rad))
                .expect("on the map");
            assert_eq!(
                a.road, ri,
                "road {} s={s}: heading along it picks it",
                road.id
            );
            // the other heading picks a road driven that way (several may overlap here)
            assert_ne!(
                b.road,
                ri,
                "road {} s={s}: the other heading must not pick it: {:?}",
                road.id,
                found
                    .iter()
                    .map(|l| (
                        map.road_id(l),
                        l.lane_id,
                        l.lane_heading_rad,
                        l.offset_from_center_m,
                        l.lane_width_m,
                        map.lane_type(l).cloned()
                    ))
                    .collect::<Vec<_>>()
            );
            assert!(
                trajx_map_wrap(b.lane_heading_rad - other.lane_heading_rad).abs() < 0.5,
                "road {} s={s}: picked road {} heading {} for heading {}",
                road.id,
                map.road_id(&b),
                b.lane_heading_rad,
                other.lane_heading_rad
            );
            checked += 1;
        }
    }
    eprintln!("{checked} overlapping junction samples checked");
    assert!(checked >= 20, "only {checked} overlapping junction samples");
}

fn trajx_map_wrap(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    (a + PI).rem_euclid(TAU) - PI
}
