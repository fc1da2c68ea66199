//! The ARS408 test vectors TV-408-1 .. TV-408-6 of `../shared/specs/ars408-can.md`, cycle
//! assembly, cannelloni framing, and the encode/decode laws.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use proptest::prelude::*;
use trajx_core::{ObjectClass, RadarObject, ReferencePoint, SensorId, Timestamp};
use trajx_sensors::DecodeError;
use trajx_sensors::ars408::{
    self, Ars408Assembler, Ars408Cycle, Ars408Message, Ars408Object, CanFrame, ObjectExtended,
    ObjectGeneral, ObjectQuality,
};

fn frame(id: u32, hex: &str) -> CanFrame {
    let data: Vec<u8> = hex
        .split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect();
    CanFrame::new(id, &data).unwrap()
}

#[track_caller]
fn close(a: f64, b: f64) {
    assert!((a - b).abs() < 1e-9, "{a} vs {b}");
}

#[test]
fn tv_408_1_status() {
    let f = frame(0x60A, "1E 12 34 10");
    let Ars408Message::Status(s) = ars408::decode_frame(&f).unwrap() else {
        panic!()
    };
    assert_eq!(
        (s.num_objects, s.meas_counter, s.interface_version),
        (30, 4660, 1)
    );
    assert_eq!(
        ars408::encode_frame(&Ars408Message::Status(s), 0).unwrap(),
        f
    );
}

#[test]
fn tv_408_2_general() {
    let f = frame(0x60B, "05 52 1B F9 7C A0 62 91");
    let Ars408Message::General(g) = ars408::decode_frame(&f).unwrap() else {
        panic!()
    };
    assert_eq!(g.id, 5);
    close(g.dist_long_m, 25.4);
    close(g.dist_lat_m, -1.2);
    close(g.vrel_long_mps, -3.5);
    close(g.vrel_lat_mps, 0.75);
    assert_eq!(g.dyn_prop, 2);
    close(g.rcs_dbm2, 8.5);
    assert_eq!(
        ars408::encode_frame(&Ars408Message::General(g), 0).unwrap(),
        f
    );
}

#[test]
fn tv_408_3_quality() {
    let f = frame(0x60C, "05 53 10 97 D2 60 E8");
    let Ars408Message::Quality(q) = ars408::decode_frame(&f).unwrap() else {
        panic!()
    };
    assert_eq!(q.id, 5);
    assert_eq!(
        (
            q.dist_long_rms,
            q.dist_lat_rms,
            q.vrel_long_rms,
            q.vrel_lat_rms
        ),
        (10, 12, 8, 9)
    );
    assert_eq!(
        (q.arel_long_rms, q.arel_lat_rms, q.orientation_rms),
        (15, 20, 19)
    );
    assert_eq!((q.prob_of_exist, q.meas_state), (7, 2));
    assert_eq!(ars408::RMS_LINEAR[10], 0.063);
    assert_eq!(ars408::RMS_ANGLE_DEG[19], 3.843);
    assert_eq!(
        ars408::encode_frame(&Ars408Message::Quality(q), 0).unwrap(),
        f
    );
}

#[test]
fn tv_408_4_extended() {
    let f = frame(0x60D, "05 83 4E 11 78 00 17 09");
    let Ars408Message::Extended(e) = ars408::decode_frame(&f).unwrap() else {
        panic!()
    };
    assert_eq!(e.id, 5);
    close(e.arel_long_mps2, 0.5);
    close(e.arel_lat_mps2, -0.25);
    assert_eq!(e.class, 1);
    close(e.orientation_deg, 12.0);
    close(e.length_m, 4.6);
    close(e.width_m, 1.8);
    assert_eq!(
        ars408::encode_frame(&Ars408Message::Extended(e), 0).unwrap(),
        f
    );
}

