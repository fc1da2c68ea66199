//! The scene of a tracker step written straight into the message buffer: the bytes
//! `serde_json` writes for [`super::scene_of_tracks`], without building the `SceneUpdate`
//! (its strings, vectors and empty primitive arrays) first.
//!
//! `/foxglove/tracks` is the largest channel of a replay (a third of its bytes), and building
//! and serialising its scene was a quarter of the writer's time. The scene's numbers are
//! `f32` values (the precision Foxglove draws with; `/tracks` keeps the data in full `f64`),
//! written as `f32` text through `serde_json`'s own formatter (the shortest digits that read
//! back as the `f32`, 8-9 where the `f64` of that `f32` takes 16-17; a non-finite number is
//! `null`, as `serde_json` writes it), and strings that need escaping go through `serde_json`
//! itself. Tested against the serde path: the same JSON, every number the same `f32`.

use serde_json::ser::{CompactFormatter, Formatter as _};
use trajx_core::{TrackState, TrajectoryFrame};

use super::{Color, LABEL_FONT_SIZE, Quaternion, Time, TrackBox, frame_id, write_speed_text};
use crate::records::TrackStates;

/// Appends the JSON of [`super::scene_of_tracks`]`(states, lifetime_secs)` to `out`: what
/// `serde_json::to_writer` writes for it, with each number (an `f32` value there) written as
/// `f32` text.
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

/// A JSON writer over the message buffer (also [`crate::records`]' direct writer of the
/// track states).
pub(crate) struct Json<'a>(pub(crate) &'a mut Vec<u8>);

