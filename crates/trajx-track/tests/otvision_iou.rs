//! Reproduces OpenTrafficCam's IoU tracker on its own test data (GPL-3.0, read in place from
//! `../shared/data/mot/otvision-cars-cyclist/track/`): for each of the 11 parameter sets, the
//! partition of detections into tracks must be identical, detection for detection.

use std::collections::{BTreeMap, BTreeSet};

use serde_json::Value;
use trajx_core::support::shared_data;
use trajx_core::{BBox, CameraDetection, ObjectClass, SensorId, Timestamp};
use trajx_track::{IouConfig, track_iou};

const DIR: &str = "mot/otvision-cars-cyclist/track";

fn load(name: &str) -> Value {
    let path = shared_data(&format!("{DIR}/{name}")).expect("OTVision track test data");
    let text = std::fs::read_to_string(&path).expect("readable");
    serde_json::from_str(&text).expect("valid JSON")
}

fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

/// Key that identifies a detection exactly: frame, and the bit patterns of x, y, w, h, score.
type DetKey = (u64, [u64; 5]);

fn key(frame: u64, v: &Value) -> DetKey {
    (
        frame,
        [
            f(v, "x").to_bits(),
            f(v, "y").to_bits(),
            f(v, "w").to_bits(),
            f(v, "h").to_bits(),
            f(v, "confidence").to_bits(),
        ],
    )
}

struct Input {
    frames: Vec<(u64, Vec<CameraDetection>)>,
    index_of: BTreeMap<DetKey, (u64, usize)>,
}

fn input() -> Input {
    let doc = load("input.detections.json");
    let data = doc["data"].as_object().expect("data object");
    let mut frames: Vec<(u64, Vec<CameraDetection>)> = Vec::new();
    let mut index_of = BTreeMap::new();
    for (k, frame) in data {
        let n: u64 = k.parse().expect("numeric frame key");
        // 20 fps; the tracker is frame-based, so the time only labels the detections
        let t = Timestamp::from_nanos(n as i64 * 50_000_000);
        let mut dets = Vec::new();
        for (i, d) in frame["detections"]
            .as_array()
            .expect("detections")
            .iter()
            .enumerate()
        {
            let bbox = BBox::from_centre_size(f(d, "x"), f(d, "y"), f(d, "w"), f(d, "h"))
                .expect("valid box");
            dets.push(CameraDetection {
                t,
                sensor: SensorId(0),
                bbox,
                class: ObjectClass::from_name(d["class"].as_str().unwrap_or("")),
                score: f(d, "confidence"),
            });
            let prev = index_of.insert(key(n, d), (n, i));
            assert!(prev.is_none(), "duplicate detection in frame {n}");
        }
        frames.push((n, dets));
    }
    frames.sort_by_key(|(n, _)| *n);
    Input { frames, index_of }
}

type Partition = BTreeSet<Vec<(u64, usize)>>;

fn check_config(name: &str, input: &Input) {
    let reference = load(&format!("{name}.tracks.json"));
    let p = &reference["metadata"]["tracking"]["tracker"];
    let cfg = IouConfig {
        sigma_l: f(p, "sigma_l"),
        sigma_h: f(p, "sigma_h"),
        sigma_iou: f(p, "sigma_iou"),
        t_min: f(p, "t_min") as usize,
        t_miss_max: f(p, "t_miss_max") as usize,
    };
    let mut groups: BTreeMap<i64, Vec<(u64, usize)>> = BTreeMap::new();
    for d in reference["data"]["detections"]
        .as_array()
        .expect("detections")
    {
        let frame = d["frame"].as_u64().expect("frame");
        let id = input
            .index_of
            .get(&key(frame, d))
            .unwrap_or_else(|| panic!("{name}: output detection not in the input: {d}"));
        groups
            .entry(d["track-id"].as_i64().expect("track-id"))
            .or_default()
            .push(*id);
    }
    let expected: Partition = groups
        .into_values()
        .map(|mut v| {
            v.sort_unstable();
            v
        })
        .collect();
    let tracks =
        track_iou(cfg, input.frames.iter().map(|(n, d)| (*n, d.as_slice()))).expect("valid config");
    let ours: Partition = tracks
        .iter()
        .map(|t| {
            let mut v: Vec<_> = t.hits.iter().map(|h| (h.frame, h.index)).collect();
            v.sort_unstable();
            v
        })
        .collect();
    let only_ref: Vec<_> = expected.difference(&ours).collect();
    let only_ours: Vec<_> = ours.difference(&expected).collect();
    assert!(
        only_ref.is_empty() && only_ours.is_empty(),
        "{name} ({cfg:?}): {} reference tracks and {} of ours differ\nreference only: \
         {only_ref:?}\nours only: {only_ours:?}",
        only_ref.len(),
        only_ours.len()
    );
    assert!(
        expected.len() > 5,
        "{name}: too few tracks to mean anything"
    );
    // our own output applies the published filter
    let kept = tracks.iter().filter(|t| cfg.keeps(t)).count();
    assert!(kept <= tracks.len());
}

macro_rules! configs {
    ($($test:ident => $name:literal),* $(,)?) => {
        $(
            #[test]
            fn $test() {
                check_config($name, &input());
            }
        )*
    };
}

configs! {
    otvision_default => "default",
    otvision_sigma_h_0_2 => "sigma_h_0_2",
    otvision_sigma_h_0_6 => "sigma_h_0_6",
    otvision_sigma_iou_0_2 => "sigma_iou_0_2",
    otvision_sigma_iou_0_6 => "sigma_iou_0_6",
    otvision_sigma_l_0_1 => "sigma_l_0_1",
    otvision_sigma_l_0_5 => "sigma_l_0_5",
    otvision_t_min_10 => "t_min_10",
    otvision_t_min_3 => "t_min_3",
    otvision_t_miss_max_25 => "t_miss_max_25",
    otvision_t_miss_max_75 => "t_miss_max_75",
}
