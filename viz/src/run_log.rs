//! `run.mcap`: the run as a Foxglove log, written through the Foxglove SDK.
//!
//! Owns [`write_mcap`], the topic names and which rows become which messages.
//! The MCAP writer, the channels and the well-known message types
//! (`foxglove.SceneUpdate`, `foxglove.PoseInFrame`, protobuf-encoded with the
//! SDK's own schemas) come from the `foxglove` crate; this project's own
//! messages (`swarm.AgentCommand`, `swarm.Metrics`, `swarm.Event`) are JSON
//! with a JSON Schema, on raw SDK channels. Every message's log time is its
//! simulation time. Topics:
//!
//! | topic | schema (encoding) | rate |
//! | --- | --- | --- |
//! | `/swarm/scene` | `foxglove.SceneUpdate` (protobuf) | every recorded tick, thinned to at most [`SCENE_MAX_HZ`] |
//! | `/agents/<id>/pose` | `foxglove.PoseInFrame` (protobuf) | the scene's ticks |
//! | `/agents/<id>/command` | `swarm.AgentCommand` (json) | the scene's ticks |
//! | `/navigator/pose` | `foxglove.PoseInFrame` (protobuf) | every reference row |
//! | `/metrics` | `swarm.Metrics` (json) | every metrics row |
//! | `/events` | `swarm.Event` (json) | every event |
//!
//! The per-agent topics share the scene's ticks, so a log of many agents
//! stays small and every scene frame has matching poses; navigator and
//! metrics keep every recorded row. Agent and navigator poses point +x along
//! the velocity. Chunks are zstd-compressed. The scenario text is stored as
//! the metadata record `scenario`.
//!
//! Each file gets its own SDK [`Context`] (channels and the MCAP sink live in
//! it, not in the SDK's process-wide default context), so two logs written
//! at once in one process never see each other's messages.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context as _;
use foxglove::messages::{PoseInFrame, SceneUpdate};
use foxglove::{Channel, Context, McapCompression, McapWriteOptions, PartialMetadata, RawChannel};
use serde::Serialize;
use serde_json::{json, Value};

use crate::run::{read_run, RunData};
use crate::scene::{self, nanos, Moment};

/// File name of the log inside the run folder.
pub const MCAP_FILE: &str = "run.mcap";
/// Scene updates are thinned to at most this rate (Hz).
pub const SCENE_MAX_HZ: f64 = 50.0;
/// Frame of every pose and scene entity.
pub const FRAME: &str = scene::FRAME;

/// Topic of the 3-D scene.
pub const SCENE_TOPIC: &str = "/swarm/scene";
/// Topic of the navigator's pose.
pub const NAVIGATOR_TOPIC: &str = "/navigator/pose";
/// Topic of the metrics.
pub const METRICS_TOPIC: &str = "/metrics";
/// Topic of the events.
pub const EVENTS_TOPIC: &str = "/events";

/// Schema name of the per-agent command topics.
pub const AGENT_COMMAND: &str = "swarm.AgentCommand";
/// Schema name of the metrics topic.
pub const METRICS: &str = "swarm.Metrics";
/// Schema name of the events topic.
pub const EVENT: &str = "swarm.Event";

/// Topic of agent `id`'s pose.
pub fn agent_pose_topic(id: usize) -> String {
    format!("/agents/{id}/pose")
}

/// Topic of agent `id`'s command.
pub fn agent_command_topic(id: usize) -> String {
    format!("/agents/{id}/command")
}

/// Reads the run folder `dir` and writes `dir/run.mcap`.
pub fn write_mcap(dir: &Path) -> anyhow::Result<PathBuf> {
    let run = read_run(dir)?;
    let path = dir.join(MCAP_FILE);
    write_mcap_data(&run, &path)?;
    Ok(path)
}

/// Writes the log of an already parsed run to `path` (via a temporary file
/// next to it, renamed at the end, so a reader never sees half a log).
pub fn write_mcap_data(run: &RunData, path: &Path) -> anyhow::Result<()> {
    run.check()?;
    let tmp = path.with_extension("mcap.partial");
    let result = write_file(run, &tmp).with_context(|| format!("writing {}", path.display()));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
        return result;
    }
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}

