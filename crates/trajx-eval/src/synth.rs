//! A synthetic version of the paper's experiment, for tests, benchmarks and the daemon's demo.
//!
//! A test vehicle drives towards the sensor setup (Setup `x` decreasing from
//! [`SynthConfig::start_range_m`] to [`SynthConfig::end_range_m`]), accelerating or braking,
//! and on "entry" runs changes lane as on a highway entry. Its dGPS antenna is logged as NMEA
//! (`GGA`, `RMC`, `HDT` at [`SynthConfig::gnss_rate_hz`]) from the setup pose; camera, radar and
//! fused trajectories are the truth seen through a known clock offset, a known distance-dependent
//! bias per mode and seeded noise, plus a second vehicle in the neighbouring lane that the
//! association must reject. Everything known is returned, so tests can check what the
//! evaluation recovers.
//!
//! The full traffic and sensor simulator of the project is `trajx-sim`; this module only makes
//! evaluation inputs.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use trajx_core::{
    ObjectClass, SampleKind, Sensors, Timestamp, TrackId, Trajectory, TrajectoryFrame,
    TrajectoryPoint,
};

use crate::eval::{Mode, ReferenceInput, RunInput};
use crate::frames::{AntennaOffset, SetupPose};
use crate::gnss::{NmeaConfig, civil_from_timestamp, parse_nmea, time_of_day_ns};
use crate::reference::wrap_pi;

/// Error model of one mode: `measured = truth - (bias_at_0 + bias_per_100m * d / 100) + noise`,
/// so that the evaluation's error (reference minus measurement) has mean
/// `bias_at_0 + bias_per_100m * d / 100`. Order: `[x_m, y_m, vx_mps, vy_mps]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModeErrorModel {
    /// Bias at the setup, per quantity.
    pub bias_at_0: [f64; 4],
    /// Extra bias per 100 m of range, per quantity.
    pub bias_per_100m: [f64; 4],
    /// Noise standard deviation at 100 m (scaled linearly with range), per quantity.
    pub noise_std_at_100m: [f64; 4],
    /// Sample rate of the trajectory, Hz.
    pub rate_hz: f64,
}

/// Settings of the synthetic experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SynthConfig {
    /// The setup pose (default: a site in California, boresight 200 deg).
    pub pose: SetupPose,
    /// Antenna on the test vehicle (default 2.5 m behind the front centre, 0.2 m left).
    pub antenna: AntennaOffset,
    /// Infrastructure clock minus dGPS clock, seconds (default 0.03).
    pub clock_offset_secs: f64,
    /// Initial range, metres (default 170).
    pub start_range_m: f64,
    /// Final range, metres (default 20).
    pub end_range_m: f64,
    /// dGPS rate, Hz (default 100, as the paper's).
    pub gnss_rate_hz: f64,
    /// Error models (default: the magnitudes of the paper's Table I).
    pub modes: BTreeMap<Mode, ModeErrorModel>,
}

impl Default for SynthConfig {
    fn default() -> Self {
        let mut modes = BTreeMap::new();
        modes.insert(
            Mode::Camera,
            ModeErrorModel {
                bias_at_0: [-0.3, 0.02, 0.0, 0.05],
                bias_per_100m: [-0.3, 0.03, 0.05, 0.0],
                noise_std_at_100m: [0.5, 0.1, 0.5, 0.1],
                rate_hz: 20.0,
            },
        );
        modes.insert(
            Mode::Radar,
            ModeErrorModel {
                bias_at_0: [0.05, -0.05, 0.05, 0.08],
                bias_per_100m: [0.04, -0.08, 0.0, 0.0],
                noise_std_at_100m: [0.3, 0.25, 0.1, 0.15],
                rate_hz: 20.0,
            },
        );
        modes.insert(
            Mode::Fused,
            ModeErrorModel {
                bias_at_0: [-0.05, -0.03, 0.08, 0.08],
                bias_per_100m: [-0.02, -0.04, 0.0, 0.0],
                noise_std_at_100m: [0.3, 0.1, 0.12, 0.14],
                rate_hz: 25.0,
            },
        );
        Self {
            pose: SetupPose {
                lat_deg: 37.389_4,
                lon_deg: -121.970_1,
                height_m: 10.0,
                boresight_heading_deg: 200.0,
                antenna_in_setup_m: [0.4, -0.3, 1.5],
            },
            antenna: AntennaOffset {
                forward_m: -2.5,
                left_m: 0.2,
            },
            clock_offset_secs: 0.03,
            start_range_m: 170.0,
            end_range_m: 20.0,
            gnss_rate_hz: 100.0,
            modes,
        }
    }
}

