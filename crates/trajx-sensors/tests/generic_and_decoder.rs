//! The generic object-list datagram (laws, checksum checked by Python's zlib, rejections) and
//! the format-agnostic [`RadarDecoder`] on every format.

use proptest::prelude::*;
use trajx_core::support::{shared_data, test_python};
use trajx_core::{ObjectClass, RadarObject, ReferencePoint, SensorId, Timestamp};
use trajx_sensors::generic::{self, GenericObjectList};
use trajx_sensors::{DecodeError, RadarDecoder, RadarFormat, ars408, ars548};

fn car(i: u32, t: Timestamp) -> RadarObject {
    RadarObject {
        t,
        sensor: SensorId(0),
        object_id: i,
        position_m: [30.0 + f64::from(i), 1.5],
        position_cov: [[0.04, 0.01], [0.01, 0.25]],
        velocity_mps: [-20.0, 0.5],
        velocity_cov: [[0.01, 0.0], [0.0, 0.04]],
        acceleration_mps2: Some([0.25, 0.0]),
        heading_rad: Some(3.0),
        length_m: Some(4.5),
        width_m: Some(1.75),
        height_m: None,
        reference_point: ReferencePoint::RearLeft,
        class: ObjectClass::Bus,
        existence_probability: None,
    }
}

