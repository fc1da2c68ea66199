//! WGS84 geodesy: geodetic <-> ECEF <-> local ENU at an anchor, and geodetic <-> UTM.
//!
//! * [`Wgs84`] is latitude/longitude in degrees and ellipsoidal height in metres.
//! * [`geodetic_to_ecef`] / [`ecef_to_geodetic`]: Earth-centred, Earth-fixed Cartesian metres.
//!   The inverse iterates the latitude with the `h = p cos(lat) + z sin(lat) - a W` form, which
//!   is stable at the poles and the equator, to 1e-15 rad (sub-nanometre).
//! * [`LocalEnu`]: east-north-up metres at an anchor (the dGPS reference frame of a site).
//! * [`Utm`] and [`wgs84_to_utm`] / [`utm_to_wgs84`]: transverse Mercator with the Krueger
//!   series to sixth order in the third flattening `n` (Karney 2011, "Transverse Mercator with an
//!   accuracy of a few nanometers"); the truncation error is below 5 nm within 3900 km of the
//!   central meridian, far below the 1 mm asked for. The inverse solves the conformal latitude
//!   with Newton's method (Karney's eq. 19-21).
//!
//! Zones follow the standard 6 degree rule with the Norway (32V) and Svalbard (31X-37X)
//! exceptions; [`wgs84_to_utm_in_zone`] forces a zone (for a site that straddles a boundary, use
//! its anchor's zone for every point).

use serde::{Deserialize, Serialize};

/// WGS84 semi-major axis, metres.
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// UTM central scale factor.
pub const UTM_K0: f64 = 0.9996;
/// UTM false easting, metres.
pub const UTM_FALSE_EASTING_M: f64 = 500_000.0;
/// UTM false northing in the southern hemisphere, metres.
pub const UTM_FALSE_NORTHING_SOUTH_M: f64 = 10_000_000.0;

const E2: f64 = WGS84_F * (2.0 - WGS84_F);

/// Errors of the geodetic conversions.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeodesyError {
    /// A coordinate is NaN or infinite.
    #[error("{what} is not finite: {value}")]
    NotFinite {
        /// Which coordinate.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// A latitude outside `[-90, 90]` degrees.
    #[error("latitude {lat_deg} deg is outside [-90, 90]")]
    LatitudeOutOfRange {
        /// The latitude, degrees.
        lat_deg: f64,
    },
    /// UTM is defined between 80 S and 84 N.
    #[error("latitude {lat_deg} deg is outside the UTM range [-80, 84]")]
    OutsideUtm {
        /// The latitude, degrees.
        lat_deg: f64,
    },
    /// A UTM zone outside 1..=60.
    #[error("UTM zone {zone} is outside 1..=60")]
    BadZone {
        /// The zone.
        zone: u8,
    },
    /// A point too far from the forced zone's central meridian for the series (more than 30
    /// degrees of longitude away).
    #[error(
        "longitude {lon_deg} deg is {offset_deg:.1} deg from the central meridian of zone {zone}"
    )]
    TooFarFromZone {
        /// The longitude, degrees.
        lon_deg: f64,
        /// The zone.
        zone: u8,
        /// Distance from its central meridian, degrees.
        offset_deg: f64,
    },
    /// The iterative inverse did not converge (only for non-physical input).
    #[error("{what} did not converge after {iterations} iterations (last step {last_step:e})")]
    NoConvergence {
        /// Which solver.
        what: &'static str,
        /// Iterations done.
        iterations: usize,
        /// Size of the last update.
        last_step: f64,
    },
}

fn finite(what: &'static str, value: f64) -> Result<(), GeodesyError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(GeodesyError::NotFinite { what, value })
    }
}

/// A geodetic position on WGS84.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wgs84 {
    /// Latitude, degrees north.
    pub lat_deg: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
    /// Height above the ellipsoid, metres.
    pub height_m: f64,
}

impl Wgs84 {
    /// A position from latitude and longitude (degrees) and ellipsoidal height (metres).
    ///
    /// # Errors
    /// [`GeodesyError::NotFinite`], [`GeodesyError::LatitudeOutOfRange`].
    pub fn new(lat_deg: f64, lon_deg: f64, height_m: f64) -> Result<Self, GeodesyError> {
        finite("lat_deg", lat_deg)?;
        finite("lon_deg", lon_deg)?;
        finite("height_m", height_m)?;
        if !(-90.0..=90.0).contains(&lat_deg) {
            return Err(GeodesyError::LatitudeOutOfRange { lat_deg });
        }
        Ok(Self {
            lat_deg,
            lon_deg,
            height_m,
        })
    }
}

