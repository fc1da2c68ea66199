//! The UDP receiver (feature `udp`): one socket per radar, unicast or multicast, decoding with a
//! [`RadarDecoder`] and handing [`ReceivedFrame`]s to a bounded tokio channel.
//!
//! - **Socket**: built with `socket2` (address reuse, so several receivers can join one
//!   multicast group), receive buffer [`ReceiverConfig::recv_buffer_bytes`] (default 4 MiB:
//!   ~100 ARS548 detection lists of 35 kB; Linux caps it at `net.core.rmem_max`, and
//!   [`Receiver::recv_buffer_bytes`] reports what the kernel granted), datagrams up to 64 kB.
//! - **Multicast**: joins [`MulticastConfig::group`] on [`MulticastConfig::interface`] (the
//!   ARS548 sends to 224.0.2.2:42102; bind to `0.0.0.0:42102`).
//! - **Allow-list**: datagrams from a source address not in
//!   [`ReceiverConfig::allowed_sources`] (when non-empty) are counted as `rejected` and dropped
//!   before decoding.
//! - **Time**: every datagram is stamped at receipt (system clock, UTC). The frame's `t` is the
//!   sensor's time where the format has one ([`RadarDecoder`]); the offset receipt - sensor of
//!   the last datagram, and its minimum and maximum, are kept in [`ReceiverStats`] (network
//!   latency plus clock offset; a jump reveals a resynchronised or unsynchronised sensor).
//! - **Overflow policy**: the channel is bounded; when it is full the newest frame is dropped
//!   and counted as `dropped` (the receive loop never blocks on a slow consumer, so the kernel
//!   buffer keeps draining and old frames already queued are delivered in order). When the
//!   consumer closes the channel, the receiver stops. A consumer with its own channel and
//!   policy takes the frames directly by implementing [`Deliver`] (the daemon does: one hop
//!   from the socket to its pipeline channel, whatever the receiver).
//! - **Camera detection frames**: [`DetectionReceiver`] takes a camera's JSON
//!   [`DetectionFrame`]s (from a detector process) on its own socket, with the same
//!   allow-list ([`DetectionReceiver::with_allowed_sources`]), counters and [`Deliver`]
//!   hand-over.
//! - **Logging**: a rejected or malformed datagram is logged at `debug` only; its count is in
//!   the counters, which the daemon summarises once per health tick (a flood of junk must not
//!   turn into a flood of log lines).
//! - **Counters** ([`ReceiverStats`], atomics readable while running): datagrams `received`,
//!   `rejected` (source), `malformed` (decode errors), frames `delivered` and `dropped`.
//! - **Kernel drops**: datagrams the kernel dropped because the socket's receive buffer was
//!   full never reach the receiver; on Linux [`udp_kernel_drops`] reads them from
//!   `/proc/net/udp` (the `drops` column of the socket, found by its inode,
//!   [`Receiver::socket_inode`]), so a flood that overruns the buffer is seen, not reported as
//!   "dropped 0". Elsewhere it reads `None`.

use std::future::Future;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::Arc;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};

use serde::{Deserialize, Serialize};
use socket2::{Domain, Protocol, Socket, Type};
use tokio::net::UdpSocket;
use tokio::sync::mpsc;
use trajx_core::{DetectionFrame, RadarFrame, RawRecord, SensorId, Timestamp};

use crate::{InvalidObjectPolicy, RadarDecoder, RadarFormat};

/// Multicast membership of a receiver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct MulticastConfig {
    /// The group, e.g. 224.0.2.2 for the ARS548.
    pub group: Ipv4Addr,
    /// The local interface address to join on (`0.0.0.0`: the kernel's choice).
    pub interface: Ipv4Addr,
}

/// Configuration of one radar receiver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReceiverConfig {
    /// Local address to bind (e.g. `0.0.0.0:42102`; port 0 picks a free port).
    pub bind: SocketAddr,
    /// Multicast group to join, if any.
    pub multicast: Option<MulticastConfig>,
    /// Accepted source addresses; empty accepts every source.
    pub allowed_sources: Vec<IpAddr>,
    /// Requested `SO_RCVBUF`, bytes (default 4 MiB).
    pub recv_buffer_bytes: usize,
    /// The radar's wire format.
    pub format: RadarFormat,
    /// The radar's id, stamped on every frame.
    pub sensor: SensorId,
    /// What to do with an object that fails its range checks.
    #[serde(default)]
    pub invalid_objects: InvalidObjectPolicy,
}

