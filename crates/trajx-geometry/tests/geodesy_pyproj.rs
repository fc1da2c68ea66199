//! Geodesy checked against an independent implementation: PROJ through pyproj, run in the
//! test Python (`crates/trajx-geometry/requirements.txt`).

use std::io::Write;
use std::process::{Command, Stdio};

use trajx_geometry::{Hemisphere, Wgs84, geodetic_to_ecef, wgs84_to_utm};

#[test]
fn utm_and_ecef_agree_with_proj_to_a_millimetre() {
    let python = trajx_core::support::test_python().expect("test python");
    let script =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/pyproj_reference.py");
    // A deterministic spread over the UTM range: every zone's whole width, both hemispheres.
    let mut pts = Vec::new();
    let mut lat = -79.5;
    let mut k = 0u32;
    while lat < 84.0 {
        let lon = -179.7 + f64::from(k * 37 % 3597) * 0.1;
        pts.push(Wgs84::new(lat, lon, f64::from(k % 7) * 100.0 - 50.0).unwrap());
        lat += 0.37;
        k += 1;
    }
    // The OTVision site (Germany, zone 32N) at high density.
    for i in 0..50 {
        pts.push(
            Wgs84::new(
                51.1 + f64::from(i) * 1e-3,
                10.6 + f64::from(i) * 2e-3,
                300.0,
            )
            .unwrap(),
        );
    }
    let utm: Vec<_> = pts.iter().map(|p| wgs84_to_utm(p).unwrap()).collect();
    let input: Vec<serde_json::Value> = pts
        .iter()
        .zip(&utm)
        .map(|(p, u)| {
            serde_json::json!({"lat_deg": p.lat_deg, "lon_deg": p.lon_deg, "height_m": p.height_m,
                "zone": u.zone, "south": u.hemisphere == Hemisphere::South})
        })
        .collect();
    let mut child = Command::new(python)
        .arg(script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn python");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(serde_json::to_string(&input).unwrap().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "pyproj script failed (is pyproj installed? see requirements.txt): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reference: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(reference.len(), pts.len());
    let (mut worst_utm, mut worst_ecef) = (0.0f64, 0.0f64);
    for ((p, u), r) in pts.iter().zip(&utm).zip(&reference) {
        let de = u.easting_m - r["easting_m"].as_f64().unwrap();
        let dn = u.northing_m - r["northing_m"].as_f64().unwrap();
        worst_utm = worst_utm.max(de.hypot(dn));
        let x = geodetic_to_ecef(p);
        let rx: Vec<f64> = r["ecef_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let d = ((x[0] - rx[0]).powi(2) + (x[1] - rx[1]).powi(2) + (x[2] - rx[2]).powi(2)).sqrt();
        worst_ecef = worst_ecef.max(d);
    }
    eprintln!(
        "worst difference to PROJ over {} points: UTM {worst_utm:.3e} m, ECEF {worst_ecef:.3e} m",
        pts.len()
    );
    assert!(
        worst_utm < 1e-3,
        "worst UTM difference to PROJ {worst_utm} m over {} points",
        pts.len()
    );
    assert!(
        worst_ecef < 1e-3,
        "worst ECEF difference to PROJ {worst_ecef} m"
    );
}
