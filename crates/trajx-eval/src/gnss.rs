//! Ground-truth input: NMEA 0183 logs of a (d)GPS / GNSS-INS receiver and plain CSV.
//!
//! NMEA sentences decoded: `GGA` (position, altitude, fix quality), `RMC` (position, speed,
//! course, date), `GLL` (position), `VTG` (speed, course), `HDT` (true heading), `GST`
//! (position error statistics), `ZDA` (date) and the vendor heading sentence `PASHR` (heading,
//! roll, pitch and their accuracies, as OxTS and Applanix write it). Any talker id is accepted
//! (`GP`, `GN`, `GL`, ...).
//!
//! The reader is tolerant: a line with a wrong checksum, a line that is not NMEA (binary data,
//! truncated lines), a sentence of an unsupported type and a sentence with unreadable fields are
//! counted in the [`NmeaReport`] and skipped; nothing is fatal. Gaps in time are detected and
//! listed.
//!
//! **Epochs.** Sentences carrying the same UTC time of day are merged into one [`GnssEpoch`];
//! `VTG` and `HDT`, which carry no time, belong to the most recent epoch. **Dates** come from
//! `RMC` and `ZDA` only (never from a receiver's GPS week, which is what produces the
//! week-rollover artefacts some decoders show); epochs before the first dated sentence take the
//! first date seen, later undated ones the last date seen, and a time of day that jumps back by
//! more than 12 h advances the date by one day. Logs without any date use
//! [`NmeaConfig::date_if_missing`], else their epochs are dropped and counted.
//!
//! **Units.** Latitude and longitude in degrees (WGS84), altitude above mean sea level in metres,
//! speed in m/s (knots x 1852/3600), course and heading in degrees clockwise from true north.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use trajx_core::Timestamp;

const NS_PER_DAY: i64 = 86_400_000_000_000;
const KNOTS_TO_MPS: f64 = 1852.0 / 3600.0;

/// Errors of the ground-truth readers (only I/O and unusable files; bad lines are counted).
#[derive(Debug, thiserror::Error)]
pub enum GnssError {
    /// The file could not be read.
    #[error("cannot read ground-truth file {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A CSV file whose header lacks a required column.
    #[error("CSV header {header:?} lacks the column {column} (accepted names: {accepted})")]
    MissingColumn {
        /// The header line.
        header: String,
        /// The missing column.
        column: &'static str,
        /// Accepted spellings.
        accepted: &'static str,
    },
}

/// One receiver epoch: everything decoded for one UTC time.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GnssEpoch {
    /// UTC time.
    pub t: Timestamp,
    /// Latitude, degrees (WGS84), when a position was decoded.
    pub lat_deg: Option<f64>,
    /// Longitude, degrees (WGS84).
    pub lon_deg: Option<f64>,
    /// Altitude above mean sea level, metres (GGA).
    pub alt_msl_m: Option<f64>,
    /// Geoid separation (ellipsoid minus mean sea level), metres (GGA).
    pub geoid_sep_m: Option<f64>,
    /// GGA fix quality (1 GPS, 2 DGPS, 4 RTK fixed, 5 RTK float, ...).
    pub fix_quality: Option<u8>,
    /// Satellites used (GGA).
    pub num_satellites: Option<u32>,
    /// Horizontal dilution of precision (GGA).
    pub hdop: Option<f64>,
    /// Speed over ground, m/s (RMC, else VTG).
    pub speed_mps: Option<f64>,
    /// Course over ground, degrees clockwise from true north (RMC, else VTG).
    pub course_deg: Option<f64>,
    /// True heading of the vehicle, degrees clockwise from north (HDT, else PASHR).
    pub heading_deg: Option<f64>,
    /// Roll, degrees (PASHR).
    pub roll_deg: Option<f64>,
    /// Pitch, degrees (PASHR).
    pub pitch_deg: Option<f64>,
    /// Heading standard deviation, degrees (PASHR).
    pub heading_std_deg: Option<f64>,
    /// RMS of the pseudorange residuals (GST).
    pub gst_rms: Option<f64>,
    /// Latitude error standard deviation, metres (GST).
    pub std_lat_m: Option<f64>,
    /// Longitude error standard deviation, metres (GST).
    pub std_lon_m: Option<f64>,
    /// Altitude error standard deviation, metres (GST).
    pub std_alt_m: Option<f64>,
}

/// A pause in the position stream.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimeGap {
    /// Last position epoch before the gap.
    pub from: Timestamp,
    /// First position epoch after it.
    pub to: Timestamp,
    /// Its length, seconds.
    pub gap_secs: f64,
}

