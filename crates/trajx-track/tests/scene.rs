//! A scripted roadside scene built from simple kinematics (no simulator): a camera on an 8 m
//! pole looking down a three-lane road and a radar at the same mount.
//!
//! * V1 (car, fast lane) approaches from 215 m: radar only until the camera sees it (110 m);
//!   on its way it overtakes a slow truck (V4) and the two boxes cross in the image, the car
//!   being occluded while the truck covers more than half of its box.
//! * V2 and V3 follow each other closely in the far lane; the camera drops out for 0.28 s
//!   (7 frames) while they pass 40 m: after the gap the follower sits where the leader was.
//! * V5 recedes from the mount in the opposite lane; every detection is also missed at random
//!   (3 %).
//!
//! The fused tracker must keep one pure track per vehicle (no identity switch, no
//! fragmentation); the baseline IoU tracker, fed the same camera detections, must show both.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::collections::{BTreeMap, BTreeSet};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use trajx_core::{
    BBox, CameraDetection, CameraMeasurement, ObjectClass, RadarMeasurement, RadarObject,
    ReferencePoint, SampleKind, SensorFrame, SensorId, Timestamp,
};
use trajx_track::{
    FinaliseConfig, FinishedTrack, FusionConfig, FusionTracker, IouConfig, IouTracker, Observation,
    SensorMode, finalise,
};

const BASE_NS: i64 = 1_700_000_000_000_000_000;
const CAM: SensorId = SensorId(1);
const RADAR: SensorId = SensorId(2);

type V3 = [f64; 3];
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// A pinhole camera at `(0, 0, height)` in the Setup frame.
struct Camera {
    height_m: f64,
    f_px: f64,
    cx: f64,
    cy: f64,
    width_px: f64,
    height_px: f64,
    fwd: V3,
    right: V3,
    down: V3,
}

impl Camera {
    fn new(height_m: f64, yaw_rad: f64, pitch_rad: f64) -> Self {
        let fwd = [
            pitch_rad.cos() * yaw_rad.cos(),
            pitch_rad.cos() * yaw_rad.sin(),
            -pitch_rad.sin(),
        ];
        let right = [yaw_rad.sin(), -yaw_rad.cos(), 0.0];
        let down = cross(fwd, right);
        Self {
            height_m,
            f_px: 1200.0,
            cx: 960.0,
            cy: 540.0,
            width_px: 1920.0,
            height_px: 1080.0,
            fwd,
            right,
            down,
        }
    }

    fn project(&self, p: V3) -> Option<[f64; 2]> {
        let w = [p[0], p[1], p[2] - self.height_m];
        let zc = dot(w, self.fwd);
        if zc < 1.0 {
            return None;
        }
        Some([
            self.cx + self.f_px * dot(w, self.right) / zc,
            self.cy + self.f_px * dot(w, self.down) / zc,
        ])
    }

    fn ground(&self, uv: [f64; 2]) -> [f64; 2] {
        let a = (uv[0] - self.cx) / self.f_px;
        let b = (uv[1] - self.cy) / self.f_px;
        let d: V3 = std::array::from_fn(|i| self.fwd[i] + a * self.right[i] + b * self.down[i]);
        let s = -self.height_m / d[2];
        [s * d[0], s * d[1]]
    }

    /// d(ground)/d(u, v), by central differences.
    fn jacobian(&self, uv: [f64; 2]) -> [[f64; 2]; 2] {
        let h = 0.5;
        let du = (
            self.ground([uv[0] + h, uv[1]]),
            self.ground([uv[0] - h, uv[1]]),
        );
        let dv = (
            self.ground([uv[0], uv[1] + h]),
            self.ground([uv[0], uv[1] - h]),
        );
        [
            [
                (du.0[0] - du.1[0]) / (2.0 * h),
                (dv.0[0] - dv.1[0]) / (2.0 * h),
            ],
            [
                (du.0[1] - du.1[1]) / (2.0 * h),
                (dv.0[1] - dv.1[1]) / (2.0 * h),
            ],
        ]
    }

