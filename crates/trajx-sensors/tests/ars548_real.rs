//! The two real ARS548 datagrams (tier4/nebula test resources, Apache-2.0) against the ground
//! truth YAML of nebula's decoder, all 50 objects and all 308 detections.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use serde_yaml::Value;
use trajx_core::support::shared_data;
use trajx_core::{ObjectClass, ReferencePoint, SensorId};
use trajx_sensors::ars548::{self, Ars548Dynamics, Ars548Message};

fn read(rel: &str) -> Vec<u8> {
    std::fs::read(shared_data(rel).expect("ARS548 capture must be present")).unwrap()
}

fn yaml(rel: &str) -> Value {
    let text =
        std::fs::read_to_string(shared_data(rel).expect("ARS548 ground truth must be present"))
            .unwrap();
    serde_yaml::from_str(&text).unwrap()
}

fn num(v: &Value, path: &[&str]) -> f64 {
    let mut cur = v;
    for p in path {
        cur = cur
            .get(*p)
            .unwrap_or_else(|| panic!("missing {path:?} in {v:?}"));
    }
    match cur {
        Value::Number(n) => n.as_f64().unwrap(),
        Value::Bool(b) => f64::from(u8::from(*b)),
        other => panic!("{path:?} is not a number: {other:?}"),
    }
}

#[track_caller]
fn same_bytes(ours: &[u8], theirs: &[u8]) {
    assert_eq!(ours.len(), theirs.len());
    let first = ours.iter().zip(theirs).position(|(a, b)| a != b);
    assert!(first.is_none(), "first differing byte at {first:?}");
}

/// The YAML prints 6 significant digits; compare within that.
#[track_caller]
fn close(what: &str, ours: f64, truth: f64) {
    let tol = 1e-5 * truth.abs() + 1e-12;
    assert!(
        (ours - truth).abs() <= tol,
        "{what}: decoded {ours}, ground truth {truth}"
    );
}

fn check_dyn(label: &str, d: &Ars548Dynamics, o: &Value, key: &str) {
    close(
        &format!("{label} {key}.x"),
        f64::from(d.x),
        num(o, &[key, "x"]),
    );
    close(
        &format!("{label} {key}.y"),
        f64::from(d.y),
        num(o, &[key, "y"]),
    );
    let std_key = format!("{key}_std");
    close(
        &format!("{label} {std_key}.x"),
        f64::from(d.x_std),
        num(o, &[&std_key, "x"]),
    );
    close(
        &format!("{label} {std_key}.y"),
        f64::from(d.y_std),
        num(o, &[&std_key, "y"]),
    );
    let cov_key = format!("{key}_covariance_xy");
    close(
        &format!("{label} {cov_key}"),
        f64::from(d.cov_xy),
        num(o, &[&cov_key]),
    );
}

