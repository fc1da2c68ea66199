//! The traffic radar: an ARS548-like object list per cycle.
//!
//! Model (defaults in [`RadarConfig`], sources in SENSOR-MODELS.md):
//! - The radar sits at a 2-D mount pose in Setup and reports in its own frame (`x` boresight,
//!   `y` left). Objects are seen within `[min_range_m, max_range_m]` and `half_fov_deg`.
//! - Reference point: the ARS548 reports one of four corners or four edge midpoints, never the
//!   centre. The simulator reports the one of these eight points that is nearest to the radar,
//!   which for oncoming traffic is the front centre or a front corner.
//! - Errors are polar: range (precise) and azimuth (imprecise: the lateral error grows with
//!   range as `range x azimuth sigma`), range rate (precise) and tangential velocity (from the
//!   radar's tracker, worse); length, width, optional height and heading estimates have their own
//!   noise. All errors of an object are AR(1) from cycle to cycle with correlation time
//!   `error_correlation_secs`, because an object list is the output of the radar's own tracker;
//!   the stationary standard deviations are the configured ones. The reported covariances are those standard deviations rotated
//!   from polar to Cartesian.
//! - Drop-outs in bursts (`dropout_start_prob`, up to `max_dropout_cycles`), multipath ghosts
//!   (a real object mirrored at the guard rail, Poisson births, geometric lifetimes), and splits
//!   of long vehicles (a second object for the rear half).
//! - The radar classifies by measured length (under 3 m motorcycle, under 7.5 m car, else
//!   truck: it cannot tell a bus from a truck); at most 50 objects per cycle (ARS548 capacity),
//!   nearest first.

use std::collections::HashMap;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson, StandardNormal};
use serde::{Deserialize, Serialize};
use trajx_core::{ObjectClass, RadarFrame, RadarObject, ReferencePoint, SensorId, Timestamp};

use crate::RadarConfig;
use crate::traffic::VehicleState;

/// ARS548 object-list capacity.
pub const MAX_OBJECTS: usize = 50;

/// What a reported radar object really is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RadarObjectKind {
    /// A real vehicle.
    Real,
    /// A multipath ghost of a real vehicle.
    Ghost,
    /// The second object of a split long vehicle.
    Split,
}

/// Truth for one reported radar object (same order as the frame's objects).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RadarTruth {
    /// The vehicle behind it.
    pub vehicle_id: u64,
    /// Real, ghost or split.
    pub kind: RadarObjectKind,
    /// True position of the reported reference point, radar frame `[x, y]`, metres (for ghosts:
    /// the mirrored point).
    pub position_m: [f64; 2],
    /// True range to it, metres.
    pub range_m: f64,
    /// True azimuth, radians.
    pub azimuth_rad: f64,
    /// True velocity in the radar frame, m/s.
    pub velocity_mps: [f64; 2],
    /// True length of what the object stands for, metres.
    pub length_m: f64,
}

/// One radar cycle with its truth labels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RadarObservation {
    /// The object list.
    pub frame: RadarFrame,
    /// Per object, what it really is.
    pub truth: Vec<RadarTruth>,
}

/// Normalised AR(1) error state: range, azimuth, range rate, tangential velocity, length,
/// width, height, heading.
#[derive(Debug, Clone, Copy, Default)]
struct Errors {
    e: [f64; 8],
    initialised: bool,
}

impl Errors {
    fn advance(&mut self, rho: f64, rng: &mut ChaCha8Rng) {
        let rho = rho.clamp(0.0, 0.9999);
        let innov = (1.0 - rho * rho).sqrt();
        for x in &mut self.e {
            let n: f64 = rng.sample(StandardNormal);
            *x = if self.initialised {
                rho * *x + innov * n
            } else {
                n
            };
        }
        self.initialised = true;
    }
}

#[derive(Debug, Clone, Copy)]
struct Tracked {
    object_id: u32,
    errors: Errors,
    dropout_left: u32,
    split: Option<(u32, u32, Errors)>, // (object id, cycles left, errors)
}

#[derive(Debug, Clone, Copy)]
struct Ghost {
    vehicle_id: u64,
    object_id: u32,
    cycles_left: u32,
    errors: Errors,
}

