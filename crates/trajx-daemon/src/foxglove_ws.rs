//! The live view: the channels a run records, served over a Foxglove WebSocket
//! (`foxglove.websocket.v1`, <https://github.com/foxglove/ws-protocol>), so Foxglove shows
//! the site while it runs (`[output] foxglove_ws = "127.0.0.1:8765"`).
//!
//! The daemon hands every record it sends to the MCAP writer to the server as well
//! ([`LiveServer::publish`], before the writer's queue), and the server encodes it as the
//! writer does, with the Foxglove channels the writer derives from it (the tracks' and
//! trajectories' scenes, the location fixes; the frame tree `/tf` and the map `/map` with the
//! first record): the same JSON bytes the file gets. So the live view does not depend on the
//! file: while the recording is stopped after a write error (a full disk: nothing is written)
//! or the writer is stalled behind a hung disk, a viewer still gets the tracks, the
//! trajectories and the daemon's `/diagnostics` (which say `log.recording` 0). The daemon's
//! writer gets no [`MessageTap`], so nothing is sent twice; [`LiveServer::tap`] is for other
//! embedders that feed the server from a writer instead.
//!
//! The server advertises each channel (`encoding` `json`, `schemaEncoding` `jsonschema`, the
//! JSON Schema the file carries) and sends each subscriber a Message Data frame (opcode 0x01,
//! subscription id, log time in ns, the JSON). A record is encoded only for the channels a
//! viewer subscribes to (and for the latched ones), so a live view nobody watches costs
//! nothing. `/tf` and `/map` are kept and sent to each new subscriber.
//!
//! A viewer never slows the tracker or the writer: the server only copies a message into each
//! subscriber's bounded queue ([`LiveConfig::queue_messages`]) and drops it, counted
//! ([`LiveStats::dropped`]), when that queue is full; each viewer's socket is written by its
//! own task. On shutdown every viewer gets what is queued for it and a close frame, within
//! [`LiveConfig::close_grace_secs`].

use std::collections::HashMap;
use std::collections::hash_map::Entry;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use serde::{Deserialize, Serialize};
use serde_json::json;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::{HeaderValue, StatusCode};
use tokio_tungstenite::tungstenite::{Bytes, Message};
use tokio_util::sync::CancellationToken;
use trajx_log::foxglove::{self, SceneUpdate, StaticTransform};
use trajx_log::{
    ChannelSpec, LogRecord, MESSAGE_ENCODING, MessageTap, SCHEMA_ENCODING, channel_spec, topics,
};

/// The WebSocket subprotocol spoken.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";

/// Opcode of a binary Message Data frame.
const MESSAGE_DATA: u8 = 0x01;

/// Channels a file writes once, at its start: kept and sent to each new subscriber.
const LATCHED: [&str; 2] = [topics::FOXGLOVE_TF, topics::FOXGLOVE_MAP];

/// Settings of the live server (the `[output] foxglove_ws*` keys).
#[derive(Debug, Clone)]
pub struct LiveConfig {
    /// Address to listen on (port 0: any free port; the bound one is in
    /// [`crate::Ready::foxglove_ws`]).
    pub listen: SocketAddr,
    /// Messages queued per viewer; when its queue is full, new messages for it are dropped and
    /// counted. Default 1000: several seconds of every channel of a busy site.
    pub queue_messages: usize,
    /// How long a viewer gets at shutdown to take what is queued for it, seconds (default 2).
    pub close_grace_secs: f64,
}

impl LiveConfig {
    /// The defaults, listening on `listen`.
    #[must_use]
    pub fn new(listen: SocketAddr) -> Self {
        Self {
            listen,
            queue_messages: 1000,
            close_grace_secs: 2.0,
        }
    }
}

