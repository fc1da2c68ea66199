//! The UDP receiver on loopback: ARS548 and ARS408-over-cannelloni cycles arrive complete and in
//! order (unicast and multicast); malformed and foreign datagrams are counted and do not disturb
//! the good ones; a full channel drops the newest frames and counts them.
//!
//! The tests run on a current-thread runtime in paused (virtual) time, so they do not depend on
//! the machine's speed: a virtual sleep or timeout ends only once every task is idle, that is
//! once the receiver has read every datagram already sent over loopback. `pace` therefore
//! waits for the receiver rather than for the clock, and a timeout means that nothing more
//! will arrive, never that a loaded machine was slow.
#![cfg(feature = "udp")]
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::time::Duration;

use tokio::net::UdpSocket;
use tokio::sync::{mpsc, oneshot};
use trajx_core::{ObjectClass, RadarObject, ReferencePoint, SensorId, Timestamp};
use trajx_sensors::udp::{MulticastConfig, ReceivedFrame, Receiver, ReceiverConfig};
use trajx_sensors::{RadarFormat, ars408, ars548};

const LOCAL: IpAddr = IpAddr::V4(Ipv4Addr::LOCALHOST);

fn objects(cycle: u32, n: u32, t: Timestamp) -> Vec<RadarObject> {
    (0..n)
        .map(|i| RadarObject {
            t,
            sensor: SensorId(0),
            object_id: cycle * 100 + i,
            position_m: [10.0 + f64::from(i), f64::from(cycle % 7) - 3.0],
            position_cov: [[0.04, 0.0], [0.0, 0.09]],
            velocity_mps: [-15.0, 0.0],
            velocity_cov: [[0.01, 0.0], [0.0, 0.01]],
            acceleration_mps2: None,
            heading_rad: Some(3.1),
            length_m: Some(4.5),
            width_m: Some(1.8),
            height_m: None,
            reference_point: ReferencePoint::RearCentre,
            class: ObjectClass::Car,
            existence_probability: Some(1.0),
        })
        .collect()
}

fn cycle_time(i: u32) -> Timestamp {
    Timestamp::from_nanos(1_765_000_000_000_000_000 + i64::from(i) * 50_000_000)
}

fn config(format: RadarFormat, allowed: Vec<IpAddr>) -> ReceiverConfig {
    ReceiverConfig {
        bind: SocketAddr::new(LOCAL, 0),
        multicast: None,
        allowed_sources: allowed,
        recv_buffer_bytes: trajx_sensors::udp::DEFAULT_RECV_BUFFER_BYTES,
        format,
        sensor: SensorId(7),
        invalid_objects: trajx_sensors::InvalidObjectPolicy::RejectDatagram,
    }
}

struct Running {
    addr: SocketAddr,
    stats: std::sync::Arc<trajx_sensors::udp::ReceiverStats>,
    rx: mpsc::Receiver<ReceivedFrame>,
    stop: oneshot::Sender<()>,
    task: tokio::task::JoinHandle<Result<(), trajx_sensors::udp::ReceiverError>>,
}

fn start(cfg: ReceiverConfig, capacity: usize) -> Running {
    let receiver = Receiver::bind(cfg).unwrap();
    let addr = receiver.local_addr().unwrap();
    let stats = receiver.stats();
    let (tx, rx) = mpsc::channel(capacity);
    let (stop, stop_rx) = oneshot::channel::<()>();
    let task = tokio::spawn(receiver.run(tx, async move {
        let _ = stop_rx.await;
    }));
    Running {
        addr,
        stats,
        rx,
        stop,
        task,
    }
}

async fn recv_n(rx: &mut mpsc::Receiver<ReceivedFrame>, n: usize) -> Vec<ReceivedFrame> {
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let f = tokio::time::timeout(Duration::from_secs(10), rx.recv())
            .await
            .expect("timed out waiting for radar frames")
            .expect("receiver closed the channel");
        out.push(f);
    }
    out
}

/// Waits (in virtual time) until the receiver has read every datagram sent so far, so the
/// socket's receive buffer never holds more than one burst.
async fn pace() {
    tokio::time::sleep(Duration::from_micros(300)).await;
}

