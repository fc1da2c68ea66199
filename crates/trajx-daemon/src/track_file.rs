//! Tracking of detection files, OpenTrafficCam style (`trajx-rs track`): OTVision's IoU tracker,
//! or our camera-only fusion tracker, on a detection file (OpenTrafficCam `.otdet`, bz2 or plain,
//! an `.ottrk` read as its detections, a MOTChallenge `det.txt`, or a trajx-rs MCAP recording's
//! camera detections); writes an `.ottrk` (OTAnalytics reads it) or MOTChallenge text, and with
//! point pairs the road / UTM trajectories.
//!
//! Boxes are read with the file's own convention (centre up to otdet 1.0, top-left corner from
//! 1.1, see [`trajx_log::otc::BoxOrigin`]). OTVision's tracker reads `x, y` as the centre in
//! every version, so on newer files its IoU is that of boxes shifted by half their size; on
//! OTAnalytics' test file of the Cars-Cyclist clip both give the same tracks (the binary's
//! `tests/otc.rs`).
//!
//! Which tracks are written follows OTVision's current tracker (`IouTracker.track_frame` and
//! `TrackedChunk` of OTVision's `track` package): a track that ends because it was missed in
//! more than `t_miss_max` consecutive frames is kept when its best confidence reached `sigma_h`
//! and its **frame span** `last_frame - first_frame` is at least `t_min` (not its number of
//! detections, [`IouConfig::keeps_as_otvision`]); tracks still alive at the end of the input
//! are all kept, unfiltered.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use trajx_core::{CameraDetection, ObjectClass, SensorId, Timestamp};
use trajx_geometry::{Homography, HomographyConfig, HomographyError};
use trajx_log::otc::{
    BoxOrigin, OtcDetection, OtcError, OtcFrame, OtcMetadata, Otdet, OutTrack, PointLists,
    TrackerInfo, write_ottrk,
};
use trajx_track::{IouConfig, IouTracker, TrackError};

/// OTVision's default frame rate where nothing gives one, Hz.
pub const DEFAULT_FPS: f64 = 20.0;

/// Most frames from a detection file's first to its last frame number (about 4.6 days at
/// 25 fps): the tracker steps through every frame between.
pub const MAX_FRAME_SPAN: u64 = 10_000_000;

/// Errors of reading, tracking and writing detection files; each names its file.
#[derive(Debug, thiserror::Error)]
pub enum TrackFileError {
    /// A file could not be read or written.
    #[error("cannot {action} {path}: {source}")]
    Io {
        /// `read` or `write`.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// An OpenTrafficCam file (or point pairs) could not be read or written.
    #[error("detection file {path}: {source}")]
    Otc {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        #[source]
        source: OtcError,
    },
    /// A MOTChallenge file could not be parsed.
    #[error("MOTChallenge file {path}: {source}")]
    Mot {
        /// The file.
        path: PathBuf,
        /// The parser's error.
        #[source]
        source: trajx_eval::mot::MotError,
    },
    /// A recording could not be read.
    #[error("recording {path}: {source}")]
    Log {
        /// The recording.
        path: PathBuf,
        /// The reader's error.
        #[source]
        source: trajx_log::LogError,
    },
    /// A recording without camera detections.
    #[error("{path}: the recording holds no camera detections")]
    NoCameraDetections {
        /// The recording.
        path: PathBuf,
    },
    /// A frame number below zero.
    #[error("{path}: frame {frame}")]
    FrameNumber {
        /// The file.
        path: PathBuf,
        /// The number.
        frame: i64,
    },
    /// Frame numbers too far apart to step through.
    #[error(
        "detection file {path}: frames {first} to {last} span more than {MAX_FRAME_SPAN} frames \
         (the tracker steps through every frame between; is a frame number wrong?)"
    )]
    FrameSpan {
        /// The file.
        path: PathBuf,
        /// First frame number.
        first: u64,
        /// Last frame number.
        last: u64,
    },
    /// A detection whose box is not a box (NaN, negative size).
    #[error("detection file {path}: frame {frame}, detection {index}: {detection}: {source}")]
    Box {
        /// The file.
        path: PathBuf,
        /// Frame number.
        frame: u64,
        /// Index in the frame.
        index: usize,
        /// The detection as read.
        detection: String,
        /// Why it is refused.
        #[source]
        source: trajx_core::CoreError,
    },
    /// The tracker refused its parameters or an input.
    #[error("tracker: {source}")]
    Tracker {
        /// The tracker's error.
        #[from]
        source: TrackError,
    },
    /// The point pairs do not give a homography.
    #[error("homography from the point pairs {path}: {source}")]
    Homography {
        /// The pair file.
        path: PathBuf,
        /// The fit's error.
        #[source]
        source: HomographyError,
    },
    /// A track's detection is not in the input (cannot happen with a consistent tracker).
    #[error("track {track_id}: frame {frame} lost")]
    LostFrame {
        /// The track.
        track_id: u64,
        /// The frame.
        frame: u64,
    },
    /// A point pair file that cannot be read.
    #[error("{source}")]
    Pairs {
        /// The reader's error (it names the file).
        #[source]
        source: OtcError,
    },
    /// A line of a points CSV that is not two numbers first.
    #[error("{path}:{line}: expected two numbers first, got `{text}`")]
    Line {
        /// The file.
        path: PathBuf,
        /// Line number, from 1.
        line: usize,
        /// The line.
        text: String,
    },
    /// The fusion tracker without point pairs.
    #[error("the fusion tracker works on the road: give point pairs (--pairs)")]
    NoPairs,
}

