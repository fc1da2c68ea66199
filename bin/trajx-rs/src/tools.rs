//! The offline tools: `eval mot`, `export`, `transform`, `calibrate homography` (`track` is
//! `trackcmd`).
//! Each reads files, calls one library, writes files.

use std::path::Path;

use anyhow::{Context, Result, bail};
use trajx_daemon::track_file::fit_pairs as fit;
use trajx_eval::mot::{Matching, MotChallengeOptions, read_motchallenge};
use trajx_geometry::{Homography, HomographyFit};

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
        let v = trajx_eval::mot::summary_json(&s, &h);
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("{}", trajx_eval::mot::summary_markdown(&s, &h));
    }
    Ok(())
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
    let (csv, n) = trajx_daemon::track_file::transform_csv(&h, &text, input)?;
    std::fs::write(out, csv).with_context(|| format!("cannot write {}", out.display()))?;
    println!("{n} points -> {}", out.display());
    Ok(())
}

/// `trajx-rs eval table`: `trajx_daemon::demo::eval_table`, with a spinner; prints the
/// files and the table.
pub fn eval_table(o: &trajx_daemon::demo::EvalTableOptions<'_>) -> Result<()> {
    let bar = crate::outputs::spinner("eval table: camera-only and radar-only replays, Table I");
    let (report, written) = trajx_daemon::demo::eval_table(o)?;
    bar.finish_and_clear();
    for p in written {
        println!("wrote {}", p.display());
    }
    println!("{}", report.to_markdown());
    Ok(())
}

/// `trajx-rs calibrate camera`: Zhang's method on checkerboard corners; writes a calibration
/// file (TOML) the site configuration can point to.
pub fn calibrate_camera(corners: &Path, out: &Path) -> Result<()> {
    let text = std::fs::read_to_string(corners)
        .with_context(|| format!("cannot read {}", corners.display()))?;
    let c: trajx_geometry::CornerFile = serde_json::from_str(&text).with_context(|| {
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
    let (src, dst) = trajx_log::otc::read_point_pairs(pairs)?;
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