#[test]
fn tv_408_5_and_6_extremes() {
    let f = frame(0x60B, "FF 00 00 00 00 00 07 00");
    let Ars408Message::General(g) = ars408::decode_frame(&f).unwrap() else {
        panic!()
    };
    assert_eq!(g.id, 255);
    close(g.dist_long_m, -500.0);
    close(g.dist_lat_m, -204.6);
    close(g.vrel_long_mps, -128.0);
    close(g.vrel_lat_mps, -64.0);
    assert_eq!(g.dyn_prop, 7);
    close(g.rcs_dbm2, -64.0);
    assert_eq!(
        ars408::encode_frame(&Ars408Message::General(g), 0).unwrap(),
        f
    );
    let f = frame(0x60B, "00 FF FF FF FF FF E0 FF");
    let Ars408Message::General(g) = ars408::decode_frame(&f).unwrap() else {
        panic!()
    };
    close(g.dist_long_m, 1138.2);
    close(g.dist_lat_m, 204.8);
    close(g.vrel_long_mps, 127.75);
    close(g.vrel_lat_mps, 63.75);
    assert_eq!(g.dyn_prop, 0);
    close(g.rcs_dbm2, 63.5);
    assert_eq!(
        ars408::encode_frame(&Ars408Message::General(g), 0).unwrap(),
        f
    );
}

#[test]
fn bad_frames_are_typed_errors() {
    let short = frame(0x60B, "05 52 1B");
    assert!(matches!(
        ars408::decode_frame(&short),
        Err(DecodeError::BadDlc {
            can_id: 0x60B,
            dlc: 3,
            expected: 8
        })
    ));
    assert!(matches!(
        ars408::decode_frame(&frame(0x123, "00")),
        Err(DecodeError::UnknownMethod {
            method_id: 0x123,
            ..
        })
    ));
    // Sensor id 3 sends at 0x63B.
    assert_eq!(ars408::split_id(0x63B), Some((3, 0x60B)));
    assert_eq!(ars408::split_id(0x231), Some((3, 0x201)));
    assert_eq!(ars408::split_id(0x60E), None);
    let too_far = ObjectGeneral {
        dist_long_m: 2000.0,
        ..ObjectGeneral::default()
    };
    assert!(ars408::encode_frame(&Ars408Message::General(too_far), 0).is_err());
}

fn sample_objects(n: u32) -> Vec<RadarObject> {
    (0..n)
        .map(|i| RadarObject {
            t: Timestamp::from_nanos(5),
            sensor: SensorId(4),
            object_id: i * 3,
            position_m: [20.0 + 2.2 * f64::from(i), -3.4 + 0.2 * f64::from(i % 5)],
            position_cov: [[0.01, 0.0], [0.0, 0.04]],
            velocity_mps: [-22.5, 0.25],
            velocity_cov: [[0.0025, 0.0], [0.0, 0.01]],
            acceleration_mps2: Some([0.5, 0.0]),
            heading_rad: Some(std::f64::consts::PI - 0.01),
            length_m: Some(4.6),
            width_m: Some(1.8),
            height_m: None,
            reference_point: ReferencePoint::Centre,
            class: if i % 2 == 0 {
                ObjectClass::Car
            } else {
                ObjectClass::Truck
            },
            existence_probability: Some(0.95),
        })
        .collect()
}

