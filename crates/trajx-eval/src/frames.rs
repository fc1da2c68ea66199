//! dGPS reference trajectories into the Setup frame (paper IV, Fig. 4).
//!
//! The chain is WGS84 (latitude, longitude, ellipsoidal height) -> ECEF -> local ENU at the
//! setup's dGPS antenna -> Setup: a rotation about the vertical by the setup's boresight heading
//! (Setup `x` along the boresight, `y` left). The Setup frame is treated as level, as the paper
//! does (its evaluation is 2-D).
//!
//! The vehicle's antenna is then moved to the track reference point, the **front centre**, with
//! the vehicle's heading: `p_front = p_antenna - R(heading) * [forward_m, left_m]`, and its
//! velocity by the rigid-body relation `v_front = v_antenna - yaw_rate x (R(heading) *
//! offset)`.
//!
//! Heading conventions: NMEA headings and courses are degrees clockwise from true north; Setup
//! headings are radians counter-clockwise from Setup `x`.
//!
//! Heights: GGA gives the altitude above mean sea level and the geoid separation; their sum is
//! the ellipsoidal height used here (a missing separation counts as 0, a missing altitude as the
//! setup's height). Over the few hundred metres of a test site a height error of tens of metres
//! moves the horizontal position by millimetres.

use serde::{Deserialize, Serialize};
use trajx_geometry::geodesy::{GeodesyError, LocalEnu, Wgs84};

use crate::gnss::{GnssEpoch, GnssLog};
use crate::reference::{ReferenceSample, ReferenceTrack, wrap_pi};

/// Failures of the frame transforms.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// The log holds no epoch with a position.
    #[error("the dGPS log has no position among its {epochs} epochs")]
    NoPositions {
        /// Epochs in the log.
        epochs: usize,
    },
    /// A geodetic conversion failed (non-finite or out-of-range coordinates).
    #[error("geodesy: {source}")]
    Geodesy {
        /// The cause.
        #[from]
        source: GeodesyError,
    },
    /// A setup pose with a non-finite or out-of-range value.
    #[error("setup pose {field} = {value} is not usable")]
    BadPose {
        /// Which field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
}

/// Where the Setup frame sits on the globe: the setup's dGPS antenna (its WGS84 position and
/// where it is mounted in the Setup frame) and the boresight heading.
///
/// The local ENU frame is anchored at the antenna; a point is in Setup at
/// `R(boresight) * enu + antenna_in_setup_m` (horizontal part).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SetupPose {
    /// Latitude of the setup's dGPS antenna, degrees (WGS84).
    pub lat_deg: f64,
    /// Longitude of the setup's dGPS antenna, degrees (WGS84).
    pub lon_deg: f64,
    /// Ellipsoidal height of the setup's dGPS antenna, metres.
    pub height_m: f64,
    /// Heading of the Setup `x` axis (the boresight), degrees clockwise from true north.
    pub boresight_heading_deg: f64,
    /// The antenna's position in the Setup frame `[x, y, z]`, metres (default: at the origin).
    #[serde(default)]
    pub antenna_in_setup_m: [f64; 3],
}

impl SetupPose {
    fn validate(&self) -> Result<(), FrameError> {
        for (field, value, ok) in [
            (
                "lat_deg",
                self.lat_deg,
                (-90.0..=90.0).contains(&self.lat_deg),
            ),
            ("lon_deg", self.lon_deg, self.lon_deg.is_finite()),
            ("height_m", self.height_m, self.height_m.is_finite()),
            (
                "boresight_heading_deg",
                self.boresight_heading_deg,
                self.boresight_heading_deg.is_finite(),
            ),
        ] {
            if !ok {
                return Err(FrameError::BadPose { field, value });
            }
        }
        Ok(())
    }

    /// Yaw of Setup `x` in ENU, radians counter-clockwise from east.
    fn yaw_enu_rad(&self) -> f64 {
        (90.0 - self.boresight_heading_deg).to_radians()
    }

    /// A Setup-frame heading (radians, CCW from `x`) from a compass heading (degrees, CW from
    /// north).
    #[must_use]
    pub fn setup_heading_rad(&self, compass_deg: f64) -> f64 {
        wrap_pi((90.0 - compass_deg).to_radians() - self.yaw_enu_rad())
    }

    /// The compass heading (degrees, CW from north, in `[0, 360)`) of a Setup-frame heading.
    #[must_use]
    pub fn compass_heading_deg(&self, setup_rad: f64) -> f64 {
        (90.0 - (setup_rad + self.yaw_enu_rad()).to_degrees()).rem_euclid(360.0)
    }

