//! The offline tools: `eval mot`, `export`, `transform`, `calibrate homography`, `track`.
//! Each reads files, calls one library, writes files.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use trajx_core::{BBox, CameraDetection, ObjectClass, SensorId, Timestamp};
use trajx_eval::mot::{Matching, MotChallengeOptions, read_motchallenge};
use trajx_geometry::{
    Homography, HomographyConfig, HomographyFit, RansacConfig, fit_homography_with_holdout,
};
use trajx_track::{IouConfig, track_iou};

/// `trajx-rs eval mot`: CLEAR MOT and identity metrics of MOTChallenge files.
pub fn eval_mot(
    gt: &Path,
    test: &Path,
    distance_m: Option<f64>,
    min_iou: f64,
    json: bool,
) -> Result<()> {
    let opts = MotChallengeOptions {
        world_points: distance_m.is_some(),
        ..MotChallengeOptions::default()
    };
    let gt_seq =
        read_motchallenge(gt, &opts).with_context(|| format!("ground truth {}", gt.display()))?;
    let test_seq =
        read_motchallenge(test, &opts).with_context(|| format!("results {}", test.display()))?;
    let matching = match distance_m {
        Some(d) => Matching::Distance { max_distance_m: d },
        None => Matching::Iou { min_iou },
    };
    let s = trajx_eval::mot::evaluate(&gt_seq, &test_seq, matching)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        println!(
            "| IDF1 | IDP | IDR | Rcll | Prcn | GT | MT | PT | ML | FP | FN | IDs | FM | MOTA | MOTP |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
        println!(
            "| {:.6} | {:.6} | {:.6} | {:.6} | {:.6} | {} | {} | {} | {} | {} | {} | {} | {} | {:.6} | {:.6} |",
            s.idf1,
            s.idp,
            s.idr,
            s.recall,
            s.precision,
            s.num_unique_objects,
            s.mostly_tracked,
            s.partially_tracked,
            s.mostly_lost,
            s.num_false_positives,
            s.num_misses,
            s.num_switches,
            s.num_fragmentations,
            s.mota,
            s.motp
        );
    }
    Ok(())
}

/// `trajx-rs export`: highD-style and per-sample CSV from a recording's trajectories.
pub fn export(recordings: &[PathBuf], out: &Path, frame_rate_hz: f64) -> Result<()> {
    let trajectories = crate::demo::read_trajectories(recordings)?;
    let cfg = trajx_log::export::HighDConfig {
        frame_rate_hz,
        ..Default::default()
    };
    trajx_log::export::write_highd(&trajectories, &cfg, out)?;
    let n = trajx_log::export::write_samples_csv(&trajectories, &out.join("samples.csv"))?;
    println!(
        "{} trajectories -> {} (highD-style), {n} samples -> samples.csv",
        trajectories.len(),
        out.display()
    );
    Ok(())
}

/// Source and destination points of a pair file.
type PointLists = (Vec<[f64; 2]>, Vec<[f64; 2]>);

/// A point pair file: OTVision `.otrfpts` (JSON), or CSV rows `u_px,v_px,x,y`.
fn read_pairs(path: &Path) -> Result<PointLists> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut src = Vec::new();
    let mut dst = Vec::new();
    if path.extension().is_some_and(|e| e == "otrfpts") {
        // {"1": {"x_px":..,"y_px":..,"lon_utm"|"x_utm":..,"lat_utm"|"y_utm":..}, ...}
        let v: serde_json::Value = serde_json::from_str(&text).context("not JSON")?;
        let obj = v
            .as_object()
            .context("an .otrfpts file is a JSON object of points")?;
        for (k, p) in obj {
            let num = |names: &[&str]| -> Result<f64> {
                names
                    .iter()
                    .find_map(|n| p.get(*n).and_then(serde_json::Value::as_f64))
                    .with_context(|| format!("point {k}: missing {}", names.join("/")))
            };
            src.push([num(&["x_px"])?, num(&["y_px"])?]);
            dst.push([num(&["x_utm", "lon_utm"])?, num(&["y_utm", "lat_utm"])?]);
        }
    } else {
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let v: Result<Vec<f64>, _> = line.split(',').map(|s| s.trim().parse::<f64>()).collect();
            match v {
                Ok(v) if v.len() >= 4 => {
                    src.push([v[0], v[1]]);
                    dst.push([v[2], v[3]]);
                }
                _ if n == 0 => {}
                _ => bail!(
                    "{}:{}: expected `u_px,v_px,x,y`, got `{line}`",
                    path.display(),
                    n + 1
                ),
            }
        }
    }
    Ok((src, dst))
}

