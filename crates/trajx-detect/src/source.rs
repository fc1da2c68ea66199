//! Camera frame sources behind one trait, each frame with its capture timestamp.
//!
//! The issue places frame sources in `trajx-sensors`; they live here instead because that crate
//! is owned by the radar work and the sources are only ever consumed by the detector. Moving
//! them later is a re-export away.
//!
//! Privacy: a source decodes into memory and never writes a frame to disk; only detections leave
//! the camera path.
//!
//! Sources:
//! - [`ImageFolderSource`]: a folder of PNG / JPEG files, with timestamps from a sidecar CSV or
//!   from a fixed rate and start time;
//! - `VideoFileSource` (cargo feature `video`, on by default): MP4 with H.264, demuxed by the
//!   `mp4` crate and decoded by OpenH264 built from the source the `openh264` crate bundles
//!   (needs a C/C++ compiler only, no system libraries);
//! - `LiveSource` (cargo feature `live`, off by default): RTSP / V4L2 / any GStreamer pipeline,
//!   delivering YUV 4:2:0 (I420) frames, with a stall timeout; needs Debian's
//!   `libgstreamer1.0-dev` and `libgstreamer-plugins-base1.0-dev` to build (see the `live`
//!   module);
//! - [`Restarting`]: wraps any source that can be reopened (a live stream) so that a source that
//!   dies, stalls (`SourceError::Stalled`) or ends is reported in the log and reopened with a
//!   back-off instead of ending the pipeline.

use std::path::{Path, PathBuf};

use std::borrow::Cow;

use image::RgbImage;
use trajx_core::Timestamp;

use crate::error::SourceError;
use crate::yuv::Yuv420Image;

/// One decoded camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Capture time.
    pub t: Timestamp,
    /// 0-based index of the frame in its source.
    pub index: u64,
    /// The pixels.
    pub image: FrameImage,
}

/// The pixels of a frame, in the form its source decodes them to: image files as 8-bit RGB,
/// video as YUV 4:2:0, which the detector takes without converting it at full size.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FrameImage {
    /// 8-bit RGB.
    Rgb(RgbImage),
    /// YUV 4:2:0 (limited-range BT.601).
    Yuv420(Yuv420Image),
}

impl FrameImage {
    /// `(width, height)`, pixels.
    #[must_use]
    pub fn dimensions(&self) -> (u32, u32) {
        match self {
            Self::Rgb(i) => i.dimensions(),
            Self::Yuv420(i) => i.dimensions(),
        }
    }

    /// The pixels in RGB: borrowed, or converted from YUV ([`Yuv420Image::to_rgb`]).
    #[must_use]
    pub fn to_rgb(&self) -> Cow<'_, RgbImage> {
        match self {
            Self::Rgb(i) => Cow::Borrowed(i),
            Self::Yuv420(i) => Cow::Owned(i.to_rgb()),
        }
    }
}

impl From<RgbImage> for FrameImage {
    fn from(image: RgbImage) -> Self {
        Self::Rgb(image)
    }
}

impl From<Yuv420Image> for FrameImage {
    fn from(image: Yuv420Image) -> Self {
        Self::Yuv420(image)
    }
}

/// A stream of frames in capture order.
pub trait FrameSource: Send {
    /// The next frame, `Ok(None)` at the end of a finite source.
    ///
    /// # Errors
    /// [`SourceError`] for a frame that cannot be read or decoded; a finite source may be
    /// continued after an error (the bad frame is skipped) unless the error says the container
    /// itself is broken.
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError>;

    /// A short human-readable name (file or URL) for logs.
    fn describe(&self) -> String;
}

impl<S: FrameSource + ?Sized> FrameSource for Box<S> {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        (**self).next_frame()
    }

    fn describe(&self) -> String {
        (**self).describe()
    }
}

