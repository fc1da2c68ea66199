//! The encoding rows of `make bench-report`: the `/tracks` and `/trajectories` messages as
//! trajx-log writes them (JSON) against the same content in protobuf, the binary encoding
//! Foxglove reads from MCAP (schema encoding `protobuf`: a `FileDescriptorSet`, message
//! encoding `protobuf`).
//!
//! The protobuf messages ([`PbTrackStates`], [`PbTrajectory`]) carry every field of their JSON
//! counterparts ([`TrackStates`], [`TrajectoryRecord`] without map or WGS84 positions and
//! without lanes, which the report's messages do not have): times as `int64` ns, vectors and
//! the row-major 4x4 covariance as packed `double`s, the class, sample kind and frame as enums.
//! [`descriptor_set`] is their schema, written by hand (no `protoc` in the build) and checked
//! against the messages by `benches/report/run.py`, which decodes the file with Python's
//! `protobuf` from that schema, as Foxglove does, and compares it with the JSON.

use prost::Message;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{
    DescriptorProto, EnumDescriptorProto, EnumValueDescriptorProto, FieldDescriptorProto,
    FieldOptions, FileDescriptorProto, FileDescriptorSet,
};
use trajx_core::{
    BBox, ClassVotes, ObjectClass, SampleKind, Sensors, Timestamp, TrackId, TrackState, Trajectory,
    TrajectoryFrame, TrajectoryPoint,
};
use trajx_log::{TrackStates, TrajectoryRecord};

use crate::report::{Lcg, T0_NS};

/// The protobuf package of the messages.
pub const PACKAGE: &str = "trajx.pb";
/// Full name of the `/tracks` message.
pub const TRACK_STATES: &str = "trajx.pb.TrackStates";
/// Full name of the `/trajectories` message.
pub const TRAJECTORY: &str = "trajx.pb.Trajectory";

/// [`ObjectClass`] as a protobuf enum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum PbClass {
    /// Passenger car.
    Car = 0,
    /// Bus.
    Bus = 1,
    /// Truck.
    Truck = 2,
    /// Motorcycle.
    Motorcycle = 3,
    /// Unknown.
    Unknown = 4,
}

/// [`SampleKind`] as a protobuf enum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum PbSampleKind {
    /// Measured.
    Measured = 0,
    /// Predicted.
    Predicted = 1,
    /// Interpolated.
    Interpolated = 2,
}

/// [`TrajectoryFrame`] as a protobuf enum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum PbFrame {
    /// Setup frame.
    Setup = 0,
    /// Road frame.
    Road = 1,
    /// Map frame.
    Map = 2,
}

/// [`BBox`] in protobuf.
#[derive(Clone, PartialEq, prost::Message)]
pub struct PbBBox {
    /// Left edge, pixels.
    #[prost(double, tag = "1")]
    pub x_min_px: f64,
    /// Top edge, pixels.
    #[prost(double, tag = "2")]
    pub y_min_px: f64,
    /// Right edge, pixels.
    #[prost(double, tag = "3")]
    pub x_max_px: f64,
    /// Bottom edge, pixels.
    #[prost(double, tag = "4")]
    pub y_max_px: f64,
}

/// [`TrackState`] in protobuf.
#[derive(Clone, PartialEq, prost::Message)]
pub struct PbTrackState {
    /// Track id.
    #[prost(uint64, tag = "1")]
    pub track_id: u64,
    /// Time, ns since the Unix epoch.
    #[prost(int64, tag = "2")]
    pub t_ns: i64,
    /// Position `[x, y]`, metres.
    #[prost(double, repeated, tag = "3")]
    pub position_m: Vec<f64>,
    /// Velocity `[vx, vy]`, m/s.
    #[prost(double, repeated, tag = "4")]
    pub velocity_mps: Vec<f64>,
    /// Covariance of `[x, y, vx, vy]`, row-major, 16 values.
    #[prost(double, repeated, tag = "5")]
    pub covariance: Vec<f64>,
    /// Image box, when the last update was a camera's.
    #[prost(message, optional, tag = "6")]
    pub bbox: Option<PbBBox>,
    /// Class.
    #[prost(enumeration = "PbClass", tag = "7")]
    pub class: i32,
    /// Confirmed.
    #[prost(bool, tag = "8")]
    pub confirmed: bool,
    /// Seen by a camera.
    #[prost(bool, tag = "9")]
    pub camera: bool,
    /// Seen by a radar.
    #[prost(bool, tag = "10")]
    pub radar: bool,
    /// Length, metres.
    #[prost(double, optional, tag = "11")]
    pub length_m: Option<f64>,
    /// Width, metres.
    #[prost(double, optional, tag = "12")]
    pub width_m: Option<f64>,
}