fn fit(
    pairs: &Path,
    holdout: Option<&Path>,
    ransac_threshold: Option<f64>,
) -> Result<HomographyFit> {
    let (src, dst) = read_pairs(pairs)?;
    let (hs, hd) = match holdout {
        Some(h) => read_pairs(h)?,
        None => (Vec::new(), Vec::new()),
    };
    let cfg = HomographyConfig {
        ransac: ransac_threshold.map(|threshold| RansacConfig {
            threshold,
            ..RansacConfig::default()
        }),
        ..HomographyConfig::default()
    };
    fit_homography_with_holdout(&src, &dst, &hs, &hd, &cfg)
        .with_context(|| format!("homography from {}", pairs.display()))
}

/// `trajx-rs calibrate homography`: fits `road_from_image`, reports residuals and hold-out errors,
/// writes the homography as JSON.
pub fn calibrate_homography(
    pairs: &Path,
    holdout: Option<&Path>,
    ransac_threshold: Option<f64>,
    out: &Path,
) -> Result<()> {
    let f = fit(pairs, holdout, ransac_threshold)?;
    println!("pair  inlier  residual");
    for (i, (r, inl)) in f.residuals.iter().zip(&f.inliers).enumerate() {
        println!("{i:4}  {:6}  {r:.4}", if *inl { "yes" } else { "no" });
    }
    println!(
        "rms inlier residual {:.4} (destination units)",
        f.rms_inlier_residual
    );
    if let Some(h) = &f.holdout {
        println!(
            "hold-out: rms {:.4}, max {:.4} over {} points",
            h.rms,
            h.max,
            h.residuals.len()
        );
    }
    std::fs::write(out, serde_json::to_string_pretty(&f)?)
        .with_context(|| format!("cannot write {}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}

/// `trajx-rs transform`: applies a homography (a file written by `calibrate homography`, or one
/// fitted on the spot from a point-pair file) to a CSV of points (`x,y` in the first two
/// columns, a header line allowed), forwards or in reverse.
pub fn transform(
    homography: Option<&Path>,
    pairs: Option<&Path>,
    input: &Path,
    out: &Path,
    reverse: bool,
) -> Result<()> {
    let h: Homography = match (homography, pairs) {
        (Some(p), None) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read {}", p.display()))?;
            let f: HomographyFit = serde_json::from_str(&text)
                .with_context(|| format!("{} is not a homography file", p.display()))?;
            f.homography
        }
        (None, Some(p)) => fit(p, None, None)?.homography,
        _ => bail!("give exactly one of --homography and --pairs"),
    };
    let h = if reverse { h.inverse()? } else { h };
    let text = std::fs::read_to_string(input)
        .with_context(|| format!("cannot read {}", input.display()))?;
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
            bail!(
                "{}:{}: expected two numbers first, got `{line}`",
                input.display(),
                i + 1
            );
        };
        match h.apply([x, y]) {
            Some([u, v]) => writeln!(csv, "{x},{y},{u},{v}")?,
            None => writeln!(csv, "{x},{y},,")?, // on the vanishing line
        }
        n += 1;
    }
    std::fs::write(out, csv).with_context(|| format!("cannot write {}", out.display()))?;
    println!("{n} points -> {}", out.display());
    Ok(())
}