/// Decodes one image file into RGB.
///
/// # Errors
/// [`SourceError::Io`] when the file cannot be read, [`SourceError::ImageDecode`] when it is
/// not a decodable PNG / JPEG.
pub fn decode_image_file(path: &Path) -> Result<RgbImage, SourceError> {
    let bytes = std::fs::read(path).map_err(|source| SourceError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let img = image::load_from_memory(&bytes).map_err(|e| SourceError::ImageDecode {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })?;
    Ok(img.to_rgb8())
}

/// Where the timestamps of an image folder come from.
#[derive(Debug, Clone, PartialEq)]
pub enum FolderTiming {
    /// Frame `i` (in file-name order) is at `start + i / rate_hz`.
    Rate {
        /// Time of the first frame.
        start: Timestamp,
        /// Frames per second.
        rate_hz: f64,
    },
    /// A CSV file listing the frames in capture order. Header `file,t_ns` (integer nanoseconds
    /// since the Unix epoch) or `file,t_secs` (decimal seconds since the epoch); `file` is
    /// relative to the folder. Timestamps must increase strictly.
    Sidecar {
        /// The CSV file.
        path: PathBuf,
    },
}

/// A folder of PNG / JPEG frames.
#[derive(Debug, Clone)]
pub struct ImageFolderSource {
    folder: PathBuf,
    frames: Vec<(PathBuf, Timestamp)>,
    next: usize,
}

fn is_image(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
}

fn parse_sidecar(folder: &Path, csv: &Path) -> Result<Vec<(PathBuf, Timestamp)>, SourceError> {
    let text = std::fs::read_to_string(csv).map_err(|source| SourceError::Io {
        path: csv.to_path_buf(),
        source,
    })?;
    let bad = |line: usize, detail: String| SourceError::Timestamps {
        path: csv.to_path_buf(),
        line,
        detail,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Err(bad(0, "empty file".into()));
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let in_nanos = match cols[..] {
        ["file", "t_ns"] => true,
        ["file", "t_secs"] => false,
        _ => {
            return Err(bad(
                1,
                format!("header {header:?}: need `file,t_ns` or `file,t_secs`"),
            ));
        }
    };
    let mut out: Vec<(PathBuf, Timestamp)> = Vec::new();
    for (i, line) in lines {
        let n = i + 1;
        let Some((file, t)) = line.split_once(',') else {
            return Err(bad(n, format!("{line:?} has no comma")));
        };
        let t = t.trim();
        let t = if in_nanos {
            Timestamp::from_nanos(
                t.parse::<i64>()
                    .map_err(|e| bad(n, format!("t_ns {t:?}: {e}")))?,
            )
        } else {
            let secs = t
                .parse::<f64>()
                .map_err(|e| bad(n, format!("t_secs {t:?}: {e}")))?;
            if !secs.is_finite() {
                return Err(bad(n, format!("t_secs {t:?} is not finite")));
            }
            Timestamp::from_secs_f64(secs)
        };
        if let Some((_, prev)) = out.last()
            && t <= *prev
        {
            return Err(bad(
                n,
                format!("time {t} does not increase (previous {prev})"),
            ));
        }
        let path = folder.join(file.trim());
        if !path.is_file() {
            return Err(bad(n, format!("{} does not exist", path.display())));
        }
        out.push((path, t));
    }
    if out.is_empty() {
        return Err(bad(0, "no frames listed".into()));
    }
    Ok(out)
}

impl ImageFolderSource {
    /// Opens a folder; with [`FolderTiming::Rate`] its PNG / JPEG files are taken in file-name
    /// order.
    ///
    /// # Errors
    /// [`SourceError::Io`] for an unreadable folder, [`SourceError::EmptyFolder`],
    /// [`SourceError::Config`] for a rate that is not positive and finite,
    /// [`SourceError::Timestamps`] for a malformed sidecar.
    pub fn open(folder: &Path, timing: &FolderTiming) -> Result<Self, SourceError> {
        let frames = match timing {
            FolderTiming::Sidecar { path } => parse_sidecar(folder, path)?,
            FolderTiming::Rate { start, rate_hz } => {
                if !(rate_hz.is_finite() && *rate_hz > 0.0) {
                    return Err(SourceError::Config {
                        field: "rate_hz",
                        detail: format!("{rate_hz} is not a positive frame rate"),
                    });
                }
                let rd = std::fs::read_dir(folder).map_err(|source| SourceError::Io {
                    path: folder.to_path_buf(),
                    source,
                })?;
                let mut files = Vec::new();
                for entry in rd {
                    let entry = entry.map_err(|source| SourceError::Io {
                        path: folder.to_path_buf(),
                        source,
                    })?;
                    let p = entry.path();
                    if p.is_file() && is_image(&p) {
                        files.push(p);
                    }
                }
                files.sort();
                files
                    .into_iter()
                    .enumerate()
                    .map(|(i, p)| {
                        let dt = i as f64 / rate_hz;
                        (p, start.add_secs(dt))
                    })
                    .collect()
            }
        };
        if frames.is_empty() {
            return Err(SourceError::EmptyFolder {
                path: folder.to_path_buf(),
            });
        }
        Ok(Self {
            folder: folder.to_path_buf(),
            frames,
            next: 0,
        })
    }

    /// Number of frames.
    #[must_use]
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True when the folder lists no frame (never, after a successful open).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

impl FrameSource for ImageFolderSource {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        let Some((path, t)) = self.frames.get(self.next).cloned() else {
            return Ok(None);
        };
        let index = self.next as u64;
        // Advance first, so a caller may skip an undecodable frame and go on.
        self.next += 1;
        let image = decode_image_file(&path)?;
        Ok(Some(Frame {
            t,
            index,
            image: image.into(),
        }))
    }

    fn describe(&self) -> String {
        format!("image folder {}", self.folder.display())
    }
}

/// Back-off of [`Restarting`] between reopen attempts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestartPolicy {
    /// First wait after a failure, seconds.
    pub initial_backoff_secs: f64,
    /// Longest wait, seconds (the back-off doubles up to it).
    pub max_backoff_secs: f64,
    /// Give up after this many consecutive failed reopen attempts (`None`: never).
    pub max_attempts: Option<u32>,
}

impl Default for RestartPolicy {
    fn default() -> Self {
        Self {
            initial_backoff_secs: 0.5,
            max_backoff_secs: 30.0,
            max_attempts: None,
        }
    }
}

/// A source that is reopened when it fails or ends: for live streams, whose owner must survive
/// a camera that drops its connection. Each failure is logged with `tracing::warn!`; frames keep
/// their own capture timestamps, and the index counts on across restarts.
pub struct Restarting<S, F> {
    open: F,
    current: Option<S>,
    policy: RestartPolicy,
    failures: u32,
    restarts: u64,
    delivered: u64,
    sleep: fn(f64),
}

impl<S, F> std::fmt::Debug for Restarting<S, F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Restarting")
            .field("policy", &self.policy)
            .field("restarts", &self.restarts)
            .finish_non_exhaustive()
    }
}