    fn bbox(&self, v: &Vehicle, x_front: f64) -> Option<BBox> {
        let rear = x_front - v.speed_mps.signum() * v.length_m;
        let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for x in [x_front, rear] {
            for y in [v.lane_y_m - v.width_m / 2.0, v.lane_y_m + v.width_m / 2.0] {
                for z in [0.0, v.height_m] {
                    let [u, w] = self.project([x, y, z])?;
                    u0 = u0.min(u);
                    u1 = u1.max(u);
                    v0 = v0.min(w);
                    v1 = v1.max(w);
                }
            }
        }
        if u0 < 0.0 || v0 < 0.0 || u1 > self.width_px || v1 > self.height_px {
            return None;
        }
        BBox::new(u0, v0, u1, v1).ok()
    }
}

struct Vehicle {
    id: usize,
    lane_y_m: f64,
    x0_m: f64,
    t0_secs: f64,
    speed_mps: f64,
    length_m: f64,
    width_m: f64,
    height_m: f64,
    class: ObjectClass,
}

impl Vehicle {
    fn front_x(&self, t: f64) -> Option<f64> {
        let x = self.x0_m + self.speed_mps * (t - self.t0_secs);
        (t >= self.t0_secs && (5.0..=230.0).contains(&x)).then_some(x)
    }
}

fn vehicles() -> Vec<Vehicle> {
    let car = |id, lane_y_m, x0_m, t0_secs, speed_mps| Vehicle {
        id,
        lane_y_m,
        x0_m,
        t0_secs,
        speed_mps,
        length_m: 4.6,
        width_m: 1.9,
        height_m: 1.5,
        class: ObjectClass::Car,
    };
    vec![
        car(1, -5.5, 215.0, 0.0, -25.0),
        car(2, -9.0, 110.0, 0.5, -15.0),
        car(3, -9.0, 118.25, 0.5, -15.0),
        Vehicle {
            id: 4,
            lane_y_m: -2.0,
            x0_m: 120.0,
            t0_secs: 2.5,
            speed_mps: -12.0,
            length_m: 16.0,
            width_m: 2.5,
            height_m: 4.0,
            class: ObjectClass::Truck,
        },
        car(5, 2.0, 14.0, 1.0, 20.0),
    ]
}

/// Frames of the scene with the truth vehicle of every measurement, keyed by
/// `(t_ns, sensor, index)`.
struct Scene {
    frames: Vec<SensorFrame>,
    truth: BTreeMap<(i64, u16, usize), usize>,
    camera_frames: Vec<(u64, Vec<CameraDetection>, Vec<usize>)>,
    occluded: usize,
    dropout_t_secs: f64,
}

