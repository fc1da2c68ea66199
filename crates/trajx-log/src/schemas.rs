//! The channels of a trajx-rs log and their JSON Schemas.
//!
//! Our own schemas are written by hand here (draft 2020-12) to match the `serde` JSON of the
//! trajx-core types exactly: every field is required (an absent optional value is `null`), and
//! no other field is allowed, so a schema that drifts from the types fails the round-trip test
//! that validates every logged message against its channel's schema. The Foxglove schemas are
//! Foxglove's own, as published in the npm package `@foxglove/schemas` 2.1.0 (MIT).

use std::sync::LazyLock;

use serde_json::{Value, json};

/// Channel topics and schema names.
pub mod topics {
    /// Raw camera detection frames ([`trajx_core::DetectionFrame`]).
    pub const CAMERA_DETECTIONS: &str = "/camera/detections";
    /// Raw radar object lists ([`trajx_core::RadarFrame`]).
    pub const RADAR_OBJECTS: &str = "/radar/objects";
    /// Live track states after each tracker step ([`crate::TrackStates`]).
    pub const TRACKS: &str = "/tracks";
    /// Finished trajectories ([`crate::TrajectoryRecord`]).
    pub const TRAJECTORIES: &str = "/trajectories";
    /// Diagnostics ([`crate::Diagnostics`]).
    pub const DIAGNOSTICS: &str = "/diagnostics";
    /// Foxglove scene of the live tracks (`foxglove.SceneUpdate`: a cube and a label per track).
    pub const FOXGLOVE_TRACKS: &str = "/foxglove/tracks";
    /// Foxglove scene of the finished trajectories (`foxglove.SceneUpdate`: a line per
    /// trajectory).
    pub const FOXGLOVE_TRAJECTORIES: &str = "/foxglove/trajectories";
    /// Foxglove frame tree (`foxglove.FrameTransforms`: map <- setup <- each sensor mount).
    pub const FOXGLOVE_TF: &str = "/tf";
    /// Foxglove scene of the site's map (`foxglove.SceneUpdate`: lane borders and centre
    /// lines, once per file).
    pub const FOXGLOVE_MAP: &str = "/map";
    /// Foxglove WGS84 positions of trajectory samples (`foxglove.LocationFix`).
    pub const FOXGLOVE_LOCATION: &str = "/foxglove/location";

    /// Every topic, in the order the writer registers them.
    pub const ALL: [&str; 10] = [
        CAMERA_DETECTIONS,
        RADAR_OBJECTS,
        TRACKS,
        TRAJECTORIES,
        DIAGNOSTICS,
        FOXGLOVE_TRACKS,
        FOXGLOVE_TRAJECTORIES,
        FOXGLOVE_TF,
        FOXGLOVE_LOCATION,
        FOXGLOVE_MAP,
    ];
}

/// The MCAP message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";
/// The MCAP schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// `foxglove.SceneUpdate`, verbatim from `@foxglove/schemas` 2.1.0 (channels carry it with
/// white space removed, otherwise unchanged).
pub const FOXGLOVE_SCENE_UPDATE: &str =
    include_str!("../../../fixtures/log/foxglove/SceneUpdate.json");
/// `foxglove.FrameTransforms`, verbatim from `@foxglove/schemas` 2.1.0.
pub const FOXGLOVE_FRAME_TRANSFORMS: &str =
    include_str!("../../../fixtures/log/foxglove/FrameTransforms.json");
/// `foxglove.LocationFix`, verbatim from `@foxglove/schemas` 2.1.0.
pub const FOXGLOVE_LOCATION_FIX: &str =
    include_str!("../../../fixtures/log/foxglove/LocationFix.json");

/// The same JSON without insignificant white space (every file carries its schemas twice, in
/// the data section and in the summary, so the pretty-printed 50 kB of `SceneUpdate` matter).
fn compact(text: &str) -> String {
    serde_json::from_str::<Value>(text)
        .and_then(|v| serde_json::to_string(&v))
        .unwrap_or_else(|_| text.to_owned())
}

