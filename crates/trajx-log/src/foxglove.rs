//! Foxglove messages (JSON encoding of Foxglove's published schemas) and their construction
//! from trajx records, so a log opens in Foxglove and shows the scene.
//!
//! Only the primitives we draw are typed in full (cubes, lines, texts); the other primitive
//! arrays of `foxglove.SceneEntity` are required by the schema and written empty.

use serde::{Deserialize, Serialize};
use trajx_core::{ObjectClass, SensorId, SensorKind, Timestamp, TrackState, TrajectoryFrame};

use crate::records::{GeoPosition, TrackStates, TrajectoryRecord};

pub(crate) mod direct;

pub use direct::write_scene_of_tracks;

/// `foxglove.Time` / `foxglove.Duration`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: u32,
    /// Nanoseconds within the second.
    pub nsec: u32,
}

impl Time {
    /// From a timestamp (negative times clamp to zero, times past 2106 to the last second).
    #[must_use]
    pub fn from_timestamp(t: Timestamp) -> Self {
        let ns = t.as_nanos().max(0);
        let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
        let nsec = u32::try_from(ns % 1_000_000_000).unwrap_or(0);
        Self { sec, nsec }
    }

    /// From seconds (a duration; negative clamps to zero).
    #[must_use]
    pub fn from_secs(secs: f64) -> Self {
        Self::from_timestamp(Timestamp::from_secs_f64(secs.max(0.0)))
    }
}

/// `foxglove.Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Quaternion {
    /// No rotation.
    pub const IDENTITY: Self = Self {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };

    /// A rotation by `yaw_rad` about `z`.
    #[must_use]
    pub fn from_yaw(yaw_rad: f64) -> Self {
        let h = yaw_rad / 2.0;
        Self {
            x: 0.0,
            y: 0.0,
            z: h.sin(),
            w: h.cos(),
        }
    }
}

/// `foxglove.Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position, metres.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `foxglove.Color`, components in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha.
    pub a: f64,
}

impl Color {
    /// The display colour of a class.
    #[must_use]
    pub fn of_class(class: ObjectClass, alpha: f64) -> Self {
        let (r, g, b) = match class {
            ObjectClass::Car => (0.2, 0.6, 1.0),
            ObjectClass::Bus => (1.0, 0.6, 0.1),
            ObjectClass::Truck => (0.2, 0.8, 0.3),
            ObjectClass::Motorcycle => (0.9, 0.2, 0.8),
            ObjectClass::Unknown => (0.7, 0.7, 0.7),
        };
        Self { r, g, b, a: alpha }
    }
}

/// `foxglove.KeyValuePair`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `foxglove.CubePrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CubePrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Full size along the pose's axes, metres.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// `foxglove.Point3`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `foxglove.LinePrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinePrimitive {
    /// 0 line strip, 1 line loop, 2 line list.
    #[serde(rename = "type")]
    pub line_type: u8,
    /// Origin of the points.
    pub pose: Pose,
    /// Line width (metres, or pixels when `scale_invariant`).
    pub thickness: f64,
    /// Thickness in pixels instead of metres.
    pub scale_invariant: bool,
    /// The points.
    pub points: Vec<Point3>,
    /// Colour of the whole line.
    pub color: Color,
    /// Per-point colours (empty: use `color`).
    pub colors: Vec<Color>,
    /// Point indices (empty: all in order).
    pub indices: Vec<u32>,
}

/// `foxglove.TextPrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TextPrimitive {
    /// Position.
    pub pose: Pose,
    /// Always face the camera.
    pub billboard: bool,
    /// Font size.
    pub font_size: f64,
    /// Size in pixels instead of metres.
    pub scale_invariant: bool,
    /// Colour.
    pub color: Color,
    /// The text.
    pub text: String,
}

/// `foxglove.SceneEntity`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneEntity {
    /// Time of the entity.
    pub timestamp: Time,
    /// Frame of its primitives.
    pub frame_id: String,
    /// Unique id on its topic.
    pub id: String,
    /// How long it stays (zero: until replaced or deleted).
    pub lifetime: Time,
    /// Stay fixed in its frame when the frame moves.
    pub frame_locked: bool,
    /// Key-value metadata (class, dimensions, ...).
    pub metadata: Vec<KeyValuePair>,
    /// Unused, empty.
    pub arrows: Vec<serde_json::Value>,
    /// Boxes.
    pub cubes: Vec<CubePrimitive>,
    /// Unused, empty.
    pub spheres: Vec<serde_json::Value>,
    /// Unused, empty.
    pub cylinders: Vec<serde_json::Value>,
    /// Lines.
    pub lines: Vec<LinePrimitive>,
    /// Unused, empty.
    pub triangles: Vec<serde_json::Value>,
    /// Labels.
    pub texts: Vec<TextPrimitive>,
    /// Unused, empty.
    pub models: Vec<serde_json::Value>,
}