impl ReceiverConfig {
    /// The ARS548 default: bind `0.0.0.0:42102`, join 224.0.2.2, accept every source.
    #[must_use]
    pub fn ars548(sensor: SensorId) -> Self {
        let [a, b, c, d] = crate::ars548::MULTICAST_GROUP;
        Self {
            bind: SocketAddr::from(([0, 0, 0, 0], crate::ars548::PORT)),
            multicast: Some(MulticastConfig {
                group: Ipv4Addr::new(a, b, c, d),
                interface: Ipv4Addr::UNSPECIFIED,
            }),
            allowed_sources: Vec::new(),
            recv_buffer_bytes: DEFAULT_RECV_BUFFER_BYTES,
            format: RadarFormat::Ars548,
            sensor,
            invalid_objects: InvalidObjectPolicy::RejectDatagram,
        }
    }
}

/// Default `SO_RCVBUF` request, bytes.
pub const DEFAULT_RECV_BUFFER_BYTES: usize = 4 * 1024 * 1024;
/// Largest datagram read.
pub const MAX_DATAGRAM_BYTES: usize = 65_536;

/// Counters and time offsets of a receiver, updated while it runs.
#[derive(Debug, Default)]
pub struct ReceiverStats {
    pub(crate) received: AtomicU64,
    pub(crate) rejected: AtomicU64,
    pub(crate) malformed: AtomicU64,
    pub(crate) delivered: AtomicU64,
    pub(crate) dropped: AtomicU64,
    offset_last_ns: AtomicI64,
    offset_min_ns: AtomicI64,
    offset_max_ns: AtomicI64,
    offsets_seen: AtomicU64,
    /// The socket's inode (0: unknown), for [`ReceiverStats::refresh_kernel_drops`].
    socket_inode: AtomicU64,
    /// Kernel drops at the last refresh.
    kernel_dropped: AtomicU64,
}

/// A copy of the counters at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct StatsSnapshot {
    /// Datagrams read from the socket.
    pub received: u64,
    /// Datagrams from a source outside the allow-list.
    pub rejected: u64,
    /// Datagrams that failed to decode.
    pub malformed: u64,
    /// Frames handed to the channel.
    pub delivered: u64,
    /// Frames dropped because the channel was full.
    pub dropped: u64,
    /// Datagrams the kernel dropped before the receiver saw them (receive buffer full), at the
    /// last [`ReceiverStats::refresh_kernel_drops`] (Linux; 0 elsewhere).
    #[serde(default)]
    pub kernel_dropped: u64,
    /// Receipt minus frame time of the last frame, ns (`None` before the first frame).
    pub offset_last_ns: Option<i64>,
    /// Smallest such offset, ns.
    pub offset_min_ns: Option<i64>,
    /// Largest such offset, ns.
    pub offset_max_ns: Option<i64>,
}

impl ReceiverStats {
    /// The current values.
    #[must_use]
    pub fn snapshot(&self) -> StatsSnapshot {
        let seen = self.offsets_seen.load(Ordering::Relaxed) > 0;
        let opt = |a: &AtomicI64| seen.then(|| a.load(Ordering::Relaxed));
        StatsSnapshot {
            received: self.received.load(Ordering::Relaxed),
            rejected: self.rejected.load(Ordering::Relaxed),
            malformed: self.malformed.load(Ordering::Relaxed),
            delivered: self.delivered.load(Ordering::Relaxed),
            dropped: self.dropped.load(Ordering::Relaxed),
            kernel_dropped: self.kernel_dropped.load(Ordering::Relaxed),
            offset_last_ns: opt(&self.offset_last_ns),
            offset_min_ns: opt(&self.offset_min_ns),
            offset_max_ns: opt(&self.offset_max_ns),
        }
    }

    /// Counters for a socket with this inode (see [`udp_kernel_drops`]).
    fn for_socket(inode: Option<u64>) -> Self {
        let s = Self::default();
        s.socket_inode.store(inode.unwrap_or(0), Ordering::Relaxed);
        s
    }

