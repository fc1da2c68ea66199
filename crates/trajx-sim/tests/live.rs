//! The live stream over loopback (run with `--features live`), in paused (virtual) time on a
//! current-thread runtime: the stream's pacing sleeps and the receiver's idle timeout end only
//! once every task is idle (every datagram sent has been read), so nothing depends on the
//! machine's speed.

use tokio::net::UdpSocket;
use tokio::sync::mpsc;
use tokio::time::Instant;
use trajx_sim::live::{LiveConfig, stream};
use trajx_sim::{Scenario, Simulation};

#[tokio::test(start_paused = true)]
async fn streams_radar_over_udp_and_camera_frames_through_a_channel() {
    let mut s = Scenario::load(&trajx_core::support::fixture("scenarios/merge_short.toml"))
        .expect("merge_short scenario");
    s.duration_secs = 3.0;
    let rx = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let target = rx.local_addr().unwrap();
    let receiver = tokio::spawn(async move {
        let mut buf = vec![0u8; 65_536];
        let mut decoded = Vec::new();
        // virtual time: the timeout ends only when nothing more is on its way
        while let Ok(Ok((n, _))) =
            tokio::time::timeout(std::time::Duration::from_secs(2), rx.recv_from(&mut buf)).await
        {
            decoded.push(trajx_sensors::ars548::decode_object_list(&buf[..n]).unwrap());
        }
        decoded
    });
    let (cam_tx, mut cam_rx) = mpsc::channel(1024);
    let (gps_tx, mut gps_rx) = mpsc::channel(4096);
    let camera = tokio::spawn(async move {
        let mut n = 0usize;
        let mut last = None;
        while let Some(f) = cam_rx.recv().await {
            let f: trajx_core::DetectionFrame = f;
            assert!(last.is_none_or(|t| f.t > t), "frames in time order");
            last = Some(f.t);
            n += 1;
        }
        n
    });
    let gps = tokio::spawn(async move {
        let mut n = 0usize;
        while gps_rx.recv().await.is_some() {
            n += 1;
        }
        n
    });
    let cfg = LiveConfig {
        radar_target: target,
        bind: "127.0.0.1:0".parse().unwrap(),
        speedup: 10.0,
    };
    let wall = Instant::now();
    let stats = stream(Simulation::new(&s).unwrap(), &cfg, cam_tx, Some(gps_tx))
        .await
        .unwrap();
    // paced: 3 simulated seconds at 10x take 0.3 s of the (virtual) clock (the last event is
    // just before 3 s)
    let paced_secs = wall.elapsed().as_secs_f64();
    assert!((0.25..=0.3).contains(&paced_secs), "{paced_secs} s");
    assert_eq!(camera.await.unwrap(), stats.camera_frames);
    assert_eq!(gps.await.unwrap(), stats.dgps_fixes);
    assert!((74..=76).contains(&stats.camera_frames), "{stats:?}");
    assert!(stats.radar_datagrams >= 49, "{stats:?}");
    let decoded = receiver.await.unwrap();
    assert_eq!(
        decoded.len(),
        stats.radar_datagrams,
        "every datagram arrived and decodes"
    );
}