#[test]
fn a_full_cycle_assembles_in_any_record_order() {
    let objects = sample_objects(40);
    let cycle = Ars408Cycle::from_radar_objects(Timestamp::from_nanos(7), 99, &objects).unwrap();
    let mut frames = ars408::encode_cycle(&cycle, 0).unwrap();
    assert_eq!(frames.len(), 1 + 3 * 40);
    // Quality and extended records matched by id, not by order: reverse them.
    frames[41..81].reverse();
    frames[81..].reverse();
    let mut asm = Ars408Assembler::new(0);
    let t = Timestamp::from_nanos(1_000);
    let mut out = Vec::new();
    for (i, f) in frames.iter().enumerate() {
        let got = asm.push(f, t).unwrap();
        if i + 1 < frames.len() {
            assert!(got.is_empty(), "cycle emitted early at frame {i}");
        }
        out.extend(got);
    }
    assert_eq!(out.len(), 1);
    let got = &out[0];
    assert_eq!(got.t, t, "stamped with the receipt time of the 0x60A");
    assert_eq!(got.status.meas_counter, 99);
    let frame = got.to_radar_frame(SensorId(4));
    assert_eq!(frame.objects.len(), 40);
    for (a, b) in objects.iter().zip(&frame.objects) {
        assert_eq!(a.object_id, b.object_id);
        for k in 0..2 {
            assert!((a.position_m[k] - b.position_m[k]).abs() <= 0.1 + 1e-9);
            assert!((a.velocity_mps[k] - b.velocity_mps[k]).abs() <= 0.125 + 1e-9);
        }
        assert_eq!(b.class, a.class);
        // Std 0.1 m -> smallest class covering it: 0.105.
        assert!((b.position_cov[0][0] - 0.105f64.powi(2)).abs() < 1e-12);
        assert!((b.heading_rad.unwrap() - a.heading_rad.unwrap()).abs() <= 0.2f64.to_radians());
        assert!((b.length_m.unwrap() - 4.6).abs() < 1e-9);
        assert_eq!(b.existence_probability, Some(0.99));
    }
    assert_eq!(asm.orphans(), 0);
}

#[test]
fn incomplete_cycles_close_on_the_next_status_and_radar_state_sets_expectations() {
    let objects = sample_objects(3);
    let cycle = Ars408Cycle::from_radar_objects(Timestamp::EPOCH, 1, &objects).unwrap();
    let frames = ars408::encode_cycle(&cycle, 2).unwrap();
    let mut asm = Ars408Assembler::new(2);
    // Only the status and the general records: nothing yet.
    for f in &frames[..4] {
        assert!(asm.push(f, Timestamp::from_nanos(1)).unwrap().is_empty());
    }
    // The next cycle's status closes it, with quality/extended missing.
    let next = &frames[0];
    let out = asm.push(next, Timestamp::from_nanos(2)).unwrap();
    assert_eq!(out.len(), 1);
    assert_eq!(out[0].objects.len(), 3);
    assert!(out[0].objects.iter().all(|o| o.quality.is_none()));
    // A radar state saying "no quality, no extended": general records complete a cycle.
    let state = ars408::RadarState {
        send_quality: false,
        send_ext_info: false,
        output_type: 1,
        sensor_id: 2,
        ..ars408::RadarState::default()
    };
    let sf = ars408::encode_frame(&Ars408Message::RadarState(state), 2).unwrap();
    assert_eq!(sf.id, 0x221);
    let Ars408Message::RadarState(back) = ars408::decode_frame(&sf).unwrap() else {
        panic!()
    };
    assert_eq!(back, state);
    assert!(asm.push(&sf, Timestamp::from_nanos(3)).unwrap().is_empty());
    let mut out = Vec::new();
    for f in &frames[1..4] {
        out.extend(asm.push(f, Timestamp::from_nanos(4)).unwrap());
    }
    assert_eq!(out.len(), 1);
    assert_eq!(out[0].t, Timestamp::from_nanos(2));
    // Frames of another sensor id are ignored; an empty cycle is emitted at once.
    let other = ars408::encode_cycle(&cycle, 5).unwrap();
    for f in &other {
        assert!(asm.push(f, Timestamp::from_nanos(5)).unwrap().is_empty());
    }
    let empty = Ars408Cycle::default();
    let f = ars408::encode_cycle(&empty, 2).unwrap();
    assert_eq!(asm.push(&f[0], Timestamp::from_nanos(6)).unwrap().len(), 1);
    // A stray record outside a cycle is counted, not fatal.
    assert!(
        asm.push(&frames[1], Timestamp::from_nanos(7))
            .unwrap()
            .is_empty()
    );
    assert_eq!(asm.orphans(), 1);
}