/// Starts the live server of a site when its configuration asks for one
/// (`[output] foxglove_ws`), advertising the channels `log` writes and deriving the Foxglove
/// channels as `log` does (its frame tree, map scene and scene lifetime); the caller hands it
/// every record it logs ([`LiveServer::publish`]).
///
/// # Errors
/// See [`LiveServer::bind`].
pub async fn start(
    output: &crate::config::OutputSection,
    log: &trajx_log::LogConfig,
) -> Result<Option<LiveServer>, LiveError> {
    let Some(listen) = output.foxglove_ws else {
        return Ok(None);
    };
    let cfg = LiveConfig {
        listen,
        queue_messages: output.foxglove_ws_queue_messages,
        close_grace_secs: output.foxglove_ws_close_grace_secs,
    };
    let channels: Vec<ChannelSpec> = topics::ALL
        .iter()
        .filter_map(|t| channel_spec(t))
        .filter(|c| log.foxglove || !c.schema_name.starts_with("foxglove."))
        .collect();
    let server = LiveServer::bind(&cfg, &channels).await?;
    *lock_feed(&server.feed) = Feed {
        foxglove: log.foxglove,
        scene_lifetime_secs: log.scene_lifetime_secs,
        transforms: log.transforms.clone(),
        map_scene: log.map_scene.clone(),
        started: false,
    };
    Ok(Some(server))
}

/// Why the live server did not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// A setting is out of range.
    #[error("foxglove_ws: `{field}` = {value}: {reason}")]
    Config {
        /// The setting.
        field: &'static str,
        /// Its value.
        value: String,
        /// What it must be.
        reason: &'static str,
    },
    /// The address could not be bound.
    #[error("foxglove_ws: cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The OS error.
        source: std::io::Error,
    },
}

/// What the server did so far, shared with the daemon's health report.
#[derive(Debug, Default)]
pub struct LiveStats {
    dropped: AtomicU64,
    sent: AtomicU64,
    viewers: AtomicUsize,
}

impl LiveStats {
    /// Messages dropped because a viewer's queue was full (all viewers).
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
    /// Messages queued for viewers (all viewers).
    #[must_use]
    pub fn queued(&self) -> u64 {
        self.sent.load(Ordering::Relaxed)
    }
    /// Viewers connected now.
    #[must_use]
    pub fn viewers(&self) -> usize {
        self.viewers.load(Ordering::Relaxed)
    }
}

/// One advertised channel.
#[derive(Debug, Clone)]
struct Channel {
    id: u32,
    spec: ChannelSpec,
}

/// A connected viewer, as the tap sees it.
#[derive(Debug)]
struct Viewer {
    id: u64,
    /// Subscription id per channel id.
    subscriptions: Arc<Mutex<HashMap<u32, u32>>>,
    /// Message Data frames, bounded.
    data: mpsc::Sender<Bytes>,
    /// JSON control messages (server info, advertisements, status): a handful per channel.
    control: mpsc::UnboundedSender<String>,
}

#[derive(Debug, Default)]
struct HubState {
    channels: Vec<Channel>,
    /// Last message of each latched channel: log time and bytes.
    latched: HashMap<u32, (u64, Vec<u8>)>,
    viewers: Vec<Viewer>,
    next_viewer: u64,
}

impl HubState {
    /// The id of `spec`'s channel, advertised to every viewer when it is new.
    fn channel_id(&mut self, spec: &ChannelSpec) -> u32 {
        if let Some(c) = self.channels.iter().find(|c| c.spec.topic == spec.topic) {
            return c.id;
        }
        let id = u32::try_from(self.channels.len() + 1).unwrap_or(u32::MAX);
        let channel = Channel { id, spec: *spec };
        let text = advertise(std::slice::from_ref(&channel));
        for v in &self.viewers {
            let _ = v.control.send(text.clone());
        }
        self.channels.push(channel);
        id
    }
}

/// The state the tap and the viewers' tasks share.
#[derive(Debug)]
struct Hub {
    state: Mutex<HubState>,
    stats: Arc<LiveStats>,
    queue_messages: usize,
}

impl Hub {
    fn new(queue_messages: usize) -> Self {
        Self {
            state: Mutex::new(HubState::default()),
            stats: Arc::new(LiveStats::default()),
            queue_messages,
        }
    }