/// The truth of one run: front centre in Setup at reference time.
#[derive(Debug, Clone, Copy)]
struct Path {
    x0_m: f64,
    y0_m: f64,
    lane_change_m: f64,
    speed0_mps: f64,
    accel_mps2: f64,
}

impl Path {
    /// Distance travelled after `tau` seconds (speed floored at 3 m/s).
    fn s(&self, tau: f64) -> f64 {
        self.speed0_mps * tau + 0.5 * self.accel_mps2 * tau * tau
    }

    /// Position `[x, y]` at `tau` seconds after the start.
    fn pos(&self, tau: f64) -> [f64; 2] {
        let x = self.x0_m - self.s(tau);
        // Smooth lane change over x in [120, 60] m.
        let u = ((120.0 - x) / 60.0).clamp(0.0, 1.0);
        let smooth = u * u * (3.0 - 2.0 * u);
        [x, self.y0_m + self.lane_change_m * smooth]
    }

    fn state(&self, tau: f64) -> ([f64; 2], [f64; 2], f64) {
        let h = 1e-4;
        let (a, b) = (self.pos(tau - h), self.pos(tau + h));
        let v = [(b[0] - a[0]) / (2.0 * h), (b[1] - a[1]) / (2.0 * h)];
        (self.pos(tau), v, v[1].atan2(v[0]))
    }

    fn duration_secs(&self, end_x_m: f64) -> f64 {
        // Solve x0 - s(tau) = end_x for tau (positive root).
        let d = self.x0_m - end_x_m;
        if self.accel_mps2.abs() < 1e-9 {
            return d / self.speed0_mps;
        }
        let disc = self.speed0_mps.powi(2) + 2.0 * self.accel_mps2 * d;
        (-self.speed0_mps + disc.max(0.0).sqrt()) / self.accel_mps2
    }
}

/// A generated run with what the evaluation should find.
#[derive(Debug, Clone)]
pub struct SynthRun {
    /// The evaluation input (reference as a decoded NMEA log).
    pub input: RunInput,
    /// The NMEA text of the reference.
    pub nmea: String,
    /// The test vehicle's track id (the same in every mode).
    pub vehicle_track: TrackId,
}

fn nmea_sentence(body: &str) -> String {
    let sum = body.bytes().fold(0u8, |a, b| a ^ b);
    format!("${body}*{sum:02X}\r\n")
}

fn nmea_angle(v: f64, deg_digits: usize, pos: char, neg: char) -> String {
    let a = v.abs();
    let deg = a.floor();
    let min = (a - deg) * 60.0;
    format!(
        "{deg:0width$.0}{min:011.8},{}",
        if v >= 0.0 { pos } else { neg },
        width = deg_digits
    )
}

