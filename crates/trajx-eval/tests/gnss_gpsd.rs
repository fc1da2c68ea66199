//! The real NMEA captures of gpsd's regression suite decode to the values gpsd itself decoded
//! (its `.chk` files), apart from gpsd's GPS-week-rollover dates: our dates come from RMC / ZDA.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::collections::HashSet;

use trajx_core::support::shared_data;
use trajx_eval::gnss::{
    self, GnssEpoch, GnssLog, NmeaConfig, civil_from_timestamp, time_of_day_ns,
};

/// Parses a gpsd `"time":"YYYY-MM-DDTHH:MM:SS.sssZ"` into (date, time of day in ns).
fn gpsd_time(s: &str) -> ((i32, u32, u32), i64) {
    let (date, time) = s.trim_end_matches('Z').split_once('T').expect("T");
    let d: Vec<&str> = date.split('-').collect();
    let t: Vec<&str> = time.split(':').collect();
    let secs: f64 = t[2].parse().expect("secs");
    let tod = (t[0].parse::<i64>().expect("h") * 3600 + t[1].parse::<i64>().expect("m") * 60)
        * 1_000_000_000
        + (secs * 1e9).round() as i64;
    (
        (
            d[0].parse().expect("y"),
            d[1].parse().expect("mo"),
            d[2].parse().expect("d"),
        ),
        tod,
    )
}

fn epoch_at(log: &GnssLog, tod: i64) -> &GnssEpoch {
    log.epochs
        .iter()
        .find(|e| time_of_day_ns(e.t) == tod && e.lat_deg.is_some())
        .unwrap_or_else(|| panic!("no epoch with a position at time of day {tod} ns"))
}

struct Checked {
    positions: usize,
    speeds: usize,
    tracks: usize,
    headings: usize,
    gsts: usize,
}

/// Walks a `.chk` file and compares every TPV / ATT / GST record with our decoding.
fn compare(name: &str, check_date: bool) -> (GnssLog, Checked) {
    let log = gnss::read_nmea(
        shared_data(&format!("gnss/{name}")).expect("log"),
        &NmeaConfig::default(),
    )
    .expect("read");
    let chk = std::fs::read_to_string(shared_data(&format!("gnss/{name}.chk")).expect("chk"))
        .expect("read chk");
    let mut c = Checked {
        positions: 0,
        speeds: 0,
        tracks: 0,
        headings: 0,
        gsts: 0,
    };
    // Sentence types of the current epoch seen so far in the .chk, and that epoch's time.
    let mut seen: HashSet<String> = HashSet::new();
    let mut epoch_tod: Option<i64> = None;
    for line in chk.lines() {
        if let Some(s) = line.strip_prefix('$') {
            let f: Vec<&str> = s.split(['*', ',']).collect();
            let kind = f[0][f[0].len() - 3..].to_string();
            let time_field = match kind.as_str() {
                "GGA" | "RMC" | "GST" | "ZDA" => Some(f[1]),
                "GLL" => Some(f[5]),
                _ => None,
            };
            if let Some(tf) = time_field.filter(|t| t.len() >= 6) {
                let tod = (tf[0..2].parse::<i64>().unwrap() * 3600
                    + tf[2..4].parse::<i64>().unwrap() * 60)
                    * 1_000_000_000
                    + (tf[4..].parse::<f64>().unwrap() * 1e9).round() as i64;
                if epoch_tod != Some(tod) {
                    seen.clear();
                    epoch_tod = Some(tod);
                }
            }
            seen.insert(kind);
            continue;
        }
        if !line.starts_with('{') {
            continue;
        }
        let v: serde_json::Value = serde_json::from_str(line).expect("json");
        match v["class"].as_str() {
            Some("TPV") => {
                let (date, tod) = gpsd_time(v["time"].as_str().expect("time"));
                let Some(lat) = v["lat"].as_f64() else {
                    continue;
                };
                let e = epoch_at(&log, tod);
                if check_date {
                    assert_eq!(civil_from_timestamp(e.t), date, "date at {tod}");
                }
                assert!(
                    (e.lat_deg.unwrap() - lat).abs() <= 5.1e-10,
                    "lat {:?} vs {lat}",
                    e.lat_deg
                );
                let lon = v["lon"].as_f64().expect("lon");
                assert!(
                    (e.lon_deg.unwrap() - lon).abs() <= 5.1e-10,
                    "lon {:?} vs {lon}",
                    e.lon_deg
                );
                if let Some(alt) = v["altMSL"].as_f64() {
                    assert!((e.alt_msl_m.expect("alt") - alt).abs() <= 5.1e-4, "alt");
                }
                c.positions += 1;
                if seen.contains("RMC") || seen.contains("VTG") {
                    if let Some(speed) = v["speed"].as_f64() {
                        let ours = e.speed_mps.expect("speed");
                        assert!(
                            (ours - speed).abs() <= 5.1e-4,
                            "speed {ours} vs {speed} at {tod}"
                        );
                        c.speeds += 1;
                    }
                    if let Some(track) = v["track"].as_f64() {
                        assert!(
                            (e.course_deg.expect("course") - track).abs() <= 5.1e-5,
                            "track"
                        );
                        c.tracks += 1;
                    }
                }
            }
            Some("ATT") => {
                let h = v["heading"].as_f64().expect("heading");
                let e = epoch_at(&log, epoch_tod.expect("epoch before ATT"));
                assert!(
                    (e.heading_deg.expect("heading") - h).abs() <= 5.1e-4,
                    "heading"
                );
                c.headings += 1;
            }
            Some("GST") => {
                let (date, tod) = gpsd_time(v["time"].as_str().expect("time"));
                let e = log
                    .epochs
                    .iter()
                    .find(|e| time_of_day_ns(e.t) == tod)
                    .expect("GST epoch");
                if check_date {
                    assert_eq!(civil_from_timestamp(e.t), date);
                }
                for (ours, key) in [
                    (e.gst_rms, "rms"),
                    (e.std_lat_m, "lat"),
                    (e.std_lon_m, "lon"),
                    (e.std_alt_m, "alt"),
                ] {
                    let want = v[key].as_f64().expect(key);
                    assert!((ours.expect(key) - want).abs() <= 5.1e-4, "GST {key}");
                }
                c.gsts += 1;
            }
            _ => {}
        }
    }
    (log, c)
}