/// [`TrackStates`] in protobuf (the `/tracks` message).
#[derive(Clone, PartialEq, prost::Message)]
pub struct PbTrackStates {
    /// Step time, ns since the Unix epoch.
    #[prost(int64, tag = "1")]
    pub t_ns: i64,
    /// Live tracks.
    #[prost(message, repeated, tag = "2")]
    pub tracks: Vec<PbTrackState>,
}

/// [`ClassVotes`] in protobuf.
#[derive(Clone, PartialEq, prost::Message)]
pub struct PbClassVotes {
    /// Car votes.
    #[prost(double, tag = "1")]
    pub car: f64,
    /// Bus votes.
    #[prost(double, tag = "2")]
    pub bus: f64,
    /// Truck votes.
    #[prost(double, tag = "3")]
    pub truck: f64,
    /// Motorcycle votes.
    #[prost(double, tag = "4")]
    pub motorcycle: f64,
    /// Unknown votes.
    #[prost(double, tag = "5")]
    pub unknown: f64,
}

/// [`TrajectoryPoint`] in protobuf (without its lane).
#[derive(Clone, PartialEq, prost::Message)]
pub struct PbTrajectoryPoint {
    /// Time, ns since the Unix epoch.
    #[prost(int64, tag = "1")]
    pub t_ns: i64,
    /// Position `[x, y]`, metres.
    #[prost(double, repeated, tag = "2")]
    pub position_m: Vec<f64>,
    /// Velocity `[vx, vy]`, m/s.
    #[prost(double, repeated, tag = "3")]
    pub velocity_mps: Vec<f64>,
    /// Heading, radians.
    #[prost(double, tag = "4")]
    pub heading_rad: f64,
    /// Covariance of `[x, y, vx, vy]`, row-major, 16 values.
    #[prost(double, repeated, tag = "5")]
    pub covariance: Vec<f64>,
    /// Sample kind.
    #[prost(enumeration = "PbSampleKind", tag = "6")]
    pub kind: i32,
    /// Seen by a camera.
    #[prost(bool, tag = "7")]
    pub camera: bool,
    /// Seen by a radar.
    #[prost(bool, tag = "8")]
    pub radar: bool,
}

/// [`Trajectory`] in protobuf (the `/trajectories` message).
#[derive(Clone, PartialEq, prost::Message)]
pub struct PbTrajectory {
    /// Track id.
    #[prost(uint64, tag = "1")]
    pub track_id: u64,
    /// Class.
    #[prost(enumeration = "PbClass", tag = "2")]
    pub class: i32,
    /// The votes that decided the class.
    #[prost(message, optional, tag = "3")]
    pub class_votes: Option<PbClassVotes>,
    /// Length, metres.
    #[prost(double, optional, tag = "4")]
    pub length_m: Option<f64>,
    /// Width, metres.
    #[prost(double, optional, tag = "5")]
    pub width_m: Option<f64>,
    /// Height, metres.
    #[prost(double, optional, tag = "6")]
    pub height_m: Option<f64>,
    /// Frame of the points.
    #[prost(enumeration = "PbFrame", tag = "7")]
    pub frame: i32,
    /// Samples.
    #[prost(message, repeated, tag = "8")]
    pub points: Vec<PbTrajectoryPoint>,
}

fn pb_class(c: ObjectClass) -> i32 {
    match c {
        ObjectClass::Car => PbClass::Car,
        ObjectClass::Bus => PbClass::Bus,
        ObjectClass::Truck => PbClass::Truck,
        ObjectClass::Motorcycle => PbClass::Motorcycle,
        ObjectClass::Unknown => PbClass::Unknown,
    }
    .into()
}

fn flat(c: &trajx_core::Cov4) -> Vec<f64> {
    c.iter().flatten().copied().collect()
}

/// `s` as its protobuf message.
#[must_use]
pub fn track_states_pb(s: &TrackStates) -> PbTrackStates {
    PbTrackStates {
        t_ns: s.t.as_nanos(),
        tracks: s
            .tracks
            .iter()
            .map(|k| PbTrackState {
                track_id: k.track_id.0,
                t_ns: k.t.as_nanos(),
                position_m: k.position_m.to_vec(),
                velocity_mps: k.velocity_mps.to_vec(),
                covariance: flat(&k.covariance),
                bbox: k.bbox.map(|b| PbBBox {
                    x_min_px: b.x_min_px,
                    y_min_px: b.y_min_px,
                    x_max_px: b.x_max_px,
                    y_max_px: b.y_max_px,
                }),
                class: pb_class(k.class),
                confirmed: k.confirmed,
                camera: k.sensors.camera,
                radar: k.sensors.radar,
                length_m: k.length_m,
                width_m: k.width_m,
            })
            .collect(),
    }
}