    /// Reads the socket's kernel drops now (while it is open) and keeps them for
    /// [`ReceiverStats::snapshot`]; returns them, or `None` where they cannot be read. The
    /// receivers refresh once when they stop; a monitor calls it once per report.
    pub fn refresh_kernel_drops(&self) -> Option<u64> {
        let inode = self.socket_inode.load(Ordering::Relaxed);
        let drops = (inode != 0).then(|| udp_kernel_drops(inode)).flatten()?;
        self.kernel_dropped.fetch_max(drops, Ordering::Relaxed);
        Some(drops)
    }

    pub(crate) fn record_offset(&self, ns: i64) {
        self.offset_last_ns.store(ns, Ordering::Relaxed);
        if self.offsets_seen.fetch_add(1, Ordering::Relaxed) == 0 {
            self.offset_min_ns.store(ns, Ordering::Relaxed);
            self.offset_max_ns.store(ns, Ordering::Relaxed);
        } else {
            self.offset_min_ns.fetch_min(ns, Ordering::Relaxed);
            self.offset_max_ns.fetch_max(ns, Ordering::Relaxed);
        }
    }
}

/// One radar cycle as received.
#[derive(Debug, Clone, PartialEq)]
pub struct ReceivedFrame {
    /// The cycle (sensor time where the format has one).
    pub frame: RadarFrame,
    /// When the datagram completing it arrived (system clock, UTC).
    pub received: Timestamp,
    /// Who sent it.
    pub source: SocketAddr,
}

/// Why a receiver could not start or had to stop.
#[derive(Debug, thiserror::Error)]
pub enum ReceiverError {
    /// Creating, configuring or binding the socket failed.
    #[error("radar socket {bind}: {step}: {source}")]
    Socket {
        /// The bind address.
        bind: SocketAddr,
        /// Which step.
        step: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// Reading from the socket failed.
    #[error("radar socket {bind}: receive failed: {source}")]
    Receive {
        /// The bind address.
        bind: SocketAddr,
        /// The OS error.
        source: std::io::Error,
    },
}

/// A bound receiver, ready to [`Receiver::run`].
#[derive(Debug)]
pub struct Receiver {
    socket: UdpSocket,
    config: ReceiverConfig,
    stats: Arc<ReceiverStats>,
    recv_buffer_bytes: usize,
}

/// The current system time as a [`Timestamp`] ([`Timestamp::now`]).
pub(crate) fn now() -> Timestamp {
    Timestamp::now()
}

/// The inode of a socket (Linux: the `socket:[N]` link of its descriptor in `/proc/self/fd`),
/// by which `/proc/net/udp` names it; `None` where that cannot be read.
fn inode_of(socket: &impl std::os::fd::AsRawFd) -> Option<u64> {
    let link = std::fs::read_link(format!("/proc/self/fd/{}", socket.as_raw_fd())).ok()?;
    let link = link.to_str()?;
    link.strip_prefix("socket:[")?
        .strip_suffix(']')?
        .parse()
        .ok()
}

/// Datagrams the kernel dropped for the UDP socket with this inode (its receive buffer was
/// full, or the datagram failed a checksum), from the `drops` column of `/proc/net/udp` and
/// `/proc/net/udp6`; `None` when no table lists the socket (closed, or not Linux).
#[must_use]
pub fn udp_kernel_drops(inode: u64) -> Option<u64> {
    ["/proc/net/udp", "/proc/net/udp6"]
        .iter()
        .find_map(|table| {
            let text = std::fs::read_to_string(table).ok()?;
            parse_udp_drops(&text, inode)
        })
}

/// The `drops` of the row with `inode` in a `/proc/net/udp` table (columns: sl, local, remote,
/// st, tx:rx queue, tr:tm, retrnsmt, uid, timeout, inode, ref, pointer, drops).
fn parse_udp_drops(table: &str, inode: u64) -> Option<u64> {
    table.lines().skip(1).find_map(|line| {
        let cols: Vec<&str> = line.split_whitespace().collect();
        (cols.get(9)?.parse::<u64>().ok()? == inode).then(|| cols.get(12)?.parse().ok())?
    })
}

impl Receiver {
    /// Creates, configures and binds the socket (must be called inside a tokio runtime).
    ///
    /// # Errors
    /// [`ReceiverError::Socket`] naming the failed step.
    pub fn bind(config: ReceiverConfig) -> Result<Self, ReceiverError> {
        let bind = config.bind;
        let err = |step| move |source| ReceiverError::Socket { bind, step, source };
        let socket = Socket::new(Domain::for_address(bind), Type::DGRAM, Some(Protocol::UDP))
            .map_err(err("create"))?;
        socket
            .set_reuse_address(true)
            .map_err(err("SO_REUSEADDR"))?;
        socket
            .set_recv_buffer_size(config.recv_buffer_bytes)
            .map_err(err("SO_RCVBUF"))?;
        socket.bind(&bind.into()).map_err(err("bind"))?;
        if let Some(m) = config.multicast {
            socket
                .join_multicast_v4(&m.group, &m.interface)
                .map_err(err("join multicast group"))?;
        }
        socket.set_nonblocking(true).map_err(err("non-blocking"))?;
        let recv_buffer_bytes = socket.recv_buffer_size().map_err(err("read SO_RCVBUF"))?;
        let socket = UdpSocket::from_std(socket.into()).map_err(err("register with tokio"))?;
        tracing::info!(%bind, recv_buffer_bytes, format = ?config.format, "radar receiver bound");
        let stats = Arc::new(ReceiverStats::for_socket(inode_of(&socket)));
        Ok(Self {
            socket,
            config,
            stats,
            recv_buffer_bytes,
        })
    }

