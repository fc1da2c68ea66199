//! Where a map's driving lanes cross a line across the road: the lane borders and traffic
//! directions behind highD's `upperLaneMarkings` / `lowerLaneMarkings`.

use trajx_geometry::Pose2;

use crate::{LaneType, Map};

/// Half width of the band around the crossing line in which vehicles tell a lane's traffic
/// direction, metres.
pub const DIRECTION_BAND_M: f64 = 10.0;

/// `y` of a polyline where it crosses `x = x_m`, with the sign of its direction along `x` there.
fn crossing(points: &[[f64; 2]], x_m: f64) -> Option<(f64, f64)> {
    points.windows(2).find_map(|w| {
        let (a, b) = (w[0], w[1]);
        let (lo, hi) = if a[0] <= b[0] {
            (a[0], b[0])
        } else {
            (b[0], a[0])
        };
        if x_m < lo || x_m > hi || (b[0] - a[0]).abs() < 1e-9 {
            return None;
        }
        let f = (x_m - a[0]) / (b[0] - a[0]);
        Some((a[1] + f * (b[1] - a[1]), (b[0] - a[0]).signum()))
    })
}

/// The driving lanes of `map` where they cross `x = x_m` of the Setup frame: per lane its
/// traffic direction (`+1` along Setup `x`, `-1` against) and its two borders' `y`, metres.
/// The direction is the sign of the summed `vx` of the `samples` (Setup position, `vx` in m/s)
/// inside the lane within [`DIRECTION_BAND_M`] of the line (maps disagree on which side drives
/// which way), else OpenDRIVE's right-hand convention (right lanes along `+s`, left lanes along
/// `-s`).
#[must_use]
pub fn lanes_across(
    map: &Map,
    map_from_setup: &Pose2,
    x_m: f64,
    samples: &[([f64; 2], f64)],
) -> Vec<(f64, [f64; 2])> {
    let near: Vec<&([f64; 2], f64)> = samples
        .iter()
        .filter(|(p, _)| (p[0] - x_m).abs() <= DIRECTION_BAND_M)
        .collect();
    let setup_from_map = map_from_setup.inverse();
    let mut lanes = Vec::new();
    for lane in crate::render::lane_polygons(map, 1.0) {
        if lane.lane_type != LaneType::Driving {
            continue;
        }
        let n = lane.points_m.len() / 2;
        let to_setup = |p: &[f64; 2]| setup_from_map.transform_point(*p);
        let outer: Vec<[f64; 2]> = lane.points_m[..n].iter().map(to_setup).collect();
        let inner: Vec<[f64; 2]> = lane.points_m[n..].iter().rev().map(to_setup).collect();
        if let (Some((yo, dir)), Some((yi, _))) = (crossing(&outer, x_m), crossing(&inner, x_m)) {
            let (lo, hi) = (yo.min(yi), yo.max(yi));
            let vx: f64 = near
                .iter()
                .filter(|(p, _)| p[1] >= lo && p[1] <= hi)
                .map(|(_, vx)| vx)
                .sum();
            let traffic = if vx != 0.0 {
                vx.signum()
            } else if lane.lane_id < 0 {
                dir
            } else {
                -dir
            };
            lanes.push((traffic, [yo, yi]));
        }
    }
    lanes
}
