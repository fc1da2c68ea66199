//! The parsed OpenDRIVE document: plain data, as close to the file as is useful.
//!
//! Every length is metres, every angle radians, `s` is the distance along a road's reference
//! line from the road's start. Polynomials are stored with the `s` (or `sOffset`) they start at;
//! they are evaluated in the local coordinate `ds = s - start`.

use serde::{Deserialize, Serialize};

use crate::curve::Geometry;

/// A whole OpenDRIVE file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OpenDrive {
    /// The `<header>`.
    pub header: Header,
    /// The `<road>`s in file order.
    pub roads: Vec<Road>,
    /// The `<junction>`s in file order.
    pub junctions: Vec<Junction>,
}

impl OpenDrive {
    /// The road with OpenDRIVE id `id`.
    #[must_use]
    pub fn road(&self, id: &str) -> Option<&Road> {
        self.roads.iter().find(|r| r.id == id)
    }

    /// The junction with OpenDRIVE id `id`.
    #[must_use]
    pub fn junction(&self, id: &str) -> Option<&Junction> {
        self.junctions.iter().find(|j| j.id == id)
    }

    /// The lanes a vehicle in lane `lane_id` of road `road_id` continues on past the road's
    /// `end` ([`ContactPoint::End`]: its successor; [`ContactPoint::Start`]: its predecessor),
    /// as `(road id, lane id)`.
    ///
    /// Through a road link, the lane's own `<link>` of the first or last lane section names the
    /// lane. Through a junction, the junction's connections from this road are followed: in a
    /// default junction to a lane of the connecting road, in a direct junction (OpenDRIVE 1.7)
    /// straight to a lane of the linked road. Unknown roads, junctions or lanes give nothing.
    #[must_use]
    pub fn lane_continuations(
        &self,
        road_id: &str,
        lane_id: i32,
        end: ContactPoint,
    ) -> Vec<(&str, i32)> {
        let Some(road) = self.road(road_id) else {
            return Vec::new();
        };
        let link = match end {
            ContactPoint::End => road.successor.as_ref(),
            ContactPoint::Start => road.predecessor.as_ref(),
        };
        let Some(link) = link else {
            return Vec::new();
        };
        match link.element_type {
            ElementType::Junction => self
                .junction(&link.element_id)
                .into_iter()
                .flat_map(|j| &j.connections)
                .filter(|c| c.incoming_road == road_id)
                .flat_map(|c| {
                    c.lane_links
                        .iter()
                        .filter(move |(from, _)| *from == lane_id)
                        .map(move |(_, to)| (c.target_road(), *to))
                })
                .collect(),
            ElementType::Road => {
                let section = match end {
                    ContactPoint::End => road.lane_sections.len().saturating_sub(1),
                    ContactPoint::Start => 0,
                };
                let Some(lane) = road.lane(section, lane_id) else {
                    return Vec::new();
                };
                let ids = match end {
                    ContactPoint::End => &lane.successors,
                    ContactPoint::Start => &lane.predecessors,
                };
                ids.iter()
                    .map(|id| (link.element_id.as_str(), *id))
                    .collect()
            }
        }
    }
}

/// The `<header>` element.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    /// `revMajor` (1 for every supported file).
    pub rev_major: u32,
    /// `revMinor` (4 to 7 supported; others are read the same way).
    pub rev_minor: u32,
    /// `name`, empty when absent.
    pub name: String,
    /// `vendor`, empty when absent.
    pub vendor: String,
    /// The text of `<geoReference>` (a PROJ string), trimmed, when present.
    pub geo_reference: Option<String>,
    /// The `<offset>` element (OpenDRIVE 1.6+), when present.
    pub offset: Option<HeaderOffset>,
}

/// The header `<offset>` (OpenDRIVE 1.6+): a map point goes to projected coordinates by a
/// rotation by `hdg_rad` followed by adding `(x_m, y_m, z_m)` (see [`crate::GeoReference`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HeaderOffset {
    /// Offset along the projected x (easting), metres.
    pub x_m: f64,
    /// Offset along the projected y (northing), metres.
    pub y_m: f64,
    /// Offset in height, metres.
    pub z_m: f64,
    /// Rotation, radians.
    pub hdg_rad: f64,
}

