//! Decoding cost: the real ARS548 object list (50 objects), a full ARS408 cycle (100 objects,
//! 301 CAN frames, over cannelloni), and a generic list of 50 objects.
#![expect(
    clippy::unwrap_used,
    missing_docs,
    reason = "bench code: a failed set-up should stop the bench; criterion's macros make undocumented items"
)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use trajx_core::support::shared_data;
use trajx_core::{SensorId, Timestamp};
use trajx_sensors::generic::{self, GenericObjectList};
use trajx_sensors::{RadarDecoder, RadarFormat, ars408, ars548};

fn benches(c: &mut Criterion) {
    let obj = std::fs::read(
        shared_data("radar/ars548/ars548_objectlist_method329.bin").expect("ARS548 capture"),
    )
    .unwrap();
    let det = std::fs::read(
        shared_data("radar/ars548/ars548_detectionlist_method336.bin").expect("ARS548 capture"),
    )
    .unwrap();
    let mut g = c.benchmark_group("ars548");
    g.throughput(Throughput::Elements(1));
    g.bench_function("decode_object_list_50", |b| {
        b.iter(|| ars548::decode_object_list(black_box(&obj)).unwrap());
    });
    g.bench_function("decode_object_list_to_radar_frame", |b| {
        b.iter(|| {
            ars548::decode_object_list(black_box(&obj))
                .unwrap()
                .to_radar_frame(SensorId(1))
        });
    });
    g.bench_function("decode_detection_list_308", |b| {
        b.iter(|| ars548::decode_detection_list(black_box(&det)).unwrap());
    });
    let list = ars548::decode_object_list(&obj).unwrap();
    g.bench_function("encode_object_list_50", |b| {
        b.iter(|| ars548::encode_object_list(black_box(&list)).unwrap());
    });
    g.finish();

    // A full ARS408 cycle: 100 objects with quality and extended records.
    let frame = list.to_radar_frame(SensorId(1));
    let objects: Vec<_> = (0..100)
        .map(|i| {
            let mut o = frame.objects[i % 50].clone();
            o.object_id = u32::try_from(i).unwrap();
            o
        })
        .collect();
    let cycle = ars408::Ars408Cycle::from_radar_objects(Timestamp::EPOCH, 1, &objects).unwrap();
    let can = ars408::encode_cycle(&cycle, 0).unwrap();
    assert_eq!(can.len(), 301);
    let dgrams: Vec<Vec<u8>> = can
        .chunks(100)
        .map(|c| ars408::encode_cannelloni(0, c).unwrap())
        .collect();
    let mut g = c.benchmark_group("ars408");
    g.throughput(Throughput::Elements(1));
    g.bench_function("assemble_cycle_100_objects_from_can_frames", |b| {
        b.iter(|| {
            let mut asm = ars408::Ars408Assembler::new(0);
            let mut n = 0;
            for f in &can {
                n += asm.push(black_box(f), Timestamp::EPOCH).unwrap().len();
            }
            assert_eq!(n, 1);
        });
    });
    g.bench_function("decode_cycle_100_objects_cannelloni_to_radar_frame", |b| {
        b.iter(|| {
            let mut d = RadarDecoder::new(
                RadarFormat::Ars408Cannelloni { can_sensor_id: 0 },
                SensorId(1),
            );
            let mut n = 0;
            for dg in &dgrams {
                n += d.push(black_box(dg), Timestamp::EPOCH).unwrap().len();
            }
            assert_eq!(n, 1);
        });
    });
    g.finish();

    let glist = GenericObjectList {
        t: Timestamp::from_nanos(1),
        sequence: 0,
        objects: frame.objects,
    };
    let gbytes = generic::encode(&glist).unwrap();
    let mut g = c.benchmark_group("generic");
    g.throughput(Throughput::Elements(1));
    g.bench_function("decode_50", |b| {
        b.iter(|| generic::decode(black_box(&gbytes)).unwrap());
    });
    g.finish();
}

criterion_group!(decode, benches);
criterion_main!(decode);