#[tokio::test(start_paused = true)]
async fn ars548_object_lists_arrive_complete_and_in_order() {
    let run = start(config(RadarFormat::Ars548, vec![LOCAL]), 512);
    let sender = UdpSocket::bind((LOCAL, 0)).await.unwrap();
    const N: u32 = 200;
    for i in 0..N {
        let t = cycle_time(i);
        let dgram = ars548::encode_radar_objects(t, &objects(i, 1 + i % 50, t)).unwrap();
        assert_eq!(dgram.len(), 9401);
        sender.send_to(&dgram, run.addr).await.unwrap();
        pace().await;
    }
    let mut rx = run.rx;
    let got = recv_n(&mut rx, N as usize).await;
    for (i, f) in (0..N).zip(&got) {
        assert_eq!(f.frame.t, cycle_time(i), "cycle {i} out of order");
        assert_eq!(f.frame.sensor, SensorId(7));
        assert_eq!(f.frame.objects.len() as u32, 1 + i % 50);
        assert_eq!(f.frame.objects[0].object_id, i * 100);
        assert_eq!(f.source.ip(), LOCAL);
    }
    let s = run.stats.snapshot();
    assert_eq!(
        (s.received, s.delivered, s.malformed, s.rejected, s.dropped),
        (u64::from(N), u64::from(N), 0, 0, 0)
    );
    // The frames carry the sensor time (synthetic, in the past): receipt - sensor > 0.
    assert!(s.offset_min_ns.unwrap() > 0 && s.offset_max_ns >= s.offset_min_ns);
    run.stop.send(()).unwrap();
    run.task.await.unwrap().unwrap();
}

#[tokio::test(start_paused = true)]
async fn ars408_cycles_over_cannelloni_arrive_complete_and_in_order() {
    let run = start(
        config(RadarFormat::Ars408Cannelloni { can_sensor_id: 0 }, vec![]),
        512,
    );
    let sender = UdpSocket::bind((LOCAL, 0)).await.unwrap();
    const N: u32 = 100;
    let mut seq = 0u8;
    for i in 0..N {
        let t = cycle_time(i);
        let objs: Vec<RadarObject> = objects(i, 1 + i % 60, t)
            .into_iter()
            .map(|mut o| {
                o.object_id %= 100;
                o
            })
            .collect();
        let cycle =
            ars408::Ars408Cycle::from_radar_objects(t, u16::try_from(i).unwrap(), &objs).unwrap();
        let frames = ars408::encode_cycle(&cycle, 0).unwrap();
        // As cannelloni aggregates: a few datagrams per cycle.
        for chunk in frames.chunks(50) {
            let d = ars408::encode_cannelloni(seq, chunk).unwrap();
            seq = seq.wrapping_add(1);
            sender.send_to(&d, run.addr).await.unwrap();
            pace().await;
        }
    }
    let mut rx = run.rx;
    let got = recv_n(&mut rx, N as usize).await;
    let mut last_t = Timestamp::EPOCH;
    for (i, f) in (0..N).zip(&got) {
        assert_eq!(f.frame.objects.len() as u32, 1 + i % 60, "cycle {i}");
        assert!(f.frame.t >= last_t, "receipt-stamped cycles in order");
        last_t = f.frame.t;
        assert!((f.frame.objects[0].position_m[1] - (f64::from(i % 7) - 3.0)).abs() < 0.1 + 1e-9);
    }
    let s = run.stats.snapshot();
    assert_eq!((s.delivered, s.malformed, s.dropped), (u64::from(N), 0, 0));
    run.stop.send(()).unwrap();
    run.task.await.unwrap().unwrap();
}

