//! dGPS of the test vehicle and of the sensor setup: WGS84 fixes, NMEA and CSV output.
//!
//! - The Setup frame is anchored at a WGS84 point (`origin_*`) with its `x` axis at
//!   `setup_azimuth_deg` clockwise from true north, and `z` along the ellipsoid normal, so
//!   `east = x sin(az) - y cos(az)`, `north = x cos(az) + y sin(az)` in the local ENU tangent
//!   plane, which trajx-geometry's geodesy maps exactly to ECEF and geodetic coordinates. Over a few hundred metres the tangent plane
//!   departs from the ellipsoid by millimetres; the evaluation must use the same anchor (it is
//!   exported in the site description).
//! - The vehicle's receiver reports its antenna, which sits at `antenna_offset_m` from the front
//!   centre in the vehicle frame; the front centre is what the pipeline tracks.
//! - Position errors are first-order Gauss-Markov per axis (east, north, up) with correlation
//!   time `error_correlation_secs` and stationary standard deviations from the configuration
//!   (horizontal from its 2DRMS figure): DGPS
//!   errors wander slowly rather than jitter at 100 Hz. Heading and speed carry white noise.
//! - The vehicle's clock runs `clock_offset_secs + clock_drift * t` ahead of the setup's (NTP);
//!   fixes are stamped with the vehicle's clock, as a logger in the car would stamp them.

use std::fmt::Write as _;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use trajx_core::Timestamp;

use trajx_geometry::geodesy::{LocalEnu, Wgs84};

use crate::{DgpsConfig, SimError};

/// Maps between the Setup frame and WGS84 through the site's anchor (trajx-geometry's
/// [`LocalEnu`] and ECEF conversions).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SiteGeo {
    /// The Setup origin.
    pub origin: Wgs84,
    /// Azimuth of Setup `x`, degrees clockwise from true north.
    pub setup_azimuth_deg: f64,
}

fn geo_err(e: impl std::fmt::Display) -> SimError {
    SimError::Geodesy {
        detail: e.to_string(),
    }
}

impl SiteGeo {
    /// From the dGPS configuration.
    ///
    /// # Errors
    /// [`SimError::Geodesy`] for an invalid origin.
    pub fn from_config(cfg: &DgpsConfig) -> Result<Self, SimError> {
        Ok(Self {
            origin: Wgs84::new(cfg.origin_lat_deg, cfg.origin_lon_deg, cfg.origin_height_m)
                .map_err(geo_err)?,
            setup_azimuth_deg: cfg.setup_azimuth_deg,
        })
    }

    fn enu(&self) -> LocalEnu {
        LocalEnu::new(self.origin)
    }

    /// Setup `[x, y, z]` to local ENU `[e, n, u]` at the origin.
    #[must_use]
    pub fn enu_from_setup(&self, p: [f64; 3]) -> [f64; 3] {
        let (s, c) = self.setup_azimuth_deg.to_radians().sin_cos();
        [p[0] * s - p[1] * c, p[0] * c + p[1] * s, p[2]]
    }

    /// Local ENU to Setup.
    #[must_use]
    pub fn setup_from_enu(&self, enu: [f64; 3]) -> [f64; 3] {
        let (s, c) = self.setup_azimuth_deg.to_radians().sin_cos();
        [enu[0] * s + enu[1] * c, -enu[0] * c + enu[1] * s, enu[2]]
    }

    /// Local ENU to geodetic.
    ///
    /// # Errors
    /// [`SimError::Geodesy`] for non-finite input.
    pub fn geodetic_from_enu(&self, enu: [f64; 3]) -> Result<Wgs84, SimError> {
        self.enu().wgs84_from_enu(enu).map_err(geo_err)
    }

    /// Geodetic to local ENU.
    #[must_use]
    pub fn enu_from_geodetic(&self, g: &Wgs84) -> [f64; 3] {
        self.enu().enu_from_wgs84(g)
    }

    /// Setup point to geodetic.
    ///
    /// # Errors
    /// As [`SiteGeo::geodetic_from_enu`].
    pub fn geodetic_from_setup(&self, p: [f64; 3]) -> Result<Wgs84, SimError> {
        self.geodetic_from_enu(self.enu_from_setup(p))
    }

    /// Geodetic to Setup.
    #[must_use]
    pub fn setup_from_geodetic(&self, g: &Wgs84) -> [f64; 3] {
        self.setup_from_enu(self.enu_from_geodetic(g))
    }

    /// A Setup heading (counter-clockwise from `x`, radians) as a course over ground, degrees
    /// clockwise from true north in `[0, 360)`.
    #[must_use]
    pub fn course_deg_from_setup_heading(&self, heading_rad: f64) -> f64 {
        (self.setup_azimuth_deg - heading_rad.to_degrees()).rem_euclid(360.0)
    }
}