    /// The counters, shared with the running receiver.
    #[must_use]
    pub fn stats(&self) -> Arc<ReceiverStats> {
        Arc::clone(&self.stats)
    }

    /// The bound address (useful with port 0).
    ///
    /// # Errors
    /// The OS error.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The socket's inode, by which [`udp_kernel_drops`] finds its kernel drops (`None` where
    /// `/proc` cannot tell).
    #[must_use]
    pub fn socket_inode(&self) -> Option<u64> {
        inode_of(&self.socket)
    }

    /// The receive buffer the kernel granted, bytes (Linux reports twice the usable size).
    #[must_use]
    pub fn recv_buffer_bytes(&self) -> usize {
        self.recv_buffer_bytes
    }

    /// Receives until `shutdown` completes or the consumer closes `tx`.
    ///
    /// # Errors
    /// [`ReceiverError::Receive`] when reading the socket fails.
    pub async fn run(
        self,
        mut tx: impl Deliver<ReceivedFrame>,
        shutdown: impl Future,
    ) -> Result<(), ReceiverError> {
        let Self {
            socket,
            config,
            stats,
            ..
        } = self;
        let mut decoder =
            RadarDecoder::new(config.format, config.sensor).with_policy(config.invalid_objects);
        let mut buf = vec![0u8; MAX_DATAGRAM_BYTES];
        tokio::pin!(shutdown);
        while let Some((len, source, received)) =
            next_datagram(&socket, &mut buf, config.bind, &stats, shutdown.as_mut()).await?
        {
            if !config.allowed_sources.is_empty() && !config.allowed_sources.contains(&source.ip())
            {
                stats.rejected.fetch_add(1, Ordering::Relaxed);
                tracing::debug!(%source, "radar datagram from a source outside the allow-list");
                continue;
            }
            let frames = match decoder.push(&buf[..len], received) {
                Ok(f) => f,
                Err(e) => {
                    stats.malformed.fetch_add(1, Ordering::Relaxed);
                    tracing::debug!(%source, len, error = %e, "malformed radar datagram");
                    continue;
                }
            };
            for frame in frames {
                stats.record_offset(received.nanos_since(frame.t));
                let item = ReceivedFrame {
                    frame,
                    received,
                    source,
                };
                if !tx.deliver(item, &stats, config.sensor) {
                    return Ok(());
                }
            }
        }
        Ok(())
    }
}

/// The next datagram into `buf`: its length, sender and receipt time (system clock, UTC),
/// counted as `received`; `None` once `shutdown` has completed.
async fn next_datagram<F: Future>(
    socket: &UdpSocket,
    buf: &mut [u8],
    bind: SocketAddr,
    stats: &ReceiverStats,
    shutdown: std::pin::Pin<&mut F>,
) -> Result<Option<(usize, SocketAddr, Timestamp)>, ReceiverError> {
    let (len, source) = tokio::select! {
        _ = shutdown => {
            // the last chance to read the kernel's drops: the socket closes with the receiver
            stats.refresh_kernel_drops();
            return Ok(None);
        }
        r = socket.recv_from(buf) => r.map_err(|source| ReceiverError::Receive { bind, source })?,
    };
    stats.received.fetch_add(1, Ordering::Relaxed);
    Ok(Some((len, source, now())))
}

/// Where a receiver hands what it received: a bounded tokio channel, or a consumer with its
/// own channel and overflow policy. The receiver never waits for it.
pub trait Deliver<T>: Send {
    /// Hands one item over, counting it in `stats` as `delivered` or `dropped`. Returns
    /// `false` when the consumer is gone (the receiver then stops).
    fn deliver(&mut self, item: T, stats: &ReceiverStats, sensor: SensorId) -> bool;
}

/// The receivers' overflow policy on a bounded channel: when the channel is full the newest
/// (this) item is dropped and counted, never waited for.
impl<T: Send> Deliver<T> for mpsc::Sender<T> {
    fn deliver(&mut self, item: T, stats: &ReceiverStats, sensor: SensorId) -> bool {
        deliver(self, item, stats, sensor)
    }
}

/// Counts one item a consumer took (`true`) or dropped because its channel was full
/// (`false`), for [`Deliver`] implementations with their own channel.
pub fn count_delivery(stats: &ReceiverStats, taken: bool) {
    let counter = if taken {
        &stats.delivered
    } else {
        &stats.dropped
    };
    counter.fetch_add(1, Ordering::Relaxed);
}

/// What a receiver hands over, as the raw record it carries and its receipt time.
pub trait Received: Send + 'static {
    /// The record and when it arrived (system clock, UTC).
    fn into_record(self) -> (RawRecord, Timestamp);
}