/// `foxglove.SceneEntityDeletion`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneEntityDeletion {
    /// Entities older than this are deleted.
    pub timestamp: Time,
    /// 0 matching id, 1 all.
    #[serde(rename = "type")]
    pub deletion_type: u8,
    /// The id (for type 0).
    pub id: String,
}

/// `foxglove.SceneUpdate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneUpdate {
    /// Deletions, applied first.
    pub deletions: Vec<SceneEntityDeletion>,
    /// New or replaced entities.
    pub entities: Vec<SceneEntity>,
}

/// `foxglove.FrameTransform`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTransform {
    /// Time of the transform.
    pub timestamp: Time,
    /// The parent frame.
    pub parent_frame_id: String,
    /// The child frame.
    pub child_frame_id: String,
    /// Position of the child's origin in the parent, metres.
    pub translation: Vector3,
    /// Orientation of the child in the parent.
    pub rotation: Quaternion,
}

/// `foxglove.FrameTransforms`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTransforms {
    /// The transforms.
    pub transforms: Vec<FrameTransform>,
}

/// `foxglove.LocationFix`.
///
/// Its `frame_id` is [`MAP_FRAME`]: the WGS84 positions come from the map's geo-reference, and
/// Foxglove resolves every `frame_id` through `/tf`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocationFix {
    /// Time of the fix.
    pub timestamp: Time,
    /// Frame id ([`MAP_FRAME`]).
    pub frame_id: String,
    /// Latitude, degrees.
    pub latitude: f64,
    /// Longitude, degrees.
    pub longitude: f64,
    /// Altitude above the WGS84 ellipsoid, metres.
    pub altitude: f64,
    /// ENU position covariance, m^2, row-major 3x3.
    pub position_covariance: [f64; 9],
    /// 0 unknown, 1 approximated, 2 diagonal known, 3 known.
    pub position_covariance_type: u8,
}

/// A static pose of one frame in another: part of the site configuration, published on
/// [`crate::topics::FOXGLOVE_TF`] at the start of every log file and whenever it changes
/// ([`crate::LogRecord::Transforms`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaticTransform {
    /// Parent frame (e.g. `map`).
    pub parent_frame: String,
    /// Child frame (e.g. `setup`).
    pub child_frame: String,
    /// Child origin in the parent, metres.
    pub translation_m: [f64; 3],
    /// Rotation of the child about the parent's `z`, radians.
    pub yaw_rad: f64,
}

impl StaticTransform {
    /// The pose of `child` in `parent`.
    #[must_use]
    pub fn new(parent: &str, child: &str, translation_m: [f64; 3], yaw_rad: f64) -> Self {
        Self {
            parent_frame: parent.to_owned(),
            child_frame: child.to_owned(),
            translation_m,
            yaw_rad,
        }
    }
}

/// The frame of the map (the OpenDRIVE inertial frame): the root of `/tf` when the site has a
/// map.
pub const MAP_FRAME: &str = "map";
/// The Setup frame, the trackers' frame: the root of `/tf` without a map.
pub const SETUP_FRAME: &str = "setup";

/// The `/tf` frame of a sensor's mount: `camera/<id>` or `radar/<id>`.
#[must_use]
pub fn sensor_frame(kind: SensorKind, sensor: SensorId) -> String {
    match kind {
        SensorKind::Camera => format!("camera/{}", sensor.0),
        SensorKind::Radar => format!("radar/{}", sensor.0),
    }
}

/// A sensor's mount pose in the Setup frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorMount {
    /// Camera or radar.
    pub kind: SensorKind,
    /// Its id.
    pub sensor: SensorId,
    /// Its position in Setup `[x, y, z]`, metres.
    pub translation_m: [f64; 3],
    /// Its yaw from Setup `x`, radians.
    pub yaw_rad: f64,
}

/// The site's frame tree: `map` <- `setup` (when the site has a map; `map_from_setup` as
/// `[x_m, y_m, yaw_rad]`) and `setup` <- each sensor's mount ([`sensor_frame`]).
#[must_use]
pub fn site_transforms(
    map_from_setup: Option<[f64; 3]>,
    mounts: &[SensorMount],
) -> Vec<StaticTransform> {
    let mut out: Vec<StaticTransform> = map_from_setup
        .map(|[x, y, yaw]| StaticTransform::new(MAP_FRAME, SETUP_FRAME, [x, y, 0.0], yaw))
        .into_iter()
        .collect();
    out.extend(mounts.iter().map(|m| {
        StaticTransform::new(
            SETUP_FRAME,
            &sensor_frame(m.kind, m.sensor),
            m.translation_m,
            m.yaw_rad,
        )
    }));
    out
}

