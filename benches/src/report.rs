//! Inputs of `make bench-report` (`benches/report/run.py` builds the same ones in Python, from
//! the same formulas, so both sides work on identical data).

use trajx_core::{BBox, CameraDetection, DetectionFrame, ObjectClass, SensorId, Timestamp};

/// A 64-bit linear congruential generator (Knuth's MMIX constants); the Python side steps the
/// same one with integers masked to 64 bits.
#[derive(Debug, Clone, Copy)]
pub struct Lcg(pub u64);

impl Lcg {
    /// The next state.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        self.0
    }

    /// A uniform number in `[0, 1)` from the top 53 bits (exactly representable, so Python's
    /// `(x >> 11) / 2**53` gives the same double).
    pub fn next_f64(&mut self) -> f64 {
        #[expect(
            clippy::cast_precision_loss,
            reason = "53 bits are exactly representable"
        )]
        let top = (self.next_u64() >> 11) as f64;
        top / 9_007_199_254_740_992.0
    }
}

/// Start of the report's timelines: 2026-01-01T00:00:00Z, ns.
pub const T0_NS: i64 = 1_767_225_600_000_000_000;

/// Camera frame `i` of the MCAP rows: camera 1 at 30 Hz, one car detection with a box of
/// full-precision f64 pixels (about 200 bytes of JSON).
#[must_use]
pub fn detection_frame(i: usize) -> DetectionFrame {
    let k = u64::try_from(i).unwrap_or(u64::MAX);
    let mut g = Lcg(k.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03);
    let x = 1800.0 * g.next_f64();
    let y = 1000.0 * g.next_f64();
    let w = 20.0 + 100.0 * g.next_f64();
    let h = 20.0 + 60.0 * g.next_f64();
    let score = g.next_f64();
    let t = Timestamp::from_nanos(T0_NS + i64::try_from(k).unwrap_or(i64::MAX) * 33_333_333);
    DetectionFrame {
        t,
        sensor: SensorId(1),
        detections: vec![CameraDetection {
            t,
            sensor: SensorId(1),
            bbox: BBox {
                x_min_px: x,
                y_min_px: y,
                x_max_px: x + w,
                y_max_px: y + h,
            },
            class: ObjectClass::Car,
            score,
        }],
    }
}

/// The shape of the tracker rows' stream: what the peers' benchmarks (SORT, ByteTrack) feed
/// their trackers, generated here (not copied from anyone's script).
///
/// `vehicles` boxes move freely in a `width_px` x `height_px` image at constant velocity (up to
/// `max_speed_px` per frame on each axis, sizes 40-120 px wide, 0.5-0.9 as high); a vehicle
/// whose box centre leaves the image, or that dies at random (`death_prob` per frame), is
/// replaced by a new one born at a random place, so about `vehicles` are in view at every
/// frame. Each is detected with probability `1 - miss_prob`, each corner with Gaussian noise of
/// `noise_px`, score uniform in 0.5-1; every frame also has Poisson(`false_per_frame`) false
/// boxes anywhere (score 0.3-0.6, above the trackers' detection thresholds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamConfig {
    /// Vehicles in view.
    pub vehicles: usize,
    /// Frames.
    pub frames: usize,
    /// Seed of the generator.
    pub seed: u64,
    /// Image width, pixels.
    pub width_px: f64,
    /// Image height, pixels.
    pub height_px: f64,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Largest speed per axis, pixels per frame.
    pub max_speed_px: f64,
    /// Standard deviation of the corner noise, pixels.
    pub noise_px: f64,
    /// Probability that a vehicle is not detected in a frame.
    pub miss_prob: f64,
    /// Mean number of false boxes per frame (Poisson).
    pub false_per_frame: f64,
    /// Probability per frame that a vehicle dies (and another is born).
    pub death_prob: f64,
}

impl StreamConfig {
    /// The report's stream with `vehicles` vehicles over `frames` frames at 30 Hz in 1080p: 1.5
    /// px noise, 5 % missed, Poisson(2) false boxes, speeds up to 4 px per frame, a mean life
    /// of 10 s.
    #[must_use]
    pub fn peers(vehicles: usize, frames: usize, seed: u64) -> Self {
        Self {
            vehicles,
            frames,
            seed,
            width_px: 1920.0,
            height_px: 1080.0,
            rate_hz: 30.0,
            max_speed_px: 4.0,
            noise_px: 1.5,
            miss_prob: 0.05,
            false_per_frame: 2.0,
            death_prob: 1.0 / 300.0,
        }
    }
}

/// One frame of the stream: its time and the detected boxes `[x1, y1, x2, y2]` with scores.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamFrame {
    /// Capture time.
    pub t: Timestamp,
    /// Boxes and scores, in detector order (true detections, then false ones).
    pub boxes: Vec<([f64; 4], f64)>,
}