fn scene() -> Scene {
    let cam = Camera::new(8.0, -0.12, 8f64.to_radians());
    let vs = vehicles();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let n01 = Normal::new(0.0, 1.0).unwrap();
    let mut frames = Vec::new();
    let mut truth = BTreeMap::new();
    let mut camera_frames = Vec::new();
    let mut occluded = 0;
    let duration_secs = 9.0;
    // V2 reaches 40 m at t = 0.5 + 70 / 15
    let dropout_t_secs = 0.5 + 70.0 / 15.0;
    // camera 25 Hz (+3 ms), radar 20 Hz
    let mut events: Vec<(i64, bool)> = Vec::new();
    for k in 0..(duration_secs * 25.0) as i64 {
        events.push((k * 40_000_000 + 3_000_000, true));
    }
    for k in 0..(duration_secs * 20.0) as i64 {
        events.push((k * 50_000_000, false));
    }
    events.sort_unstable();
    let mut cam_frame_no = 0u64;
    for (ns, is_cam) in events {
        let t_secs = ns as f64 * 1e-9;
        let t = Timestamp::from_nanos(BASE_NS + ns);
        if is_cam {
            cam_frame_no += 1;
            let dropout = (dropout_t_secs..dropout_t_secs + 0.28).contains(&t_secs);
            // visible boxes, nearest first (for occlusion)
            let mut seen: Vec<(f64, &Vehicle, f64, BBox)> = Vec::new();
            for v in &vs {
                let Some(x) = v.front_x(t_secs) else { continue };
                let range = x.hypot(v.lane_y_m);
                if !(13.0..=110.0).contains(&range) {
                    continue;
                }
                if let Some(b) = cam.bbox(v, x) {
                    seen.push((range, v, x, b));
                }
            }
            seen.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut meas = Vec::new();
            let mut dets = Vec::new();
            let mut ids = Vec::new();
            for (i, (_, v, x, b)) in seen.iter().enumerate() {
                let hidden = seen[..i]
                    .iter()
                    .any(|(_, _, _, nb)| nb.intersection_px2(b) > 0.5 * b.area_px2());
                if hidden {
                    occluded += 1;
                }
                let random_miss = rng.gen_bool(0.03);
                if dropout || hidden || random_miss {
                    continue;
                }
                let s_px = 1.0;
                let nb = BBox::new(
                    b.x_min_px + s_px * n01.sample(&mut rng),
                    b.y_min_px + s_px * n01.sample(&mut rng),
                    b.x_max_px + s_px * n01.sample(&mut rng),
                    b.y_max_px + s_px * n01.sample(&mut rng),
                )
                .unwrap();
                let foot = b.bottom_centre_px();
                let j = cam.jacobian(foot);
                let sigma_foot_px = 1.5;
                let (du, dv) = (
                    sigma_foot_px * n01.sample(&mut rng),
                    sigma_foot_px * n01.sample(&mut rng),
                );
                let floor = 0.05f64;
                let mut cov = [[0.0; 2]; 2];
                for r in 0..2 {
                    for c in 0..2 {
                        cov[r][c] = sigma_foot_px.powi(2) * (j[r][0] * j[c][0] + j[r][1] * j[c][1])
                            + if r == c { floor * floor } else { 0.0 };
                    }
                }
                cov[1][0] = cov[0][1];
                let position_m = [
                    x + j[0][0] * du + j[0][1] * dv + floor * n01.sample(&mut rng),
                    v.lane_y_m + j[1][0] * du + j[1][1] * dv + floor * n01.sample(&mut rng),
                ];
                let detection = CameraDetection {
                    t,
                    sensor: CAM,
                    bbox: nb,
                    class: if rng.gen_bool(0.9) {
                        v.class
                    } else {
                        ObjectClass::Bus
                    },
                    score: rng.gen_range(0.55..0.95),
                };
                truth.insert((t.as_nanos(), CAM.0, meas.len()), v.id);
                ids.push(v.id);
                dets.push(detection);
                meas.push(CameraMeasurement {
                    detection,
                    position_m,
                    position_cov: cov,
                    width_m: Some(v.width_m + 0.1 * n01.sample(&mut rng)),
                });
            }
            camera_frames.push((cam_frame_no, dets, ids));
            frames.push(SensorFrame::Camera {
                t,
                sensor: CAM,
                measurements: meas,
            });
        } else {
            let mut meas = Vec::new();
            for v in &vs {
                let Some(x) = v.front_x(t_secs) else { continue };
                let range = x.hypot(v.lane_y_m);
                if range > 220.0 {
                    continue;
                }
                let (sr, sa) = (0.25, 0.005);
                let az = v.lane_y_m.atan2(x);
                let (c, s) = (az.cos(), az.sin());
                let (vr, vt) = (sr * sr, (range * sa).powi(2));
                let pcov = [
                    [c * c * vr + s * s * vt, c * s * (vr - vt)],
                    [c * s * (vr - vt), s * s * vr + c * c * vt],
                ];
                let (er, et) = (sr * n01.sample(&mut rng), range * sa * n01.sample(&mut rng));
                let position_m = [x + c * er - s * et, v.lane_y_m + s * er + c * et];
                let velocity_mps = [
                    v.speed_mps + 0.15 * n01.sample(&mut rng),
                    0.15 * n01.sample(&mut rng),
                ];
                let vcov = [[0.0225, 0.0], [0.0, 0.0225]];
                let object = RadarObject {
                    t,
                    sensor: RADAR,
                    object_id: v.id as u32,
                    position_m,
                    position_cov: pcov,
                    velocity_mps,
                    velocity_cov: vcov,
                    acceleration_mps2: None,
                    heading_rad: None,
                    length_m: Some(v.length_m + 0.3 * n01.sample(&mut rng)),
                    width_m: Some(v.width_m + 0.2 * n01.sample(&mut rng)),
                    height_m: Some(v.height_m + 0.2 * n01.sample(&mut rng)),
                    reference_point: ReferencePoint::FrontCentre,
                    class: v.class,
                    existence_probability: Some(0.95),
                };
                truth.insert((t.as_nanos(), RADAR.0, meas.len()), v.id);
                meas.push(RadarMeasurement {
                    position_m,
                    position_cov: pcov,
                    velocity_mps,
                    velocity_cov: vcov,
                    object,
                });
            }
            frames.push(SensorFrame::Radar {
                t,
                sensor: RADAR,
                measurements: meas,
            });
        }
    }
    Scene {
        frames,
        truth,
        camera_frames,
        occluded,
        dropout_t_secs,
    }
}