/// What a line of the map scene draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapLineKind {
    /// A lane border (outer and inner boundary of a lane).
    Border,
    /// A lane's centre line.
    Centre,
}

/// A polyline of the map, in the map frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MapLine {
    /// Border or centre line.
    pub kind: MapLineKind,
    /// The points `[x, y]`, map frame, metres.
    pub points_m: Vec<[f64; 2]>,
    /// Elevation of the line, metres.
    pub z_m: f64,
}

/// A line strip through `points` at height `z_m` in its entity's frame, `thickness_m` wide.
fn line_strip(
    points: impl Iterator<Item = [f64; 2]>,
    z_m: f64,
    thickness_m: f64,
    color: Color,
) -> LinePrimitive {
    LinePrimitive {
        line_type: 0,
        pose: Pose {
            position: Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.0,
            },
            orientation: Quaternion::IDENTITY,
        },
        thickness: thickness_m,
        scale_invariant: false,
        points: points
            .map(|p| Point3 {
                x: p[0],
                y: p[1],
                z: z_m,
            })
            .collect(),
        color,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// Width of the map's lane borders in Foxglove, metres.
const BORDER_THICKNESS_M: f64 = 0.15;
/// Width of the map's centre lines in Foxglove, metres.
const CENTRE_THICKNESS_M: f64 = 0.06;

/// The map as a scene on [`crate::topics::FOXGLOVE_MAP`]: two entities in the [`MAP_FRAME`],
/// `map/borders` (white lane borders) and `map/centres` (yellow, thinner centre lines), which
/// stay until the file ends.
#[must_use]
pub fn scene_of_map(t: Timestamp, lines: &[MapLine]) -> SceneUpdate {
    let entity = |kind: MapLineKind| {
        let (id, thickness, color) = match kind {
            MapLineKind::Border => (
                "map/borders",
                BORDER_THICKNESS_M,
                Color {
                    r: 0.95,
                    g: 0.95,
                    b: 0.95,
                    a: 1.0,
                },
            ),
            MapLineKind::Centre => (
                "map/centres",
                CENTRE_THICKNESS_M,
                Color {
                    r: 1.0,
                    g: 0.85,
                    b: 0.2,
                    a: 0.8,
                },
            ),
        };
        let mut e = empty_entity(t, MAP_FRAME, id.to_owned(), 0.0);
        e.frame_locked = true;
        e.lines = lines
            .iter()
            .filter(|l| l.kind == kind && l.points_m.len() >= 2)
            .map(|l| line_strip(l.points_m.iter().copied(), l.z_m, thickness, color))
            .collect();
        e.metadata = vec![kv("lines", e.lines.len())];
        e
    };
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![entity(MapLineKind::Border), entity(MapLineKind::Centre)],
    }
}

/// Frame id used in Foxglove for a trajectory frame.
#[must_use]
pub const fn frame_id(frame: TrajectoryFrame) -> &'static str {
    match frame {
        TrajectoryFrame::Setup => SETUP_FRAME,
        TrajectoryFrame::Road => "road",
        TrajectoryFrame::Map => MAP_FRAME,
    }
}

/// Dimensions drawn when a track has no estimate yet, metres: a typical passenger car
/// (length 4.5, width 1.8, height 1.5; [`ObjectClass::nominal_dimensions_m`]).
pub const DEFAULT_BOX_M: [f64; 3] = ObjectClass::Car.nominal_dimensions_m();

/// Heading of a track: the direction of its velocity, or 0 when (nearly) standing.
fn heading_of(v: [f64; 2]) -> f64 {
    if v[0].hypot(v[1]) > 0.1 {
        v[1].atan2(v[0])
    } else {
        0.0
    }
}

fn empty_entity(t: Timestamp, frame: &str, id: String, lifetime_secs: f64) -> SceneEntity {
    SceneEntity {
        timestamp: Time::from_timestamp(t),
        frame_id: frame.to_owned(),
        id,
        lifetime: Time::from_secs(lifetime_secs),
        frame_locked: false,
        metadata: Vec::new(),
        arrows: Vec::new(),
        cubes: Vec::new(),
        spheres: Vec::new(),
        cylinders: Vec::new(),
        lines: Vec::new(),
        triangles: Vec::new(),
        texts: Vec::new(),
        models: Vec::new(),
    }
}

