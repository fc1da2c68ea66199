//! The frames on a real GNSS/INS log (gpsd's OxTS capture `rst39.log`: 10 Hz GGA, 1 Hz RMC,
//! HDT and 25 Hz PASHR heading, a car turning left at about 4.6 m/s).

use trajx_core::support::shared_data;
use trajx_eval::frames::{AntennaOffset, SetupPose, reference_from_gnss};
use trajx_eval::gnss::{NmeaConfig, read_nmea};

const POSE: SetupPose = SetupPose {
    lat_deg: 42.0955,
    lon_deg: -88.0341,
    height_m: 188.0,
    boresight_heading_deg: 60.0,
    antenna_in_setup_m: [0.0; 3],
};

/// At the RMC epochs the front-centre velocity built from speed, course and the rigid-body
/// lever arm agrees with the derivative of the front-centre positions (built from 10 Hz GGA and
/// the HDT / PASHR heading). The lever-arm term is several times the tolerance there, so a wrong
/// sign or a missing yaw-rate term would fail.
#[test]
fn front_centre_velocity_is_the_derivative_of_front_centre_position() {
    let log = read_nmea(
        shared_data("gnss/rst39.log").expect("log"),
        &NmeaConfig::default(),
    )
    .unwrap();
    let antenna = AntennaOffset {
        forward_m: -3.0,
        left_m: 0.5,
    };
    let r = reference_from_gnss(&log, &POSE, &antenna).unwrap();
    let s = &r.samples;
    assert_eq!(s.len(), 41); // 40 GGA epochs and the RMC-only epoch before them
    let rmc_times: Vec<_> = log
        .positions()
        .filter(|e| e.speed_mps.is_some() && e.course_deg.is_some())
        .map(|e| e.t)
        .collect();
    assert_eq!(rmc_times.len(), 4);
    let mut checked = 0;
    for t in rmc_times {
        let k = s.iter().position(|p| p.t == t).unwrap();
        if k == 0 || k + 1 >= s.len() {
            continue;
        }
        let dt = s[k + 1].t.secs_since(s[k - 1].t);
        let fd = [
            (s[k + 1].position_m[0] - s[k - 1].position_m[0]) / dt,
            (s[k + 1].position_m[1] - s[k - 1].position_m[1]) / dt,
        ];
        let v = s[k].velocity_mps;
        let dv = (fd[0] - v[0]).hypot(fd[1] - v[1]);
        // Yaw rate from the heading and the lever arm it moves the velocity by.
        let rate = (s[k + 1].heading_rad - s[k - 1].heading_rad) / dt;
        let lever = rate.abs() * antenna.forward_m.hypot(antenna.left_m);
        println!(
            "t {t}: |v| {:.3} m/s, |fd - v| {dv:.3} m/s, lever-arm term {lever:.3} m/s",
            v[0].hypot(v[1])
        );
        assert!(dv < 0.15, "front-centre velocity off by {dv} m/s");
        assert!(
            lever > 0.6,
            "the case must exercise the lever arm ({lever} m/s)"
        );
        checked += 1;
    }
    assert!(checked >= 2);
}

/// The reference lies where the log says: the antenna positions 0.3 s apart are the GGA
/// positions' ENU distance apart, and the track runs along the log's course.
#[test]
fn reference_spacing_matches_the_log() {
    let log = read_nmea(
        shared_data("gnss/rst39.log").expect("log"),
        &NmeaConfig::default(),
    )
    .unwrap();
    let r = reference_from_gnss(&log, &POSE, &AntennaOffset::default()).unwrap();
    let s = &r.samples;
    let travelled: f64 = s
        .windows(2)
        .map(|w| {
            (w[1].position_m[0] - w[0].position_m[0]).hypot(w[1].position_m[1] - w[0].position_m[1])
        })
        .sum();
    let secs = s.last().unwrap().t.secs_since(s[0].t);
    let mean_speed = travelled / secs;
    // gpsd: 4.5-5.3 m/s over the capture.
    assert!((4.3..5.5).contains(&mean_speed), "{mean_speed}");
    // Heading from HDT/PASHR rises from about 11 to about 75 degrees (a left turn): in Setup
    // (boresight 60 deg) that is about +49 to -15 degrees.
    let first = s[0].heading_rad.to_degrees();
    let last = s.last().unwrap().heading_rad.to_degrees();
    assert!((first - (60.0 - 10.5)).abs() < 2.0, "{first}");
    assert!((last - (60.0 - 75.5)).abs() < 3.0, "{last}");
}
