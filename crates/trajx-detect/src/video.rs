//! MP4 / H.264 video files as a [`FrameSource`] (cargo feature `video`).
//!
//! The container is read with the pure-Rust `mp4` crate; the H.264 stream is decoded with
//! OpenH264, compiled from the source the `openh264` crate bundles (a C/C++ compiler is all it
//! needs; no system library, no download). Samples are converted from MP4's length-prefixed
//! form to Annex B, with the SPS / PPS of the `avcC` box in front of the first one.
//!
//! Timestamps: frame times are `start + (pts - pts_first) / timescale`, with `pts` the sample's
//! presentation time (decode time plus the composition offset of B-frames) and `pts_first` that
//! of the first frame shown. OpenH264 returns pictures in display order, so the k-th picture out
//! gets the k-th smallest presentation time of the samples fed so far.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use openh264::OpenH264API;
use openh264::decoder::{DecodedYUV, Decoder, DecoderConfig, Flush};
use openh264::formats::YUVSource;
use trajx_core::Timestamp;

use crate::error::SourceError;
use crate::source::{Frame, FrameSource};
use crate::yuv::Yuv420Image;

/// An MP4 file with an H.264 video track.
pub struct VideoFileSource {
    path: PathBuf,
    reader: mp4::Mp4Reader<BufReader<File>>,
    track_id: u32,
    sample_count: u32,
    timescale: u32,
    length_size: usize,
    parameter_sets: Vec<u8>,
    decoder: Decoder,
    next_sample: u32,
    flushed: bool,
    start: Timestamp,
    first_pts: Option<u64>,
    pts_waiting: BinaryHeap<Reverse<u64>>,
    ready: VecDeque<(u64, Yuv420Image)>,
    next_index: u64,
    annexb: Vec<u8>,
    frame_rate_hz: f64,
    creation_time: Option<Timestamp>,
}

/// Seconds from 1904-01-01 (MP4's epoch) to 1970-01-01.
const MP4_EPOCH_OFFSET_SECS: i64 = 2_082_844_800;

impl std::fmt::Debug for VideoFileSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VideoFileSource")
            .field("path", &self.path)
            .field("sample_count", &self.sample_count)
            .field("next_sample", &self.next_sample)
            .finish_non_exhaustive()
    }
}

/// The decoder's picture as a frame of its own: the planes copied without their row padding,
/// not converted (the detector resizes YUV before converting it, see
/// [`crate::preprocess::Preprocessor::run_yuv420`]).
fn to_yuv(yuv: &DecodedYUV<'_>) -> Result<Yuv420Image, String> {
    let (w, h) = yuv.dimensions();
    let (sy, su, sv) = yuv.strides();
    let size =
        |v: usize| u32::try_from(v).map_err(|_| format!("decoded picture {w}x{h} is too large"));
    Yuv420Image::from_strided(
        size(w)?,
        size(h)?,
        [yuv.y(), yuv.u(), yuv.v()],
        [sy, su, sv],
    )
    .map_err(|e| format!("decoded picture {w}x{h} does not fit its planes: {e}"))
}

