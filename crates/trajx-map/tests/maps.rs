//! Parsing and geometry on the real maps of `../shared/data/opendrive/`.

use std::path::PathBuf;

use trajx_core::support::shared_data;
use trajx_map::{GeometryKind, LaneType, Map, Side};

fn map_path(name: &str) -> PathBuf {
    shared_data(&format!("opendrive/{name}")).expect("the shared OpenDRIVE maps must be present")
}

fn load(name: &str) -> Map {
    Map::from_file(map_path(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Every `.xodr` in the shared folder.
fn all_maps() -> Vec<String> {
    let dir = shared_data("opendrive").expect("the shared OpenDRIVE maps must be present");
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("readable")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".xodr"))
        .collect();
    v.sort();
    assert!(v.len() >= 10, "expected the ten shipped maps, found {v:?}");
    v
}

#[test]
fn every_shipped_map_parses_with_its_roads() {
    for name in all_maps() {
        let map = load(&name);
        let doc = map.doc();
        assert!(!doc.roads.is_empty(), "{name}: no roads");
        assert_eq!(doc.header.rev_major, 1, "{name}");
        assert!((4..=7).contains(&doc.header.rev_minor), "{name}");
        for r in &doc.roads {
            assert!(r.length_m > 0.0, "{name} road {}", r.id);
            assert!(!r.lane_sections.is_empty(), "{name} road {}", r.id);
        }
    }
    // counts straight from the files (grep -c)
    let town = load("Town04.xodr");
    assert_eq!(town.doc().roads.len(), 242);
    assert_eq!(town.doc().junctions.len(), 27);
    let conns: usize = town
        .doc()
        .junctions
        .iter()
        .map(|j| j.connections.len())
        .sum();
    assert_eq!(conns, 189);
    assert_eq!(
        town.doc().header.geo_reference.as_deref(),
        Some("+lat_0=4.9000000000000000e+1 +lon_0=8.0000000000000000e+0")
    );
    let e6 = load("e6mini.xodr");
    assert!(
        e6.doc()
            .header
            .geo_reference
            .as_deref()
            .is_some_and(|g| g.starts_with("+proj=utm") && g.contains("+zone=32"))
    );
}

/// The file's own geometries chain: each one ends where the next begins (the authoring tool
/// computed the start points independently, so this checks our line / arc / spiral / paramPoly3
/// evaluation against it).
#[test]
fn geometries_end_where_the_file_starts_the_next() {
    let mut checked = 0;
    let mut worst = (0.0_f64, String::new());
    let mut worst_num = 0.0_f64;
    for name in all_maps() {
        let map = load(&name);
        for r in map.roads() {
            for w in r.plan_view.windows(2) {
                let (a, b) = (&w[0], &w[1]);
                let end = a.eval(b.s_m - a.s_m);
                let d = (end.x_m - b.x_m).hypot(end.y_m - b.y_m);
                let dh = trajx_map_wrap(end.hdg_rad - b.hdg_rad).abs();
                if d > worst.0 {
                    worst = (d, format!("{name} road {} at s={}", r.id, b.s_m));
                }
                // Closed-form pieces (line, arc) are exact, so what they show is the file's
                // own rounding (Town04 has up to ~2 mm); the numerically integrated spirals
                // and paramPoly3 curves must meet to 1 mm.
                let exact = matches!(a.kind, GeometryKind::Line | GeometryKind::Arc { .. });
                let tol = if exact { 5e-3 } else { 1e-3 };
                if !exact {
                    worst_num = worst_num.max(d);
                }
                assert!(
                    d < tol,
                    "{name} road {} s={}: position gap {d} m ({:?})",
                    r.id,
                    b.s_m,
                    a.kind
                );
                assert!(
                    dh < tol,
                    "{name} road {} s={}: heading gap {dh} rad",
                    r.id,
                    b.s_m
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 900, "only {checked} joints");
    eprintln!(
        "worst joint gap {} m at {}; worst after a spiral/paramPoly3 {worst_num} m",
        worst.0, worst.1
    );
}

fn trajx_map_wrap(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    (a + PI).rem_euclid(TAU) - PI
}

/// esmini's own unit-test values (EXPECT_NEAR 1e-3): highway_exit.xodr road 0.
#[test]
fn esmini_highway_exit_lane_widths() {
    let map = load("highway_exit.xodr");
    let road = map.doc().road("0").expect("road 0");
    for (s, w) in [
        (100.0, 0.000),
        (105.0, 0.084),
        (140.0, 2.688),
        (150.0, 3.000),
    ] {
        let got = road.lane_width(s, -3).unwrap_or(0.0);
        assert!((got - w).abs() < 1e-3, "lane -3 at s={s}: {got} vs {w}");
    }
    let got = road.lane_width(80.0, -2).expect("lane -2");
    assert!((got - 3.0).abs() < 1e-3, "lane -2 at s=80: {got}");
}

/// Lane types, road marks, offsets and links as written in the files.
#[test]
fn lane_attributes_and_links_are_read() {
    use trajx_map::model::{ContactPoint, ElementType, RoadMarkColor, RoadMarkType};
    let map = load("four_lanes_with_offset.xodr");
    let road = map.doc().road("1").expect("road 1");
    assert_eq!(road.lane_offsets.len(), 1);
    assert!((road.lane_offsets[0].a - 5.0).abs() < 1e-12);
    let sec = &road.lane_sections[0];
    let ids: Vec<i32> = sec.right.iter().map(|l| l.id).collect();
    assert_eq!(ids, vec![-1, -2, -3, -4]);
    let types: Vec<&LaneType> = sec.right.iter().map(|l| &l.lane_type).collect();
    assert_eq!(
        types,
        vec![
            &LaneType::Shoulder,
            &LaneType::Driving,
            &LaneType::Driving,
            &LaneType::Shoulder
        ]
    );
    assert_eq!(sec.right[1].road_marks[0].mark_type, RoadMarkType::Broken);
    assert_eq!(sec.right[0].road_marks[0].mark_type, RoadMarkType::Solid);
    assert_eq!(sec.right[0].road_marks[0].width_m, Some(0.2));
    assert_eq!(sec.center.as_ref().map(|c| c.id), Some(0));

    // Town04's first road (id 0): links to junctions, yellow centre marks, elevation records
    let town = load("Town04.xodr");
    let r = &town.doc().roads[0];
    assert!(!r.elevation.is_empty());
    let yellow = r
        .lane_sections
        .iter()
        .filter_map(|s| s.center.as_ref())
        .flat_map(|c| &c.road_marks)
        .any(|m| m.color == RoadMarkColor::Yellow);
    assert!(yellow, "Town04 road {} has a yellow centre line", r.id);
    // road 343 (a connecting road of junction 317) runs from the end of road 1
    let r343 = town.doc().road("343").expect("road 343");
    assert_eq!(r343.junction.as_deref(), Some("317"));
    let pred = r343.predecessor.as_ref().expect("predecessor");
    assert_eq!(
        (
            pred.element_type,
            pred.element_id.as_str(),
            pred.contact_point
        ),
        (ElementType::Road, "1", Some(ContactPoint::End))
    );
    let j = town
        .doc()
        .junctions
        .iter()
        .find(|j| j.id == "317")
        .expect("junction 317");
    assert!(j.connections.iter().any(|c| c.target_road() == "343"));
    // lane links inside connections
    assert!(
        town.doc()
            .junctions
            .iter()
            .flat_map(|j| &j.connections)
            .any(|c| !c.lane_links.is_empty())
    );
}

/// esmini's own unit-test values: four_lanes_with_offset.xodr road 1.
#[test]
fn esmini_four_lanes_with_offset() {
    let map = load("four_lanes_with_offset.xodr");
    let road = map.doc().road("1").expect("road 1");
    assert!((road.side_width(1.0, Side::Right) - 10.0).abs() < 1e-9);
    assert!(road.side_width(1.0, Side::Left).abs() < 1e-9);
    let center = road.lane_center_t(1.0, -4).expect("lane -4");
    let on = road.point_at(1.0, center - 0.9);
    let off = road.point_at(1.0, center - 1.1);
    let loc = map.locate(on).expect("offset -0.9 lies on the road");
    assert_eq!((map.road_id(&loc), loc.lane_id), ("1", -4));
    assert!((loc.s_m - 1.0).abs() < 1e-9 && (loc.offset_from_center_m + 0.9).abs() < 1e-9);
    assert!(map.locate(off).is_none(), "offset -1.1 lies off the road");
    assert!(road.lane_at(1.0, center - 1.1).is_none());
}

/// OpenDRIVE 1.7 direct junction (esmini's `direct_junction_simple.xodr`): junction 4 has no
/// connecting roads; its connections name a `linkedRoad`. Road 1's lanes -1 and -2 continue on
/// road 2's lanes -1 and -2, and its lane -3 on road 3's lane -1, as the file says.
#[test]
fn direct_junction_lane_links_lead_from_road_1_to_roads_2_and_3() {
    use trajx_map::model::{ConnectionTarget, ContactPoint, JunctionType};
    let map = load("direct_junction_simple.xodr");
    let doc = map.doc();
    assert_eq!((doc.header.rev_major, doc.header.rev_minor), (1, 7));
    let j = doc.junction("4").expect("junction 4");
    assert_eq!(j.junction_type, JunctionType::Direct);
    assert_eq!(j.connections.len(), 2);
    assert!(
        j.connections
            .iter()
            .all(|c| matches!(c.target, ConnectionTarget::LinkedRoad(_)) && c.incoming_road == "1")
    );
    let next = |lane| doc.lane_continuations("1", lane, ContactPoint::End);
    assert_eq!(next(-1), vec![("2", -1)]);
    assert_eq!(next(-2), vec![("2", -2)]);
    assert_eq!(next(-3), vec![("3", -1)]);
    assert!(next(-4).is_empty(), "road 1 has no lane -4 link");
    // Roads 2 and 3 start at the junction; nothing continues past road 1's start.
    assert!(
        doc.lane_continuations("1", -1, ContactPoint::Start)
            .is_empty()
    );
    // The map is usable: a point on road 2 is located on road 2.
    let r2 = doc.road("2").expect("road 2");
    let p = r2.point_at(50.0, r2.lane_center_t(50.0, -1).expect("lane -1"));
    let loc = map.locate(p).expect("on the map");
    assert_eq!((map.road_id(&loc), loc.lane_id), ("2", -1));
}

/// A licence comment before the XML declaration (XML forbids it; pugixml, which
/// libOpenDRIVE uses, accepts it): read with a warning, and positions stay those of the file.
#[test]
fn a_declaration_after_a_comment_is_read() {
    let text = std::fs::read_to_string(map_path("straight_500m.xodr")).expect("readable");
    let body = text
        .trim_start()
        .strip_prefix("<?xml")
        .map_or(text.as_str(), |rest| {
            &rest[rest.find("?>").expect("declaration end") + 2..]
        });
    let late = format!(
        "<!-- SPDX-License-Identifier: MPL-2.0 -->\n<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{body}"
    );
    let direct = trajx_map::parse_str(&text).expect("original parses");
    let late_doc = trajx_map::parse_str(&late).expect("a declaration after a comment is read");
    assert_eq!(direct, late_doc);
    // A declaration after an element is still an error.
    let after_root = format!("{body}\n<?xml version=\"1.0\"?>");
    assert!(trajx_map::parse_str(&after_root).is_err());
    // Broken markup in the file after the blanked declaration reports the file's own line.
    let broken = "<!-- c -->\n<?xml version=\"1.0\"?>\n<OpenDRIVE><header/>\n<road id=\"1\" length=\"x\"/></OpenDRIVE>";
    match trajx_map::parse_str(broken) {
        Err(trajx_map::MapError::Malformed { line, .. }) => assert_eq!(line, 4),
        other => panic!("expected a malformed road on line 4, got {other:?}"),
    }
}