    fn lock(&self) -> MutexGuard<'_, HubState> {
        // every update is one step: a poisoned lock is consistent
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Adds a viewer: queues its server info and the advertisement of every channel known.
    fn join(&self) -> Session {
        let (data, data_rx) = mpsc::channel(self.queue_messages);
        let (control, control_rx) = mpsc::unbounded_channel();
        let subscriptions = Arc::new(Mutex::new(HashMap::new()));
        let mut st = self.lock();
        let id = st.next_viewer;
        st.next_viewer += 1;
        let _ = control.send(server_info());
        if !st.channels.is_empty() {
            let _ = control.send(advertise(&st.channels));
        }
        st.viewers.push(Viewer {
            id,
            subscriptions: Arc::clone(&subscriptions),
            data,
            control,
        });
        self.stats
            .viewers
            .store(st.viewers.len(), Ordering::Relaxed);
        Session {
            viewer: id,
            subscriptions,
            data: data_rx,
            control: control_rx,
        }
    }

    /// Removes a viewer: its queues close once the session has taken what is in them.
    fn leave(&self, viewer: u64) {
        let mut st = self.lock();
        st.viewers.retain(|v| v.id != viewer);
        self.stats
            .viewers
            .store(st.viewers.len(), Ordering::Relaxed);
    }

    /// Hands one written message to every viewer subscribed to its channel.
    fn publish(&self, spec: &ChannelSpec, log_time_ns: u64, data: &[u8]) {
        self.publish_with(spec, log_time_ns, |buf| {
            buf.extend_from_slice(data);
            true
        });
    }

    /// Whether a viewer is subscribed to `topic`.
    fn subscribed(&self, topic: &str) -> bool {
        let st = self.lock();
        let Some(channel) = st.channels.iter().find(|c| c.spec.topic == topic) else {
            return false;
        };
        st.viewers
            .iter()
            .any(|v| lock_subscriptions(&v.subscriptions).contains_key(&channel.id))
    }

    /// Hands one message to every viewer subscribed to its channel, encoded by `encode` (into
    /// the buffer given; false: not sent) only when a viewer is subscribed or the channel is
    /// latched.
    fn publish_with(
        &self,
        spec: &ChannelSpec,
        log_time_ns: u64,
        encode: impl FnOnce(&mut Vec<u8>) -> bool,
    ) {
        let mut st = self.lock();
        let channel = st.channel_id(spec);
        let latched = LATCHED.contains(&spec.topic);
        let subscribed: Vec<(usize, u32)> = st
            .viewers
            .iter()
            .enumerate()
            .filter_map(|(k, v)| {
                let subscriptions = lock_subscriptions(&v.subscriptions);
                subscriptions.get(&channel).map(|&s| (k, s))
            })
            .collect();
        if subscribed.is_empty() && !latched {
            return;
        }
        let mut data = Vec::new();
        if !encode(&mut data) {
            return;
        }
        for (k, subscription) in subscribed {
            match st.viewers[k]
                .data
                .try_send(message_data(subscription, log_time_ns, &data))
            {
                Ok(()) => {
                    self.stats.sent.fetch_add(1, Ordering::Relaxed);
                }
                Err(mpsc::error::TrySendError::Full(_)) => {
                    self.stats.dropped.fetch_add(1, Ordering::Relaxed);
                }
                // the viewer is leaving
                Err(mpsc::error::TrySendError::Closed(_)) => {}
            }
        }
        if latched {
            st.latched.insert(channel, (log_time_ns, data));
        }
    }

    /// [`Self::publish_with`] of `value`'s JSON, as the file's writer encodes it.
    fn publish_json<T: Serialize>(&self, spec: &ChannelSpec, log_time_ns: u64, value: &T) {
        self.publish_with(spec, log_time_ns, |buf| {
            match serde_json::to_writer(buf, value) {
                Ok(()) => true,
                Err(e) => {
                    tracing::warn!(topic = spec.topic, error = %e, "not sent to the viewers");
                    false
                }
            }
        });
    }
}

/// A viewer's subscriptions (taken after the hub's lock, never before it).
fn lock_subscriptions(m: &Mutex<HashMap<u32, u32>>) -> MutexGuard<'_, HashMap<u32, u32>> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A writer's end of the server ([`LiveServer::tap`]).
#[derive(Debug)]
struct Tap {
    hub: Arc<Hub>,
}