/// A cubic `a + b ds + c ds^2 + d ds^3`, valid from `start_m` on.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Cubic {
    /// Where it starts (`s` or `sOffset`), metres.
    pub start_m: f64,
    /// Constant term.
    pub a: f64,
    /// Linear term.
    pub b: f64,
    /// Quadratic term.
    pub c: f64,
    /// Cubic term.
    pub d: f64,
}

impl Cubic {
    /// Value at `ds` (local coordinate, metres from `start_m`).
    #[must_use]
    #[inline]
    pub fn value(&self, ds: f64) -> f64 {
        self.a + ds * (self.b + ds * (self.c + ds * self.d))
    }

    /// Derivative with respect to `ds` at `ds`.
    #[must_use]
    #[inline]
    pub fn slope(&self, ds: f64) -> f64 {
        self.b + ds * (2.0 * self.c + ds * 3.0 * self.d)
    }
}

/// The value and slope of a piecewise cubic record list at `s`: the last record whose start is
/// `<= s` (the first when `s` lies before all). `(0, 0)` for an empty list.
#[must_use]
#[inline]
pub fn eval_records(records: &[Cubic], s: f64) -> (f64, f64) {
    let i = records.partition_point(|r| r.start_m <= s);
    let r = match i {
        0 => match records.first() {
            Some(r) => r,
            None => return (0.0, 0.0),
        },
        _ => &records[i - 1],
    };
    let ds = s - r.start_m;
    (r.value(ds), r.slope(ds))
}

/// Like [`eval_records`], but at a record's start it takes the record before (the limit from
/// the left). Used at the end of a lane section, where some tools (RoadRunner) start a new lane
/// offset with a jump exactly at the next section's start.
#[must_use]
#[inline]
pub fn eval_records_left(records: &[Cubic], s: f64) -> (f64, f64) {
    let i = records.partition_point(|r| r.start_m < s);
    let r = match i {
        0 => match records.first() {
            Some(r) => r,
            None => return (0.0, 0.0),
        },
        _ => &records[i - 1],
    };
    let ds = s - r.start_m;
    (r.value(ds), r.slope(ds))
}

/// Traffic rule of a road.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum TrafficRule {
    /// Right-hand traffic (the default): right lanes (negative ids) run along the reference line.
    #[default]
    RightHand,
    /// Left-hand traffic: left lanes (positive ids) run along the reference line.
    LeftHand,
}

/// What a road link points at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ElementType {
    /// Another road.
    Road,
    /// A junction.
    Junction,
}

/// Which end of a road.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ContactPoint {
    /// `s = 0`.
    Start,
    /// `s = length`.
    End,
}

/// A road's `<predecessor>` or `<successor>`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RoadLink {
    /// Road or junction.
    pub element_type: ElementType,
    /// The id of the road or junction.
    pub element_id: String,
    /// Which end of the linked road (roads only).
    pub contact_point: Option<ContactPoint>,
}

/// A `<road>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Road {
    /// `id`.
    pub id: String,
    /// `name`, empty when absent.
    pub name: String,
    /// `length`, metres.
    pub length_m: f64,
    /// `junction`: the id of the junction this road belongs to, `None` for `-1`.
    pub junction: Option<String>,
    /// `rule`.
    pub rule: TrafficRule,
    /// `<link><predecessor>`.
    pub predecessor: Option<RoadLink>,
    /// `<link><successor>`.
    pub successor: Option<RoadLink>,
    /// `<planView>` geometries sorted by `s`.
    pub plan_view: Vec<Geometry>,
    /// `<elevationProfile><elevation>` records sorted by `s` (z of the reference line).
    pub elevation: Vec<Cubic>,
    /// `<lanes><laneOffset>` records sorted by `s` (lateral shift of the centre lane).
    pub lane_offsets: Vec<Cubic>,
    /// `<lanes><laneSection>`s sorted by `s`.
    pub lane_sections: Vec<LaneSection>,
}

