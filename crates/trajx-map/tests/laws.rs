//! Geometry laws on every road of the shipped maps: the reference line is continuous and its
//! heading is the direction of its derivative; `(s, t) -> point -> (s, t)` round-trips.

use std::sync::OnceLock;

use proptest::prelude::*;
use trajx_core::support::shared_data;
use trajx_map::{Map, Road, Side};

const MAPS: [&str; 9] = [
    "Ex_Simple-LaneOffset.xodr",
    "Town04.xodr",
    "curves.xodr",
    "e6mini.xodr",
    "four_lanes_with_offset.xodr",
    "highway_example_with_merge_and_split.xodr",
    "highway_exit.xodr",
    "highway_merge.xodr",
    "straight_500m.xodr",
];

fn maps() -> &'static Vec<Map> {
    static MAPS_CELL: OnceLock<Vec<Map>> = OnceLock::new();
    MAPS_CELL.get_or_init(|| {
        MAPS.iter()
            .map(|n| {
                let p = shared_data(&format!("opendrive/{n}"))
                    .expect("the shared OpenDRIVE maps must be present");
                Map::from_file(p).unwrap_or_else(|e| panic!("{n}: {e}"))
            })
            .collect()
    })
}

fn wrap(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    (a + PI).rem_euclid(TAU) - PI
}

/// Continuity and heading-derivative law at `s` on `road`.
fn check_reference_line(road: &Road, s: f64) -> Result<(), String> {
    let h = 1e-4;
    let (a, b) = ((s - h).max(0.0), (s + h).min(road.length_m));
    if b - a < 1e-6 {
        return Ok(());
    }
    let pa = road.reference_pose(a);
    let pb = road.reference_pose(b);
    let d = (pb.x_m - pa.x_m).hypot(pb.y_m - pa.y_m);
    // A joint inside [a, b] may hold a gap of the file's own rounding (up to ~2 mm in
    // Town04, see the geometry-chain test in maps.rs): there only continuity to 5 mm is checked.
    if road.plan_view.iter().any(|g| g.s_m > a && g.s_m < b) {
        if d > (b - a) + 5e-3 {
            return Err(format!(
                "road {} s={s}: jumped {d} m over ds={}",
                road.id,
                b - a
            ));
        }
        return Ok(());
    }
    // continuous and at unit speed (the parameter is the arc length)
    if (d - (b - a)).abs() > 1e-7 {
        return Err(format!(
            "road {} s={s}: moved {d} m over ds={}",
            road.id,
            b - a
        ));
    }
    let chord_hdg = (pb.y_m - pa.y_m).atan2(pb.x_m - pa.x_m);
    let mid = road.reference_pose(0.5 * (a + b));
    let dh = wrap(chord_hdg - mid.hdg_rad).abs();
    if dh > 1e-6 {
        return Err(format!(
            "road {} s={s}: heading {} vs derivative direction {chord_hdg} ({dh} rad)",
            road.id, mid.hdg_rad
        ));
    }
    Ok(())
}

/// Round trip `(s, t) -> point -> (s, t)` on `road` of `map`.
fn check_round_trip(map: &Map, road_idx: usize, s: f64, frac: f64) -> Result<bool, String> {
    let road = &map.roads()[road_idx];
    let off = road.lane_offset(s).0;
    let left = off + road.side_width(s, Side::Left);
    let right = off - road.side_width(s, Side::Right);
    if left - right < 1e-3 {
        return Ok(false);
    }
    let t = right + frac * (left - right);
    let Some(hit) = road.lane_at(s, t) else {
        return Err(format!(
            "road {} s={s} t={t}: inside [{right}, {left}] but no lane",
            road.id
        ));
    };
    let p = road.point_at(s, t);
    let mut found = Vec::new();
    map.locate_all(p, &mut found);
    let Some(loc) = found.iter().find(|l| l.road == road_idx) else {
        return Err(format!(
            "road {} s={s} t={t} (lane {}): point {p:?} not found on its road (found {:?})",
            road.id,
            hit.lane_id,
            found
                .iter()
                .map(|l| (map.road_id(l), l.s_m, l.t_m))
                .collect::<Vec<_>>()
        ));
    };
    // on a shared boundary either lane is right
    let on_boundary = (t - hit.inner_t_m).abs() < 1e-6 || (t - hit.outer_t_m).abs() < 1e-6;
    if (loc.s_m - s).abs() > 1e-6
        || (loc.t_m - t).abs() > 1e-6
        || (loc.lane_id != hit.lane_id && !on_boundary)
    {
        return Err(format!(
            "road {} (s, t, lane) = ({s}, {t}, {}) came back as ({}, {}, {})",
            road.id, hit.lane_id, loc.s_m, loc.t_m, loc.lane_id
        ));
    }
    Ok(true)
}