/// The tracker to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackerKind {
    /// OTVision's IoU tracker (frame-based), reproduced exactly.
    Iou,
    /// Our fusion tracker, camera-only: IoU and a Kalman gate on the road, time-based keep-alive
    /// (needs point pairs for the homography).
    Fusion,
}

/// What to track and where to write it.
#[derive(Debug, Clone)]
pub struct TrackOptions<'a> {
    /// The IoU tracker's parameters (the fusion tracker takes `sigma_*` and `t_min` too).
    pub cfg: IouConfig,
    /// Which tracker.
    pub tracker: TrackerKind,
    /// Point pairs pixel -> road / UTM (`.otrfpts` or CSV `u,v,x,y`): the fusion tracker's
    /// homography, and the trajectories written beside the tracks.
    pub pairs: Option<&'a Path>,
    /// The results file: `.ottrk` (bz2) or `.json` (plain JSON ottrk), anything else
    /// MOTChallenge text.
    pub out_file: &'a Path,
    /// With pairs: where the road trajectories go (CSV).
    pub trajectories_csv: &'a Path,
    /// The input file named in the `.ottrk` rows.
    pub input_path: &'a Path,
    /// Name of the tracking run (`trajx-rs-<stem>`).
    pub run_id: &'a str,
}

/// What [`track`] wrote.
#[derive(Debug, Clone)]
pub struct TrackSummary {
    /// Tracks written.
    pub kept: usize,
    /// Tracks the tracker made.
    pub total: usize,
    /// Boxes written.
    pub boxes: usize,
    /// The road trajectories file, with pairs.
    pub trajectories_csv: Option<PathBuf>,
}

fn read_err(path: &Path) -> impl FnOnce(std::io::Error) -> TrackFileError + '_ {
    move |source| TrackFileError::Io {
        action: "read",
        path: path.to_path_buf(),
        source,
    }
}