/// Detection frames of an OpenTrafficCam `.otdet` file (box centres and sizes, per frame) or a
/// MOTChallenge `det.txt` (1-based pixels), with frame times from the frame number and rate.
fn read_detections(path: &Path, fps: f64) -> Result<Vec<(u64, Vec<CameraDetection>)>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let at = |frame: u64| {
        #[allow(clippy::cast_precision_loss)]
        Timestamp::from_secs_f64(frame as f64 / fps)
    };
    let mut frames: BTreeMap<u64, Vec<CameraDetection>> = BTreeMap::new();
    if text.trim_start().starts_with('{') {
        let v: serde_json::Value = serde_json::from_str(&text).context("not JSON")?;
        let data = v
            .get("data")
            .and_then(serde_json::Value::as_object)
            .context("an .otdet file has a `data` object")?;
        for (k, f) in data {
            let frame: u64 = k.parse().with_context(|| format!("frame key `{k}`"))?;
            let dets = f
                .get("detections")
                .or_else(|| f.get("classified"))
                .and_then(serde_json::Value::as_array);
            let list = frames.entry(frame).or_default();
            for d in dets.into_iter().flatten() {
                let num = |n: &str| {
                    d.get(n)
                        .and_then(serde_json::Value::as_f64)
                        .with_context(|| format!("frame {k}: detection without `{n}`"))
                };
                let bbox = BBox::from_centre_size(num("x")?, num("y")?, num("w")?, num("h")?)?;
                let class = ObjectClass::from_name(
                    d.get("class")
                        .and_then(serde_json::Value::as_str)
                        .unwrap_or(""),
                );
                list.push(CameraDetection {
                    t: at(frame),
                    sensor: SensorId(0),
                    bbox,
                    class,
                    score: num("confidence")?,
                });
            }
        }
    } else {
        for (n, line) in text.lines().enumerate() {
            let v: Vec<f64> = line
                .split(',')
                .filter_map(|s| s.trim().parse().ok())
                .collect();
            if v.len() < 7 {
                if line.trim().is_empty() {
                    continue;
                }
                bail!(
                    "{}:{}: a MOTChallenge line has at least 7 fields",
                    path.display(),
                    n + 1
                );
            }
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let frame = v[0] as u64;
            let bbox = BBox::new(v[2] - 1.0, v[3] - 1.0, v[2] - 1.0 + v[4], v[3] - 1.0 + v[5])?;
            frames.entry(frame).or_default().push(CameraDetection {
                t: at(frame),
                sensor: SensorId(0),
                bbox,
                class: ObjectClass::Unknown,
                score: v[6],
            });
        }
    }
    // frames without detections still count (the keep-alive counts missed frames)
    if let (Some(&first), Some(&last)) = (frames.keys().next(), frames.keys().last()) {
        for f in first..=last {
            frames.entry(f).or_default();
        }
    }
    Ok(frames.into_iter().collect())
}

/// `trajx-rs track`: the baseline IoU tracker (or the fusion tracker, camera-only, which needs a
/// homography) over a detection file; writes MOTChallenge results.
pub fn track(
    input: &Path,
    fps: f64,
    cfg: IouConfig,
    fusion_pairs: Option<&Path>,
    out: &Path,
) -> Result<()> {
    let frames = read_detections(input, fps)?;
    let (tracks, total, name) = match fusion_pairs {
        None => {
            let all = track_iou(cfg, frames.iter().map(|(f, d)| (*f, d.as_slice())))?;
            let total = all.len();
            let kept = all
                .iter()
                .filter(|t| cfg.keeps(t))
                .map(|t| OutTrack {
                    id: t.id.0,
                    hits: t.hits.iter().map(|h| (h.frame, h.detection)).collect(),
                })
                .collect();
            (kept, total, "IOU")
        }
        Some(pairs) => {
            let kept = track_fused_camera(&frames, fps, &cfg, pairs)?;
            let total = kept.len();
            (kept, total, "trajx-rs fusion (camera only)")
        }
    };
    let boxes: usize = tracks.iter().map(|t| t.hits.len()).sum();
    let text = if out.extension().is_some_and(|e| e == "json" || e == "ottrk") {
        ottrk(input, fps, &cfg, name, &tracks)?
    } else {
        let mut rows: Vec<(u64, u64, BBox)> = tracks
            .iter()
            .flat_map(|t| t.hits.iter().map(|(f, d)| (*f, t.id, d.bbox)))
            .collect();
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
        csv
    };
    std::fs::write(out, text).with_context(|| format!("cannot write {}", out.display()))?;
    println!(
        "{} tracks kept of {total}, {boxes} boxes -> {}",
        tracks.len(),
        out.display()
    );
    Ok(())
}

/// A reported track: its id and its detections with their frame numbers.
struct OutTrack {
    id: u64,
    hits: Vec<(u64, CameraDetection)>,
}