#[test]
fn oxts_rst39_matches_gpsd_with_dates_from_rmc_and_zda() {
    // gpsd's .chk says 2033-10-05 (GPS week rollover); RMC and ZDA say 2014-02-19.
    let (log, c) = compare("rst39.log", false);
    assert_eq!(c.positions, 43);
    assert!(
        c.speeds >= 1 && c.tracks >= 1,
        "speeds {} tracks {}",
        c.speeds,
        c.tracks
    );
    assert_eq!(c.headings, 4);
    for e in &log.epochs {
        assert_eq!(civil_from_timestamp(e.t), (2014, 2, 19));
    }
    assert_eq!(log.report.decoded.get("PASHR"), Some(&100));
    assert_eq!(log.report.decoded.get("GGA"), Some(&40));
    assert_eq!(log.report.checksum_errors, 0);
    // 10 Hz GGA positions, no gap.
    assert!(log.report.gaps.is_empty(), "{:?}", log.report.gaps);
    // PASHR heading epochs at 25 Hz between the fixes carry the heading too.
    assert!(
        log.epochs
            .iter()
            .filter(|e| e.heading_deg.is_some())
            .count()
            >= 100
    );
}

#[test]
fn ublox_f9p_matches_gpsd_including_gst_and_dates() {
    let (log, c) = compare("ublox-zed-f9p-nmea.log", true);
    assert!(c.positions >= 29, "{}", c.positions);
    assert!(c.speeds >= 29, "{}", c.speeds);
    assert_eq!(c.gsts, 29);
    assert_eq!(log.report.decoded.get("ZDA"), Some(&29));
    assert!(log.report.unsupported.get("GSV").copied().unwrap_or(0) > 600);
    assert!(log.report.gaps.is_empty());
}

#[test]
fn sirf_binary_capture_is_counted_as_garbage_not_decoded() {
    // bu303-moving.log is SiRF binary, not NMEA (gpsd's .chk NMEA is gpsd's own re-encoding).
    let log = gnss::read_nmea(
        shared_data("gnss/bu303-moving.log").expect("log"),
        &NmeaConfig::default(),
    )
    .expect("read");
    assert!(log.epochs.is_empty());
    assert!(log.report.garbage_lines > 0, "{:?}", log.report);
    assert!(log.report.comments >= 10, "{:?}", log.report);
}