/// A `<laneSection>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaneSection {
    /// Start, metres along the road.
    pub s_m: f64,
    /// End, metres along the road (the next section's start or the road's length).
    pub s_end_m: f64,
    /// Left lanes, sorted from the centre out (ids 1, 2, ...).
    pub left: Vec<Lane>,
    /// The centre lane (id 0), when the file has one; it carries the centre road marks.
    pub center: Option<Lane>,
    /// Right lanes, sorted from the centre out (ids -1, -2, ...).
    pub right: Vec<Lane>,
}

/// Lane types of OpenDRIVE 1.4-1.7.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[expect(
    missing_docs,
    reason = "the variants are the OpenDRIVE standard's own names, documented there"
)]
pub enum LaneType {
    Driving,
    Shoulder,
    Border,
    Sidewalk,
    Stop,
    None,
    Restricted,
    Parking,
    Median,
    Biking,
    Curb,
    Entry,
    Exit,
    OnRamp,
    OffRamp,
    ConnectingRamp,
    Bidirectional,
    Tram,
    Rail,
    Walking,
    /// Any other value, as written.
    Other(String),
}

impl LaneType {
    /// From the `type` attribute (case-insensitive).
    #[must_use]
    pub fn from_attr(s: &str) -> Self {
        match s.to_ascii_lowercase().as_str() {
            "driving" => Self::Driving,
            "shoulder" => Self::Shoulder,
            "border" => Self::Border,
            "sidewalk" => Self::Sidewalk,
            "stop" => Self::Stop,
            "none" => Self::None,
            "restricted" => Self::Restricted,
            "parking" => Self::Parking,
            "median" => Self::Median,
            "biking" => Self::Biking,
            "curb" => Self::Curb,
            "entry" => Self::Entry,
            "exit" => Self::Exit,
            "onramp" => Self::OnRamp,
            "offramp" => Self::OffRamp,
            "connectingramp" => Self::ConnectingRamp,
            "bidirectional" => Self::Bidirectional,
            "tram" => Self::Tram,
            "rail" => Self::Rail,
            "walking" => Self::Walking,
            _ => Self::Other(s.to_owned()),
        }
    }

    /// Whether vehicles drive on it (driving, entry, exit, ramps, bidirectional).
    #[must_use]
    pub fn is_drivable(&self) -> bool {
        matches!(
            self,
            Self::Driving
                | Self::Entry
                | Self::Exit
                | Self::OnRamp
                | Self::OffRamp
                | Self::ConnectingRamp
                | Self::Bidirectional
        )
    }
}

/// A `<lane>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lane {
    /// `id`: 0 centre, positive left, negative right.
    pub id: i32,
    /// `type`.
    pub lane_type: LaneType,
    /// `<width>` records sorted by `sOffset` (relative to the section start).
    pub widths: Vec<Cubic>,
    /// `<roadMark>`s sorted by `sOffset` (relative to the section start).
    pub road_marks: Vec<RoadMark>,
    /// `<link><predecessor id>`s.
    pub predecessors: Vec<i32>,
    /// `<link><successor id>`s.
    pub successors: Vec<i32>,
}

impl Lane {
    /// Width and its slope `d width / d s` at `ds` metres from the section start.
    #[must_use]
    #[inline]
    pub fn width_at(&self, ds: f64) -> (f64, f64) {
        eval_records(&self.widths, ds)
    }
}

/// Road-mark line types.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[expect(
    missing_docs,
    reason = "the variants are the OpenDRIVE standard's own names, documented there"
)]
pub enum RoadMarkType {
    None,
    Solid,
    Broken,
    SolidSolid,
    SolidBroken,
    BrokenSolid,
    BrokenBroken,
    BottsDots,
    Grass,
    Curb,
    Edge,
    Custom,
    /// Any other value, as written.
    Other(String),
}