/// The radar model with its per-object state.
#[derive(Debug, Clone)]
pub struct RadarModel {
    cfg: RadarConfig,
    guard_rail_y_m: f64,
    tracked: HashMap<u64, Tracked>,
    ghosts: Vec<Ghost>,
    next_object_id: u32,
}

/// A geometric lifetime with the given mean, at least 1 cycle.
fn geometric(mean: f64, rng: &mut ChaCha8Rng) -> u32 {
    let p = 1.0 / mean.max(1.0);
    let mut n = 1;
    while n < 10_000 && rng.r#gen::<f64>() > p {
        n += 1;
    }
    n
}

impl RadarModel {
    /// A model for the configuration; `guard_rail_y_m` is the Setup `y` of the multipath mirror.
    #[must_use]
    pub fn new(cfg: &RadarConfig, guard_rail_y_m: f64) -> Self {
        Self {
            cfg: cfg.clone(),
            guard_rail_y_m,
            tracked: HashMap::new(),
            ghosts: Vec::new(),
            next_object_id: 0,
        }
    }

    /// Setup point to radar frame.
    #[must_use]
    pub fn to_radar(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.cfg.yaw_deg.to_radians().sin_cos();
        let d = [p[0] - self.cfg.position_m[0], p[1] - self.cfg.position_m[1]];
        [c * d[0] + s * d[1], -s * d[0] + c * d[1]]
    }

    /// Radar-frame point to Setup.
    #[must_use]
    pub fn to_setup(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.cfg.yaw_deg.to_radians().sin_cos();
        [
            self.cfg.position_m[0] + c * p[0] - s * p[1],
            self.cfg.position_m[1] + s * p[0] + c * p[1],
        ]
    }

    fn rotate_vec(&self, v: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.cfg.yaw_deg.to_radians().sin_cos();
        [c * v[0] + s * v[1], -s * v[0] + c * v[1]]
    }

    fn in_fov(&self, p_radar: [f64; 2]) -> bool {
        let r = p_radar[0].hypot(p_radar[1]);
        let az = p_radar[1].atan2(p_radar[0]);
        r >= self.cfg.min_range_m
            && r <= self.cfg.max_range_m
            && az.abs() <= self.cfg.half_fov_deg.to_radians()
    }

    fn alloc_id(&mut self) -> u32 {
        let id = self.next_object_id;
        self.next_object_id = self.next_object_id.wrapping_add(1);
        id
    }

    /// The reference point (of the eight the ARS548 knows) nearest to the radar, and its Setup
    /// position, for a footprint `length` long ending at `front_offset` behind the front centre.
    fn reference(
        &self,
        v: &VehicleState,
        front_offset_m: f64,
        length_m: f64,
    ) -> (ReferencePoint, [f64; 2]) {
        const POINTS: [ReferencePoint; 8] = [
            ReferencePoint::FrontCentre,
            ReferencePoint::FrontLeft,
            ReferencePoint::FrontRight,
            ReferencePoint::RearCentre,
            ReferencePoint::RearLeft,
            ReferencePoint::RearRight,
            ReferencePoint::LeftCentre,
            ReferencePoint::RightCentre,
        ];
        let mut best = (ReferencePoint::FrontCentre, v.position_m, f64::INFINITY);
        for rp in POINTS {
            let [fx, fy] = rp.offset_fraction();
            // offset_fraction is from the centre; the centre is length/2 behind the front
            let p = v.point_from_front(
                -front_offset_m - length_m / 2.0 + fx * length_m,
                fy * v.width_m,
            );
            let q = self.to_radar(p);
            let d = q[0].hypot(q[1]);
            if d < best.2 - 1e-9 {
                best = (rp, p, d);
            }
        }
        (best.0, best.1)
    }