/// Per track, the sequence of truth ids of its measurements.
fn fused_tracks(scene: &Scene, mode: SensorMode) -> (Vec<FinishedTrack>, Vec<Vec<usize>>) {
    let mut tracker = FusionTracker::new(FusionConfig {
        mode,
        ..FusionConfig::default()
    })
    .unwrap();
    let mut finished = Vec::new();
    for f in &scene.frames {
        let out = tracker.process(f).unwrap();
        assert!(out.skipped.is_empty(), "{:?}", out.skipped);
        finished.extend(out.finished);
    }
    finished.extend(tracker.finish_all());
    finished.sort_by_key(|t| t.track_id);
    let ids = finished
        .iter()
        .map(|tr| {
            tr.steps
                .iter()
                .filter_map(|s| {
                    let index = match s.observation.as_ref()? {
                        Observation::Camera { index, .. } | Observation::Radar { index, .. } => {
                            *index
                        }
                    };
                    Some(scene.truth[&(s.t.as_nanos(), s.sensor.0, index)])
                })
                .collect()
        })
        .collect();
    (finished, ids)
}

/// (identity switches, fragmented vehicles): a switch is a change of truth id along a track; a
/// vehicle is fragmented when its measurements are spread over more than one track.
fn errors(tracks: &[Vec<usize>]) -> (usize, BTreeSet<usize>) {
    let switches = tracks
        .iter()
        .map(|t| t.windows(2).filter(|w| w[0] != w[1]).count())
        .sum();
    let mut owners: BTreeMap<usize, BTreeSet<usize>> = BTreeMap::new();
    for (k, t) in tracks.iter().enumerate() {
        for &id in t {
            owners.entry(id).or_default().insert(k);
        }
    }
    let fragmented = owners
        .into_iter()
        .filter(|(_, o)| o.len() > 1)
        .map(|(id, _)| id)
        .collect();
    (switches, fragmented)
}

#[test]
fn fused_tracker_keeps_identities_where_the_iou_baseline_breaks() {
    let scene = scene();
    assert!(scene.occluded > 0, "the crossing must occlude");
    let (finished, ids) = fused_tracks(&scene, SensorMode::Fused);
    for (tr, t) in finished.iter().zip(&ids) {
        eprintln!(
            "fused {}: {} steps, truth {:?}",
            tr.track_id,
            tr.steps.len(),
            t.iter().collect::<BTreeSet<_>>()
        );
    }
    let (switches, fragmented) = errors(&ids);
    assert_eq!(switches, 0, "fused tracker switched identities");
    assert!(
        fragmented.is_empty(),
        "fused tracker fragmented {fragmented:?}"
    );
    let covered: BTreeSet<usize> = ids.iter().flatten().copied().collect();
    assert_eq!(covered, (1..=5).collect(), "every vehicle tracked");
    // V1 is one track from radar-only at 200+ m through the camera range
    let v1 = ids.iter().position(|t| t.contains(&1)).unwrap();
    let first = &finished[v1].steps[0];
    assert!(
        first.filtered.x[0] > 200.0,
        "V1 starts at {}",
        first.filtered.x[0]
    );
    assert!(
        finished[v1]
            .steps
            .iter()
            .any(|s| matches!(s.observation, Some(Observation::Camera { .. }))),
        "V1 also seen by the camera"
    );
    // the gap shows as predicted samples in the leader's track
    let v2 = ids.iter().position(|t| t.contains(&2)).unwrap();
    assert!(
        finished[v2]
            .steps
            .iter()
            .any(|s| s.kind == SampleKind::Predicted)
    );

    // the baseline on the same camera detections
    let mut iou = IouTracker::new(IouConfig {
        t_miss_max: 12,
        ..IouConfig::default()
    })
    .unwrap();
    let cfg = *iou.config();
    let mut tracks = Vec::new();
    for (n, dets, _) in &scene.camera_frames {
        tracks.extend(iou.process(*n, dets));
    }
    tracks.extend(iou.finish_all());
    let frame_ids: BTreeMap<u64, &Vec<usize>> = scene
        .camera_frames
        .iter()
        .map(|(n, _, ids)| (*n, ids))
        .collect();
    let base_ids: Vec<Vec<usize>> = tracks
        .iter()
        .filter(|t| cfg.keeps(t))
        .map(|t| {
            t.hits
                .iter()
                .map(|h| frame_ids[&h.frame][h.index])
                .collect()
        })
        .collect();
    for t in &base_ids {
        eprintln!("iou track: {t:?}");
    }
    let (b_switches, b_fragmented) = errors(&base_ids);
    eprintln!(
        "baseline: {b_switches} switches, fragmented {b_fragmented:?}; dropout at {} s",
        scene.dropout_t_secs
    );
    assert!(b_switches > 0, "the baseline should switch identities here");
    assert!(
        !b_fragmented.is_empty(),
        "the baseline should fragment here"
    );
}