/// What the reader met, counted.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NmeaReport {
    /// Lines (or CSV rows) read.
    pub lines: usize,
    /// Comment lines (`#`) and blank lines.
    pub comments: usize,
    /// Sentences decoded, by type (`GGA`, `RMC`, `PASHR`, ...).
    pub decoded: BTreeMap<String, usize>,
    /// Sentences with a checksum that does not match (skipped unless accepted).
    pub checksum_errors: usize,
    /// Sentences without a checksum (accepted unless required).
    pub missing_checksums: usize,
    /// Lines that are not NMEA (binary, truncated, no `$`), or unusable CSV rows.
    pub garbage_lines: usize,
    /// Valid sentences of types we do not decode, by type.
    pub unsupported: BTreeMap<String, usize>,
    /// Sentences of a decoded type with an unreadable field.
    pub field_errors: usize,
    /// Sentences that report no valid fix (GGA quality 0, RMC / GLL status V).
    pub no_fix: usize,
    /// Epochs dropped for want of a date.
    pub undated_epochs: usize,
    /// Epochs dropped because their date lies beyond what a nanosecond time stamp holds
    /// (before 1677 or after 2262: a damaged date field).
    #[serde(default)]
    pub out_of_range_epochs: usize,
    /// Epochs out of time order (the log is sorted).
    pub time_reversals: usize,
    /// Pauses in the position stream longer than [`NmeaConfig::gap_factor`] times its median
    /// interval.
    pub gaps: Vec<TimeGap>,
}

/// Reader options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct NmeaConfig {
    /// Keep sentences whose checksum is wrong. Default false.
    pub accept_bad_checksum: bool,
    /// Drop sentences without a checksum. Default false (they are kept and counted).
    pub require_checksum: bool,
    /// Date `(year, month, day)` for logs without RMC or ZDA. Default none.
    pub date_if_missing: Option<(i32, u32, u32)>,
    /// A pause between position epochs longer than this many median intervals is a gap.
    /// Default 2.5.
    pub gap_factor: f64,
}

impl Default for NmeaConfig {
    fn default() -> Self {
        Self {
            accept_bad_checksum: false,
            require_checksum: false,
            date_if_missing: None,
            gap_factor: 2.5,
        }
    }
}

/// A decoded ground-truth log.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GnssLog {
    /// Epochs in time order.
    pub epochs: Vec<GnssEpoch>,
    /// What was met on the way.
    pub report: NmeaReport,
}

impl GnssLog {
    /// Splits the log where the time between consecutive epochs exceeds `min_gap_secs` (a log
    /// holding several drives past the setup); each part keeps a copy of the report with only
    /// its own gaps.
    #[must_use]
    pub fn split_at_gaps(&self, min_gap_secs: f64) -> Vec<Self> {
        let mut parts: Vec<Vec<GnssEpoch>> = Vec::new();
        for e in &self.epochs {
            match parts.last_mut() {
                Some(p)
                    if p.last()
                        .is_some_and(|l| e.t.secs_since(l.t) <= min_gap_secs) =>
                {
                    p.push(e.clone());
                }
                _ => parts.push(vec![e.clone()]),
            }
        }
        parts
            .into_iter()
            .map(|epochs| {
                let (a, b) = (epochs.first().map(|e| e.t), epochs.last().map(|e| e.t));
                let mut report = self.report.clone();
                report
                    .gaps
                    .retain(|g| a.is_some_and(|a| g.from >= a) && b.is_some_and(|b| g.to <= b));
                Self { epochs, report }
            })
            .collect()
    }

    /// The epochs with a position.
    pub fn positions(&self) -> impl Iterator<Item = &GnssEpoch> {
        self.epochs
            .iter()
            .filter(|e| e.lat_deg.is_some() && e.lon_deg.is_some())
    }
}

/// Days since 1970-01-01 of a civil date (proleptic Gregorian).
#[must_use]
pub fn days_from_civil(year: i32, month: u32, day: u32) -> i64 {
    trajx_core::civil::days_from_civil(i64::from(year), i64::from(month), i64::from(day))
}

/// The civil date `(year, month, day)` of a timestamp (UTC).
#[must_use]
pub fn civil_from_timestamp(t: Timestamp) -> (i32, u32, u32) {
    let (y, m, d) = trajx_core::civil::civil_from_days(t.as_nanos().div_euclid(NS_PER_DAY));
    (y as i32, m, d)
}