impl MessageTap for Tap {
    fn message(&self, channel: &ChannelSpec, log_time_ns: u64, data: &[u8]) {
        self.hub.publish(channel, log_time_ns, data);
    }
}

/// What [`LiveServer::publish`] derives from the records, as the file's writer does
/// ([`trajx_log::LogConfig`]'s fields of the same names).
#[derive(Debug, Default)]
struct Feed {
    /// Also the Foxglove channels (scenes, frame tree, location fixes, map).
    foxglove: bool,
    /// Lifetime of the live-track boxes, seconds.
    scene_lifetime_secs: f64,
    /// The frame tree (replaced by [`LogRecord::Transforms`]).
    transforms: Vec<StaticTransform>,
    /// The map's scene.
    map_scene: Option<SceneUpdate>,
    /// The frame tree and the map have been published (with the first record).
    started: bool,
}

fn lock_feed(m: &Mutex<Feed>) -> MutexGuard<'_, Feed> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A running live server: bound, accepting viewers until [`LiveServer::shutdown`].
#[derive(Debug)]
pub struct LiveServer {
    hub: Arc<Hub>,
    feed: Mutex<Feed>,
    addr: SocketAddr,
    stop: CancellationToken,
    accept: Option<JoinHandle<()>>,
}

impl Drop for LiveServer {
    /// A server dropped without [`LiveServer::shutdown`] (a run that failed to start) stops
    /// accepting and closes its viewers.
    fn drop(&mut self) {
        self.stop.cancel();
    }
}

impl LiveServer {
    /// Binds `cfg.listen` and starts accepting viewers. `channels` are advertised from the
    /// start (the daemon's own channels), so a viewer can subscribe before their first message;
    /// others are advertised when first written.
    ///
    /// # Errors
    /// [`LiveError::Config`] for settings out of range, [`LiveError::Bind`] when the address
    /// cannot be bound.
    pub async fn bind(cfg: &LiveConfig, channels: &[ChannelSpec]) -> Result<Self, LiveError> {
        if cfg.queue_messages == 0 {
            return Err(LiveError::Config {
                field: "foxglove_ws_queue_messages",
                value: "0".into(),
                reason: "a viewer's queue must hold at least one message",
            });
        }
        if !(cfg.close_grace_secs.is_finite() && cfg.close_grace_secs >= 0.0) {
            return Err(LiveError::Config {
                field: "foxglove_ws_close_grace_secs",
                value: cfg.close_grace_secs.to_string(),
                reason: "must be a non-negative number of seconds",
            });
        }
        let listener = TcpListener::bind(cfg.listen)
            .await
            .map_err(|source| LiveError::Bind {
                addr: cfg.listen,
                source,
            })?;
        let addr = listener.local_addr().map_err(|source| LiveError::Bind {
            addr: cfg.listen,
            source,
        })?;
        let hub = Arc::new(Hub::new(cfg.queue_messages));
        {
            let mut st = hub.lock();
            for c in channels {
                st.channel_id(c);
            }
        }
        let stop = CancellationToken::new();
        let grace = trajx_core::secs_duration(cfg.close_grace_secs);
        let accept = tokio::spawn(accept_loop(listener, Arc::clone(&hub), stop.clone(), grace));
        tracing::info!(%addr, "Foxglove WebSocket listening");
        Ok(Self {
            hub,
            feed: Mutex::new(Feed::default()),
            addr,
            stop,
            accept: Some(accept),
        })
    }

    /// The bound address.
    #[must_use]
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// A tap to give an MCAP writer ([`trajx_log::LogConfig::tap`]) that feeds the server
    /// with every message the writer writes, on every channel, instead of
    /// [`LiveServer::publish`] (never both: each message would be sent twice). The daemon
    /// does not use it: its viewers would see nothing while its recording is stopped.
    #[must_use]
    pub fn tap(&self) -> Arc<dyn MessageTap> {
        Arc::new(Tap {
            hub: Arc::clone(&self.hub),
        })
    }

