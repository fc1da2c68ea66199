//! Traffic: vehicle generation, IDM car following, MOBIL lane changes and on-ramp merges, and
//! the scripted test vehicle.
//!
//! Modelling choices (sources in `../shared/design/SENSOR-MODELS.md`):
//! - Longitudinal: IDM (Treiber) with per-driver desired speed `v0 ~ N(v0, v0_sigma)`; trucks
//!   and buses scale `v0` (capped at 80 km/h), `a` and `T` as movsim does. Ballistic update at the
//!   simulation step.
//! - Lateral: lane changes are a cosine blend of the lateral position over `lane_change_secs`;
//!   during one the vehicle occupies both lanes for its followers.
//! - Discretionary changes: MOBIL (politeness, threshold, right bias, safe deceleration), decided
//!   every `decision_interval_secs` with a random phase per driver.
//! - Merges from the acceleration lane are mandatory: a driver starts looking at a preferred
//!   point drawn in the middle part of the lane and takes the first gap that passes MOBIL's
//!   safety criterion and the lag / lead gap acceptance; the lane's end acts on IDM as a
//!   standing obstacle, so a driver who finds no gap slows down and waits.
//! - Inflow: a Poisson process per entry (each through lane and the ramp); a vehicle whose
//!   entry is blocked waits until the gap is safe.
//! - The test vehicle follows its scripted acceleration, capped by IDM towards its leader, and
//!   merges at its scripted point (or the first safe gap after it).

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Exp};
use serde::{Deserialize, Serialize};
use trajx_core::ObjectClass;

use crate::road::Road;
use crate::scenario::{IdmParams, RunKind, Scenario, TestRun};

/// The state of one vehicle at one instant, in the Setup frame: what every sensor model sees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleState {
    /// Simulator vehicle id (unique for a run).
    pub id: u64,
    /// True class.
    pub class: ObjectClass,
    /// Length, metres.
    pub length_m: f64,
    /// Width, metres.
    pub width_m: f64,
    /// Height, metres.
    pub height_m: f64,
    /// Front centre on the road `[x, y]`, Setup frame, metres.
    pub position_m: [f64; 2],
    /// Velocity over ground `[vx, vy]`, m/s.
    pub velocity_mps: [f64; 2],
    /// Heading, radians, counter-clockwise from Setup `x` (about `pi`: traffic drives in `-x`).
    pub heading_rad: f64,
    /// Current (target) lane: 0 is leftmost, `main_lanes` the acceleration lane.
    pub lane: u8,
    /// Index of the test-vehicle run, for the test vehicle.
    pub test_run: Option<usize>,
}

impl VehicleState {
    /// A point of the footprint given in the vehicle frame relative to the front centre
    /// (`x` forward, `y` left), in Setup coordinates.
    #[must_use]
    pub fn point_from_front(&self, forward_m: f64, left_m: f64) -> [f64; 2] {
        let (s, c) = self.heading_rad.sin_cos();
        [
            self.position_m[0] + c * forward_m - s * left_m,
            self.position_m[1] + s * forward_m + c * left_m,
        ]
    }

    /// The eight corners of the 3-D box, Setup `[x, y, z]`, metres: four at the road, four at the
    /// roof; front corners first.
    #[must_use]
    pub fn box_corners(&self) -> [[f64; 3]; 8] {
        let hw = self.width_m / 2.0;
        let mut out = [[0.0; 3]; 8];
        let foot = [
            self.point_from_front(0.0, hw),
            self.point_from_front(0.0, -hw),
            self.point_from_front(-self.length_m, -hw),
            self.point_from_front(-self.length_m, hw),
        ];
        for (i, p) in foot.iter().enumerate() {
            out[i] = [p[0], p[1], 0.0];
            out[i + 4] = [p[0], p[1], self.height_m];
        }
        out
    }