#[test]
fn real_object_list_matches_ground_truth() {
    let bytes = read("radar/ars548/ars548_objectlist_method329.bin");
    assert_eq!(bytes.len(), ars548::OBJECT_LIST_LEN);
    let truth = yaml("radar/ars548/1708578204_199326753_object.yaml");
    let Ars548Message::ObjectList(list) = ars548::decode(&bytes).unwrap() else {
        panic!("not an object list");
    };
    // Header values from the spec sheet's section 11 (the YAML's header stamp is the receive
    // time, not the sensor's).
    assert_eq!(list.time.seconds, 1_708_578_203);
    assert_eq!(list.time.nanoseconds, 955_760_000);
    assert_eq!(
        f64::from(list.time.sync_status),
        num(&truth, &["stamp_sync_status"])
    );
    assert_eq!(list.someip.protocol_version, 1);
    assert_eq!(list.someip.message_type, 2);
    assert_eq!((list.event_data_qualifier, list.extended_qualifier), (1, 2));
    let objs = truth.get("objects").unwrap().as_sequence().unwrap();
    assert_eq!(objs.len(), 50);
    assert_eq!(list.objects.len(), 50);
    for (i, (ours, o)) in list.objects.iter().zip(objs).enumerate() {
        let l = format!("object {i}");
        assert_eq!(f64::from(ours.id), num(o, &["object_id"]), "{l}");
        assert_eq!(f64::from(ours.age), num(o, &["age"]), "{l}");
        assert_eq!(
            f64::from(ours.status_measurement),
            num(o, &["status_measurement"]),
            "{l}"
        );
        assert_eq!(
            f64::from(ours.status_movement),
            num(o, &["status_movement"]),
            "{l}"
        );
        assert_eq!(
            f64::from(ours.position_reference),
            num(o, &["position_reference"]),
            "{l}"
        );
        for (axis, v, s) in [
            ("x", ours.x_m, ours.x_std_m),
            ("y", ours.y_m, ours.y_std_m),
            ("z", ours.z_m, ours.z_std_m),
        ] {
            close(
                &format!("{l} position.{axis}"),
                f64::from(v),
                num(o, &["position", axis]),
            );
            close(
                &format!("{l} position_std.{axis}"),
                f64::from(s),
                num(o, &["position_std", axis]),
            );
        }
        close(
            &format!("{l} cov_xy"),
            f64::from(ours.position_cov_xy_m2),
            num(o, &["position_covariance_xy"]),
        );
        close(
            &format!("{l} orientation"),
            f64::from(ours.orientation_rad),
            num(o, &["orientation"]),
        );
        close(
            &format!("{l} orientation_std"),
            f64::from(ours.orientation_std_rad),
            num(o, &["orientation_std"]),
        );
        close(
            &format!("{l} existence"),
            f64::from(ours.existence_probability_pct),
            num(o, &["raw_existence_probability"]),
        );
        let c = &ours.classes;
        for (name, p) in [
            ("car", c.car),
            ("truck", c.truck),
            ("motorcycle", c.motorcycle),
            ("bicycle", c.bicycle),
            ("pedestrian", c.pedestrian),
            ("animal", c.animal),
            ("hazard", c.hazard),
            ("unknown", c.unknown),
        ] {
            assert_eq!(
                f64::from(p),
                num(o, &[&format!("raw_classification_{name}")]),
                "{l} {name}"
            );
        }
        check_dyn(&l, &ours.abs_velocity, o, "absolute_velocity");
        check_dyn(&l, &ours.abs_acceleration, o, "absolute_acceleration");
        // nebula writes the wire's relative ACCELERATION into its relative_velocity fields
        // (spec sheet section 9), so that is what its YAML holds.
        check_dyn(&l, &ours.rel_acceleration, o, "relative_velocity");
        close(
            &format!("{l} orientation_rate_mean"),
            f64::from(ours.orientation_rate_radps),
            num(o, &["orientation_rate_mean"]),
        );
        close(
            &format!("{l} orientation_rate_std"),
            f64::from(ours.orientation_rate_std_radps),
            num(o, &["orientation_rate_std"]),
        );
        close(
            &format!("{l} length"),
            f64::from(ours.length.mean_m),
            num(o, &["shape_length_edge_mean"]),
        );
        close(
            &format!("{l} width"),
            f64::from(ours.width.mean_m),
            num(o, &["shape_width_edge_mean"]),
        );
    }
    // First object as quoted in the spec sheet.
    let first = &list.objects[0];
    assert_eq!(first.id, 21326);
    assert_eq!(first.age, 4903);
    // Mapping into RadarObject.
    let radar = list.radar_objects(SensorId(3));
    assert_eq!(radar.len(), 50);
    let r0 = &radar[0];
    assert_eq!(r0.t, list.time.timestamp());
    assert_eq!(r0.sensor, SensorId(3));
    assert_eq!(r0.object_id, 21326);
    assert_eq!(r0.reference_point, ReferencePoint::RearCentre);
    assert_eq!(
        r0.class,
        ObjectClass::Unknown,
        "hazard 100 % is not a vehicle class"
    );
    close("r0.x", r0.position_m[0], 10.1338);
    close("r0.var_x", r0.position_cov[0][0], 0.089_360_0_f64.powi(2));
    close("r0.len", r0.length_m.unwrap(), 2.17124);
    assert_eq!(r0.existence_probability, Some(1.0));
    for r in &radar {
        trajx_core::check_cov2("position_cov", &r.position_cov).unwrap();
        trajx_core::check_cov2("velocity_cov", &r.velocity_cov).unwrap();
    }
    // The object with reference point 3 (its right side faces the radar) sits to the left.
    let third = &radar[2];
    assert_eq!(third.reference_point, ReferencePoint::RightCentre);
    assert!(third.position_m[1] > 10.0);
    // Re-encoding reproduces the datagram byte for byte (all slots are in use here).
    same_bytes(&ars548::encode_object_list(&list).unwrap(), &bytes);
}

