//! The parametric road: straight through lanes plus an on-ramp with a parallel acceleration
//! lane, all in the Setup frame (see [`crate::RoadConfig`]).
//!
//! Vehicles are tracked in road coordinates: `s_m`, the distance driven along the road's
//! direction from the entry (`x = start_x_m - s_m`; `s` grows as `x` falls), and a lateral Setup
//! `y`. The longitudinal speed is `ds/dt`; on the slanted ramp the lateral rate follows from it.

use crate::RoadConfig;

/// Length of the blend from the slanted ramp into the parallel acceleration lane, metres (E: a
/// 4 deg heading change over 80 m, a curve of about 1.1 km radius).
pub const RAMP_BLEND_M: f64 = 80.0;

/// Road geometry derived from a [`RoadConfig`].
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    cfg: RoadConfig,
    ramp_slope: f64,
}

impl Road {
    /// Builds the road.
    #[must_use]
    pub fn new(cfg: &RoadConfig) -> Self {
        Self {
            cfg: cfg.clone(),
            ramp_slope: cfg.ramp_angle_deg.to_radians().tan(),
        }
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &RoadConfig {
        &self.cfg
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

    /// Setup `x` of road coordinate `s_m`.
    #[must_use]
    pub fn x_of_s(&self, s_m: f64) -> f64 {
        self.cfg.start_x_m - s_m
    }

    /// Road coordinate of Setup `x`.
    #[must_use]
    pub fn s_of_x(&self, x_m: f64) -> f64 {
        self.cfg.start_x_m - x_m
    }

    /// Length of the road from entry to exit, metres.
    #[must_use]
    pub fn length_m(&self) -> f64 {
        self.cfg.start_x_m - self.cfg.end_x_m
    }

    /// `s` where the parallel acceleration lane starts.
    #[must_use]
    pub fn accel_start_s(&self) -> f64 {
        self.s_of_x(self.cfg.accel_lane_start_x_m)
    }

    /// `s` where the acceleration lane ends.
    #[must_use]
    pub fn accel_end_s(&self) -> f64 {
        self.s_of_x(self.cfg.accel_lane_end_x_m)
    }

    /// Setup `y` of a lane's centre line on the straight part.
    #[must_use]
    pub fn lane_centre_y(&self, lane: u8) -> f64 {
        self.cfg.lane0_centre_y_m + f64::from(lane) * self.cfg.lane_width_m
    }

    /// Setup `y` of the centre of `lane` at road coordinate `s_m`: the ramp is slanted upstream of
    /// the acceleration lane, every other lane is straight. The ramp joins the acceleration lane
    /// through a parabolic blend over [`RAMP_BLEND_M`] (continuous heading: a kink would give the
    /// vehicles an instantaneous yaw step).
    #[must_use]
    pub fn centre_y(&self, lane: u8, s_m: f64) -> f64 {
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

    /// `dy/ds` of the lane centre at `s_m` (non-zero only on the ramp).
    #[must_use]
    pub fn centre_dy_ds(&self, lane: u8, s_m: f64) -> f64 {
        let d = self.accel_start_s() - s_m;
        if lane != self.accel_lane() || d <= 0.0 {
            0.0
        } else if d < RAMP_BLEND_M {
            -self.ramp_slope * d / RAMP_BLEND_M
        } else {
            -self.ramp_slope
        }
    }

    /// Setup `y` of the boundary between `lane` and `lane + 1` on the straight part (lane
    /// `-1`'s right boundary is lane 0's left edge).
    #[must_use]
    pub fn boundary_y(&self, lane: i32) -> f64 {
        self.cfg.lane0_centre_y_m + (f64::from(lane) + 0.5) * self.cfg.lane_width_m
    }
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
