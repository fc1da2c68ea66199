//! The simulator as the daemon's input: the site configuration of a simulated site
//! ([`site_config`]), a scene's raw records without sockets ([`simulate_raw`], what the daemon's
//! receivers would decode), and a scene streamed to a running daemon's sockets over loopback
//! ([`stream_scene`]). Shared by `trajx-rs demo`, `trajx-rs sim` and the daemon's tests. What
//! fails is a [`SimInputError`].

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::Path;

use tokio::net::UdpSocket;
use tokio::time::Instant;
use trajx_core::{SensorId, Timestamp};
use trajx_sim::dgps::DgpsFix;
use trajx_sim::{SimEventKind, Simulation, SiteDescription};

use crate::config::{
    CameraSection, CameraSource, HomographySection, MapSection, MountSection, OutputSection,
    PipelineSection, PixelNoiseSection, PointPair, RadarFormatName, RadarSection, SiteConfig,
};
use crate::daemon::Ready;

/// Why a simulated scene cannot be decoded or streamed.
#[derive(Debug, thiserror::Error)]
pub enum SimInputError {
    /// A simulated radar datagram does not decode.
    #[error("a datagram of radar {sensor} at {t}: {source}")]
    Decode {
        /// The radar.
        sensor: SensorId,
        /// The datagram's time.
        t: Timestamp,
        /// The decoder's error.
        #[source]
        source: trajx_sensors::DecodeError,
    },
    /// The sending socket cannot be bound.
    #[error("cannot bind the sender: {source}")]
    Bind {
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A datagram cannot be sent.
    #[error("{what} to {to}: {source}")]
    Send {
        /// `radar datagram` or `camera datagram`.
        what: &'static str,
        /// The daemon's address.
        to: SocketAddr,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A camera frame cannot be written as JSON.
    #[error("camera frame of {sensor} as JSON: {source}")]
    Encode {
        /// The camera.
        sensor: SensorId,
        /// The encoder's error.
        #[source]
        source: serde_json::Error,
    },
}

/// Runs a simulation to its end without sockets: every ARS548 datagram is decoded as the
/// daemon's receiver would, and with the camera frames gives the raw records in the order the
/// simulator emitted them (time order); also returns the test vehicle's dGPS fixes. Shared by
/// `demo --offline` and `sim record`.
///
/// # Errors
/// [`SimInputError::Decode`] when a datagram does not decode.
pub fn simulate_raw(
    sim: &mut Simulation,
) -> Result<(Vec<trajx_core::RawRecord>, Vec<DgpsFix>), SimInputError> {
    let mut decoders: BTreeMap<SensorId, trajx_sensors::RadarDecoder> = BTreeMap::new();
    let (mut raw, mut dgps) = (Vec::new(), Vec::new());
    for ev in sim.by_ref() {
        match ev.kind {
            SimEventKind::RadarDatagram { sensor, bytes } => {
                let d = decoders.entry(sensor).or_insert_with(|| {
                    trajx_sensors::RadarDecoder::new(trajx_sensors::RadarFormat::Ars548, sensor)
                });
                let frames = d
                    .push(&bytes, ev.t)
                    .map_err(|source| SimInputError::Decode {
                        sensor,
                        t: ev.t,
                        source,
                    })?;
                raw.extend(frames.into_iter().map(trajx_core::RawRecord::Radar));
            }
            SimEventKind::CameraFrame(f) => raw.push(trajx_core::RawRecord::Camera(f)),
            SimEventKind::Dgps(f) => dgps.push(f),
            SimEventKind::RadarFrame(_) => {}
        }
    }
    Ok((raw, dgps))
}

/// The site configuration the daemon gets for a simulated site: the simulator's surveyed
/// homography points and radar mount, sensors on loopback with ephemeral ports.
pub fn site_config(site: &SiteDescription, mcap_dir: &Path) -> SiteConfig {
    SiteConfig {
        site: "simulated-overpass".into(),
        site_id: None,
        pipeline: PipelineSection::default(),
        tracker: trajx_track::FusionConfig::default(),
        finalise: trajx_track::FinaliseConfig::default(),
        footpoint: trajx_pipeline::FootpointPolicy::default(),
        output: OutputSection {
            dir: mcap_dir.to_path_buf(),
            prefix: "demo".into(),
            retry_initial_secs: 1.0,
            retry_max_secs: 60.0,
            writer_wait_max_secs: 1.0,
            finish_wait_max_secs: 30.0,
            rotate_bytes: None,
            rotate_secs: None,
            foxglove_ws: None,
            foxglove_ws_queue_messages: 1000,
            foxglove_ws_close_grace_secs: 2.0,
        },
        radar: vec![RadarSection {
            id: site.radar.sensor_id,
            name: "ars548".into(),
            format: RadarFormatName::Ars548,
            listen: Some(SocketAddr::from(([127, 0, 0, 1], 0))),
            can_interface: None,
            multicast_group: None,
            allowed_sources: vec![std::net::Ipv4Addr::LOCALHOST.into()],
            can_sensor_id: 0,
            mount: MountSection {
                x_m: site.radar.position_m[0],
                y_m: site.radar.position_m[1],
                z_m: site.radar.height_m,
                yaw_rad: site.radar.yaw_rad,
            },
        }],
        camera: vec![CameraSection {
            id: site.camera_sensor_id,
            name: "overpass camera".into(),
            source: CameraSource::DetectionsUdp {
                listen: SocketAddr::from(([127, 0, 0, 1], 0)),
                allowed_sources: Vec::new(),
            },
            homography: HomographySection {
                pairs: site
                    .homography_points
                    .iter()
                    .map(|p| PointPair {
                        pixel_px: p.pixel_px,
                        road_m: p.road_m,
                    })
                    .collect(),
                pairs_csv: None,
                ransac_threshold_m: 0.5,
                setup_from_road: MountSection::default(),
            },
            pixel_noise: PixelNoiseSection::default(),
            footpoint_sigma_m: 1.0,
            camera_position_m: [site.camera.position_m[0], site.camera.position_m[1]],
            border_margin_px: 2.0,
            roi: site.camera_roi_px(),
            // a real site calibrates its camera (`trajx-rs calibrate camera`); the simulator
            // knows its lens
            model: Some(site.camera.geometry.model),
            calibration: None,
        }],
        // a road from an OpenDRIVE map goes to the pipeline for lane enrichment
        map: site_map(site),
    }
}

/// The map section for a scenario whose road comes from an OpenDRIVE map (`None` on the
/// parametric road).
fn site_map(site: &SiteDescription) -> Option<MapSection> {
    let od = site.road.opendrive.as_ref()?;
    let [x_m, y_m, yaw_rad] = site.map_from_setup?;
    Some(MapSection {
        file: std::fs::canonicalize(&od.path).unwrap_or_else(|_| od.path.clone()),
        map_from_setup: MountSection {
            x_m,
            y_m,
            z_m: 0.0,
            yaw_rad,
        },
    })
}

/// What the scene streamer sent.
#[derive(Debug, Clone, Default)]
pub struct Streamed {
    /// ARS548 datagrams sent.
    pub radar_datagrams: u64,
    /// Camera detection frames sent.
    pub camera_frames: u64,
    /// The test vehicle's dGPS fixes (not streamed; kept for the evaluation).
    pub dgps: Vec<DgpsFix>,
    /// Time the stream took, seconds (tokio time: virtual under a paused test clock).
    pub wall_secs: f64,
    /// Simulated time streamed, seconds.
    pub sim_secs: f64,
}

/// Streams a scene to the daemon's sockets at `speed` times real time.
///
/// # Errors
/// [`SimInputError::Bind`], [`SimInputError::Send`], [`SimInputError::Encode`].
pub async fn stream_scene(
    sim: &mut Simulation,
    ready: &Ready,
    speed: f64,
) -> Result<Streamed, SimInputError> {
    stream_scene_with(sim, ready, speed, |_| {}).await
}

/// As [`stream_scene`], with `edit` applied to every event before it is sent (a test's way to
/// damage what a sensor sends, such as its time stamps); the event keeps its place in time.
///
/// # Errors
/// As [`stream_scene`].
pub async fn stream_scene_with(
    sim: &mut Simulation,
    ready: &Ready,
    speed: f64,
    mut edit: impl FnMut(&mut trajx_sim::SimEvent),
) -> Result<Streamed, SimInputError> {
    let socket = UdpSocket::bind("127.0.0.1:0")
        .await
        .map_err(|source| SimInputError::Bind { source })?;
    let sent = |what, to: &SocketAddr| {
        let to = *to;
        move |source| SimInputError::Send { what, to, source }
    };
    let radar_addr: BTreeMap<SensorId, SocketAddr> = ready.radars.iter().copied().collect();
    let camera_addr: BTreeMap<SensorId, SocketAddr> = ready.cameras.iter().copied().collect();
    let t0 = sim.start_time();
    let start = Instant::now();
    let mut s = Streamed {
        radar_datagrams: 0,
        camera_frames: 0,
        dgps: Vec::new(),
        wall_secs: 0.0,
        sim_secs: 0.0,
    };
    for mut ev in sim.by_ref() {
        let due = trajx_core::secs_duration(ev.t.secs_since(t0) / speed);
        tokio::time::sleep_until(start + due).await;
        let t = ev.t;
        edit(&mut ev);
        ev.t = t;
        match ev.kind {
            SimEventKind::RadarDatagram { sensor, bytes } => {
                if let Some(addr) = radar_addr.get(&sensor) {
                    socket
                        .send_to(&bytes, addr)
                        .await
                        .map_err(sent("radar datagram", addr))?;
                    s.radar_datagrams += 1;
                }
            }
            SimEventKind::CameraFrame(frame) => {
                if let Some(addr) = camera_addr.get(&frame.sensor) {
                    let bytes =
                        serde_json::to_vec(&frame).map_err(|source| SimInputError::Encode {
                            sensor: frame.sensor,
                            source,
                        })?;
                    socket
                        .send_to(&bytes, addr)
                        .await
                        .map_err(sent("camera datagram", addr))?;
                    s.camera_frames += 1;
                }
            }
            SimEventKind::Dgps(fix) => s.dgps.push(fix),
            SimEventKind::RadarFrame(_) => {} // the typed twin of the datagram
        }
        s.sim_secs = ev.t.secs_since(t0);
    }
    s.wall_secs = start.elapsed().as_secs_f64();
    Ok(s)
}
