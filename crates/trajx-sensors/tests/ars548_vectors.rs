//! The derived test vectors TV-548-1 .. TV-548-4 of `../shared/specs/ars548-udp.md`, the
//! encode/decode laws, and arbitrary bytes through every ARS548 decoder.
#![expect(
    clippy::unwrap_used,
    clippy::explicit_counter_loop,
    reason = "test code: a failed step should stop the test"
)]

use proptest::prelude::*;
use trajx_core::support::test_python;
use trajx_core::{ObjectClass, RadarObject, ReferencePoint, SensorId, Timestamp};
use trajx_sensors::DecodeError;
use trajx_sensors::ars548::{self, Ars548Message, Ars548Object, Ars548ObjectList};

/// Parses the sheet's hex dump lines `OFFSET: XX XX ...` into bytes placed at their offsets.
fn hexdump(len: usize, text: &str) -> Vec<u8> {
    let mut out = vec![0u8; len];
    for line in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
        let (off, bytes) = line.split_once(':').unwrap();
        let mut at: usize = off.trim().parse().unwrap();
        for b in bytes.split_whitespace() {
            out[at] = u8::from_str_radix(b, 16).unwrap();
            at += 1;
        }
    }
    out
}

fn sha256(bytes: &[u8]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("buf.bin");
    std::fs::write(&path, bytes).unwrap();
    let py = test_python().expect("the test Python must be present");
    let out = std::process::Command::new(py)
        .args([
            "-c",
            "import hashlib,sys;print(hashlib.sha256(open(sys.argv[1],'rb').read()).hexdigest())",
        ])
        .arg(&path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    String::from_utf8(out.stdout).unwrap().trim().to_owned()
}

fn tv1() -> Vec<u8> {
    hexdump(
        ars548::OBJECT_LIST_LEN,
        "00000: 00 00 01 49 00 00 24 B1 00 00 00 00 01 01 02 00
        00016: 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00
        00032: 00 00 00 00 1D CD 65 00 65 53 F1 00 01 00 00 00
        00048: 00 00 01
        00051: 00 00 00 00 00 2A 00 64 00 00 00 00 05 41 CC 00
        00067: 00 3E 80 00 00 C0 40 00 00 3F 00 00 00 3F 40 00
        00083: 00 3E 00 00 00 00 00 00 00 3F 00 00 00 3D 80 00
        00099: 00 00 42 C6 00 00 00 00 00 00 5A 05 00 00 00 00
        00115: 05 00 00 00 00 41 48 00 00 3E 80 00 00 BF 00 00
        00131: 00 3E 80 00 00 00 00 00 00 00 C0 00 00 00 3E 80
        00147: 00 00 00 00 00 00 3E 80 00 00 00 00 00 00 00 3F
        00163: 80 00 00 3F 00 00 00 00 00 00 00 3F 00 00 00 00
        00179: 00 00 00 00 00 00 00 00 3F 00 00 00 00 00 00 00
        00195: 3F 00 00 00 00 00 00 00 00 3E 00 00 00 3D 80 00
        00211: 00 00 00 00 00 00 40 90 00 00 3E 80 00 00 00 00
        00227: 00 00 00 3F E0 00 00 3E 80 00 00",
    )
}

fn tv2() -> Vec<u8> {
    hexdump(
        ars548::STATUS_LEN,
        "00000: 00 00 01 7C 00 00 00 4C 00 00 00 00 65 53 F1 00
        00016: 01 05 30 04 40 78 00 00 00 00 00 00 3F 00 00 00
        00032: 00 00 00 00 00 00 00 00 00 40 90 00 00 3F F0 00
        00048: 00 3F C0 00 00 40 30 00 00 01 2C 01 3C 0A 01 00
        00064: 0A 0D 01 71 00 00 00 00 03 00 00 00 00 00 00 00
        00080: 01 00 00 14",
    )
}

fn tv3() -> Vec<u8> {
    hexdump(
        ars548::DETECTION_LIST_LEN,
        "00000: 00 00 01 50 00 00 8A 00 00 00 00 00 01 01 02 00
        00016: 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00
        00032: 00 00 00 00 0E E6 B2 80 65 53 F1 01 01 00 00 00
        00048: 00 00 00 00 40 78 00 00 00 00 00 00 00 00 00 00
        00064: 00 00 00 00 3F 00 00 00 00 00 00 00 00 00 00 00
        00101: BF 00 00 00 3C 00 00 00 00 3E 00 00 00 3D 80 00
        00117: 00 41 A0 00 00 3E 80 00 00 C0 90 00 00 3E 00 00
        00133: 00 F6 00 07 64 00 14 00 2A 00 00 00
        35301: C1 B4 00 00 41 B4 00 00 00 00 00 01 00 00 00 00",
    )
}

#[test]
fn tv_548_1_object_list_with_one_object() {
    let bytes = tv1();
    assert_eq!(
        sha256(&bytes),
        "40cbd8094aa21c8e2b8be7e8db58b2587922f4d32179e7a88f17e4cf3633e5e5",
        "transcription of TV-548-1"
    );
    let list = ars548::decode_object_list(&bytes).unwrap();
    assert_eq!(list.time.seconds, 1_700_000_000);
    assert_eq!(list.time.nanoseconds, 500_000_000);
    assert_eq!(list.time.sync_status, 1);
    assert_eq!((list.event_data_qualifier, list.extended_qualifier), (0, 0));
    assert_eq!(list.objects.len(), 1);
    let o = &list.objects[0];
    assert_eq!((o.status_sensor, o.id, o.age), (0, 42, 100));
    assert_eq!((o.status_measurement, o.status_movement), (0, 0));
    assert_eq!(o.position_reference, 5);
    assert_eq!((o.x_m, o.x_std_m), (25.5, 0.25));
    assert_eq!((o.y_m, o.y_std_m), (-3.0, 0.5));
    assert_eq!((o.z_m, o.z_std_m), (0.75, 0.125));
    assert_eq!(o.position_cov_xy_m2, 0.0);
    assert_eq!((o.orientation_rad, o.orientation_std_rad), (0.5, 0.0625));
    assert_eq!(o.existence_probability_pct, 99.0);
    assert_eq!(o.existence_ppv, 0.0);
    assert_eq!(
        (o.classes.car, o.classes.truck, o.classes.hazard),
        (90, 5, 5)
    );
    assert_eq!(
        o.classes.motorcycle + o.classes.unknown + o.classes.pedestrian,
        0
    );
    let v = &o.abs_velocity;
    assert_eq!(
        (v.x, v.y, v.x_std, v.y_std, v.cov_xy),
        (12.5, -0.5, 0.25, 0.25, 0.0)
    );
    let v = &o.rel_velocity;
    assert_eq!((v.x, v.y, v.x_std, v.y_std), (-2.0, 0.0, 0.25, 0.25));
    let a = &o.abs_acceleration;
    assert_eq!((a.x, a.y, a.x_std, a.y_std), (1.0, 0.0, 0.5, 0.5));
    let a = &o.rel_acceleration;
    assert_eq!((a.x, a.y, a.x_std, a.y_std), (0.0, 0.0, 0.5, 0.5));
    assert_eq!(
        (o.orientation_rate_radps, o.orientation_rate_std_radps),
        (0.125, 0.0625)
    );
    assert_eq!(
        (o.length.status, o.length.mean_m, o.length.std_m),
        (0, 4.5, 0.25)
    );
    assert_eq!(
        (o.width.status, o.width.mean_m, o.width.std_m),
        (0, 1.75, 0.25)
    );
    // As a RadarObject.
    let r = &list.radar_objects(SensorId(1))[0];
    assert_eq!(r.t, Timestamp::from_nanos(1_700_000_000_500_000_000));
    assert_eq!(r.class, ObjectClass::Car);
    assert_eq!(r.reference_point, ReferencePoint::RearCentre);
    assert_eq!(r.position_m, [25.5, -3.0]);
    assert_eq!(r.position_cov, [[0.0625, 0.0], [0.0, 0.25]]);
    assert_eq!(r.velocity_mps, [12.5, -0.5]);
    assert_eq!(r.heading_rad, Some(0.5));
    assert_eq!((r.length_m, r.width_m), (Some(4.5), Some(1.75)));
    assert_eq!(r.existence_probability, Some(0.99));
    // And back, byte for byte.
    assert_eq!(ars548::encode_object_list(&list).unwrap(), bytes);
}

#[test]
fn tv_548_2_sensor_status() {
    let bytes = tv2();
    assert_eq!(
        sha256(&bytes),
        "1b1e52a009de11a7007cb782982d5f4c48da299f5ae824d4399833a678217c4a"
    );
    let Ars548Message::Status(s) = ars548::decode(&bytes).unwrap() else {
        panic!("not a status");
    };
    let ext = s
        .extension
        .expect("the 84-byte status has the extension fields");
    assert_eq!(
        (ext.time.seconds, ext.time.nanoseconds, ext.time.sync_status),
        (1_700_000_000, 0, 1)
    );
    assert_eq!(ext.sw_version, [5, 48, 4]);
    assert_eq!(
        (
            s.longitudinal_m,
            s.lateral_m,
            s.vertical_m,
            s.yaw_rad,
            s.pitch_rad
        ),
        (3.875, 0.0, 0.5, 0.0, 0.0)
    );
    assert_eq!(s.plug_orientation, 0);
    assert_eq!(
        (
            s.vehicle_length_m,
            s.vehicle_width_m,
            s.vehicle_height_m,
            s.wheelbase_m
        ),
        (4.5, 1.875, 1.5, 2.75)
    );
    assert_eq!(s.maximum_distance_m, 300);
    assert_eq!(
        (s.frequency_slot, s.cycle_time_ms, s.time_slot_ms),
        (1, 60, 10)
    );
    assert_eq!((s.hcc, s.powersave_standstill), (1, 0));
    assert_eq!(s.sensor_ip_address, [10, 13, 1, 113]);
    assert_eq!(s.sensor_ip_address_2, [0, 0, 0, 0]);
    assert_eq!(s.configuration_counter, 3);
    assert_eq!(s.vdy_status, [0; 7]);
    assert_eq!(
        (s.radar_status, ext.voltage_status, ext.temperature_status),
        (1, 0, 0)
    );
    assert_eq!(ext.blockage_status & 0x0f, 4, "blockage none");
    assert_eq!(ext.blockage_status >> 4, 1, "self-test passed");
    assert_eq!(ars548::encode_status(&s).unwrap(), bytes);
}

/// The legacy 69-byte status (sheet section 6, "Legacy 69-byte status"): built here from the
/// sheet's offsets, independently of the encoder: `Longitudinal` at 8, `PlugOrientation` 28,
/// vehicle `Length` 29, `MaximumDistance` 45, `SensorIPAddress_0` 52,
/// `ConfigurationCounter` 60, `Status_RadarStatus` 68.
#[test]
fn legacy_69_byte_status_decodes_at_the_sheets_offsets() {
    let mut bytes = vec![0u8; 69];
    bytes[2..4].copy_from_slice(&380u16.to_be_bytes());
    bytes[4..8].copy_from_slice(&61u32.to_be_bytes());
    bytes[8..12].copy_from_slice(&3.875f32.to_be_bytes());
    bytes[16..20].copy_from_slice(&0.5f32.to_be_bytes());
    bytes[28] = 1;
    bytes[29..33].copy_from_slice(&4.5f32.to_be_bytes());
    bytes[41..45].copy_from_slice(&2.75f32.to_be_bytes());
    bytes[45..47].copy_from_slice(&300u16.to_be_bytes());
    bytes[47] = 2; // frequency slot
    bytes[48] = 50; // cycle time
    bytes[52..56].copy_from_slice(&[10, 13, 1, 113]);
    bytes[60] = 7;
    bytes[61] = 1; // longitudinal-velocity input not OK
    bytes[68] = 1;
    let Ars548Message::Status(s) = ars548::decode(&bytes).unwrap() else {
        panic!("not a status");
    };
    assert_eq!(
        s.extension, None,
        "the legacy layout has no time stamp or version"
    );
    assert_eq!((s.longitudinal_m, s.vertical_m), (3.875, 0.5));
    assert_eq!(
        (s.plug_orientation, s.vehicle_length_m, s.wheelbase_m),
        (1, 4.5, 2.75)
    );
    assert_eq!(
        (s.maximum_distance_m, s.frequency_slot, s.cycle_time_ms),
        (300, 2, 50)
    );
    assert_eq!(s.sensor_ip_address, [10, 13, 1, 113]);
    assert_eq!(s.configuration_counter, 7);
    assert_eq!(s.vdy_status, [1, 0, 0, 0, 0, 0, 0]);
    assert_eq!(s.radar_status, 1);
    assert_eq!(ars548::encode_status(&s).unwrap(), bytes);
    // A `Length` that disagrees with the size is still an error naming both.
    bytes[7] = 76;
    let err = ars548::decode(&bytes).unwrap_err().to_string();
    assert!(err.contains("76") && err.contains("69"), "{err}");
    // Neither 84 nor 69 bytes: the error names both accepted sizes.
    let mut odd = vec![0u8; 70];
    odd[2..4].copy_from_slice(&380u16.to_be_bytes());
    odd[4..8].copy_from_slice(&62u32.to_be_bytes());
    let err = ars548::decode_status(&odd).unwrap_err().to_string();
    assert!(err.contains("84 or 69"), "{err}");
}

#[test]
fn tv_548_3_detection_list_with_one_detection() {
    let bytes = tv3();
    assert_eq!(
        sha256(&bytes),
        "0fe95ff37ec4753d605ecdf81b257853455d244780ad71f3b665b52dba71e594"
    );
    let list = ars548::decode_detection_list(&bytes).unwrap();
    assert_eq!(
        (list.time.seconds, list.time.nanoseconds),
        (1_700_000_001, 250_000_000)
    );
    assert_eq!(
        (list.origin.x_m, list.origin.z_m, list.origin.y_m),
        (3.875, 0.5, 0.0)
    );
    assert_eq!(list.detections.len(), 1);
    let d = &list.detections[0];
    assert_eq!((d.azimuth_rad, d.azimuth_std_rad), (-0.5, 0.007_812_5));
    assert_eq!(d.invalid_flags, 0);
    assert_eq!((d.elevation_rad, d.elevation_std_rad), (0.125, 0.0625));
    assert_eq!((d.range_m, d.range_std_m), (20.0, 0.25));
    assert_eq!((d.range_rate_mps, d.range_rate_std_mps), (-4.5, 0.125));
    assert_eq!(d.rcs_dbm2, -10);
    assert_eq!(d.measurement_id, 7);
    assert_eq!(d.positive_predictive_value_pct, 100);
    assert_eq!(d.classification, 0);
    assert_eq!(d.multi_target_probability_pct, 20);
    assert_eq!(d.object_id, 42);
    assert_eq!((d.ambiguity_flag_pct, d.sort_index), (0, 0));
    assert_eq!(
        (list.rad_vel_domain_min_mps, list.rad_vel_domain_max_mps),
        (-22.5, 22.5)
    );
    assert_eq!(list.alignment_status, 0);
    let [x, y, z] = d.position_m();
    assert!((x - 17.4147).abs() < 1e-4 && (y + 9.5137).abs() < 1e-4 && (z - 2.4935).abs() < 1e-4);
    assert_eq!(ars548::encode_detection_list(&list).unwrap(), bytes);
}

#[test]
fn tv_548_4_negative_cases() {
    let mut wrong_method = tv1();
    wrong_method[2..4].copy_from_slice(&[0x01, 0x50]);
    assert!(matches!(
        ars548::decode(&wrong_method),
        Err(DecodeError::WrongLength { .. })
    ));
    assert!(matches!(
        ars548::decode_object_list(&wrong_method),
        Err(DecodeError::UnknownMethod { method_id: 336, .. })
    ));
    let truncated = &tv1()[..9400];
    assert!(matches!(
        ars548::decode(truncated),
        Err(DecodeError::LengthFieldMismatch {
            length_field: 9393,
            actual: 9400,
            ..
        })
    ));
    let mut service = tv2();
    service[1] = 1;
    assert!(matches!(
        ars548::decode(&service),
        Err(DecodeError::UnknownMethod { service_id: 1, .. })
    ));
    // Counts and ranges.
    let mut count = tv1();
    count[50] = 51;
    assert_eq!(
        ars548::decode(&count),
        Err(DecodeError::BadCount {
            what: "ARS548 NumOfObjects",
            count: 51,
            max: 50
        })
    );
    let mut nan = tv1();
    nan[64..68].copy_from_slice(&f32::NAN.to_be_bytes());
    assert!(matches!(
        ars548::decode(&nan),
        Err(DecodeError::OutOfRange {
            field: "position_x",
            index: Some(0),
            ..
        })
    ));
    let mut pct = tv1();
    pct[109] = 101;
    assert!(matches!(
        ars548::decode(&pct),
        Err(DecodeError::OutOfRange {
            field: "classification_car",
            ..
        })
    ));
    let mut dets = tv3();
    dets[35309..35313].copy_from_slice(&801u32.to_be_bytes());
    assert!(matches!(
        ars548::decode(&dets),
        Err(DecodeError::BadCount { count: 801, .. })
    ));
    let mut ns = tv2();
    ns[8..12].copy_from_slice(&1_000_000_000u32.to_be_bytes());
    assert!(matches!(
        ars548::decode(&ns),
        Err(DecodeError::OutOfRange {
            field: "timestamp_nanoseconds",
            ..
        })
    ));
    let mut unknown = tv2();
    unknown[2..4].copy_from_slice(&999u16.to_be_bytes());
    assert!(matches!(
        ars548::decode(&unknown),
        Err(DecodeError::UnknownMethod { method_id: 999, .. })
    ));
    assert!(matches!(
        ars548::decode(&[0, 0, 1]),
        Err(DecodeError::Truncated { .. })
    ));
}

#[test]
fn lenient_decoding_leaves_out_only_the_bad_object() {
    let mut list = ars548::decode_object_list(&tv1()).unwrap();
    let good = list.objects[0];
    list.objects = vec![good, good, good];
    let mut bytes = ars548::encode_object_list(&list).unwrap();
    // Object 1's x std becomes NaN on the wire.
    let at = 51 + 187 + 17;
    bytes[at..at + 4].copy_from_slice(&f32::NAN.to_be_bytes());
    assert!(matches!(
        ars548::decode_object_list(&bytes),
        Err(DecodeError::OutOfRange {
            field: "position_x_std",
            index: Some(1),
            ..
        })
    ));
    let (kept, rejected) = ars548::decode_object_list_lenient(&bytes).unwrap();
    assert_eq!(kept.objects.len(), 2);
    assert_eq!(rejected.len(), 1);
    let mut d = trajx_sensors::RadarDecoder::new(trajx_sensors::RadarFormat::Ars548, SensorId(0));
    assert!(d.push(&bytes, Timestamp::EPOCH).is_err());
    let mut d = d.with_policy(trajx_sensors::InvalidObjectPolicy::SkipObject);
    let frames = d.push(&bytes, Timestamp::EPOCH).unwrap();
    assert_eq!(frames[0].objects.len(), 2);
    assert_eq!(d.skipped_objects(), 1);
    // Header errors stay errors.
    assert!(ars548::decode_object_list_lenient(&bytes[..9000]).is_err());
}

#[test]
fn the_200_slot_variant_round_trips() {
    let mut list = ars548::decode_object_list(&tv1()).unwrap();
    list.variant = ars548::ObjectListVariant::Slots200;
    list.objects = vec![list.objects[0]; 120];
    let bytes = ars548::encode_object_list(&list).unwrap();
    assert_eq!(bytes.len(), ars548::OBJECT_LIST_200_LEN);
    assert_eq!(ars548::decode_object_list(&bytes).unwrap(), list);
    list.variant = ars548::ObjectListVariant::Slots50;
    assert!(ars548::encode_object_list(&list).is_err());
}

#[test]
fn encoding_radar_objects_for_the_simulator() {
    let t = Timestamp::from_nanos(1_765_000_000_123_456_789);
    let objects: Vec<RadarObject> = (0..3)
        .map(|i| RadarObject {
            t,
            sensor: SensorId(2),
            object_id: 100 + i,
            position_m: [50.0 + f64::from(i), -3.5],
            position_cov: [[0.04, 0.001], [0.001, 0.25]],
            velocity_mps: [-25.0, 0.3],
            velocity_cov: [[0.01, 0.0], [0.0, 0.04]],
            acceleration_mps2: Some([0.5, 0.0]),
            heading_rad: None,
            length_m: Some(4.6),
            width_m: Some(1.9),
            height_m: Some(1.5),
            reference_point: ReferencePoint::FrontCentre,
            class: ObjectClass::Car,
            existence_probability: Some(0.97),
        })
        .collect();
    let bytes = ars548::encode_radar_objects(t, &objects).unwrap();
    assert_eq!(bytes.len(), ars548::OBJECT_LIST_LEN);
    let back = ars548::decode_object_list(&bytes)
        .unwrap()
        .radar_objects(SensorId(2));
    assert_eq!(back.len(), 3);
    for (a, b) in objects.iter().zip(&back) {
        assert_eq!(b.t, t);
        assert_eq!(b.object_id, a.object_id);
        assert_eq!(b.class, ObjectClass::Car);
        assert_eq!(b.reference_point, ReferencePoint::FrontCentre);
        for k in 0..2 {
            assert!((a.position_m[k] - b.position_m[k]).abs() < 1e-5);
            assert!((a.velocity_mps[k] - b.velocity_mps[k]).abs() < 1e-5);
        }
        let h = b.heading_rad.unwrap();
        assert!(
            (h - 0.3f64.atan2(-25.0)).abs() < 1e-6,
            "heading from velocity: {h}"
        );
        assert!((b.length_m.unwrap() - 4.6).abs() < 1e-6);
        assert!((b.existence_probability.unwrap() - 0.97).abs() < 1e-6);
        assert!((b.position_cov[0][1] - 0.001).abs() < 1e-9);
    }
    let too_many = vec![objects[0].clone(); 51];
    assert!(ars548::encode_radar_objects(t, &too_many).is_err());
    assert!(ars548::encode_radar_objects(Timestamp::from_nanos(-1), &objects).is_err());
}

fn f32_in(lo: f32, hi: f32) -> impl Strategy<Value = f32> {
    lo..=hi
}

prop_compose! {
    fn arb_dyn()(flags in any::<u8>(), x in f32_in(-100.0, 100.0), sx in f32_in(0.0, 10.0),
                 y in f32_in(-100.0, 100.0), sy in f32_in(0.0, 10.0), c in f32_in(-5.0, 5.0))
                 -> ars548::Ars548Dynamics {
        ars548::Ars548Dynamics { invalid_flags: flags, x, x_std: sx, y, y_std: sy, cov_xy: c }
    }
}

prop_compose! {
    fn arb_object()(
        ids in (any::<u16>(), any::<u32>(), any::<u16>(), prop_oneof![0u8..=2, Just(255u8)],
                prop_oneof![0u8..=1, Just(255u8)], any::<u16>(),
                prop_oneof![0u8..=7, Just(255u8)]),
        pos in (f32_in(-1600.0, 1600.0), f32_in(0.0, 5.0), f32_in(-1600.0, 1600.0),
                f32_in(0.0, 5.0), f32_in(-1600.0, 1600.0), f32_in(0.0, 5.0), f32_in(-1.0, 1.0),
                f32_in(-std::f32::consts::PI, std::f32::consts::PI), f32_in(0.0, 1.0)),
        ex in (any::<u8>(), f32_in(0.0, 100.0), f32_in(-50.0, 50.0)),
        cls in proptest::array::uniform8(0u8..=100),
        drv in (any::<u8>(), any::<u8>()),
        dy in (arb_dyn(), arb_dyn(), arb_dyn(), arb_dyn()),
        rate in (any::<u8>(), f32_in(-2.0, 2.0), f32_in(0.0, 1.0)),
        shape in (any::<u32>(), any::<u8>(), f32_in(0.0, 30.0), f32_in(0.0, 2.0),
                  any::<u32>(), any::<u8>(), f32_in(0.0, 5.0), f32_in(0.0, 2.0)),
    ) -> Ars548Object {
        Ars548Object {
            status_sensor: ids.0, id: ids.1, age: ids.2, status_measurement: ids.3,
            status_movement: ids.4, position_invalid_flags: ids.5, position_reference: ids.6,
            x_m: pos.0, x_std_m: pos.1, y_m: pos.2, y_std_m: pos.3, z_m: pos.4, z_std_m: pos.5,
            position_cov_xy_m2: pos.6, orientation_rad: pos.7, orientation_std_rad: pos.8,
            existence_invalid_flags: ex.0, existence_probability_pct: ex.1, existence_ppv: ex.2,
            classes: ars548::Ars548Classes {
                car: cls[0], truck: cls[1], motorcycle: cls[2], bicycle: cls[3],
                pedestrian: cls[4], animal: cls[5], hazard: cls[6], unknown: cls[7],
                overdrivable: drv.0, underdrivable: drv.1,
            },
            abs_velocity: dy.0, rel_velocity: dy.1, abs_acceleration: dy.2, rel_acceleration: dy.3,
            orientation_rate_invalid_flags: rate.0, orientation_rate_radps: rate.1,
            orientation_rate_std_radps: rate.2,
            length: ars548::Ars548Shape { status: shape.0, invalid_flags: shape.1,
                                          mean_m: shape.2, std_m: shape.3 },
            width: ars548::Ars548Shape { status: shape.4, invalid_flags: shape.5,
                                         mean_m: shape.6, std_m: shape.7 },
        }
    }
}

prop_compose! {
    fn arb_detection()(
        a in (f32_in(-3.0, 3.0), f32_in(0.0, 1.0), any::<u8>(), f32_in(-3.0, 3.0),
              f32_in(0.0, 1.0), f32_in(0.0, 300.0), f32_in(0.0, 1.0), f32_in(-100.0, 100.0),
              f32_in(0.0, 1.0)),
        b in (any::<i8>(), any::<u16>(), 0u8..=100, any::<u8>(), 0u8..=100, any::<u16>(),
              0u8..=100, any::<u16>()),
    ) -> ars548::Ars548Detection {
        ars548::Ars548Detection {
            azimuth_rad: a.0, azimuth_std_rad: a.1, invalid_flags: a.2, elevation_rad: a.3,
            elevation_std_rad: a.4, range_m: a.5, range_std_m: a.6, range_rate_mps: a.7,
            range_rate_std_mps: a.8, rcs_dbm2: b.0, measurement_id: b.1,
            positive_predictive_value_pct: b.2, classification: b.3,
            multi_target_probability_pct: b.4, object_id: b.5, ambiguity_flag_pct: b.6,
            sort_index: b.7,
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn object_list_encode_decode_is_identity(
        objects in proptest::collection::vec(arb_object(), 0..=50),
        secs in any::<u32>(), ns in 0u32..1_000_000_000, sync in 1u8..=3,
        edq in any::<u32>(), extq in any::<u8>(),
    ) {
        let list = Ars548ObjectList {
            time: ars548::SensorTime { nanoseconds: ns, seconds: secs, sync_status: sync },
            event_data_qualifier: edq,
            extended_qualifier: extq,
            objects,
            ..Ars548ObjectList::default()
        };
        let bytes = ars548::encode_object_list(&list).unwrap();
        prop_assert_eq!(bytes.len(), ars548::OBJECT_LIST_LEN);
        prop_assert_eq!(ars548::decode_object_list(&bytes).unwrap(), list);
    }

    #[test]
    fn detection_list_encode_decode_is_identity(
        detections in proptest::collection::vec(arb_detection(), 0..=800),
        vmin in f32_in(-50.0, 0.0), vmax in f32_in(0.0, 50.0), status in any::<u8>(),
    ) {
        let list = ars548::Ars548DetectionList {
            detections,
            rad_vel_domain_min_mps: vmin,
            rad_vel_domain_max_mps: vmax,
            alignment_status: status,
            ..ars548::Ars548DetectionList::default()
        };
        let bytes = ars548::encode_detection_list(&list).unwrap();
        prop_assert_eq!(ars548::decode_detection_list(&bytes).unwrap(), list);
    }

    #[test]
    fn status_encode_decode_is_identity(body in proptest::collection::vec(any::<u8>(), 76)) {
        // Any status body decodes (its fields are raw) unless the nanoseconds are too big;
        // whatever decodes re-encodes to the same bytes.
        let mut bytes = vec![0, 0, 0x01, 0x7C, 0, 0, 0, 76];
        bytes.extend_from_slice(&body);
        if let Ok(s) = ars548::decode_status(&bytes) {
            prop_assert_eq!(ars548::encode_status(&s).unwrap(), bytes);
        }
    }

    #[test]
    fn legacy_status_encode_decode_is_identity(body in proptest::collection::vec(any::<u8>(), 61)) {
        // The legacy body has no time stamp to validate: every body decodes and re-encodes.
        let mut bytes = vec![0, 0, 0x01, 0x7C, 0, 0, 0, 61];
        bytes.extend_from_slice(&body);
        let s = ars548::decode_status(&bytes).unwrap();
        prop_assert_eq!(ars548::encode_status(&s).unwrap(), bytes);
    }

    #[test]
    fn radar_objects_survive_the_wire_within_f32(
        x in -1500.0..1500.0f64, y in -1500.0..1500.0f64, vx in -60.0..60.0f64,
        vy in -60.0..60.0f64, sx in 0.01..3.0f64, sy in 0.01..3.0f64, rho in -0.9..0.9f64,
        heading in -3.0..3.0f64, len in 0.5..25.0f64, id in any::<u32>(),
        class_ix in 0usize..4,
    ) {
        let class = [ObjectClass::Car, ObjectClass::Truck, ObjectClass::Motorcycle,
                     ObjectClass::Unknown][class_ix];
        let o = RadarObject {
            t: Timestamp::from_nanos(1_000_000_000),
            sensor: SensorId(0),
            object_id: id,
            position_m: [x, y],
            position_cov: [[sx * sx, rho * sx * sy], [rho * sx * sy, sy * sy]],
            velocity_mps: [vx, vy],
            velocity_cov: [[0.01, 0.0], [0.0, 0.01]],
            acceleration_mps2: Some([0.0, 0.0]),
            heading_rad: Some(heading),
            length_m: Some(len),
            width_m: Some(1.8),
            height_m: None,
            reference_point: ReferencePoint::RearCentre,
            class,
            existence_probability: Some(1.0),
        };
        let bytes = ars548::encode_radar_objects(o.t, std::slice::from_ref(&o)).unwrap();
        let back = &ars548::decode_object_list(&bytes).unwrap().radar_objects(SensorId(0))[0];
        // binary32 has a 24-bit significand: relative error <= 2^-24.
        let tol = |v: f64| v.abs() * 1.2e-7 + 1e-12;
        prop_assert!((back.position_m[0] - x).abs() <= tol(x));
        prop_assert!((back.position_m[1] - y).abs() <= tol(y));
        prop_assert!((back.velocity_mps[0] - vx).abs() <= tol(vx));
        prop_assert!((back.heading_rad.unwrap() - heading).abs() <= tol(heading));
        prop_assert!((back.position_cov[0][0] - sx * sx).abs() <= 4.0 * tol(sx * sx));
        prop_assert!((back.position_cov[0][1] - rho * sx * sy).abs() <= 4.0 * tol(sx * sy));
        prop_assert!((back.length_m.unwrap() - len).abs() <= tol(len));
        prop_assert_eq!(back.class, class);
        prop_assert_eq!(back.object_id, id);
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let _ = ars548::decode(&bytes);
        let _ = ars548::decode_object_list(&bytes);
        let _ = ars548::decode_detection_list(&bytes);
        let _ = ars548::decode_status(&bytes);
    }

    #[test]
    fn arbitrary_bodies_with_valid_headers_never_panic(
        method_ix in 0usize..3, seed in proptest::collection::vec(any::<u8>(), 64),
        count in any::<u8>(),
    ) {
        // Full-size datagrams with the right header and random content: reaches the record
        // decoders and validation rather than stopping at the length check.
        let (method, len) = [
            (ars548::METHOD_OBJECT_LIST, ars548::OBJECT_LIST_LEN),
            (ars548::METHOD_DETECTION_LIST, ars548::DETECTION_LIST_LEN),
            (ars548::METHOD_SENSOR_STATUS, ars548::STATUS_LEN),
        ][method_ix];
        let mut bytes: Vec<u8> = seed.iter().cycle().take(len).copied().collect();
        bytes[0..2].copy_from_slice(&[0, 0]);
        bytes[2..4].copy_from_slice(&method.to_be_bytes());
        bytes[4..8].copy_from_slice(&u32::try_from(len - 8).unwrap().to_be_bytes());
        if method == ars548::METHOD_OBJECT_LIST {
            bytes[50] = count % 51;
        }
        let _ = ars548::decode(&bytes);
    }
}