    /// The visible outline the camera sees, Setup `[x, y, z]`: the body as a box from
    /// [`ground_clearance_m`] to the roof (8 corners), plus the four tyre contact points on the
    /// road, inset by 0.1 m from the sides, at [`front_overhang_m`] behind the front and as far
    /// in front of the rear. For an oncoming vehicle seen from above, the lowest image point is
    /// the front tyres' contact, not the bumper, so the lower box edge maps to a road point
    /// about the front overhang behind the front centre: the source of a camera footpoint bias
    /// like the paper's (Table I: camera x bias -0.56 m).
    #[must_use]
    pub fn outline_points(&self) -> [[f64; 3]; 12] {
        let hw = self.width_m / 2.0;
        let clear = ground_clearance_m(self.class);
        let oh = front_overhang_m(self.class).min(self.length_m / 3.0);
        let tw = (hw - 0.1).max(0.1);
        let mut out = [[0.0; 3]; 12];
        let body = [
            self.point_from_front(0.0, hw),
            self.point_from_front(0.0, -hw),
            self.point_from_front(-self.length_m, -hw),
            self.point_from_front(-self.length_m, hw),
        ];
        for (i, p) in body.iter().enumerate() {
            out[i] = [p[0], p[1], clear];
            out[i + 4] = [p[0], p[1], self.height_m];
        }
        let wheels = [
            self.point_from_front(-oh, tw),
            self.point_from_front(-oh, -tw),
            self.point_from_front(-self.length_m + oh, -tw),
            self.point_from_front(-self.length_m + oh, tw),
        ];
        for (i, p) in wheels.iter().enumerate() {
            out[i + 8] = [p[0], p[1], 0.0];
        }
        out
    }

    /// Speed over ground, m/s.
    #[must_use]
    pub fn speed_mps(&self) -> f64 {
        self.velocity_mps[0].hypot(self.velocity_mps[1])
    }

