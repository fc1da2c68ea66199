//! The road: straight through lanes plus an on-ramp with a parallel acceleration lane, either
//! parametric ([`crate::RoadConfig`]) or with its lane centre lines taken from an OpenDRIVE map
//! ([`crate::OpenDriveRoadConfig`]), all in the Setup frame.
//!
//! Vehicles are tracked in road coordinates: `s_m`, the distance along the road's reference
//! line from the entry, and a signed lateral offset from it, positive to the drivers' right.
//! On the parametric road the reference line is the Setup `x` axis driven in `-x`
//! (`x = start_x_m - s_m`) and the lateral offset is Setup `y` itself; the longitudinal speed is
//! `ds/dt`, and on the slanted ramp the lateral rate follows from it.
//!
//! On a map road the reference line is the first through lane's centre line; every lane is a
//! table of its centre's lateral offset (and width) over `s`, sampled from the map, and the
//! traffic advances `s` by the speed over ground divided by the lane's metric
//! `sqrt((1 + kappa d)^2 + (dd/ds)^2)` ([`Road::metric`]), so that a vehicle on a curved or
//! slanted lane drives at its own speed along it, not at the reference line's. Gaps between
//! vehicles are measured in `s`, as on the parametric road; on the ramp, far from the
//! reference line and at an angle to it, that shortens the gaps between ramp vehicles by the
//! cosine of the angle (0.8 on `highway_merge.xodr`'s ramp), which makes ramp drivers keep a
//! little more distance than IDM asks, and does not matter where they merge (there the lanes
//! are parallel). Curvature does not limit speed: drivers take `highway_merge.xodr`'s junction
//! bend (radius down to 50 m) at motorway speed, a lateral acceleration no driver would accept,
//! but the sensor models only see the positions, and the paper's site is straight. Between the
//! samples (every `sample_step_m`) a lane's offset is linear and the reference line's heading
//! too, so `dd/ds` and the curvature are constant per sample interval: the true velocity's
//! direction changes in steps, of about 0.5 mrad per 0.5 m in `highway_merge.xodr`'s junction.

use trajx_geometry::Pose2;

use crate::{OpenDriveRoadConfig, RoadConfig, RoadSource, SimError};

/// Length of the blend from the slanted ramp into the parallel acceleration lane, metres (E: a
/// 4 deg heading change over 80 m, a curve of about 1.1 km radius).
pub const RAMP_BLEND_M: f64 = 80.0;

/// Road geometry derived from a [`RoadConfig`].
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    cfg: RoadConfig,
    ramp_slope: f64,
    map: Option<MapLanes>,
}

/// One lane of a map road: lateral offset and width sampled every `step` from `s0`, linear in
/// between (so `dd/ds` is constant between samples).
#[derive(Debug, Clone, PartialEq)]
struct LaneTable {
    s0: f64,
    d: Vec<f64>,
    width: Vec<f64>,
}

impl LaneTable {
    fn s_end(&self, step: f64) -> f64 {
        self.s0 + step * (self.d.len().saturating_sub(1)) as f64
    }
}

/// The lanes of a map road in the Setup frame.
#[derive(Debug, Clone, PartialEq)]
struct MapLanes {
    step: f64,
    /// Reference line points, every `step` from `s = 0`.
    ref_p: Vec<[f64; 2]>,
    /// Reference heading (direction of travel, unwrapped), radians.
    ref_h: Vec<f64>,
    /// Reference curvature between samples `k` and `k + 1`, 1/m (positive: turning left): the
    /// derivative of the linearly interpolated heading.
    ref_k: Vec<f64>,
    /// Through lanes left to right, then the acceleration lane.
    lanes: Vec<LaneTable>,
    accel_start_s: f64,
    accel_end_s: f64,
    map_from_setup: Pose2,
}