/// Nanoseconds into the UTC day of a timestamp.
#[must_use]
pub fn time_of_day_ns(t: Timestamp) -> i64 {
    t.as_nanos().rem_euclid(NS_PER_DAY)
}

/// Epoch under construction: time of day, optional date (days since epoch).
#[derive(Default)]
struct Partial {
    tod_ns: i64,
    day: Option<i64>,
    e: GnssEpoch,
}

/// Parses `hhmmss.sss` to nanoseconds into the day.
fn parse_tod(s: &str) -> Option<i64> {
    if s.len() < 6 || !s.is_char_boundary(2) || !s.is_char_boundary(4) {
        return None;
    }
    let h: i64 = s.get(0..2)?.parse().ok()?;
    let m: i64 = s.get(2..4)?.parse().ok()?;
    let sec: f64 = s.get(4..)?.parse().ok()?;
    if !(0..24).contains(&h) || !(0..60).contains(&m) || !(0.0..61.0).contains(&sec) {
        return None;
    }
    let sec_ns = (sec * 1e9).round() as i64;
    Some((h * 3600 + m * 60) * 1_000_000_000 + sec_ns)
}

/// Parses `(d)ddmm.mmmm` plus hemisphere to signed degrees.
fn parse_angle(v: &str, hemi: &str, deg_digits: usize) -> Option<f64> {
    if v.len() <= deg_digits || !v.is_char_boundary(deg_digits) {
        return None;
    }
    let deg: f64 = v.get(..deg_digits)?.parse().ok()?;
    let min: f64 = v.get(deg_digits..)?.parse().ok()?;
    if !(0.0..60.0).contains(&min) {
        return None;
    }
    let a = deg + min / 60.0;
    match hemi {
        "N" | "E" => Some(a),
        "S" | "W" => Some(-a),
        _ => None,
    }
}

/// Optional number: empty field -> `Ok(None)`, unreadable -> `Err(())`.
fn opt_num(f: Option<&&str>) -> Result<Option<f64>, ()> {
    match f.map(|s| s.trim()) {
        None | Some("") => Ok(None),
        Some(s) => s.parse::<f64>().map(Some).map_err(|_| ()),
    }
}