#[test]
fn single_sensor_modes_use_only_their_sensor() {
    let scene = scene();
    let (radar, ids) = fused_tracks(&scene, SensorMode::RadarOnly);
    assert!(
        radar
            .iter()
            .all(|t| t.steps.iter().all(|s| s.sensor == RADAR))
    );
    assert_eq!(errors(&ids).0, 0);
    let (camera, _) = fused_tracks(&scene, SensorMode::CameraOnly);
    assert!(!camera.is_empty());
    assert!(
        camera
            .iter()
            .all(|t| t.steps.iter().all(|s| s.sensor == CAM))
    );
}

#[test]
fn finalised_trajectories_are_deterministic_and_plausible() {
    let scene = scene();
    let (a, ids) = fused_tracks(&scene, SensorMode::Fused);
    let (b, _) = fused_tracks(&scene, SensorMode::Fused);
    assert_eq!(a, b, "the tracker is deterministic");
    let cfg = FinaliseConfig {
        resample_hz: Some(25.0),
        ..FinaliseConfig::default()
    };
    for (tr, truth) in a.iter().zip(&ids) {
        let t1 = finalise(tr, &cfg).unwrap();
        let t2 = finalise(
            &b[a.iter().position(|x| x.track_id == tr.track_id).unwrap()],
            &cfg,
        )
        .unwrap();
        assert_eq!(t1, t2, "finalisation is deterministic");
        let v = &vehicles()[truth[0] - 1];
        assert_eq!(t1.class, v.class, "{}", tr.track_id);
        let w = t1.width_m.unwrap();
        assert!((w - v.width_m).abs() < 0.15, "width {w} vs {}", v.width_m);
        let l = t1.length_m.unwrap();
        assert!((l - v.length_m).abs() < 0.3, "length {l} vs {}", v.length_m);
        // 25 Hz grid, headings along the driving direction
        for w in t1.points.windows(2) {
            assert_eq!(w[1].t.nanos_since(w[0].t), 40_000_000);
        }
        let expect = if v.speed_mps < 0.0 {
            std::f64::consts::PI
        } else {
            0.0
        };
        for p in &t1.points {
            let d = (p.heading_rad - expect + std::f64::consts::PI)
                .rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            assert!(d.abs() < 0.1, "heading {} vs {expect}", p.heading_rad);
            let t_secs = p.t.nanos_since(Timestamp::from_nanos(BASE_NS)) as f64 * 1e-9;
            let x = v.x0_m + v.speed_mps * (t_secs - v.t0_secs);
            assert!(
                (p.position_m[0] - x).abs() < 1.5 && (p.position_m[1] - v.lane_y_m).abs() < 0.6,
                "{}: {:?} vs ({x}, {})",
                tr.track_id,
                p.position_m,
                v.lane_y_m
            );
        }
        assert!(t1.points.iter().any(|p| p.kind == SampleKind::Interpolated));
    }
}