/// One fix of a dGPS receiver.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DgpsFix {
    /// Time stamp by the receiver's (vehicle's) clock.
    pub t: Timestamp,
    /// True time (the setup's clock) of the fix, for analysis.
    pub t_true: Timestamp,
    /// Test-vehicle run index.
    pub run: usize,
    /// Measured antenna position.
    pub position: Wgs84,
    /// Course / heading, degrees clockwise from true north.
    pub heading_deg: f64,
    /// Speed over ground, m/s.
    pub speed_mps: f64,
}

/// The setup's own dGPS pose (surveyed, averaged), from which the evaluation computes the Setup
/// frame as the paper did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SetupDgpsPose {
    /// Measured antenna position.
    pub antenna: Wgs84,
    /// Where the antenna is in the Setup frame `[x, y, z]`, metres.
    pub antenna_in_setup_m: [f64; 3],
    /// Measured azimuth of Setup `x`, degrees clockwise from true north.
    pub setup_azimuth_deg: f64,
}

/// Simulates the test vehicle's receiver.
#[derive(Debug, Clone)]
pub struct DgpsModel {
    cfg: DgpsConfig,
    geo: SiteGeo,
    err: [f64; 3],
    initialised: bool,
    last_t: f64,
}

impl DgpsModel {
    /// A receiver for the configuration.
    ///
    /// # Errors
    /// As [`SiteGeo::from_config`].
    pub fn new(cfg: &DgpsConfig) -> Result<Self, SimError> {
        Ok(Self {
            cfg: cfg.clone(),
            geo: SiteGeo::from_config(cfg)?,
            err: [0.0; 3],
            initialised: false,
            last_t: 0.0,
        })
    }

    /// The anchor.
    #[must_use]
    pub fn geo(&self) -> &SiteGeo {
        &self.geo
    }

    #[expect(
        clippy::too_many_arguments,
        reason = "the true state of one antenna at one time, each a named value"
    )]
    /// A fix at true time `t_true` (seconds since the simulation start `t0`) of an antenna at
    /// Setup position `antenna_setup_m` moving with Setup `heading_rad` and speed.
    ///
    /// # Errors
    /// [`SimError::Geodesy`] for non-finite positions.
    pub fn fix(
        &mut self,
        t0: Timestamp,
        t_secs: f64,
        run: usize,
        antenna_setup_m: [f64; 3],
        heading_rad: f64,
        speed_mps: f64,
        rng: &mut ChaCha8Rng,
    ) -> Result<DgpsFix, SimError> {
        let c = &self.cfg;
        let h = c.horizontal_2drms_m / (2.0 * std::f64::consts::SQRT_2);
        let sig = [h, h, c.vertical_sigma_m];
        let tau = c.error_correlation_secs.max(1e-6);
        let dt = (t_secs - self.last_t).max(0.0);
        let phi = (-dt / tau).exp();
        for (e, s) in self.err.iter_mut().zip(sig) {
            let n: f64 = rng.sample(StandardNormal);
            *e = if self.initialised {
                phi * *e + s * (1.0 - phi * phi).sqrt() * n
            } else {
                s * n
            };
        }
        self.initialised = true;
        self.last_t = t_secs;
        let enu = self.geo.enu_from_setup(antenna_setup_m);
        let noisy = [
            enu[0] + self.err[0],
            enu[1] + self.err[1],
            enu[2] + self.err[2],
        ];
        let hn: f64 = rng.sample(StandardNormal);
        let vn: f64 = rng.sample(StandardNormal);
        let t_true = t0.add_secs(t_secs);
        Ok(DgpsFix {
            t: t_true.add_secs(c.clock_offset_secs + c.clock_drift * t_secs),
            t_true,
            run,
            position: self.geo.geodetic_from_enu(noisy)?,
            heading_deg: (self.geo.course_deg_from_setup_heading(heading_rad)
                + c.heading_sigma_deg * hn)
                .rem_euclid(360.0),
            speed_mps: (speed_mps + c.speed_sigma_mps * vn).max(0.0),
        })
    }

    /// The setup's surveyed pose (with survey noise).
    ///
    /// # Errors
    /// [`SimError::Geodesy`] for non-finite positions.
    pub fn setup_pose(&self, rng: &mut ChaCha8Rng) -> Result<SetupDgpsPose, SimError> {
        let c = &self.cfg;
        let a = c.setup_antenna_m;
        let mut enu = self.geo.enu_from_setup(a);
        for e in &mut enu {
            let n: f64 = rng.sample(StandardNormal);
            *e += c.setup_position_sigma_m * n;
        }
        let n: f64 = rng.sample(StandardNormal);
        Ok(SetupDgpsPose {
            antenna: self.geo.geodetic_from_enu(enu)?,
            antenna_in_setup_m: a,
            setup_azimuth_deg: c.setup_azimuth_deg + c.setup_heading_sigma_deg * n,
        })
    }
}