/// The fusion tracker in camera-only mode on image detections: footpoints mapped to the road
/// with a homography fitted on `pairs`, tracked by IoU + Kalman gate with time-based keep-alive
/// (`sigma_l`, `sigma_h`, `sigma_iou`, `t_min` from `cfg`); the reported tracks keep the boxes
/// of their camera updates.
fn track_fused_camera(
    frames: &[(u64, Vec<CameraDetection>)],
    fps: f64,
    cfg: &IouConfig,
    pairs: &Path,
) -> Result<Vec<OutTrack>> {
    // the tracker works in a local metric frame: move projected (e.g. UTM) road points to their
    // centroid so positions are metres near the origin
    let (src, mut dst) = read_pairs(pairs)?;
    #[allow(clippy::cast_precision_loss)]
    let n = dst.len().max(1) as f64;
    let c = dst
        .iter()
        .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    for p in &mut dst {
        *p = [p[0] - c[0], p[1] - c[1]];
    }
    let h = trajx_geometry::fit_homography(&src, &dst, &HomographyConfig::default())
        .with_context(|| format!("homography from {}", pairs.display()))?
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
    for (frame, dets) in frames {
        #[allow(clippy::cast_precision_loss)]
        let t = Timestamp::from_secs_f64(*frame as f64 / fps);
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
    Ok(finished
        .into_iter()
        .map(|f| OutTrack {
            id: f.track_id.0,
            hits: f
                .steps
                .iter()
                .filter_map(|s| match &s.observation {
                    Some(trajx_track::Observation::Camera { measurement, .. }) => {
                        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                        let frame = (s.t.as_secs_f64() * fps).round() as u64;
                        Some((frame, measurement.detection))
                    }
                    _ => None,
                })
                .collect(),
        })
        .collect())
}

/// OpenTrafficCam's `.ottrk` layout: the input's metadata (when it was an `.otdet`) plus the
/// tracker's parameters, and every kept detection with `track-id`, `first`, `finished`, box
/// centre and size, frame and occurrence time.
fn ottrk(
    input: &Path,
    fps: f64,
    cfg: &IouConfig,
    tracker: &str,
    kept: &[OutTrack],
) -> Result<String> {
    let mut metadata = std::fs::read_to_string(input)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get("metadata").cloned())
        .unwrap_or_else(|| serde_json::json!({}));
    metadata["tracking"] = serde_json::json!({
        "otvision_version": "trajx-rs",
        "tracker": { "name": tracker, "sigma_l": cfg.sigma_l, "sigma_h": cfg.sigma_h,
                     "sigma_iou": cfg.sigma_iou, "t_min": cfg.t_min, "t_miss_max": cfg.t_miss_max },
        "frame_rate_hz": fps,
    });
    let mut detections = Vec::new();
    for t in kept {
        for (k, (frame, d)) in t.hits.iter().enumerate() {
            let b = d.bbox;
            let [cx, cy] = b.centre_px();
            detections.push((
                *frame,
                t.id,
                serde_json::json!({
                    "class": d.class.name(),
                    "confidence": d.score,
                    "x": cx, "y": cy, "w": b.width_px(), "h": b.height_px(),
                    "interpolated-detection": false,
                    "first": k == 0,
                    "finished": k + 1 == t.hits.len(),
                    "track-id": t.id,
                    "frame": frame,
                    "occurrence": d.t.as_secs_f64(),
                }),
            ));
        }
    }
    detections.sort_by_key(|d| (d.0, d.1));
    let doc = serde_json::json!({
        "metadata": metadata,
        "data": { "detections": detections.into_iter().map(|d| d.2).collect::<Vec<_>>() },
    });
    Ok(serde_json::to_string(&doc)?)
}

/// `trajx-rs eval table`: the paper's Table I, plots and de-bias profiles from a recording and
/// the test vehicle's dGPS logs (one per run). The camera-only and radar-only columns come from
/// replaying the recording's raw measurements in those modes.
pub fn eval_table(
    recordings: &[PathBuf],
    dgps: &[PathBuf],
    pose: &Path,
    antenna: [f64; 2],
    debias: Option<&Path>,
    clock_offset_secs: Option<f64>,
    out: &Path,
) -> Result<()> {
    use trajx_eval::eval::{ClockSearch, EvalConfig, Mode, RunInput};
    let pose: trajx_eval::frames::SetupPose = serde_json::from_str(
        &std::fs::read_to_string(pose)
            .with_context(|| format!("cannot read {}", pose.display()))?,
    )
    .with_context(|| format!("{} is not a Setup pose (JSON)", pose.display()))?;
    let antenna = trajx_eval::frames::AntennaOffset {
        forward_m: antenna[0],
        left_m: antenna[1],
    };
    let (raw, cfg) = crate::replay::read_recording(recordings)?;
    let cfg = cfg.context("the recording holds no site configuration")?;
    let fused = crate::demo::read_trajectories(recordings)?;
    let camera = crate::replay::run_offline(
        &cfg,
        trajx_track::SensorMode::CameraOnly,
        raw.clone(),
        None,
        || {},
    )?;
    let radar =
        crate::replay::run_offline(&cfg, trajx_track::SensorMode::RadarOnly, raw, None, || {})?;
    let mut tracks = BTreeMap::from([
        (Mode::Fused, fused),
        (Mode::Camera, camera),
        (Mode::Radar, radar),
    ]);
    if let Some(path) = debias {
        // a profile made for one mode corrects that mode's trajectories
        let profile = trajx_eval::debias::BiasProfile::load(path)
            .with_context(|| format!("de-bias profile {}", path.display()))?;
        if let Some(trs) = tracks.get_mut(&profile.mode) {
            *trs = trs.iter().map(|t| profile.apply(t)).collect();
        }
    }
    let runs = dgps
        .iter()
        .enumerate()
        .map(|(k, p)| {
            RunInput::from_gnss_file(format!("run{k}"), p, pose, antenna, tracks.clone())
                .with_context(|| format!("dGPS log {}", p.display()))
        })
        .collect::<Result<Vec<_>>>()?;
    let cfg = match clock_offset_secs {
        Some(c) => EvalConfig {
            clock_offset_secs: c,
            ..EvalConfig::default()
        },
        None => EvalConfig {
            clock_search: Some(ClockSearch::default()),
            ..EvalConfig::default()
        },
    };
    let report = trajx_eval::evaluate(&runs, &cfg)?;
    for p in report.write_outputs(out)? {
        println!("wrote {}", p.display());
    }
    println!("{}", report.to_markdown());
    Ok(())
}