/// Where the foot of the perpendicular is not unique the round trip may legitimately find
/// another `s` (inside a curve tighter than the lateral offset). Such points are skipped.
fn foot_is_unique(road: &Road, s: f64, t: f64) -> bool {
    let k = road.reference_pose(s).curvature;
    k * t < 0.9
}

#[test]
fn reference_lines_are_continuous_with_derivative_headings_on_every_road() {
    let mut n = 0;
    for (mi, map) in maps().iter().enumerate() {
        for road in map.roads() {
            let steps = 50;
            for i in 0..=steps {
                let s = road.length_m * f64::from(i) / f64::from(steps);
                check_reference_line(road, s).unwrap_or_else(|e| panic!("{}: {e}", MAPS[mi]));
                n += 1;
            }
            for g in &road.plan_view {
                check_reference_line(road, g.s_m).unwrap_or_else(|e| panic!("{}: {e}", MAPS[mi]));
            }
        }
    }
    assert!(n > 10_000);
}

#[test]
fn s_t_round_trips_on_every_road() {
    let mut checked = 0;
    for (mi, map) in maps().iter().enumerate() {
        for (ri, road) in map.roads().iter().enumerate() {
            let mut road_checked = 0;
            for i in 0..=20 {
                // stay off the very ends, where a neighbouring road's foot may win
                let s = road.length_m * (0.01 + 0.98 * f64::from(i) / 20.0);
                for frac in [0.03, 0.2, 0.37, 0.5, 0.63, 0.8, 0.97] {
                    let off = road.lane_offset(s).0;
                    let left = off + road.side_width(s, Side::Left);
                    let right = off - road.side_width(s, Side::Right);
                    let t = right + frac * (left - right);
                    if !foot_is_unique(road, s, t) {
                        continue;
                    }
                    if check_round_trip(map, ri, s, frac)
                        .unwrap_or_else(|e| panic!("{}: {e}", MAPS[mi]))
                    {
                        road_checked += 1;
                    }
                }
            }
            assert!(
                road_checked > 0 || road.length_m < 1e-3,
                "{} road {}: nothing checked",
                MAPS[mi],
                road.id
            );
            checked += road_checked;
        }
    }
    assert!(checked > 30_000, "{checked}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn reference_line_law_holds_anywhere(m in 0..MAPS.len(), r in 0.0..1.0f64, u in 0.0..1.0f64) {
        let map = &maps()[m];
        let ri = ((r * map.roads().len() as f64) as usize).min(map.roads().len() - 1);
        let road = &map.roads()[ri];
        let res = check_reference_line(road, u * road.length_m);
        prop_assert!(res.is_ok(), "{}: {:?}", MAPS[m], res);
    }

    #[test]
    fn round_trip_holds_anywhere(m in 0..MAPS.len(), r in 0.0..1.0f64, u in 0.005..0.995f64, frac in 0.001..0.999f64) {
        let map = &maps()[m];
        let ri = ((r * map.roads().len() as f64) as usize).min(map.roads().len() - 1);
        let road = &map.roads()[ri];
        let s = u * road.length_m;
        let off = road.lane_offset(s).0;
        let t = off - road.side_width(s, Side::Right)
            + frac * (road.side_width(s, Side::Left) + road.side_width(s, Side::Right));
        prop_assume!(foot_is_unique(road, s, t));
        let res = check_round_trip(map, ri, s, frac);
        prop_assert!(res.is_ok(), "{}: {:?}", MAPS[m], res);
    }
}
