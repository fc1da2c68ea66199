//! MCAP logs and dataset exports for trajx-rs.
//!
//! Everything the tracker consumes is logged raw (camera detection frames, radar object lists),
//! together with the live track states, the finished trajectories, diagnostics, the site
//! configuration (MCAP metadata `site`) and its files (MCAP attachments). Every channel is
//! JSON-encoded with a JSON Schema, so any MCAP reader decodes it without our code, and the
//! same file carries Foxglove's scene, frame tree and location channels, so it opens in
//! Foxglove as a scene.
//!
//! - [`LogWriter`]: a named thread behind a bounded queue ([`LogSender::try_send`] never blocks
//!   and counts drops), chunked zstd MCAP with indexes, a flush at least every
//!   [`LogConfig::flush_interval_secs`], rotation by size and duration with predictable names,
//!   and an explicit [`LogWriter::finish`].
//! - [`LogReader`]: reads a file (or a rotated recording, [`LogReader::open_recording`]) back,
//!   complete or truncated (a killed writer), says what it recovered ([`Recovery`]), and yields
//!   the raw measurements in log-time order for replay.
//! - [`foxglove`]: the Foxglove messages (`SceneUpdate`, `FrameTransforms`, `LocationFix`)
//!   the writer derives from tracks and trajectories, the site's frame tree
//!   ([`foxglove::site_transforms`]) and the map's scene ([`foxglove::scene_of_map`]).
//! - [`export`]: highD-style CSV (`tracks.csv`, `tracksMeta.csv`, `recordingMeta.csv`) and a
//!   plain per-sample CSV.
//! - [`otc`]: OpenTrafficCam's `.otdet` and `.ottrk` (OTVision's detections and tracks, what
//!   OTAnalytics reads), bz2 or plain JSON.
//!
//! # Channels
//!
//! | topic | schema | one message | log time |
//! |---|---|---|---|
//! | `/camera/detections` | `trajx.DetectionFrame` | a camera frame's raw detections | capture time |
//! | `/radar/objects` | `trajx.RadarFrame` | a radar cycle's raw object list | measurement time |
//! | `/tracks` | `trajx.TrackStates` | every live track after a tracker step | step time |
//! | `/trajectories` | `trajx.TrajectoryRecord` | a finished trajectory (Setup; Map and WGS84 per sample when given) | last sample |
//! | `/diagnostics` | `trajx.Diagnostics` | counters, gauges, sensor health, clock offsets | report time |
//! | `/foxglove/tracks` | `foxglove.SceneUpdate` | a box and label per live track (replaces the previous) | step time |
//! | `/foxglove/trajectories` | `foxglove.SceneUpdate` | a line strip per finished trajectory (kept) | last sample |
//! | `/tf` | `foxglove.FrameTransforms` | the frame tree (`map` <- `setup` <- `radar/<id>`, `camera/<id>`) at each file start and on change | first message / change |
//! | `/map` | `foxglove.SceneUpdate` | the map's lane borders and centre lines (map frame), once per file | first message |
//! | `/foxglove/location` | `foxglove.LocationFix` | a WGS84 trajectory sample (frame `map`) | sample time |
//!
//! Metadata record `site` ([`SiteMetadata`]) and the configured attachments
//! ([`LogAttachment`]: calibration, homography, map files) are written to every file, so each
//! rotated file stands alone. A file carries the schemas of the channels it uses only.
//!
//! **One time base.** Log time is the data's time on every channel: the measurement time of the
//! record (sensor time live, the recording's time in replay, simulated time in simulation);
//! diagnostics carry the host's wall clock in a field ([`Diagnostics::wall_time`]), never as
//! their log time, so a file's statistics span its data. Publish time is the wall-clock receipt time
//! when the caller provides it, else the log time. Floats go through JSON exactly
//! (`serde_json` with `float_roundtrip`), so raw records replay bit for bit.
//!
//! ```
//! use trajx_core::{DetectionFrame, SensorId, Timestamp};
//! use trajx_log::{LogConfig, LogReader, LogRecord, LogWriter, RawRecord};
//!
//! let dir = tempfile::tempdir().unwrap();
//! let writer = LogWriter::spawn(LogConfig::new(dir.path())).unwrap();
//! let tx = writer.sender();
//! let frame = DetectionFrame { t: Timestamp::from_secs_f64(1.5), sensor: SensorId(0), detections: vec![] };
//! tx.try_send(LogRecord::Detections(frame.clone())).unwrap();
//! let summary = writer.finish().unwrap();
//! assert_eq!(summary.files.len(), 1);
//!
//! let log = LogReader::open(&summary.files[0].path).unwrap();
//! assert!(log.recovery().complete);
//! let raw: Vec<RawRecord> = log.raw_measurements().collect::<Result<_, _>>().unwrap();
//! assert_eq!(raw, vec![RawRecord::Camera(frame)]);
//! ```

mod create;
mod error;
pub mod export;
pub mod foxglove;
pub mod otc;
mod reader;
mod records;
mod recover;
mod scan;
mod schemas;
pub mod utc;
mod writer;

pub use create::create_new_log_file;
pub use error::LogError;
pub use reader::{LogReader, LoggedMessage, RawStream, Recovery};
pub use records::{
    ClockOffset, Diagnostics, GeoPosition, HealthStatus, LogAttachment, RawRecord, SITE_METADATA,
    SensorHealth, SiteMetadata, TrackStates, TrajectoryRecord,
};
pub use recover::{RecoverSummary, recover, recover_into};
pub use scan::{Damage, MAX_CHUNK_UNCOMPRESSED_BYTES, MAX_DAMAGE_REASONS};
pub use schemas::{
    ChannelSpec, FOXGLOVE_FRAME_TRANSFORMS, FOXGLOVE_LOCATION_FIX, FOXGLOVE_SCENE_UPDATE,
    MESSAGE_ENCODING, SCHEMA_ENCODING, channel_spec, topics,
};
pub use writer::{
    CustomRecord, FileSummary, LogCompression, LogConfig, LogRecord, LogSender, LogWriter,
    MessageTap, Refused, SendFailure, Unqueued, WriteSummary, is_log_file, log_file_name,
};
pub use writer::{
    DiskFullSwitch, DiskStallSwitch, FileSystem, LogFile, LogStorage, RetryPolicy, WriteFailure,
};