impl Received for ReceivedFrame {
    fn into_record(self) -> (RawRecord, Timestamp) {
        (RawRecord::Radar(self.frame), self.received)
    }
}

fn deliver<T>(tx: &mpsc::Sender<T>, item: T, stats: &ReceiverStats, sensor: SensorId) -> bool {
    match tx.try_send(item) {
        Ok(()) => {
            stats.delivered.fetch_add(1, Ordering::Relaxed);
            true
        }
        Err(mpsc::error::TrySendError::Full(_)) => {
            stats.dropped.fetch_add(1, Ordering::Relaxed);
            tracing::warn!(%sensor, "radar channel full, frame dropped");
            true
        }
        Err(mpsc::error::TrySendError::Closed(_)) => {
            tracing::info!(%sensor, "radar consumer gone, receiver stops");
            false
        }
    }
}

/// Binds a receiver for `config` and runs it until `shutdown` (the mini-redis shape). Use
/// [`Receiver::bind`] + [`Receiver::stats`] + [`Receiver::run`] to read the counters.
///
/// # Errors
/// As [`Receiver::bind`] and [`Receiver::run`].
pub async fn run(
    config: ReceiverConfig,
    tx: mpsc::Sender<ReceivedFrame>,
    shutdown: impl Future,
) -> Result<(), ReceiverError> {
    Receiver::bind(config)?.run(tx, shutdown).await
}

/// One camera detection frame as received.
#[derive(Debug, Clone, PartialEq)]
pub struct ReceivedDetections {
    /// The frame, its sensor ids set to the receiving camera's.
    pub frame: DetectionFrame,
    /// When the datagram arrived (system clock, UTC).
    pub received: Timestamp,
    /// Who sent it.
    pub source: SocketAddr,
}

impl Received for ReceivedDetections {
    fn into_record(self) -> (RawRecord, Timestamp) {
        (RawRecord::Camera(self.frame), self.received)
    }
}

/// A camera's detection-frame receiver: one UDP socket taking JSON [`DetectionFrame`]s (one per
/// datagram, as a detector process sends them), stamped at receipt, with the radar receivers'
/// counters (`received` datagrams, `malformed` ones that are not a detection frame,
/// `delivered` / `dropped` frames) and hand-over ([`Deliver`]).
#[derive(Debug)]
pub struct DetectionReceiver {
    socket: UdpSocket,
    bind: SocketAddr,
    sensor: SensorId,
    allowed_sources: Vec<IpAddr>,
    stats: Arc<ReceiverStats>,
}