/// `r`'s trajectory as its protobuf message (map and WGS84 positions and lanes are not
/// carried: the report's messages have none).
#[must_use]
pub fn trajectory_pb(r: &TrajectoryRecord) -> PbTrajectory {
    let t = &r.trajectory;
    let v = &t.class_votes;
    PbTrajectory {
        track_id: t.track_id.0,
        class: pb_class(t.class),
        class_votes: Some(PbClassVotes {
            car: v.car,
            bus: v.bus,
            truck: v.truck,
            motorcycle: v.motorcycle,
            unknown: v.unknown,
        }),
        length_m: t.length_m,
        width_m: t.width_m,
        height_m: t.height_m,
        frame: match t.frame {
            TrajectoryFrame::Setup => PbFrame::Setup,
            TrajectoryFrame::Road => PbFrame::Road,
            TrajectoryFrame::Map => PbFrame::Map,
        }
        .into(),
        points: t
            .points
            .iter()
            .map(|p| PbTrajectoryPoint {
                t_ns: p.t.as_nanos(),
                position_m: p.position_m.to_vec(),
                velocity_mps: p.velocity_mps.to_vec(),
                heading_rad: p.heading_rad,
                covariance: flat(&p.covariance),
                kind: match p.kind {
                    SampleKind::Measured => PbSampleKind::Measured,
                    SampleKind::Predicted => PbSampleKind::Predicted,
                    SampleKind::Interpolated => PbSampleKind::Interpolated,
                }
                .into(),
                camera: p.sensors.camera,
                radar: p.sensors.radar,
            })
            .collect(),
    }
}

/// Encodes `m` into `buf` (cleared first).
pub fn encode_into(m: &impl Message, buf: &mut Vec<u8>) {
    buf.clear();
    // a Vec grows as needed: encoding into it cannot run out of room
    m.encode(buf).unwrap_or_default();
}

fn field(name: &str, number: i32, ty: Type, label: Label) -> FieldDescriptorProto {
    FieldDescriptorProto {
        name: Some(name.into()),
        number: Some(number),
        label: Some(label.into()),
        r#type: Some(ty.into()),
        json_name: Some(name.into()),
        ..FieldDescriptorProto::default()
    }
}

fn scalar(name: &str, number: i32, ty: Type) -> FieldDescriptorProto {
    field(name, number, ty, Label::Optional)
}

fn packed(name: &str, number: i32) -> FieldDescriptorProto {
    FieldDescriptorProto {
        options: Some(FieldOptions {
            packed: Some(true),
            ..FieldOptions::default()
        }),
        ..field(name, number, Type::Double, Label::Repeated)
    }
}

fn typed(name: &str, number: i32, ty: Type, label: Label, type_name: &str) -> FieldDescriptorProto {
    FieldDescriptorProto {
        type_name: Some(format!(".{PACKAGE}.{type_name}")),
        ..field(name, number, ty, label)
    }
}

fn message(name: &str, fields: Vec<FieldDescriptorProto>) -> DescriptorProto {
    DescriptorProto {
        name: Some(name.into()),
        field: fields,
        ..DescriptorProto::default()
    }
}

fn enumeration(name: &str, values: &[&str]) -> EnumDescriptorProto {
    EnumDescriptorProto {
        name: Some(name.into()),
        value: values
            .iter()
            .zip(0..)
            .map(|(v, number)| EnumValueDescriptorProto {
                name: Some((*v).into()),
                number: Some(number),
                options: None,
            })
            .collect(),
        ..EnumDescriptorProto::default()
    }
}

