//! The fused tracker (camera-only mode) on REAL detections with REAL metric positions:
//! OpenTrafficCam's test clip (GPL-3.0, read in place), whose every detection OTVision itself
//! transformed to UTM with the clip's surveyed reference points
//! (`transform/utm-reference.csv`, with OTVision's own IoU track ids for the default config).
//! The covariance is not in the data: an isotropic 0.5 m standard deviation is assumed.

#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use std::collections::{BTreeMap, BTreeSet};

use trajx_core::support::shared_data;
use trajx_core::{
    BBox, CameraDetection, CameraMeasurement, ObjectClass, SensorFrame, SensorId, Timestamp,
};
use trajx_track::{FinaliseConfig, FusionConfig, FusionTracker, Observation, SensorMode, finalise};

struct Row {
    frame: u64,
    otv_track: u64,
    m: CameraMeasurement,
}

fn rows() -> Vec<Row> {
    let path = shared_data("mot/otvision-cars-cyclist/transform/utm-reference.csv")
        .expect("OTVision UTM reference");
    let text = std::fs::read_to_string(path).unwrap();
    let mut out = Vec::new();
    let mut origin = None;
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), 10, "{line}");
        let num = |i: usize| f[i].parse::<f64>().unwrap();
        let frame: u64 = f[0].parse().unwrap();
        let (e, n) = (num(8), num(9));
        let (e0, n0) = *origin.get_or_insert((e, n));
        let t = Timestamp::from_nanos(frame as i64 * 50_000_000);
        let detection = CameraDetection {
            t,
            sensor: SensorId(1),
            bbox: BBox::from_centre_size(num(4), num(5), num(6), num(7)).unwrap(),
            class: ObjectClass::from_name(f[2]),
            score: num(3),
        };
        out.push(Row {
            frame,
            otv_track: f[1].parse().unwrap(),
            m: CameraMeasurement {
                detection,
                position_m: [e - e0, n - n0],
                position_cov: [[0.25, 0.0], [0.0, 0.25]],
                width_m: None,
            },
        });
    }
    out
}

#[test]
fn fused_camera_only_on_real_detections() {
    let rows = rows();
    assert_eq!(rows.len(), 475);
    let mut frames: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
    for (i, r) in rows.iter().enumerate() {
        frames.entry(r.frame).or_default().push(i);
    }
    let mut tr = FusionTracker::new(FusionConfig {
        mode: SensorMode::CameraOnly,
        ..FusionConfig::default()
    })
    .unwrap();
    let mut finished = Vec::new();
    // (t_ns, index in frame) -> row
    let mut row_of = BTreeMap::new();
    for (frame, idx) in &frames {
        let t = Timestamp::from_nanos(*frame as i64 * 50_000_000);
        for (k, &i) in idx.iter().enumerate() {
            row_of.insert((t.as_nanos(), k), i);
        }
        let out = tr
            .process(&SensorFrame::Camera {
                t,
                sensor: SensorId(1),
                measurements: idx.iter().map(|&i| rows[i].m).collect(),
            })
            .unwrap();
        assert!(out.skipped.is_empty());
        finished.extend(out.finished);
    }
    finished.extend(tr.finish_all());
    let stats = *tr.stats();
    eprintln!("{stats:?}");
    let mut otv_of_fused = Vec::new();
    for f in &finished {
        let ids: Vec<u64> = f
            .steps
            .iter()
            .filter_map(|s| match &s.observation {
                Some(Observation::Camera { index, .. }) => {
                    Some(rows[row_of[&(s.t.as_nanos(), *index)]].otv_track)
                }
                _ => None,
            })
            .collect();
        let set: BTreeSet<u64> = ids.iter().copied().collect();
        eprintln!(
            "fused {} ({} hits): otvision tracks {set:?}",
            f.track_id, f.hits
        );
        otv_of_fused.push(set);
        let traj = finalise(f, &FinaliseConfig::default()).unwrap();
        assert!(
            traj.points
                .iter()
                .all(|p| p.position_m.iter().all(|v| v.is_finite()))
        );
    }
    let mut otv_sizes: BTreeMap<u64, usize> = BTreeMap::new();
    for r in &rows {
        *otv_sizes.entry(r.otv_track).or_default() += 1;
    }
    eprintln!("otvision track sizes: {otv_sizes:?}");

    // frames of each OTVision track
    let mut otv_frames: BTreeMap<u64, BTreeSet<u64>> = BTreeMap::new();
    for r in &rows {
        otv_frames.entry(r.otv_track).or_default().insert(r.frame);
    }
    // 1. no fused track merges OTVision tracks that coexist in time (two objects); the
    //    cyclist's "person" and "bicycle" boxes make OTVision tracks that overlap by a frame,
    //    so coexisting means sharing more than two frames
    for set in &otv_of_fused {
        let v: Vec<u64> = set.iter().copied().collect();
        for (a, x) in v.iter().enumerate() {
            for y in &v[a + 1..] {
                assert!(
                    otv_frames[x].intersection(&otv_frames[y]).count() <= 2,
                    "fused track mixes coexisting OTVision tracks {x} and {y}"
                );
            }
        }
    }
    // 2. the cyclist: OTVision fragments it (18, then 39 and 42 once it speeds up in the image);
    //    the Kalman prediction keeps it as one track
    let cyclist: Vec<_> = otv_of_fused.iter().filter(|s| s.contains(&18)).collect();
    assert_eq!(cyclist.len(), 1);
    assert!(
        cyclist[0].contains(&39) && cyclist[0].contains(&42),
        "{cyclist:?}"
    );
    // 3. the parked vehicle detected twice per frame ("truck" 5 and "car" 7, same box) is one
    //    track, the other detections counted as duplicates
    let parked = otv_of_fused
        .iter()
        .filter(|s| s.contains(&5) || s.contains(&7))
        .count();
    assert_eq!(parked, 1);
    assert!(stats.duplicate_detections >= 60, "{stats:?}");
    // 4. every other long OTVision track that passes sigma_h is exactly one fused track
    for (id, n) in &otv_sizes {
        let best = rows
            .iter()
            .filter(|r| r.otv_track == *id)
            .map(|r| r.m.detection.score)
            .fold(0.0, f64::max);
        if *n >= 20 && best >= 0.42 && *id != 7 {
            let owners = otv_of_fused.iter().filter(|s| s.contains(id)).count();
            assert_eq!(owners, 1, "OTVision track {id} is in {owners} fused tracks");
        }
    }
    assert_eq!(finished.len(), 6);
}
