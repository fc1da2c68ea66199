//! `trajx-rs track`: OTVision's IoU tracker, or our camera-only fusion tracker, on a detection
//! file (OpenTrafficCam `.otdet`, bz2 or plain, an `.ottrk` read as its detections, a
//! MOTChallenge `det.txt`, or a trajx-rs MCAP recording's camera detections), or straight from a video through the detector (one command: the
//! `.otdet`, the `.ottrk` and, with point pairs, the road / UTM trajectories).
//!
//! Boxes are read with the file's own convention (centre up to otdet 1.0, top-left corner from
//! 1.1, see `trajx_log::otc::BoxOrigin`). OTVision's tracker reads `x, y` as the centre in every
//! version, so on newer files its IoU is that of boxes shifted by half their size; on
//! OTAnalytics' test file of the Cars-Cyclist clip both give the same tracks (`tests/otc.rs`).
//!
//! Which tracks are written follows OTVision's current tracker (`IouTracker.track_frame` and
//! `TrackedChunk` of OTVision's `track` package): a track that ends because it was missed in
//! more than `t_miss_max` consecutive frames is kept when its best confidence reached `sigma_h`
//! and its **frame span** `last_frame - first_frame` is at least `t_min` (not its number of
//! detections); tracks still alive at the end of the input are all kept, unfiltered.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use trajx_core::{CameraDetection, ObjectClass, SensorId, Timestamp};
use trajx_geometry::{Homography, HomographyConfig};
use trajx_log::otc::{
    BoxOrigin, OtcDetection, OtcFrame, OtcMetadata, Otdet, OutTrack, TrackerInfo, write_ottrk,
};
use trajx_track::{IouConfig, IouTracker};

/// The tracker to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackerKind {
    /// OTVision's IoU tracker (frame-based), reproduced exactly.
    Iou,
    /// Our fusion tracker, camera-only: IoU and a Kalman gate on the road, time-based keep-alive
    /// (needs point pairs for the homography).
    Fusion,
}

/// Where the detections come from.
#[derive(Debug, Clone)]
pub enum TrackInput<'a> {
    /// A detection file.
    File(&'a Path),
    /// A video run through the detector first.
    Video(crate::detectcmd::DetectOptions<'a>),
}

/// Options of the command.
#[derive(Debug, Clone)]
pub struct TrackOptions<'a> {
    /// The detections.
    pub input: TrackInput<'a>,
    /// Frame rate, Hz, where the input does not give it (MOTChallenge files).
    pub fps: Option<f64>,
    /// The IoU tracker's parameters (the fusion tracker takes `sigma_*` and `t_min` too).
    pub cfg: IouConfig,
    /// Which tracker.
    pub tracker: TrackerKind,
    /// Point pairs pixel -> road / UTM (`.otrfpts` or CSV `u,v,x,y`): the fusion tracker's
    /// homography, and the trajectories written beside the tracks.
    pub pairs: Option<&'a Path>,
    /// A folder, or the results file (`.ottrk` bz2, `.json` plain JSON, else MOTChallenge).
    pub out: &'a Path,
}

