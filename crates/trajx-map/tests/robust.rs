//! Never panic on input: random numbers in every numeric attribute of a small but complete
//! OpenDRIVE road (negative, huge, zero widths and lengths, extreme curvatures), then parse,
//! index, look up and build the drawing geometry.

use proptest::prelude::*;
use trajx_map::render::{lane_polygons, mark_lines};
use trajx_map::{Map, MapError, Side, parse_str};

fn num() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1e3..1e3f64,
        -1.0..1.0f64,
        Just(0.0),
        Just(-1e9),
        Just(1e9),
        Just(1e-300),
    ]
}

fn doc(v: &[f64]) -> String {
    format!(
        r#"<OpenDRIVE><header revMajor="1" revMinor="6"/>
<road id="r" length="{l}" junction="-1">
 <link><successor elementType="junction" elementId="j"/></link>
 <planView>
  <geometry s="0" x="{x}" y="{y}" hdg="{h}" length="{g1}"><spiral curvStart="{k0}" curvEnd="{k1}"/></geometry>
  <geometry s="{g1}" x="{x}" y="{y}" hdg="{h}" length="{g2}"><arc curvature="{k0}"/></geometry>
  <geometry s="{s3}" x="0" y="0" hdg="0" length="{g2}"><paramPoly3 aU="0" bU="{k1}" cU="{w}" dU="0" aV="0" bV="0" cV="{k0}" dV="{w}" pRange="normalized"/></geometry>
  <geometry s="{s4}" x="1" y="1" hdg="1" length="{g1}"><poly3 a="{w}" b="{k1}" c="{k0}" d="0"/></geometry>
 </planView>
 <elevationProfile><elevation s="0" a="{w}" b="{k0}" c="0" d="0"/></elevationProfile>
 <lanes>
  <laneOffset s="0" a="{o}" b="{k1}" c="0" d="0"/>
  <laneSection s="0">
   <left><lane id="1" type="sidewalk"><width sOffset="0" a="{w}" b="{k0}" c="0" d="0"/><roadMark sOffset="0" type="solid solid"/></lane></left>
   <center><lane id="0" type="none"><roadMark sOffset="0" type="broken" width="{w}"/></lane></center>
   <right><lane id="-1" type="driving"><width sOffset="0" a="{w2}" b="0" c="{k1}" d="0"/><roadMark sOffset="{s3}" type="broken"/></lane></right>
  </laneSection>
  <laneSection s="{s3}">
   <right><lane id="-1" type="driving"><width sOffset="0" a="{w2}" b="0" c="0" d="0"/></lane></right>
  </laneSection>
 </lanes>
</road>
<junction id="j"><connection id="0" incomingRoad="r" connectingRoad="r" contactPoint="start"><laneLink from="-1" to="-1"/></connection></junction>
</OpenDRIVE>"#,
        l = v[0],
        x = v[1],
        y = v[2],
        h = v[3],
        g1 = v[4],
        g2 = v[5],
        k0 = v[6],
        k1 = v[7],
        w = v[8],
        w2 = v[9],
        o = v[10],
        s3 = v[11],
        s4 = v[12],
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 120, ..ProptestConfig::default() })]

    #[test]
    fn random_numbers_never_panic(v in proptest::collection::vec(num(), 13), q in proptest::collection::vec(num(), 8)) {
        let text = doc(&v);
        match parse_str(&text) {
            Err(MapError::Malformed { line, column, .. }) => prop_assert!(line >= 1 && column >= 1),
            Err(e) => prop_assert!(false, "unexpected error {e}"),
            Ok(d) => {
                let map = Map::new(d);
                for p in q.chunks(2) {
                    let _ = map.locate([p[0], p[1]]);
                    let _ = map.locate_with_heading([p[0], p[1]], Some(p[1]));
                }
                let road = &map.roads()[0];
                for s in [-1.0, 0.0, 0.5 * road.length_m, road.length_m, 1e12] {
                    let _ = road.lane_at(s, 0.3);
                    let _ = road.side_width(s, Side::Left);
                    let _ = road.point_at(s, -1.0);
                }
                let _ = lane_polygons(&map, 5.0);
                let _ = mark_lines(&map, 5.0);
            }
        }
    }
}

#[test]
fn negative_road_length_is_reported() {
    let text = r#"<OpenDRIVE><road id="x" length="-5"><planView><geometry s="0" x="0" y="0" hdg="0" length="1"><line/></geometry></planView></road></OpenDRIVE>"#;
    assert!(
        matches!(parse_str(text), Err(MapError::Malformed { element, .. }) if element == "road")
    );
}
