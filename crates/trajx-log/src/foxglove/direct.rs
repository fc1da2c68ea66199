//! The scene of a tracker step written straight into the message buffer: the bytes
//! `serde_json` writes for [`super::scene_of_tracks`], without building the `SceneUpdate`
//! (its strings, vectors and empty primitive arrays) first.
//!
//! `/foxglove/tracks` is the largest channel of a replay (a third of its bytes), and building
//! and serialising its scene was a quarter of the writer's time. Numbers go through
//! `serde_json`'s own formatter (the same digits; a non-finite number is `null`, as
//! `serde_json` writes it), and strings that need escaping through `serde_json` itself, so the
//! bytes are the same (tested against the serde path).

use serde_json::ser::{CompactFormatter, Formatter as _};
use trajx_core::{TrackState, TrajectoryFrame};

use super::{Color, LABEL_FONT_SIZE, Quaternion, Time, TrackBox, frame_id, speed_text};
use crate::records::TrackStates;

/// Appends the JSON of [`super::scene_of_tracks`]`(states, lifetime_secs)` to `out`, byte for
/// byte what `serde_json::to_writer` writes for it.
pub fn write_scene_of_tracks(states: &TrackStates, lifetime_secs: f64, out: &mut Vec<u8>) {
    let mut w = Json(out);
    w.raw("{\"deletions\":[{\"timestamp\":");
    w.time(Time::from_timestamp(states.t));
    w.raw(",\"type\":1,\"id\":\"\"}],\"entities\":[");
    let lifetime = Time::from_secs(lifetime_secs);
    for (i, s) in states.tracks.iter().enumerate() {
        if i > 0 {
            w.raw(",");
        }
        w.track(s, lifetime);
    }
    w.raw("]}");
}

/// A JSON writer over the message buffer.
struct Json<'a>(&'a mut Vec<u8>);