static SCENE_UPDATE_COMPACT: LazyLock<String> = LazyLock::new(|| compact(FOXGLOVE_SCENE_UPDATE));
static FRAME_TRANSFORMS_COMPACT: LazyLock<String> =
    LazyLock::new(|| compact(FOXGLOVE_FRAME_TRANSFORMS));
static LOCATION_FIX_COMPACT: LazyLock<String> = LazyLock::new(|| compact(FOXGLOVE_LOCATION_FIX));

/// A channel: topic, schema name and schema text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelSpec {
    /// The topic.
    pub topic: &'static str,
    /// The schema name (`trajx.DetectionFrame`, `foxglove.SceneUpdate`, ...).
    pub schema_name: &'static str,
    /// The JSON Schema, as text.
    pub schema: &'static str,
}

/// The specification of `topic`, if it is one of ours.
#[must_use]
pub fn channel_spec(topic: &str) -> Option<ChannelSpec> {
    let (topic, schema_name, schema): (&'static str, &'static str, &'static str) = match topic {
        topics::CAMERA_DETECTIONS => (
            topics::CAMERA_DETECTIONS,
            "trajx.DetectionFrame",
            &DETECTION_FRAME,
        ),
        topics::RADAR_OBJECTS => (topics::RADAR_OBJECTS, "trajx.RadarFrame", &RADAR_FRAME),
        topics::TRACKS => (topics::TRACKS, "trajx.TrackStates", &TRACK_STATES),
        topics::TRAJECTORIES => (
            topics::TRAJECTORIES,
            "trajx.TrajectoryRecord",
            &TRAJECTORY_RECORD,
        ),
        topics::DIAGNOSTICS => (topics::DIAGNOSTICS, "trajx.Diagnostics", &DIAGNOSTICS),
        topics::FOXGLOVE_TRACKS => (
            topics::FOXGLOVE_TRACKS,
            "foxglove.SceneUpdate",
            &SCENE_UPDATE_COMPACT,
        ),
        topics::FOXGLOVE_TRAJECTORIES => (
            topics::FOXGLOVE_TRAJECTORIES,
            "foxglove.SceneUpdate",
            &SCENE_UPDATE_COMPACT,
        ),
        topics::FOXGLOVE_MAP => (
            topics::FOXGLOVE_MAP,
            "foxglove.SceneUpdate",
            &SCENE_UPDATE_COMPACT,
        ),
        topics::FOXGLOVE_TF => (
            topics::FOXGLOVE_TF,
            "foxglove.FrameTransforms",
            &FRAME_TRANSFORMS_COMPACT,
        ),
        topics::FOXGLOVE_LOCATION => (
            topics::FOXGLOVE_LOCATION,
            "foxglove.LocationFix",
            &LOCATION_FIX_COMPACT,
        ),
        _ => return None,
    };
    Some(ChannelSpec {
        topic,
        schema_name,
        schema,
    })
}

fn obj(props: Value, description: &str) -> Value {
    let required: Vec<Value> = props
        .as_object()
        .map(|m| m.keys().map(|k| Value::String(k.clone())).collect())
        .unwrap_or_default();
    json!({
        "type": "object",
        "description": description,
        "properties": props,
        "required": required,
        "additionalProperties": false,
    })
}

fn nullable(r: &str) -> Value {
    json!({ "anyOf": [ { "$ref": format!("#/$defs/{r}") }, { "type": "null" } ] })
}

fn r(name: &str) -> Value {
    json!({ "$ref": format!("#/$defs/{name}") })
}

fn array_of(item: Value, n: Option<usize>) -> Value {
    match n {
        Some(n) => json!({ "type": "array", "items": item, "minItems": n, "maxItems": n }),
        None => json!({ "type": "array", "items": item }),
    }
}