    /// Sends one record to the viewers subscribed to its channel, with the Foxglove messages
    /// the file's writer derives from it ([`start`]'s configuration: the scene of the tracks
    /// or of the trajectory, its location fixes, the frame tree), encoded as the writer
    /// encodes them (JSON, log time the data's time), whether or not the file gets it. The
    /// first record also publishes the frame tree and the map (stamped with its time, as the
    /// writer stamps them at a file's start). A record the writer refuses (a negative time, a
    /// trajectory without samples) is not sent.
    pub fn publish(&self, record: &LogRecord) {
        let t = record.log_time();
        let Ok(t_ns) = u64::try_from(t.as_nanos()) else {
            return;
        };
        let hub = &*self.hub;
        let mut feed = lock_feed(&self.feed);
        if !feed.started {
            feed.started = true;
            if let (true, Some(tf)) = (feed.foxglove, channel_spec(topics::FOXGLOVE_TF))
                && !feed.transforms.is_empty()
            {
                hub.publish_json(&tf, t_ns, &foxglove::frame_transforms(t, &feed.transforms));
            }
            if let (true, Some(map), Some(scene)) = (
                feed.foxglove,
                channel_spec(topics::FOXGLOVE_MAP),
                feed.map_scene.as_ref(),
            ) {
                let mut scene = scene.clone();
                for e in &mut scene.entities {
                    e.timestamp = foxglove::Time::from_timestamp(t);
                }
                hub.publish_json(&map, t_ns, &scene);
            }
        }
        let Some(own) = channel_spec(record.topic()) else {
            if let LogRecord::Custom(c) = record {
                hub.publish_json(&c.channel, t_ns, &c.message);
            }
            return;
        };
        match record {
            LogRecord::Detections(f) => hub.publish_json(&own, t_ns, f),
            LogRecord::Radar(f) => hub.publish_json(&own, t_ns, f),
            LogRecord::Stored { json, .. } => hub.publish(&own, t_ns, json),
            LogRecord::Diagnostics(d) => hub.publish_json(&own, t_ns, d),
            // a custom record on one of our topics: the writer refuses it
            LogRecord::Custom(_) => {}
            LogRecord::Transforms { transforms, .. } => {
                transforms.clone_into(&mut feed.transforms);
                if feed.foxglove {
                    hub.publish_json(&own, t_ns, &foxglove::frame_transforms(t, transforms));
                }
            }
            LogRecord::Tracks(s) => {
                hub.publish_json(&own, t_ns, s);
                if let (true, Some(scene)) = (feed.foxglove, channel_spec(topics::FOXGLOVE_TRACKS))
                {
                    let lifetime = feed.scene_lifetime_secs;
                    // the bytes the writer writes (serde_json's of `scene_of_tracks`)
                    hub.publish_with(&scene, t_ns, |buf| {
                        foxglove::write_scene_of_tracks(s, lifetime, buf);
                        true
                    });
                }
            }
            LogRecord::Trajectory(r) => {
                if r.check().is_err() {
                    return;
                }
                hub.publish_json(&own, t_ns, r);
                if !feed.foxglove {
                    return;
                }
                if let Some(scene) = channel_spec(topics::FOXGLOVE_TRAJECTORIES) {
                    hub.publish_with(&scene, t_ns, |buf| {
                        serde_json::to_writer(buf, &foxglove::scene_of_trajectory(r)).is_ok()
                    });
                }
                if let Some(location) = channel_spec(topics::FOXGLOVE_LOCATION)
                    && hub.subscribed(topics::FOXGLOVE_LOCATION)
                {
                    for (ts, fix) in foxglove::location_fixes(r) {
                        if let Ok(ts_ns) = u64::try_from(ts.as_nanos()) {
                            hub.publish_json(&location, ts_ns, &fix);
                        }
                    }
                }
            }
        }
    }

    /// Its counters.
    #[must_use]
    pub fn stats(&self) -> Arc<LiveStats> {
        Arc::clone(&self.hub.stats)
    }

    /// Stops accepting, gives every viewer what is queued for it and a close frame (each
    /// within the close grace), and returns the counters.
    pub async fn shutdown(mut self) -> Arc<LiveStats> {
        self.stop.cancel();
        if let Some(accept) = self.accept.take()
            && let Err(e) = accept.await
        {
            tracing::warn!(error = %e, "Foxglove WebSocket server task failed");
        }
        Arc::clone(&self.hub.stats)
    }
}