/// A detection file as frames of detections: OpenTrafficCam JSON (bz2 or plain), a trajx-rs
/// recording's camera detections, else MOTChallenge `det.txt` (1-based pixels, no classes, no
/// times: frames at `fps`, default [`DEFAULT_FPS`], from the epoch).
///
/// # Errors
/// When the file cannot be read or parsed; the error names it.
pub fn read_detection_file(path: &Path, fps: Option<f64>) -> Result<Otdet, TrackFileError> {
    let head = {
        use std::io::Read as _;
        let mut buf = [0u8; 64];
        let n = std::fs::File::open(path)
            .and_then(|mut f| f.read(&mut buf))
            .map_err(read_err(path))?;
        buf[..n].to_vec()
    };
    let json = head.starts_with(b"BZh")
        || head
            .iter()
            .find(|b| !b.is_ascii_whitespace())
            .is_some_and(|b| *b == b'{');
    if json {
        return Otdet::read(path).map_err(|source| TrackFileError::Otc {
            path: path.to_path_buf(),
            source,
        });
    }
    if head.starts_with(b"\x89MCAP") {
        return read_mcap_detections(path, fps);
    }
    let fps = fps.unwrap_or(DEFAULT_FPS);
    let seq =
        trajx_eval::mot::read_motchallenge(path, &trajx_eval::mot::MotChallengeOptions::default())
            .map_err(|source| TrackFileError::Mot {
                path: path.to_path_buf(),
                source,
            })?;
    let mut frames = Vec::new();
    for (&frame, objects) in seq.frames() {
        let frame = u64::try_from(frame).map_err(|_| TrackFileError::FrameNumber {
            path: path.to_path_buf(),
            frame,
        })?;
        let detections = objects
            .iter()
            .filter_map(|o| {
                o.bbox
                    .map(|b| OtcDetection::from_bbox("", o.confidence, &b, BoxOrigin::TopLeft))
            })
            .collect();
        frames.push(OtcFrame {
            frame,
            occurrence_secs: frame_secs(frame, fps, Timestamp::EPOCH),
            detections,
        });
    }
    let number_of_frames = frames.last().map_or(0, |f: &OtcFrame| f.frame);
    Ok(otdet(
        path,
        "detections",
        "MOTChallenge",
        Vec::new(),
        fps,
        Timestamp::EPOCH,
        number_of_frames,
        frames,
    ))
}

/// An `.otdet` of frames read from `path` (its stem the video's name, or `fallback`).
#[expect(clippy::too_many_arguments, reason = "the fields of the metadata")]
fn otdet(
    path: &Path,
    fallback: &str,
    model: &str,
    classes: Vec<String>,
    fps: f64,
    start: Timestamp,
    number_of_frames: u64,
    frames: Vec<OtcFrame>,
) -> Otdet {
    let video = trajx_log::otc::VideoInfo {
        filename: path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or(fallback)
            .to_string(),
        filetype: String::new(),
        width_px: 0,
        height_px: 0,
        recorded_fps: fps,
        number_of_frames,
        recorded_start: start,
    };
    let model = trajx_log::otc::ModelInfo {
        name: model.into(),
        weights: path.display().to_string(),
        iou_threshold: 0.0,
        image_size_px: 0,
        confidence_threshold: 0.0,
        classes,
    };
    Otdet {
        metadata: OtcMetadata::new_otdet(&video, &model),
        frames,
    }
}

/// The camera detection frames of a trajx-rs recording (`detect`'s MCAP, or the daemon's):
/// frames numbered from 1 in time order, classes under our names, the frame rate from the
/// median frame interval unless given.
fn read_mcap_detections(path: &Path, fps: Option<f64>) -> Result<Otdet, TrackFileError> {
    let log_err = |source| TrackFileError::Log {
        path: path.to_path_buf(),
        source,
    };
    let log = trajx_log::LogReader::open(path).map_err(log_err)?;
    let mut camera: Vec<trajx_core::DetectionFrame> = Vec::new();
    for r in log.raw_measurements() {
        if let trajx_log::RawRecord::Camera(f) = r.map_err(log_err)? {
            camera.push(f);
        }
    }
    let Some(start) = camera.first().map(|f| f.t) else {
        return Err(TrackFileError::NoCameraDetections {
            path: path.to_path_buf(),
        });
    };
    let mut dts: Vec<f64> = camera
        .windows(2)
        .map(|w| w[1].t.secs_since(w[0].t))
        .filter(|d| *d > 0.0)
        .collect();
    dts.sort_by(f64::total_cmp);
    let fps = fps
        .or_else(|| dts.get(dts.len() / 2).map(|d| 1.0 / d))
        .unwrap_or(DEFAULT_FPS);
    let frames: Vec<OtcFrame> = camera
        .iter()
        .zip(1u64..)
        .map(|(f, n)| OtcFrame {
            frame: n,
            occurrence_secs: f.t.as_secs_f64(),
            detections: f
                .detections
                .iter()
                .map(|d| {
                    OtcDetection::from_bbox(d.class.name(), d.score, &d.bbox, BoxOrigin::TopLeft)
                })
                .collect(),
        })
        .collect();
    let classes = ObjectClass::ALL
        .iter()
        .map(|c| c.name().to_string())
        .collect();
    let n = frames.len() as u64;
    Ok(otdet(
        path,
        "recording",
        "trajx-rs",
        classes,
        fps,
        start,
        n,
        frames,
    ))
}