fn defs() -> Value {
    let num = json!({ "type": "number" });
    let opt_num = json!({ "type": ["number", "null"] });
    let vote = json!({ "type": "number", "minimum": 0 });
    json!({
        "timestamp": { "type": "integer", "description": "nanoseconds since the Unix epoch, UTC" },
        "sensor_id": { "type": "integer", "minimum": 0, "maximum": 65535 },
        "track_id": { "type": "integer", "minimum": 0 },
        "vec2": array_of(num.clone(), Some(2)),
        "cov2": array_of(r("vec2"), Some(2)),
        "cov4": array_of(array_of(num.clone(), Some(4)), Some(4)),
        "object_class": { "enum": ["car", "bus", "truck", "motorcycle", "unknown"] },
        "sensor_kind": { "enum": ["camera", "radar"] },
        "reference_point": { "enum": [
            "centre", "front_centre", "front_left", "front_right", "rear_centre", "rear_left",
            "rear_right", "left_centre", "right_centre"
        ] },
        "sample_kind": { "enum": ["measured", "predicted", "interpolated"] },
        "trajectory_frame": { "enum": ["setup", "road", "map"] },
        "bbox": obj(json!({
            "x_min_px": num, "y_min_px": num, "x_max_px": num, "y_max_px": num,
        }), "image box, pixels"),
        "sensors": obj(json!({
            "camera": { "type": "boolean" }, "radar": { "type": "boolean" },
        }), "contributing sensor modalities"),
        "camera_detection": obj(json!({
            "t": r("timestamp"),
            "sensor": r("sensor_id"),
            "bbox": r("bbox"),
            "class": r("object_class"),
            "score": { "type": "number", "minimum": 0, "maximum": 1 },
        }), "one detection in one camera frame"),
        "radar_object": obj(json!({
            "t": r("timestamp"),
            "sensor": r("sensor_id"),
            "object_id": { "type": "integer", "minimum": 0, "maximum": 4_294_967_295_u64 },
            "position_m": r("vec2"),
            "position_cov": r("cov2"),
            "velocity_mps": r("vec2"),
            "velocity_cov": r("cov2"),
            "acceleration_mps2": nullable("vec2"),
            "heading_rad": opt_num,
            "length_m": opt_num,
            "width_m": opt_num,
            "height_m": opt_num,
            "reference_point": r("reference_point"),
            "class": r("object_class"),
            "existence_probability": opt_num,
        }), "one object of a radar object list, radar frame"),
        "track_state": obj(json!({
            "track_id": r("track_id"),
            "t": r("timestamp"),
            "position_m": r("vec2"),
            "velocity_mps": r("vec2"),
            "covariance": r("cov4"),
            "bbox": nullable("bbox"),
            "class": r("object_class"),
            "confirmed": { "type": "boolean" },
            "sensors": r("sensors"),
            "length_m": opt_num,
            "width_m": opt_num,
        }), "live state of one track, tracker (Setup) frame"),
        "lane_info": obj(json!({
            "road_id": { "type": "string" },
            "lane_id": { "type": "integer" },
            "s_m": num,
            "t_m": num,
            "heading_rel_rad": num,
        }), "position on the OpenDRIVE map"),
        "trajectory_point": obj(json!({
            "t": r("timestamp"),
            "position_m": r("vec2"),
            "velocity_mps": r("vec2"),
            "heading_rad": num,
            "covariance": r("cov4"),
            "kind": r("sample_kind"),
            "sensors": r("sensors"),
            "lane": nullable("lane_info"),
        }), "one trajectory sample"),
        "class_votes": obj(json!({
            "car": vote, "bus": vote, "truck": vote, "motorcycle": vote, "unknown": vote,
        }), "the weighted votes behind a trajectory's class: camera detection scores plus \
             radar class guesses times radar_class_weight times existence probability"),
        "trajectory": obj(json!({
            "track_id": r("track_id"),
            "class": r("object_class"),
            "class_votes": r("class_votes"),
            "length_m": opt_num,
            "width_m": opt_num,
            "height_m": opt_num,
            "frame": r("trajectory_frame"),
            "points": array_of(r("trajectory_point"), None),
        }), "a finished, smoothed track"),
        "geo_position": obj(json!({
            "latitude_deg": { "type": "number", "minimum": -90, "maximum": 90 },
            "longitude_deg": { "type": "number", "minimum": -180, "maximum": 180 },
            "altitude_m": num,
        }), "WGS84 position"),
        "sensor_health": obj(json!({
            "sensor": r("sensor_id"),
            "kind": r("sensor_kind"),
            "status": { "enum": ["ok", "degraded", "lost"] },
            "last_frame": { "anyOf": [ r("timestamp"), { "type": "null" } ] },
            "rate_hz": opt_num,
            "detail": { "type": "string" },
        }), "health of one sensor"),
        "clock_offset": obj(json!({
            "sensor": r("sensor_id"),
            "offset_secs": num,
        }), "sensor clock minus host clock, seconds"),
    })
}

