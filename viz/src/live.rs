//! A live Foxglove view of a running swarm: the SDK's WebSocket server, fed
//! frames through a bounded hand-over that never blocks the producer.
//!
//! Owns [`LiveServer`]. A producer (the viewer process, fed by the world)
//! calls [`LiveServer::offer`] with each [`Frame`]; the call takes no lock it
//! could wait on: the hand-over is one slot, filled with `try_lock`, so a
//! frame either replaces the one not yet taken (counted as `replaced`) or, in
//! the instant the server thread is emptying the slot, is dropped (counted as
//! `busy`). A server thread takes the newest frame at most [`SCENE_HZ`] times
//! a second, whatever the producer's rate, and publishes the scene, the
//! agents' poses and commands, the navigator's pose and the metrics with the
//! same messages and topics as `run.mcap` ([`crate::scene`],
//! [`crate::run_log`]), and the run's figures so far on [`STATUS_TOPIC`]
//! (live only). Events ([`LiveServer::log_event`]) bypass the slot, so none
//! is thinned away. Each viewer gets its own bounded queue inside the SDK,
//! which drops a slow viewer's oldest messages rather than wait for it. Log
//! times are simulation times. Every channel of [`LiveOptions::agents`]
//! agents is advertised from the start.
//!
//! The SDK serves the Foxglove WebSocket protocol on its own tokio runtime
//! (created on first use, process-wide); channels and the server live in a
//! context of their own, so a [`LiveServer`] and a `run.mcap` written in the
//! same process do not see each other's messages.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, TryLockError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use foxglove::messages::{PoseInFrame, SceneUpdate};
use foxglove::{Channel, Context, PartialMetadata, RawChannel, WebSocketServerHandle};
use serde::Serialize;
use serde_json::{json, Value};

use crate::run_log::{
    agent_command_schema, agent_command_topic, agent_pose_topic, count, event_schema, json_channel,
    metrics_schema, nullable, number, object, Command, MetricsMessage, AGENT_COMMAND, EVENT,
    EVENTS_TOPIC, METRICS, METRICS_TOPIC, NAVIGATOR_TOPIC, SCENE_TOPIC,
};
use crate::scene::{self, nanos, Moment};

/// Where the server listens unless told otherwise (Foxglove's default).
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";
/// Scene (and pose) updates per second at most.
pub const SCENE_HZ: f64 = 30.0;
/// Topic of the run's figures so far (live only).
pub const STATUS_TOPIC: &str = "/swarm/status";
/// Schema name of the status topic.
pub const STATUS: &str = "swarm.Status";

/// How to serve.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveOptions {
    /// Address to listen on; port 0 picks a free port ([`LiveServer::local_addr`] says which).
    pub addr: SocketAddr,
    /// Scene and pose updates per second at most.
    pub scene_hz: f64,
    /// Body radius `r_in` (m) of the scene's spheres.
    pub body_radius: f64,
    /// Sensing radius `R` (m) of the scene's links.
    pub sensing_radius: f64,
    /// Messages queued per viewer before its oldest are dropped.
    pub backlog: usize,
    /// Agents whose pose and command channels are advertised from the start (a frame
    /// with more agents adds theirs).
    pub agents: usize,
}

impl LiveOptions {
    /// [`DEFAULT_ADDR`], [`SCENE_HZ`], a backlog of 1024 messages, no agents declared.
    pub fn new(body_radius: f64, sensing_radius: f64) -> Self {
        Self {
            addr: DEFAULT_ADDR.parse().expect("a valid default address"),
            scene_hz: SCENE_HZ,
            body_radius,
            sensing_radius,
            backlog: 1024,
            agents: 0,
        }
    }
}

/// The run's figures so far, as the world hands them over (`swarm.Status` on
/// [`STATUS_TOPIC`]; non-finite numbers are written as null).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Status {
    pub tick: u64,
    pub last_tick: u64,
    pub t: f64,
    pub min_distance_so_far: f64,
    pub min_distance_tick: u64,
    pub contacts: u64,
    pub deadline_misses: u64,
    pub rejected_commands: u64,
}

/// JSON Schema of `swarm.Status`.
pub fn status_schema() -> Value {
    object(
        STATUS,
        "The run's figures up to tick `tick` (live view only)",
        json!({
            "tick": count("Tick number"),
            "last_tick": count("Last tick of the run"),
            "t": number("Time of the tick (s)"),
            "min_distance_so_far": nullable("Smallest pairwise distance of the run so far (m)"),
            "min_distance_tick": count("Tick of that smallest distance"),
            "contacts": count("Contacts so far (each entry into d <= 2 r_in once)"),
            "deadline_misses": count("Deadline misses so far, all agents"),
            "rejected_commands": count("Commands rejected so far"),
        }),
    )
}