/// The segment of a table of `n` samples every `step` from `s0` that holds `s` (clamped at
/// its ends), and the position in it in `[0, 1]`.
fn segment(n: usize, s0: f64, step: f64, s: f64) -> (usize, f64) {
    if n < 2 {
        return (0, 0.0);
    }
    let u = ((s - s0) / step).clamp(0.0, (n - 1) as f64);
    let i = (u.floor() as usize).min(n - 2);
    (i, u - i as f64)
}

/// Linear interpolation in a table sampled every `step` from `s0` (clamped at its ends).
fn interp(v: &[f64], s0: f64, step: f64, s: f64) -> f64 {
    match v.len() {
        0 => 0.0,
        1 => v[0],
        n => {
            let (i, w) = segment(n, s0, step, s);
            v[i] + w * (v[i + 1] - v[i])
        }
    }
}

/// The slope of [`interp`] at `s` (0 outside the table).
fn interp_slope(v: &[f64], s0: f64, step: f64, s: f64) -> f64 {
    let n = v.len();
    if n < 2 || s < s0 || s > s0 + step * (n - 1) as f64 {
        return 0.0;
    }
    let (i, _) = segment(n, s0, step, s);
    (v[i + 1] - v[i]) / step
}

impl Road {
    /// Builds the parametric road (whatever `cfg.source` says; see [`Road::from_config`]).
    #[must_use]
    pub fn new(cfg: &RoadConfig) -> Self {
        Self {
            cfg: cfg.clone(),
            ramp_slope: cfg.ramp_angle_deg.to_radians().tan(),
            map: None,
        }
    }

    /// Builds the road `cfg` describes: parametric, or from its OpenDRIVE map.
    ///
    /// # Errors
    /// [`SimError::Map`] when the map cannot be loaded or its lanes do not make a road (a lane
    /// missing, a chain broken, lanes out of order, a ramp that never meets the through lanes);
    /// [`SimError::InvalidScenario`] when `source = "opendrive"` has no `[road.opendrive]`.
    pub fn from_config(cfg: &RoadConfig) -> Result<Self, SimError> {
        match (cfg.source, &cfg.opendrive) {
            (RoadSource::Parametric, _) => Ok(Self::new(cfg)),
            (RoadSource::Opendrive, None) => Err(SimError::InvalidScenario {
                field: "road.opendrive",
                value: "missing".into(),
            }),
            (RoadSource::Opendrive, Some(od)) => {
                let map = trajx_map::Map::from_file(&od.path).map_err(|e| SimError::Map {
                    path: od.path.clone(),
                    detail: e.to_string(),
                })?;
                Self::from_map(cfg, &map, od)
            }
        }
    }