/// Epoch seconds of a 1-based frame.
fn frame_secs(frame: u64, fps: f64, start: Timestamp) -> f64 {
    #[expect(
        clippy::cast_precision_loss,
        reason = "frame numbers are far below 2^52"
    )]
    let k = frame.saturating_sub(1) as f64;
    start.as_secs_f64() + k / fps
}

/// A frame of the tracker's input: number, epoch seconds, detections.
type InputFrame = (u64, f64, Vec<CameraDetection>);

/// The tracker's input: every frame from the first to the last (frames without detections
/// count as missed frames), each detection's box read with the file's origin, its class mapped
/// to ours (the file's own name is kept for the output).
fn camera_frames(det: &Otdet, path: &Path) -> Result<Vec<InputFrame>, TrackFileError> {
    let origin = det.metadata.box_origin();
    let video = det.metadata.video();
    let fps = video.as_ref().map_or(DEFAULT_FPS, |v| v.recorded_fps);
    let start = video
        .as_ref()
        .map_or(Timestamp::EPOCH, |v| v.recorded_start);
    let by_frame: BTreeMap<u64, &OtcFrame> = det.frames.iter().map(|f| (f.frame, f)).collect();
    let (Some(&first), Some(&last)) = (by_frame.keys().next(), by_frame.keys().last()) else {
        return Ok(Vec::new());
    };
    // bounded work per input: every frame between is a tracker step (frame 4294967295 in a
    // file grew memory by 120 MB/s)
    if last - first >= MAX_FRAME_SPAN {
        return Err(TrackFileError::FrameSpan {
            path: path.to_path_buf(),
            first,
            last,
        });
    }
    let mut out = Vec::new();
    for n in first..=last {
        let (secs, dets) = match by_frame.get(&n) {
            Some(f) => (f.occurrence_secs, f.detections.as_slice()),
            None => (frame_secs(n, fps, start), &[][..]),
        };
        let t = Timestamp::from_secs_f64(secs);
        let mut list = Vec::with_capacity(dets.len());
        for (i, d) in dets.iter().enumerate() {
            let bbox = d.bbox(origin).map_err(|source| TrackFileError::Box {
                path: path.to_path_buf(),
                frame: n,
                index: i,
                detection: format!("{d:?}"),
                source,
            })?;
            list.push(CameraDetection {
                t,
                sensor: SensorId(0),
                bbox,
                class: ObjectClass::from_name(&d.class),
                score: d.confidence,
            });
        }
        out.push((n, secs, list));
    }
    Ok(out)
}

/// The input's detections by frame: epoch seconds and the frame's detections.
type DetIndex<'a> = BTreeMap<u64, (f64, &'a [OtcDetection])>;

fn det_index(det: &Otdet) -> DetIndex<'_> {
    det.frames
        .iter()
        .map(|f| (f.frame, (f.occurrence_secs, f.detections.as_slice())))
        .collect()
}

/// A detection of the input, by frame and index.
fn input_detection<'a>(
    index: &DetIndex<'a>,
    frame: u64,
    i: usize,
) -> Option<(f64, &'a OtcDetection)> {
    let (secs, dets) = index.get(&frame)?;
    Some((*secs, dets.get(i)?))
}