#[test]
fn real_detection_list_matches_ground_truth() {
    let bytes = read("radar/ars548/ars548_detectionlist_method336.bin");
    assert_eq!(bytes.len(), ars548::DETECTION_LIST_LEN);
    let truth = yaml("radar/ars548/1708578204_202447652_detection.yaml");
    let list = ars548::decode_detection_list(&bytes).unwrap();
    assert_eq!(
        f64::from(list.time.sync_status),
        num(&truth, &["stamp_sync_status"])
    );
    assert_eq!((list.event_data_qualifier, list.extended_qualifier), (2, 3));
    let o = &list.origin;
    close(
        "origin x",
        f64::from(o.x_m),
        num(&truth, &["origin_pos", "x"]),
    );
    close(
        "origin y",
        f64::from(o.y_m),
        num(&truth, &["origin_pos", "y"]),
    );
    close(
        "origin z",
        f64::from(o.z_m),
        num(&truth, &["origin_pos", "z"]),
    );
    close(
        "pitch",
        f64::from(o.pitch_rad),
        num(&truth, &["origin_pitch"]),
    );
    close(
        "pitch std",
        f64::from(o.pitch_std_rad),
        num(&truth, &["origin_pitch_std"]),
    );
    close("yaw", f64::from(o.yaw_rad), num(&truth, &["origin_yaw"]));
    close(
        "yaw std",
        f64::from(o.yaw_std_rad),
        num(&truth, &["origin_yaw_std"]),
    );
    close(
        "vmin",
        f64::from(list.rad_vel_domain_min_mps),
        num(&truth, &["ambiguity_free_velocity_min"]),
    );
    close(
        "vmax",
        f64::from(list.rad_vel_domain_max_mps),
        num(&truth, &["ambiguity_free_velocity_max"]),
    );
    close(
        "az corr",
        f64::from(list.alignment_azimuth_correction_rad),
        num(&truth, &["alignment_azimuth_correction"]),
    );
    close(
        "el corr",
        f64::from(list.alignment_elevation_correction_rad),
        num(&truth, &["alignment_elevation_correction"]),
    );
    assert_eq!(
        f64::from(list.alignment_status),
        num(&truth, &["alignment_status"])
    );
    let dets = truth.get("detections").unwrap().as_sequence().unwrap();
    assert_eq!(dets.len(), 308);
    assert_eq!(list.detections.len(), 308);
    for (i, (d, t)) in list.detections.iter().zip(dets).enumerate() {
        let l = format!("detection {i}");
        for (name, ours, key) in [
            ("azimuth", d.azimuth_rad, "azimuth_angle"),
            ("azimuth std", d.azimuth_std_rad, "azimuth_angle_std"),
            ("elevation", d.elevation_rad, "elevation_angle"),
            ("elevation std", d.elevation_std_rad, "elevation_angle_std"),
            ("range", d.range_m, "range"),
            ("range std", d.range_std_m, "range_std"),
            ("range rate", d.range_rate_mps, "range_rate"),
            ("range rate std", d.range_rate_std_mps, "range_rate_std"),
        ] {
            close(&format!("{l} {name}"), f64::from(ours), num(t, &[key]));
        }
        for (bit, key) in [
            "invalid_distance",
            "invalid_distance_std",
            "invalid_azimuth",
            "invalid_azimuth_std",
            "invalid_elevation",
            "invalid_elevation_std",
            "invalid_range_rate",
            "invalid_range_rate_std",
        ]
        .iter()
        .enumerate()
        {
            let ours = (d.invalid_flags >> bit) & 1;
            assert_eq!(f64::from(ours), num(t, &[key]), "{l} {key}");
        }
        for (ours, key) in [
            (f64::from(d.rcs_dbm2), "rcs"),
            (f64::from(d.measurement_id), "measurement_id"),
            (
                f64::from(d.positive_predictive_value_pct),
                "raw_positive_predictive_value",
            ),
            (f64::from(d.classification), "classification"),
            (
                f64::from(d.multi_target_probability_pct),
                "raw_multi_target_probability",
            ),
            (f64::from(d.object_id), "object_id"),
            (f64::from(d.ambiguity_flag_pct), "raw_ambiguity_flag"),
        ] {
            assert_eq!(ours, num(t, &[key]), "{l} {key}");
        }
    }
    // Section 11 of the sheet: origin 3.872 / 0.641, reserved tail zero.
    close("origin x sheet", f64::from(o.x_m), 3.872);
    assert!(bytes[35322..].iter().all(|&b| b == 0));
    // Re-encoding reproduces the datagram except for the unused slots, which the sensor fills
    // with stale records and the encoder with zeros.
    let mut expected = bytes.clone();
    let used_end = 101 + 44 * list.detections.len();
    assert!(
        expected[used_end..35301].iter().any(|&b| b != 0),
        "stale slots expected"
    );
    expected[used_end..35301].fill(0);
    same_bytes(&ars548::encode_detection_list(&list).unwrap(), &expected);
}