#[tokio::test(start_paused = true)]
async fn malformed_and_foreign_datagrams_are_counted_and_good_ones_still_arrive() {
    let run = start(config(RadarFormat::Ars548, vec![LOCAL]), 512);
    let good = UdpSocket::bind((LOCAL, 0)).await.unwrap();
    let foreign = UdpSocket::bind((Ipv4Addr::new(127, 0, 0, 2), 0))
        .await
        .unwrap();
    const N: u32 = 60;
    let (mut n_bad, mut n_foreign) = (0u64, 0u64);
    let mut garbage_seed = 0x1234_5678u32;
    for i in 0..N {
        let t = cycle_time(i);
        let dgram = ars548::encode_radar_objects(t, &objects(i, 3, t)).unwrap();
        good.send_to(&dgram, run.addr).await.unwrap();
        pace().await;
        match i % 4 {
            0 => {
                // Random bytes.
                let junk: Vec<u8> = (0..(100 + i * 37))
                    .map(|_| {
                        garbage_seed = garbage_seed.wrapping_mul(1_664_525).wrapping_add(1);
                        (garbage_seed >> 24) as u8
                    })
                    .collect();
                good.send_to(&junk, run.addr).await.unwrap();
                n_bad += 1;
            }
            1 => {
                // Truncated object list.
                good.send_to(&dgram[..9000], run.addr).await.unwrap();
                n_bad += 1;
            }
            2 => {
                // A valid datagram from a source outside the allow-list.
                foreign.send_to(&dgram, run.addr).await.unwrap();
                n_foreign += 1;
            }
            _ => {
                // An ARS408 cannelloni datagram to an ARS548 receiver.
                let c = ars408::encode_cannelloni(0, &[]).unwrap();
                good.send_to(&c, run.addr).await.unwrap();
                n_bad += 1;
            }
        }
        pace().await;
    }
    let mut rx = run.rx;
    let got = recv_n(&mut rx, N as usize).await;
    for (i, f) in (0..N).zip(&got) {
        assert_eq!(f.frame.t, cycle_time(i));
        assert_eq!(f.frame.objects[0].object_id, i * 100);
    }
    // Nothing else arrives (virtual time: the timeout ends once the receiver is idle, after it
    // has read and counted every datagram).
    assert!(
        tokio::time::timeout(Duration::from_millis(200), rx.recv())
            .await
            .is_err()
    );
    let s = run.stats.snapshot();
    assert_eq!(s.received, u64::from(N) + n_bad + n_foreign);
    assert_eq!(s.rejected, n_foreign);
    assert_eq!(s.malformed, n_bad);
    assert_eq!((s.delivered, s.dropped), (u64::from(N), 0));
    run.stop.send(()).unwrap();
    run.task.await.unwrap().unwrap();
}

#[tokio::test(start_paused = true)]
async fn a_full_channel_drops_the_newest_and_counts_them() {
    let run = start(config(RadarFormat::Ars548, vec![]), 4);
    let sender = UdpSocket::bind((LOCAL, 0)).await.unwrap();
    for i in 0..20 {
        let t = cycle_time(i);
        let d = ars548::encode_radar_objects(t, &objects(i, 1, t)).unwrap();
        sender.send_to(&d, run.addr).await.unwrap();
        pace().await;
    }
    // The receiver has read all 20 (each `pace` waited for it).
    let s = run.stats.snapshot();
    assert_eq!((s.received, s.delivered, s.dropped), (20, 4, 16));
    let mut rx = run.rx;
    let got = recv_n(&mut rx, 4).await;
    let ts: Vec<Timestamp> = got.iter().map(|f| f.frame.t).collect();
    assert_eq!(
        ts,
        (0..4).map(cycle_time).collect::<Vec<_>>(),
        "oldest kept"
    );
    // Closing the consumer stops the receiver at its next frame.
    drop(rx);
    let t = cycle_time(99);
    let d = ars548::encode_radar_objects(t, &objects(99, 1, t)).unwrap();
    sender.send_to(&d, run.addr).await.unwrap();
    tokio::time::timeout(Duration::from_secs(5), run.task)
        .await
        .expect("receiver stops when the consumer is gone")
        .unwrap()
        .unwrap();
}

#[tokio::test(start_paused = true)]
async fn multicast_on_loopback() {
    // The ARS548's group on a free port, joined on the loopback interface.
    let probe = std::net::UdpSocket::bind((LOCAL, 0)).unwrap();
    let port = probe.local_addr().unwrap().port();
    drop(probe);
    let group = Ipv4Addr::new(224, 0, 2, 2);
    let cfg = ReceiverConfig {
        bind: SocketAddr::from(([0, 0, 0, 0], port)),
        multicast: Some(MulticastConfig {
            group,
            interface: Ipv4Addr::LOCALHOST,
        }),
        ..config(RadarFormat::Ars548, vec![LOCAL])
    };
    let run = start(cfg, 64);
    let sender = socket2::Socket::new(
        socket2::Domain::IPV4,
        socket2::Type::DGRAM,
        Some(socket2::Protocol::UDP),
    )
    .unwrap();
    sender.set_multicast_if_v4(&Ipv4Addr::LOCALHOST).unwrap();
    sender.set_multicast_loop_v4(true).unwrap();
    sender.bind(&SocketAddr::new(LOCAL, 0).into()).unwrap();
    let dest: socket2::SockAddr = SocketAddr::new(IpAddr::V4(group), port).into();
    for i in 0..20 {
        let t = cycle_time(i);
        let d = ars548::encode_radar_objects(t, &objects(i, 5, t)).unwrap();
        sender.send_to(&d, &dest).unwrap();
        pace().await;
    }
    let mut rx = run.rx;
    let got = recv_n(&mut rx, 20).await;
    for (i, f) in (0..20).zip(&got) {
        assert_eq!(f.frame.t, cycle_time(i));
    }
    run.stop.send(()).unwrap();
    run.task.await.unwrap().unwrap();
}

