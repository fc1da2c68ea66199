//! What the user takes elsewhere: the highD-style export (with its lane markings from the
//! recording's map or the command line), the trajectories-on-the-map picture of `plot` and
//! `eval table`, the check that the files these commands read are MCAP at all, and their
//! progress spinners.

use std::io::Read as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use trajx_core::SensorKind;
use trajx_geometry::Pose2;
use trajx_log::TrajectoryRecord;

/// MCAP's magic, the first eight bytes of every MCAP file.
const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Refuses files that are not MCAP recordings (missing, unreadable, or not starting with MCAP's
/// magic), naming the file and the reason, before a command reads them.
pub fn check_recordings(files: &[PathBuf]) -> Result<()> {
    for f in files {
        let mut head = [0u8; 8];
        let n = std::fs::File::open(f)
            .and_then(|mut file| file.read(&mut head))
            .with_context(|| format!("cannot read the recording {}", f.display()))?;
        if n < MCAP_MAGIC.len() || &head != MCAP_MAGIC {
            bail!(
                "{} is not an MCAP recording: it starts with {:?} ({n} bytes read), not MCAP's magic",
                f.display(),
                String::from_utf8_lossy(&head[..n])
            );
        }
    }
    Ok(())
}

/// A spinner with the elapsed time on standard error, for commands that take more than a
/// second; hidden when standard error is not a terminal (indicatif's default target).
pub fn spinner(message: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    bar.set_message(message.to_owned());
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    bar
}

/// The trajectory records (with their Map and WGS84 positions) and the stored site
/// configuration of a recording.
pub fn read_records(
    files: &[PathBuf],
) -> Result<(Vec<TrajectoryRecord>, Option<trajx_daemon::SiteConfig>)> {
    check_recordings(files)?;
    let mut out = Vec::new();
    let mut cfg = None;
    for f in files {
        let log = trajx_log::LogReader::open(f)
            .with_context(|| format!("cannot open the recording {}", f.display()))?;
        if cfg.is_none()
            && let Some(text) = log
                .site()
                .and_then(|s| s.entries.get("config_toml").cloned())
        {
            cfg = Some(
                trajx_daemon::SiteConfig::parse(&text)
                    .with_context(|| format!("the configuration stored in {}", f.display()))?,
            );
        }
        for r in log.trajectories() {
            out.push(r.with_context(|| format!("a trajectory of {}", f.display()))?);
        }
    }
    Ok((out, cfg))
}

/// `y` of a polyline where it crosses `x = x_m`, with the sign of its direction along `x` there.
fn crossing(points: &[[f64; 2]], x_m: f64) -> Option<(f64, f64)> {
    points.windows(2).find_map(|w| {
        let (a, b) = (w[0], w[1]);
        let (lo, hi) = if a[0] <= b[0] {
            (a[0], b[0])
        } else {
            (b[0], a[0])
        };
        if x_m < lo || x_m > hi || (b[0] - a[0]).abs() < 1e-9 {
            return None;
        }
        let f = (x_m - a[0]) / (b[0] - a[0]);
        Some((a[1] + f * (b[1] - a[1]), (b[0] - a[0]).signum()))
    })
}

/// Half width of the band around the crossing line in which vehicles tell a lane's traffic
/// direction, metres.
const DIRECTION_BAND_M: f64 = 10.0;

/// The highD lane markings of a site map where its driving lanes cross `x = x_m` of the Setup
/// frame (the middle of the observed area): per lane its two borders and its traffic direction,
/// the sign of the mean `vx` of the trajectory samples inside it within
/// [`DIRECTION_BAND_M`] of the line (maps disagree on which side drives which way), else
/// OpenDRIVE's right-hand convention (right lanes along `+s`, left lanes along `-s`); see
/// `trajx_log::export::lane_markings`.
pub fn markings_from_map(
    map: &trajx_map::Map,
    map_from_setup: &Pose2,
    x_m: f64,
    records: &[TrajectoryRecord],
) -> (Vec<f64>, Vec<f64>) {
    let near: Vec<([f64; 2], f64)> = records
        .iter()
        .flat_map(|r| &r.trajectory.points)
        .filter(|p| (p.position_m[0] - x_m).abs() <= DIRECTION_BAND_M)
        .map(|p| (p.position_m, p.velocity_mps[0]))
        .collect();
    let setup_from_map = map_from_setup.inverse();
    let mut lanes = Vec::new();
    for lane in trajx_map::render::lane_polygons(map, 1.0) {
        if lane.lane_type != trajx_map::LaneType::Driving {
            continue;
        }
        let n = lane.points_m.len() / 2;
        let to_setup = |p: &[f64; 2]| setup_from_map.transform_point(*p);
        let outer: Vec<[f64; 2]> = lane.points_m[..n].iter().map(to_setup).collect();
        let inner: Vec<[f64; 2]> = lane.points_m[n..].iter().rev().map(to_setup).collect();
        if let (Some((yo, dir)), Some((yi, _))) = (crossing(&outer, x_m), crossing(&inner, x_m)) {
            let (lo, hi) = (yo.min(yi), yo.max(yi));
            let vx: f64 = near
                .iter()
                .filter(|(p, _)| p[1] >= lo && p[1] <= hi)
                .map(|(_, vx)| vx)
                .sum();
            let traffic = if vx != 0.0 {
                vx.signum()
            } else if lane.lane_id < 0 {
                dir
            } else {
                -dir
            };
            lanes.push((traffic, [yo, yi]));
        }
    }
    trajx_log::export::lane_markings(&lanes)
}

/// `trajx-rs export --format csv`: highD's three files and the per-sample CSV (with Map and
/// WGS84 positions) of a recording's trajectories; lane markings from `highd`, else from the
/// recording's map.
pub fn export_csv(
    recordings: &[PathBuf],
    out: &Path,
    mut highd: trajx_log::export::HighDConfig,
) -> Result<()> {
    let bar = spinner("export");
    let (records, cfg) = read_records(recordings)?;
    if records.is_empty() {
        bail!(
            "no trajectories in {}: nothing to export",
            recordings
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if highd.upper_lane_markings_m.is_empty()
        && highd.lower_lane_markings_m.is_empty()
        && let Some(cfg) = &cfg
        && let Some(m) = trajx_daemon::site::map_site(cfg)?
    {
        let xs: Vec<f64> = records
            .iter()
            .flat_map(|r| &r.trajectory.points)
            .map(|p| p.position_m[0])
            .collect();
        let mid = 0.5
            * (xs.iter().copied().fold(f64::INFINITY, f64::min)
                + xs.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        (highd.upper_lane_markings_m, highd.lower_lane_markings_m) =
            markings_from_map(&m.map, &m.map_from_setup, mid, &records);
        tracing::info!(
            upper = ?highd.upper_lane_markings_m,
            lower = ?highd.lower_lane_markings_m,
            "lane markings from the recording's map"
        );
    }
    let trajectories: Vec<trajx_core::Trajectory> =
        records.iter().map(|r| r.trajectory.clone()).collect();
    let written = trajx_log::export::write_highd(&trajectories, &highd, out)
        .with_context(|| format!("cannot export to {}", out.display()))?;
    let n = trajx_log::export::write_samples(&records, &out.join("samples.csv"))?;
    bar.finish_and_clear();
    println!(
        "{} trajectories -> {} (highD: {}), {n} samples -> samples.csv",
        records.len(),
        out.display(),
        written
            .files
            .iter()
            .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

/// Range of the radar fields of view drawn on the map picture, metres (the simulator's ARS548
/// default; the site configuration does not say).
pub const RADAR_FOV_RANGE_M: f64 = 250.0;
/// Half opening angle of the radar fields of view drawn, degrees (as above).
pub const RADAR_FOV_HALF_DEG: f64 = 30.0;

/// The trajectories-on-the-map picture of a recording: the map's lane borders and centre lines
/// (when the site has a map), trajectories coloured by class, each radar's field of view (a
/// wedge of [`RADAR_FOV_RANGE_M`] and [`RADAR_FOV_HALF_DEG`]) and each camera's surveyed ground
/// area (the hull of its homography's road points), all in the map frame (Setup without a map).
pub fn map_picture(
    records: &[TrajectoryRecord],
    cfg: Option<&trajx_daemon::SiteConfig>,
    title: &str,
) -> Result<trajx_eval::plots::MapPicture> {
    use trajx_log::foxglove::MapLineKind;
    let mut pic = trajx_eval::plots::MapPicture {
        title: title.to_owned(),
        margin_m: 15.0,
        ..Default::default()
    };
    let map = match cfg {
        Some(c) => trajx_daemon::site::map_site(c)?,
        None => None,
    };
    let map_from_setup = map
        .as_ref()
        .map_or(Pose2::new(0.0, 0.0, 0.0), |m| m.map_from_setup);
    if let Some(m) = &map {
        for l in trajx_daemon::site::map_lines(&m.map, 1.0) {
            match l.kind {
                MapLineKind::Border => pic.lane_lines_m.push(l.points_m),
                MapLineKind::Centre => pic.centre_lines_m.push(l.points_m),
            }
        }
    }
    for r in records {
        let pts = r
            .trajectory
            .points
            .iter()
            .map(|p| map_from_setup.transform_point(p.position_m))
            .collect();
        pic.trajectories.push((r.trajectory.class, pts));
    }
    if let Some(c) = cfg {
        for r in &c.radar {
            let mount = Pose2::new(r.mount.x_m, r.mount.y_m, r.mount.yaw_rad);
            let half = RADAR_FOV_HALF_DEG.to_radians();
            let mut poly = vec![map_from_setup.transform_point(mount.transform_point([0.0, 0.0]))];
            for k in 0..=16 {
                let a = -half + 2.0 * half * f64::from(k) / 16.0;
                let p = [RADAR_FOV_RANGE_M * a.cos(), RADAR_FOV_RANGE_M * a.sin()];
                poly.push(map_from_setup.transform_point(mount.transform_point(p)));
            }
            pic.fields_of_view.push((
                format!(
                    "{} field of view",
                    trajx_log::foxglove::sensor_frame(
                        SensorKind::Radar,
                        trajx_core::SensorId(r.id)
                    )
                    .replace('/', " ")
                ),
                poly,
            ));
        }
        for (i, cam) in c.camera.iter().enumerate() {
            let site = trajx_daemon::site::camera_site(i, cam)?;
            let pts: Vec<[f64; 2]> = trajx_daemon::site::point_pairs(&cam.homography)?
                .iter()
                .map(|p| {
                    map_from_setup.transform_point(site.setup_from_road.transform_point(p.road_m))
                })
                .collect();
            pic.fields_of_view.push((
                format!("camera {} surveyed area", cam.id),
                convex_hull(&pts),
            ));
        }
    }
    Ok(pic)
}

/// The convex hull of points (Andrew's monotone chain), counter-clockwise.
fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// `trajx-rs plot`: the trajectories-on-the-map picture of any recording, `<out>/map.png` and
/// `.svg`.
pub fn plot(recordings: &[PathBuf], out: &Path) -> Result<Vec<PathBuf>> {
    let bar = spinner("plot");
    let (records, cfg) = read_records(recordings)?;
    let title = format!(
        "{}: {} trajectories",
        cfg.as_ref().map_or("recording", |c| c.site.as_str()),
        records.len()
    );
    let pic = map_picture(&records, cfg.as_ref(), &title)?;
    let files = trajx_eval::plots::write_map_picture(
        &pic,
        &out.join("map"),
        &trajx_eval::plots::PlotConfig::default(),
    )?;
    bar.finish_and_clear();
    for f in &files {
        println!("wrote {}", f.display());
    }
    Ok(files)
}
