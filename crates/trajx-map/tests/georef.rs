//! Map frame <-> WGS84 through the geoReference, checked against PROJ (pyproj) in the test
//! Python.

use std::process::Command;

use trajx_core::support::{shared_data, test_python};
use trajx_geometry::geodesy::Wgs84;
use trajx_map::model::HeaderOffset;
use trajx_map::{GeoReference, Map, MapError, Projection};

fn load(name: &str) -> Map {
    let p = shared_data(&format!("opendrive/{name}"))
        .expect("the shared OpenDRIVE maps must be present");
    Map::from_file(p).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Points spread over a map: the start of every tenth road.
fn sample_points(map: &Map) -> Vec<[f64; 2]> {
    map.roads()
        .iter()
        .step_by(10)
        .flat_map(|r| [r.point_at(0.0, 0.0), r.point_at(r.length_m, 3.0)])
        .collect()
}

#[test]
fn shipped_geo_references_are_read() {
    let town = load("Town04.xodr").geo_reference().expect("Town04 has one");
    assert_eq!(
        town.projection,
        Projection::TransverseMercator {
            lat_0_deg: 49.0,
            lon_0_deg: 8.0,
            k_0: 1.0,
            x_0_m: 0.0,
            y_0_m: 0.0
        }
    );
    let e6 = load("e6mini.xodr").geo_reference().expect("e6mini has one");
    assert_eq!(
        e6.projection,
        Projection::Utm {
            zone: 32,
            south: false
        }
    );
    assert!(matches!(
        load("highway_exit.xodr").geo_reference(),
        Err(MapError::GeoReference { .. })
    ));
    assert!(matches!(
        GeoReference::parse("+proj=lcc +lat_1=48 +lon_0=10", HeaderOffset::default()),
        Err(MapError::GeoReference { detail, .. }) if detail.contains("lcc")
    ));
    assert!(matches!(
        GeoReference::parse(
            "+proj=tmerc +lat_0=1 +lon_0=2 +ellps=bessel",
            HeaderOffset::default()
        ),
        Err(MapError::GeoReference { .. })
    ));
    // the origin of Town04 is the projection origin
    let o = town.wgs84_from_map([0.0, 0.0]).expect("converts");
    assert!(
        (o.lat_deg - 49.0).abs() < 1e-12 && (o.lon_deg - 8.0).abs() < 1e-12,
        "{o:?}"
    );
}

#[test]
fn wgs84_round_trips() {
    let offset = HeaderOffset {
        x_m: 4_501_234.5,
        y_m: -5_300_987.25,
        z_m: 0.0,
        hdg_rad: 0.3,
    };
    let g = GeoReference::parse(
        "+proj=tmerc +lat_0=48.1 +lon_0=11.5 +k=0.9999 +x_0=4500000 +y_0=-5300000 +ellps=GRS80",
        offset,
    )
    .expect("parses");
    for p in [[0.0, 0.0], [1500.0, -2500.0], [-8000.0, 12000.0]] {
        let w = g.wgs84_from_map(p).expect("to wgs84");
        let q = g.map_from_wgs84(&w).expect("back");
        assert!(
            (p[0] - q[0]).abs() < 1e-6 && (p[1] - q[1]).abs() < 1e-6,
            "{p:?} -> {w:?} -> {q:?}"
        );
    }
    let w = Wgs84::new(-33.9, 151.2, 0.0).expect("valid");
    let g = GeoReference::parse(
        "+proj=utm +zone=56 +south +datum=WGS84",
        HeaderOffset::default(),
    )
    .expect("parses");
    let m = g.map_from_wgs84(&w).expect("to map");
    let back = g.wgs84_from_map(m).expect("back");
    assert!((back.lat_deg - w.lat_deg).abs() < 1e-10 && (back.lon_deg - w.lon_deg).abs() < 1e-10);
}

#[test]
fn conversions_match_proj() {
    let python = test_python().expect("the test Python (make setup) must be present");
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/py/proj_check.py");
    // (our reference, the same projection spelt out for PROJ, points)
    let town = load("Town04.xodr");
    let e6 = load("e6mini.xodr");
    let custom_offset = HeaderOffset {
        x_m: 650_000.0,
        y_m: 5_400_000.0,
        z_m: 0.0,
        hdg_rad: -0.7,
    };
    let cases: Vec<(GeoReference, String, Vec<[f64; 2]>)> =
        vec![
        (
            town.geo_reference().expect("Town04"),
            // our reading of the VectorZero string, spelt out
            "+proj=tmerc +lat_0=49 +lon_0=8 +k=1 +x_0=0 +y_0=0 +ellps=WGS84".to_owned(),
            sample_points(&town),
        ),
        (
            e6.geo_reference().expect("e6mini"),
            // as written, without the vertical grid PROJ would have to download
            e6.doc()
                .header
                .geo_reference
                .clone()
                .expect("string")
                .replace("+geoidgrids=egm96_15.gtx ", "")
                .replace("+vunits=m ", ""),
            sample_points(&e6),
        ),
        (
            GeoReference::parse("+proj=utm +zone=32 +ellps=WGS84 +units=m +no_defs", custom_offset)
                .expect("parses"),
            "+proj=utm +zone=32 +ellps=WGS84 +units=m +no_defs".to_owned(),
            sample_points(&town),
        ),
        (
            GeoReference::parse(
                "+proj=tmerc +lat_0=-30 +lon_0=25 +k_0=0.9995 +x_0=300000 +y_0=200000 +datum=WGS84",
                HeaderOffset::default(),
            )
            .expect("parses"),
            "+proj=tmerc +lat_0=-30 +lon_0=25 +k_0=0.9995 +x_0=300000 +y_0=200000 +datum=WGS84"
                .to_owned(),
            vec![[0.0, 0.0], [300_000.0, 200_000.0], [-250_000.0, 400_000.0], [12.5, -99_000.0]],
        ),
    ];
    let mut json = String::from("[");
    for (i, (g, proj, pts)) in cases.iter().enumerate() {
        if i > 0 {
            json.push(',');
        }
        let pts_json: Vec<String> = pts
            .iter()
            .map(|p| format!("[{:.17e},{:.17e}]", p[0], p[1]))
            .collect();
        json.push_str(&format!(
            "{{\"proj\":{proj:?},\"offset\":[{:.17e},{:.17e},{:.17e}],\"map\":[{}]}}",
            g.offset.x_m,
            g.offset.y_m,
            g.offset.hdg_rad,
            pts_json.join(",")
        ));
    }
    json.push(']');
    let dir = tempfile::tempdir().expect("temp dir");
    let input = dir.path().join("cases.json");
    std::fs::write(&input, json).expect("write cases");
    let out = Command::new(python)
        .arg(&script)
        .arg(&input)
        .output()
        .expect("runs python");
    assert!(
        out.status.success(),
        "pyproj check failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).expect("utf8");
    let got: Vec<Vec<[f64; 2]>> = serde_json::from_str(&text).expect("json from python");
    let mut worst = 0.0_f64;
    for ((g, proj, pts), proj_ll) in cases.iter().zip(&got) {
        for (p, ll) in pts.iter().zip(proj_ll) {
            let w = g.wgs84_from_map(*p).expect("converts");
            // degrees to metres, roughly
            let d_m = ((w.lat_deg - ll[1]) * 111_000.0)
                .hypot((w.lon_deg - ll[0]) * 111_000.0 * w.lat_deg.to_radians().cos());
            worst = worst.max(d_m);
            assert!(
                d_m < 1e-3,
                "{proj}: {p:?} -> ours ({}, {}) vs PROJ ({}, {}): {d_m} m",
                w.lat_deg,
                w.lon_deg,
                ll[1],
                ll[0]
            );
            // and back into the map frame
            let q = g
                .map_from_wgs84(&Wgs84::new(ll[1], ll[0], 0.0).expect("valid"))
                .expect("back");
            assert!(
                (q[0] - p[0]).hypot(q[1] - p[1]) < 1e-3,
                "{proj}: {p:?} back as {q:?}"
            );
        }
    }
    eprintln!("worst difference to PROJ: {worst:.3e} m");
}

/// A Setup frame surveyed in WGS84 lands where its points do through ENU and the projection.
#[test]
fn surveyed_local_frame_to_map() {
    use trajx_geometry::geodesy::LocalEnu;
    let town = load("Town04.xodr").geo_reference().expect("Town04");
    let origin = Wgs84::new(49.0012, 8.0021, 0.0).expect("valid");
    let yaw = 0.5_f64;
    let map_from_setup = town.map_from_local(&origin, yaw).expect("pose");
    let enu = LocalEnu::new(origin);
    let mut worst = 0.0_f64;
    for p in [[0.0, 0.0], [80.0, -30.0], [-150.0, 60.0], [250.0, 10.0]] {
        let (s, c) = yaw.sin_cos();
        let e = [c * p[0] - s * p[1], s * p[0] + c * p[1], 0.0];
        let w = enu.wgs84_from_enu(e).expect("enu to wgs84");
        let direct = town.map_from_wgs84(&w).expect("to map");
        let via_pose = map_from_setup.transform_point(p);
        let d = (direct[0] - via_pose[0]).hypot(direct[1] - via_pose[1]);
        // scale 1 + x^2 / 2R^2 and the curvature of the earth under the ENU plane: < 0.1 mm here
        assert!(d < 1e-4, "{p:?}: {direct:?} vs {via_pose:?} ({d} m)");
        worst = worst.max(d);
    }
    eprintln!("worst local-frame vs direct difference {worst:.3e} m");
}