async fn accept_loop(
    listener: TcpListener,
    hub: Arc<Hub>,
    stop: CancellationToken,
    grace: Duration,
) {
    let mut viewers = tokio::task::JoinSet::new();
    loop {
        tokio::select! {
            () = stop.cancelled() => break,
            accepted = listener.accept() => match accepted {
                Ok((stream, peer)) => {
                    let (hub, stop) = (Arc::clone(&hub), stop.clone());
                    viewers.spawn(async move {
                        if let Err(e) = serve(stream, peer, &hub, &stop, grace).await {
                            tracing::info!(%peer, error = %e, "Foxglove viewer ended");
                        }
                    });
                }
                Err(e) => tracing::warn!(error = %e, "Foxglove WebSocket accept failed"),
            },
            // reap finished viewers as they go
            Some(_) = viewers.join_next(), if !viewers.is_empty() => {}
        }
    }
    while viewers.join_next().await.is_some() {}
}

/// The handshake check: the viewer must offer `foxglove.websocket.v1`, which is selected.
fn select_subprotocol(req: &Request, mut resp: Response) -> Result<Response, ErrorResponse> {
    let offered = req
        .headers()
        .get_all("Sec-WebSocket-Protocol")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|p| p.trim() == SUBPROTOCOL);
    if !offered {
        let mut refusal = ErrorResponse::new(Some(format!(
            "this server speaks the WebSocket subprotocol {SUBPROTOCOL} only"
        )));
        *refusal.status_mut() = StatusCode::BAD_REQUEST;
        return Err(refusal);
    }
    resp.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        HeaderValue::from_static(SUBPROTOCOL),
    );
    Ok(resp)
}

/// One viewer's connection: handshake, then its session until it leaves or the server stops
/// (then within the grace).
async fn serve(
    stream: TcpStream,
    peer: SocketAddr,
    hub: &Hub,
    stop: &CancellationToken,
    grace: Duration,
) -> Result<(), tokio_tungstenite::tungstenite::Error> {
    let _ = stream.set_nodelay(true);
    let ws = tokio::select! {
        ws = tokio_tungstenite::accept_hdr_async(stream, select_subprotocol) => ws?,
        () = stop.cancelled() => return Ok(()),
    };
    tracing::info!(%peer, "Foxglove viewer connected");
    let session = hub.join();
    let viewer = session.viewer;
    let run = session.run(ws, hub);
    tokio::pin!(run);
    let result = tokio::select! {
        r = &mut run => r,
        () = stop.cancelled() => {
            // closing its queues ends the session once it has sent what they hold
            hub.leave(viewer);
            match tokio::time::timeout(grace, &mut run).await {
                Ok(r) => r,
                Err(_) => {
                    tracing::info!(%peer, "Foxglove viewer did not take its queue in time");
                    Ok(())
                }
            }
        }
    };
    hub.leave(viewer);
    tracing::info!(%peer, "Foxglove viewer disconnected");
    result
}

/// A viewer's end of the hub.
struct Session {
    viewer: u64,
    subscriptions: Arc<Mutex<HashMap<u32, u32>>>,
    data: mpsc::Receiver<Bytes>,
    control: mpsc::UnboundedReceiver<String>,
}

impl Session {
    async fn run(
        mut self,
        ws: tokio_tungstenite::WebSocketStream<TcpStream>,
        hub: &Hub,
    ) -> Result<(), tokio_tungstenite::tungstenite::Error> {
        let (mut tx, mut rx) = ws.split();
        loop {
            tokio::select! {
                text = self.control.recv() => match text {
                    Some(t) => tx.send(Message::text(t)).await?,
                    None => break,
                },
                frame = self.data.recv() => match frame {
                    Some(f) => tx.send(Message::binary(f)).await?,
                    None => break,
                },
                incoming = rx.next() => match incoming {
                    None | Some(Ok(Message::Close(_))) => return Ok(()),
                    Some(Err(e)) => return Err(e),
                    Some(Ok(Message::Text(t))) => {
                        for reply in self.handle(t.as_str(), hub) {
                            tx.send(reply).await?;
                        }
                        // and the pong of a ping that came with it
                        tx.flush().await?;
                    }
                    Some(Ok(_)) => tx.flush().await?,
                },
            }
        }
        // the server stops: what is queued, then a close frame
        while let Ok(t) = self.control.try_recv() {
            tx.send(Message::text(t)).await?;
        }
        while let Ok(f) = self.data.try_recv() {
            tx.send(Message::binary(f)).await?;
        }
        tx.send(Message::Close(None)).await?;
        Ok(())
    }