/// The schema of both messages: one proto2 file `trajx_pb.proto` (proto2 for the optional
/// doubles without synthetic oneofs; repeated doubles packed, as prost writes them), encoded
/// as a `google.protobuf.FileDescriptorSet`, the schema data of an MCAP `protobuf` schema.
#[must_use]
pub fn descriptor_set() -> Vec<u8> {
    use Label::{Optional, Repeated};
    use Type::{Bool, Double, Enum, Int64, Message as Msg, Uint64};
    let file = FileDescriptorProto {
        name: Some("trajx_pb.proto".into()),
        package: Some(PACKAGE.into()),
        syntax: Some("proto2".into()),
        enum_type: vec![
            enumeration(
                "ObjectClass",
                &["CAR", "BUS", "TRUCK", "MOTORCYCLE", "UNKNOWN"],
            ),
            enumeration("SampleKind", &["MEASURED", "PREDICTED", "INTERPOLATED"]),
            enumeration("TrajectoryFrame", &["SETUP", "ROAD", "MAP"]),
        ],
        message_type: vec![
            message(
                "BBox",
                vec![
                    scalar("x_min_px", 1, Double),
                    scalar("y_min_px", 2, Double),
                    scalar("x_max_px", 3, Double),
                    scalar("y_max_px", 4, Double),
                ],
            ),
            message(
                "TrackState",
                vec![
                    scalar("track_id", 1, Uint64),
                    scalar("t_ns", 2, Int64),
                    packed("position_m", 3),
                    packed("velocity_mps", 4),
                    packed("covariance", 5),
                    typed("bbox", 6, Msg, Optional, "BBox"),
                    typed("class", 7, Enum, Optional, "ObjectClass"),
                    scalar("confirmed", 8, Bool),
                    scalar("camera", 9, Bool),
                    scalar("radar", 10, Bool),
                    scalar("length_m", 11, Double),
                    scalar("width_m", 12, Double),
                ],
            ),
            message(
                "TrackStates",
                vec![
                    scalar("t_ns", 1, Int64),
                    typed("tracks", 2, Msg, Repeated, "TrackState"),
                ],
            ),
            message(
                "ClassVotes",
                vec![
                    scalar("car", 1, Double),
                    scalar("bus", 2, Double),
                    scalar("truck", 3, Double),
                    scalar("motorcycle", 4, Double),
                    scalar("unknown", 5, Double),
                ],
            ),
            message(
                "TrajectoryPoint",
                vec![
                    scalar("t_ns", 1, Int64),
                    packed("position_m", 2),
                    packed("velocity_mps", 3),
                    scalar("heading_rad", 4, Double),
                    packed("covariance", 5),
                    typed("kind", 6, Enum, Optional, "SampleKind"),
                    scalar("camera", 7, Bool),
                    scalar("radar", 8, Bool),
                ],
            ),
            message(
                "Trajectory",
                vec![
                    scalar("track_id", 1, Uint64),
                    typed("class", 2, Enum, Optional, "ObjectClass"),
                    typed("class_votes", 3, Msg, Optional, "ClassVotes"),
                    scalar("length_m", 4, Double),
                    scalar("width_m", 5, Double),
                    scalar("height_m", 6, Double),
                    typed("frame", 7, Enum, Optional, "TrajectoryFrame"),
                    typed("points", 8, Msg, Repeated, "TrajectoryPoint"),
                ],
            ),
        ],
        ..FileDescriptorProto::default()
    };
    FileDescriptorSet { file: vec![file] }.encode_to_vec()
}

/// A symmetric covariance with full-precision entries.
fn covariance(g: &mut Lcg) -> trajx_core::Cov4 {
    let mut c = [[0.0; 4]; 4];
    for (i, j) in (0..4).flat_map(|i| (i..4).map(move |j| (i, j))) {
        let v = if i == j {
            0.05 + g.next_f64()
        } else {
            0.1 * (g.next_f64() - 0.5)
        };
        c[i][j] = v;
        c[j][i] = v;
    }
    c
}

/// Tracker step `i` of the encoding rows' `/tracks` messages: `tracks` live tracks (every
/// fourth with a camera box, lengths and widths known on most) at 20 Hz, full-precision f64
/// values (deterministic in `i`).
#[must_use]
pub fn track_states(i: usize, tracks: usize) -> TrackStates {
    let k = u64::try_from(i).unwrap_or(u64::MAX);
    let mut g = Lcg(k.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x2545_F491_4F6C_DD1D);
    let t = Timestamp::from_nanos(T0_NS + i64::try_from(k).unwrap_or(i64::MAX) * 50_000_000);
    TrackStates {
        t,
        tracks: (0..tracks)
            .map(|j| {
                let x = 200.0 * g.next_f64();
                let y = 15.0 * g.next_f64();
                TrackState {
                    track_id: TrackId(k + u64::try_from(j).unwrap_or(0)),
                    t,
                    position_m: [x, y],
                    velocity_mps: [20.0 + 10.0 * g.next_f64(), g.next_f64() - 0.5],
                    covariance: covariance(&mut g),
                    bbox: (j % 4 == 0).then(|| BBox {
                        x_min_px: 1800.0 * g.next_f64(),
                        y_min_px: 1000.0 * g.next_f64(),
                        x_max_px: 1900.0,
                        y_max_px: 1070.0,
                    }),
                    class: ObjectClass::Car,
                    confirmed: j % 5 != 0,
                    sensors: Sensors {
                        camera: j % 2 == 0,
                        radar: true,
                    },
                    length_m: (j % 3 != 0).then(|| 4.0 + g.next_f64()),
                    width_m: (j % 3 != 0).then(|| 1.7 + 0.3 * g.next_f64()),
                }
            })
            .collect(),
    }
}