/// Geodetic to ECEF `[x, y, z]`, metres.
#[must_use]
pub fn geodetic_to_ecef(p: &Wgs84) -> [f64; 3] {
    let (sl, cl) = p.lat_deg.to_radians().sin_cos();
    let (so, co) = p.lon_deg.to_radians().sin_cos();
    let n = WGS84_A_M / (1.0 - E2 * sl * sl).sqrt();
    [
        (n + p.height_m) * cl * co,
        (n + p.height_m) * cl * so,
        (n * (1.0 - E2) + p.height_m) * sl,
    ]
}

/// ECEF (metres) to geodetic.
///
/// # Errors
/// [`GeodesyError::NotFinite`]; [`GeodesyError::NoConvergence`] never happens for finite input
/// but is reported rather than returning a wrong result.
pub fn ecef_to_geodetic(xyz: [f64; 3]) -> Result<Wgs84, GeodesyError> {
    let [x, y, z] = xyz;
    finite("x_m", x)?;
    finite("y_m", y)?;
    finite("z_m", z)?;
    let p = x.hypot(y);
    let lon = y.atan2(x);
    if p == 0.0 && z == 0.0 {
        return Ok(Wgs84 {
            lat_deg: 0.0,
            lon_deg: 0.0,
            height_m: -WGS84_A_M,
        });
    }
    // Start from the geocentric latitude corrected for the flattening.
    let mut lat = z.atan2(p * (1.0 - E2));
    let mut step = f64::INFINITY;
    for _ in 0..30 {
        let s = lat.sin();
        let n = WGS84_A_M / (1.0 - E2 * s * s).sqrt();
        let next = (z + E2 * n * s).atan2(p);
        step = (next - lat).abs();
        lat = next;
        if step < 1e-15 {
            break;
        }
    }
    if step > 1e-12 {
        return Err(GeodesyError::NoConvergence {
            what: "ecef_to_geodetic latitude",
            iterations: 30,
            last_step: step,
        });
    }
    let (s, c) = lat.sin_cos();
    let w = (1.0 - E2 * s * s).sqrt();
    let height = p * c + z * s - WGS84_A_M * w;
    Ok(Wgs84 {
        lat_deg: lat.to_degrees(),
        lon_deg: lon.to_degrees(),
        height_m: height,
    })
}

/// A local east-north-up frame tangent to the ellipsoid at an anchor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalEnu {
    anchor: Wgs84,
    anchor_ecef: [f64; 3],
    /// Rows: east, north, up unit vectors in ECEF.
    enu_from_ecef: [[f64; 3]; 3],
}

impl LocalEnu {
    /// The ENU frame at `anchor`.
    #[must_use]
    pub fn new(anchor: Wgs84) -> Self {
        let (sl, cl) = anchor.lat_deg.to_radians().sin_cos();
        let (so, co) = anchor.lon_deg.to_radians().sin_cos();
        Self {
            anchor,
            anchor_ecef: geodetic_to_ecef(&anchor),
            enu_from_ecef: [
                [-so, co, 0.0],
                [-sl * co, -sl * so, cl],
                [cl * co, cl * so, sl],
            ],
        }
    }

    /// The anchor.
    #[must_use]
    pub const fn anchor(&self) -> Wgs84 {
        self.anchor
    }

    /// ECEF (metres) to `[east, north, up]` metres.
    #[must_use]
    pub fn enu_from_ecef(&self, xyz: [f64; 3]) -> [f64; 3] {
        let d = [
            xyz[0] - self.anchor_ecef[0],
            xyz[1] - self.anchor_ecef[1],
            xyz[2] - self.anchor_ecef[2],
        ];
        let r = &self.enu_from_ecef;
        [0, 1, 2].map(|i| r[i][0] * d[0] + r[i][1] * d[1] + r[i][2] * d[2])
    }