impl VideoFileSource {
    /// Opens `path`; the first frame shown is stamped `start`.
    ///
    /// # Errors
    /// [`SourceError::Io`] when the file cannot be opened, [`SourceError::VideoContainer`] when
    /// it is not a readable MP4 (for example cut short before its index), has no H.264 track,
    /// or OpenH264 cannot start.
    pub fn open(path: &Path, start: Timestamp) -> Result<Self, SourceError> {
        let container = |detail: String| SourceError::VideoContainer {
            path: path.to_path_buf(),
            detail,
        };
        let file = File::open(path).map_err(|source| SourceError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let size = file
            .metadata()
            .map_err(|source| SourceError::Io {
                path: path.to_path_buf(),
                source,
            })?
            .len();
        let reader = mp4::Mp4Reader::read_header(BufReader::new(file), size)
            .map_err(|e| container(format!("not a readable MP4: {e}")))?;
        let mut h264 = reader
            .tracks()
            .iter()
            .filter(|(_, t)| matches!(t.media_type(), Ok(mp4::MediaType::H264)))
            .map(|(id, t)| (*id, t))
            .collect::<Vec<_>>();
        h264.sort_by_key(|(id, _)| *id);
        let Some((track_id, track)) = h264.first() else {
            return Err(container("no H.264 video track".into()));
        };
        let track_id = *track_id;
        let sps = track
            .sequence_parameter_set()
            .map_err(|e| container(format!("no SPS: {e}")))?;
        let pps = track
            .picture_parameter_set()
            .map_err(|e| container(format!("no PPS: {e}")))?;
        let length_size = track
            .trak
            .mdia
            .minf
            .stbl
            .stsd
            .avc1
            .as_ref()
            .map_or(4, |a| usize::from(a.avcc.length_size_minus_one & 3) + 1);
        let timescale = track.timescale();
        if timescale == 0 {
            return Err(container("track timescale is 0".into()));
        }
        let mut parameter_sets = Vec::with_capacity(sps.len() + pps.len() + 8);
        for ps in [sps, pps] {
            parameter_sets.extend_from_slice(&[0, 0, 0, 1]);
            parameter_sets.extend_from_slice(ps);
        }
        let sample_count = track.sample_count();
        let frame_rate_hz = track.frame_rate();
        // mvhd creation time, seconds since 1904 (0: not set)
        let creation_time = i64::try_from(reader.moov.mvhd.creation_time)
            .ok()
            .filter(|s| *s > 0)
            .map(|s| {
                Timestamp::from_nanos((s - MP4_EPOCH_OFFSET_SECS).saturating_mul(1_000_000_000))
            });
        // No flush after each packet: with B-frames OpenH264 must hold pictures back until their
        // display turn; the rest is flushed at the end.
        let decoder = Decoder::with_api_config(
            OpenH264API::from_source(),
            DecoderConfig::new().flush_after_decode(Flush::NoFlush),
        )
        .map_err(|e| container(format!("OpenH264: {e}")))?;
        tracing::debug!(path = %path.display(), sample_count, timescale, "video opened");
        Ok(Self {
            path: path.to_path_buf(),
            reader,
            track_id,
            sample_count,
            timescale,
            length_size,
            parameter_sets,
            decoder,
            next_sample: 1,
            flushed: false,
            start,
            first_pts: None,
            pts_waiting: BinaryHeap::new(),
            ready: VecDeque::new(),
            next_index: 0,
            annexb: Vec::new(),
            frame_rate_hz,
            creation_time,
        })
    }

    /// The video track's mean frame rate (samples over its duration), Hz; 0 when the
    /// container gives no duration.
    #[must_use]
    pub fn frame_rate_hz(&self) -> f64 {
        if self.frame_rate_hz.is_finite() {
            self.frame_rate_hz
        } else {
            0.0
        }
    }

    /// The container's creation time (`mvhd`), when it is set.
    #[must_use]
    pub fn creation_time(&self) -> Option<Timestamp> {
        self.creation_time
    }

    /// Number of video samples (frames) the container lists.
    #[must_use]
    pub fn frame_count(&self) -> u32 {
        self.sample_count
    }

    fn frame_error(&self, frame_index: u64, detail: String) -> SourceError {
        SourceError::VideoFrame {
            path: self.path.clone(),
            frame_index,
            detail,
        }
    }

    /// Length-prefixed NAL units to Annex B, into `self.annexb`.
    fn fill_annexb(&mut self, sample: &[u8], first: bool) -> Result<(), String> {
        self.annexb.clear();
        if first {
            self.annexb.extend_from_slice(&self.parameter_sets);
        }
        let mut rest = sample;
        while !rest.is_empty() {
            if rest.len() < self.length_size {
                return Err(format!(
                    "{} stray bytes after the last NAL unit",
                    rest.len()
                ));
            }
            let len = rest[..self.length_size]
                .iter()
                .fold(0usize, |acc, b| (acc << 8) | usize::from(*b));
            rest = &rest[self.length_size..];
            if len > rest.len() {
                return Err(format!(
                    "NAL unit of {len} bytes but only {} left in the sample",
                    rest.len()
                ));
            }
            self.annexb.extend_from_slice(&[0, 0, 0, 1]);
            self.annexb.extend_from_slice(&rest[..len]);
            rest = &rest[len..];
        }
        Ok(())
    }

    fn accept(&mut self, image: Result<Yuv420Image, String>) -> Result<(), String> {
        let image = image?;
        let Some(Reverse(pts)) = self.pts_waiting.pop() else {
            return Err("decoder returned more pictures than samples".into());
        };
        self.ready.push_back((pts, image));
        Ok(())
    }

    /// Feeds the next sample; `Ok(false)` when there is none left.
    fn feed(&mut self) -> Result<bool, SourceError> {
        if self.next_sample > self.sample_count {
            return Ok(false);
        }
        let id = self.next_sample;
        self.next_sample += 1;
        let index = u64::from(id - 1);
        let sample = match self.reader.read_sample(self.track_id, id) {
            Ok(Some(s)) => s,
            Ok(None) => return Err(self.frame_error(index, "sample missing".into())),
            Err(e) => {
                return Err(
                    self.frame_error(index, format!("sample unreadable (file cut short?): {e}"))
                );
            }
        };
        let pts =
            u64::try_from(i128::from(sample.start_time) + i128::from(sample.rendering_offset))
                .unwrap_or(0);
        self.fill_annexb(&sample.bytes, id == 1)
            .map_err(|d| self.frame_error(index, d))?;
        self.pts_waiting.push(Reverse(pts));
        let decoded = match self.decoder.decode(&self.annexb) {
            Ok(Some(yuv)) => Some(to_yuv(&yuv)),
            Ok(None) => None,
            Err(e) => {
                // The sample's time will not be shown.
                self.pts_waiting.retain(|p| p.0 != pts);
                return Err(self.frame_error(index, format!("H.264 decode failed: {e}")));
            }
        };
        if let Some(img) = decoded {
            self.accept(img).map_err(|d| self.frame_error(index, d))?;
        }
        Ok(true)
    }

    fn flush(&mut self) -> Result<(), SourceError> {
        self.flushed = true;
        let images: Vec<Result<Yuv420Image, String>> = match self.decoder.flush_remaining() {
            Ok(frames) => frames.iter().map(to_yuv).collect(),
            Err(e) => {
                return Err(self.frame_error(
                    u64::from(self.sample_count),
                    format!("flushing the decoder failed: {e}"),
                ));
            }
        };
        for img in images {
            self.accept(img)
                .map_err(|d| self.frame_error(u64::from(self.sample_count), d))?;
        }
        Ok(())
    }
}

impl FrameSource for VideoFileSource {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        while self.ready.is_empty() {
            if !self.feed()? {
                if self.flushed {
                    return Ok(None);
                }
                self.flush()?;
                if self.ready.is_empty() {
                    return Ok(None);
                }
            }
        }
        let Some((pts, image)) = self.ready.pop_front() else {
            return Ok(None);
        };
        let first = *self.first_pts.get_or_insert(pts);
        let dt_ticks = i128::from(pts) - i128::from(first);
        let dt_ns = dt_ticks * 1_000_000_000 / i128::from(self.timescale);
        let t = self
            .start
            .add_nanos(i64::try_from(dt_ns).unwrap_or(i64::MAX));
        let index = self.next_index;
        self.next_index += 1;
        Ok(Some(Frame {
            t,
            index,
            image: image.into(),
        }))
    }

    fn describe(&self) -> String {
        format!("video {}", self.path.display())
    }
}