fn kv(key: &str, value: impl ToString) -> KeyValuePair {
    KeyValuePair {
        key: key.to_owned(),
        value: value.to_string(),
    }
}

/// What the scene draws of one track: its box (centre, heading, size) and colour alpha.
struct TrackBox {
    centre: Vector3,
    heading_rad: f64,
    length: f64,
    width: f64,
    height: f64,
    alpha: f64,
}

impl TrackBox {
    /// The track position is the front centre (the track reference point), so the box centre
    /// lies half a length behind it along the heading.
    fn of(s: &TrackState) -> Self {
        let length = s.length_m.unwrap_or(DEFAULT_BOX_M[0]);
        let width = s.width_m.unwrap_or(DEFAULT_BOX_M[1]);
        let height = DEFAULT_BOX_M[2];
        let h = heading_of(s.velocity_mps);
        let centre = Vector3 {
            x: s.position_m[0] - 0.5 * length * h.cos(),
            y: s.position_m[1] - 0.5 * length * h.sin(),
            z: 0.5 * height,
        };
        Self {
            centre,
            heading_rad: h,
            length,
            width,
            height,
            alpha: if s.confirmed { 0.8 } else { 0.3 },
        }
    }
}

/// Font size of the track labels.
const LABEL_FONT_SIZE: f64 = 14.0;

/// A number of the tracks' scene at the precision it is drawn with: `f32`, what Foxglove's 3D
/// panel hands the GPU (7 significant digits: 12 µm at 200 m from the Setup origin). The
/// scene is a picture of the step; its data of record is `/tracks`, written in full `f64`.
/// The writer writes these as `f32` text (the shortest digits that read back as that `f32`),
/// 8-9 digits where `f64` text takes 16-17, so the largest channel of a replay is smaller and
/// quicker to write and compress. A number beyond `f32`'s range is infinite, so `null`.
fn visual(x: f64) -> f64 {
    f64::from(x as f32)
}

impl Vector3 {
    /// Each component at [`visual`] precision.
    fn visual(self) -> Self {
        Self {
            x: visual(self.x),
            y: visual(self.y),
            z: visual(self.z),
        }
    }
}

impl Quaternion {
    /// Each component at [`visual`] precision.
    fn visual(self) -> Self {
        Self {
            x: visual(self.x),
            y: visual(self.y),
            z: visual(self.z),
            w: visual(self.w),
        }
    }
}

impl Color {
    /// Each component at [`visual`] precision.
    fn visual(self) -> Self {
        Self {
            r: visual(self.r),
            g: visual(self.g),
            b: visual(self.b),
            a: visual(self.a),
        }
    }
}

/// The speed shown in a track's metadata, m/s with two decimals.
fn speed_text(s: &TrackState) -> String {
    let mut text = Vec::new();
    write_speed_text(s, &mut text);
    String::from_utf8_lossy(&text).into_owned()
}

/// [`speed_text`] appended to `out`: digits, sign and point only (`NaN` or `inf` when the
/// velocity is not finite), so nothing a JSON string must escape.
fn write_speed_text(s: &TrackState, out: &mut Vec<u8>) {
    use std::io::Write as _;
    // writing into a Vec cannot fail
    let _ = write!(out, "{:.2}", s.velocity_mps[0].hypot(s.velocity_mps[1]));
}

/// The cube of one track ([`TrackBox`]), with its id and class as a label and as metadata;
/// its numbers at [`visual`] precision.
fn track_entity(s: &TrackState, lifetime_secs: f64) -> SceneEntity {
    let TrackBox {
        centre,
        heading_rad: h,
        length,
        width,
        height,
        alpha,
    } = TrackBox::of(s);
    let mut e = empty_entity(
        s.t,
        frame_id(TrajectoryFrame::Setup),
        format!("track/{}", s.track_id.0),
        lifetime_secs,
    );
    e.cubes.push(CubePrimitive {
        pose: Pose {
            position: centre.visual(),
            orientation: Quaternion::from_yaw(h).visual(),
        },
        size: Vector3 {
            x: length,
            y: width,
            z: height,
        }
        .visual(),
        color: Color::of_class(s.class, alpha).visual(),
    });
    e.texts.push(TextPrimitive {
        pose: Pose {
            position: Vector3 {
                z: height + 0.5,
                ..centre
            }
            .visual(),
            orientation: Quaternion::IDENTITY,
        },
        billboard: true,
        font_size: LABEL_FONT_SIZE,
        scale_invariant: true,
        color: Color {
            r: 1.0,
            g: 1.0,
            b: 1.0,
            a: 1.0,
        },
        text: format!("{} {}", s.track_id.0, s.class),
    });
    e.metadata = vec![
        kv("track_id", s.track_id.0),
        kv("class", s.class),
        kv("confirmed", s.confirmed),
        kv("speed_mps", speed_text(s)),
    ];
    e
}

