//! The Map frame on the earth: the header's `geoReference` (a PROJ string) and `<offset>`,
//! converted with the geodesy of `trajx-geometry` (WGS84, Krüger 6th-order transverse Mercator).
//!
//! Supported PROJ strings:
//! - `+proj=utm +zone=N [+south]`: as PROJ does, the zone fixes the central meridian, scale
//!   0.9996 and false easting / northing; `+lon_0`, `+lat_0`, `+k_0`, `+x_0`, `+y_0` in the same
//!   string are ignored (e6mini.xodr carries such leftovers).
//! - `+proj=tmerc +lat_0 +lon_0 [+k | +k_0] [+x_0] [+y_0]`: a general transverse Mercator, worked
//!   through the UTM series by shifting the longitude to a zone's meridian and rescaling.
//! - No `+proj` but `+lat_0` and `+lon_0` (VectorZero RoadRunner 2019 exports such as
//!   Town04.xodr): read as `+proj=tmerc` with `k = 1`, `x_0 = y_0 = 0`. This is our choice; CARLA
//!   turns the same string into GNSS values with its own spherical Mercator, which differs from
//!   this by up to a few metres at a kilometre from the origin.
//!
//! The ellipsoid must be WGS84 (`+ellps=WGS84`, `+datum=WGS84`) or GRS80 (`+ellps=GRS80`, PROJ's
//! default when none is named); GRS80 is computed as WGS84 (their semi-minor axes differ by
//! 0.1 mm). Others are refused. Heights are not converted (z is left to the caller).
//!
//! The header `<offset x y z hdg>` takes a map point to projected coordinates by rotating it by
//! `hdg` and then adding `(x, y)` (ASAM OpenDRIVE 1.6; the same convention as OSI's
//! `proj_frame_offset`).

use trajx_geometry::Pose2;
use trajx_geometry::geodesy::{
    GeodesyError, Hemisphere, LocalEnu, Utm, Wgs84, utm_central_meridian_deg, utm_to_wgs84,
    wgs84_to_utm_in_zone,
};

use crate::error::MapError;
use crate::model::{Header, HeaderOffset};

/// UTM's scale on the central meridian.
const UTM_K0: f64 = 0.9996;
/// UTM's false easting, metres.
const UTM_FALSE_EASTING_M: f64 = 500_000.0;
/// The UTM zone whose series carries a general transverse Mercator.
const CARRIER_ZONE: u8 = 31;

/// A map projection read from a `geoReference`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// Universal Transverse Mercator.
    Utm {
        /// Zone, 1..=60.
        zone: u8,
        /// Southern hemisphere (false northing 10 000 km).
        south: bool,
    },
    /// A transverse Mercator with its own origin and scale.
    TransverseMercator {
        /// Latitude of origin, degrees.
        lat_0_deg: f64,
        /// Central meridian, degrees.
        lon_0_deg: f64,
        /// Scale on the central meridian.
        k_0: f64,
        /// False easting, metres.
        x_0_m: f64,
        /// False northing, metres.
        y_0_m: f64,
    },
}

/// The geo-reference of a map: projection and header offset.
#[derive(Debug, Clone, PartialEq)]
pub struct GeoReference {
    /// The PROJ string as written.
    pub proj: String,
    /// What it means.
    pub projection: Projection,
    /// The header offset (zero when absent).
    pub offset: HeaderOffset,
}

fn geo_err(proj: &str, detail: impl Into<String>) -> MapError {
    MapError::GeoReference {
        proj: proj.to_owned(),
        detail: detail.into(),
    }
}

fn geodesy(source: GeodesyError) -> MapError {
    MapError::Geodesy { source }
}

impl GeoReference {
    /// The geo-reference of a parsed header.
    ///
    /// # Errors
    /// [`MapError::GeoReference`] when the header has none or it is not supported.
    pub fn from_header(h: &Header) -> Result<Self, MapError> {
        let proj = h
            .geo_reference
            .as_deref()
            .ok_or_else(|| geo_err("", "the header has no geoReference"))?;
        Self::parse(proj, h.offset.unwrap_or_default())
    }

