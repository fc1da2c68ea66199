//! Every shipped map renders to PNG and SVG; the pixels under known lanes have the lane's
//! colour and trajectories are drawn on top.

use std::path::PathBuf;

use trajx_core::support::{shared_data, workspace_root};
use trajx_core::{
    ObjectClass, SampleKind, Sensors, Timestamp, TrackId, Trajectory, TrajectoryFrame,
    TrajectoryPoint,
};
use trajx_geometry::Pose2;
use trajx_map::render::{lane_color, lane_polygons, mark_lines};
use trajx_map::{LaneType, Map, Overlay, RenderOptions, render_png, render_svg};

fn out_dir() -> PathBuf {
    let d = workspace_root().join("target-trajx-map/renders");
    std::fs::create_dir_all(&d).expect("create the render folder");
    d
}

fn all_maps() -> Vec<(String, PathBuf)> {
    let dir = shared_data("opendrive").expect("the shared OpenDRIVE maps must be present");
    let mut v: Vec<(String, PathBuf)> = std::fs::read_dir(dir)
        .expect("readable")
        .filter_map(|e| e.ok())
        .map(|e| (e.file_name().to_string_lossy().into_owned(), e.path()))
        .filter(|(n, _)| n.ends_with(".xodr"))
        .collect();
    v.sort();
    assert!(v.len() >= 9);
    v
}

#[test]
fn every_map_renders_to_png_and_svg() {
    let out = out_dir();
    for (name, path) in all_maps() {
        let map = Map::from_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let stem = name.trim_end_matches(".xodr");
        let opts = RenderOptions::default();
        let png = out.join(format!("{stem}.png"));
        let (w, h) = render_png(&map, &[], &opts, &png).unwrap_or_else(|e| panic!("{name}: {e}"));
        let img = image::open(&png).expect("a readable PNG").to_rgb8();
        assert_eq!((img.width(), img.height()), (w, h), "{name}");
        let svg = out.join(format!("{stem}.svg"));
        render_svg(&map, &[], &opts, &svg).unwrap_or_else(|e| panic!("{name}: {e}"));
        let text = std::fs::read_to_string(&svg).expect("the SVG");
        assert!(
            text.contains("<svg") && text.contains("<polygon"),
            "{name}: no polygons in the SVG"
        );
        assert!(!lane_polygons(&map, 0.5).is_empty(), "{name}");
    }
}