    #[expect(
        clippy::too_many_arguments,
        reason = "one radar object's measured quantities, each a named value"
    )]
    fn make_object(
        &self,
        t: Timestamp,
        object_id: u32,
        errors: &Errors,
        p_radar: [f64; 2],
        v_radar: [f64; 2],
        heading_radar: f64,
        dims: [f64; 3],
        reference_point: ReferencePoint,
        existence: f64,
    ) -> RadarObject {
        let c = &self.cfg;
        let e = errors.e;
        let r = p_radar[0].hypot(p_radar[1]);
        let az = p_radar[1].atan2(p_radar[0]);
        let sig_az = c.azimuth_sigma_deg.to_radians();
        let r_n = r + c.range_sigma_m * e[0];
        let az_n = az + sig_az * e[1];
        let (sa, ca) = az.sin_cos();
        let ur = [ca, sa];
        let ut = [-sa, ca];
        let vr = v_radar[0] * ur[0] + v_radar[1] * ur[1] + c.range_rate_sigma_mps * e[2];
        let vt = v_radar[0] * ut[0] + v_radar[1] * ut[1] + c.tangential_velocity_sigma_mps * e[3];
        let polar_cov = |s_r: f64, s_t: f64| -> [[f64; 2]; 2] {
            let a = s_r * s_r;
            let b = s_t * s_t;
            [
                [
                    a * ur[0] * ur[0] + b * ut[0] * ut[0],
                    a * ur[0] * ur[1] + b * ut[0] * ut[1],
                ],
                [
                    a * ur[1] * ur[0] + b * ut[1] * ut[0],
                    a * ur[1] * ur[1] + b * ut[1] * ut[1],
                ],
            ]
        };
        let length = (dims[0] + c.length_sigma_m * e[4]).max(0.5);
        let width = (dims[1] + c.width_sigma_m * e[5]).max(0.3);
        let height = (dims[2] + c.height_sigma_m * e[6]).max(0.3);
        let class = if length < 3.0 {
            ObjectClass::Motorcycle
        } else if length < 7.5 {
            ObjectClass::Car
        } else {
            ObjectClass::Truck
        };
        let heading = heading_radar + c.heading_sigma_deg.to_radians() * e[7];
        let heading = trajx_core::wrap_angle(heading);
        RadarObject {
            t,
            sensor: SensorId(c.sensor_id),
            object_id,
            position_m: [r_n * az_n.cos(), r_n * az_n.sin()],
            position_cov: polar_cov(c.range_sigma_m, r * sig_az),
            velocity_mps: [vr * ur[0] + vt * ut[0], vr * ur[1] + vt * ut[1]],
            velocity_cov: polar_cov(c.range_rate_sigma_mps, c.tangential_velocity_sigma_mps),
            acceleration_mps2: None,
            heading_rad: Some(heading),
            length_m: Some(length),
            width_m: Some(width),
            height_m: c.report_height.then_some(height),
            reference_point,
            class,
            existence_probability: Some(existence),
        }
    }

    /// Forgets vehicles that left the road.
    pub fn forget(&mut self, ids: &[u64]) {
        for id in ids {
            self.tracked.remove(id);
        }
        self.ghosts.retain(|g| !ids.contains(&g.vehicle_id));
    }

    /// One radar cycle at `t` over the vehicles in `states`.
    pub fn observe(
        &mut self,
        t: Timestamp,
        states: &[VehicleState],
        rng: &mut ChaCha8Rng,
    ) -> RadarObservation {
        let rho = (-self.cfg.cycle_secs / self.cfg.error_correlation_secs.max(1e-6))
            .exp()
            .clamp(0.0, 0.9999);
        let yaw = self.cfg.yaw_deg.to_radians();
        let mut out: Vec<(RadarObject, RadarTruth)> = Vec::new();
        let mut seen: Vec<u64> = Vec::new();
        for v in states {
            let (rp, p) = self.reference(v, 0.0, v.length_m);
            let q = self.to_radar(p);
            if !self.in_fov(q) {
                continue;
            }
            seen.push(v.id);
            let new_id = if self.tracked.contains_key(&v.id) {
                None
            } else {
                Some(self.alloc_id())
            };
            let mut tr = *self.tracked.entry(v.id).or_insert(Tracked {
                object_id: new_id.unwrap_or(0),
                errors: Errors::default(),
                dropout_left: 0,
                split: None,
            });
            tr.errors.advance(rho, rng);
            let vr = self.rotate_vec(v.velocity_mps);
            let hr = v.heading_rad - yaw;
            // Split of a long vehicle: a second object for the rear half.
            if let Some((sid, left, mut se)) = tr.split {
                se.advance(rho, rng);
                tr.split = (left > 1).then_some((sid, left - 1, se));
                let half = v.length_m / 2.0;
                let (srp, sp) = self.reference(v, half, half);
                let sq = self.to_radar(sp);
                if self.in_fov(sq) {
                    let obj = self.make_object(
                        t,
                        sid,
                        &se,
                        sq,
                        vr,
                        hr,
                        [half, v.width_m, v.height_m],
                        srp,
                        0.8,
                    );
                    out.push((obj, truth(v.id, RadarObjectKind::Split, sq, vr, half)));
                }
            } else if v.length_m >= self.cfg.split_min_length_m
                && rng.r#gen::<f64>() < self.cfg.split_start_prob
            {
                let sid = self.alloc_id();
                tr.split = Some((
                    sid,
                    geometric(self.cfg.split_mean_cycles, rng),
                    Errors::default(),
                ));
            }
            // Drop-outs.
            let dropped = if tr.dropout_left > 0 {
                tr.dropout_left -= 1;
                true
            } else if self.cfg.max_dropout_cycles > 0
                && rng.r#gen::<f64>() < self.cfg.dropout_start_prob
            {
                tr.dropout_left = rng.gen_range(1..=self.cfg.max_dropout_cycles) - 1;
                true
            } else {
                false
            };
            let errors = tr.errors;
            let oid = tr.object_id;
            self.tracked.insert(v.id, tr);
            if dropped {
                continue;
            }
            let obj = self.make_object(
                t,
                oid,
                &errors,
                q,
                vr,
                hr,
                [v.length_m, v.width_m, v.height_m],
                rp,
                0.99,
            );
            out.push((obj, truth(v.id, RadarObjectKind::Real, q, vr, v.length_m)));
        }
        // Objects that left the field of view lose their radar id.
        self.tracked.retain(|id, _| seen.contains(id));
        // Ghosts: births, then reports of the living ones.
        let births =
            Poisson::new(self.cfg.ghosts_per_cycle).map_or(0.0, |d: Poisson<f64>| d.sample(rng));
        for _ in 0..(births as u32) {
            if seen.is_empty() {
                break;
            }
            let vid = seen[rng.gen_range(0..seen.len())];
            let oid = self.alloc_id();
            let cycles_left = geometric(self.cfg.ghost_mean_cycles, rng);
            self.ghosts.push(Ghost {
                vehicle_id: vid,
                object_id: oid,
                cycles_left,
                errors: Errors::default(),
            });
        }
        let mut ghosts = std::mem::take(&mut self.ghosts);
        for g in &mut ghosts {
            let Some(v) = states.iter().find(|v| v.id == g.vehicle_id) else {
                g.cycles_left = 0;
                continue;
            };
            g.errors.advance(rho, rng);
            let (rp, p) = self.reference(v, 0.0, v.length_m);
            let mirrored = [p[0], 2.0 * self.guard_rail_y_m - p[1]];
            let q = self.to_radar(mirrored);
            let vel = self.rotate_vec([v.velocity_mps[0], -v.velocity_mps[1]]);
            if self.in_fov(q) {
                let obj = self.make_object(
                    t,
                    g.object_id,
                    &g.errors,
                    q,
                    vel,
                    -v.heading_rad - yaw,
                    [v.length_m, v.width_m, v.height_m],
                    rp,
                    0.5 + 0.3 * rng.r#gen::<f64>(),
                );
                out.push((obj, truth(v.id, RadarObjectKind::Ghost, q, vel, v.length_m)));
            }
            g.cycles_left = g.cycles_left.saturating_sub(1);
        }
        ghosts.retain(|g| g.cycles_left > 0);
        self.ghosts = ghosts;
        // Capacity: nearest first.
        out.sort_by(|a, b| a.1.range_m.total_cmp(&b.1.range_m));
        out.truncate(MAX_OBJECTS);
        let (objects, truth) = out.into_iter().unzip();
        RadarObservation {
            frame: RadarFrame {
                t,
                sensor: SensorId(self.cfg.sensor_id),
                objects,
            },
            truth,
        }
    }
}

fn truth(
    vehicle_id: u64,
    kind: RadarObjectKind,
    q: [f64; 2],
    v: [f64; 2],
    length_m: f64,
) -> RadarTruth {
    RadarTruth {
        vehicle_id,
        kind,
        position_m: q,
        range_m: q[0].hypot(q[1]),
        azimuth_rad: q[1].atan2(q[0]),
        velocity_mps: v,
        length_m,
    }
}