/// The IoU tracker with OTVision's output rule; returns the written tracks and how many the
/// tracker made.
fn track_iou(
    det: &Otdet,
    frames: &[InputFrame],
    cfg: IouConfig,
) -> Result<(Vec<OutTrack>, usize), TrackFileError> {
    let mut tracker = IouTracker::new(cfg)?;
    let mut kept = Vec::new();
    let mut total = 0usize;
    for (n, _, dets) in frames {
        for t in tracker.process(*n, dets) {
            total += 1;
            if cfg.keeps_as_otvision(&t) {
                kept.push(t);
            }
        }
    }
    let rest = tracker.finish_all();
    total += rest.len();
    kept.extend(rest);
    kept.sort_by_key(|t| t.id);
    let index = det_index(det);
    let tracks = kept
        .iter()
        .map(|t| {
            let detections = t
                .hits
                .iter()
                .map(|h| {
                    let (secs, d) = input_detection(&index, h.frame, h.index).ok_or(
                        TrackFileError::LostFrame {
                            track_id: t.id.0,
                            frame: h.frame,
                        },
                    )?;
                    Ok((h.frame, secs, d.clone()))
                })
                .collect::<Result<Vec<_>, TrackFileError>>()?;
            Ok(OutTrack {
                id: t.id.0,
                detections,
                finished: true,
            })
        })
        .collect::<Result<Vec<_>, TrackFileError>>()?;
    Ok((tracks, total))
}

/// A homography fitted on a pair file (with hold-out pairs and RANSAC where given), as
/// `calibrate homography`, `transform --pairs` and the trajectories of `track --pairs` fit it.
///
/// # Errors
/// When a file cannot be read or its pairs do not give a homography.
pub fn fit_pairs(
    pairs: &Path,
    holdout: Option<&Path>,
    ransac_threshold: Option<f64>,
) -> Result<trajx_geometry::HomographyFit, TrackFileError> {
    let (src, dst) = read_pairs(pairs)?;
    let (hs, hd) = match holdout {
        Some(h) => read_pairs(h)?,
        None => (Vec::new(), Vec::new()),
    };
    let cfg = HomographyConfig {
        ransac: ransac_threshold.map(|threshold| trajx_geometry::RansacConfig {
            threshold,
            ..trajx_geometry::RansacConfig::default()
        }),
        ..HomographyConfig::default()
    };
    trajx_geometry::fit_homography_with_holdout(&src, &dst, &hs, &hd, &cfg).map_err(|source| {
        TrackFileError::Homography {
            path: pairs.to_path_buf(),
            source,
        }
    })
}

fn read_pairs(path: &Path) -> Result<PointLists, TrackFileError> {
    trajx_log::otc::read_point_pairs(path).map_err(|source| TrackFileError::Pairs { source })
}

/// A CSV of points (`x,y` in the first two columns, a header line allowed) through a
/// homography: rows `x_in,y_in,x_out,y_out` (empty outputs for points on the vanishing line),
/// and how many points. `path` names the input in errors.
///
/// # Errors
/// [`TrackFileError::Line`] for a line after the first that does not start with two numbers.
pub fn transform_csv(
    h: &Homography,
    text: &str,
    path: &Path,
) -> Result<(String, usize), TrackFileError> {
    let mut csv = String::from("x_in,y_in,x_out,y_out\n");
    let mut n = 0usize;
    for (i, line) in text.lines().enumerate() {
        let cols: Vec<&str> = line.split(',').map(str::trim).collect();
        let (Some(a), Some(b)) = (cols.first(), cols.get(1)) else {
            continue;
        };
        let (Ok(x), Ok(y)) = (a.parse::<f64>(), b.parse::<f64>()) else {
            if i == 0 {
                continue; // header
            }
            return Err(TrackFileError::Line {
                path: path.to_path_buf(),
                line: i + 1,
                text: line.to_owned(),
            });
        };
        match h.apply([x, y]) {
            Some([u, v]) => csv.push_str(&format!("{x},{y},{u},{v}\n")),
            None => csv.push_str(&format!("{x},{y},,\n")), // on the vanishing line
        }
        n += 1;
    }
    Ok((csv, n))
}