impl Json<'_> {
    fn raw(&mut self, s: &str) {
        self.0.extend_from_slice(s.as_bytes());
    }

    /// A JSON string; one that needs escaping goes through `serde_json`.
    fn string(&mut self, s: &str) {
        if s.bytes().all(|b| b >= 0x20 && b != b'"' && b != b'\\') {
            self.0.push(b'"');
            self.raw(s);
            self.0.push(b'"');
        } else {
            // writing into a Vec cannot fail
            let _ = serde_json::to_writer(&mut *self.0, s);
        }
    }

    fn f64(&mut self, x: f64) {
        if x.is_finite() {
            // writing into a Vec cannot fail
            let _ = CompactFormatter.write_f64(self.0, x);
        } else {
            self.raw("null");
        }
    }

    fn u64(&mut self, x: u64) {
        let _ = CompactFormatter.write_u64(self.0, x);
    }

    fn time(&mut self, t: Time) {
        self.raw("{\"sec\":");
        self.u64(u64::from(t.sec));
        self.raw(",\"nsec\":");
        self.u64(u64::from(t.nsec));
        self.raw("}");
    }

    /// An object of numbers, `{"k":v,...}`.
    fn numbers(&mut self, fields: &[(&str, f64)]) {
        for (i, (key, v)) in fields.iter().enumerate() {
            self.raw(if i == 0 { "{\"" } else { ",\"" });
            self.raw(key);
            self.raw("\":");
            self.f64(*v);
        }
        self.raw("}");
    }

    /// `{"x":..,"y":..,"z":..}` (a `Vector3` or `Point3`).
    fn xyz(&mut self, x: f64, y: f64, z: f64) {
        self.numbers(&[("x", x), ("y", y), ("z", z)]);
    }

    fn pose(&mut self, position: [f64; 3], q: Quaternion) {
        self.raw("{\"position\":");
        self.xyz(position[0], position[1], position[2]);
        self.raw(",\"orientation\":");
        self.numbers(&[("x", q.x), ("y", q.y), ("z", q.z), ("w", q.w)]);
        self.raw("}");
    }

    fn color(&mut self, c: Color) {
        self.numbers(&[("r", c.r), ("g", c.g), ("b", c.b), ("a", c.a)]);
    }

    fn key_value(&mut self, key: &str, value: &str) {
        self.raw("{\"key\":");
        self.string(key);
        self.raw(",\"value\":");
        self.string(value);
        self.raw("}");
    }

    /// One track's entity, as [`super::track_entity`] builds it.
    fn track(&mut self, s: &TrackState, lifetime: Time) {
        let b = TrackBox::of(s);
        let id = s.track_id.0;
        self.raw("{\"timestamp\":");
        self.time(Time::from_timestamp(s.t));
        self.raw(",\"frame_id\":");
        self.string(frame_id(TrajectoryFrame::Setup));
        self.raw(",\"id\":\"track/");
        self.u64(id);
        self.raw("\",\"lifetime\":");
        self.time(lifetime);
        self.raw(",\"frame_locked\":false,\"metadata\":[");
        self.key_value("track_id", &id.to_string());
        self.raw(",");
        self.key_value("class", s.class.name());
        self.raw(",");
        self.key_value("confirmed", if s.confirmed { "true" } else { "false" });
        self.raw(",");
        self.key_value("speed_mps", &speed_text(s));
        self.raw("],\"arrows\":[],\"cubes\":[{\"pose\":");
        self.pose(
            [b.centre.x, b.centre.y, b.centre.z],
            Quaternion::from_yaw(b.heading_rad),
        );
        self.raw(",\"size\":");
        self.xyz(b.length, b.width, b.height);
        self.raw(",\"color\":");
        self.color(Color::of_class(s.class, b.alpha));
        self.raw("}],\"spheres\":[],\"cylinders\":[],\"lines\":[],\"triangles\":[],\"texts\":[{\"pose\":");
        self.pose(
            [b.centre.x, b.centre.y, b.height + 0.5],
            Quaternion::IDENTITY,
        );
        self.raw(",\"billboard\":true,\"font_size\":");
        self.f64(LABEL_FONT_SIZE);
        self.raw(",\"scale_invariant\":true,\"color\":");
        self.color(Color {
            r: 1.0,
            g: 1.0,
            b: 1.0,
            a: 1.0,
        });
        self.raw(",\"text\":");
        self.string(&format!("{id} {}", s.class));
        self.raw("}],\"models\":[]}");
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;
    use trajx_core::{BBox, ObjectClass, Sensors, Timestamp, TrackId};

    use super::*;

    fn state(
        id: u64,
        t_ns: i64,
        p: [f64; 2],
        v: [f64; 2],
        dims: (Option<f64>, Option<f64>),
        class: usize,
        confirmed: bool,
    ) -> TrackState {
        TrackState {
            track_id: TrackId(id),
            t: Timestamp::from_nanos(t_ns),
            position_m: p,
            velocity_mps: v,
            covariance: [[0.0; 4]; 4],
            bbox: Some(BBox {
                x_min_px: 1.0,
                y_min_px: 2.0,
                x_max_px: 3.0,
                y_max_px: 4.0,
            }),
            class: ObjectClass::ALL[class % ObjectClass::ALL.len()],
            confirmed,
            sensors: Sensors::default(),
            length_m: dims.0,
            width_m: dims.1,
        }
    }

    fn serde_bytes(states: &TrackStates, lifetime_secs: f64) -> Vec<u8> {
        serde_json::to_vec(&super::super::scene_of_tracks(states, lifetime_secs))
            .unwrap_or_default()
    }

    proptest! {
        #[test]
        fn the_same_bytes_as_serde(
            tracks in prop::collection::vec(
                (any::<u64>(), 0..i64::MAX, prop::array::uniform2(-1e4..1e4f64),
                 prop::array::uniform2(-60.0..60.0f64), prop::option::of(0.5..30.0f64),
                 prop::option::of(0.5..4.0f64), 0..8usize, any::<bool>()),
                0..6),
            t_ns in -10i64..i64::MAX,
            lifetime_secs in 0.0..10.0f64,
        ) {
            let states = TrackStates {
                t: Timestamp::from_nanos(t_ns),
                tracks: tracks
                    .into_iter()
                    .map(|(id, t, p, v, l, w, c, conf)| state(id, t, p, v, (l, w), c, conf))
                    .collect(),
            };
            let mut ours = Vec::new();
            write_scene_of_tracks(&states, lifetime_secs, &mut ours);
            let theirs = serde_bytes(&states, lifetime_secs);
            prop_assert_eq!(String::from_utf8_lossy(&ours), String::from_utf8_lossy(&theirs));
        }
    }

    #[test]
    fn standing_and_non_finite_tracks_match_too() {
        let states = TrackStates {
            t: Timestamp::from_nanos(5),
            tracks: vec![
                state(1, 5, [1.0, 2.0], [0.0, 0.0], (None, None), 0, false),
                state(
                    2,
                    5,
                    [f64::NAN, 2.0],
                    [f64::INFINITY, 0.0],
                    (Some(4.0), None),
                    1,
                    true,
                ),
                state(
                    3,
                    5,
                    [1e300, -1e-300],
                    [0.05, 0.05],
                    (None, Some(2.0)),
                    2,
                    true,
                ),
            ],
        };
        let mut ours = Vec::new();
        write_scene_of_tracks(&states, 0.5, &mut ours);
        assert_eq!(
            String::from_utf8_lossy(&ours),
            String::from_utf8_lossy(&serde_bytes(&states, 0.5))
        );
    }
}