/// Checkerboard corners of several views: image size and, per view, the board-plane corner
/// positions and the detected pixels (the layout of `fixtures/geometry/checkerboard_opencv.json`;
/// other fields are ignored).
#[derive(Debug, serde::Deserialize)]
struct CornerFile {
    image_width_px: u32,
    image_height_px: u32,
    views: Vec<trajx_geometry::CalibrationView>,
}

/// `trajx-rs calibrate camera`: Zhang's method on checkerboard corners; writes a calibration
/// file (TOML) the site configuration can point to.
pub fn calibrate_camera(corners: &Path, out: &Path) -> Result<()> {
    let text = std::fs::read_to_string(corners)
        .with_context(|| format!("cannot read {}", corners.display()))?;
    let c: CornerFile = serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: expected image_width_px, image_height_px, views",
            corners.display()
        )
    })?;
    let cal = trajx_geometry::calibrate(
        &c.views,
        c.image_width_px,
        c.image_height_px,
        &trajx_geometry::CalibrationConfig::default(),
    )?;
    let i = cal.model.intrinsics;
    let d = cal.model.distortion;
    println!(
        "fx {:.3} fy {:.3} cx {:.3} cy {:.3} px; k1 {:.5} k2 {:.5} p1 {:.6} p2 {:.6} k3 {:.5}",
        i.fx_px, i.fy_px, i.cx_px, i.cy_px, d.k1, d.k2, d.p1, d.p2, d.k3
    );
    println!(
        "RMS reprojection error {:.4} px over {} views",
        cal.rms_reprojection_px,
        c.views.len()
    );
    let file = trajx_geometry::CameraCalibration {
        model: cal.model,
        camera_from_setup: None,
        rms_reprojection_px: Some(cal.rms_reprojection_px),
    };
    std::fs::write(out, file.to_toml()?)
        .with_context(|| format!("cannot write {}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}

/// `trajx-rs calibrate map`: `map_from_setup` from point pairs (CSV `x_setup,y_setup,x_map,y_map`),
/// rigid (Umeyama) or with scale; writes the pose as JSON and prints the residuals.
pub fn calibrate_map(pairs: &Path, similarity: bool, out: &Path) -> Result<()> {
    let (src, dst) = read_pairs(pairs)?;
    let json = if similarity {
        let s = trajx_geometry::fit_similarity2(&src, &dst)?;
        let res: Vec<f64> = src
            .iter()
            .zip(&dst)
            .map(|(a, b)| {
                let p = s.transform_point(*a);
                (p[0] - b[0]).hypot(p[1] - b[1])
            })
            .collect();
        println!("residuals m: {res:.3?}");
        serde_json::to_string_pretty(&s)?
    } else {
        let p = trajx_geometry::fit_rigid2(&src, &dst)?;
        let rms = trajx_geometry::rms_residual_m(|q| p.transform_point(q), &src, &dst);
        println!("rms residual {rms:.4} m");
        serde_json::to_string_pretty(&p)?
    };
    std::fs::write(out, json).with_context(|| format!("cannot write {}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}