#[test]
fn generic_crc_matches_zlib() {
    let t = Timestamp::from_nanos(1_765_000_000_000_000_001);
    let list = GenericObjectList {
        t,
        sequence: 9,
        objects: (0..5).map(|i| car(i, t)).collect(),
    };
    let bytes = generic::encode(&list).unwrap();
    assert_eq!(bytes.len(), 28 + 76 * 5);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("g.bin");
    std::fs::write(&path, &bytes).unwrap();
    let out = std::process::Command::new(test_python().expect("test Python"))
        .args([
            "-c",
            "import sys,zlib,struct;b=open(sys.argv[1],'rb').read();\
             print(zlib.crc32(b[:-4])==struct.unpack('>I',b[-4:])[0], \
             struct.unpack('>IHHqIH',b[:22]))",
        ])
        .arg(&path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(
        text.trim(),
        "True (1415073612, 1, 0, 1765000000000000001, 9, 5)",
        "Python's independent reading of the header"
    );
    // Values pass through binary32: the decoded list re-encodes to the same bytes.
    let back = generic::decode(&bytes).unwrap();
    assert_eq!(back.objects.len(), 5);
    assert_eq!(generic::encode(&back).unwrap(), bytes);
}

#[test]
fn generic_rejections_are_typed() {
    let t = Timestamp::from_nanos(5);
    let list = GenericObjectList {
        t,
        sequence: 0,
        objects: vec![car(1, t)],
    };
    let good = generic::encode(&list).unwrap();
    let mut crc = good.clone();
    crc[30] ^= 1;
    assert!(matches!(
        generic::decode(&crc),
        Err(DecodeError::BadChecksum { .. })
    ));
    let mut magic = good.clone();
    magic[0] = b'X';
    assert!(matches!(
        generic::decode(&magic),
        Err(DecodeError::BadMagic { .. })
    ));
    let mut version = good.clone();
    version[5] = 2;
    assert!(matches!(
        generic::decode(&version),
        Err(DecodeError::UnsupportedVersion { version: 2, .. })
    ));
    assert!(matches!(
        generic::decode(&good[..good.len() - 1]),
        Err(DecodeError::WrongLength { .. })
    ));
    assert!(matches!(
        generic::decode(&good[..10]),
        Err(DecodeError::Truncated { .. })
    ));
    let mut bad = list.clone();
    bad.objects[0].position_cov = [[1.0, 5.0], [5.0, 1.0]];
    assert!(generic::encode(&bad).is_err());
    let mut nan = list;
    nan.objects[0].position_m[0] = f64::NAN;
    assert!(generic::encode(&nan).is_err());
}

#[test]
fn decoder_handles_every_format() {
    // ARS548: the real capture (sync OK: sensor time).
    let bytes = std::fs::read(
        shared_data("radar/ars548/ars548_objectlist_method329.bin").expect("ARS548 capture"),
    )
    .unwrap();
    let mut d = RadarDecoder::new(RadarFormat::Ars548, SensorId(9));
    let received = Timestamp::from_nanos(1_708_578_204_199_326_753);
    let frames = d.push(&bytes, received).unwrap();
    assert_eq!(frames.len(), 1);
    assert_eq!(
        frames[0].t,
        Timestamp::from_nanos(1_708_578_203_955_760_000)
    );
    assert_eq!(frames[0].sensor, SensorId(9));
    assert_eq!(frames[0].objects.len(), 50);
    let det = std::fs::read(
        shared_data("radar/ars548/ars548_detectionlist_method336.bin").expect("ARS548 capture"),
    )
    .unwrap();
    assert!(d.push(&det, received).unwrap().is_empty());
    assert!(d.push(&bytes[..100], received).is_err());
    // A never-synchronised sensor: receipt time.
    let mut unsynced = bytes.clone();
    unsynced[44] = 2;
    let f = d.push(&unsynced, received).unwrap();
    assert_eq!(f[0].t, received);
    assert_eq!(f[0].objects[0].t, received);
    // ARS408 over cannelloni, one cycle split over two datagrams.
    let t = Timestamp::from_nanos(1);
    let objs: Vec<RadarObject> = (0..10).map(|i| car(i, t)).collect();
    let cycle = ars408::Ars408Cycle::from_radar_objects(t, 3, &objs).unwrap();
    let can = ars408::encode_cycle(&cycle, 1).unwrap();
    let a = ars408::encode_cannelloni(0, &can[..15]).unwrap();
    let b = ars408::encode_cannelloni(1, &can[15..]).unwrap();
    let mut d = RadarDecoder::new(
        RadarFormat::Ars408Cannelloni { can_sensor_id: 1 },
        SensorId(2),
    );
    assert!(d.push(&a, Timestamp::from_nanos(10)).unwrap().is_empty());
    let frames = d.push(&b, Timestamp::from_nanos(11)).unwrap();
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].t, Timestamp::from_nanos(10));
    assert_eq!(frames[0].objects.len(), 10);
    assert_eq!(
        frames[0].objects[3].class,
        ObjectClass::Truck,
        "bus goes as truck"
    );
    // Generic.
    let list = GenericObjectList {
        t: Timestamp::from_nanos(77),
        sequence: 1,
        objects: objs,
    };
    let mut d = RadarDecoder::new(RadarFormat::Generic, SensorId(5));
    let frames = d
        .push(&generic::encode(&list).unwrap(), Timestamp::from_nanos(99))
        .unwrap();
    assert_eq!(frames[0].t, Timestamp::from_nanos(77));
    assert!(frames[0].objects.iter().all(|o| o.sensor == SensorId(5)));
    assert_eq!(d.last_sensor_time(), Some(Timestamp::from_nanos(77)));
    let _ = ars548::MULTICAST_GROUP;
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn generic_round_trips_within_f32(
        n in 0usize..40, x in -1000.0..1000.0f64, s in 0.01..3.0f64, rho in -0.95..0.95f64,
        h in proptest::option::of(-3.0..3.0f64), len in proptest::option::of(0.0..30.0f64),
        ex in proptest::option::of(0.0..1.0f64), rp in 0usize..9, cl in 0usize..5,
        t in any::<i64>(), seq in any::<u32>(),
    ) {
        let rps = [ReferencePoint::Centre, ReferencePoint::FrontCentre, ReferencePoint::FrontLeft,
                   ReferencePoint::FrontRight, ReferencePoint::RearCentre, ReferencePoint::RearLeft,
                   ReferencePoint::RearRight, ReferencePoint::LeftCentre,
                   ReferencePoint::RightCentre];
        let t = Timestamp::from_nanos(t);
        let objects: Vec<RadarObject> = (0..n).map(|i| {
            let mut o = car(u32::try_from(i).unwrap(), t);
            o.position_m = [x, -x / 2.0];
            o.position_cov = [[s * s, rho * s * 0.5], [rho * s * 0.5, 0.25]];
            o.heading_rad = h;
            o.length_m = len;
            o.existence_probability = ex;
            o.reference_point = rps[rp];
            o.class = ObjectClass::ALL[cl];
            o
        }).collect();
        let list = GenericObjectList { t, sequence: seq, objects };
        let back = generic::decode(&generic::encode(&list).unwrap()).unwrap();
        prop_assert_eq!(back.t, list.t);
        prop_assert_eq!(back.sequence, seq);
        prop_assert_eq!(back.objects.len(), n);
        let tol = |v: f64| v.abs() * 1.2e-7 + 1e-12;
        for (a, b) in list.objects.iter().zip(&back.objects) {
            prop_assert!((a.position_m[0] - b.position_m[0]).abs() <= tol(x));
            prop_assert!((a.position_cov[0][1] - b.position_cov[0][1]).abs() <= tol(s));
            prop_assert_eq!(a.heading_rad.is_some(), b.heading_rad.is_some());
            prop_assert_eq!(a.length_m.is_some(), b.length_m.is_some());
            match (a.existence_probability, b.existence_probability) {
                (Some(p), Some(q)) => prop_assert!((p - q).abs() <= 0.005 + 1e-12),
                (None, None) => {}
                other => prop_assert!(false, "existence {:?}", other),
            }
            prop_assert_eq!(a.reference_point, b.reference_point);
            prop_assert_eq!(a.class, b.class);
            prop_assert_eq!(a.object_id, b.object_id);
        }
    }

    #[test]
    fn arbitrary_bytes_never_panic_any_format(bytes in proptest::collection::vec(any::<u8>(), 0..600),
                                              with_header in any::<bool>()) {
        let mut data = bytes;
        if with_header && data.len() >= 28 {
            // A valid generic header, count matching the size, then a correct CRC over the
            // random records: reaches the record validation.
            let n = (data.len() - 28) / 76;
            data.truncate(28 + 76 * n);
            data[0..4].copy_from_slice(&generic::MAGIC.to_be_bytes());
            data[4..6].copy_from_slice(&1u16.to_be_bytes());
            data[20..22].copy_from_slice(&u16::try_from(n).unwrap().to_be_bytes());
            let end = data.len() - 4;
            let crc = crc32fast::hash(&data[..end]);
            data[end..].copy_from_slice(&crc.to_be_bytes());
        }
        let _ = generic::decode(&data);
        for format in [RadarFormat::Ars548, RadarFormat::Ars408Cannelloni { can_sensor_id: 0 },
                       RadarFormat::Generic] {
            let mut d = RadarDecoder::new(format, SensorId(0));
            let _ = d.push(&data, Timestamp::EPOCH);
        }
    }
}