fn write_file(run: &RunData, tmp: &Path) -> anyhow::Result<()> {
    let file = File::create(tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let ctx = Context::new();
    let options = McapWriteOptions::new()
        .compression(Some(McapCompression::Zstd))
        .profile("");
    let mcap = ctx
        .mcap_writer_with_options(options)
        .create(BufWriter::new(Checked::new(file)))?;
    let sc = &run.scenario;
    mcap.write_metadata(
        "scenario",
        BTreeMap::from([
            ("scenario.toml".to_string(), sc.text.clone()),
            ("agents".to_string(), run.agents().to_string()),
            ("dimensions".to_string(), sc.dimensions.to_string()),
            ("body_radius".to_string(), sc.body_radius.to_string()),
            ("sensing_radius".to_string(), sc.sensing_radius.to_string()),
        ]),
    )?;
    let log = Log::new(&ctx, run.agents())?;
    log.write_all(run)?;
    drop(log);
    let checked = mcap
        .close()?
        .into_inner()
        .map_err(|e| anyhow::Error::from(e.into_error()))?;
    checked.finish()?;
    Ok(())
}

/// A file that remembers its first I/O error.
///
/// The SDK's sink reports a failed write only to its own log, not to the
/// caller; with this wrapper every write after a failure fails too and
/// [`Checked::finish`] returns the first error, so a short disk never leaves
/// a `run.mcap` that looks complete.
struct Checked {
    file: File,
    error: Option<io::Error>,
}

impl Checked {
    fn new(file: File) -> Self {
        Self { file, error: None }
    }

    /// Fails if an earlier call failed.
    fn healthy(&self) -> io::Result<()> {
        match &self.error {
            Some(e) => Err(io::Error::new(e.kind(), e.to_string())),
            None => Ok(()),
        }
    }

    /// Remembers `result`'s error, if it is the first.
    fn record<T>(&mut self, result: io::Result<T>) -> io::Result<T> {
        result.inspect_err(|e| self.error = Some(io::Error::new(e.kind(), e.to_string())))
    }

    fn finish(self) -> io::Result<()> {
        match self.error {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

impl Write for Checked {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.healthy()?;
        let result = self.file.write(buf);
        self.record(result)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.healthy()?;
        let result = self.file.flush();
        self.record(result)
    }
}

impl Seek for Checked {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.healthy()?;
        let result = self.file.seek(pos);
        self.record(result)
    }
}

/// Recorded tick indices that get a scene update and agent poses and
/// commands: at most [`SCENE_MAX_HZ`], first and last included.
pub fn scene_indices(t: &[f64]) -> Vec<usize> {
    let len = t.len();
    if len == 0 {
        return Vec::new();
    }
    let interval = if len > 1 {
        (t[len - 1] - t[0]) / (len - 1) as f64
    } else {
        1.0
    };
    let stride = if interval > 0.0 {
        ((1.0 / SCENE_MAX_HZ) / interval - 1e-9).ceil().max(1.0) as usize
    } else {
        1
    };
    let mut out: Vec<usize> = (0..len).step_by(stride).collect();
    if out.last() != Some(&(len - 1)) {
        out.push(len - 1);
    }
    out
}

/// The channels of one log, all in the log's own context.
struct Log {
    scene: Channel<SceneUpdate>,
    navigator: Channel<PoseInFrame>,
    metrics: Arc<RawChannel>,
    events: Arc<RawChannel>,
    poses: Vec<Channel<PoseInFrame>>,
    commands: Vec<Arc<RawChannel>>,
    /// Reused for every JSON message.
    buf: RefCell<Vec<u8>>,
}

/// A JSON channel on `topic` with the JSON Schema `schema` named `name`.
pub(crate) fn json_channel(
    ctx: &Arc<Context>,
    topic: &str,
    name: &str,
    schema: &Value,
) -> anyhow::Result<Arc<RawChannel>> {
    let schema = foxglove::Schema::new(name, "jsonschema", serde_json::to_vec(schema)?);
    Ok(ctx
        .channel_builder(topic)
        .message_encoding("json")
        .schema(schema)
        .build_raw()?)
}

impl Log {
    fn new(ctx: &Arc<Context>, agents: usize) -> anyhow::Result<Self> {
        let command_schema = agent_command_schema();
        Ok(Self {
            scene: ctx.channel_builder(SCENE_TOPIC).build(),
            navigator: ctx.channel_builder(NAVIGATOR_TOPIC).build(),
            metrics: json_channel(ctx, METRICS_TOPIC, METRICS, &metrics_schema())?,
            events: json_channel(ctx, EVENTS_TOPIC, EVENT, &event_schema())?,
            poses: (0..agents)
                .map(|i| ctx.channel_builder(agent_pose_topic(i)).build())
                .collect(),
            commands: (0..agents)
                .map(|i| json_channel(ctx, &agent_command_topic(i), AGENT_COMMAND, &command_schema))
                .collect::<anyhow::Result<_>>()?,
            buf: RefCell::new(Vec::with_capacity(512)),
        })
    }

    fn write_all(&self, run: &RunData) -> anyhow::Result<()> {
        let traj = &run.trajectory;
        let (reference, metrics) = (&run.reference, &run.metrics);
        let scene = scene_indices(&traj.t);
        let mut next_scene = scene.iter().peekable();
        let (mut r, mut m, mut e) = (0, 0, 0);
        for k in 0..traj.len() {
            let tick = traj.ticks[k];
            // Rows of other files up to this tick first, so log times ascend.
            while r < reference.ticks.len() && reference.ticks[r] <= tick {
                self.navigator_pose(run, r);
                r += 1;
            }
            while m < metrics.ticks.len() && metrics.ticks[m] <= tick {
                self.metrics_row(run, m)?;
                m += 1;
            }
            while e < run.events.len() && run.events[e].tick <= tick {
                self.event(run, e)?;
                e += 1;
            }
            if next_scene.peek() == Some(&&k) {
                next_scene.next();
                self.scene(run, k);
                self.agents(run, k)?;
            }
        }
        for r in r..reference.ticks.len() {
            self.navigator_pose(run, r);
        }
        for m in m..metrics.ticks.len() {
            self.metrics_row(run, m)?;
        }
        for e in e..run.events.len() {
            self.event(run, e)?;
        }
        Ok(())
    }

    /// Serialises `message` as JSON and logs it on `channel` at time `t`.
    fn json<M: Serialize>(&self, channel: &RawChannel, t: f64, message: &M) -> anyhow::Result<()> {
        let mut buf = self.buf.borrow_mut();
        buf.clear();
        serde_json::to_writer(&mut *buf, message)?;
        channel.log_with_meta(&buf, PartialMetadata::with_log_time(nanos(t)));
        Ok(())
    }

    fn navigator_pose(&self, run: &RunData, r: usize) {
        let reference = &run.reference;
        let t = reference.t[r];
        let pose = scene::pose_in_frame(t, reference.x[r], reference.v[r]);
        self.navigator.log_with_time(&pose, nanos(t));
    }

    fn metrics_row(&self, run: &RunData, m: usize) -> anyhow::Result<()> {
        let metrics = &run.metrics;
        let message = MetricsMessage {
            tick: metrics.ticks[m],
            t: metrics.t[m],
            min_distance: metrics.min_distance[m],
            laplacian_rank: metrics.laplacian_rank[m],
            lambda2: metrics.lambda2[m],
            max_velocity_error: metrics.max_velocity_error[m],
            max_formation_error: metrics.max_formation_error[m],
            energy: metrics.energy[m],
        };
        self.json(&self.metrics, metrics.t[m], &message)
    }

    fn event(&self, run: &RunData, e: usize) -> anyhow::Result<()> {
        let event = &run.events[e];
        self.json(&self.events, event.t, &event.json)
    }

    fn agents(&self, run: &RunData, k: usize) -> anyhow::Result<()> {
        let traj = &run.trajectory;
        let t = traj.t[k];
        for i in 0..traj.agents {
            let pose = scene::pose_in_frame(t, traj.pos(k, i), traj.vel(k, i));
            self.poses[i].log_with_time(&pose, nanos(t));
            let message = Command::new(traj.ticks[k], t, i, traj.control(k, i));
            self.json(&self.commands[i], t, &message)?;
        }
        Ok(())
    }

    fn scene(&self, run: &RunData, k: usize) {
        let traj = &run.trajectory;
        let tick = traj.ticks[k];
        let start = k * traj.agents;
        let navigator = run
            .reference
            .ticks
            .binary_search(&tick)
            .ok()
            .map(|r| run.reference.x[r]);
        let update = scene::scene_update(&Moment {
            tick,
            t: traj.t[k],
            positions: &traj.x[start..start + traj.agents],
            navigator,
            body_radius: run.scenario.body_radius,
            sensing_radius: run.scenario.sensing_radius,
        });
        self.scene.log_with_time(&update, nanos(traj.t[k]));
    }
}

// ------------------------------------------------ this project's JSON messages

#[derive(Serialize)]
struct Xyz {
    x: f64,
    y: f64,
    z: f64,
}

/// One `swarm.AgentCommand` message.
#[derive(Serialize)]
pub(crate) struct Command {
    tick: u64,
    t: f64,
    agent: usize,
    u: Xyz,
    norm: f64,
}

impl Command {
    /// Agent `agent`'s command `u` of tick `tick` at time `t`.
    pub(crate) fn new(tick: u64, t: f64, agent: usize, u: [f64; 3]) -> Self {
        Self {
            tick,
            t,
            agent,
            u: Xyz {
                x: u[0],
                y: u[1],
                z: u[2],
            },
            norm: (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt(),
        }
    }
}

/// One `swarm.Metrics` message: a row of `metrics.csv` (in the file) or the world's
/// last recorded row (live). serde_json writes non-finite floats as null, as the
/// schema says.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct MetricsMessage {
    pub tick: u64,
    pub t: f64,
    pub min_distance: f64,
    pub laplacian_rank: u32,
    pub lambda2: f64,
    pub max_velocity_error: f64,
    pub max_formation_error: f64,
    pub energy: f64,
}

pub(crate) fn number(description: &str) -> Value {
    json!({ "type": "number", "description": description })
}

pub(crate) fn count(description: &str) -> Value {
    json!({ "type": "integer", "minimum": 0, "description": description })
}

pub(crate) fn nullable(description: &str) -> Value {
    json!({ "type": ["number", "null"], "description": format!("{description}; null if not finite") })
}

pub(crate) fn object(title: &str, description: &str, properties: Value) -> Value {
    let required: Vec<&String> = properties
        .as_object()
        .map_or(Vec::new(), |p| p.keys().collect());
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

/// JSON Schema of `swarm.AgentCommand`: one agent's control input `u_i` of one tick.
pub fn agent_command_schema() -> Value {
    let u = object(
        "swarm.Vector3",
        "Control input, an acceleration (m/s^2)",
        json!({ "x": number("x"), "y": number("y"), "z": number("z") }),
    );
    object(
        AGENT_COMMAND,
        "Control input u_i (eq. 10) that agent `agent` applied over tick `tick`",
        json!({
            "tick": count("Tick number"),
            "t": number("Time of the tick (s)"),
            "agent": count("Agent id"),
            "u": u,
            "norm": number("|u| (m/s^2)"),
        }),
    )
}

/// JSON Schema of `swarm.Metrics`: the world's metrics of one tick (the columns of `metrics.csv`).
pub fn metrics_schema() -> Value {
    object(
        METRICS,
        "Swarm metrics of one tick",
        json!({
            "tick": count("Tick number"),
            "t": number("Time of the tick (s)"),
            "min_distance": nullable("Smallest pairwise distance (m)"),
            "laplacian_rank": count("Rank of the weighted Laplacian (n - 1 iff connected)"),
            "lambda2": nullable("Algebraic connectivity (second smallest Laplacian eigenvalue)"),
            "max_velocity_error": nullable("max_i |v_i - v_r| (m/s)"),
            "max_formation_error": nullable("max_i |x_i - p_i* - x_r| (m)"),
            "energy": nullable("Energy E of eq. (19)"),
        }),
    )
}

/// JSON Schema of `swarm.Event`: one line of `events.jsonl`, as written.
pub fn event_schema() -> Value {
    let mut schema = object(
        EVENT,
        "A run event (contact, connectivity_lost, connectivity_regained, deadline_miss, ...)",
        json!({
            "kind": { "type": "string", "description": "Event kind" },
            "tick": count("Tick of the event"),
            "t": number("Time of the event (s)"),
        }),
    );
    schema["properties"]["i"] = count("First agent of a contact");
    schema["properties"]["j"] = count("Second agent of a contact");
    schema["properties"]["distance"] = number("Distance of a contact (m)");
    schema["additionalProperties"] = json!(true);
    schema
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_is_thinned_to_fifty_hertz() {
        let t: Vec<f64> = (0..=300).map(|k| k as f64 * 0.01).collect();
        let idx = scene_indices(&t);
        assert_eq!(idx.len(), 151);
        assert_eq!(*idx.last().unwrap(), 300);
        let slow: Vec<f64> = (0..10).map(|k| k as f64 * 0.05).collect();
        assert_eq!(scene_indices(&slow).len(), 10);
    }

    #[test]
    fn json_schemas_require_what_every_message_has() {
        let required = |s: &Value| -> Vec<String> {
            let mut keys: Vec<String> = s["required"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap().to_string())
                .collect();
            keys.sort();
            keys
        };
        let command = agent_command_schema();
        assert_eq!(command["title"], AGENT_COMMAND);
        assert_eq!(required(&command), ["agent", "norm", "t", "tick", "u"]);
        assert_eq!(required(&command["properties"]["u"]), ["x", "y", "z"]);
        assert_eq!(required(&metrics_schema()).len(), 8);
        // A contact's pair and distance are optional: other events lack them.
        let event = event_schema();
        assert_eq!(required(&event), ["kind", "t", "tick"]);
        assert!(event["properties"]["distance"].is_object());
    }

    #[test]
    fn checked_file_keeps_its_first_error() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("f");
        std::fs::write(&path, b"x").unwrap();
        // A read-only handle: the first write fails, and so does everything after it.
        let mut checked = Checked::new(File::open(&path).unwrap());
        assert!(checked.write(b"abc").is_err());
        assert!(checked.seek(SeekFrom::Start(0)).is_err());
        assert!(checked.flush().is_err());
        assert!(checked.finish().is_err());

        let mut ok = Checked::new(File::create(&path).unwrap());
        ok.write_all(b"abc").unwrap();
        ok.finish().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"abc");
    }
}