/// A detection file as frames of detections (OTVision's or MOTChallenge).
///
/// # Errors
/// When the file cannot be read or parsed; the message names it.
pub fn read_detection_file(path: &Path, fps: Option<f64>) -> Result<Otdet> {
    let head = {
        use std::io::Read as _;
        let mut buf = [0u8; 64];
        let n = std::fs::File::open(path)
            .and_then(|mut f| f.read(&mut buf))
            .with_context(|| format!("cannot read {}", path.display()))?;
        buf[..n].to_vec()
    };
    let json = head.starts_with(b"BZh")
        || head
            .iter()
            .find(|b| !b.is_ascii_whitespace())
            .is_some_and(|b| *b == b'{');
    if json {
        return Otdet::read(path).with_context(|| format!("detection file {}", path.display()));
    }
    if head.starts_with(b"\x89MCAP") {
        return read_mcap_detections(path, fps);
    }
    // MOTChallenge det.txt: 1-based pixels, no classes, no times
    let fps = fps.unwrap_or(DEFAULT_FPS);
    let seq =
        trajx_eval::mot::read_motchallenge(path, &trajx_eval::mot::MotChallengeOptions::default())
            .with_context(|| format!("MOTChallenge file {}", path.display()))?;
    let mut frames = Vec::new();
    for (&frame, objects) in seq.frames() {
        let frame =
            u64::try_from(frame).with_context(|| format!("{}: frame {frame}", path.display()))?;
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
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("detections");
    let video = trajx_log::otc::VideoInfo {
        filename: stem.to_string(),
        filetype: String::new(),
        width_px: 0,
        height_px: 0,
        recorded_fps: fps,
        number_of_frames: frames.last().map_or(0, |f: &OtcFrame| f.frame),
        recorded_start: Timestamp::EPOCH,
    };
    let model = trajx_log::otc::ModelInfo {
        name: "MOTChallenge".into(),
        weights: path.display().to_string(),
        iou_threshold: 0.0,
        image_size_px: 0,
        confidence_threshold: 0.0,
        classes: Vec::new(),
    };
    Ok(Otdet {
        metadata: OtcMetadata::new_otdet(&video, &model),
        frames,
    })
}

/// The camera detection frames of a trajx-rs recording (`detect`'s MCAP, or the daemon's):
/// frames numbered from 1 in time order, classes under our names, the frame rate from the
/// median frame interval unless given.
fn read_mcap_detections(path: &Path, fps: Option<f64>) -> Result<Otdet> {
    let log = trajx_log::LogReader::open(path)
        .with_context(|| format!("recording {}", path.display()))?;
    let mut camera: Vec<trajx_core::DetectionFrame> = Vec::new();
    for r in log.raw_measurements() {
        if let trajx_log::RawRecord::Camera(f) =
            r.with_context(|| format!("recording {}", path.display()))?
        {
            camera.push(f);
        }
    }
    if camera.is_empty() {
        bail!(
            "{}: the recording holds no camera detections",
            path.display()
        );
    }
    let mut dts: Vec<f64> = camera
        .windows(2)
        .map(|w| w[1].t.secs_since(w[0].t))
        .filter(|d| *d > 0.0)
        .collect();
    dts.sort_by(f64::total_cmp);
    let fps = fps
        .or_else(|| dts.get(dts.len() / 2).map(|d| 1.0 / d))
        .unwrap_or(DEFAULT_FPS);
    let start = camera[0].t;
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
    let video = trajx_log::otc::VideoInfo {
        filename: path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("recording")
            .to_string(),
        filetype: String::new(),
        width_px: 0,
        height_px: 0,
        recorded_fps: fps,
        number_of_frames: frames.len() as u64,
        recorded_start: start,
    };
    let model = trajx_log::otc::ModelInfo {
        name: "trajx-rs".into(),
        weights: path.display().to_string(),
        iou_threshold: 0.0,
        image_size_px: 0,
        confidence_threshold: 0.0,
        classes: ObjectClass::ALL
            .iter()
            .map(|c| c.name().to_string())
            .collect(),
    };
    Ok(Otdet {
        metadata: OtcMetadata::new_otdet(&video, &model),
        frames,
    })
}

/// OTVision's default frame rate where nothing gives one, Hz.
const DEFAULT_FPS: f64 = 20.0;

/// Epoch seconds of a 1-based frame.
fn frame_secs(frame: u64, fps: f64, start: Timestamp) -> f64 {
    #[expect(
        clippy::cast_precision_loss,
        reason = "frame numbers are far below 2^52"
    )]
    let k = frame.saturating_sub(1) as f64;
    start.as_secs_f64() + k / fps
}

/// The tracker's input: every frame from the first to the last (frames without detections
/// count as missed frames), each detection's box read with the file's origin, its class mapped
/// to ours (the file's own name is kept for the output).
/// Most frames from a detection file's first to its last frame number (about 4.6 days at
/// 25 fps).
const MAX_FRAME_SPAN: u64 = 10_000_000;