    /// Reads a PROJ string (see the module docs for what is supported).
    ///
    /// # Errors
    /// [`MapError::GeoReference`] naming what is missing or unsupported.
    pub fn parse(proj: &str, offset: HeaderOffset) -> Result<Self, MapError> {
        let mut kv: Vec<(&str, Option<&str>)> = Vec::new();
        for tok in proj.split_whitespace() {
            let Some(tok) = tok.strip_prefix('+') else {
                return Err(geo_err(
                    proj,
                    format!("token {tok:?} does not start with '+'"),
                ));
            };
            match tok.split_once('=') {
                Some((k, v)) => kv.push((k, Some(v))),
                None => kv.push((tok, None)),
            }
        }
        let get = |k: &str| kv.iter().find(|(key, _)| *key == k).and_then(|(_, v)| *v);
        let has = |k: &str| kv.iter().any(|(key, _)| *key == k);
        let num = |k: &str| -> Result<Option<f64>, MapError> {
            match get(k) {
                None => Ok(None),
                Some(v) => v
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .map(Some)
                    .ok_or_else(|| geo_err(proj, format!("+{k}={v} is not a number"))),
            }
        };
        let ellps_ok = match (get("ellps"), get("datum")) {
            (Some(e), _) => matches!(e, "WGS84" | "GRS80"),
            (None, Some(d)) => d == "WGS84",
            (None, None) => true,
        };
        if !ellps_ok {
            return Err(geo_err(
                proj,
                "only the WGS84 / GRS80 ellipsoid is supported",
            ));
        }
        let projection = match get("proj") {
            Some("utm") => {
                let zone = get("zone")
                    .ok_or_else(|| geo_err(proj, "+proj=utm without +zone"))?
                    .parse::<u8>()
                    .ok()
                    .filter(|z| (1..=60).contains(z))
                    .ok_or_else(|| geo_err(proj, "+zone is not in 1..=60"))?;
                Projection::Utm {
                    zone,
                    south: has("south"),
                }
            }
            Some("tmerc") | None => {
                let (Some(lat_0_deg), Some(lon_0_deg)) = (num("lat_0")?, num("lon_0")?) else {
                    return Err(geo_err(
                        proj,
                        "a transverse Mercator needs +lat_0 and +lon_0 (or use +proj=utm)",
                    ));
                };
                let k_0 = match (num("k_0")?, num("k")?) {
                    (Some(k), _) | (None, Some(k)) => k,
                    (None, None) => 1.0,
                };
                if k_0 <= 0.0 {
                    return Err(geo_err(proj, "the scale must be positive"));
                }
                Projection::TransverseMercator {
                    lat_0_deg,
                    lon_0_deg,
                    k_0,
                    x_0_m: num("x_0")?.unwrap_or(0.0),
                    y_0_m: num("y_0")?.unwrap_or(0.0),
                }
            }
            Some(other) => {
                return Err(geo_err(
                    proj,
                    format!("+proj={other} is not supported (utm and tmerc are)"),
                ));
            }
        };
        Ok(Self {
            proj: proj.to_owned(),
            projection,
            offset,
        })
    }

    /// Projected coordinates `[easting, northing]` of a map-frame point (the header offset
    /// applied).
    #[must_use]
    pub fn projected_from_map(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.offset.hdg_rad.sin_cos();
        [
            c * p[0] - s * p[1] + self.offset.x_m,
            s * p[0] + c * p[1] + self.offset.y_m,
        ]
    }

    /// The map-frame point of projected coordinates (inverse of
    /// [`GeoReference::projected_from_map`]).
    #[must_use]
    pub fn map_from_projected(&self, e: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.offset.hdg_rad.sin_cos();
        let d = [e[0] - self.offset.x_m, e[1] - self.offset.y_m];
        [c * d[0] + s * d[1], -s * d[0] + c * d[1]]
    }

    /// WGS84 latitude and longitude of a map-frame point (height 0).
    ///
    /// # Errors
    /// [`MapError::Geodesy`] when the point is outside what the series covers.
    pub fn wgs84_from_map(&self, p: [f64; 2]) -> Result<Wgs84, MapError> {
        let e = self.projected_from_map(p);
        match self.projection {
            Projection::Utm { zone, south } => utm_to_wgs84(&Utm {
                zone,
                hemisphere: if south {
                    Hemisphere::South
                } else {
                    Hemisphere::North
                },
                easting_m: e[0],
                northing_m: e[1],
            })
            .map_err(geodesy),
            Projection::TransverseMercator {
                lat_0_deg,
                lon_0_deg,
                k_0,
                x_0_m,
                y_0_m,
            } => {
                let scale = k_0 / UTM_K0;
                let n0 = carrier_northing(lat_0_deg)?;
                let w = utm_to_wgs84(&Utm {
                    zone: CARRIER_ZONE,
                    hemisphere: Hemisphere::North,
                    easting_m: UTM_FALSE_EASTING_M + (e[0] - x_0_m) / scale,
                    northing_m: n0 + (e[1] - y_0_m) / scale,
                })
                .map_err(geodesy)?;
                let lon = w.lon_deg - utm_central_meridian_deg(CARRIER_ZONE) + lon_0_deg;
                Wgs84::new(w.lat_deg, (lon + 180.0).rem_euclid(360.0) - 180.0, 0.0).map_err(geodesy)
            }
        }
    }