/// Splits a line into the sentence body (between `$` and `*`) and checks the checksum.
enum Framed<'a> {
    Ok(&'a str),
    NoChecksum(&'a str),
    BadChecksum(&'a str),
    Garbage,
}

fn frame(line: &str) -> Framed<'_> {
    let Some(start) = line.find('$') else {
        return Framed::Garbage;
    };
    let rest = &line[start + 1..];
    if !rest.is_ascii() || rest.len() < 5 {
        return Framed::Garbage;
    }
    match rest.rfind('*') {
        Some(star) => {
            let body = &rest[..star];
            let given = rest[star + 1..].trim();
            let Ok(given) = u8::from_str_radix(given.get(..2).unwrap_or(given), 16) else {
                return Framed::BadChecksum(body);
            };
            let sum = body.bytes().fold(0u8, |a, b| a ^ b);
            if sum == given {
                Framed::Ok(body)
            } else {
                Framed::BadChecksum(body)
            }
        }
        None => Framed::NoChecksum(rest.trim_end()),
    }
}

/// The sentence type: the formatter of a talker sentence (`GPGGA` -> `GGA`) or the full address
/// of a proprietary one (`PASHR`).
fn sentence_type(address: &str) -> &str {
    if address.starts_with('P') || address.len() < 5 {
        address
    } else {
        &address[address.len() - 3..]
    }
}

/// Parses NMEA bytes (any mix of text and binary) into epochs.
#[must_use]
pub fn parse_nmea(bytes: &[u8], cfg: &NmeaConfig) -> GnssLog {
    let mut report = NmeaReport::default();
    let mut parts: Vec<Partial> = Vec::new();
    for raw in bytes.split(|&b| b == b'\n') {
        report.lines += 1;
        let Ok(text) = std::str::from_utf8(raw) else {
            report.garbage_lines += 1;
            continue;
        };
        let line = text.trim();
        if line.is_empty() || line.starts_with('#') {
            report.comments += 1;
            continue;
        }
        let body = match frame(line) {
            Framed::Ok(b) => b,
            Framed::NoChecksum(b) => {
                report.missing_checksums += 1;
                if cfg.require_checksum {
                    continue;
                }
                b
            }
            Framed::BadChecksum(b) => {
                report.checksum_errors += 1;
                if !cfg.accept_bad_checksum {
                    continue;
                }
                b
            }
            Framed::Garbage => {
                report.garbage_lines += 1;
                continue;
            }
        };
        let f: Vec<&str> = body.split(',').collect();
        let Some(address) = f.first() else {
            report.garbage_lines += 1;
            continue;
        };
        if !address.bytes().all(|b| b.is_ascii_alphanumeric()) {
            report.garbage_lines += 1;
            continue;
        }
        let kind = sentence_type(address).to_string();
        match decode(&kind, &f, &mut parts, &mut report) {
            Decoded::Ok => *report.decoded.entry(kind).or_default() += 1,
            Decoded::Unsupported => *report.unsupported.entry(kind).or_default() += 1,
            Decoded::FieldError => report.field_errors += 1,
        }
    }
    let log = finish(parts, report, cfg);
    let r = &log.report;
    tracing::debug!(
        epochs = log.epochs.len(),
        lines = r.lines,
        checksum_errors = r.checksum_errors,
        garbage = r.garbage_lines,
        gaps = r.gaps.len(),
        "NMEA log decoded"
    );
    if r.checksum_errors + r.garbage_lines + r.field_errors > 0 {
        tracing::warn!(
            checksum_errors = r.checksum_errors,
            garbage = r.garbage_lines,
            field_errors = r.field_errors,
            "NMEA log has unusable lines (skipped)"
        );
    }
    log
}

enum Decoded {
    Ok,
    Unsupported,
    FieldError,
}

/// The epoch for time of day `tod` (merging with a recent epoch of the same time).
fn epoch_at(parts: &mut Vec<Partial>, tod: i64) -> &mut Partial {
    let n = parts.len();
    let found = (n.saturating_sub(8)..n)
        .rev()
        .find(|&i| parts[i].tod_ns == tod);
    let i = found.unwrap_or_else(|| {
        parts.push(Partial {
            tod_ns: tod,
            ..Partial::default()
        });
        n
    });
    &mut parts[i]
}

fn decode(kind: &str, f: &[&str], parts: &mut Vec<Partial>, report: &mut NmeaReport) -> Decoded {
    let get = |i: usize| f.get(i).copied().unwrap_or("");
    macro_rules! num {
        ($i:expr) => {
            match opt_num(f.get($i)) {
                Ok(v) => v,
                Err(()) => return Decoded::FieldError,
            }
        };
    }
    macro_rules! tod {
        ($i:expr) => {
            match parse_tod(get($i)) {
                Some(t) => t,
                None => return Decoded::FieldError,
            }
        };
    }
    match kind {
        "GGA" => {
            let tod = tod!(1);
            let Ok(quality) = get(6).parse::<u8>() else {
                return Decoded::FieldError;
            };
            let (sats, hdop, alt, sep) = (num!(7), num!(8), num!(9), num!(11));
            let pos = (
                parse_angle(get(2), get(3), 2),
                parse_angle(get(4), get(5), 3),
            );
            let p = epoch_at(parts, tod);
            p.e.fix_quality = Some(quality);
            if quality == 0 {
                report.no_fix += 1;
                return Decoded::Ok;
            }
            let (Some(lat), Some(lon)) = pos else {
                return Decoded::FieldError;
            };
            p.e.lat_deg = Some(lat);
            p.e.lon_deg = Some(lon);
            p.e.alt_msl_m = alt;
            p.e.geoid_sep_m = sep;
            {
                p.e.num_satellites = sats.map(|s| s as u32);
            }
            p.e.hdop = hdop;
            Decoded::Ok
        }
        "RMC" => {
            let tod = tod!(1);
            let (speed_kn, course) = (num!(7), num!(8));
            let date = get(9);
            let day = if date.len() == 6 {
                let d = date.get(0..2).and_then(|s| s.parse::<u32>().ok());
                let m = date.get(2..4).and_then(|s| s.parse::<u32>().ok());
                let y = date.get(4..6).and_then(|s| s.parse::<i32>().ok());
                match (d, m, y) {
                    (Some(d), Some(m), Some(y))
                        if (1..=31).contains(&d) && (1..=12).contains(&m) =>
                    {
                        Some(days_from_civil(
                            if y >= 80 { 1900 + y } else { 2000 + y },
                            m,
                            d,
                        ))
                    }
                    _ => return Decoded::FieldError,
                }
            } else if date.is_empty() {
                None
            } else {
                return Decoded::FieldError;
            };
            let pos = (
                parse_angle(get(3), get(4), 2),
                parse_angle(get(5), get(6), 3),
            );
            let p = epoch_at(parts, tod);
            if day.is_some() {
                p.day = day;
            }
            if get(2) != "A" {
                report.no_fix += 1;
                return Decoded::Ok;
            }
            let (Some(lat), Some(lon)) = pos else {
                return Decoded::FieldError;
            };
            p.e.lat_deg.get_or_insert(lat);
            p.e.lon_deg.get_or_insert(lon);
            if let Some(s) = speed_kn {
                p.e.speed_mps = Some(s * KNOTS_TO_MPS);
            }
            if course.is_some() {
                p.e.course_deg = course;
            }
            Decoded::Ok
        }
        "GLL" => {
            let tod = tod!(5);
            let pos = (
                parse_angle(get(1), get(2), 2),
                parse_angle(get(3), get(4), 3),
            );
            let p = epoch_at(parts, tod);
            if get(6) != "A" {
                report.no_fix += 1;
                return Decoded::Ok;
            }
            let (Some(lat), Some(lon)) = pos else {
                return Decoded::FieldError;
            };
            p.e.lat_deg.get_or_insert(lat);
            p.e.lon_deg.get_or_insert(lon);
            Decoded::Ok
        }
        "VTG" => {
            let (course, kn, kmh) = (num!(1), num!(5), num!(7));
            let Some(p) = parts.last_mut() else {
                return Decoded::Ok;
            };
            if p.e.speed_mps.is_none() {
                p.e.speed_mps = kn.map(|k| k * KNOTS_TO_MPS).or(kmh.map(|k| k / 3.6));
            }
            if p.e.course_deg.is_none() {
                p.e.course_deg = course;
            }
            Decoded::Ok
        }
        "HDT" => {
            let Some(h) = num!(1) else {
                return Decoded::FieldError;
            };
            if let Some(p) = parts.last_mut() {
                p.e.heading_deg = Some(h);
            }
            Decoded::Ok
        }
        "GST" => {
            let tod = tod!(1);
            let (rms, slat, slon, salt) = (num!(2), num!(6), num!(7), num!(8));
            let p = epoch_at(parts, tod);
            p.e.gst_rms = rms;
            p.e.std_lat_m = slat;
            p.e.std_lon_m = slon;
            p.e.std_alt_m = salt;
            Decoded::Ok
        }
        "ZDA" => {
            let tod = tod!(1);
            let (d, m, y) = (
                get(2).parse::<u32>(),
                get(3).parse::<u32>(),
                get(4).parse::<i32>(),
            );
            let (Ok(d), Ok(m), Ok(y)) = (d, m, y) else {
                return Decoded::FieldError;
            };
            if !(1..=31).contains(&d) || !(1..=12).contains(&m) {
                return Decoded::FieldError;
            }
            epoch_at(parts, tod).day = Some(days_from_civil(y, m, d));
            Decoded::Ok
        }
        "PASHR" => {
            let tod = tod!(1);
            let (heading, roll, pitch, hstd) = (num!(2), num!(4), num!(5), num!(9));
            let Some(heading) = heading else {
                return Decoded::FieldError;
            };
            let p = epoch_at(parts, tod);
            p.e.heading_deg.get_or_insert(heading);
            p.e.roll_deg = roll;
            p.e.pitch_deg = pitch;
            p.e.heading_std_deg = hstd;
            Decoded::Ok
        }
        _ => Decoded::Unsupported,
    }
}

/// Resolves dates, sorts, detects gaps.
fn finish(parts: Vec<Partial>, mut report: NmeaReport, cfg: &NmeaConfig) -> GnssLog {
    let first_dated = parts.iter().find_map(|p| p.day.map(|d| (d, p.tod_ns)));
    let fallback = cfg
        .date_if_missing
        .map(|(y, m, d)| (days_from_civil(y, m, d), 0));
    let Some((first_day, first_tod)) = first_dated.or(fallback) else {
        report.undated_epochs = parts.len();
        return GnssLog {
            epochs: Vec::new(),
            report,
        };
    };
    let half_day = NS_PER_DAY / 2;
    let mut epochs = Vec::with_capacity(parts.len());
    let mut current: Option<(i64, i64)> = None; // (day, tod) of the previous epoch
    for p in parts {
        let day = match (p.day, current) {
            (Some(d), _) => d,
            (None, Some((d, prev_tod))) => {
                if p.tod_ns < prev_tod - half_day {
                    d + 1
                } else if p.tod_ns > prev_tod + half_day {
                    d - 1
                } else {
                    d
                }
            }
            (None, None) => {
                if p.tod_ns > first_tod + half_day {
                    first_day - 1
                } else if p.tod_ns < first_tod - half_day {
                    first_day + 1
                } else {
                    first_day
                }
            }
        };
        current = Some((day, p.tod_ns));
        let Some(ns) = day
            .checked_mul(NS_PER_DAY)
            .and_then(|d| d.checked_add(p.tod_ns))
        else {
            report.out_of_range_epochs += 1;
            continue;
        };
        let mut e = p.e;
        e.t = Timestamp::from_nanos(ns);
        epochs.push(e);
    }
    report.time_reversals = epochs.windows(2).filter(|w| w[1].t < w[0].t).count();
    epochs.sort_by_key(|e| e.t);
    report.gaps = find_gaps(&epochs, cfg.gap_factor);
    GnssLog { epochs, report }
}

fn find_gaps(epochs: &[GnssEpoch], factor: f64) -> Vec<TimeGap> {
    let pos: Vec<Timestamp> = epochs
        .iter()
        .filter(|e| e.lat_deg.is_some())
        .map(|e| e.t)
        .collect();
    let mut dts: Vec<f64> = pos.windows(2).map(|w| w[1].secs_since(w[0])).collect();
    if dts.is_empty() {
        return Vec::new();
    }
    let mut sorted = dts.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let mut gaps = Vec::new();
    for (i, dt) in dts.drain(..).enumerate() {
        if median > 0.0 && dt > factor * median {
            gaps.push(TimeGap {
                from: pos[i],
                to: pos[i + 1],
                gap_secs: dt,
            });
        }
    }
    gaps
}

/// Reads an NMEA log file; see [`parse_nmea`].
///
/// # Errors
/// [`GnssError::Io`] when the file cannot be read.
pub fn read_nmea(path: impl AsRef<Path>, cfg: &NmeaConfig) -> Result<GnssLog, GnssError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| GnssError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(parse_nmea(&bytes, cfg))
}