/// Trajectory `i` of the encoding rows' `/trajectories` messages: `points` samples at 25 Hz
/// of a vehicle at about 25 m/s, full-precision f64 values (deterministic in `i`).
#[must_use]
pub fn trajectory(i: usize, points: usize) -> TrajectoryRecord {
    let k = u64::try_from(i).unwrap_or(u64::MAX);
    let mut g = Lcg(k.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x3C6E_F372_FE94_F82B);
    let t0 = T0_NS + i64::try_from(k).unwrap_or(i64::MAX) * 1_000_000_000;
    let y0 = 15.0 * g.next_f64();
    let pts = (0..points)
        .map(|n| {
            let dt = f64::from(u32::try_from(n).unwrap_or(u32::MAX)) / 25.0;
            TrajectoryPoint {
                t: Timestamp::from_nanos(t0 + i64::try_from(n).unwrap_or(0) * 40_000_000),
                position_m: [25.0 * dt + 0.1 * g.next_f64(), y0 + 0.1 * g.next_f64()],
                velocity_mps: [25.0 + g.next_f64(), 0.2 * (g.next_f64() - 0.5)],
                heading_rad: 0.01 * (g.next_f64() - 0.5),
                covariance: covariance(&mut g),
                kind: if n % 10 == 9 {
                    SampleKind::Predicted
                } else {
                    SampleKind::Measured
                },
                sensors: Sensors {
                    camera: n % 3 == 0,
                    radar: true,
                },
                lane: None,
            }
        })
        .collect();
    TrajectoryRecord::new(Trajectory {
        track_id: TrackId(k),
        class: ObjectClass::Truck,
        class_votes: ClassVotes {
            car: 3.0 * g.next_f64(),
            bus: 0.0,
            truck: 40.0 * g.next_f64(),
            motorcycle: 0.0,
            unknown: 1.0,
        },
        length_m: Some(12.0 + g.next_f64()),
        width_m: Some(2.5),
        height_m: None,
        frame: TrajectoryFrame::Setup,
        points: pts,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_protobuf_messages_decode_to_the_same_content() {
        let s = track_states(7, 20);
        let pb = track_states_pb(&s);
        let mut buf = Vec::new();
        encode_into(&pb, &mut buf);
        let back = PbTrackStates::decode(buf.as_slice()).expect("decodes");
        assert_eq!(back, pb);
        assert_eq!(back.tracks.len(), 20);
        assert_eq!(back.tracks[3].covariance, flat(&s.tracks[3].covariance));
        assert_eq!(
            back.tracks[0].bbox.as_ref().map(|b| b.x_min_px),
            s.tracks[0].bbox.map(|b| b.x_min_px)
        );
        assert_eq!(back.tracks[0].length_m, s.tracks[0].length_m);
        let r = trajectory(3, 250);
        let pb = trajectory_pb(&r);
        encode_into(&pb, &mut buf);
        let back = PbTrajectory::decode(buf.as_slice()).expect("decodes");
        assert_eq!(back, pb);
        assert_eq!(back.points[9].kind, i32::from(PbSampleKind::Predicted));
        assert_eq!(
            back.points[100].position_m,
            r.trajectory.points[100].position_m.to_vec()
        );
        assert_eq!(back.height_m, None);
    }

    #[test]
    fn the_descriptor_names_every_field_of_the_messages() {
        let set = FileDescriptorSet::decode(descriptor_set().as_slice()).expect("decodes");
        let file = &set.file[0];
        let fields = |name: &str| -> Vec<(String, i32)> {
            let m = file
                .message_type
                .iter()
                .find(|m| m.name() == name)
                .unwrap_or_else(|| panic!("no message {name}"));
            m.field
                .iter()
                .map(|f| (f.name().to_owned(), f.number()))
                .collect()
        };
        let tracks = fields("TrackState");
        assert_eq!(tracks.len(), 12);
        assert_eq!(tracks[5], ("bbox".to_owned(), 6));
        assert_eq!(fields("Trajectory").len(), 8);
        assert_eq!(fields("TrajectoryPoint").len(), 8);
        assert_eq!(file.package(), PACKAGE);
    }
}