    /// Linear interpolation between two states of the same vehicle (`w` in `[0, 1]`).
    #[must_use]
    pub fn lerp(&self, other: &Self, w: f64) -> Self {
        Self {
            position_m: trajx_core::lerp2(self.position_m, other.position_m, w),
            velocity_mps: trajx_core::lerp2(self.velocity_mps, other.velocity_mps, w),
            heading_rad: trajx_core::lerp_heading_rad(self.heading_rad, other.heading_rad, w),
            lane: if w < 0.5 { self.lane } else { other.lane },
            ..*self
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct LaneChange {
    from_lane: u8,
    from_y: f64,
    start_secs: f64,
}

#[derive(Debug, Clone)]
struct Script {
    run: usize,
    phases: Vec<(f64, f64)>, // (end time since run start, accel)
    start_secs: f64,
    merge_s: f64,
}

#[derive(Debug, Clone)]
struct Vehicle {
    id: u64,
    class: ObjectClass,
    length_m: f64,
    width_m: f64,
    height_m: f64,
    s: f64,
    v: f64,
    lane: u8,
    change: Option<LaneChange>,
    idm: IdmParams,
    right_bias: f64,
    merge_s: f64,
    next_decision_secs: f64,
    script: Option<Script>,
}

/// Height of the body's lower edge above the road, metres (E: cars 0.2 m, motorcycles 0.15 m,
/// trucks and buses 0.45 m, from typical ground clearances and bumper heights).
#[must_use]
pub fn ground_clearance_m(class: ObjectClass) -> f64 {
    match class {
        ObjectClass::Truck | ObjectClass::Bus => 0.45,
        ObjectClass::Motorcycle => 0.15,
        ObjectClass::Car | ObjectClass::Unknown => 0.2,
    }
}

/// Distance from the front to the front axle, metres (E: cars about 0.9 m, e.g. BMW 7 Series
/// G11 0.86 m; buses 2.7 m; trucks 1.4 m; motorcycles 0.3 m).
#[must_use]
pub fn front_overhang_m(class: ObjectClass) -> f64 {
    match class {
        ObjectClass::Truck => 1.4,
        ObjectClass::Bus => 2.7,
        ObjectClass::Motorcycle => 0.3,
        ObjectClass::Car | ObjectClass::Unknown => 0.9,
    }
}

/// Samples realistic dimensions `(length, width, height)` for a class (EU limits from Dir.
/// 96/53/EC; class means from SENSOR-MODELS.md section 5; trucks are 60 % semi-trailers of
/// 15-16.5 m and 40 % rigid trucks of 7-12 m, E).
pub fn sample_dimensions(class: ObjectClass, rng: &mut ChaCha8Rng) -> (f64, f64, f64) {
    fn n(rng: &mut ChaCha8Rng, mean: f64, sd: f64, lo: f64, hi: f64) -> f64 {
        let z: f64 = rng.sample(rand_distr::StandardNormal);
        (mean + sd * z).clamp(lo, hi)
    }
    match class {
        ObjectClass::Bus => {
            let h = n(rng, 3.3, 0.2, 2.9, 4.0);
            let w = n(rng, 2.52, 0.03, 2.4, 2.55);
            let l = 12.0 + 1.5 * rng.r#gen::<f64>();
            (l, w, h)
        }
        ObjectClass::Truck => {
            let h = 3.2 + 0.8 * rng.r#gen::<f64>();
            let w = n(rng, 2.5, 0.04, 2.3, 2.55);
            let l = if rng.r#gen::<f64>() < 0.6 {
                15.0 + 1.5 * rng.r#gen::<f64>()
            } else {
                7.0 + 5.0 * rng.r#gen::<f64>()
            };
            (l, w, h)
        }
        ObjectClass::Motorcycle => {
            let l = n(rng, 2.1, 0.15, 1.7, 2.6);
            let w = n(rng, 0.8, 0.1, 0.6, 1.0);
            let h = n(rng, 1.3, 0.1, 1.1, 1.6);
            (l, w, h)
        }
        ObjectClass::Car | ObjectClass::Unknown => {
            let l = n(rng, 4.5, 0.4, 3.5, 5.6);
            let w = n(rng, 1.8, 0.1, 1.5, 2.1);
            let h = n(rng, 1.5, 0.1, 1.3, 2.0);
            (l, w, h)
        }
    }
}

/// IDM acceleration, m/s^2, for speed `v`, desired speed `v0`, gap `gap_m` to the leader's rear
/// and approach rate `dv = v - v_leader` (no leader: `gap_m = inf`).
#[must_use]
pub fn idm_accel(p: &IdmParams, v: f64, v0: f64, gap_m: f64, dv: f64) -> f64 {
    let free = 1.0 - (v / v0.max(0.1)).powf(p.delta);
    if !gap_m.is_finite() {
        return p.accel_mps2 * free;
    }
    let s_star = p.min_gap_m
        + (v * p.time_headway_secs + v * dv / (2.0 * (p.accel_mps2 * p.decel_mps2).sqrt()))
            .max(0.0);
    let g = gap_m.max(0.1);
    (p.accel_mps2 * (free - (s_star / g).powi(2))).max(-9.0)
}

/// The traffic state.
#[derive(Debug, Clone)]
pub struct Traffic {
    road: Road,
    scenario: Scenario,
    vehicles: Vec<Vehicle>,
    next_id: u64,
    /// next arrival time per entry (through lanes, then ramp)
    next_arrival_secs: Vec<f64>,
    last_spawn_secs: Vec<f64>,
    runs_started: Vec<bool>,
    finished: Vec<u64>,
}

impl Traffic {
    /// Empty `road` (built from `scenario.road`, see [`Road::from_config`]); arrivals start at
    /// time 0.
    pub fn new(scenario: &Scenario, road: Road, rng: &mut ChaCha8Rng) -> Self {
        let entries = usize::from(road.main_lanes()) + 1;
        let mut t = Self {
            road,
            scenario: scenario.clone(),
            vehicles: Vec::new(),
            next_id: 1,
            next_arrival_secs: vec![0.0; entries],
            last_spawn_secs: vec![f64::NEG_INFINITY; entries],
            runs_started: vec![false; scenario.test_vehicle.runs.len()],
            finished: Vec::new(),
        };
        for e in 0..entries {
            t.next_arrival_secs[e] = t.draw_interarrival(e, rng);
        }
        t
    }

    /// The road.
    #[must_use]
    pub fn road(&self) -> &Road {
        &self.road
    }

    fn entry_rate_per_sec(&self, entry: usize) -> f64 {
        let tc = &self.scenario.traffic;
        let main = usize::from(self.road.main_lanes());
        if entry == main {
            return tc.ramp_inflow_veh_per_min / 60.0;
        }
        let total: f64 = (0..main)
            .map(|i| tc.lane_share.get(i).copied().unwrap_or(1.0).max(0.0))
            .sum();
        let share = tc.lane_share.get(entry).copied().unwrap_or(1.0).max(0.0);
        if total <= 0.0 {
            return 0.0;
        }
        tc.main_inflow_veh_per_min / 60.0 * share / total
    }

    fn draw_interarrival(&self, entry: usize, rng: &mut ChaCha8Rng) -> f64 {
        let rate = self.entry_rate_per_sec(entry);
        match Exp::new(rate) {
            Ok(d) if rate > 0.0 => d.sample(rng),
            _ => f64::INFINITY,
        }
    }

    fn sample_class(&self, rng: &mut ChaCha8Rng) -> ObjectClass {
        let mix = self.scenario.traffic.class_mix;
        let total: f64 = mix.iter().sum();
        let mut u = rng.r#gen::<f64>() * total;
        let classes = [
            ObjectClass::Car,
            ObjectClass::Bus,
            ObjectClass::Truck,
            ObjectClass::Motorcycle,
        ];
        for (c, p) in classes.iter().zip(mix) {
            if u < p {
                return *c;
            }
            u -= p;
        }
        ObjectClass::Car
    }

    fn idm_for(&self, class: ObjectClass, rng: &mut ChaCha8Rng) -> (IdmParams, f64) {
        let tc = &self.scenario.traffic;
        let mut p = tc.idm;
        let z: f64 = rng.sample(rand_distr::StandardNormal);
        let mut v0 = (p.v0_mps + p.v0_sigma_mps * z).max(p.v0_mps * 0.6);
        let mut bias = tc.mobil.right_bias_mps2;
        if matches!(class, ObjectClass::Truck | ObjectClass::Bus) {
            v0 = (v0 * tc.truck_v0_factor).min(22.2);
            p.accel_mps2 *= tc.truck_accel_factor;
            p.time_headway_secs *= tc.truck_headway_factor;
            bias *= 4.0;
        }
        p.v0_mps = v0;
        (p, bias)
    }

    /// Nearest vehicle ahead in `lane` of road position `s` (excluding index `me`):
    /// `(index, gap to its rear, its speed)`.
    fn leader(&self, lane: u8, s: f64, me: usize) -> Option<(usize, f64, f64)> {
        let mut best: Option<(usize, f64, f64)> = None;
        for (j, o) in self.vehicles.iter().enumerate() {
            if j == me || !occupies(o, lane) || o.s <= s {
                continue;
            }
            let gap = o.s - o.length_m - s;
            if best.is_none_or(|b| gap < b.1) {
                best = Some((j, gap, o.v));
            }
        }
        best
    }

    /// Nearest vehicle behind road position `s` whose front is behind `s_rear`:
    /// `(index, gap from its front to s_rear)`.
    fn follower(&self, lane: u8, s: f64, s_rear: f64, me: usize) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (j, o) in self.vehicles.iter().enumerate() {
            if j == me || !occupies(o, lane) || o.s > s {
                continue;
            }
            let gap = s_rear - o.s;
            if best.is_none_or(|b| gap < b.1) {
                best = Some((j, gap));
            }
        }
        best
    }

    fn accel_in_lane(&self, i: usize, lane: u8) -> f64 {
        let v = &self.vehicles[i];
        let (gap, dv) = match self.leader(lane, v.s, i) {
            Some((_, g, vl)) => (g, v.v - vl),
            None => (f64::INFINITY, 0.0),
        };
        let mut a = idm_accel(&v.idm, v.v, v.idm.v0_mps, gap, dv);
        if lane == self.road.accel_lane() {
            // The lane's end: brake only when stopping before it (5 m margin) needs the
            // comfortable deceleration; IDM's standing-obstacle term would make every
            // driver brake 150 m ahead of the end, which merging drivers do not do.
            let end_gap = self.road.accel_end_s() - v.s - 5.0;
            if end_gap <= 0.0 {
                a = a.min(-9.0);
            } else {
                let need = v.v * v.v / (2.0 * end_gap);
                if need > v.idm.decel_mps2 {
                    a = a.min(-need);
                }
            }
        }
        a
    }

    /// Acceleration of follower `f` if its leader were at (`s_lead_rear`, `v_lead`).
    fn follower_accel_with(&self, f: usize, s_lead_rear: f64, v_lead: f64) -> f64 {
        let o = &self.vehicles[f];
        idm_accel(&o.idm, o.v, o.idm.v0_mps, s_lead_rear - o.s, o.v - v_lead)
    }

    /// Lateral offset and its rate (`dd/dt`) of vehicle `v` at `t_secs`.
    fn current_y(&self, v: &Vehicle, t_secs: f64) -> (f64, f64) {
        let target = self.road.centre_y(v.lane, v.s);
        let slope = self.road.centre_dy_ds(v.lane, v.s) / self.road.metric(v.lane, v.s);
        match v.change {
            Some(c) => {
                let dur = self.scenario.traffic.mobil.lane_change_secs.max(0.1);
                let tau = ((t_secs - c.start_secs) / dur).clamp(0.0, 1.0);
                let w = (1.0 - (std::f64::consts::PI * tau).cos()) / 2.0;
                let dw = std::f64::consts::PI / (2.0 * dur) * (std::f64::consts::PI * tau).sin();
                (
                    c.from_y + (target - c.from_y) * w,
                    (target - c.from_y) * dw + slope * v.v * w,
                )
            }
            None => (target, slope * v.v),
        }
    }

    /// MOBIL safety and incentive for vehicle `i` moving to `to`: `Some(incentive)` when safe.
    fn mobil_check(&self, i: usize, to: u8, mandatory: bool) -> Option<f64> {
        let me = &self.vehicles[i];
        let mp = &self.scenario.traffic.mobil;
        let my_rear = me.s - me.length_m;
        // New follower in the target lane.
        let new_f = self.follower(to, me.s, my_rear, i);
        if let Some((f, gap)) = new_f {
            if gap < 0.0 {
                return None;
            }
            let af = self.follower_accel_with(f, my_rear, me.v);
            if af < -mp.safe_decel_mps2 {
                return None;
            }
            if mandatory && gap < mp.merge_lag_gap_secs * self.vehicles[f].v {
                return None;
            }
        }
        let new_lead = self.leader(to, me.s, i);
        if let Some((_, gap, _)) = new_lead {
            if gap < me.idm.min_gap_m {
                return None;
            }
            if mandatory && gap < mp.merge_lead_gap_secs * me.v {
                return None;
            }
        }
        let a_new = {
            let (gap, dv) = new_lead.map_or((f64::INFINITY, 0.0), |(_, g, vl)| (g, me.v - vl));
            idm_accel(&me.idm, me.v, me.idm.v0_mps, gap, dv)
        };
        if a_new < -mp.safe_decel_mps2 {
            return None;
        }
        if mandatory {
            return Some(f64::INFINITY);
        }
        let a_old = self.accel_in_lane(i, me.lane);
        // Followers' gains and losses.
        let mut others = 0.0;
        if let Some((f, _)) = new_f {
            let before = self.accel_in_lane(f, to);
            let after = self.follower_accel_with(f, my_rear, me.v);
            others += after - before;
        }
        if let Some((f, _)) = self.follower(me.lane, me.s, my_rear, i) {
            let before = self.follower_accel_with(f, my_rear, me.v);
            let after = match self.leader(me.lane, me.s, i) {
                Some((j, _, vl)) => {
                    let l = &self.vehicles[j];
                    self.follower_accel_with(f, l.s - l.length_m, vl)
                }
                None => {
                    let o = &self.vehicles[f];
                    idm_accel(&o.idm, o.v, o.idm.v0_mps, f64::INFINITY, 0.0)
                }
            };
            others += after - before;
        }
        let bias = if to > me.lane {
            me.right_bias
        } else {
            -me.right_bias
        };
        Some(a_new - a_old + mp.politeness * others + bias)
    }

    /// Advances the traffic from `t_secs` by `dt_secs`.
    pub fn step(&mut self, t_secs: f64, dt_secs: f64, rng: &mut ChaCha8Rng) {
        self.spawn(t_secs, rng);
        let n = self.vehicles.len();
        let mp = self.scenario.traffic.mobil;
        let acc_lane = self.road.accel_lane();
        // Lane-change decisions.
        for i in 0..n {
            let v = &self.vehicles[i];
            if let Some(c) = v.change {
                if t_secs - c.start_secs >= mp.lane_change_secs {
                    self.vehicles[i].change = None;
                }
                continue;
            }
            if v.lane == acc_lane {
                if v.s >= v.merge_s.max(self.road.accel_start_s())
                    && v.s < self.road.accel_end_s() + 30.0
                    && self.mobil_check(i, acc_lane - 1, true).is_some()
                {
                    self.begin_change(i, acc_lane - 1, t_secs);
                }
                continue;
            }
            if v.script.is_some() || t_secs < v.next_decision_secs {
                continue;
            }
            let lane = v.lane;
            self.vehicles[i].next_decision_secs = t_secs + mp.decision_interval_secs;
            let mut best: Option<(u8, f64)> = None;
            let candidates = [
                lane.checked_sub(1),
                (lane + 1 < self.road.main_lanes()).then_some(lane + 1),
            ];
            for to in candidates.into_iter().flatten() {
                if let Some(inc) = self.mobil_check(i, to, false)
                    && inc > mp.threshold_mps2
                    && best.is_none_or(|b| inc > b.1)
                {
                    best = Some((to, inc));
                }
            }
            if let Some((to, _)) = best {
                self.begin_change(i, to, t_secs);
            }
        }
        // Longitudinal.
        let mut acc = vec![0.0; n];
        for (i, a) in acc.iter_mut().enumerate() {
            let v = &self.vehicles[i];
            let mut ai = self.accel_in_lane(i, v.lane);
            if let Some(c) = v.change {
                ai = ai.min(self.accel_in_lane(i, c.from_lane));
            }
            if let Some(sc) = &v.script {
                let since = t_secs - sc.start_secs;
                if let Some(p) = sc.phases.iter().find(|(end, _)| since < *end) {
                    ai = ai.min(p.1);
                }
            }
            *a = ai;
        }
        for v in &mut self.vehicles {
            if let Some(sc) = &v.script
                && sc
                    .phases
                    .last()
                    .is_none_or(|p| t_secs - sc.start_secs >= p.0)
                && v.idm.v0_mps > 59.0
            {
                // After the script the driver keeps the speed reached (at least 22 m/s) as
                // IDM's desired speed, so it follows traffic instead of crawling behind it.
                v.idm.v0_mps = v.v.max(22.0);
            }
        }
        let road = &self.road;
        for (v, a) in self.vehicles.iter_mut().zip(acc) {
            let v_new = (v.v + a * dt_secs).max(0.0);
            // distance along the lane, converted to `s` with the lane's metric at the middle of
            // the step (1 on the parametric road)
            let dist = if v_new > 0.0 {
                v.v * dt_secs + 0.5 * a * dt_secs * dt_secs
            } else {
                // stops within the step
                0.5 * v.v * v.v / (-a).max(1e-9)
            };
            let mid = v.s + 0.5 * dist / road.metric(v.lane, v.s);
            v.s += dist / road.metric(v.lane, mid);
            v.v = v_new;
        }
        let end = self.road.length_m();
        let finished = &mut self.finished;
        self.vehicles.retain(|v| {
            let keep = v.s - v.length_m < end;
            if !keep {
                finished.push(v.id);
            }
            keep
        });
    }

    fn begin_change(&mut self, i: usize, to: u8, t_secs: f64) {
        let (y, _) = self.current_y(&self.vehicles[i], t_secs);
        let v = &mut self.vehicles[i];
        v.change = Some(LaneChange {
            from_lane: v.lane,
            from_y: y,
            start_secs: t_secs,
        });
        v.lane = to;
    }

    fn spawn(&mut self, t_secs: f64, rng: &mut ChaCha8Rng) {
        // Scripted test-vehicle runs.
        for r in 0..self.scenario.test_vehicle.runs.len() {
            if !self.runs_started[r] && t_secs >= self.scenario.test_vehicle.runs[r].start_secs {
                self.runs_started[r] = true;
                let run = self.scenario.test_vehicle.runs[r].clone();
                self.spawn_test_vehicle(r, &run, t_secs, rng);
            }
        }
        let entries = self.next_arrival_secs.len();
        for e in 0..entries {
            if t_secs < self.next_arrival_secs[e] {
                continue;
            }
            let Ok(lane) = u8::try_from(e) else { continue };
            let class = self.sample_class(rng);
            let (idm, bias) = self.idm_for(class, rng);
            let (l, w, h) = sample_dimensions(class, rng);
            // Is the entry free?
            let entry_s = self.road.entry_s(lane);
            let lead = self.leader(lane, entry_s - 1e-6, usize::MAX);
            let mut v0 = if lane == self.road.accel_lane() {
                let [lo, hi] = self.scenario.traffic.ramp_entry_speed_mps;
                lo + (hi - lo) * rng.r#gen::<f64>()
            } else {
                idm.v0_mps * (0.9 + 0.1 * rng.r#gen::<f64>())
            };
            if let Some((_, gap, vl)) = lead {
                let need = idm.min_gap_m + vl.min(v0) * idm.time_headway_secs;
                if gap < need
                    || t_secs - self.last_spawn_secs[e]
                        < self.scenario.traffic.min_spawn_headway_secs
                {
                    continue; // wait at the entry, keep the arrival pending
                }
                if gap < 4.0 * need {
                    v0 = v0.min(vl);
                }
            }
            let mf = &self.scenario.traffic.mobil;
            let frac = mf.merge_fraction_min
                + (mf.merge_fraction_max - mf.merge_fraction_min) * rng.r#gen::<f64>();
            let merge_s = self.road.accel_start_s()
                + frac * (self.road.accel_end_s() - self.road.accel_start_s());
            let id = self.next_id;
            self.next_id += 1;
            self.vehicles.push(Vehicle {
                id,
                class,
                length_m: l,
                width_m: w,
                height_m: h,
                s: entry_s,
                v: v0,
                lane,
                change: None,
                idm,
                right_bias: bias,
                merge_s,
                next_decision_secs: t_secs + mf.decision_interval_secs * rng.r#gen::<f64>(),
                script: None,
            });
            self.last_spawn_secs[e] = t_secs;
            self.next_arrival_secs[e] = t_secs + self.draw_interarrival(e, rng);
        }
    }

    fn spawn_test_vehicle(&mut self, r: usize, run: &TestRun, t_secs: f64, rng: &mut ChaCha8Rng) {
        let tv = &self.scenario.test_vehicle;
        let lane = match run.kind {
            RunKind::HighwayEntry => self.road.accel_lane(),
            RunKind::Straight => run.lane.min(self.road.main_lanes() - 1),
        };
        let (mut idm, _) = self.idm_for(ObjectClass::Car, rng);
        idm.v0_mps = 60.0; // the script, not IDM's free term, sets the speed
        let mut end = 0.0;
        let phases = run
            .profile
            .iter()
            .map(|p| {
                end += p.duration_secs;
                (end, p.accel_mps2)
            })
            .collect();
        let id = self.next_id;
        self.next_id += 1;
        self.vehicles.push(Vehicle {
            id,
            class: ObjectClass::Car,
            length_m: tv.length_m,
            width_m: tv.width_m,
            height_m: tv.height_m,
            s: self.road.entry_s(lane),
            v: run.initial_speed_mps,
            lane,
            change: None,
            idm,
            right_bias: 0.0,
            merge_s: self.road.s_of_x(run.merge_at_x_m),
            next_decision_secs: f64::INFINITY,
            script: Some(Script {
                run: r,
                phases,
                start_secs: t_secs,
                merge_s: self.road.s_of_x(run.merge_at_x_m),
            }),
        });
    }

    /// The states of all vehicles on the road at `t_secs` (call after [`Traffic::step`] with the
    /// time the step ended at).
    #[must_use]
    pub fn states(&self, t_secs: f64) -> Vec<VehicleState> {
        self.vehicles
            .iter()
            .map(|v| {
                let (y, vy) = self.current_y(v, t_secs);
                let ds_dt = v.v / self.road.metric(v.lane, v.s);
                let velocity_mps = self.road.velocity(v.s, y, ds_dt, vy);
                VehicleState {
                    id: v.id,
                    class: v.class,
                    length_m: v.length_m,
                    width_m: v.width_m,
                    height_m: v.height_m,
                    position_m: self.road.point(v.s, y),
                    velocity_mps,
                    heading_rad: if v.v > 0.01 {
                        velocity_mps[1].atan2(velocity_mps[0])
                    } else {
                        self.road.heading_rad(v.s)
                    },
                    lane: v.lane,
                    test_run: v.script.as_ref().map(|s| s.run),
                }
            })
            .collect()
    }

    /// Ids of vehicles that left the road since the last call.
    pub fn take_finished(&mut self) -> Vec<u64> {
        std::mem::take(&mut self.finished)
    }

    /// Number of vehicles on the road.
    #[must_use]
    pub fn len(&self) -> usize {
        self.vehicles.len()
    }

    /// True when the road is empty.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.vehicles.is_empty()
    }

    /// Merge point of the test vehicle's script (for documentation/tests).
    #[must_use]
    pub fn scripted_merge_s(&self) -> Vec<f64> {
        self.vehicles
            .iter()
            .filter_map(|v| v.script.as_ref().map(|s| s.merge_s))
            .collect()
    }
}

fn occupies(v: &Vehicle, lane: u8) -> bool {
    v.lane == lane || v.change.is_some_and(|c| c.from_lane == lane)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn idm_is_free_flow_without_leader_and_brakes_when_close() {
        let p = IdmParams::default();
        assert!((idm_accel(&p, 0.0, 30.0, f64::INFINITY, 0.0) - p.accel_mps2).abs() < 1e-12);
        assert!(idm_accel(&p, 30.0, 30.0, f64::INFINITY, 0.0).abs() < 1e-12);
        assert!(idm_accel(&p, 25.0, 30.0, 5.0, 5.0) < -p.decel_mps2);
    }
}