/// One moment of the run, as the producer hands it over.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Frame {
    /// Tick number.
    pub tick: u64,
    /// Simulation time (s).
    pub t: f64,
    /// Agent positions, agent `i` at index `i`.
    pub positions: Vec<[f64; 3]>,
    /// Agent velocities (same length as `positions`; a missing one reads as zero).
    pub velocities: Vec<[f64; 3]>,
    /// Agent commands `u_i` integrated over the tick (empty: no command messages).
    pub commands: Vec<[f64; 3]>,
    /// The navigator's position and velocity, if known.
    pub navigator: Option<([f64; 3], [f64; 3])>,
    /// The last recorded tick's metrics, if any (published once per metrics tick).
    pub metrics: Option<MetricsMessage>,
    /// The run's figures so far, if known.
    pub status: Option<Status>,
}

/// What happened to the frames offered so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LiveStats {
    /// Frames the producer offered.
    pub offered: u64,
    /// Frames overwritten by a newer one before the server took them (the throttle).
    pub replaced: u64,
    /// Frames dropped because the server thread was emptying the slot at that instant.
    pub busy: u64,
    /// Frames published (scene and poses).
    pub published: u64,
    /// Events published.
    pub events: u64,
}

/// The one-slot hand-over between the producer and the server thread.
#[derive(Default)]
struct Handover {
    slot: Mutex<Option<Frame>>,
    ready: Condvar,
    stop: AtomicBool,
    offered: AtomicU64,
    replaced: AtomicU64,
    busy: AtomicU64,
    published: AtomicU64,
    events: AtomicU64,
}

impl Handover {
    fn lock(&self) -> MutexGuard<'_, Option<Frame>> {
        self.slot.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Never waits: a contended slot drops the frame.
    fn offer(&self, frame: Frame) {
        self.offered.fetch_add(1, Ordering::Relaxed);
        let mut slot = match self.slot.try_lock() {
            Ok(slot) => slot,
            Err(TryLockError::Poisoned(e)) => e.into_inner(),
            Err(TryLockError::WouldBlock) => {
                self.busy.fetch_add(1, Ordering::Relaxed);
                return;
            }
        };
        if slot.replace(frame).is_some() {
            self.replaced.fetch_add(1, Ordering::Relaxed);
        }
        drop(slot);
        self.ready.notify_one();
    }

    /// Waits until a frame is there (true) or the server stops with none left (false).
    fn wait_for_frame(&self) -> bool {
        let mut slot = self.lock();
        loop {
            if slot.is_some() {
                return true;
            }
            if self.stop.load(Ordering::Acquire) {
                return false;
            }
            slot = self.ready.wait(slot).unwrap_or_else(|e| e.into_inner());
        }
    }

    fn take(&self) -> Option<Frame> {
        self.lock().take()
    }

    fn stats(&self) -> LiveStats {
        LiveStats {
            offered: self.offered.load(Ordering::Relaxed),
            replaced: self.replaced.load(Ordering::Relaxed),
            busy: self.busy.load(Ordering::Relaxed),
            published: self.published.load(Ordering::Relaxed),
            events: self.events.load(Ordering::Relaxed),
        }
    }
}

/// Serialises `message` as JSON into `buf` and logs it on `channel` at time `t`, if
/// some viewer subscribed to it.
fn log_json<M: Serialize>(channel: &RawChannel, buf: &mut Vec<u8>, t: f64, message: &M) {
    if !channel.has_sinks() {
        return;
    }
    buf.clear();
    if serde_json::to_writer(&mut *buf, message).is_ok() {
        channel.log_with_meta(buf, PartialMetadata::with_log_time(nanos(t)));
    }
}

/// The channels the server thread publishes on, in the server's context.
struct Publisher {
    ctx: Arc<Context>,
    scene: Channel<SceneUpdate>,
    navigator: Channel<PoseInFrame>,
    metrics: Arc<RawChannel>,
    status: Arc<RawChannel>,
    /// Agent `i`'s pose and command channels: [`LiveOptions::agents`] from the start,
    /// grown when a frame has more agents.
    poses: Vec<Channel<PoseInFrame>>,
    commands: Vec<Arc<RawChannel>>,
    command_schema: Value,
    /// The metrics tick published last (each metrics row goes out once).
    metrics_tick: Option<u64>,
    buf: Vec<u8>,
    body_radius: f64,
    sensing_radius: f64,
}

impl Publisher {
    fn new(ctx: Arc<Context>, options: &LiveOptions) -> anyhow::Result<Self> {
        let mut p = Self {
            scene: ctx.channel_builder(SCENE_TOPIC).build(),
            navigator: ctx.channel_builder(NAVIGATOR_TOPIC).build(),
            metrics: json_channel(&ctx, METRICS_TOPIC, METRICS, &metrics_schema())?,
            status: json_channel(&ctx, STATUS_TOPIC, STATUS, &status_schema())?,
            poses: Vec::new(),
            commands: Vec::new(),
            command_schema: agent_command_schema(),
            metrics_tick: None,
            buf: Vec::with_capacity(512),
            ctx,
            body_radius: options.body_radius,
            sensing_radius: options.sensing_radius,
        };
        p.grow(options.agents)?;
        Ok(p)
    }