    /// `[east, north, up]` metres to ECEF metres.
    #[must_use]
    pub fn ecef_from_enu(&self, enu: [f64; 3]) -> [f64; 3] {
        let r = &self.enu_from_ecef;
        [0, 1, 2]
            .map(|j| self.anchor_ecef[j] + r[0][j] * enu[0] + r[1][j] * enu[1] + r[2][j] * enu[2])
    }

    /// Geodetic to `[east, north, up]` metres.
    #[must_use]
    pub fn enu_from_wgs84(&self, p: &Wgs84) -> [f64; 3] {
        self.enu_from_ecef(geodetic_to_ecef(p))
    }

    /// `[east, north, up]` metres to geodetic.
    ///
    /// # Errors
    /// As [`ecef_to_geodetic`].
    pub fn wgs84_from_enu(&self, enu: [f64; 3]) -> Result<Wgs84, GeodesyError> {
        ecef_to_geodetic(self.ecef_from_enu(enu))
    }
}

/// Hemisphere of a UTM coordinate (selects the false northing).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Hemisphere {
    /// North: false northing 0.
    #[serde(rename = "N")]
    North,
    /// South: false northing 10 000 km.
    #[serde(rename = "S")]
    South,
}

/// A UTM coordinate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Utm {
    /// Zone, 1..=60.
    pub zone: u8,
    /// Hemisphere.
    pub hemisphere: Hemisphere,
    /// Easting including the 500 km false easting, metres.
    pub easting_m: f64,
    /// Northing including the false northing, metres.
    pub northing_m: f64,
}

/// The standard UTM zone of a position (6 degree zones with the Norway and Svalbard exceptions).
///
/// # Errors
/// [`GeodesyError::NotFinite`], [`GeodesyError::OutsideUtm`] beyond 80 S / 84 N.
pub fn utm_zone(lat_deg: f64, lon_deg: f64) -> Result<u8, GeodesyError> {
    finite("lat_deg", lat_deg)?;
    finite("lon_deg", lon_deg)?;
    if !(-80.0..=84.0).contains(&lat_deg) {
        return Err(GeodesyError::OutsideUtm { lat_deg });
    }
    let lon = (lon_deg + 180.0).rem_euclid(360.0) - 180.0;
    let mut zone = (((lon + 180.0) / 6.0).floor() as u8 % 60) + 1;
    if (56.0..64.0).contains(&lat_deg) && (3.0..12.0).contains(&lon) {
        zone = 32;
    }
    if (72.0..=84.0).contains(&lat_deg) && (0.0..42.0).contains(&lon) {
        zone = if lon < 9.0 {
            31
        } else if lon < 21.0 {
            33
        } else if lon < 33.0 {
            35
        } else {
            37
        };
    }
    Ok(zone)
}

/// Central meridian of a zone, degrees.
#[must_use]
pub fn utm_central_meridian_deg(zone: u8) -> f64 {
    f64::from(zone) * 6.0 - 183.0
}

struct Krueger {
    /// Rectifying radius times k0.
    k0_a: f64,
    alpha: [f64; 6],
    beta: [f64; 6],
    e: f64,
}

fn krueger() -> Krueger {
    let n = WGS84_F / (2.0 - WGS84_F);
    let n2 = n * n;
    let n3 = n2 * n;
    let n4 = n3 * n;
    let n5 = n4 * n;
    let n6 = n5 * n;
    let a_rect = WGS84_A_M / (1.0 + n) * (1.0 + n2 / 4.0 + n4 / 64.0 + n6 / 256.0);
    let alpha = [
        n / 2.0 - 2.0 / 3.0 * n2 + 5.0 / 16.0 * n3 + 41.0 / 180.0 * n4 - 127.0 / 288.0 * n5
            + 7891.0 / 37800.0 * n6,
        13.0 / 48.0 * n2 - 3.0 / 5.0 * n3 + 557.0 / 1440.0 * n4 + 281.0 / 630.0 * n5
            - 1_983_433.0 / 1_935_360.0 * n6,
        61.0 / 240.0 * n3 - 103.0 / 140.0 * n4
            + 15061.0 / 26880.0 * n5
            + 167_603.0 / 181_440.0 * n6,
        49561.0 / 161_280.0 * n4 - 179.0 / 168.0 * n5 + 6_601_661.0 / 7_257_600.0 * n6,
        34729.0 / 80640.0 * n5 - 3_418_889.0 / 1_995_840.0 * n6,
        212_378_941.0 / 319_334_400.0 * n6,
    ];
    let beta = [
        n / 2.0 - 2.0 / 3.0 * n2 + 37.0 / 96.0 * n3 - 1.0 / 360.0 * n4 - 81.0 / 512.0 * n5
            + 96199.0 / 604_800.0 * n6,
        1.0 / 48.0 * n2 + 1.0 / 15.0 * n3 - 437.0 / 1440.0 * n4 + 46.0 / 105.0 * n5
            - 1_118_711.0 / 3_870_720.0 * n6,
        17.0 / 480.0 * n3 - 37.0 / 840.0 * n4 - 209.0 / 4480.0 * n5 + 5569.0 / 90720.0 * n6,
        4397.0 / 161_280.0 * n4 - 11.0 / 504.0 * n5 - 830_251.0 / 7_257_600.0 * n6,
        4583.0 / 161_280.0 * n5 - 108_847.0 / 3_991_680.0 * n6,
        20_648_693.0 / 638_668_800.0 * n6,
    ];
    Krueger {
        k0_a: UTM_K0 * a_rect,
        alpha,
        beta,
        e: E2.sqrt(),
    }
}