fn schema(title: &str, description: &str, root: Value) -> String {
    let mut s = json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "$defs": defs(),
    });
    if let (Some(m), Some(root)) = (s.as_object_mut(), root.as_object()) {
        for (k, v) in root {
            if k != "description" {
                m.insert(k.clone(), v.clone());
            }
        }
    }
    serde_json::to_string(&s).unwrap_or_default()
}

static DETECTION_FRAME: LazyLock<String> = LazyLock::new(|| {
    schema(
        "trajx.DetectionFrame",
        "Everything the detector found in one camera frame (raw, replayable).",
        obj(
            json!({
                "t": r("timestamp"),
                "sensor": r("sensor_id"),
                "detections": array_of(r("camera_detection"), None),
            }),
            "",
        ),
    )
});

static RADAR_FRAME: LazyLock<String> = LazyLock::new(|| {
    schema(
        "trajx.RadarFrame",
        "One radar cycle's object list (raw, replayable).",
        obj(
            json!({
                "t": r("timestamp"),
                "sensor": r("sensor_id"),
                "objects": array_of(r("radar_object"), None),
            }),
            "",
        ),
    )
});

static TRACK_STATES: LazyLock<String> = LazyLock::new(|| {
    schema(
        "trajx.TrackStates",
        "All live track states after one tracker step.",
        obj(
            json!({
                "t": r("timestamp"),
                "tracks": array_of(r("track_state"), None),
            }),
            "",
        ),
    )
});

static TRAJECTORY_RECORD: LazyLock<String> = LazyLock::new(|| {
    schema(
        "trajx.TrajectoryRecord",
        "A finished trajectory, with per-sample Map and WGS84 positions when configured.",
        obj(
            json!({
                "trajectory": r("trajectory"),
                "map_positions_m": { "anyOf": [ array_of(r("vec2"), None), { "type": "null" } ] },
                "wgs84": { "anyOf": [ array_of(r("geo_position"), None), { "type": "null" } ] },
            }),
            "",
        ),
    )
});

static DIAGNOSTICS: LazyLock<String> = LazyLock::new(|| {
    schema(
        "trajx.Diagnostics",
        "Counters, gauges, sensor health and clock offsets.",
        obj(
            json!({
                "t": r("timestamp"),
                "counters": {
                    "type": "object",
                    "additionalProperties": { "type": "integer", "minimum": 0 },
                },
                "gauges": { "type": "object", "additionalProperties": { "type": "number" } },
                "sensors": array_of(r("sensor_health"), None),
                "clock_offsets": array_of(r("clock_offset"), None),
                "wall_time": { "anyOf": [ r("timestamp"), { "type": "null" } ] },
            }),
            "",
        ),
    )
});

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_has_a_parseable_schema() {
        for topic in topics::ALL {
            let spec = channel_spec(topic).expect("known topic");
            let v: Value = serde_json::from_str(spec.schema).expect("schema is JSON");
            assert_eq!(v["title"], spec.schema_name, "{topic}");
            assert!(!spec.schema.contains('\n'), "{topic} schema is not compact");
        }
        assert!(channel_spec("/nope").is_none());
        let verbatim: Value = serde_json::from_str(FOXGLOVE_SCENE_UPDATE).unwrap();
        let logged: Value =
            serde_json::from_str(channel_spec(topics::FOXGLOVE_TRACKS).unwrap().schema).unwrap();
        assert_eq!(verbatim, logged);
    }
}