/// The fusion tracker in camera-only mode: footpoints mapped to the road with a homography
/// fitted on `pairs` (moved to their centroid, so the tracker works in metres near the origin),
/// IoU + Kalman gate, time-based keep-alive (`sigma_l`, `sigma_h`, `sigma_iou`, `t_min` from
/// `cfg`); the written tracks keep the boxes of their camera updates.
fn track_fused_camera(
    det: &Otdet,
    frames: &[InputFrame],
    cfg: &IouConfig,
    pairs_path: &Path,
) -> Result<(Vec<OutTrack>, usize), TrackFileError> {
    let (src, dst) = read_pairs(pairs_path)?;
    let n = dst.len().max(1) as f64;
    let c = dst
        .iter()
        .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    let local: Vec<[f64; 2]> = dst.iter().map(|p| [p[0] - c[0], p[1] - c[1]]).collect();
    let h = trajx_geometry::fit_homography(&src, &local, &HomographyConfig::default())
        .map_err(|source| TrackFileError::Homography {
            path: pairs_path.to_path_buf(),
            source,
        })?
        .homography;
    let site = trajx_pipeline::CameraSite {
        sensor: SensorId(0),
        road_from_image: h,
        setup_from_road: trajx_geometry::Pose2::IDENTITY,
        noise: trajx_geometry::PixelNoise::default(),
        roi: None,
        model: None,
        footpoint_sigma_m: 1.0,
        camera_position_m: [0.0, 0.0],
        border_margin_px: 0.0,
    };
    let mut tracker = trajx_track::FusionTracker::new(trajx_track::FusionConfig {
        mode: trajx_track::SensorMode::CameraOnly,
        sigma_l: cfg.sigma_l,
        sigma_h: cfg.sigma_h,
        sigma_iou: cfg.sigma_iou,
        t_min: cfg.t_min,
        ..trajx_track::FusionConfig::default()
    })?;
    let mut finished = Vec::new();
    // frame of each capture time, to map the tracker's steps back to the input
    let mut frame_at: BTreeMap<i64, (u64, usize)> = BTreeMap::new();
    for (k, (n, secs, dets)) in frames.iter().enumerate() {
        let t = dets
            .first()
            .map_or_else(|| Timestamp::from_secs_f64(*secs), |d| d.t);
        frame_at.insert(t.as_nanos(), (*n, k));
        let df = trajx_core::DetectionFrame {
            t,
            sensor: SensorId(0),
            detections: dets.clone(),
        };
        // no heading correction: the camera's position in this road frame is unknown
        let (measurements, _) = site.measure(&df, &[]);
        let step = tracker.process(&trajx_core::SensorFrame::Camera {
            t,
            sensor: SensorId(0),
            measurements,
        })?;
        finished.extend(step.finished);
    }
    finished.extend(tracker.finish_all());
    let index = det_index(det);
    let mut tracks = Vec::new();
    for f in &finished {
        let mut detections = Vec::new();
        for s in &f.steps {
            let Some(trajx_track::Observed::Camera { measurement, .. }) = f.observation(s) else {
                continue;
            };
            let Some(&(n, k)) = frame_at.get(&s.t.as_nanos()) else {
                continue;
            };
            // the input detection with this box
            let Some(i) = frames[k]
                .2
                .iter()
                .position(|d| d.bbox == measurement.detection.bbox)
            else {
                continue;
            };
            if let Some((secs, d)) = input_detection(&index, n, i) {
                detections.push((n, secs, d.clone()));
            }
        }
        if !detections.is_empty() {
            tracks.push(OutTrack {
                id: f.track_id.0,
                detections,
                finished: true,
            });
        }
    }
    let total = tracks.len();
    Ok((tracks, total))
}

/// The trajectories on the road: every written detection's footpoint (centre of the box's
/// lower edge) mapped with the pairs' homography. Columns `u_px,v_px` first, so `transform`
/// reads the file as it is.
fn trajectories_csv(
    tracks: &[OutTrack],
    origin: BoxOrigin,
    h: &Homography,
) -> Result<String, trajx_core::CoreError> {
    let mut csv = String::from("u_px,v_px,x,y,track_id,frame,occurrence,class\n");
    let mut rows = Vec::new();
    for t in tracks {
        for (frame, secs, d) in &t.detections {
            rows.push((*frame, t.id, *secs, d));
        }
    }
    rows.sort_by_key(|r| (r.0, r.1));
    for (frame, id, secs, d) in rows {
        let [u, v] = d.bbox(origin)?.bottom_centre_px();
        let xy = h
            .apply([u, v])
            .map_or_else(|| ",".to_owned(), |[x, y]| format!("{x},{y}"));
        csv.push_str(&format!("{u},{v},{xy},{id},{frame},{secs},{}\n", d.class));
    }
    Ok(csv)
}