/// The NMEA 0183 checksum (XOR of the bytes between `$` and `*`).
#[must_use]
pub fn nmea_checksum(body: &str) -> u8 {
    body.bytes().fold(0u8, |a, b| a ^ b)
}

fn sentence(body: &str) -> String {
    format!("${body}*{:02X}\r\n", nmea_checksum(body))
}

/// Civil date `(year, month, day)` and seconds of day from a Unix time in nanoseconds (UTC).
#[must_use]
pub fn civil_from_unix(t: Timestamp) -> (i64, u32, u32, f64) {
    let ns = t.as_nanos();
    let days = ns.div_euclid(86_400_000_000_000);
    let sod = ns.rem_euclid(86_400_000_000_000) as f64 * 1e-9;
    let (y, m, d) = trajx_core::civil::civil_from_days(days);
    (y, m, d, sod)
}

fn hhmmss(sod: f64) -> String {
    // centisecond resolution, as high-rate receivers send
    let cs = (sod * 100.0).round() as u64;
    let (h, rem) = (cs / 360_000, cs % 360_000);
    let (m, rem) = (rem / 6000, rem % 6000);
    format!("{h:02}{m:02}{:02}.{:02}", rem / 100, rem % 100)
}

fn lat_field(lat: f64) -> String {
    let a = lat.abs();
    let d = a.trunc();
    format!(
        "{:02}{:010.7},{}",
        d,
        (a - d) * 60.0,
        if lat >= 0.0 { 'N' } else { 'S' }
    )
}

fn lon_field(lon: f64) -> String {
    let a = lon.abs();
    let d = a.trunc();
    format!(
        "{:03}{:010.7},{}",
        d,
        (a - d) * 60.0,
        if lon >= 0.0 { 'E' } else { 'W' }
    )
}

/// The four NMEA sentences (GGA, RMC, HDT, VTG) of a fix, CRLF-terminated. `geoid_sep_m` is the
/// geoid separation reported in GGA (the altitude field is `height - geoid_sep`).
#[must_use]
pub fn nmea_sentences(fix: &DgpsFix, geoid_sep_m: f64) -> String {
    let (y, mo, d, sod) = civil_from_unix(fix.t);
    let time = hhmmss(sod);
    let lat = lat_field(fix.position.lat_deg);
    let lon = lon_field(fix.position.lon_deg);
    let knots = fix.speed_mps * 3600.0 / 1852.0;
    let kmh = fix.speed_mps * 3.6;
    let mut out = String::new();
    out.push_str(&sentence(&format!(
        "GPGGA,{time},{lat},{lon},2,12,0.8,{:.3},M,{:.3},M,1.0,0001",
        fix.position.height_m - geoid_sep_m,
        geoid_sep_m
    )));
    out.push_str(&sentence(&format!(
        "GPRMC,{time},A,{lat},{lon},{knots:.3},{:.2},{d:02}{mo:02}{:02},,,D",
        fix.heading_deg,
        y.rem_euclid(100)
    )));
    out.push_str(&sentence(&format!("GPHDT,{:.2},T", fix.heading_deg)));
    out.push_str(&sentence(&format!(
        "GPVTG,{:.2},T,,M,{knots:.3},N,{kmh:.3},K,D",
        fix.heading_deg
    )));
    out
}

/// CSV header of [`dgps_csv_row`].
pub const DGPS_CSV_HEADER: &str =
    "run,t_ns,t_true_ns,lat_deg,lon_deg,height_m,heading_deg,speed_mps\n";

/// One CSV row of a fix.
#[must_use]
pub fn dgps_csv_row(fix: &DgpsFix) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{},{},{},{:.9},{:.9},{:.4},{:.4},{:.4}",
        fix.run,
        fix.t.as_nanos(),
        fix.t_true.as_nanos(),
        fix.position.lat_deg,
        fix.position.lon_deg,
        fix.position.height_m,
        fix.heading_deg,
        fix.speed_mps
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn setup_geodetic_round_trip() {
        let geo = SiteGeo::from_config(&DgpsConfig::default()).unwrap();
        for p in [[0.0, 0.0, 0.0], [135.0, 5.5, 1.4], [-50.0, -3.0, 0.0]] {
            let g = geo.geodetic_from_setup(p).unwrap();
            let back = geo.setup_from_enu(geo.enu_from_geodetic(&g));
            for k in 0..3 {
                assert!((back[k] - p[k]).abs() < 1e-6, "{p:?} {back:?}");
            }
        }
    }

    #[test]
    fn civil_dates() {
        // 2026-06-15 21:00:00 UTC
        let (y, m, d, sod) = civil_from_unix(Timestamp::from_nanos(1_781_557_200_000_000_000));
        assert_eq!((y, m, d), (2026, 6, 15));
        assert!((sod - 75_600.0).abs() < 1e-6);
        let (y, m, d, _) = civil_from_unix(Timestamp::from_nanos(951_782_400_000_000_000));
        assert_eq!((y, m, d), (2000, 2, 29));
    }
}