fn sleep_secs(secs: f64) {
    std::thread::sleep(trajx_core::secs_duration(secs));
}

impl<S: FrameSource, F: FnMut() -> Result<S, SourceError> + Send> Restarting<S, F> {
    /// Wraps the source made by `open`, which is called again after each failure.
    pub fn new(open: F, policy: RestartPolicy) -> Self {
        Self {
            open,
            current: None,
            policy,
            failures: 0,
            restarts: 0,
            delivered: 0,
            sleep: sleep_secs,
        }
    }

    /// Replaces the sleep used for back-off (tests pass a no-op).
    #[must_use]
    pub fn with_sleep(mut self, sleep: fn(f64)) -> Self {
        self.sleep = sleep;
        self
    }

    /// How many times the source has been reopened.
    #[must_use]
    pub fn restarts(&self) -> u64 {
        self.restarts
    }

    fn backoff(&self) -> f64 {
        let exp = f64::from(self.failures.saturating_sub(1).min(30));
        (self.policy.initial_backoff_secs * exp.exp2()).min(self.policy.max_backoff_secs)
    }
}

impl<S: FrameSource, F: FnMut() -> Result<S, SourceError> + Send> FrameSource for Restarting<S, F> {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        loop {
            if self.current.is_none() {
                match (self.open)() {
                    Ok(s) => {
                        if self.restarts > 0 || self.failures > 0 {
                            tracing::info!(source = %s.describe(), "source reopened");
                        }
                        self.current = Some(s);
                    }
                    Err(e) => {
                        self.failures += 1;
                        tracing::warn!(error = %e, attempt = self.failures, "source failed to open");
                        if self.policy.max_attempts.is_some_and(|m| self.failures >= m) {
                            return Err(e);
                        }
                        (self.sleep)(self.backoff());
                        continue;
                    }
                }
            }
            let Some(src) = self.current.as_mut() else {
                continue;
            };
            match src.next_frame() {
                Ok(Some(mut f)) => {
                    self.failures = 0;
                    f.index = self.delivered;
                    self.delivered += 1;
                    return Ok(Some(f));
                }
                outcome => {
                    match outcome {
                        Err(e) => {
                            tracing::warn!(source = %src.describe(), error = %e, "source failed; reopening");
                        }
                        _ => tracing::warn!(source = %src.describe(), "source ended; reopening"),
                    }
                    self.current = None;
                    self.restarts += 1;
                    self.failures += 1;
                    if self.policy.max_attempts.is_some_and(|m| self.failures >= m) {
                        return Ok(None);
                    }
                    (self.sleep)(self.backoff());
                }
            }
        }
    }

    fn describe(&self) -> String {
        self.current.as_ref().map_or_else(
            || "restarting source (closed)".into(),
            |s| format!("restarting {}", s.describe()),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU32, Ordering};

    /// A stream that yields `frames` frames and then dies with an error.
    struct Flaky {
        left: u32,
        t_ns: i64,
    }

    impl FrameSource for Flaky {
        fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
            if self.left == 0 {
                return Err(SourceError::Config {
                    field: "stream",
                    detail: "connection reset".into(),
                });
            }
            self.left -= 1;
            self.t_ns += 50;
            Ok(Some(Frame {
                t: Timestamp::from_nanos(self.t_ns),
                index: 0,
                image: RgbImage::new(2, 2).into(),
            }))
        }

        fn describe(&self) -> String {
            "flaky".into()
        }
    }

    #[test]
    fn restarting_reopens_a_dying_stream_and_counts_on() {
        let opens = Arc::new(AtomicU32::new(0));
        let o = Arc::clone(&opens);
        let open = move || {
            let n = o.fetch_add(1, Ordering::SeqCst);
            // The second reopen attempt fails (camera still rebooting), the third works.
            if n == 2 {
                return Err(SourceError::Config {
                    field: "stream",
                    detail: "refused".into(),
                });
            }
            Ok(Flaky {
                left: 2,
                t_ns: i64::from(n) * 1000,
            })
        };
        let mut src = Restarting::new(open, RestartPolicy::default()).with_sleep(|_| {});
        let mut got = Vec::new();
        for _ in 0..6 {
            let f = src
                .next_frame()
                .expect("never an error")
                .expect("never ends");
            got.push((f.index, f.t.as_nanos()));
        }
        assert_eq!(
            got,
            [
                (0, 50),
                (1, 100),
                (2, 1050),
                (3, 1100),
                (4, 3050),
                (5, 3100)
            ]
        );
        assert_eq!(opens.load(Ordering::SeqCst), 4);
        assert_eq!(src.restarts(), 2);
    }

    #[test]
    fn restarting_gives_up_after_max_attempts() {
        let open = || -> Result<Flaky, SourceError> {
            Err(SourceError::Config {
                field: "stream",
                detail: "no route".into(),
            })
        };
        let policy = RestartPolicy {
            max_attempts: Some(3),
            ..RestartPolicy::default()
        };
        let mut src = Restarting::new(open, policy).with_sleep(|_| {});
        assert!(matches!(src.next_frame(), Err(SourceError::Config { .. })));
    }

    #[test]
    fn backoff_doubles_up_to_the_cap() {
        let open = || -> Result<Flaky, SourceError> { Ok(Flaky { left: 0, t_ns: 0 }) };
        let mut src = Restarting::new(open, RestartPolicy::default());
        let waits: Vec<f64> = (1..=8)
            .map(|f| {
                src.failures = f;
                src.backoff()
            })
            .collect();
        assert_eq!(waits, [0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 30.0, 30.0]);
    }
}
