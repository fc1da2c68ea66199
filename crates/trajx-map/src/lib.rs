//! OpenDRIVE maps for trajx-rs: parse a `.xodr` file, evaluate its roads, find the lane under a
//! point, enrich trajectories with road / lane / `s` / `t`, and draw the map.
//!
//! The paper adds road layout and lane information to trajectories from an OpenDRIVE map and
//! draws them on it (Fig. 7). This crate does that for OpenDRIVE 1.4 to 1.7:
//!
//! - [`parse_str`] / [`Map::from_file`]: header and `geoReference`, roads, plan-view geometries
//!   (line, arc, spiral, poly3, paramPoly3), elevation, lane offsets, lane sections, lane widths,
//!   lane types, road marks, links and junctions ([`model`]).
//! - [`Road::reference_pose`], [`Road::lane_boundaries`], [`Road::point_at`], [`Road::lane_at`]:
//!   the road's own frame.
//! - [`Map::locate`]: a map-frame point to road, lane, `s`, `t` and lane heading through a grid
//!   index over reference-line chords.
//! - [`enrich`]: fills [`trajx_core::TrajectoryPoint::lane`] of a trajectory given the
//!   Setup -> Map transform, and returns lane changes and off-map samples.
//! - [`GeoReference`]: map frame <-> WGS84 through the header's `geoReference` (UTM and
//!   transverse Mercator) and `<offset>`.
//! - [`render_png`] / [`render_svg`]: lanes filled by type, road marks, trajectories on top.
//!
//! Why a parser of our own on `roxmltree`: of the OpenDRIVE crates on crates.io, `opendrive`
//! (0.1, xml-rs) models 1.7 strictly, carries no geometry and gives no file positions; `xodr`
//! (0.8) bakes maps into f32 polylines and meshes, which loses the analytic `s` / `t` frame and
//! millimetre accuracy that lane lookup and the geometry laws need. `roxmltree` gives a DOM with
//! byte positions (so malformed elements are reported as `line:column`) and lets the model keep
//! only what trajectories need.
//!
//! ```
//! use trajx_map::{Map, Side, parse_str};
//!
//! let xodr = r#"<OpenDRIVE><header revMajor="1" revMinor="6"/>
//!   <road id="1" length="100" junction="-1">
//!     <planView><geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry></planView>
//!     <lanes><laneSection s="0">
//!       <center><lane id="0" type="none"/></center>
//!       <right><lane id="-1" type="driving"><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane>
//!              <lane id="-2" type="shoulder"><width sOffset="0" a="2" b="0" c="0" d="0"/></lane></right>
//!     </laneSection></lanes>
//!   </road></OpenDRIVE>"#;
//! let map = Map::new(parse_str(xodr)?);
//! let road = &map.roads()[0];
//! assert!((road.side_width(50.0, Side::Right) - 5.5).abs() < 1e-12);
//! let loc = map.locate([40.0, -4.0]).expect("on the shoulder");
//! assert_eq!((map.road_id(&loc), loc.lane_id), ("1", -2));
//! assert!((loc.s_m - 40.0).abs() < 1e-9 && (loc.t_m + 4.0).abs() < 1e-9);
//! assert!(map.locate([40.0, -6.0]).is_none());
//! # Ok::<(), trajx_map::MapError>(())
//! ```

pub mod crossing;
pub mod curve;
mod enrich;
mod error;
mod georef;
mod index;
pub mod model;
mod parse;
pub mod render;
mod road;

pub use curve::{CurvePose, Geometry, GeometryKind, PRange};
pub use enrich::{Direction, Enrichment, LaneEvent, LaneEventKind, LaneKey, enrich};
pub use error::MapError;
pub use georef::{GeoReference, Projection};
pub use index::{IndexConfig, Location, Map};
pub use model::{LaneType, OpenDrive, Road};
pub use parse::{MAX_XML_DEPTH, MAX_XML_ELEMENTS, parse_str};
pub use render::{Overlay, RenderOptions, render_png, render_svg};
pub use road::{LaneHit, Side};

/// An angle wrapped to `(-pi, pi]`.
pub(crate) use trajx_core::wrap_angle;