/// `tau' = tan` of the conformal latitude, from `tau = tan(lat)` (Karney eq. 7-9).
fn tau_prime(tau: f64, e: f64) -> f64 {
    let s1 = tau.hypot(1.0);
    let sig = (e * (e * tau / s1).atanh()).sinh();
    tau * sig.hypot(1.0) - sig * s1
}

/// WGS84 to UTM in the standard zone of the point (see [`utm_zone`]).
///
/// # Errors
/// As [`utm_zone`] and [`wgs84_to_utm_in_zone`].
pub fn wgs84_to_utm(p: &Wgs84) -> Result<Utm, GeodesyError> {
    let zone = utm_zone(p.lat_deg, p.lon_deg)?;
    let hemisphere = if p.lat_deg >= 0.0 {
        Hemisphere::North
    } else {
        Hemisphere::South
    };
    wgs84_to_utm_in_zone(p, zone, hemisphere)
}

/// WGS84 to UTM in a given zone and hemisphere (the height is ignored). Points up to 30 degrees
/// of longitude from the zone's meridian are accepted (the series stays accurate there; UTM
/// proper uses 3 degrees).
///
/// # Errors
/// [`GeodesyError::NotFinite`], [`GeodesyError::BadZone`], [`GeodesyError::OutsideUtm`] beyond
/// 80 S / 84 N, [`GeodesyError::TooFarFromZone`].
pub fn wgs84_to_utm_in_zone(
    p: &Wgs84,
    zone: u8,
    hemisphere: Hemisphere,
) -> Result<Utm, GeodesyError> {
    finite("lat_deg", p.lat_deg)?;
    finite("lon_deg", p.lon_deg)?;
    if !(1..=60).contains(&zone) {
        return Err(GeodesyError::BadZone { zone });
    }
    if !(-80.0..=84.0).contains(&p.lat_deg) {
        return Err(GeodesyError::OutsideUtm { lat_deg: p.lat_deg });
    }
    let dlon_deg = (p.lon_deg - utm_central_meridian_deg(zone) + 180.0).rem_euclid(360.0) - 180.0;
    if dlon_deg.abs() > 30.0 {
        return Err(GeodesyError::TooFarFromZone {
            lon_deg: p.lon_deg,
            zone,
            offset_deg: dlon_deg,
        });
    }
    let k = krueger();
    let tau = p.lat_deg.to_radians().tan();
    let taup = tau_prime(tau, k.e);
    let (sl, cl) = dlon_deg.to_radians().sin_cos();
    let xi_p = taup.atan2(cl);
    let eta_p = (sl / taup.hypot(cl)).asinh();
    let (mut xi, mut eta) = (xi_p, eta_p);
    for (j, a) in k.alpha.iter().enumerate() {
        let m = 2.0 * f64::from(u8::try_from(j + 1).unwrap_or(1));
        xi += a * (m * xi_p).sin() * (m * eta_p).cosh();
        eta += a * (m * xi_p).cos() * (m * eta_p).sinh();
    }
    let false_northing = match hemisphere {
        Hemisphere::North => 0.0,
        Hemisphere::South => UTM_FALSE_NORTHING_SOUTH_M,
    };
    Ok(Utm {
        zone,
        hemisphere,
        easting_m: UTM_FALSE_EASTING_M + k.k0_a * eta,
        northing_m: false_northing + k.k0_a * xi,
    })
}