#[test]
fn real_objects_become_setup_measurements() {
    use trajx_sensors::{RadarMount, radar_measurement};
    let bytes = read("radar/ars548/ars548_objectlist_method329.bin");
    let list = ars548::decode_object_list(&bytes).unwrap();
    let mount = RadarMount {
        x_m: 0.5,
        y_m: -1.0,
        yaw_rad: 0.1,
        ..RadarMount::default()
    };
    for (i, o) in list.radar_objects(SensorId(1)).iter().enumerate() {
        let m = radar_measurement(o, &mount).unwrap_or_else(|e| panic!("object {i}: {e}"));
        // The front centre is where the reported point plus the box offset along the
        // reported orientation says, rotated and shifted by the mount.
        let h = o.heading_rad.unwrap();
        let [fx, fy] = o.reference_point.offset_fraction();
        let (l, w) = (o.length_m.unwrap(), o.width_m.unwrap());
        let dx = (0.5 - fx) * l;
        let dy = -fy * w;
        let p = [
            o.position_m[0] + dx * h.cos() - dy * h.sin(),
            o.position_m[1] + dx * h.sin() + dy * h.cos(),
        ];
        let (s, c) = 0.1f64.sin_cos();
        let expected = [0.5 + c * p[0] - s * p[1], -1.0 + s * p[0] + c * p[1]];
        assert!(
            (m.position_m[0] - expected[0]).abs() < 1e-9
                && (m.position_m[1] - expected[1]).abs() < 1e-9,
            "object {i}: {:?} vs {expected:?}",
            m.position_m
        );
        trajx_core::check_cov2("position", &m.position_cov).unwrap();
        let tr = m.position_cov[0][0] + m.position_cov[1][1];
        close("trace", tr, o.position_cov[0][0] + o.position_cov[1][1]);
    }
}