impl Json<'_> {
    pub(crate) fn raw(&mut self, s: &str) {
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

    /// A number as `serde_json` writes an `f64` (`null` when not finite).
    pub(crate) fn f64(&mut self, x: f64) {
        if x.is_finite() {
            // writing into a Vec cannot fail
            let _ = CompactFormatter.write_f64(self.0, x);
        } else {
            self.raw("null");
        }
    }

    /// `null` or the number, as `serde_json` writes an `Option<f64>`.
    pub(crate) fn opt_f64(&mut self, x: Option<f64>) {
        match x {
            Some(x) => self.f64(x),
            None => self.raw("null"),
        }
    }

    /// `[a,b,..]` of `f64`s.
    pub(crate) fn f64s(&mut self, xs: &[f64]) {
        for (i, x) in xs.iter().enumerate() {
            self.raw(if i == 0 { "[" } else { "," });
            self.f64(*x);
        }
        if xs.is_empty() {
            self.raw("[");
        }
        self.raw("]");
    }

    pub(crate) fn i64(&mut self, x: i64) {
        let _ = CompactFormatter.write_i64(self.0, x);
    }

    pub(crate) fn bool(&mut self, x: bool) {
        self.raw(if x { "true" } else { "false" });
    }

    /// A number of the scene, as `f32` text (`null` when not finite as an `f32`).
    fn f32(&mut self, x: f64) {
        let x = x as f32;
        if x.is_finite() {
            // writing into a Vec cannot fail
            let _ = CompactFormatter.write_f32(self.0, x);
        } else {
            self.raw("null");
        }
    }

    pub(crate) fn u64(&mut self, x: u64) {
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
            self.f32(*v);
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
        self.raw(",\"frame_locked\":false,\"metadata\":[{\"key\":\"track_id\",\"value\":\"");
        // the id, the class name, `true`/`false` and the speed's digits need no escaping
        self.u64(id);
        self.raw("\"},{\"key\":\"class\",\"value\":\"");
        self.raw(s.class.name());
        self.raw("\"},{\"key\":\"confirmed\",\"value\":\"");
        self.raw(if s.confirmed { "true" } else { "false" });
        self.raw("\"},{\"key\":\"speed_mps\",\"value\":\"");
        write_speed_text(s, self.0);
        self.raw("\"}");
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
        self.f32(LABEL_FONT_SIZE);
        self.raw(",\"scale_invariant\":true,\"color\":");
        self.color(Color {
            r: 1.0,
            g: 1.0,
            b: 1.0,
            a: 1.0,
        });
        self.raw(",\"text\":\"");
        self.u64(id);
        self.raw(" ");
        self.raw(s.class.name());
        self.raw("\"}],\"models\":[]}");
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

    /// The JSON with every number outside a string replaced by `#`, and the numbers.
    fn skeleton(json: &[u8]) -> (String, Vec<String>) {
        let text = String::from_utf8_lossy(json);
        let (mut out, mut numbers) = (String::new(), Vec::new());
        let (mut in_string, mut escaped) = (false, false);
        let mut chars = text.chars().peekable();
        while let Some(c) = chars.next() {
            if in_string {
                out.push(c);
                match c {
                    _ if escaped => escaped = false,
                    '\\' => escaped = true,
                    '"' => in_string = false,
                    _ => {}
                }
            } else if c == '-' || c.is_ascii_digit() {
                let mut n = c.to_string();
                while let Some(&d) = chars.peek() {
                    if !(d.is_ascii_digit() || "+-.eE".contains(d)) {
                        break;
                    }
                    n.push(d);
                    chars.next();
                }
                out.push('#');
                numbers.push(n);
            } else {
                in_string = c == '"';
                out.push(c);
            }
        }
        (out, numbers)
    }

    /// `ours` is the serde JSON `theirs` with each number written as `f32` text: the same
    /// bytes around the numbers; integers equal; each of our floats parses (as `f32`) to the
    /// `f32` that serde's number is, in no more digits.
    fn same_scene(ours: &[u8], theirs: &[u8]) -> Result<(), String> {
        let (ours_skeleton, ours_numbers) = skeleton(ours);
        let (theirs_skeleton, theirs_numbers) = skeleton(theirs);
        if ours_skeleton != theirs_skeleton || ours_numbers.len() != theirs_numbers.len() {
            return Err(format!(
                "different JSON:\n{}\n{}",
                String::from_utf8_lossy(ours),
                String::from_utf8_lossy(theirs)
            ));
        }
        for (a, b) in ours_numbers.iter().zip(&theirs_numbers) {
            let integer = |n: &str| !n.contains(['.', 'e', 'E']);
            let same = if integer(a) && integer(b) {
                a == b
            } else {
                let ours_f32 = a.parse::<f32>().map_err(|e| format!("{a}: {e}"))?;
                let theirs_f64 = b.parse::<f64>().map_err(|e| format!("{b}: {e}"))?;
                // serde's number is an f32 value in f64: exact as an f32
                f64::from(ours_f32) == theirs_f64 && a.len() <= b.len()
            };
            if !same {
                return Err(format!("number {a} (ours) against {b} (serde)"));
            }
        }
        Ok(())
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
            prop_assert_eq!(same_scene(&ours, &theirs), Ok(()));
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
        assert_eq!(same_scene(&ours, &serde_bytes(&states, 0.5)), Ok(()));
        // beyond f32's range: null on both paths, as a non-finite f64 is
        let text = String::from_utf8_lossy(&ours);
        assert!(text.contains("\"x\":null"), "{text}");
    }

    #[test]
    fn scene_numbers_are_f32_text() {
        let states = TrackStates {
            t: Timestamp::from_nanos(5),
            tracks: vec![state(
                1,
                5,
                [39.044_047_323_089_76, 5.509_892_336_674_243],
                [-30.9, 0.01],
                (Some(4.440_928_859_248_638), None),
                0,
                true,
            )],
        };
        let mut ours = Vec::new();
        write_scene_of_tracks(&states, 0.5, &mut ours);
        let theirs = serde_bytes(&states, 0.5);
        assert_eq!(same_scene(&ours, &theirs), Ok(()));
        let text = String::from_utf8_lossy(&ours);
        // the box size as f32 text, the colour's 0.2 as 0.2 (f64 text of the f32: 0.2000000029..)
        assert!(text.contains("\"size\":{\"x\":4.440929,"), "{text}");
        assert!(text.contains("\"color\":{\"r\":0.2,"), "{text}");
        assert!(ours.len() < theirs.len());
    }
}