/// UTM to WGS84 (height 0).
///
/// # Errors
/// [`GeodesyError::NotFinite`], [`GeodesyError::BadZone`], [`GeodesyError::NoConvergence`].
pub fn utm_to_wgs84(u: &Utm) -> Result<Wgs84, GeodesyError> {
    finite("easting_m", u.easting_m)?;
    finite("northing_m", u.northing_m)?;
    if !(1..=60).contains(&u.zone) {
        return Err(GeodesyError::BadZone { zone: u.zone });
    }
    let k = krueger();
    let false_northing = match u.hemisphere {
        Hemisphere::North => 0.0,
        Hemisphere::South => UTM_FALSE_NORTHING_SOUTH_M,
    };
    let xi = (u.northing_m - false_northing) / k.k0_a;
    let eta = (u.easting_m - UTM_FALSE_EASTING_M) / k.k0_a;
    let (mut xi_p, mut eta_p) = (xi, eta);
    for (j, b) in k.beta.iter().enumerate() {
        let m = 2.0 * f64::from(u8::try_from(j + 1).unwrap_or(1));
        xi_p -= b * (m * xi).sin() * (m * eta).cosh();
        eta_p -= b * (m * xi).cos() * (m * eta).sinh();
    }
    let sh = eta_p.sinh();
    let (sx, cx) = xi_p.sin_cos();
    let taup = sx / sh.hypot(cx);
    let dlon = sh.atan2(cx);
    // Newton for tau from tau'.
    let mut tau = taup;
    let mut step = f64::INFINITY;
    let one_e2 = 1.0 - E2;
    for _ in 0..20 {
        let tp = tau_prime(tau, k.e);
        let d =
            (taup - tp) * (1.0 + one_e2 * tau * tau) / (one_e2 * tp.hypot(1.0) * tau.hypot(1.0));
        tau += d;
        step = d.abs();
        if step <= 1e-14 * tau.abs().max(1.0) {
            break;
        }
    }
    if !(step <= 1e-10 * tau.abs().max(1.0)) {
        return Err(GeodesyError::NoConvergence {
            what: "utm_to_wgs84 latitude",
            iterations: 20,
            last_step: step,
        });
    }
    let lon = utm_central_meridian_deg(u.zone) + dlon.to_degrees();
    Ok(Wgs84 {
        lat_deg: tau.atan().to_degrees(),
        lon_deg: (lon + 180.0).rem_euclid(360.0) - 180.0,
        height_m: 0.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Horizontal distance between two geodetic points, metres (via ENU at the first).
    fn dist_m(a: &Wgs84, b: &Wgs84) -> f64 {
        let enu = LocalEnu::new(*a).enu_from_wgs84(b);
        enu[0].hypot(enu[1]).hypot(enu[2])
    }

    #[test]
    fn ecef_known_values() {
        // On the equator at the prime meridian: x = a.
        let p = geodetic_to_ecef(&Wgs84::new(0.0, 0.0, 0.0).unwrap());
        assert!((p[0] - WGS84_A_M).abs() < 1e-9 && p[1].abs() < 1e-9 && p[2].abs() < 1e-9);
        // North pole: z = b.
        let b = WGS84_A_M * (1.0 - WGS84_F);
        let p = geodetic_to_ecef(&Wgs84::new(90.0, 0.0, 0.0).unwrap());
        assert!((p[2] - b).abs() < 1e-9);
        let back = ecef_to_geodetic(p).unwrap();
        assert!((back.lat_deg - 90.0).abs() < 1e-12 && back.height_m.abs() < 1e-6);
    }

    #[test]
    fn utm_known_zone_and_errors() {
        assert_eq!(utm_zone(50.0, 9.0).unwrap(), 32);
        assert_eq!(utm_zone(60.0, 5.0).unwrap(), 32); // Norway exception
        assert_eq!(utm_zone(78.0, 15.0).unwrap(), 33); // Svalbard
        assert_eq!(utm_zone(0.0, -180.0).unwrap(), 1);
        assert_eq!(utm_zone(0.0, 179.9).unwrap(), 60);
        assert!(matches!(
            utm_zone(85.0, 0.0),
            Err(GeodesyError::OutsideUtm { .. })
        ));
        assert!(matches!(
            Wgs84::new(f64::NAN, 0.0, 0.0),
            Err(GeodesyError::NotFinite { .. })
        ));
        let p = Wgs84::new(50.0, 9.0, 0.0).unwrap();
        assert!(matches!(
            wgs84_to_utm_in_zone(&p, 0, Hemisphere::North),
            Err(GeodesyError::BadZone { zone: 0 })
        ));
        assert!(matches!(
            wgs84_to_utm_in_zone(&p, 50, Hemisphere::North),
            Err(GeodesyError::TooFarFromZone { .. })
        ));
        // On the central meridian, the easting is the false easting.
        let u = wgs84_to_utm(&Wgs84::new(45.0, 9.0, 0.0).unwrap()).unwrap();
        assert!((u.easting_m - 500_000.0).abs() < 1e-9);
        // Equator, southern hemisphere: northing is the false northing.
        let u = wgs84_to_utm_in_zone(&Wgs84::new(0.0, 9.0, 0.0).unwrap(), 32, Hemisphere::South)
            .unwrap();
        assert!((u.northing_m - 10_000_000.0).abs() < 1e-9);
    }

    #[test]
    fn enu_axes() {
        let anchor = Wgs84::new(48.0, 11.0, 500.0).unwrap();
        let enu = LocalEnu::new(anchor);
        let north = Wgs84::new(48.001, 11.0, 500.0).unwrap();
        let e = enu.enu_from_wgs84(&north);
        assert!(e[0].abs() < 1e-6 && e[1] > 110.0 && e[1] < 112.0, "{e:?}");
        let east = Wgs84::new(48.0, 11.001, 500.0).unwrap();
        let e = enu.enu_from_wgs84(&east);
        assert!(e[1].abs() < 1e-3 && e[0] > 74.0 && e[0] < 75.0, "{e:?}");
        let up = enu.enu_from_wgs84(&Wgs84::new(48.0, 11.0, 510.0).unwrap());
        assert!((up[2] - 10.0).abs() < 1e-9);
    }

    proptest! {
        #[test]
        fn ecef_round_trip_below_a_micrometre(lat in -90.0..90.0f64, lon in -180.0..180.0f64, h in -500.0..10_000.0f64) {
            let p = Wgs84::new(lat, lon, h).unwrap();
            let back = ecef_to_geodetic(geodetic_to_ecef(&p)).unwrap();
            let d = geodetic_to_ecef(&back);
            let o = geodetic_to_ecef(&p);
            let err = ((d[0]-o[0]).powi(2) + (d[1]-o[1]).powi(2) + (d[2]-o[2]).powi(2)).sqrt();
            prop_assert!(err < 1e-6, "round trip error {err} m");
            prop_assert!((back.height_m - h).abs() < 1e-6);
        }

        #[test]
        fn enu_round_trip_below_a_micrometre(lat in -85.0..85.0f64, lon in -180.0..180.0f64, e in -5e3..5e3f64, n in -5e3..5e3f64, u in -100.0..100.0f64) {
            let frame = LocalEnu::new(Wgs84::new(lat, lon, 100.0).unwrap());
            let g = frame.wgs84_from_enu([e, n, u]).unwrap();
            let back = frame.enu_from_wgs84(&g);
            prop_assert!((back[0]-e).abs() < 1e-6 && (back[1]-n).abs() < 1e-6 && (back[2]-u).abs() < 1e-6, "{back:?}");
        }

        #[test]
        fn utm_round_trip_below_a_millimetre(lat in -80.0..84.0f64, lon in -180.0..180.0f64) {
            let p = Wgs84::new(lat, lon, 0.0).unwrap();
            let u = wgs84_to_utm(&p).unwrap();
            let back = utm_to_wgs84(&u).unwrap();
            let d = dist_m(&p, &back);
            prop_assert!(d < 1e-6, "round trip {d} m at {lat}, {lon}");
            // And the other way: UTM -> WGS84 -> UTM.
            let u2 = wgs84_to_utm_in_zone(&back, u.zone, u.hemisphere).unwrap();
            prop_assert!((u2.easting_m - u.easting_m).abs() < 1e-6 && (u2.northing_m - u.northing_m).abs() < 1e-6);
        }
    }
}