fn camera_frames(det: &Otdet) -> Result<Vec<(u64, f64, Vec<CameraDetection>)>> {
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
        bail!(
            "frames {first} to {last} span more than {MAX_FRAME_SPAN} frames \
             (the tracker steps through every frame between; is a frame number wrong?)"
        );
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
            let bbox = d
                .bbox(origin)
                .with_context(|| format!("frame {n}, detection {i}: {d:?}"))?;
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

/// A detection of the input, by frame and index.
fn input_detection<'a>(
    index: &BTreeMap<u64, (f64, &'a [OtcDetection])>,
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
    frames: &[(u64, f64, Vec<CameraDetection>)],
    cfg: IouConfig,
) -> Result<(Vec<OutTrack>, usize)> {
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
                    let (secs, d) = input_detection(&index, h.frame, h.index)
                        .with_context(|| format!("track {}: frame {} lost", t.id.0, h.frame))?;
                    Ok((h.frame, secs, d.clone()))
                })
                .collect::<Result<Vec<_>>>()?;
            Ok(OutTrack {
                id: t.id.0,
                detections,
                finished: true,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((tracks, total))
}

fn det_index(det: &Otdet) -> BTreeMap<u64, (f64, &[OtcDetection])> {
    det.frames
        .iter()
        .map(|f| (f.frame, (f.occurrence_secs, f.detections.as_slice())))
        .collect()
}

/// The fusion tracker in camera-only mode: footpoints mapped to the road with a homography
/// fitted on `pairs` (moved to their centroid, so the tracker works in metres near the origin),
/// IoU + Kalman gate, time-based keep-alive (`sigma_l`, `sigma_h`, `sigma_iou`, `t_min` from
/// `cfg`); the written tracks keep the boxes of their camera updates.
fn track_fused_camera(
    det: &Otdet,
    frames: &[(u64, f64, Vec<CameraDetection>)],
    cfg: &IouConfig,
    pairs: &crate::tools::PointLists,
) -> Result<(Vec<OutTrack>, usize)> {
    let (src, dst) = pairs;
    #[expect(clippy::cast_precision_loss, reason = "a handful of points")]
    let n = dst.len().max(1) as f64;
    let c = dst
        .iter()
        .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    let local: Vec<[f64; 2]> = dst.iter().map(|p| [p[0] - c[0], p[1] - c[1]]).collect();
    let h = trajx_geometry::fit_homography(src, &local, &HomographyConfig::default())
        .context("homography from the point pairs")?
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
    for (k, (n, _, dets)) in frames.iter().enumerate() {
        let t = dets
            .first()
            .map_or_else(|| Timestamp::from_secs_f64(frames[k].1), |d| d.t);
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
            let Some(trajx_track::Observation::Camera { measurement, .. }) = &s.observation else {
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

/// The homography of a pair file, fitted as `transform --pairs` fits it.
///
/// # Errors
/// When the pairs do not give a homography.
fn pairs_homography(path: &Path) -> Result<Homography> {
    Ok(crate::tools::fit(path, None, None)?.homography)
}

/// The trajectories on the road: every written detection's footpoint (centre of the box's
/// lower edge) mapped with the pairs' homography. Columns `u_px,v_px` first, so `transform`
/// reads the file as it is.
fn trajectories_csv(tracks: &[OutTrack], origin: BoxOrigin, h: &Homography) -> Result<String> {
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
        match h.apply([u, v]) {
            Some([x, y]) => writeln!(csv, "{u},{v},{x},{y},{id},{frame},{secs},{}", d.class)?,
            None => writeln!(csv, "{u},{v},,,{id},{frame},{secs},{}", d.class)?,
        }
    }
    Ok(csv)
}

/// MOTChallenge results: `frame,id,left,top,width,height,1,-1,-1,-1`, 1-based pixels.
fn motchallenge(tracks: &[OutTrack], origin: BoxOrigin) -> Result<String> {
    let mut rows = Vec::new();
    for t in tracks {
        for (frame, _, d) in &t.detections {
            rows.push((*frame, t.id, d.bbox(origin)?));
        }
    }
    rows.sort_by_key(|r| (r.0, r.1));
    let mut csv = String::new();
    for (frame, id, b) in &rows {
        writeln!(
            csv,
            "{frame},{id},{:.3},{:.3},{:.3},{:.3},1,-1,-1,-1",
            b.x_min_px + 1.0,
            b.y_min_px + 1.0,
            b.width_px(),
            b.height_px()
        )?;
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

/// Whether `out` names a folder: it exists as one, or has no extension.
fn is_folder(out: &Path) -> bool {
    out.is_dir() || out.extension().is_none()
}

/// Runs the command.
///
/// # Errors
/// When the input cannot be read, the tracker refuses its parameters, or an output cannot be
/// written.
pub fn track(o: &TrackOptions<'_>) -> Result<()> {
    let folder = matches!(o.input, TrackInput::Video(_)) || is_folder(o.out);
    if folder {
        std::fs::create_dir_all(o.out)
            .with_context(|| format!("cannot create {}", o.out.display()))?;
    }
    let (det, input_path, stem): (Otdet, PathBuf, String) = match &o.input {
        TrackInput::File(path) => {
            let stem = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("tracks")
                .trim_end_matches(".detections")
                .to_string();
            (read_detection_file(path, o.fps)?, path.to_path_buf(), stem)
        }
        TrackInput::Video(d) => {
            let det = crate::detectcmd::detect_otdet(d, true)?;
            let stem = crate::detectcmd::video_stem(d.input);
            let path = o.out.join(format!("{stem}.otdet"));
            det.write(&path)
                .with_context(|| format!("cannot write {}", path.display()))?;
            println!("wrote {}", path.display());
            (det, path, stem)
        }
    };
    let frames =
        camera_frames(&det).with_context(|| format!("detection file {}", input_path.display()))?;
    let pairs = o.pairs.map(crate::tools::read_pairs).transpose()?;
    let (tracks, total) = match (o.tracker, &pairs) {
        (TrackerKind::Iou, _) => track_iou(&det, &frames, o.cfg)?,
        (TrackerKind::Fusion, Some(p)) => track_fused_camera(&det, &frames, &o.cfg, p)?,
        (TrackerKind::Fusion, None) => {
            bail!("the fusion tracker works on the road: give point pairs (--pairs)")
        }
    };
    let origin = det.metadata.box_origin();
    let boxes: usize = tracks.iter().map(|t| t.detections.len()).sum();
    let out_file = if folder {
        o.out.join(format!("{stem}.ottrk"))
    } else {
        o.out.to_path_buf()
    };
    if out_file
        .extension()
        .is_some_and(|e| e == "ottrk" || e == "json")
    {
        let run_id = format!("trajx-rs-{stem}");
        let md = det
            .metadata
            .with_tracking(&tracker_info(o.tracker, &o.cfg), &run_id);
        write_ottrk(&out_file, &md, &input_path.display().to_string(), &tracks)
            .with_context(|| format!("cannot write {}", out_file.display()))?;
    } else {
        std::fs::write(&out_file, motchallenge(&tracks, origin)?)
            .with_context(|| format!("cannot write {}", out_file.display()))?;
    }
    println!(
        "{} tracks kept of {total}, {boxes} boxes -> {}",
        tracks.len(),
        out_file.display()
    );
    if let Some(pairs_path) = o.pairs {
        let h = pairs_homography(pairs_path)?;
        let csv_path = if folder {
            o.out.join(format!("{stem}.trajectories.csv"))
        } else {
            out_file.with_extension("trajectories.csv")
        };
        std::fs::write(&csv_path, trajectories_csv(&tracks, origin, &h)?)
            .with_context(|| format!("cannot write {}", csv_path.display()))?;
        println!("road trajectories -> {}", csv_path.display());
    }
    Ok(())
}