    /// A viewer's request: subscribe or unsubscribe; the replies to send (status messages,
    /// the kept message of a latched channel).
    fn handle(&self, text: &str, hub: &Hub) -> Vec<Message> {
        let op: ClientOp = match serde_json::from_str(text) {
            Ok(op) => op,
            Err(e) => return vec![status(2, &format!("cannot read the request: {e}"))],
        };
        let mut replies = Vec::new();
        // the hub's lock before a viewer's, as the tap takes them
        match op {
            ClientOp::Subscribe { subscriptions } => {
                let st = hub.lock();
                let mut subs = lock_subscriptions(&self.subscriptions);
                for s in subscriptions {
                    if !st.channels.iter().any(|c| c.id == s.channel_id) {
                        replies.push(status(1, &format!("no channel {}", s.channel_id)));
                    } else if subs.values().any(|&id| id == s.id) {
                        replies.push(status(2, &format!("subscription id {} in use", s.id)));
                    } else if let Entry::Vacant(e) = subs.entry(s.channel_id) {
                        e.insert(s.id);
                        if let Some((t, data)) = st.latched.get(&s.channel_id) {
                            replies.push(Message::binary(message_data(s.id, *t, data)));
                        }
                    } else {
                        replies.push(status(
                            2,
                            &format!("channel {} is subscribed already", s.channel_id),
                        ));
                    }
                }
            }
            ClientOp::Unsubscribe { subscription_ids } => {
                lock_subscriptions(&self.subscriptions)
                    .retain(|_, id| !subscription_ids.contains(id));
            }
            ClientOp::Other => {
                replies.push(status(1, "only subscribe and unsubscribe are supported"));
            }
        }
        replies
    }
}

#[derive(Debug, Deserialize)]
#[serde(tag = "op", rename_all = "camelCase")]
enum ClientOp {
    Subscribe {
        subscriptions: Vec<Subscription>,
    },
    Unsubscribe {
        #[serde(rename = "subscriptionIds")]
        subscription_ids: Vec<u32>,
    },
    #[serde(other)]
    Other,
}

#[derive(Debug, Deserialize)]
struct Subscription {
    id: u32,
    #[serde(rename = "channelId")]
    channel_id: u32,
}

fn server_info() -> String {
    json!({
        "op": "serverInfo",
        "name": concat!("trajx-rs ", env!("CARGO_PKG_VERSION")),
        "capabilities": [],
        "supportedEncodings": [],
        "metadata": {},
        "sessionId": trajx_core::Timestamp::now().as_nanos().to_string(),
    })
    .to_string()
}

fn advertise(channels: &[Channel]) -> String {
    let channels: Vec<serde_json::Value> = channels
        .iter()
        .map(|c| {
            json!({
                "id": c.id,
                "topic": c.spec.topic,
                "encoding": MESSAGE_ENCODING,
                "schemaName": c.spec.schema_name,
                "schema": c.spec.schema,
                "schemaEncoding": SCHEMA_ENCODING,
            })
        })
        .collect();
    json!({ "op": "advertise", "channels": channels }).to_string()
}

fn status(level: u8, message: &str) -> Message {
    Message::text(json!({ "op": "status", "level": level, "message": message }).to_string())
}

