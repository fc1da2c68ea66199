//! Live camera streams (RTSP, V4L2, anything GStreamer can open) as a [`FrameSource`]
//! (cargo feature `live`, off by default).
//!
//! Set-up (Debian 12): `apt-get install libgstreamer1.0-dev libgstreamer-plugins-base1.0-dev
//! gstreamer1.0-plugins-base` to build and for `videotestsrc` / `videoconvert` / `appsink`;
//! `gstreamer1.0-plugins-good` for `rtspsrc`, `rtph264depay` and `v4l2src`, and
//! `gstreamer1.0-libav` (or `gstreamer1.0-plugins-bad` with OpenH264) for H.264 decoding.
//!
//! The caller gives the source part of a `gst-launch` pipeline, for example
//! [`LiveSource::rtsp_pipeline`] or [`LiveSource::v4l2_pipeline`]; this module appends
//! `videoconvert ! video/x-raw,format=I420 ! appsink`, so frames arrive as YUV 4:2:0 in memory
//! (what H.264 decoders give, so `videoconvert` passes them through; the detector resizes them
//! before converting to RGB) and are never written to disk. The planes are read in GStreamer's
//! default I420 layout (rows padded to 4 bytes, the chroma planes after the luma rows rounded
//! to an even count), which `appsink` receives as it asks for no video meta. The colour matrix
//! is taken as BT.601, as for video files: a BT.709 stream (most HD cameras) is decoded with a
//! slightly different matrix, a few levels off in saturated colours.
//!
//! Timestamps: each buffer's presentation time is pipeline running time; it is mapped to UTC
//! with the wall-clock time at which the pipeline's running time was zero (measured once when
//! the pipeline starts playing). A stream that delivers no frame for
//! [`LiveConfig::stall_timeout_secs`] is reported as [`SourceError::Stalled`]; errors posted on
//! the pipeline's bus become [`SourceError::Stream`]. Wrap the source in
//! [`crate::source::Restarting`] to reopen it after either.

use std::time::{SystemTime, UNIX_EPOCH};

use gstreamer as gst;
use gstreamer::prelude::*;
use gstreamer_app as gst_app;
use trajx_core::Timestamp;

use crate::error::SourceError;
use crate::source::{Frame, FrameSource};
use crate::yuv::Yuv420Image;

/// Options of a [`LiveSource`].
#[derive(Debug, Clone, PartialEq)]
pub struct LiveConfig {
    /// A stream that delivers no frame for this long is reported as stalled, seconds
    /// (default 5).
    pub stall_timeout_secs: f64,
    /// Frames the appsink queues before it drops the oldest (default 2: the detector always
    /// sees recent frames, and a slow detector drops frames instead of falling behind).
    pub max_queued_frames: u32,
}

impl Default for LiveConfig {
    fn default() -> Self {
        Self {
            stall_timeout_secs: 5.0,
            max_queued_frames: 2,
        }
    }
}

/// A GStreamer pipeline ending in an I420 (YUV 4:2:0) appsink.
pub struct LiveSource {
    description: String,
    pipeline: gst::Pipeline,
    sink: gst_app::AppSink,
    config: LiveConfig,
    wall_at_zero_ns: i64,
    next_index: u64,
}

impl std::fmt::Debug for LiveSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveSource")
            .field("description", &self.description)
            .field("next_index", &self.next_index)
            .finish_non_exhaustive()
    }
}

fn wall_now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

impl LiveSource {
    /// The source part for an RTSP camera (H.264 or whatever `decodebin` finds), with the jitter
    /// buffer latency in milliseconds.
    #[must_use]
    pub fn rtsp_pipeline(url: &str, latency_ms: u32) -> String {
        format!("rtspsrc location={url} latency={latency_ms} ! decodebin")
    }

    /// The source part for a V4L2 camera device such as `/dev/video0`.
    #[must_use]
    pub fn v4l2_pipeline(device: &str) -> String {
        format!("v4l2src device={device}")
    }

    /// Builds and starts `source ! videoconvert ! video/x-raw,format=I420 ! appsink`.
    ///
    /// # Errors
    /// [`SourceError::Stream`] when GStreamer cannot start, the description does not parse, or
    /// the pipeline refuses to play; [`SourceError::Config`] for a non-positive stall timeout.
    pub fn open(source: &str, config: LiveConfig) -> Result<Self, SourceError> {
        if !(config.stall_timeout_secs.is_finite() && config.stall_timeout_secs > 0.0) {
            return Err(SourceError::Config {
                field: "stall_timeout_secs",
                detail: format!("{} is not a positive duration", config.stall_timeout_secs),
            });
        }
        let err = |detail: String| SourceError::Stream {
            stream: source.to_string(),
            detail,
        };
        gst::init().map_err(|e| err(format!("GStreamer init: {e}")))?;
        let launch = format!(
            "{source} ! videoconvert ! video/x-raw,format=I420 ! appsink name=trajx_sink \
             max-buffers={} drop=true sync=false",
            config.max_queued_frames.max(1)
        );
        let element =
            gst::parse::launch(&launch).map_err(|e| err(format!("pipeline {launch:?}: {e}")))?;
        let pipeline = element
            .downcast::<gst::Pipeline>()
            .map_err(|_| err("the description is not a pipeline".into()))?;
        let sink = pipeline
            .by_name("trajx_sink")
            .and_then(|e| e.downcast::<gst_app::AppSink>().ok())
            .ok_or_else(|| err("appsink missing".into()))?;
        pipeline
            .set_state(gst::State::Playing)
            .map_err(|e| err(format!("cannot play: {e}")))?;
        let running_ns = pipeline
            .current_running_time()
            .map_or(0, |t| i64::try_from(t.nseconds()).unwrap_or(0));
        tracing::info!(pipeline = %launch, "live source playing");
        Ok(Self {
            description: source.to_string(),
            pipeline,
            sink,
            config,
            wall_at_zero_ns: wall_now_ns() - running_ns,
            next_index: 0,
        })
    }