    /// The map-frame point of a WGS84 position (its height is ignored).
    ///
    /// # Errors
    /// [`MapError::Geodesy`] when the point is outside what the series covers (more than 30
    /// degrees of longitude from the central meridian, or beyond 80 S / 84 N).
    pub fn map_from_wgs84(&self, w: &Wgs84) -> Result<[f64; 2], MapError> {
        let e = match self.projection {
            Projection::Utm { zone, south } => {
                let hemisphere = if south {
                    Hemisphere::South
                } else {
                    Hemisphere::North
                };
                let u = wgs84_to_utm_in_zone(w, zone, hemisphere).map_err(geodesy)?;
                [u.easting_m, u.northing_m]
            }
            Projection::TransverseMercator {
                lat_0_deg,
                lon_0_deg,
                k_0,
                x_0_m,
                y_0_m,
            } => {
                let scale = k_0 / UTM_K0;
                let n0 = carrier_northing(lat_0_deg)?;
                let shifted = Wgs84::new(
                    w.lat_deg,
                    w.lon_deg - lon_0_deg + utm_central_meridian_deg(CARRIER_ZONE),
                    0.0,
                )
                .map_err(geodesy)?;
                let u = wgs84_to_utm_in_zone(&shifted, CARRIER_ZONE, Hemisphere::North)
                    .map_err(geodesy)?;
                [
                    x_0_m + scale * (u.easting_m - UTM_FALSE_EASTING_M),
                    y_0_m + scale * (u.northing_m - n0),
                ]
            }
        };
        Ok(self.map_from_projected(e))
    }
}

impl GeoReference {
    /// The rigid transform `map_from_local` of a local frame (such as the Setup frame) surveyed
    /// on the earth: its origin at `origin` and its x axis `yaw_from_east_rad` counter-clockwise
    /// from east (its y axis then points `yaw + pi/2` from east, z up). The grid convergence of
    /// the projection at `origin` is accounted for; its scale is not (a rigid transform has
    /// none): for `k = 1` transverse Mercator near its meridian that is negligible, for UTM the
    /// map metre is up to 0.04 % shorter or 0.1 % longer than the ground metre, which is 4 cm
    /// to 10 cm at 100 m from the origin.
    ///
    /// # Errors
    /// [`MapError::Geodesy`] when `origin` is outside what the projection covers.
    pub fn map_from_local(
        &self,
        origin: &Wgs84,
        yaw_from_east_rad: f64,
    ) -> Result<Pose2, MapError> {
        let p0 = self.map_from_wgs84(origin)?;
        // the map direction of local east, 10 m out
        let enu = LocalEnu::new(*origin);
        let east = enu.wgs84_from_enu([10.0, 0.0, 0.0]).map_err(geodesy)?;
        let pe = self.map_from_wgs84(&east)?;
        let convergence = (pe[1] - p0[1]).atan2(pe[0] - p0[0]);
        Pose2::try_new(
            p0[0],
            p0[1],
            crate::wrap_angle(yaw_from_east_rad + convergence),
        )
        .map_err(|e| MapError::GeoReference {
            proj: self.proj.clone(),
            detail: format!("local frame pose: {e}"),
        })
    }
}

/// The UTM northing (scale 0.9996) of latitude `lat_deg` on the carrier zone's meridian.
fn carrier_northing(lat_deg: f64) -> Result<f64, MapError> {
    let p = Wgs84::new(lat_deg, utm_central_meridian_deg(CARRIER_ZONE), 0.0).map_err(geodesy)?;
    Ok(wgs84_to_utm_in_zone(&p, CARRIER_ZONE, Hemisphere::North)
        .map_err(geodesy)?
        .northing_m)
}