#[test]
fn cannelloni_round_trip_and_rejections() {
    let cycle = Ars408Cycle::from_radar_objects(Timestamp::EPOCH, 1, &sample_objects(5)).unwrap();
    let frames = ars408::encode_cycle(&cycle, 0).unwrap();
    let dgram = ars408::encode_cannelloni(17, &frames).unwrap();
    assert_eq!(&dgram[..5], &[2, 0, 17, 0, 16]);
    // 0x60A: id 4 bytes, len 1, 4 data bytes.
    assert_eq!(
        &dgram[5..14],
        &[
            0,
            0,
            0x06,
            0x0A,
            4,
            frames[0].data[0],
            frames[0].data[1],
            frames[0].data[2],
            frames[0].data[3]
        ]
    );
    let (seq, back) = ars408::decode_cannelloni(&dgram).unwrap();
    assert_eq!((seq, back), (17, frames.clone()));
    assert!(matches!(
        ars408::decode_cannelloni(&dgram[..dgram.len() - 1]),
        Err(DecodeError::Truncated { .. })
    ));
    let mut extra = dgram.clone();
    extra.push(0);
    assert!(matches!(
        ars408::decode_cannelloni(&extra),
        Err(DecodeError::WrongLength { .. })
    ));
    let mut v = dgram.clone();
    v[0] = 1;
    assert!(matches!(
        ars408::decode_cannelloni(&v),
        Err(DecodeError::UnsupportedVersion { version: 1, .. })
    ));
    // An FD frame and a remote frame in between are stepped over.
    let mut mixed = vec![2, 0, 0, 0, 3];
    mixed.extend_from_slice(&[0, 0, 0x01, 0x23, 0x80 | 12, 0x01]);
    mixed.extend_from_slice(&[0xAA; 12]);
    mixed.extend_from_slice(&[0x40, 0, 0x01, 0x23, 8]);
    mixed.extend_from_slice(&[0, 0, 0x06, 0x0A, 4, 0, 0, 1, 0x10]);
    let (_, got) = ars408::decode_cannelloni(&mixed).unwrap();
    assert_eq!(got, vec![frame(0x60A, "00 00 01 10")]);
}