impl RoadMarkType {
    /// From the `type` attribute (case-insensitive; `"solid solid"` etc. with a space).
    #[must_use]
    pub fn from_attr(s: &str) -> Self {
        match s.to_ascii_lowercase().as_str() {
            "none" => Self::None,
            "solid" => Self::Solid,
            "broken" => Self::Broken,
            "solid solid" => Self::SolidSolid,
            "solid broken" => Self::SolidBroken,
            "broken solid" => Self::BrokenSolid,
            "broken broken" => Self::BrokenBroken,
            "botts dots" => Self::BottsDots,
            "grass" => Self::Grass,
            "curb" => Self::Curb,
            "edge" => Self::Edge,
            "custom" => Self::Custom,
            _ => Self::Other(s.to_owned()),
        }
    }
}

/// Road-mark colours.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[expect(
    missing_docs,
    reason = "the variants are the OpenDRIVE standard's own names, documented there"
)]
pub enum RoadMarkColor {
    /// `standard` (white) and anything not listed.
    Standard,
    White,
    Yellow,
    Blue,
    Green,
    Red,
    Orange,
}

impl RoadMarkColor {
    /// From the `color` attribute (case-insensitive; unknown values are `Standard`).
    #[must_use]
    pub fn from_attr(s: &str) -> Self {
        match s.to_ascii_lowercase().as_str() {
            "white" => Self::White,
            "yellow" => Self::Yellow,
            "blue" => Self::Blue,
            "green" => Self::Green,
            "red" => Self::Red,
            "orange" => Self::Orange,
            _ => Self::Standard,
        }
    }
}

/// A `<roadMark>` on the outer edge of its lane (the centre lane's marks lie on the centre line).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoadMark {
    /// `sOffset`, metres from the section start.
    pub s_offset_m: f64,
    /// `type`.
    pub mark_type: RoadMarkType,
    /// `color`.
    pub color: RoadMarkColor,
    /// `width`, metres, when given.
    pub width_m: Option<f64>,
}

/// A `<junction>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Junction {
    /// `id`.
    pub id: String,
    /// `name`, empty when absent.
    pub name: String,
    /// `type` (OpenDRIVE 1.7); [`JunctionType::Default`] when absent.
    pub junction_type: JunctionType,
    /// Its `<connection>`s.
    pub connections: Vec<Connection>,
}

/// A junction's `type` attribute (OpenDRIVE 1.7, 10.1).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum JunctionType {
    /// `default` (or absent): connections lead into connecting roads inside the junction.
    Default,
    /// `direct`: connections link the incoming road straight to another road (`linkedRoad`),
    /// with no connecting road in between, as at motorway entries and exits.
    Direct,
    /// `virtual`: a junction inside a road (for example a driveway).
    Virtual,
    /// `crossing` (OpenDRIVE 1.8).
    Crossing,
    /// Any other value, kept as written.
    Other(String),
}

impl JunctionType {
    /// The type named by a `type` attribute value.
    #[must_use]
    pub fn from_attr(s: Option<&str>) -> Self {
        match s.map(str::trim) {
            None | Some("default" | "") => Self::Default,
            Some("direct") => Self::Direct,
            Some("virtual") => Self::Virtual,
            Some("crossing") => Self::Crossing,
            Some(other) => Self::Other(other.to_owned()),
        }
    }
}

/// Where a junction `<connection>` leads.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum ConnectionTarget {
    /// `connectingRoad`: a road inside the junction (default junctions).
    ConnectingRoad(String),
    /// `linkedRoad`: the road the incoming road continues on directly (direct junctions,
    /// OpenDRIVE 1.7).
    LinkedRoad(String),
}

/// A junction `<connection>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Connection {
    /// `id`.
    pub id: String,
    /// `incomingRoad`.
    pub incoming_road: String,
    /// `connectingRoad` or, in a direct junction, `linkedRoad`.
    pub target: ConnectionTarget,
    /// `contactPoint` on the target road.
    pub contact_point: Option<ContactPoint>,
    /// `<laneLink from to>` pairs (incoming lane, target road's lane).
    pub lane_links: Vec<(i32, i32)>,
}

impl Connection {
    /// The id of the road this connection leads into, whichever kind it is.
    #[must_use]
    pub fn target_road(&self) -> &str {
        match &self.target {
            ConnectionTarget::ConnectingRoad(id) | ConnectionTarget::LinkedRoad(id) => id,
        }
    }
}