impl DetectionReceiver {
    /// Binds the camera's socket (inside a tokio runtime). Every frame it receives is
    /// attributed to `sensor`, whatever id the sender wrote.
    ///
    /// # Errors
    /// [`ReceiverError::Socket`] when the address cannot be bound.
    pub async fn bind(bind: SocketAddr, sensor: SensorId) -> Result<Self, ReceiverError> {
        let socket = UdpSocket::bind(bind)
            .await
            .map_err(|source| ReceiverError::Socket {
                bind,
                step: "bind",
                source,
            })?;
        tracing::info!(%bind, %sensor, "camera detection receiver bound");
        let stats = Arc::new(ReceiverStats::for_socket(inode_of(&socket)));
        Ok(Self {
            socket,
            bind,
            sensor,
            allowed_sources: Vec::new(),
            stats,
        })
    }

    /// The socket's inode, by which [`udp_kernel_drops`] finds its kernel drops (`None` where
    /// `/proc` cannot tell).
    #[must_use]
    pub fn socket_inode(&self) -> Option<u64> {
        inode_of(&self.socket)
    }

    /// Accepts datagrams only from these addresses (empty: from anyone); the others are
    /// counted as `rejected` and dropped before parsing, as [`ReceiverConfig::allowed_sources`]
    /// does for radars.
    #[must_use]
    pub fn with_allowed_sources(mut self, allowed_sources: Vec<IpAddr>) -> Self {
        self.allowed_sources = allowed_sources;
        self
    }

    /// The counters, shared with the running receiver.
    #[must_use]
    pub fn stats(&self) -> Arc<ReceiverStats> {
        Arc::clone(&self.stats)
    }

    /// The bound address (useful with port 0).
    ///
    /// # Errors
    /// The OS error.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// Receives until `shutdown` completes or the consumer is gone.
    ///
    /// # Errors
    /// [`ReceiverError::Receive`] when reading the socket fails.
    pub async fn run(
        self,
        mut tx: impl Deliver<ReceivedDetections>,
        shutdown: impl Future,
    ) -> Result<(), ReceiverError> {
        let Self {
            socket,
            bind,
            sensor,
            allowed_sources,
            stats,
        } = self;
        let mut buf = vec![0u8; MAX_DATAGRAM_BYTES];
        tokio::pin!(shutdown);
        while let Some((len, source, received)) =
            next_datagram(&socket, &mut buf, bind, &stats, shutdown.as_mut()).await?
        {
            if !allowed_sources.is_empty() && !allowed_sources.contains(&source.ip()) {
                stats.rejected.fetch_add(1, Ordering::Relaxed);
                tracing::debug!(%sensor, %source, "camera datagram from a source outside the allow-list");
                continue;
            }
            let mut frame = match serde_json::from_slice::<DetectionFrame>(&buf[..len]) {
                Ok(f) => f,
                Err(e) => {
                    stats.malformed.fetch_add(1, Ordering::Relaxed);
                    tracing::debug!(%sensor, %source, bytes = len, error = %e, "malformed detection datagram");
                    continue;
                }
            };
            frame.sensor = sensor;
            for d in &mut frame.detections {
                d.sensor = sensor;
            }
            stats.record_offset(received.nanos_since(frame.t));
            let item = ReceivedDetections {
                frame,
                received,
                source,
            };
            if !tx.deliver(item, &stats, sensor) {
                return Ok(());
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::parse_udp_drops;

    #[test]
    fn the_drops_column_of_the_socket_s_row_is_read() {
        let table = "   sl  local_address rem_address   st tx_queue rx_queue tr tm->when retrnsmt   uid  timeout inode ref pointer drops\n\
  12: 0100007F:A1B2 00000000:0000 07 00000000:00000000 00:00000000 00000000     0        0 456789 2 0000000000000000 17\n\
  13: 0100007F:A1B3 00000000:0000 07 00000000:00000000 00:00000000 00000000     0        0 456790 2 0000000000000000 0\n";
        assert_eq!(parse_udp_drops(table, 456_789), Some(17));
        assert_eq!(parse_udp_drops(table, 456_790), Some(0));
        assert_eq!(parse_udp_drops(table, 1), None);
        assert_eq!(parse_udp_drops("garbage\nmore garbage here", 1), None);
    }
}
