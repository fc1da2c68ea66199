//! Live GStreamer streams (feature `live`): a live test source at 20 fps, its end, a stalled
//! stream, a pipeline that does not parse, and the restart wrapper reopening a stream that ends.
//! Frames arrive as YUV 4:2:0 (I420) in GStreamer's padded layout, which a solid colour at an
//! odd size checks.
#![cfg(feature = "live")]

use trajx_detect::SourceError;
use trajx_detect::live::{LiveConfig, LiveSource};
use trajx_detect::source::{FrameImage, FrameSource, RestartPolicy, Restarting};

const TEST_SRC: &str = "videotestsrc is-live=true num-buffers=10 pattern=ball ! \
                        video/x-raw,width=322,height=240,framerate=20/1";

/// Room in the appsink for every frame a test stream sends: a test thread that a loaded machine
/// holds up for more than two frame intervals would otherwise lose frames (as a live source
/// should), and the counts below would depend on the machine's speed.
const ROOM_FOR_ALL: LiveConfig = LiveConfig {
    stall_timeout_secs: 5.0,
    max_queued_frames: 16,
};

#[test]
fn live_test_source_delivers_timed_yuv_frames_then_ends() {
    let mut src = LiveSource::open(TEST_SRC, ROOM_FOR_ALL).expect("pipeline plays");
    let mut frames = Vec::new();
    while let Some(f) = src.next_frame().expect("no stream error") {
        frames.push(f);
    }
    assert_eq!(frames.len(), 10);
    // 322 px: rows padded to 4 bytes by GStreamer (324 luma, 164 chroma) must be unpadded.
    assert!(frames.iter().all(|f| f.image.dimensions() == (322, 240)));
    assert!(
        frames
            .iter()
            .all(|f| matches!(f.image, FrameImage::Yuv420(_)))
    );
    for w in frames.windows(2) {
        let dt = w[1].t.secs_since(w[0].t);
        assert!((dt - 0.05).abs() < 1e-3, "frame spacing {dt}");
        assert_eq!(w[1].index, w[0].index + 1);
    }
    let now = trajx_core::Timestamp::from_nanos(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .expect("clock")
            .as_nanos() as i64,
    );
    let age = now.secs_since(frames[0].t);
    assert!(
        (0.0..30.0).contains(&age),
        "first frame stamped {age} s ago"
    );
    // The ball moves: consecutive frames differ.
    assert_ne!(frames[0].image, frames[5].image);
}

#[test]
fn an_odd_sized_solid_colour_comes_back_in_every_pixel() {
    // 323x241: padded luma and chroma rows, an odd number of luma rows before the chroma.
    let mut src = LiveSource::open(
        "videotestsrc num-buffers=1 pattern=solid-color foreground-color=0xff3070b0 ! \
         video/x-raw,width=323,height=241",
        LiveConfig::default(),
    )
    .expect("plays");
    let frame = src.next_frame().expect("ok").expect("a frame");
    let FrameImage::Yuv420(yuv) = &frame.image else {
        panic!("an I420 frame");
    };
    let rgb = yuv.to_rgb();
    assert_eq!(rgb.dimensions(), (323, 241));
    let mut worst = 0i32;
    for p in rgb.pixels() {
        for (c, want) in [0x30, 0x70, 0xb0].into_iter().enumerate() {
            worst = worst.max((i32::from(p[c]) - want).abs());
        }
    }
    // GStreamer's and this crate's BT.601 conversions round differently.
    assert!(worst <= 3, "worst channel difference {worst}");
    assert!(src.next_frame().expect("end").is_none());
}

#[test]
fn a_stalled_stream_is_reported() {
    // One frame a minute: the second frame does not come within the 2 s timeout. (The timeout
    // also bounds the wait for the first frame, so it leaves a loaded machine time to start
    // the pipeline.)
    let cfg = LiveConfig {
        stall_timeout_secs: 2.0,
        ..LiveConfig::default()
    };
    let mut src = LiveSource::open(
        "videotestsrc is-live=true ! video/x-raw,width=64,height=48,framerate=1/60",
        cfg,
    )
    .expect("plays");
    assert!(src.next_frame().expect("first frame").is_some());
    match src.next_frame() {
        Err(SourceError::Stalled { waited_secs, .. }) => assert!((waited_secs - 2.0).abs() < 1e-12),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_pipeline_that_does_not_parse_is_a_stream_error() {
    match LiveSource::open("no_such_element_xyz", LiveConfig::default()) {
        Err(SourceError::Stream { stream, .. }) => assert_eq!(stream, "no_such_element_xyz"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn restarting_reopens_an_ended_stream() {
    let open = || {
        LiveSource::open(
            "videotestsrc is-live=true num-buffers=3 ! video/x-raw,width=32,height=24,framerate=50/1",
            ROOM_FOR_ALL,
        )
    };
    let policy = RestartPolicy {
        initial_backoff_secs: 0.01,
        max_backoff_secs: 0.05,
        max_attempts: None,
    };
    let mut src = Restarting::new(open, policy);
    let mut last = None;
    for i in 0..8u64 {
        let f = src.next_frame().expect("ok").expect("a frame");
        assert_eq!(f.index, i);
        if let Some(t) = last {
            assert!(f.t > t, "time goes forward across restarts");
        }
        last = Some(f.t);
    }
    assert_eq!(src.restarts(), 2);
}