/// Formats one dGPS epoch as `GGA`, `RMC` and `HDT` sentences (8 decimals of arc minutes, about
/// 20 micrometres).
#[must_use]
pub fn nmea_epoch(
    t: Timestamp,
    llh: [f64; 3],
    speed_mps: f64,
    course_deg: f64,
    heading_deg: f64,
) -> String {
    let tod = time_of_day_ns(t);
    let secs = (tod % 60_000_000_000) as f64 * 1e-9;
    let hh = tod / 3_600_000_000_000;
    let mm = (tod / 60_000_000_000) % 60;
    let time = format!("{hh:02}{mm:02}{secs:06.3}");
    let (y, mo, d) = civil_from_timestamp(t);
    let lat = nmea_angle(llh[0], 2, 'N', 'S');
    let lon = nmea_angle(llh[1], 3, 'E', 'W');
    let mut s = String::new();
    s.push_str(&nmea_sentence(&format!(
        "GPGGA,{time},{lat},{lon},2,12,0.8,{:.4},M,0.0,M,1.0,0001",
        llh[2]
    )));
    s.push_str(&nmea_sentence(&format!(
        "GPRMC,{time},A,{lat},{lon},{:.4},{:.4},{d:02}{mo:02}{:02},,,D",
        speed_mps * 3600.0 / 1852.0,
        course_deg.rem_euclid(360.0),
        y % 100
    )));
    s.push_str(&nmea_sentence(&format!(
        "GPHDT,{:.4},T",
        heading_deg.rem_euclid(360.0)
    )));
    s
}

fn trajectory(
    id: u64,
    points: Vec<(Timestamp, [f64; 2], [f64; 2])>,
    sensors: Sensors,
) -> Trajectory {
    Trajectory {
        track_id: TrackId(id),
        class: ObjectClass::Car,
        class_votes: trajx_core::ClassVotes::default(),
        length_m: Some(4.8),
        width_m: Some(1.9),
        height_m: Some(1.5),
        frame: TrajectoryFrame::Setup,
        points: points
            .into_iter()
            .map(|(t, p, v)| TrajectoryPoint {
                t,
                position_m: p,
                velocity_mps: v,
                heading_rad: v[1].atan2(v[0]),
                covariance: [[0.0; 4]; 4],
                kind: SampleKind::Measured,
                sensors,
                lane: None,
            })
            .collect(),
    }
}