prop_compose! {
    fn arb_general()(id in any::<u8>(), dl in 0u32..=0x1FFF, dt in 0u32..=0x7FF,
                     vl in 0u32..=0x3FF, vt in 0u32..=0x1FF, dp in 0u8..=7, rcs in 0u32..=0xFF)
                     -> ObjectGeneral {
        ObjectGeneral {
            id,
            dist_long_m: f64::from(dl) * 0.2 - 500.0,
            dist_lat_m: f64::from(dt) * 0.2 - 204.6,
            vrel_long_mps: f64::from(vl) * 0.25 - 128.0,
            vrel_lat_mps: f64::from(vt) * 0.25 - 64.0,
            dyn_prop: dp,
            rcs_dbm2: f64::from(rcs) * 0.5 - 64.0,
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn frames_round_trip_bit_exact(data in proptest::array::uniform8(any::<u8>()),
                                   base_ix in 0usize..5, sensor in 0u8..=7) {
        let (base, dlc) = [(0x60A, 4), (0x60B, 8), (0x60C, 7), (0x60D, 8), (0x201, 8)][base_ix];
        let id = base + 0x10 * u32::from(sensor);
        let f = CanFrame::new(id, &data[..dlc]).unwrap();
        let msg = ars408::decode_frame(&f).unwrap();
        let again = ars408::encode_frame(&msg, sensor).unwrap();
        // Unused bits are sent as zero: decoding the re-encoded frame gives the same message.
        prop_assert_eq!(ars408::decode_frame(&again).unwrap(), msg);
        prop_assert_eq!(ars408::encode_frame(&msg, sensor).unwrap(), again);
    }

    #[test]
    fn physical_values_survive_within_half_a_step(
        x in -500.0..1138.2f64, y in -204.6..204.8f64, vx in -128.0..127.75f64,
        vy in -64.0..63.75f64, ax in -10.0..10.47f64, ay in -2.5..2.61f64,
        or in -180.0..180.0f64, len in 0.0..51.0f64,
    ) {
        let g = ObjectGeneral { id: 1, dist_long_m: x, dist_lat_m: y, vrel_long_mps: vx,
                                vrel_lat_mps: vy, dyn_prop: 0, rcs_dbm2: 0.0 };
        let Ars408Message::General(b) = ars408::decode_frame(
            &ars408::encode_frame(&Ars408Message::General(g), 0).unwrap()).unwrap() else {
            panic!()
        };
        prop_assert!((b.dist_long_m - x).abs() <= 0.1 + 1e-9);
        prop_assert!((b.dist_lat_m - y).abs() <= 0.1 + 1e-9);
        prop_assert!((b.vrel_long_mps - vx).abs() <= 0.125 + 1e-9);
        prop_assert!((b.vrel_lat_mps - vy).abs() <= 0.125 + 1e-9);
        let e = ObjectExtended { id: 1, arel_long_mps2: ax, arel_lat_mps2: ay, class: 1,
                                 orientation_deg: or, length_m: len, width_m: len };
        let Ars408Message::Extended(b) = ars408::decode_frame(
            &ars408::encode_frame(&Ars408Message::Extended(e), 0).unwrap()).unwrap() else {
            panic!()
        };
        prop_assert!((b.arel_long_mps2 - ax).abs() <= 0.005 + 1e-9);
        prop_assert!((b.arel_lat_mps2 - ay).abs() <= 0.005 + 1e-9);
        prop_assert!((b.orientation_deg - or).abs() <= 0.2 + 1e-9);
        prop_assert!((b.length_m - len).abs() <= 0.1 + 1e-9);
    }

    #[test]
    fn cycles_round_trip_through_cannelloni(generals in proptest::collection::vec(arb_general(), 0..60),
                                            seq in any::<u8>(), counter in any::<u16>()) {
        // Distinct ids, as the radar sends.
        let mut seen = std::collections::BTreeSet::new();
        let objects: Vec<Ars408Object> = generals.into_iter()
            .filter(|g| seen.insert(g.id))
            .map(|g| Ars408Object {
                general: g,
                quality: Some(ObjectQuality { id: g.id, prob_of_exist: 5, meas_state: 2,
                                              ..ObjectQuality::default() }),
                extended: Some(ObjectExtended { id: g.id, class: 2, length_m: 10.0,
                                                ..ObjectExtended::default() }),
            })
            .collect();
        let cycle = Ars408Cycle {
            t: Timestamp::from_nanos(42),
            status: ars408::ObjectListStatus { num_objects: 0, meas_counter: counter,
                                               interface_version: 1 },
            objects,
        };
        let frames = ars408::encode_cycle(&cycle, 0).unwrap();
        let dgram = ars408::encode_cannelloni(seq, &frames).unwrap();
        let (s, back) = ars408::decode_cannelloni(&dgram).unwrap();
        prop_assert_eq!(s, seq);
        let mut asm = Ars408Assembler::new(0);
        let mut out = Vec::new();
        for f in &back {
            out.extend(asm.push(f, Timestamp::from_nanos(42)).unwrap());
        }
        prop_assert_eq!(out.len(), 1);
        let mut expected = cycle.clone();
        expected.status.num_objects = u8::try_from(cycle.objects.len()).unwrap();
        // Physical values pass through raw integers: compare re-encoded frames.
        prop_assert_eq!(ars408::encode_cycle(&out[0], 0).unwrap(),
                        ars408::encode_cycle(&expected, 0).unwrap());
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..200),
                                   id in 0u32..0x800) {
        let _ = ars408::decode_cannelloni(&bytes);
        let n = bytes.len().min(8);
        let f = CanFrame::new(id, &bytes[..n]).unwrap();
        let _ = ars408::decode_frame(&f);
        let mut asm = Ars408Assembler::new(0);
        let _ = asm.push(&f, Timestamp::EPOCH);
        // Valid header with random frames.
        let mut d = vec![2, 0, 0];
        d.extend_from_slice(&u16::try_from(bytes.len() / 5).unwrap().to_be_bytes());
        d.extend_from_slice(&bytes);
        if let Ok((_, frames)) = ars408::decode_cannelloni(&d) {
            for f in &frames {
                let _ = asm.push(f, Timestamp::EPOCH);
            }
        }
    }
}