    fn bus_error(&self) -> Option<SourceError> {
        let bus = self.pipeline.bus()?;
        while let Some(msg) = bus.pop_filtered(&[gst::MessageType::Error]) {
            if let gst::MessageView::Error(e) = msg.view() {
                return Some(SourceError::Stream {
                    stream: self.description.clone(),
                    detail: format!("{} ({:?})", e.error(), e.debug()),
                });
            }
        }
        None
    }
}

impl Drop for LiveSource {
    fn drop(&mut self) {
        let _ = self.pipeline.set_state(gst::State::Null);
    }
}

impl FrameSource for LiveSource {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        if let Some(e) = self.bus_error() {
            return Err(e);
        }
        let timeout = trajx_core::secs_duration(self.config.stall_timeout_secs);
        let timeout_ns = u64::try_from(timeout.as_nanos()).unwrap_or(u64::MAX);
        let Some(sample) = self
            .sink
            .try_pull_sample(gst::ClockTime::from_nseconds(timeout_ns))
        else {
            if self.sink.is_eos() {
                return Ok(None);
            }
            if let Some(e) = self.bus_error() {
                return Err(e);
            }
            return Err(SourceError::Stalled {
                stream: self.description.clone(),
                waited_secs: self.config.stall_timeout_secs,
            });
        };
        let bad = |detail: String| SourceError::Stream {
            stream: self.description.clone(),
            detail,
        };
        let caps = sample
            .caps()
            .ok_or_else(|| bad("sample without caps".into()))?;
        let s = caps
            .structure(0)
            .ok_or_else(|| bad("caps without structure".into()))?;
        let w = s
            .get::<i32>("width")
            .map_err(|e| bad(format!("caps width: {e}")))?;
        let h = s
            .get::<i32>("height")
            .map_err(|e| bad(format!("caps height: {e}")))?;
        let (w, h) = (
            u32::try_from(w).map_err(|_| bad(format!("width {w}")))?,
            u32::try_from(h).map_err(|_| bad(format!("height {h}")))?,
        );
        let buffer = sample
            .buffer()
            .ok_or_else(|| bad("sample without buffer".into()))?;
        let pts_ns = buffer
            .pts()
            .map_or(0, |t| i64::try_from(t.nseconds()).unwrap_or(0));
        let map = buffer
            .map_readable()
            .map_err(|e| bad(format!("buffer not readable: {e}")))?;
        let layout = I420Layout::new(w, h);
        if h == 0 || w == 0 || map.len() < layout.size {
            return Err(bad(format!(
                "buffer of {} bytes for {w}x{h} I420 (expected {})",
                map.len(),
                layout.size
            )));
        }
        let plane = |k: usize| map.get(layout.offsets[k]..).unwrap_or(&[]);
        let image = Yuv420Image::from_strided(w, h, [plane(0), plane(1), plane(2)], layout.strides)
            .map_err(|e| bad(format!("I420 planes: {e}")))?;
        let index = self.next_index;
        self.next_index += 1;
        let image = image.into();
        Ok(Some(Frame {
            t: Timestamp::from_nanos(self.wall_at_zero_ns.saturating_add(pts_ns)),
            index,
            image,
        }))
    }

    fn describe(&self) -> String {
        format!("live {}", self.description)
    }
}

/// GStreamer's default layout of an I420 frame (`gst_video_info_set_format`): rows padded to 4
/// bytes, the chroma planes' rows half the luma's rounded up, and the chroma planes starting
/// after an even number of luma rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct I420Layout {
    strides: [usize; 3],
    offsets: [usize; 3],
    size: usize,
}

impl I420Layout {
    fn new(width: u32, height: u32) -> Self {
        let up = |v: usize, k: usize| v.div_ceil(k) * k;
        let (w, h) = (width as usize, height as usize);
        let luma = up(w, 4);
        let chroma = up(up(w, 2) / 2, 4);
        let chroma_rows = up(h, 2) / 2;
        let u = luma * up(h, 2);
        let v = u + chroma * chroma_rows;
        Self {
            strides: [luma, chroma, chroma],
            offsets: [0, u, v],
            size: v + chroma * chroma_rows,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn i420_layout_is_gstreamers_default() {
        // 320x240: no padding; 322x241: luma rows 324, chroma rows 164 (161 rounded up),
        // 121 chroma rows after 242 luma rows.
        assert_eq!(
            I420Layout::new(320, 240),
            I420Layout {
                strides: [320, 160, 160],
                offsets: [0, 76_800, 96_000],
                size: 115_200
            }
        );
        assert_eq!(
            I420Layout::new(322, 241),
            I420Layout {
                strides: [324, 164, 164],
                offsets: [0, 324 * 242, 324 * 242 + 164 * 121],
                size: 324 * 242 + 2 * 164 * 121
            }
        );
    }
}
