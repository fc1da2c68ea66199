//! The track states of a tracker step written straight into the message buffer: the bytes
//! `serde_json` writes for [`TrackStates`], without its per-field serialiser calls (each
//! key escaped anew, each number and bracket through the serialiser's state).
//!
//! `/tracks` is the data of record of the live tracks (every number full `f64`, as
//! `serde_json` writes it) and, with its scene, most of what a replay writes. Tested byte for
//! byte against `serde_json` (proptest).

use trajx_core::TrackState;

use super::TrackStates;
use crate::foxglove::direct::Json;

/// Appends the JSON of `states` to `out`: byte for byte what `serde_json::to_writer` writes.
pub(crate) fn write_track_states(states: &TrackStates, out: &mut Vec<u8>) {
    let mut w = Json(out);
    w.raw("{\"t\":");
    w.i64(states.t.as_nanos());
    w.raw(",\"tracks\":[");
    for (i, s) in states.tracks.iter().enumerate() {
        if i > 0 {
            w.raw(",");
        }
        track(&mut w, s);
    }
    w.raw("]}");
}

fn track(w: &mut Json<'_>, s: &TrackState) {
    w.raw("{\"track_id\":");
    w.u64(s.track_id.0);
    w.raw(",\"t\":");
    w.i64(s.t.as_nanos());
    w.raw(",\"position_m\":");
    w.f64s(&s.position_m);
    w.raw(",\"velocity_mps\":");
    w.f64s(&s.velocity_mps);
    w.raw(",\"covariance\":[");
    for (i, row) in s.covariance.iter().enumerate() {
        if i > 0 {
            w.raw(",");
        }
        w.f64s(row);
    }
    w.raw("],\"bbox\":");
    match &s.bbox {
        Some(b) => {
            w.raw("{\"x_min_px\":");
            w.f64(b.x_min_px);
            w.raw(",\"y_min_px\":");
            w.f64(b.y_min_px);
            w.raw(",\"x_max_px\":");
            w.f64(b.x_max_px);
            w.raw(",\"y_max_px\":");
            w.f64(b.y_max_px);
            w.raw("}");
        }
        None => w.raw("null"),
    }
    // class names are plain snake_case words: no escaping
    w.raw(",\"class\":\"");
    w.raw(s.class.name());
    w.raw("\",\"confirmed\":");
    w.bool(s.confirmed);
    w.raw(",\"sensors\":{\"camera\":");
    w.bool(s.sensors.camera);
    w.raw(",\"radar\":");
    w.bool(s.sensors.radar);
    w.raw("},\"length_m\":");
    w.opt_f64(s.length_m);
    w.raw(",\"width_m\":");
    w.opt_f64(s.width_m);
    w.raw("}");
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;
    use trajx_core::{BBox, ObjectClass, Sensors, Timestamp, TrackId};

    use super::*;

    /// Finite numbers of every size, and the non-finite ones (`null` in JSON).
    fn number() -> impl Strategy<Value = f64> {
        prop_oneof![
            8 => any::<f64>().prop_filter("finite", |x| x.is_finite()),
            2 => -1e4..1e4f64,
            1 => Just(f64::NAN),
            1 => Just(f64::NEG_INFINITY),
            1 => Just(0.0),
        ]
    }

    prop_compose! {
        fn track_state()(
            id in any::<u64>(),
            t in any::<i64>(),
            p in prop::array::uniform2(number()),
            v in prop::array::uniform2(number()),
            cov in prop::collection::vec(number(), 16),
            bbox in prop::option::of(prop::collection::vec(number(), 4)),
            class in 0..ObjectClass::ALL.len(),
            confirmed in any::<bool>(),
            camera in any::<bool>(),
            radar in any::<bool>(),
            length in prop::option::of(number()),
            width in prop::option::of(number()),
        ) -> TrackState {
            TrackState {
                track_id: TrackId(id),
                t: Timestamp::from_nanos(t),
                position_m: p,
                velocity_mps: v,
                covariance: std::array::from_fn(|r| std::array::from_fn(|c| cov[4 * r + c])),
                bbox: bbox.map(|b| BBox {
                    x_min_px: b[0],
                    y_min_px: b[1],
                    x_max_px: b[2],
                    y_max_px: b[3],
                }),
                class: ObjectClass::ALL[class],
                confirmed,
                sensors: Sensors { camera, radar },
                length_m: length,
                width_m: width,
            }
        }
    }

    proptest! {
        #[test]
        fn the_same_bytes_as_serde(
            t in any::<i64>(),
            tracks in prop::collection::vec(track_state(), 0..5),
        ) {
            let states = TrackStates { t: Timestamp::from_nanos(t), tracks };
            let mut ours = Vec::new();
            write_track_states(&states, &mut ours);
            let theirs = serde_json::to_vec(&states).unwrap_or_default();
            prop_assert_eq!(String::from_utf8_lossy(&ours), String::from_utf8_lossy(&theirs));
        }
    }
}