    /// Builds a road from the lanes of an already loaded map (see [`OpenDriveRoadConfig`]).
    ///
    /// # Errors
    /// [`SimError::Map`] as for [`Road::from_config`].
    pub fn from_map(
        cfg: &RoadConfig,
        map: &trajx_map::Map,
        od: &OpenDriveRoadConfig,
    ) -> Result<Self, SimError> {
        let lanes = MapLanes::build(map, od)?;
        let mut cfg = cfg.clone();
        cfg.main_lanes = u8::try_from(od.through_lanes.len()).unwrap_or(u8::MAX);
        Ok(Self {
            ramp_slope: cfg.ramp_angle_deg.to_radians().tan(),
            cfg,
            map: Some(lanes),
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &RoadConfig {
        &self.cfg
    }

    /// True when the lanes come from an OpenDRIVE map.
    #[must_use]
    pub fn is_map(&self) -> bool {
        self.map.is_some()
    }

    /// `map_from_setup` of a map road (`None` on the parametric road).
    #[must_use]
    pub fn map_from_setup(&self) -> Option<Pose2> {
        self.map.as_ref().map(|m| m.map_from_setup)
    }

    /// Number of through lanes; the acceleration lane has this index.
    #[must_use]
    pub fn main_lanes(&self) -> u8 {
        self.cfg.main_lanes
    }

    /// Index of the acceleration (entry) lane.
    #[must_use]
    pub fn accel_lane(&self) -> u8 {
        self.cfg.main_lanes
    }

    /// Setup `x` of road coordinate `s_m` (on a map road: of the reference line's point).
    #[must_use]
    pub fn x_of_s(&self, s_m: f64) -> f64 {
        match &self.map {
            None => self.cfg.start_x_m - s_m,
            Some(m) => m.ref_point(s_m)[0],
        }
    }

    /// Road coordinate of Setup `x` (on a map road: where the reference line first reaches
    /// `x`, clamped to the road).
    #[must_use]
    pub fn s_of_x(&self, x_m: f64) -> f64 {
        match &self.map {
            None => self.cfg.start_x_m - x_m,
            Some(m) => m.s_of_x(x_m),
        }
    }

    /// Length of the road from entry to exit, metres.
    #[must_use]
    pub fn length_m(&self) -> f64 {
        match &self.map {
            None => self.cfg.start_x_m - self.cfg.end_x_m,
            Some(m) => m.step * (m.ref_p.len().saturating_sub(1)) as f64,
        }
    }

    /// `s` where the parallel acceleration lane starts.
    #[must_use]
    pub fn accel_start_s(&self) -> f64 {
        match &self.map {
            None => self.s_of_x(self.cfg.accel_lane_start_x_m),
            Some(m) => m.accel_start_s,
        }
    }

    /// `s` where the acceleration lane ends.
    #[must_use]
    pub fn accel_end_s(&self) -> f64 {
        match &self.map {
            None => self.s_of_x(self.cfg.accel_lane_end_x_m),
            Some(m) => m.accel_end_s,
        }
    }

    /// `s` where vehicles of `lane` enter (0 on the parametric road; on a map road where the
    /// lane's centre line begins beside the reference line).
    #[must_use]
    pub fn entry_s(&self, lane: u8) -> f64 {
        match &self.map {
            None => 0.0,
            Some(m) => m.lane(lane).map_or(0.0, |t| t.s0.max(0.0)),
        }
    }

    /// `s` where `lane`'s centre line ends (the road's length on the parametric road).
    #[must_use]
    pub fn lane_end_s(&self, lane: u8) -> f64 {
        match &self.map {
            None => self.length_m(),
            Some(m) => m.lane(lane).map_or(0.0, |t| t.s_end(m.step)),
        }
    }

    /// Lateral offset of a lane's centre line on the straight part: Setup `y` on the parametric
    /// road; on a map road its offset from the reference line where the acceleration lane
    /// starts.
    #[must_use]
    pub fn lane_centre_y(&self, lane: u8) -> f64 {
        match &self.map {
            None => self.cfg.lane0_centre_y_m + f64::from(lane) * self.cfg.lane_width_m,
            Some(_) => self.centre_y(lane, self.accel_start_s()),
        }
    }

    /// Lateral offset of the centre of `lane` at road coordinate `s_m` (Setup `y` on the
    /// parametric road): there the ramp is slanted upstream of the acceleration lane, every
    /// other lane is straight, and the ramp joins the acceleration lane through a parabolic
    /// blend over [`RAMP_BLEND_M`] (continuous heading: a kink would give the vehicles an
    /// instantaneous yaw step). On a map road: the lane's tabulated offset.
    #[must_use]
    pub fn centre_y(&self, lane: u8, s_m: f64) -> f64 {
        if let Some(m) = &self.map {
            return m
                .lane(lane)
                .map_or(0.0, |t| interp(&t.d, t.s0, m.step, s_m));
        }
        let y = self.lane_centre_y(lane);
        let d = self.accel_start_s() - s_m;
        if lane != self.accel_lane() || d <= 0.0 {
            return y;
        }
        if d < RAMP_BLEND_M {
            y + self.ramp_slope * d * d / (2.0 * RAMP_BLEND_M)
        } else {
            y + self.ramp_slope * (d - RAMP_BLEND_M / 2.0)
        }
    }

    /// Derivative of [`Road::centre_y`] by `s` (on the parametric road non-zero only on the
    /// ramp).
    #[must_use]
    pub fn centre_dy_ds(&self, lane: u8, s_m: f64) -> f64 {
        if let Some(m) = &self.map {
            return m
                .lane(lane)
                .map_or(0.0, |t| interp_slope(&t.d, t.s0, m.step, s_m));
        }
        let d = self.accel_start_s() - s_m;
        if lane != self.accel_lane() || d <= 0.0 {
            0.0
        } else if d < RAMP_BLEND_M {
            -self.ramp_slope * d / RAMP_BLEND_M
        } else {
            -self.ramp_slope
        }
    }

    /// Width of `lane` at `s_m`, metres.
    #[must_use]
    pub fn lane_width_m(&self, lane: u8, s_m: f64) -> f64 {
        match &self.map {
            None => self.cfg.lane_width_m,
            Some(m) => m
                .lane(lane)
                .map_or(0.0, |t| interp(&t.width, t.s0, m.step, s_m)),
        }
    }

    /// Distance driven along `lane`'s centre line per metre of `s`: exactly 1 on the
    /// parametric road (whose `s` is the longitudinal speed's coordinate by definition), on a
    /// map road `sqrt((1 + kappa d)^2 + (dd/ds)^2)` with the reference line's curvature
    /// `kappa` (positive left) and the lane's offset `d` (positive right).
    #[must_use]
    pub fn metric(&self, lane: u8, s_m: f64) -> f64 {
        match &self.map {
            None => 1.0,
            Some(m) => m.lane(lane).map_or(1.0, |t| {
                let d = interp(&t.d, t.s0, m.step, s_m);
                let slope = interp_slope(&t.d, t.s0, m.step, s_m);
                (1.0 + m.ref_curvature(s_m) * d).hypot(slope)
            }),
        }
    }

    /// The Setup point at road coordinate `s_m` and lateral offset `d_m`.
    #[must_use]
    pub fn point(&self, s_m: f64, d_m: f64) -> [f64; 2] {
        match &self.map {
            None => [self.x_of_s(s_m), d_m],
            Some(m) => {
                let p = m.ref_point(s_m);
                let (sh, ch) = m.ref_heading(s_m).sin_cos();
                // the drivers' right of a heading h is (sin h, -cos h)
                [p[0] + d_m * sh, p[1] - d_m * ch]
            }
        }
    }

    /// Setup velocity of a point moving at `ds_dt` along the road and `dd_dt` sideways at
    /// (`s_m`, `d_m`).
    #[must_use]
    pub fn velocity(&self, s_m: f64, d_m: f64, ds_dt: f64, dd_dt: f64) -> [f64; 2] {
        match &self.map {
            None => [-ds_dt, dd_dt],
            Some(m) => {
                let h = m.ref_heading(s_m);
                let k = m.ref_curvature(s_m);
                let (sh, ch) = h.sin_cos();
                let along = ds_dt * (1.0 + k * d_m);
                [along * ch + dd_dt * sh, along * sh - dd_dt * ch]
            }
        }
    }

    /// Direction of travel of the reference line at `s_m`, radians from Setup `x` (`pi` on the
    /// parametric road).
    #[must_use]
    pub fn heading_rad(&self, s_m: f64) -> f64 {
        match &self.map {
            None => std::f64::consts::PI,
            Some(m) => m.ref_heading(s_m),
        }
    }

    /// Setup `y` of the boundary between `lane` and `lane + 1` on the straight part (lane
    /// `-1`'s right boundary is lane 0's left edge) of the parametric road; on a map road the
    /// lateral offset of that boundary at `s_m` (see [`Road::boundary_offset`]).
    #[must_use]
    pub fn boundary_y(&self, lane: i32) -> f64 {
        self.cfg.lane0_centre_y_m + (f64::from(lane) + 0.5) * self.cfg.lane_width_m
    }

    /// Lateral offset of the boundary between `lane` and `lane + 1` at `s_m` (`-1`: lane 0's
    /// left edge; `main_lanes`: the acceleration lane's right edge), from each lane's centre and
    /// width.
    #[must_use]
    pub fn boundary_offset(&self, lane: i32, s_m: f64) -> f64 {
        if self.map.is_none() {
            return self.boundary_y(lane);
        }
        match u8::try_from(lane) {
            Ok(l) => self.centre_y(l, s_m) + 0.5 * self.lane_width_m(l, s_m),
            Err(_) => self.centre_y(0, s_m) - 0.5 * self.lane_width_m(0, s_m),
        }
    }

    /// A lane's centre line as a Setup polyline (map road: every sample; parametric road:
    /// every metre).
    #[must_use]
    pub fn centre_line(&self, lane: u8) -> Vec<[f64; 2]> {
        match &self.map {
            None => {
                let n = self.length_m().max(0.0).ceil() as usize;
                (0..=n)
                    .map(|i| {
                        let s = i as f64;
                        self.point(s, self.centre_y(lane, s))
                    })
                    .collect()
            }
            Some(m) => m.lane(lane).map_or_else(Vec::new, |t| {
                t.d.iter()
                    .enumerate()
                    .map(|(i, d)| self.point(t.s0 + m.step * i as f64, *d))
                    .collect()
            }),
        }
    }
}

impl MapLanes {
    fn lane(&self, lane: u8) -> Option<&LaneTable> {
        self.lanes.get(usize::from(lane))
    }

    fn ref_point(&self, s: f64) -> [f64; 2] {
        let n = self.ref_p.len();
        if n < 2 {
            return self.ref_p.first().copied().unwrap_or([0.0, 0.0]);
        }
        // beyond either end the line goes on straight (vehicles leave the road over their
        // own length after its end)
        let u = s / self.step;
        let i = (u.clamp(0.0, (n - 1) as f64).floor() as usize).min(n - 2);
        let w = u - i as f64;
        let (a, b) = (self.ref_p[i], self.ref_p[i + 1]);
        [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
    }

    fn ref_heading(&self, s: f64) -> f64 {
        interp(&self.ref_h, 0.0, self.step, s)
    }

    fn ref_curvature(&self, s: f64) -> f64 {
        let n = self.ref_p.len();
        if s < 0.0 || s > self.step * (n.saturating_sub(1)) as f64 {
            return 0.0; // straight beyond the ends
        }
        let (i, _) = segment(n, 0.0, self.step, s);
        self.ref_k.get(i).copied().unwrap_or(0.0)
    }

    /// Along-line component of `q - point(s, 0)`: zero where `q` projects to `s` in the frame
    /// [`Road::point`] uses (continuous in `s`).
    fn along(&self, q: [f64; 2], s: f64) -> f64 {
        let p = self.ref_point(s);
        let (sh, ch) = self.ref_heading(s).sin_cos();
        (q[0] - p[0]) * ch + (q[1] - p[1]) * sh
    }

    fn s_of_x(&self, x: f64) -> f64 {
        for (i, w) in self.ref_p.windows(2).enumerate() {
            let (a, b) = (w[0][0], w[1][0]);
            if (a - x) * (b - x) <= 0.0 && a != b {
                return self.step * (i as f64 + (x - a) / (b - a));
            }
        }
        // not reached: the nearer end
        let first = self.ref_p.first().map_or(0.0, |p| p[0]);
        let last = self.ref_p.last().map_or(0.0, |p| p[0]);
        if (x - first).abs() <= (x - last).abs() {
            0.0
        } else {
            self.step * (self.ref_p.len().saturating_sub(1)) as f64
        }
    }

    /// Projects `q` onto the reference polyline: `(s, d)` with `d` positive right, or `None`
    /// when the foot falls beyond either end.
    fn project(&self, q: [f64; 2]) -> Option<(f64, f64)> {
        let mut best: Option<(f64, f64, f64, bool)> = None; // (dist2, s, d, clamped)
        let last = self.ref_p.len().saturating_sub(2);
        for (i, w) in self.ref_p.windows(2).enumerate() {
            let (a, b) = (w[0], w[1]);
            let t = [b[0] - a[0], b[1] - a[1]];
            let len2 = t[0] * t[0] + t[1] * t[1];
            if len2 <= 0.0 {
                continue;
            }
            let r = [q[0] - a[0], q[1] - a[1]];
            let u_raw = (r[0] * t[0] + r[1] * t[1]) / len2;
            let u = u_raw.clamp(0.0, 1.0);
            let f = [a[0] + u * t[0], a[1] + u * t[1]];
            let dist2 = (q[0] - f[0]).powi(2) + (q[1] - f[1]).powi(2);
            let len = len2.sqrt();
            // right of travel direction t is (t.y, -t.x)
            let d = (r[0] * t[1] - r[1] * t[0]) / len;
            let clamped = (i == 0 && u_raw < 0.0) || (i == last && u_raw > 1.0);
            if best.is_none_or(|bst| dist2 < bst.0) {
                best = Some((dist2, self.step * (i as f64 + u), d, clamped));
            }
        }
        let Some((_, s_est, _, false)) = best else {
            return None;
        };
        // Refine in the frame the road is drawn in (linear points, interpolated heading): the
        // polyline's own projection sticks to the vertices on the outside of a bend, which
        // would make the far lanes' offsets jagged.
        let s_max = self.step * (self.ref_p.len() - 1) as f64;
        let (mut lo, mut hi) = ((s_est - self.step).max(0.0), (s_est + self.step).min(s_max));
        let (mut f_lo, f_hi) = (self.along(q, lo), self.along(q, hi));
        if f_lo * f_hi > 0.0 {
            return None;
        }
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            let f = self.along(q, mid);
            if (f > 0.0) == (f_lo > 0.0) {
                lo = mid;
                f_lo = f;
            } else {
                hi = mid;
            }
        }
        let s = 0.5 * (lo + hi);
        let p = self.ref_point(s);
        let (sh, ch) = self.ref_heading(s).sin_cos();
        Some((s, (q[0] - p[0]) * sh - (q[1] - p[1]) * ch))
    }

    fn build(map: &trajx_map::Map, od: &OpenDriveRoadConfig) -> Result<Self, SimError> {
        let err = |detail: String| SimError::Map {
            path: od.path.clone(),
            detail,
        };
        let step = od.sample_step_m;
        let map_from_setup = Pose2::new(
            od.setup_in_map.x_m,
            od.setup_in_map.y_m,
            od.setup_in_map.yaw_deg.to_radians(),
        );
        let setup_from_map = map_from_setup.inverse();
        let chains: Vec<&Vec<crate::LaneRef>> = od
            .through_lanes
            .iter()
            .chain(std::iter::once(&od.accel_lane))
            .collect();
        let mut sampled = Vec::with_capacity(chains.len());
        for chain in &chains {
            sampled.push(sample_chain(map, chain, step, &setup_from_map).map_err(err)?);
        }
        // The reference line: the first through lane's centre, resampled every `step`.
        let ref_p = resample(&sampled[0].0, step);
        if ref_p.len() < 3 {
            return Err(err(format!(
                "the first through lane is {} m long, too short for a road",
                step * ref_p.len() as f64
            )));
        }
        let n = ref_p.len();
        let mut ref_h = Vec::with_capacity(n);
        for i in 0..n {
            let (a, b) = (ref_p[i.saturating_sub(1)], ref_p[(i + 1).min(n - 1)]);
            let h = (b[1] - a[1]).atan2(b[0] - a[0]);
            let h = match ref_h.last() {
                Some(&prev) => prev + trajx_geometry::wrap_angle(h - prev),
                None => h,
            };
            ref_h.push(h);
        }
        let ref_k: Vec<f64> = ref_h.windows(2).map(|w| (w[1] - w[0]) / step).collect();
        let mut out = Self {
            step,
            ref_p,
            ref_h,
            ref_k,
            lanes: Vec::new(),
            accel_start_s: 0.0,
            accel_end_s: 0.0,
            map_from_setup,
        };
        for (ci, (pts, widths)) in sampled.iter().enumerate() {
            let table = out
                .lane_table(pts, widths)
                .map_err(|d| err(format!("lane chain {} ({}): {d}", ci, describe(chains[ci]))))?;
            out.lanes.push(table);
        }
        // Lanes must be ordered left to right where they run side by side.
        for j in 1..out.lanes.len() {
            let (a, b) = (&out.lanes[j - 1], &out.lanes[j]);
            let s = 0.5 * (a.s0.max(b.s0) + a.s_end(step).min(b.s_end(step)));
            let (da, db) = (interp(&a.d, a.s0, step, s), interp(&b.d, b.s0, step, s));
            if db <= da {
                return Err(err(format!(
                    "lane chains {} and {} are not ordered left to right: offsets {da:.2} m and {db:.2} m at s = {s:.1} m",
                    j - 1,
                    j
                )));
            }
        }
        // The acceleration lane starts where the ramp runs beside the last through lane.
        let (acc, last) = (
            &out.lanes[out.lanes.len() - 1],
            &out.lanes[out.lanes.len() - 2],
        );
        let mut start = None;
        for (i, d) in acc.d.iter().enumerate() {
            let s = acc.s0 + step * i as f64;
            if s < last.s0 || s > last.s_end(step) {
                continue;
            }
            let beside = 0.5 * (acc.width[i] + interp(&last.width, last.s0, step, s));
            if (d - interp(&last.d, last.s0, step, s) - beside).abs() < 0.25 {
                start = Some(s);
                break;
            }
        }
        let Some(start) = start else {
            return Err(err(format!(
                "the acceleration lane ({}) never runs beside the last through lane",
                describe(&od.accel_lane)
            )));
        };
        let end = acc.s_end(step);
        out.accel_start_s = start;
        out.accel_end_s = od.accel_lane_length_m.map_or(end, |l| start + l);
        tracing::debug!(
            reference_m = out.step * (out.ref_p.len() - 1) as f64,
            accel_start_s = out.accel_start_s,
            accel_end_s = out.accel_end_s,
            "road from OpenDRIVE"
        );
        Ok(out)
    }

    /// A lane table from its Setup centre points (in driving order) and widths.
    fn lane_table(&self, pts: &[[f64; 2]], widths: &[f64]) -> Result<LaneTable, String> {
        let mut sd: Vec<(f64, f64, f64)> = Vec::with_capacity(pts.len());
        for (p, w) in pts.iter().zip(widths) {
            let Some((s, d)) = self.project(*p) else {
                continue;
            };
            if let Some(&(s_prev, _, _)) = sd.last()
                && s <= s_prev
            {
                if s < s_prev - self.step {
                    return Err(format!(
                        "its centre line runs backwards along the reference line (s {s:.2} m after {s_prev:.2} m)"
                    ));
                }
                continue;
            }
            sd.push((s, d, *w));
        }
        let (Some(first), Some(last)) = (sd.first(), sd.last()) else {
            return Err("its centre line lies nowhere beside the reference line".into());
        };
        let k0 = (first.0 / self.step).ceil();
        let k1 = (last.0 / self.step).floor();
        if k1 < k0 + 2.0 {
            return Err(
                "its centre line lies beside the reference line for too short a stretch".into(),
            );
        }
        let s0 = k0 * self.step;
        let mut d = Vec::new();
        let mut width = Vec::new();
        let mut j = 0;
        let mut k = k0;
        while k <= k1 {
            let s = k * self.step;
            while j + 2 < sd.len() && sd[j + 1].0 < s {
                j += 1;
            }
            let (a, b) = (sd[j], sd[(j + 1).min(sd.len() - 1)]);
            let w = if b.0 > a.0 {
                ((s - a.0) / (b.0 - a.0)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            d.push(a.1 + w * (b.1 - a.1));
            width.push(a.2 + w * (b.2 - a.2));
            k += 1.0;
        }
        Ok(LaneTable { s0, d, width })
    }
}

fn describe(chain: &[crate::LaneRef]) -> String {
    chain
        .iter()
        .map(|l| format!("road {} lane {}", l.road, l.lane))
        .collect::<Vec<_>>()
        .join(" -> ")
}

/// Samples a chain's centre line (Setup frame) and widths in driving order.
fn sample_chain(
    map: &trajx_map::Map,
    chain: &[crate::LaneRef],
    step: f64,
    setup_from_map: &Pose2,
) -> Result<(Vec<[f64; 2]>, Vec<f64>), String> {
    let mut pts: Vec<[f64; 2]> = Vec::new();
    let mut widths = Vec::new();
    for (ci, lr) in chain.iter().enumerate() {
        let Some(road) = map.doc().road(&lr.road) else {
            return Err(format!("no road with id {:?} in the map", lr.road));
        };
        let n = (road.length_m / step).ceil().max(1.0) as usize;
        let mut first = true;
        for i in 0..=n {
            let i = if lr.lane > 0 { n - i } else { i };
            let s = road.length_m * i as f64 / n as f64;
            let (Some(t), Some(w)) = (road.lane_center_t(s, lr.lane), road.lane_width(s, lr.lane))
            else {
                continue;
            };
            if w <= 0.0 {
                continue;
            }
            let p = setup_from_map.transform_point(road.point_at(s, t));
            if let Some(prev) = pts.last() {
                let gap = (p[0] - prev[0]).hypot(p[1] - prev[1]);
                if first && ci > 0 && gap > 0.5 {
                    return Err(format!(
                        "road {} lane {} does not continue {} (its start is {gap:.2} m from the previous lane's end)",
                        lr.road,
                        lr.lane,
                        describe(&chain[..ci])
                    ));
                }
                if gap < step * 0.1 {
                    first = false;
                    continue;
                }
            }
            first = false;
            pts.push(p);
            widths.push(w);
        }
        if first {
            return Err(format!("road {} has no lane {}", lr.road, lr.lane));
        }
    }
    Ok((pts, widths))
}

/// Resamples a polyline every `step` of arc length from its start.
fn resample(pts: &[[f64; 2]], step: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    let Some(&p0) = pts.first() else {
        return out;
    };
    out.push(p0);
    let mut next = step;
    let mut acc = 0.0;
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        while len > 0.0 && acc + len >= next {
            let u = (next - acc) / len;
            out.push([a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]);
            next += step;
        }
        acc += len;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_meets_the_acceleration_lane() {
        let road = Road::new(&RoadConfig::default());
        let acc = road.accel_lane();
        let s0 = road.accel_start_s();
        assert!((road.centre_y(acc, s0) - road.lane_centre_y(acc)).abs() < 1e-12);
        // upstream the ramp lies further right (+y), joining smoothly
        assert!(road.centre_y(acc, s0 - 150.0) > road.lane_centre_y(acc) + 5.0);
        for d in [1.0, 40.0, 79.999, 80.001, 120.0] {
            let h = 1e-6;
            let num = (road.centre_y(acc, s0 - d + h) - road.centre_y(acc, s0 - d - h)) / (2.0 * h);
            assert!((num - road.centre_dy_ds(acc, s0 - d)).abs() < 1e-6, "{d}");
        }
        assert!(
            (road.centre_y(acc, s0 - RAMP_BLEND_M + 1e-9)
                - road.centre_y(acc, s0 - RAMP_BLEND_M - 1e-9))
            .abs()
                < 1e-9
        );
        assert!((road.x_of_s(road.s_of_x(42.0)) - 42.0).abs() < 1e-12);
        // lanes are ordered left (small y) to right
        assert!(road.lane_centre_y(0) < road.lane_centre_y(1));
    }
}