/// A Message Data frame: opcode, subscription id, log time (ns), payload (little-endian).
fn message_data(subscription: u32, log_time_ns: u64, data: &[u8]) -> Bytes {
    let mut b = Vec::with_capacity(13 + data.len());
    b.push(MESSAGE_DATA);
    b.extend_from_slice(&subscription.to_le_bytes());
    b.extend_from_slice(&log_time_ns.to_le_bytes());
    b.extend_from_slice(data);
    Bytes::from(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(topic: &str) -> ChannelSpec {
        channel_spec(topic).unwrap()
    }

    #[test]
    fn a_full_queue_drops_and_counts_and_never_blocks() {
        let hub = Hub::new(2);
        let mut session = hub.join();
        let trajectories = hub.lock().channel_id(&spec(topics::TRAJECTORIES));
        let tracks = hub.lock().channel_id(&spec(topics::TRACKS));
        session
            .subscriptions
            .lock()
            .unwrap()
            .insert(trajectories, 7);
        for i in 0..5_u64 {
            hub.publish(&spec(topics::TRAJECTORIES), 1_000 + i, b"{\"a\":1}");
            // a channel nobody subscribed to is neither queued nor counted
            hub.publish(&spec(topics::TRACKS), 1_000 + i, b"{}");
        }
        assert_ne!(trajectories, tracks);
        assert_eq!((hub.stats.queued(), hub.stats.dropped()), (2, 3));
        // the oldest two stay queued, in order: opcode, subscription, log time, the JSON
        for i in 0..2_u64 {
            let f = session.data.try_recv().unwrap();
            assert_eq!(f[0], MESSAGE_DATA);
            assert_eq!(u32::from_le_bytes(f[1..5].try_into().unwrap()), 7);
            assert_eq!(u64::from_le_bytes(f[5..13].try_into().unwrap()), 1_000 + i);
            assert_eq!(&f[13..], b"{\"a\":1}");
        }
        assert!(session.data.try_recv().is_err());
        // room again: the next message is queued
        hub.publish(&spec(topics::TRAJECTORIES), 2_000, b"{}");
        assert_eq!((hub.stats.queued(), hub.stats.dropped()), (3, 3));
    }

    #[test]
    fn a_viewer_learns_every_channel_and_its_schema() {
        let hub = Hub::new(4);
        hub.lock().channel_id(&spec(topics::TRAJECTORIES));
        let mut session = hub.join();
        let info: serde_json::Value =
            serde_json::from_str(&session.control.try_recv().unwrap()).unwrap();
        assert_eq!(info["op"], "serverInfo");
        let adv: serde_json::Value =
            serde_json::from_str(&session.control.try_recv().unwrap()).unwrap();
        assert_eq!(adv["op"], "advertise");
        assert_eq!(adv["channels"][0]["topic"], topics::TRAJECTORIES);
        assert_eq!(
            adv["channels"][0]["schema"],
            spec(topics::TRAJECTORIES).schema
        );
        assert_eq!(adv["channels"][0]["schemaEncoding"], "jsonschema");
        // a channel first written later is advertised then, once
        hub.publish(&spec(topics::FOXGLOVE_TF), 5, b"{}");
        hub.publish(&spec(topics::FOXGLOVE_TF), 6, b"{}");
        let adv: serde_json::Value =
            serde_json::from_str(&session.control.try_recv().unwrap()).unwrap();
        assert_eq!(adv["channels"][0]["topic"], topics::FOXGLOVE_TF);
        assert!(session.control.try_recv().is_err());
        hub.leave(session.viewer);
        assert_eq!(hub.stats.viewers(), 0);
    }

    #[test]
    fn a_subscriber_gets_the_frame_tree_written_before_it_came() {
        let hub = Hub::new(4);
        hub.publish(&spec(topics::FOXGLOVE_TF), 42, b"{\"tf\":1}");
        let session = hub.join();
        let replies = session.handle(
            r#"{"op":"subscribe","subscriptions":[{"id":3,"channelId":1},{"id":4,"channelId":99}]}"#,
            &hub,
        );
        assert_eq!(replies.len(), 2, "{replies:?}");
        let Message::Binary(f) = &replies[0] else {
            panic!("{replies:?}")
        };
        assert_eq!(f.as_ref(), message_data(3, 42, b"{\"tf\":1}").as_ref());
        assert!(matches!(&replies[1], Message::Text(t) if t.as_str().contains("no channel 99")));
        let replies = session.handle(r#"{"op":"unsubscribe","subscriptionIds":[3]}"#, &hub);
        assert!(replies.is_empty());
        assert!(session.subscriptions.lock().unwrap().is_empty());
    }
}