/// Parses a plain CSV ground truth with a header naming the columns (any order, case-insensitive,
/// comma or semicolon separated):
///
/// | column | accepted names | unit |
/// |---|---|---|
/// | time | `time`, `t`, `timestamp`, `time_s`, `unix_time` | seconds since the Unix epoch (UTC), or RFC 3339 `2019-04-12T00:39:56.5Z` |
/// | time | `t_ns`, `time_ns` (instead) | integer nanoseconds since the Unix epoch (UTC) |
/// | latitude | `lat`, `latitude`, `lat_deg` | degrees |
/// | longitude | `lon`, `lng`, `longitude`, `lon_deg` | degrees |
/// | altitude | `alt`, `altitude`, `alt_m`, `height`, `height_m` (optional) | metres, used as the ellipsoidal height |
/// | run | `run` (optional, see [`parse_csv_runs`]) | a run label |
/// | heading | `heading`, `heading_deg`, `yaw_deg` (optional) | degrees clockwise from north |
/// | speed | `speed`, `speed_mps` (optional) | m/s |
///
/// Rows that cannot be read are counted as garbage and skipped.
///
/// # Errors
/// [`GnssError::MissingColumn`] when time, latitude or longitude are missing from the header.
pub fn parse_csv(text: &str, cfg: &NmeaConfig) -> Result<GnssLog, GnssError> {
    let mut logs = parse_csv_inner(text, cfg, false)?;
    Ok(logs.remove("").unwrap_or_default())
}