    /// A horizontal ENU vector `[e, n]` in Setup axes.
    #[must_use]
    pub fn setup_from_enu_vector(&self, en: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_enu_rad().sin_cos();
        [en[0] * c + en[1] * s, -en[0] * s + en[1] * c]
    }

    /// A Setup vector `[x, y]` in ENU axes `[e, n]`.
    #[must_use]
    pub fn enu_from_setup_vector(&self, xy: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_enu_rad().sin_cos();
        [xy[0] * c - xy[1] * s, xy[0] * s + xy[1] * c]
    }

    /// The local ENU frame at the Setup origin.
    ///
    /// # Errors
    /// [`FrameError::BadPose`] / [`FrameError::Geodesy`] for an unusable pose.
    pub fn local_enu(&self) -> Result<LocalEnu, FrameError> {
        self.validate()?;
        Ok(LocalEnu::new(Wgs84::new(
            self.lat_deg,
            self.lon_deg,
            self.height_m,
        )?))
    }

    /// A WGS84 point in the Setup frame `[x, y]`, metres (with the ENU frame of
    /// [`SetupPose::local_enu`]).
    #[must_use]
    pub fn setup_from_wgs84_in(&self, enu: &LocalEnu, p: &Wgs84) -> [f64; 2] {
        let e = enu.enu_from_wgs84(p);
        let v = self.setup_from_enu_vector([e[0], e[1]]);
        [
            v[0] + self.antenna_in_setup_m[0],
            v[1] + self.antenna_in_setup_m[1],
        ]
    }

    /// A WGS84 point in the Setup frame `[x, y]`, metres.
    ///
    /// # Errors
    /// [`FrameError`] for an unusable pose or point.
    pub fn setup_from_wgs84(
        &self,
        lat_deg: f64,
        lon_deg: f64,
        height_m: f64,
    ) -> Result<[f64; 2], FrameError> {
        let enu = self.local_enu()?;
        Ok(self.setup_from_wgs84_in(&enu, &Wgs84::new(lat_deg, lon_deg, height_m)?))
    }

    /// The WGS84 position of a Setup point at `up_m` above the Setup plane (the inverse of
    /// [`SetupPose::setup_from_wgs84`]; used by simulators and tests).
    ///
    /// # Errors
    /// [`FrameError`] for an unusable pose.
    pub fn wgs84_from_setup(&self, xy: [f64; 2], up_m: f64) -> Result<Wgs84, FrameError> {
        let a = self.antenna_in_setup_m;
        let en = self.enu_from_setup_vector([xy[0] - a[0], xy[1] - a[1]]);
        Ok(self
            .local_enu()?
            .wgs84_from_enu([en[0], en[1], up_m - a[2]])?)
    }
}

/// Where the dGPS antenna sits on the test vehicle, relative to the track reference point (the
/// front centre), in vehicle axes (`forward` along the heading, `left` to its left), metres.
/// A roof antenna 2 m behind the front bumper on the centre line is `forward_m = -2, left_m = 0`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct AntennaOffset {
    /// Forward offset from the front centre, metres (negative: behind it).
    pub forward_m: f64,
    /// Leftward offset from the front centre, metres.
    pub left_m: f64,
}

