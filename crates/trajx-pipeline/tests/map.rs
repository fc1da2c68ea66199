//! Finished trajectories are placed on the site's OpenDRIVE map (esmini's straight road).

use std::sync::Arc;

use trajx_core::{
    ObjectClass, RadarFrame, RadarObject, RawRecord, ReferencePoint, SensorId, Timestamp,
};
use trajx_geometry::Pose2;
use trajx_pipeline::{MapSite, Pipeline, PipelineConfig, RadarSite};
use trajx_sensors::RadarMount;

#[test]
fn trajectories_get_road_lane_s_and_t() {
    let path = trajx_core::support::shared_data("opendrive/straight_500m.xodr")
        .expect("esmini's straight road");
    let map = trajx_map::Map::from_file(&path).unwrap();
    // the Setup frame sits 400 m along the road, looking back down it (vehicles approach the
    // sensor), so a vehicle at Setup (x, 1.5) is at Map (400 - x, -1.5): lane -1
    let map_from_setup = Pose2::new(400.0, 0.0, std::f64::consts::PI);
    let radar = RadarSite {
        sensor: SensorId(2),
        mount: RadarMount::default(),
    };
    let mut p = Pipeline::new(&PipelineConfig::default(), vec![], vec![radar])
        .unwrap()
        .with_map(MapSite {
            map: Arc::new(map),
            map_from_setup,
        });
    let mut outs = Vec::new();
    for k in 0..60 {
        let t = Timestamp::from_secs_f64(f64::from(k) * 0.05);
        let x = 150.0 - 25.0 * f64::from(k) * 0.05;
        let object = RadarObject {
            t,
            sensor: SensorId(2),
            object_id: 1,
            position_m: [x, 1.5],
            position_cov: [[0.04, 0.0], [0.0, 0.09]],
            velocity_mps: [-25.0, 0.0],
            velocity_cov: [[0.01, 0.0], [0.0, 0.04]],
            acceleration_mps2: None,
            heading_rad: Some(std::f64::consts::PI),
            length_m: Some(4.5),
            width_m: Some(1.8),
            height_m: None,
            reference_point: ReferencePoint::FrontCentre,
            class: ObjectClass::Car,
            existence_probability: Some(1.0),
        };
        outs.extend(p.push(RawRecord::Radar(RadarFrame {
            t,
            sensor: SensorId(2),
            objects: vec![object],
        })));
    }
    outs.extend(p.finish());
    let trajs: Vec<_> = outs
        .into_iter()
        .filter_map(|o| match o {
            trajx_pipeline::Output::Trajectory(t) => Some(t),
            _ => None,
        })
        .collect();
    assert_eq!(trajs.len(), 1);
    let first = trajs[0].points.first().unwrap();
    let lane = first.lane.as_ref().expect("on the map");
    assert_eq!(lane.lane_id, -1);
    assert!((lane.t_m + 1.5).abs() < 0.2, "t {}", lane.t_m);
    assert!((lane.s_m - 250.0).abs() < 0.5, "s {}", lane.s_m);
    assert!(
        lane.heading_rel_rad.abs() < 0.05,
        "drives along its lane: {}",
        lane.heading_rel_rad
    );
    assert_eq!(p.stats().off_map_samples, 0);
    assert!(trajs[0].points.iter().all(|q| q.lane.is_some()));
}