/// Makes `n` runs (7 of every 10 highway entries with a lane change, the rest straight), seeded.
#[must_use]
pub fn synthetic_runs(n: usize, seed: u64, cfg: &SynthConfig) -> Vec<SynthRun> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let unit = Normal::new(0.0, 1.0).ok();
    let gauss = move |rng: &mut ChaCha8Rng| unit.map_or(0.0, |u| u.sample(rng));
    let mut runs = Vec::with_capacity(n);
    // 2026-06-01 20:00:00 UTC, runs 5 minutes apart.
    let base = Timestamp::from_nanos(1_780_344_000_000_000_000);
    for i in 0..n {
        let entry = i % 10 < 7;
        let t0 = base.add_nanos(i as i64 * 300_000_000_000);
        let fi = i as f64;
        let path = Path {
            x0_m: cfg.start_range_m,
            y0_m: if entry { -7.0 } else { -3.5 - 0.1 * (fi % 3.0) },
            lane_change_m: if entry { 3.5 } else { 0.0 },
            speed0_mps: 18.0 + 2.0 * (fi % 4.0),
            accel_mps2: if i % 2 == 0 { 1.2 } else { -0.8 },
        };
        let dur = path.duration_secs(cfg.end_range_m);
        // Reference log.
        let mut nmea = String::new();
        let dt_g = 1.0 / cfg.gnss_rate_hz;
        let steps = (dur / dt_g).floor() as usize;
        let antenna_at = |tau: f64| {
            let (p, _, yaw) = path.state(tau);
            let (s, c) = yaw.sin_cos();
            let o = [cfg.antenna.forward_m, cfg.antenna.left_m];
            [p[0] + c * o[0] - s * o[1], p[1] + s * o[0] + c * o[1]]
        };
        for k in 0..=steps {
            let tau = k as f64 * dt_g;
            let t = t0.add_secs(tau);
            let a = antenna_at(tau);
            let h = 1e-4;
            let (a1, a2) = (antenna_at(tau - h), antenna_at(tau + h));
            let va = [(a2[0] - a1[0]) / (2.0 * h), (a2[1] - a1[1]) / (2.0 * h)];
            let en = cfg.pose.enu_from_setup_vector(va);
            let course = en[0].atan2(en[1]).to_degrees();
            let (_, _, yaw) = path.state(tau);
            let Ok(llh) = cfg.pose.wgs84_from_setup(a, 1.2) else {
                continue;
            };
            nmea.push_str(&nmea_epoch(
                t,
                [llh.lat_deg, llh.lon_deg, llh.height_m],
                va[0].hypot(va[1]),
                course,
                cfg.pose.compass_heading_deg(yaw),
            ));
        }
        let log = parse_nmea(nmea.as_bytes(), &NmeaConfig::default());
        // Measured trajectories: infrastructure time tau_i = tau_ref + offset.
        let mut tracks = BTreeMap::new();
        for (&mode, m) in &cfg.modes {
            let dt = 1.0 / m.rate_hz;
            let steps = (dur / dt).floor() as usize;
            let mut pts = Vec::with_capacity(steps + 1);
            let mut other = Vec::with_capacity(steps + 1);
            for k in 0..=steps {
                let tau_infra = k as f64 * dt;
                let tau_ref = tau_infra - cfg.clock_offset_secs;
                if tau_ref < 0.0 || tau_ref > dur {
                    continue;
                }
                let (p, v, _) = path.state(tau_ref);
                let d = p[0].hypot(p[1]);
                let mut q = [p[0], p[1], v[0], v[1]];
                for (j, val) in q.iter_mut().enumerate() {
                    let bias = m.bias_at_0[j] + m.bias_per_100m[j] * d / 100.0;
                    *val -= bias + m.noise_std_at_100m[j] * d / 100.0 * gauss(&mut rng);
                }
                pts.push((t0.add_secs(tau_infra), [q[0], q[1]], [q[2], q[3]]));
                // A second car in the next lane, 1.5 s behind.
                let (po, vo, _) = path.state((tau_ref - 1.5).max(0.0));
                other.push((t0.add_secs(tau_infra), [po[0], po[1] - 3.6], [vo[0], vo[1]]));
            }
            let sensors = match mode {
                Mode::Camera => Sensors::CAMERA,
                Mode::Radar => Sensors::RADAR,
                Mode::Fused => Sensors::CAMERA.union(Sensors::RADAR),
            };
            tracks.insert(
                mode,
                vec![
                    trajectory(200 + i as u64, other, sensors),
                    trajectory(100 + i as u64, pts, sensors),
                ],
            );
        }
        runs.push(SynthRun {
            input: RunInput {
                name: format!(
                    "run{:02}-{}",
                    i + 1,
                    if entry { "entry" } else { "straight" }
                ),
                reference: ReferenceInput::Gnss {
                    log,
                    pose: cfg.pose,
                    antenna: cfg.antenna,
                },
                tracks,
            },
            nmea,
            vehicle_track: TrackId(100 + i as u64),
        });
    }
    runs
}

/// The mean error (reference minus measurement) the model of `mode` produces at range `d_m`:
/// `[x, y, vx, vy]`.
#[must_use]
pub fn expected_bias(model: &ModeErrorModel, d_m: f64) -> [f64; 4] {
    let mut b = [0.0; 4];
    for (j, v) in b.iter_mut().enumerate() {
        *v = model.bias_at_0[j] + model.bias_per_100m[j] * d_m / 100.0;
    }
    b
}

/// Wrapped heading difference in degrees (helper for checks).
#[must_use]
pub fn heading_diff_deg(a_rad: f64, b_rad: f64) -> f64 {
    wrap_pi(a_rad - b_rad).to_degrees()
}

/// Writes an NMEA header comment naming what generated a log.
#[must_use]
pub fn nmea_header(run: &str, cfg: &SynthConfig) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# trajx-eval synthetic dGPS log {run}: setup {:.6} {:.6}, boresight {} deg, antenna \
         forward {} m left {} m",
        cfg.pose.lat_deg,
        cfg.pose.lon_deg,
        cfg.pose.boresight_heading_deg,
        cfg.antenna.forward_m,
        cfg.antenna.left_m
    );
    s
}