/// Rotates a vehicle-frame vector by a Setup heading.
fn rotate(v: [f64; 2], yaw_rad: f64) -> [f64; 2] {
    let (s, c) = yaw_rad.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// Heading (compass degrees) at time `t` from the heading-carrying epochs, interpolated on the
/// shorter arc when `t` lies between two of them no more than 1 s apart.
fn heading_at(heads: &[(trajx_core::Timestamp, f64)], t: trajx_core::Timestamp) -> Option<f64> {
    let i = heads.partition_point(|h| h.0 < t);
    if let Some(h) = heads.get(i).filter(|h| h.0 == t) {
        return Some(h.1);
    }
    let (a, b) = (heads.get(i.checked_sub(1)?)?, heads.get(i)?);
    let span = b.0.secs_since(a.0);
    if span <= 0.0 || span > 1.0 {
        return None;
    }
    let w = t.secs_since(a.0) / span;
    let d = (b.1 - a.1 + 540.0).rem_euclid(360.0) - 180.0;
    Some(a.1 + w * d)
}

/// Builds the front-centre reference in the Setup frame from a decoded dGPS log.
///
/// Per position epoch: the antenna position in Setup; the heading from HDT / PASHR (that epoch's,
/// else interpolated from neighbouring heading epochs), else from the course over ground, else
/// from the direction of motion; the antenna velocity from speed and course (RMC / VTG), else
/// from central differences of the positions; the yaw rate from central differences of the
/// heading. Then the antenna offset is moved to the front centre (module docs).
///
/// # Errors
/// [`FrameError::BadPose`] for an unusable pose, [`FrameError::NoPositions`] for a log without
/// positions.
pub fn reference_from_gnss(
    log: &GnssLog,
    pose: &SetupPose,
    antenna: &AntennaOffset,
) -> Result<ReferenceTrack, FrameError> {
    let enu = pose.local_enu()?;
    let epochs: Vec<&GnssEpoch> = log.positions().collect();
    if epochs.is_empty() {
        return Err(FrameError::NoPositions {
            epochs: log.epochs.len(),
        });
    }
    let heads: Vec<(trajx_core::Timestamp, f64)> = log
        .epochs
        .iter()
        .filter_map(|e| e.heading_deg.map(|h| (e.t, h)))
        .collect();
    let mut pos: Vec<[f64; 2]> = Vec::with_capacity(epochs.len());
    for e in &epochs {
        let h = match (e.alt_msl_m, e.geoid_sep_m) {
            (Some(a), Some(s)) => a + s,
            (Some(a), None) => a,
            _ => pose.height_m,
        };
        let p = Wgs84::new(
            e.lat_deg.unwrap_or(f64::NAN),
            e.lon_deg.unwrap_or(f64::NAN),
            h,
        )?;
        pos.push(pose.setup_from_wgs84_in(&enu, &p));
    }
    let n = epochs.len();
    let diff_vel = |k: usize| -> [f64; 2] {
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        let dt = epochs[b].t.secs_since(epochs[a].t);
        if dt > 0.0 {
            [(pos[b][0] - pos[a][0]) / dt, (pos[b][1] - pos[a][1]) / dt]
        } else {
            [0.0, 0.0]
        }
    };
    // Antenna velocity and heading per epoch.
    let mut vel = Vec::with_capacity(n);
    let mut yaw: Vec<f64> = Vec::with_capacity(n);
    for (k, e) in epochs.iter().enumerate() {
        let heading_deg = e.heading_deg.or_else(|| heading_at(&heads, e.t));
        let v = match (e.speed_mps, e.course_deg.or(heading_deg)) {
            (Some(s), Some(c)) => {
                let c = c.to_radians();
                pose.setup_from_enu_vector([s * c.sin(), s * c.cos()])
            }
            _ => diff_vel(k),
        };
        let y = if let Some(h) = heading_deg {
            pose.setup_heading_rad(h)
        } else if let Some(c) = e.course_deg.filter(|_| e.speed_mps.unwrap_or(1.0) > 0.5) {
            pose.setup_heading_rad(c)
        } else if v[0].hypot(v[1]) > 0.5 {
            v[1].atan2(v[0])
        } else {
            yaw.last().copied().unwrap_or(0.0)
        };
        vel.push(v);
        yaw.push(y);
    }
    // Unwrapped heading for the yaw rate.
    let mut unwrapped = yaw.clone();
    for k in 1..n {
        unwrapped[k] = unwrapped[k - 1] + wrap_pi(yaw[k] - yaw[k - 1]);
    }
    let off = [antenna.forward_m, antenna.left_m];
    let samples = (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            let dt = epochs[b].t.secs_since(epochs[a].t);
            let rate = if dt > 0.0 {
                (unwrapped[b] - unwrapped[a]) / dt
            } else {
                0.0
            };
            let r = rotate(off, yaw[k]);
            ReferenceSample {
                t: epochs[k].t,
                position_m: [pos[k][0] - r[0], pos[k][1] - r[1]],
                // v_front = v_ant - omega x r, omega x r = rate * [-r_y, r_x]
                velocity_mps: [vel[k][0] + rate * r[1], vel[k][1] - rate * r[0]],
                heading_rad: yaw[k],
            }
        })
        .collect();
    Ok(ReferenceTrack::new(samples))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_degree_of_latitude_is_about_111_km() {
        let pose = SetupPose {
            lat_deg: 45.0,
            lon_deg: 7.0,
            height_m: 0.0,
            boresight_heading_deg: 0.0,
            antenna_in_setup_m: [0.0; 3],
        };
        let d = pose.setup_from_wgs84(46.0, 7.0, 0.0).unwrap();
        assert!((d[0] - 111_141.0).abs() < 100.0, "{d:?}");
        assert!(matches!(
            SetupPose {
                lat_deg: 95.0,
                ..pose
            }
            .local_enu(),
            Err(FrameError::BadPose {
                field: "lat_deg",
                ..
            })
        ));
    }

    #[test]
    fn heading_falls_back_to_course_then_to_motion() {
        let pose = SetupPose {
            lat_deg: 48.0,
            lon_deg: 11.0,
            height_m: 500.0,
            boresight_heading_deg: 90.0,
            antenna_in_setup_m: [0.0; 3],
        };
        // Driving north at 10 m/s: Setup +y (boresight east), heading +90 deg in Setup.
        let epochs = |course: bool| -> GnssLog {
            let epochs = (0..5)
                .map(|k| {
                    let p = pose.wgs84_from_setup([0.0, f64::from(k)], 0.0).unwrap();
                    GnssEpoch {
                        t: trajx_core::Timestamp::from_nanos(i64::from(k) * 100_000_000),
                        lat_deg: Some(p.lat_deg),
                        lon_deg: Some(p.lon_deg),
                        alt_msl_m: Some(p.height_m),
                        speed_mps: course.then_some(10.0),
                        course_deg: course.then_some(0.0),
                        ..GnssEpoch::default()
                    }
                })
                .collect();
            GnssLog {
                epochs,
                report: crate::gnss::NmeaReport::default(),
            }
        };
        for with_course in [true, false] {
            let r = reference_from_gnss(&epochs(with_course), &pose, &AntennaOffset::default())
                .unwrap();
            for s in &r.samples {
                assert!(
                    (s.heading_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-6,
                    "course {with_course}: {}",
                    s.heading_rad
                );
                assert!(
                    (s.velocity_mps[1] - 10.0).abs() < 1e-6,
                    "{:?}",
                    s.velocity_mps
                );
                assert!(s.velocity_mps[0].abs() < 1e-6);
            }
        }
        let empty = GnssLog::default();
        assert!(matches!(
            reference_from_gnss(&empty, &pose, &AntennaOffset::default()),
            Err(FrameError::NoPositions { epochs: 0 })
        ));
    }

    #[test]
    fn antenna_mounted_off_the_origin() {
        let pose = SetupPose {
            lat_deg: 37.0,
            lon_deg: -122.0,
            height_m: 30.0,
            boresight_heading_deg: 200.0,
            antenna_in_setup_m: [0.5, -1.5, 2.0],
        };
        // The antenna itself sits at its mount point.
        let a = pose.setup_from_wgs84(37.0, -122.0, 30.0).unwrap();
        assert!(
            (a[0] - 0.5).abs() < 1e-9 && (a[1] + 1.5).abs() < 1e-9,
            "{a:?}"
        );
        // The Setup origin on the ground is 2 m below the antenna.
        let o = pose.wgs84_from_setup([0.0, 0.0], 0.0).unwrap();
        assert!((o.height_m - 28.0).abs() < 1e-3, "{o:?}");
        let back = pose
            .setup_from_wgs84(o.lat_deg, o.lon_deg, o.height_m)
            .unwrap();
        assert!(back[0].abs() < 1e-6 && back[1].abs() < 1e-6, "{back:?}");
    }

    #[test]
    fn setup_axes_follow_the_boresight() {
        // Boresight due east: Setup x = east, y = north.
        let pose = SetupPose {
            lat_deg: 48.0,
            lon_deg: 11.0,
            height_m: 500.0,
            boresight_heading_deg: 90.0,
            antenna_in_setup_m: [0.0; 3],
        };
        let v = pose.setup_from_enu_vector([1.0, 2.0]);
        assert!((v[0] - 1.0).abs() < 1e-12 && (v[1] - 2.0).abs() < 1e-12);
        // Heading north (0 deg) is +90 deg in Setup.
        assert!((pose.setup_heading_rad(0.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((pose.compass_heading_deg(std::f64::consts::FRAC_PI_2)).abs() < 1e-9);
        let p = pose.wgs84_from_setup([100.0, -5.0], 0.0).unwrap();
        let back = pose
            .setup_from_wgs84(p.lat_deg, p.lon_deg, p.height_m)
            .unwrap();
        assert!((back[0] - 100.0).abs() < 1e-6 && (back[1] + 5.0).abs() < 1e-6);
    }
}