/// The scene of one tracker step: every earlier track entity is deleted and each live track is
/// drawn as a box with its id as a label and as metadata. Entities live `lifetime_secs`, so the
/// scene also clears when the tracker stops publishing. Its numbers are `f32` values, the
/// precision Foxglove draws with (the data of record is `/tracks`, in full `f64`);
/// [`write_scene_of_tracks`] writes them as `f32` text.
#[must_use]
pub fn scene_of_tracks(states: &TrackStates, lifetime_secs: f64) -> SceneUpdate {
    SceneUpdate {
        deletions: vec![SceneEntityDeletion {
            timestamp: Time::from_timestamp(states.t),
            deletion_type: 1,
            id: String::new(),
        }],
        entities: states
            .tracks
            .iter()
            .map(|s| track_entity(s, lifetime_secs))
            .collect(),
    }
}

/// The scene entity of a finished trajectory: a line strip through its samples (in its own
/// frame) that stays until the file ends, with id, class and dimensions as metadata.
#[must_use]
pub fn scene_of_trajectory(rec: &TrajectoryRecord) -> SceneUpdate {
    let tr = &rec.trajectory;
    let t = tr.end().unwrap_or_default();
    let mut e = empty_entity(
        t,
        frame_id(tr.frame),
        format!("trajectory/{}", tr.track_id.0),
        0.0,
    );
    e.lines.push(line_strip(
        tr.points.iter().map(|p| p.position_m),
        0.0,
        0.3,
        Color::of_class(tr.class, 1.0),
    ));
    e.metadata = vec![
        kv("track_id", tr.track_id.0),
        kv("class", tr.class),
        kv("samples", tr.points.len()),
    ];
    for (key, v) in [
        ("length_m", tr.length_m),
        ("width_m", tr.width_m),
        ("height_m", tr.height_m),
    ] {
        if let Some(v) = v {
            e.metadata.push(kv(key, v));
        }
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![e],
    }
}

/// One `LocationFix` per WGS84 sample of a trajectory, with the sample's time and its position
/// covariance (the `x, y` block of the state covariance, taken as the East-North block: exact
/// when the trajectory frame is ENU-aligned, an approximation otherwise, so marked
/// APPROXIMATED; the vertical variance is unknown and set to 0).
#[must_use]
pub fn location_fixes(rec: &TrajectoryRecord) -> Vec<(Timestamp, LocationFix)> {
    let Some(geo) = &rec.wgs84 else {
        return Vec::new();
    };
    rec.trajectory
        .points
        .iter()
        .zip(geo)
        .map(|(p, g): (_, &GeoPosition)| {
            let c = p.covariance;
            (
                p.t,
                LocationFix {
                    timestamp: Time::from_timestamp(p.t),
                    frame_id: MAP_FRAME.to_owned(),
                    latitude: g.latitude_deg,
                    longitude: g.longitude_deg,
                    altitude: g.altitude_m,
                    position_covariance: [
                        c[0][0], c[0][1], 0.0, c[1][0], c[1][1], 0.0, 0.0, 0.0, 0.0,
                    ],
                    position_covariance_type: 1,
                },
            )
        })
        .collect()
}

/// The frame tree at time `t` from the site's static transforms.
#[must_use]
pub fn frame_transforms(t: Timestamp, transforms: &[StaticTransform]) -> FrameTransforms {
    FrameTransforms {
        transforms: transforms
            .iter()
            .map(|s| FrameTransform {
                timestamp: Time::from_timestamp(t),
                parent_frame_id: s.parent_frame.clone(),
                child_frame_id: s.child_frame.clone(),
                translation: Vector3 {
                    x: s.translation_m[0],
                    y: s.translation_m[1],
                    z: s.translation_m[2],
                },
                rotation: Quaternion::from_yaw(s.yaw_rad),
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_splits_seconds() {
        let t = Time::from_timestamp(Timestamp::from_nanos(3_000_000_007));
        assert_eq!((t.sec, t.nsec), (3, 7));
        assert_eq!(
            Time::from_timestamp(Timestamp::from_nanos(-5)),
            Time { sec: 0, nsec: 0 }
        );
    }

    #[test]
    fn yaw_quaternion_is_unit() {
        let q = Quaternion::from_yaw(1.2);
        assert!((q.z * q.z + q.w * q.w - 1.0).abs() < 1e-12);
    }
}
