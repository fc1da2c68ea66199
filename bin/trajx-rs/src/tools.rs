//! The offline tools: `eval mot`, `export`, `transform`, `calibrate homography` (`track` is
//! `trackcmd`).
//! Each reads files, calls one library, writes files.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use trajx_eval::mot::{Matching, MotChallengeOptions, read_motchallenge};
use trajx_geometry::{
    Homography, HomographyConfig, HomographyFit, RansacConfig, fit_homography_with_holdout,
};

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
    let h = trajx_eval::mot::hota(&gt_seq, &test_seq, matching)?;
    if json {
        // CLEAR MOT and identity metrics as before, HOTA beside them
        let mut v = serde_json::to_value(&s)?;
        if let Some(m) = v.as_object_mut() {
            m.insert("hota".into(), h.hota_mean.into());
            m.insert("det_a".into(), h.det_a_mean.into());
            m.insert("ass_a".into(), h.ass_a_mean.into());
            m.insert("loc_a".into(), h.loc_a_mean.into());
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "| HOTA | DetA | AssA | IDF1 | IDP | IDR | Rcll | Prcn | GT | MT | PT | ML | FP | FN | IDs | FM | MOTA | MOTP |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
        print!(
            "| {:.6} | {:.6} | {:.6} ",
            h.hota_mean, h.det_a_mean, h.ass_a_mean
        );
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

/// Source and destination points of a pair file.
pub(crate) type PointLists = (Vec<[f64; 2]>, Vec<[f64; 2]>);

/// A point pair file: OTVision `.otrfpts` (JSON), or CSV rows `u_px,v_px,x,y`.
pub(crate) fn read_pairs(path: &Path) -> Result<PointLists> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut src = Vec::new();
    let mut dst = Vec::new();
    if path.extension().is_some_and(|e| e == "otrfpts") {
        // {"1": {"x_px":..,"y_px":..,"lon_utm"|"x_utm":..,"lat_utm"|"y_utm":..}, ...}
        let v: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("{} is not JSON", path.display()))?;
        let obj = v.as_object().with_context(|| {
            format!(
                "{}: an .otrfpts file is a JSON object of points",
                path.display()
            )
        })?;
        for (k, p) in obj {
            let num = |names: &[&str]| -> Result<f64> {
                names
                    .iter()
                    .find_map(|n| p.get(*n).and_then(serde_json::Value::as_f64))
                    .with_context(|| {
                        format!("{}: point {k}: missing {}", path.display(), names.join("/"))
                    })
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
                Ok(v) if v.len() >= 4 && v[..4].iter().any(|x| !x.is_finite()) => bail!(
                    "{}:{}: every coordinate must be finite, got `{line}`",
                    path.display(),
                    n + 1
                ),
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

/// A homography fitted on a pair file (with hold-out pairs and RANSAC where given), as
/// `calibrate homography` and `transform --pairs` fit it.
pub(crate) fn fit(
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
    crate::outputs::check_recordings(recordings)?;
    let pose: trajx_eval::frames::SetupPose = serde_json::from_str(
        &std::fs::read_to_string(pose)
            .with_context(|| format!("cannot read {}", pose.display()))?,
    )
    .with_context(|| format!("{} is not a Setup pose (JSON)", pose.display()))?;
    let antenna = trajx_eval::frames::AntennaOffset {
        forward_m: antenna[0],
        left_m: antenna[1],
    };
    let bar = crate::outputs::spinner("eval table: camera-only and radar-only replays, Table I");
    let (raw, cfg) = crate::replay::read_recording(recordings)?;
    let cfg = cfg.context("the recording holds no site configuration")?;
    let (records, _) = crate::outputs::read_records(recordings)?;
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
    let site = cfg;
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
    let names = recordings
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let report = trajx_eval::evaluate(&runs, &cfg)
        .with_context(|| format!("evaluating {names} against the dGPS logs"))?;
    let mut written = report
        .write_outputs(out)
        .with_context(|| format!("cannot write the evaluation into {}", out.display()))?;
    let pic = crate::outputs::map_picture(&records, Some(&site), "fused trajectories on the map")
        .with_context(|| format!("map picture of {names}"))?;
    written.extend(
        trajx_eval::plots::write_map_picture(
            &pic,
            &out.join("plots/map"),
            &trajx_eval::plots::PlotConfig::default(),
        )
        .with_context(|| format!("cannot write the map picture into {}", out.display()))?,
    );
    bar.finish_and_clear();
    for p in written {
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
