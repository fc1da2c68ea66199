//! The SocketCAN reader on a virtual CAN interface: ARS408 cycles written to `vcan0` by a second
//! socket arrive complete and in order, and foreign frames are counted, not delivered.
//!
//! Needs a kernel with `AF_CAN` and `vcan` and an interface set up as root:
//! `ip link add dev vcan0 type vcan && ip link set up vcan0`. The machine this crate is built
//! and checked on has no `AF_CAN` at all (socket(2) returns EAFNOSUPPORT), so the test is
//! ignored by default; run it with `cargo test -p trajx-sensors --features socketcan --test
//! socketcan_vcan -- --ignored` on a host that has the interface.
//!
//! In paused (virtual) time on a current-thread runtime, like the UDP loopback tests: the
//! pause after each cycle and the receive timeout end only once the reader is idle, so they
//! wait for the reader rather than for the clock.
#![cfg(feature = "socketcan")]

use std::time::Duration;

use socketcan::{EmbeddedFrame, StandardId};
use tokio::sync::{mpsc, oneshot};
use trajx_core::{ObjectClass, RadarObject, ReferencePoint, SensorId, Timestamp};
use trajx_sensors::ars408;
use trajx_sensors::can::{SocketCanConfig, SocketCanReceiver};

fn objects(cycle: u32, n: u32) -> Vec<RadarObject> {
    (0..n)
        .map(|i| RadarObject {
            t: Timestamp::EPOCH,
            sensor: SensorId(0),
            object_id: i,
            position_m: [10.0 + f64::from(i), f64::from(cycle % 7) - 3.0],
            position_cov: [[0.04, 0.0], [0.0, 0.09]],
            velocity_mps: [-15.0, 0.0],
            velocity_cov: [[0.01, 0.0], [0.0, 0.01]],
            acceleration_mps2: None,
            heading_rad: Some(3.1),
            length_m: Some(4.5),
            width_m: Some(1.8),
            height_m: None,
            reference_point: ReferencePoint::Centre,
            class: ObjectClass::Car,
            existence_probability: Some(1.0),
        })
        .collect()
}

#[tokio::test(start_paused = true)]
#[ignore = "needs a vcan0 interface (ip link add dev vcan0 type vcan && ip link set up vcan0)"]
async fn ars408_cycles_on_vcan_arrive_complete_and_in_order() {
    let rx = SocketCanReceiver::open(SocketCanConfig::new("vcan0", 0, SensorId(3)))
        .expect("vcan0 (see the module docs for the set-up)");
    let stats = rx.stats();
    let (tx, mut cycles) = mpsc::channel(256);
    let (stop, stopped) = oneshot::channel::<()>();
    let task = tokio::spawn(rx.run(tx, stopped));
    let writer = socketcan::tokio::CanSocket::open("vcan0").unwrap();
    const N: u32 = 50;
    for i in 0..N {
        let objs = objects(i, 1 + i % 30);
        let cycle = ars408::Ars408Cycle::from_radar_objects(
            Timestamp::EPOCH,
            u16::try_from(i).unwrap(),
            &objs,
        )
        .unwrap();
        for f in ars408::encode_cycle(&cycle, 0).unwrap() {
            let id = StandardId::new(u16::try_from(f.id).unwrap()).unwrap();
            writer
                .write_frame(socketcan::CanFrame::new(id, f.payload()).unwrap())
                .await
                .unwrap();
        }
        // A frame of another radar (CAN sensor id 1) in between: read, not delivered.
        let other = StandardId::new(0x61B).unwrap();
        writer
            .write_frame(socketcan::CanFrame::new(other, &[0; 8]).unwrap())
            .await
            .unwrap();
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    let mut got = Vec::new();
    while got.len() < N as usize {
        let c = tokio::time::timeout(Duration::from_secs(5), cycles.recv())
            .await
            .expect("a cycle (virtual time: nothing more arrives)")
            .expect("the reader is running");
        got.push(c);
    }
    for (i, c) in (0..N).zip(&got) {
        assert_eq!(c.frame.objects.len() as u32, 1 + i % 30, "cycle {i}");
        assert!((c.frame.objects[0].position_m[1] - (f64::from(i % 7) - 3.0)).abs() < 0.1 + 1e-9);
    }
    assert!(got.windows(2).all(|w| w[0].frame.t <= w[1].frame.t));
    let s = stats.snapshot();
    assert_eq!((s.delivered, s.malformed, s.dropped), (u64::from(N), 0, 0));
    stop.send(()).unwrap();
    task.await.unwrap().unwrap();
}