    /// Pose and command channels for agents `0..agents`.
    fn grow(&mut self, agents: usize) -> anyhow::Result<()> {
        while self.poses.len() < agents {
            let topic = agent_pose_topic(self.poses.len());
            self.poses.push(self.ctx.channel_builder(topic).build());
        }
        while self.commands.len() < agents {
            let topic = agent_command_topic(self.commands.len());
            let channel = json_channel(&self.ctx, &topic, AGENT_COMMAND, &self.command_schema)?;
            self.commands.push(channel);
        }
        Ok(())
    }

    fn publish(&mut self, frame: &Frame) {
        let time = nanos(frame.t);
        let n = frame.positions.len();
        if let Err(e) = self.grow(n) {
            // Only a JSON channel can fail to build; the poses exist regardless.
            eprintln!("viz::live: command channels for {n} agents: {e:#}");
        }
        // Messages are only built for channels some viewer subscribed to.
        if self.scene.has_sinks() {
            let update = scene::scene_update(&Moment {
                tick: frame.tick,
                t: frame.t,
                positions: &frame.positions,
                navigator: frame.navigator.map(|(x, _)| x),
                body_radius: self.body_radius,
                sensing_radius: self.sensing_radius,
            });
            self.scene.log_with_time(&update, time);
        }
        for (i, &p) in frame.positions.iter().enumerate() {
            if self.poses[i].has_sinks() {
                let v = frame.velocities.get(i).copied().unwrap_or([0.0; 3]);
                self.poses[i].log_with_time(&scene::pose_in_frame(frame.t, p, v), time);
            }
        }
        for (i, &u) in frame.commands.iter().enumerate().take(self.commands.len()) {
            let command = Command::new(frame.tick, frame.t, i, u);
            log_json(&self.commands[i], &mut self.buf, frame.t, &command);
        }
        if let Some((x, v)) = frame.navigator {
            if self.navigator.has_sinks() {
                self.navigator
                    .log_with_time(&scene::pose_in_frame(frame.t, x, v), time);
            }
        }
        if let Some(m) = frame.metrics {
            if self.metrics_tick != Some(m.tick) {
                self.metrics_tick = Some(m.tick);
                log_json(&self.metrics, &mut self.buf, m.t, &m);
            }
        }
        if let Some(status) = &frame.status {
            log_json(&self.status, &mut self.buf, status.t, status);
        }
    }
}

/// The running server. Dropping it stops it, like [`LiveServer::stop`].
pub struct LiveServer {
    handover: Arc<Handover>,
    events: Arc<RawChannel>,
    worker: Option<JoinHandle<()>>,
    server: Option<WebSocketServerHandle>,
    addr: SocketAddr,
}

impl LiveServer {
    /// Starts serving on `options.addr`.
    ///
    /// Fails if the address cannot be bound or the options are out of range.
    /// Must not be called from inside a tokio runtime (the SDK then panics).
    pub fn start(options: &LiveOptions) -> anyhow::Result<Self> {
        anyhow::ensure!(
            options.scene_hz.is_finite() && options.scene_hz > 0.0,
            "scene rate {} Hz is not a positive number",
            options.scene_hz
        );
        anyhow::ensure!(options.backlog > 0, "the viewer backlog must be at least 1");
        let ctx = Context::new();
        let server = ctx
            .websocket_server()
            .name("swarm")
            .bind(options.addr.ip().to_string(), options.addr.port())
            .message_backlog_size(options.backlog)
            .start_blocking()
            .with_context(|| format!("serving Foxglove on {}", options.addr))?;
        let addr = SocketAddr::new(options.addr.ip(), server.port());
        let channels = Publisher::new(Arc::clone(&ctx), options).and_then(|p| {
            let events = json_channel(&ctx, EVENTS_TOPIC, EVENT, &event_schema())?;
            Ok((p, events))
        });
        let (mut publisher, events) = match channels {
            Ok(c) => c,
            Err(e) => {
                server.stop().wait_blocking();
                return Err(e.context("declaring the live channels"));
            }
        };
        let handover = Arc::new(Handover::default());
        let period = Duration::from_secs_f64(1.0 / options.scene_hz);
        let shared = Arc::clone(&handover);
        let worker = match std::thread::Builder::new()
            .name("foxglove-live".into())
            .spawn(move || serve(&shared, &mut publisher, period))
        {
            Ok(worker) => worker,
            Err(e) => {
                // The SDK's server outlives its handle unless stopped.
                server.stop().wait_blocking();
                return Err(anyhow::Error::from(e).context("starting the live server thread"));
            }
        };
        Ok(Self {
            handover,
            events,
            worker: Some(worker),
            server: Some(server),
            addr,
        })
    }