#[derive(Debug, Clone, Copy)]
struct Mover {
    cx: f64,
    cy: f64,
    vx: f64,
    vy: f64,
    w: f64,
    h: f64,
}

impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// A standard normal number (Box-Muller).
    fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.next_f64();
        let u2 = self.next_f64();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A Poisson number (Knuth's product of uniforms; small means only).
    fn poisson(&mut self, mean: f64) -> usize {
        let limit = (-mean).exp();
        let mut k = 0;
        let mut p = self.next_f64();
        while p > limit {
            k += 1;
            p *= self.next_f64();
        }
        k
    }
}

fn born(g: &mut Lcg, c: &StreamConfig) -> Mover {
    let w = g.uniform(40.0, 120.0);
    Mover {
        cx: g.uniform(0.0, c.width_px),
        cy: g.uniform(0.0, c.height_px),
        vx: g.uniform(-c.max_speed_px, c.max_speed_px),
        vy: g.uniform(-c.max_speed_px, c.max_speed_px),
        w,
        h: w * g.uniform(0.5, 0.9),
    }
}

/// The stream of `c` (deterministic in `c.seed`).
#[must_use]
pub fn box_stream(c: &StreamConfig) -> Vec<StreamFrame> {
    let mut g = Lcg(c.seed ^ 0x5DEE_CE66_D1CE_4E5B);
    let mut movers: Vec<Mover> = (0..c.vehicles).map(|_| born(&mut g, c)).collect();
    let dt_ns = (1e9 / c.rate_hz).round();
    (0..c.frames)
        .map(|k| {
            #[expect(
                clippy::cast_possible_truncation,
                clippy::cast_precision_loss,
                reason = "frame times of a benchmark stream, far inside i64"
            )]
            let t = Timestamp::from_nanos(T0_NS + (k as f64 * dt_ns) as i64);
            let mut boxes = Vec::with_capacity(c.vehicles + 8);
            for m in &mut movers {
                m.cx += m.vx;
                m.cy += m.vy;
                let gone = !(0.0..c.width_px).contains(&m.cx)
                    || !(0.0..c.height_px).contains(&m.cy)
                    || g.next_f64() < c.death_prob;
                if gone {
                    *m = born(&mut g, c);
                }
                if g.next_f64() < c.miss_prob {
                    continue;
                }
                let (hw, hh) = (m.w / 2.0, m.h / 2.0);
                let corners = [m.cx - hw, m.cy - hh, m.cx + hw, m.cy + hh];
                let noisy = corners.map(|v| v + c.noise_px * g.normal());
                boxes.push((noisy, g.uniform(0.5, 1.0)));
            }
            for _ in 0..g.poisson(c.false_per_frame) {
                let w = g.uniform(20.0, 120.0);
                let h = w * g.uniform(0.5, 1.0);
                let x = g.uniform(0.0, c.width_px - w);
                let y = g.uniform(0.0, c.height_px - h);
                boxes.push(([x, y, x + w, y + h], g.uniform(0.3, 0.6)));
            }
            StreamFrame { t, boxes }
        })
        .collect()
}

/// Metres per pixel of the top-down view the fusion tracker sees the stream in.
pub const STREAM_M_PER_PX: f64 = 0.05;

/// A stream frame as the fusion tracker's camera frame: each box's bottom centre scaled by
/// [`STREAM_M_PER_PX`] (a top-down view), with the covariance of `noise_px` corner noise.
#[must_use]
pub fn stream_camera_frame(f: &StreamFrame, noise_px: f64) -> trajx_core::SensorFrame {
    let var = (noise_px * STREAM_M_PER_PX).powi(2);
    trajx_core::SensorFrame::Camera {
        t: f.t,
        sensor: SensorId(1),
        measurements: f
            .boxes
            .iter()
            .filter_map(|&([x1, y1, x2, y2], score)| {
                let bbox = BBox::new(x1.min(x2), y1.min(y2), x1.max(x2), y1.max(y2)).ok()?;
                Some(trajx_core::CameraMeasurement {
                    detection: CameraDetection {
                        t: f.t,
                        sensor: SensorId(1),
                        bbox,
                        class: ObjectClass::Car,
                        score,
                    },
                    position_m: [
                        STREAM_M_PER_PX * 0.5 * (x1 + x2),
                        STREAM_M_PER_PX * y1.max(y2),
                    ],
                    // the centre's x averages two corners, the bottom edge is one
                    position_cov: [[var / 2.0, 0.0], [0.0, var]],
                    width_m: Some(STREAM_M_PER_PX * (x2 - x1).abs()),
                })
            })
            .collect(),
    }
}