/// Like [`parse_csv`] for a file holding several runs told apart by a `run` column (as the
/// simulator writes it): one log per run label. Without a `run` column everything is run `""`.
///
/// # Errors
/// As [`parse_csv`].
pub fn parse_csv_runs(
    text: &str,
    cfg: &NmeaConfig,
) -> Result<BTreeMap<String, GnssLog>, GnssError> {
    parse_csv_inner(text, cfg, true)
}

fn parse_csv_inner(
    text: &str,
    cfg: &NmeaConfig,
    by_run: bool,
) -> Result<BTreeMap<String, GnssLog>, GnssError> {
    let mut report = NmeaReport::default();
    let mut lines = text.lines();
    let mut header = String::new();
    for l in lines.by_ref() {
        if l.trim().is_empty() || l.trim_start().starts_with('#') {
            report.comments += 1;
            continue;
        }
        header = l.to_string();
        break;
    }
    let sep = if header.contains(';') { ';' } else { ',' };
    let names: Vec<String> = header
        .split(sep)
        .map(|s| s.trim().to_ascii_lowercase())
        .collect();
    let find = |alts: &[&str]| names.iter().position(|n| alts.contains(&n.as_str()));
    let col = |column: &'static str, alts: &'static [&'static str], accepted: &'static str| {
        find(alts).ok_or_else(|| GnssError::MissingColumn {
            header: header.clone(),
            column,
            accepted,
        })
    };
    let it_ns = find(&["t_ns", "time_ns"]);
    let it = match it_ns {
        Some(i) => i,
        None => col(
            "time",
            &["time", "t", "timestamp", "time_s", "unix_time"],
            "time, t, timestamp, time_s, unix_time, t_ns, time_ns",
        )?,
    };
    let irun = if by_run { find(&["run"]) } else { None };
    let ilat = col(
        "lat",
        &["lat", "latitude", "lat_deg"],
        "lat, latitude, lat_deg",
    )?;
    let ilon = col(
        "lon",
        &["lon", "lng", "longitude", "lon_deg"],
        "lon, lng, longitude, lon_deg",
    )?;
    let ialt = find(&["alt", "altitude", "alt_m", "height", "height_m"]);
    let ihdg = find(&["heading", "heading_deg", "yaw_deg"]);
    let ispd = find(&["speed", "speed_mps"]);
    let mut runs: BTreeMap<String, Vec<GnssEpoch>> = BTreeMap::new();
    for line in lines {
        report.lines += 1;
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') {
            report.comments += 1;
            continue;
        }
        let f: Vec<&str> = l.split(sep).map(str::trim).collect();
        let num = |i: usize| f.get(i).and_then(|s| s.parse::<f64>().ok());
        let opt = |i: Option<usize>| i.and_then(num);
        let t = f.get(it).and_then(|s| {
            if it_ns.is_some() {
                s.parse::<i64>().ok().map(Timestamp::from_nanos)
            } else {
                parse_time(s)
            }
        });
        let (Some(t), Some(lat), Some(lon)) = (t, num(ilat), num(ilon)) else {
            report.garbage_lines += 1;
            continue;
        };
        if !(-90.0..=90.0).contains(&lat) || !(-180.0..=360.0).contains(&lon) {
            report.garbage_lines += 1;
            continue;
        }
        let run = irun
            .and_then(|i| f.get(i))
            .map_or_else(String::new, |r| (*r).to_string());
        runs.entry(run).or_default().push(GnssEpoch {
            t,
            lat_deg: Some(lat),
            lon_deg: Some(lon),
            alt_msl_m: opt(ialt),
            heading_deg: opt(ihdg),
            speed_mps: opt(ispd),
            ..GnssEpoch::default()
        });
    }
    if runs.is_empty() {
        runs.insert(String::new(), Vec::new());
    }
    let mut out = BTreeMap::new();
    for (run, mut epochs) in runs {
        let mut r = report.clone();
        r.time_reversals = epochs.windows(2).filter(|w| w[1].t < w[0].t).count();
        epochs.sort_by_key(|e| e.t);
        r.gaps = find_gaps(&epochs, cfg.gap_factor);
        r.decoded = BTreeMap::from([("CSV".to_string(), epochs.len())]);
        out.insert(run, GnssLog { epochs, report: r });
    }
    Ok(out)
}

