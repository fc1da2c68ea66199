//! Receiver throughput on loopback: ARS548 object-list datagrams (9401 bytes, 50 objects) from
//! a sender thread to a receiver on a single-threaded tokio runtime (one core), consumed from
//! the bounded channel. The sender keeps at most `WINDOW` datagrams in flight (sent minus
//! delivered), so the figure is the rate the receiver sustains **without loss**; every
//! iteration asserts that all datagrams were delivered and none dropped or malformed.
#![expect(
    clippy::unwrap_used,
    missing_docs,
    reason = "bench code: a failed set-up should stop the bench; criterion's macros make undocumented items"
)]

use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::sync::Arc;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use tokio::sync::mpsc;
use trajx_core::SensorId;
use trajx_core::support::shared_data;
use trajx_sensors::RadarFormat;
use trajx_sensors::udp::{ReceivedFrame, Receiver, ReceiverConfig, ReceiverStats};

const BATCH: u64 = 2_000;
const WINDOW: u64 = 64;

fn benches(c: &mut Criterion) {
    let dgram = std::fs::read(
        shared_data("radar/ars548/ars548_objectlist_method329.bin").expect("ARS548 capture"),
    )
    .unwrap();
    let (addr_tx, addr_rx) = std::sync::mpsc::channel::<(SocketAddr, Arc<ReceiverStats>)>();
    let (tx, mut rx) = mpsc::channel::<ReceivedFrame>(1024);
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let server = std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async move {
            let cfg = ReceiverConfig {
                bind: SocketAddr::from((Ipv4Addr::LOCALHOST, 0)),
                multicast: None,
                allowed_sources: vec![Ipv4Addr::LOCALHOST.into()],
                recv_buffer_bytes: trajx_sensors::udp::DEFAULT_RECV_BUFFER_BYTES,
                format: RadarFormat::Ars548,
                sensor: SensorId(1),
                invalid_objects: trajx_sensors::InvalidObjectPolicy::RejectDatagram,
            };
            let r = Receiver::bind(cfg).unwrap();
            addr_tx.send((r.local_addr().unwrap(), r.stats())).unwrap();
            r.run(tx, async move {
                let _ = stop_rx.await;
            })
            .await
            .unwrap();
        });
    });
    let (addr, stats) = addr_rx.recv().unwrap();
    let sender = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0)).unwrap();

    let mut g = c.benchmark_group("receiver");
    g.throughput(Throughput::Elements(BATCH));
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(10));
    g.bench_function("ars548_object_lists_loopback_no_loss", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let before = stats.snapshot();
                let start = Instant::now();
                let mut sent = 0u64;
                let mut got = 0u64;
                while got < BATCH {
                    while sent < BATCH && sent - got < WINDOW {
                        sender.send_to(&dgram, addr).unwrap();
                        sent += 1;
                    }
                    match rx.try_recv() {
                        Ok(_) => got += 1,
                        Err(mpsc::error::TryRecvError::Empty) => {
                            assert!(
                                start.elapsed() < Duration::from_secs(30),
                                "datagrams lost: {got} of {sent} delivered"
                            );
                            std::thread::yield_now();
                        }
                        Err(e) => panic!("receiver stopped: {e}"),
                    }
                }
                total += start.elapsed();
                let after = stats.snapshot();
                assert_eq!(after.delivered - before.delivered, BATCH, "loss");
                assert_eq!(after.dropped, 0);
                assert_eq!(after.malformed, 0);
            }
            total
        });
    });
    g.finish();
    stop_tx.send(()).unwrap();
    server.join().unwrap();
}

criterion_group!(receiver, benches);
criterion_main!(receiver);