/// Camera detection frames get the radars' allow-list: a foreign source is counted as
/// `rejected`, apart from `malformed` datagrams, and neither reaches the channel. The last
/// datagram sent is a good frame from the allowed source, so once it has arrived every earlier
/// datagram has been counted (one socket, read in order): no waiting on the clock.
#[tokio::test(start_paused = true)]
async fn camera_frames_from_foreign_sources_are_rejected_apart_from_malformed_ones() {
    use trajx_core::DetectionFrame;
    use trajx_sensors::udp::{DetectionReceiver, ReceivedDetections};

    let receiver = DetectionReceiver::bind(SocketAddr::new(LOCAL, 0), SensorId(3))
        .await
        .unwrap()
        .with_allowed_sources(vec![LOCAL]);
    let addr = receiver.local_addr().unwrap();
    let stats = receiver.stats();
    let (tx, mut rx) = mpsc::channel::<ReceivedDetections>(64);
    let (stop, stop_rx) = oneshot::channel::<()>();
    let task = tokio::spawn(receiver.run(tx, async move {
        let _ = stop_rx.await;
    }));
    let good = UdpSocket::bind((LOCAL, 0)).await.unwrap();
    let foreign = UdpSocket::bind((Ipv4Addr::new(127, 0, 0, 2), 0))
        .await
        .unwrap();
    let frame = |i: u32| {
        serde_json::to_vec(&DetectionFrame {
            t: cycle_time(i),
            sensor: SensorId(9),
            detections: Vec::new(),
        })
        .unwrap()
    };
    const N: u32 = 20;
    for i in 0..N {
        foreign.send_to(&frame(i), addr).await.unwrap();
        good.send_to(b"{\"not\": \"a frame\"}", addr).await.unwrap();
        good.send_to(&frame(i), addr).await.unwrap();
    }
    for i in 0..N {
        let got = tokio::time::timeout(Duration::from_secs(10), rx.recv())
            .await
            .expect("timed out waiting for camera frames")
            .expect("receiver closed the channel");
        assert_eq!(got.frame.t, cycle_time(i));
        assert_eq!(got.frame.sensor, SensorId(3));
        assert_eq!(got.source.ip(), LOCAL);
    }
    let s = stats.snapshot();
    assert_eq!(s.received, u64::from(3 * N));
    assert_eq!(s.rejected, u64::from(N));
    assert_eq!(s.malformed, u64::from(N));
    assert_eq!((s.delivered, s.dropped), (u64::from(N), 0));
    stop.send(()).unwrap();
    task.await.unwrap().unwrap();
}

/// Datagrams the kernel drops (a receive buffer overrun) are visible: a receiver with the
/// smallest buffer that nobody reads from overflows, and `udp_kernel_drops` reads its drops.
#[cfg(target_os = "linux")]
#[tokio::test(start_paused = true)]
async fn kernel_drops_of_an_overrun_socket_are_read() {
    let mut cfg = config(RadarFormat::Ars548, vec![]);
    cfg.recv_buffer_bytes = 1; // the kernel rounds it up to its minimum (a few kB)
    let receiver = Receiver::bind(cfg).unwrap();
    let addr = receiver.local_addr().unwrap();
    let inode = receiver.socket_inode().expect("a socket inode on Linux");
    assert_eq!(trajx_sensors::udp::udp_kernel_drops(inode), Some(0));
    let sender = std::net::UdpSocket::bind((LOCAL, 0)).unwrap();
    let payload = [0u8; 1000];
    for _ in 0..200 {
        sender.send_to(&payload, addr).unwrap();
    }
    let drops = trajx_sensors::udp::udp_kernel_drops(inode).unwrap();
    assert!(
        drops >= 150,
        "200 datagrams of 1 kB into a few kB of buffer: {drops} dropped"
    );
    // the receiver's counters carry them too
    let stats = receiver.stats();
    assert_eq!(stats.snapshot().kernel_dropped, 0, "not read yet");
    assert_eq!(stats.refresh_kernel_drops(), Some(drops));
    assert_eq!(stats.snapshot().kernel_dropped, drops);
    drop(receiver);
    // a closed socket is listed nowhere; the last reading stays
    assert_eq!(trajx_sensors::udp::udp_kernel_drops(inode), None);
    assert_eq!(stats.snapshot().kernel_dropped, drops);
}