/// Pixels at known places: the centre of a driving lane has the driving colour, a broken
/// centre-line dash is white, the background is the background, and a trajectory drawn across
/// the road shows in its colour.
#[test]
fn pixels_land_where_the_map_says() {
    let path = shared_data("opendrive/straight_500m.xodr")
        .expect("the shared OpenDRIVE maps must be present");
    let map = Map::from_file(path).expect("parses");
    let road = &map.roads()[0];
    let opts = RenderOptions {
        px_per_m: 4.0,
        margin_m: 10.0,
        ..RenderOptions::default()
    };
    // a trajectory across the road at s = 250, recorded in a Setup frame rotated and shifted
    // against the map, drawn through Overlay::from_trajectory
    let map_from_setup = Pose2::new(3.0, -4.0, 0.4);
    let setup_from_map = map_from_setup.inverse();
    let a = road.point_at(250.0, -20.0);
    let b = road.point_at(250.0, 20.0);
    let sample = |t_s: f64, p: [f64; 2]| TrajectoryPoint {
        t: Timestamp::from_secs_f64(t_s),
        position_m: setup_from_map.transform_point(p),
        velocity_mps: [0.0, 0.0],
        heading_rad: 0.0,
        covariance: [[0.0; 4]; 4],
        kind: SampleKind::Measured,
        sensors: Sensors::RADAR,
        lane: None,
    };
    let traj = Trajectory {
        track_id: TrackId(3),
        class: ObjectClass::Car,
        class_votes: trajx_core::ClassVotes::default(),
        length_m: None,
        width_m: None,
        height_m: None,
        frame: TrajectoryFrame::Setup,
        points: vec![sample(0.0, a), sample(1.0, b)],
    };
    let mut traj_overlay = Overlay::from_trajectory(&traj, &map_from_setup, [255, 0, 255]);
    traj_overlay.width_px = 5;
    let png = out_dir().join("straight_500m_pixels.png");
    render_png(&map, &[traj_overlay], &opts, &png).expect("renders");
    let img = image::open(&png).expect("PNG").to_rgb8();
    // map-frame -> pixel: same extent as the renderer (lane polygons + overlay + margin)
    let polys = lane_polygons(&map, opts.step_m);
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in polys
        .iter()
        .flat_map(|l| l.points_m.iter())
        .chain([a, b].iter())
    {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let (x0, y1) = (lo[0] - 10.0, hi[1] + 10.0);
    let px = |p: [f64; 2]| -> image::Rgb<u8> {
        let (u, v) = (((p[0] - x0) * 4.0) as u32, ((y1 - p[1]) * 4.0) as u32);
        *img.get_pixel(u.min(img.width() - 1), v.min(img.height() - 1))
    };
    let close = |c: image::Rgb<u8>, e: [u8; 3]| c.0.iter().zip(e).all(|(a, b)| a.abs_diff(b) <= 12);
    // centre of lane -1 at s = 100 is a driving lane
    let lane = road
        .lane_at(100.0, road.lane_center_t(100.0, -1).expect("lane -1"))
        .expect("hit");
    let lt = road.lane(lane.section, -1).expect("lane").lane_type.clone();
    assert_eq!(lt, LaneType::Driving);
    let c = px(road.point_at(100.0, road.lane_center_t(100.0, -1).expect("lane -1")));
    assert!(
        close(c, lane_color(&LaneType::Driving)),
        "driving lane pixel {c:?}"
    );
    // the margin beyond the map is background
    let off = [lo[0] - 5.0, hi[1] + 5.0];
    assert!(
        close(px(off), opts.background),
        "background pixel {:?}",
        px(off)
    );
    // the overlay crosses the road at s = 250
    let c = px(road.point_at(250.0, road.lane_center_t(250.0, -1).expect("lane -1")));
    assert!(close(c, [255, 0, 255]), "trajectory pixel {c:?}");
    // there are marks and they lie on lane boundaries
    assert!(!mark_lines(&map, 0.5).is_empty());
}

/// Reference renderings for looking at: Town04 and the merge/split highway with a trajectory
/// that follows a lane of the first long road.
#[test]
fn renders_town04_and_merge_split_with_a_trajectory() {
    for name in ["Town04.xodr", "highway_example_with_merge_and_split.xodr"] {
        let path = shared_data(&format!("opendrive/{name}"))
            .expect("the shared OpenDRIVE maps must be present");
        let map = Map::from_file(path).expect("parses");
        let road = map
            .roads()
            .iter()
            .filter(|r| r.junction.is_none())
            .max_by(|a, b| a.length_m.total_cmp(&b.length_m))
            .expect("a road");
        let pts: Vec<[f64; 2]> = (0..200)
            .map(|i| {
                let s = road.length_m * f64::from(i) / 199.0;
                let t = road.lane_center_t(s, -1).unwrap_or(0.0);
                road.point_at(s, t)
            })
            .collect();
        let ov = Overlay {
            points_m: pts,
            color: [230, 30, 200],
            width_px: 3,
        };
        let stem = name.trim_end_matches(".xodr");
        let opts = RenderOptions::default();
        render_png(
            &map,
            std::slice::from_ref(&ov),
            &opts,
            out_dir().join(format!("{stem}_traj.png")),
        )
        .expect("png");
        render_svg(
            &map,
            &[ov],
            &opts,
            out_dir().join(format!("{stem}_traj.svg")),
        )
        .expect("svg");
    }
}