    /// The address the server listens on (with the port it got, if asked for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Hands a frame to the server; returns at once, whatever the viewers do.
    pub fn offer(&self, frame: Frame) {
        self.handover.offer(frame);
    }

    /// Publishes one event (a line of `events.jsonl`, a JSON object) at time `t` on
    /// the events topic, from the caller's thread: events are not thinned like frames.
    /// Returns at once; a slow viewer's queue drops its oldest messages.
    pub fn log_event(&self, t: f64, json: &[u8]) {
        self.handover.events.fetch_add(1, Ordering::Relaxed);
        self.events
            .log_with_meta(json, PartialMetadata::with_log_time(nanos(t)));
    }

    /// Connected viewers.
    pub fn clients(&self) -> usize {
        self.server.as_ref().map_or(0, |s| s.client_count())
    }

    /// What happened to the frames offered so far.
    pub fn stats(&self) -> LiveStats {
        self.handover.stats()
    }

    /// Publishes the frame still waiting, if any, stops serving and says what
    /// happened to the frames.
    pub fn stop(mut self) -> LiveStats {
        self.shutdown();
        self.handover.stats()
    }

    fn shutdown(&mut self) {
        self.handover.stop.store(true, Ordering::Release);
        // Taking the lock orders the flag before the worker's next check.
        drop(self.handover.lock());
        self.handover.ready.notify_all();
        if let Some(worker) = self.worker.take() {
            let _ = worker.join();
        }
        if let Some(server) = self.server.take() {
            server.stop().wait_blocking();
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// The server thread: the newest frame at most once per `period`.
fn serve(handover: &Handover, publisher: &mut Publisher, period: Duration) {
    let mut next = Instant::now();
    while handover.wait_for_frame() {
        let now = Instant::now();
        if now < next && !handover.stop.load(Ordering::Acquire) {
            // Newer frames replace the waiting one meanwhile.
            std::thread::sleep(next - now);
        }
        let Some(frame) = handover.take() else {
            continue;
        };
        publisher.publish(&frame);
        handover.published.fetch_add(1, Ordering::Relaxed);
        next = Instant::now() + period;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(tick: u64) -> Frame {
        Frame {
            tick,
            t: tick as f64 * 0.01,
            positions: vec![[tick as f64, 0.0, 0.0]],
            ..Frame::default()
        }
    }

    #[test]
    fn handover_keeps_the_newest_frame_and_counts_the_rest() {
        let h = Handover::default();
        for tick in 0..5 {
            h.offer(frame(tick));
        }
        assert_eq!(h.take().map(|f| f.tick), Some(4));
        assert_eq!(h.take(), None);
        let s = h.stats();
        assert_eq!((s.offered, s.replaced, s.busy), (5, 4, 0));

        // While the slot is held (the server thread emptying it), offers drop
        // the frame and return instead of waiting.
        let held = h.lock();
        let start = Instant::now();
        h.offer(frame(9));
        assert!(start.elapsed() < Duration::from_secs(1));
        drop(held);
        assert_eq!(h.take(), None);
        assert_eq!(h.stats().busy, 1);
    }

    #[test]
    fn server_thread_publishes_at_most_the_scene_rate_and_the_last_frame() {
        let handover = Arc::new(Handover::default());
        let mut publisher = Publisher::new(Context::new(), &LiveOptions::new(1.0, 2.0)).unwrap();
        let shared = Arc::clone(&handover);
        // 20 Hz: one publication per 50 ms at most.
        let worker =
            std::thread::spawn(move || serve(&shared, &mut publisher, Duration::from_millis(50)));
        let start = Instant::now();
        let mut tick = 0;
        while start.elapsed() < Duration::from_millis(500) {
            handover.offer(frame(tick));
            tick += 1;
            std::thread::sleep(Duration::from_micros(200));
        }
        handover.stop.store(true, Ordering::Release);
        drop(handover.lock());
        handover.ready.notify_all();
        worker.join().unwrap();
        let elapsed = start.elapsed().as_secs_f64();
        let s = handover.stats();
        assert_eq!(s.offered, tick);
        assert!(s.offered > 100, "{s:?}");
        // At most one publication per period (plus the first and the last).
        assert!(
            (s.published as f64) <= elapsed * 20.0 + 2.0,
            "{s:?} in {elapsed:.2} s"
        );
        assert!(s.published >= 2, "{s:?}");
        // Every frame offered was published, replaced or dropped; none is left.
        assert_eq!(s.published + s.replaced + s.busy, s.offered, "{s:?}");
        assert!(handover.take().is_none());
    }
}