/// MOTChallenge results: `frame,id,left,top,width,height,1,-1,-1,-1`, 1-based pixels.
fn motchallenge(tracks: &[OutTrack], origin: BoxOrigin) -> Result<String, trajx_core::CoreError> {
    let mut rows = Vec::new();
    for t in tracks {
        for (frame, _, d) in &t.detections {
            rows.push((*frame, t.id, d.bbox(origin)?));
        }
    }
    rows.sort_by_key(|r| (r.0, r.1));
    let mut csv = String::new();
    for (frame, id, b) in &rows {
        csv.push_str(&format!(
            "{frame},{id},{:.3},{:.3},{:.3},{:.3},1,-1,-1,-1\n",
            b.x_min_px + 1.0,
            b.y_min_px + 1.0,
            b.width_px(),
            b.height_px()
        ));
    }
    Ok(csv)
}

/// The tracker's name and parameters for the `.ottrk` metadata.
fn tracker_info(kind: TrackerKind, cfg: &IouConfig) -> TrackerInfo {
    let mut p = serde_json::Map::new();
    p.insert("sigma_l".into(), cfg.sigma_l.into());
    p.insert("sigma_h".into(), cfg.sigma_h.into());
    p.insert("sigma_iou".into(), cfg.sigma_iou.into());
    p.insert("t_min".into(), cfg.t_min.into());
    p.insert("t_miss_max".into(), cfg.t_miss_max.into());
    TrackerInfo {
        name: match kind {
            TrackerKind::Iou => "IOU".into(),
            TrackerKind::Fusion => "trajx-rs fusion (camera only)".into(),
        },
        parameters: p,
    }
}

/// Tracks the detections of `det` (read from `o.input_path`) and writes the results file and,
/// with point pairs, the road trajectories.
///
/// # Errors
/// When a box is not a box, the tracker refuses its parameters, the pairs give no homography,
/// or an output cannot be written.
pub fn track(det: &Otdet, o: &TrackOptions<'_>) -> Result<TrackSummary, TrackFileError> {
    let frames = camera_frames(det, o.input_path)?;
    let (tracks, total) = match (o.tracker, o.pairs) {
        (TrackerKind::Iou, _) => track_iou(det, &frames, o.cfg)?,
        (TrackerKind::Fusion, Some(p)) => track_fused_camera(det, &frames, &o.cfg, p)?,
        (TrackerKind::Fusion, None) => return Err(TrackFileError::NoPairs),
    };
    let origin = det.metadata.box_origin();
    let boxes: usize = tracks.iter().map(|t| t.detections.len()).sum();
    let write_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| TrackFileError::Io {
            action: "write",
            path,
            source,
        }
    };
    // the boxes were read once already (`camera_frames`): they are boxes
    let text_err = |path: &Path, source: trajx_core::CoreError| TrackFileError::Box {
        path: path.to_path_buf(),
        frame: 0,
        index: 0,
        detection: String::new(),
        source,
    };
    if o.out_file
        .extension()
        .is_some_and(|e| e == "ottrk" || e == "json")
    {
        let md = det
            .metadata
            .with_tracking(&tracker_info(o.tracker, &o.cfg), o.run_id);
        write_ottrk(
            o.out_file,
            &md,
            &o.input_path.display().to_string(),
            &tracks,
        )
        .map_err(|source| TrackFileError::Otc {
            path: o.out_file.to_path_buf(),
            source,
        })?;
    } else {
        let text = motchallenge(&tracks, origin).map_err(|e| text_err(o.input_path, e))?;
        std::fs::write(o.out_file, text).map_err(write_err(o.out_file))?;
    }
    let mut trajectories = None;
    if let Some(pairs_path) = o.pairs {
        let h = fit_pairs(pairs_path, None, None)?.homography;
        let csv = trajectories_csv(&tracks, origin, &h).map_err(|e| text_err(o.input_path, e))?;
        std::fs::write(o.trajectories_csv, csv).map_err(write_err(o.trajectories_csv))?;
        trajectories = Some(o.trajectories_csv.to_path_buf());
    }
    Ok(TrackSummary {
        kept: tracks.len(),
        total,
        boxes,
        trajectories_csv: trajectories,
    })
}