/// Reads a CSV ground-truth file; see [`parse_csv`].
///
/// # Errors
/// [`GnssError::Io`] when unreadable, [`GnssError::MissingColumn`] for an unusable header.
pub fn read_csv(path: impl AsRef<Path>, cfg: &NmeaConfig) -> Result<GnssLog, GnssError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| GnssError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_csv(&text, cfg)
}

/// Seconds since the epoch, or RFC 3339 UTC (`YYYY-MM-DDTHH:MM:SS[.fff](Z|+00:00)`).
fn parse_time(s: &str) -> Option<Timestamp> {
    if let Ok(v) = s.parse::<f64>() {
        return v.is_finite().then(|| Timestamp::from_secs_f64(v));
    }
    let s = s
        .strip_suffix('Z')
        .or_else(|| s.strip_suffix("+00:00"))
        .unwrap_or(s);
    let (date, time) = s.split_once(['T', ' '])?;
    let mut d = date.split('-');
    let y: i32 = d.next()?.parse().ok()?;
    let m: u32 = d.next()?.parse().ok()?;
    let day: u32 = d.next()?.parse().ok()?;
    let mut t = time.split(':');
    let h: i64 = t.next()?.parse().ok()?;
    let mi: i64 = t.next()?.parse().ok()?;
    let sec: f64 = t.next()?.parse().ok()?;
    if !sec.is_finite() {
        return None;
    }
    // checked: a damaged year or hour must not overflow (a time outside about 1677-2262 is
    // no time stamp)
    let clock_secs = h.checked_mul(3600)?.checked_add(mi.checked_mul(60)?)?;
    let ns = days_from_civil(y, m, day)
        .checked_mul(NS_PER_DAY)?
        .checked_add(clock_secs.checked_mul(1_000_000_000)?)?
        .checked_add((sec * 1e9).round() as i64)?;
    Some(Timestamp::from_nanos(ns))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_round_trip() {
        assert_eq!(days_from_civil(1970, 1, 1), 0);
        assert_eq!(days_from_civil(2014, 2, 19), 16_120);
        let t = Timestamp::from_nanos(days_from_civil(2019, 4, 12) * NS_PER_DAY + 5);
        assert_eq!(civil_from_timestamp(t), (2019, 4, 12));
        assert_eq!(time_of_day_ns(t), 5);
    }

    #[test]
    fn tolerant_of_checksums_garbage_and_midnight() {
        let log = b"$GPRMC,235959.00,A,4807.038,N,01131.000,E,10.0,90.0,311224,,,A*52\n\
$GPGGA,235959.50,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*60\n\
$GPGGA,000000.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*00\n\
\xff\xfe binary junk\n\
$GPGGA,000000.50,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,\n\
$GPGSV,1,1,01,05,06,110,19*43\n";
        let g = parse_nmea(log, &NmeaConfig::default());
        assert_eq!(g.report.garbage_lines, 1, "{:?}", g.report);
        assert_eq!(g.report.missing_checksums, 1);
        assert_eq!(g.report.unsupported.get("GSV"), Some(&1));
        // The midnight crossing advances the date (RMC says 2024-12-31).
        let last = g.epochs.last().unwrap();
        assert_eq!(civil_from_timestamp(last.t), (2025, 1, 1));
        assert_eq!(time_of_day_ns(last.t), 500_000_000);
        let lat = g.epochs[0].lat_deg.unwrap();
        assert!((lat - (48.0 + 7.038 / 60.0)).abs() < 1e-12);
        assert!((g.epochs[0].speed_mps.unwrap() - 10.0 * 1852.0 / 3600.0).abs() < 1e-12);
        // The checksum of line 3 is wrong on purpose.
        assert_eq!(g.report.checksum_errors, 1);
        assert_eq!(g.epochs.len(), 3);
    }

    #[test]
    fn csv_with_gaps_and_bad_rows() {
        let text = "time,lat,lon,alt,heading,speed\n\
0.0,48.0,11.0,500,90,10\n0.1,48.0,11.0001,500,90,10\nnot,a,row\n\
0.2,48.0,11.0002,500,90,10\n5.0,48.0,11.001,500,90,10\n";
        let g = parse_csv(text, &NmeaConfig::default()).unwrap();
        assert_eq!(g.epochs.len(), 4);
        assert_eq!(g.report.garbage_lines, 1);
        assert_eq!(g.report.gaps.len(), 1);
        assert!((g.report.gaps[0].gap_secs - 4.8).abs() < 1e-9);
        let e = parse_csv("t,latitude\n", &NmeaConfig::default()).unwrap_err();
        assert!(matches!(e, GnssError::MissingColumn { column: "lon", .. }));
        // The simulator's layout: several runs, integer nanoseconds, ellipsoidal height.
        let sim = "run,t_ns,t_true_ns,lat_deg,lon_deg,height_m,heading_deg,speed_mps\n\
1,1000000000,1000000000,37.0,-122.0,10.0,200.0,20.0\n\
1,1010000000,1010000000,37.0,-122.00001,10.0,200.0,20.0\n\
2,9000000000,9000000000,37.0,-122.0,10.0,200.0,20.0\n";
        let runs = parse_csv_runs(sim, &NmeaConfig::default()).unwrap();
        assert_eq!(runs.len(), 2);
        assert_eq!(runs["1"].epochs.len(), 2);
        assert_eq!(runs["1"].epochs[1].t, Timestamp::from_nanos(1_010_000_000));
        assert_eq!(runs["2"].epochs[0].alt_msl_m, Some(10.0));
        let all = parse_csv(sim, &NmeaConfig::default()).unwrap();
        assert_eq!(all.epochs.len(), 3);
        let parts = all.split_at_gaps(1.0);
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[0].epochs.len(), 2);
        let iso = parse_time("2019-04-12T00:39:56.5Z").unwrap();
        assert_eq!(civil_from_timestamp(iso), (2019, 4, 12));
        assert_eq!(
            time_of_day_ns(iso),
            (39 * 60 + 56) * 1_000_000_000 + 500_000_000
        );
    }
}
