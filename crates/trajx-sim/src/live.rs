//! Live streaming of a simulation for the daemon's demo (feature `live`): radar datagrams over
//! UDP (ARS548 object lists, to any address, normally loopback), camera detection frames and
//! dGPS fixes through tokio channels, paced at real time or accelerated by a factor.
//!
//! Pacing: event `t` is released at `wall_start + (t - sim_start) / speedup`; if the consumer or
//! the socket is slower, events are sent as fast as possible (no catch-up skipping), so no event
//! is dropped. The stream ends with the scenario or when the camera channel is closed.

use std::net::SocketAddr;

use tokio::net::UdpSocket;
use tokio::sync::mpsc;
use trajx_core::DetectionFrame;

use crate::dgps::DgpsFix;
use crate::sim::{SimEventKind, Simulation};
use crate::{RadarOutput, SimError};

/// Where and how fast to stream.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveConfig {
    /// Destination of the radar datagrams (e.g. `127.0.0.1:42102`, the ARS548 port).
    pub radar_target: SocketAddr,
    /// Local address to send from (`127.0.0.1:0` picks a free port).
    pub bind: SocketAddr,
    /// Simulated seconds per wall-clock second (1 = real time); `f64::INFINITY` for as fast as
    /// possible.
    pub speedup: f64,
}

/// What was streamed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LiveStats {
    /// Camera frames sent on the channel.
    pub camera_frames: usize,
    /// Radar datagrams sent over UDP.
    pub radar_datagrams: usize,
    /// dGPS fixes sent on their channel.
    pub dgps_fixes: usize,
}

fn net(detail: impl std::fmt::Display) -> SimError {
    SimError::Network {
        detail: detail.to_string(),
    }
}

/// Streams `sim` until it ends or `camera_tx` is closed.
///
/// Radar cycles go out as ARS548 datagrams: taken from the stream when the scenario emits them
/// ([`RadarOutput::Both`]), else encoded here from the typed frames.
///
/// # Errors
/// [`SimError::Network`] when the socket cannot be bound or a datagram cannot be sent.
pub async fn stream(
    mut sim: Simulation,
    cfg: &LiveConfig,
    camera_tx: mpsc::Sender<DetectionFrame>,
    dgps_tx: Option<mpsc::Sender<DgpsFix>>,
) -> Result<LiveStats, SimError> {
    let socket = UdpSocket::bind(cfg.bind).await.map_err(net)?;
    let encode_here = sim.scenario().radar.output == RadarOutput::Frames;
    let t0 = sim.start_time();
    let wall0 = tokio::time::Instant::now();
    let mut stats = LiveStats::default();
    for ev in sim.by_ref() {
        if cfg.speedup.is_finite() && cfg.speedup > 0.0 {
            let due = ev.t.secs_since(t0).max(0.0) / cfg.speedup;
            tokio::time::sleep_until(wall0 + trajx_core::secs_duration(due)).await;
        }
        match ev.kind {
            SimEventKind::CameraFrame(f) => {
                if camera_tx.send(f).await.is_err() {
                    break;
                }
                stats.camera_frames += 1;
            }
            SimEventKind::RadarDatagram { bytes, .. } => {
                socket
                    .send_to(&bytes, cfg.radar_target)
                    .await
                    .map_err(net)?;
                stats.radar_datagrams += 1;
            }
            SimEventKind::RadarFrame(f) => {
                if encode_here {
                    match trajx_sensors::ars548::encode_radar_objects(f.t, &f.objects) {
                        Ok(bytes) => {
                            socket
                                .send_to(&bytes, cfg.radar_target)
                                .await
                                .map_err(net)?;
                            stats.radar_datagrams += 1;
                        }
                        Err(e) => tracing::warn!(error = %e, "ARS548 encoding failed"),
                    }
                }
            }
            SimEventKind::Dgps(fix) => {
                if let Some(tx) = &dgps_tx
                    && tx.send(fix).await.is_ok()
                {
                    stats.dgps_fixes += 1;
                }
            }
        }
    }
    Ok(stats)
}
