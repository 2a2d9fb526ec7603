//! `run.mcap`: the run as a Foxglove-compatible log.
//!
//! Owns [`write_mcap`], the topic names and the JSON message layout. Messages
//! are JSON (`message_encoding = "json"`) with JSON Schemas from
//! [`crate::foxglove`]; `log_time = publish_time = t` in nanoseconds. Topics:
//!
//! | topic | schema | rate |
//! | --- | --- | --- |
//! | `/swarm/scene` | `foxglove.SceneUpdate` | every recorded tick, thinned to at most [`SCENE_MAX_HZ`] |
//! | `/agents/<id>/pose` | `foxglove.PoseInFrame` | the scene's ticks |
//! | `/agents/<id>/command` | `swarm.AgentCommand` | the scene's ticks |
//! | `/navigator/pose` | `foxglove.PoseInFrame` | every reference row |
//! | `/metrics` | `swarm.Metrics` | every metrics row |
//! | `/events` | `swarm.Event` | every event |
//!
//! The per-agent topics share the scene's ticks, so a log of many agents
//! stays small and every scene frame has matching poses; navigator and
//! metrics keep every recorded row. Agent and navigator poses point +x along
//! the velocity. Chunks are zstd-compressed. The scenario text is stored as
//! the metadata record `scenario`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use serde::Serialize;
use serde_json::Value;

use crate::foxglove;
use crate::run::{read_run, RunData};

/// File name of the log inside the run folder.
pub const MCAP_FILE: &str = "run.mcap";
/// Scene updates are thinned to at most this rate (Hz).
pub const SCENE_MAX_HZ: f64 = 50.0;
/// Frame of every pose and scene entity.
pub const FRAME: &str = "world";

/// Topic of the 3-D scene.
pub const SCENE_TOPIC: &str = "/swarm/scene";
/// Topic of the navigator's pose.
pub const NAVIGATOR_TOPIC: &str = "/navigator/pose";
/// Topic of the metrics.
pub const METRICS_TOPIC: &str = "/metrics";
/// Topic of the events.
pub const EVENTS_TOPIC: &str = "/events";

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
    let context = || format!("writing {}", path.display());
    let file = File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let writer = WriteOptions::new()
        .compression(Some(Compression::Zstd))
        .profile("")
        .create(BufWriter::new(file))
        .with_context(context)?;
    let mut log = Log::new(writer, run).with_context(context)?;
    log.write_all(run).with_context(context)?;
    log.writer.finish().with_context(context)?;
    drop(log);
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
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

struct Channel {
    id: u16,
    sequence: u32,
}

struct Log {
    writer: Writer<BufWriter<File>>,
    buf: Vec<u8>,
    scene: Channel,
    navigator: Channel,
    metrics: Channel,
    events: Channel,
    poses: Vec<Channel>,
    commands: Vec<Channel>,
}

impl Log {
    fn new(mut writer: Writer<BufWriter<File>>, run: &RunData) -> anyhow::Result<Self> {
        let mut schema = |name: &str, schema: Value| -> anyhow::Result<u16> {
            let text = serde_json::to_vec(&schema)?;
            Ok(writer.add_schema(name, "jsonschema", &text)?)
        };
        let scene_schema = schema(foxglove::SCENE_UPDATE, foxglove::scene_update_schema())?;
        let pose_schema = schema(foxglove::POSE_IN_FRAME, foxglove::pose_in_frame_schema())?;
        let command_schema = schema(foxglove::AGENT_COMMAND, foxglove::agent_command_schema())?;
        let metrics_schema = schema(foxglove::METRICS, foxglove::metrics_schema())?;
        let event_schema = schema(foxglove::EVENT, foxglove::event_schema())?;

        let none = BTreeMap::new();
        let mut channel = |schema: u16, topic: &str| -> anyhow::Result<Channel> {
            Ok(Channel {
                id: writer.add_channel(schema, topic, "json", &none)?,
                sequence: 0,
            })
        };
        let scene = channel(scene_schema, SCENE_TOPIC)?;
        let navigator = channel(pose_schema, NAVIGATOR_TOPIC)?;
        let metrics = channel(metrics_schema, METRICS_TOPIC)?;
        let events = channel(event_schema, EVENTS_TOPIC)?;
        let n = run.agents();
        let poses = (0..n)
            .map(|i| channel(pose_schema, &agent_pose_topic(i)))
            .collect::<anyhow::Result<Vec<_>>>()?;
        let commands = (0..n)
            .map(|i| channel(command_schema, &agent_command_topic(i)))
            .collect::<anyhow::Result<Vec<_>>>()?;

        let sc = &run.scenario;
        writer.write_metadata(&Metadata {
            name: "scenario".into(),
            metadata: BTreeMap::from([
                ("scenario.toml".to_string(), sc.text.clone()),
                ("agents".to_string(), n.to_string()),
                ("dimensions".to_string(), sc.dimensions.to_string()),
                ("body_radius".to_string(), sc.body_radius.to_string()),
                ("sensing_radius".to_string(), sc.sensing_radius.to_string()),
            ]),
        })?;
        Ok(Self {
            writer,
            buf: Vec::with_capacity(4096),
            scene,
            navigator,
            metrics,
            events,
            poses,
            commands,
        })
    }

    fn write_all(&mut self, run: &RunData) -> anyhow::Result<()> {
        let traj = &run.trajectory;
        let (reference, metrics) = (&run.reference, &run.metrics);
        let scene = scene_indices(&traj.t);
        let mut next_scene = scene.iter().peekable();
        let (mut r, mut m, mut e) = (0, 0, 0);
        for k in 0..traj.len() {
            let tick = traj.ticks[k];
            // Rows of other files up to this tick first, so log times ascend.
            while r < reference.ticks.len() && reference.ticks[r] <= tick {
                self.navigator_pose(run, r)?;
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
                self.scene(run, k)?;
                self.agents(run, k)?;
            }
        }
        for r in r..reference.ticks.len() {
            self.navigator_pose(run, r)?;
        }
        for m in m..metrics.ticks.len() {
            self.metrics_row(run, m)?;
        }
        for e in e..run.events.len() {
            self.event(run, e)?;
        }
        Ok(())
    }

    /// Serialises `message` into the reused buffer and writes it at time `t`.
    fn write<M: Serialize>(&mut self, which: Which, t: f64, message: &M) -> anyhow::Result<()> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, message)?;
        let channel = match which {
            Which::Scene => &mut self.scene,
            Which::Navigator => &mut self.navigator,
            Which::Metrics => &mut self.metrics,
            Which::Events => &mut self.events,
            Which::Pose(i) => &mut self.poses[i],
            Which::Command(i) => &mut self.commands[i],
        };
        let time = nanos(t);
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id: channel.id,
                sequence: channel.sequence,
                log_time: time,
                publish_time: time,
            },
            &self.buf,
        )?;
        channel.sequence = channel.sequence.wrapping_add(1);
        Ok(())
    }

    fn navigator_pose(&mut self, run: &RunData, r: usize) -> anyhow::Result<()> {
        let reference = &run.reference;
        let t = reference.t[r];
        let message = PoseInFrame::new(t, reference.x[r], heading(reference.v[r]));
        self.write(Which::Navigator, t, &message)
    }

    fn metrics_row(&mut self, run: &RunData, m: usize) -> anyhow::Result<()> {
        let metrics = &run.metrics;
        // serde_json writes non-finite floats as null, as the schema says.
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
        self.write(Which::Metrics, metrics.t[m], &message)
    }

    fn event(&mut self, run: &RunData, e: usize) -> anyhow::Result<()> {
        let event = &run.events[e];
        self.write(Which::Events, event.t, &event.json)
    }

    fn agents(&mut self, run: &RunData, k: usize) -> anyhow::Result<()> {
        let traj = &run.trajectory;
        let t = traj.t[k];
        for i in 0..traj.agents {
            let message = PoseInFrame::new(t, traj.pos(k, i), heading(traj.vel(k, i)));
            self.write(Which::Pose(i), t, &message)?;
            let u = traj.control(k, i);
            let message = Command {
                tick: traj.ticks[k],
                t,
                agent: i,
                u: u.into(),
                norm: (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt(),
            };
            self.write(Which::Command(i), t, &message)?;
        }
        Ok(())
    }

    fn scene(&mut self, run: &RunData, k: usize) -> anyhow::Result<()> {
        let traj = &run.trajectory;
        let sc = &run.scenario;
        let (n, t, tick) = (traj.agents, traj.t[k], traj.ticks[k]);
        let diameter = 2.0 * sc.body_radius;
        // The scene is for the eye: millimetres keep it small; the pose topics stay exact.
        let mm = |p: [f64; 3]| p.map(|c| (c * 1000.0).round() / 1000.0);
        let positions: Vec<[f64; 3]> = (0..n).map(|i| mm(traj.pos(k, i))).collect();

        let mut in_contact = vec![false; n];
        let mut links = Vec::new();
        for i in 0..n {
            for j in (i + 1)..n {
                let d = dist(traj.pos(k, i), traj.pos(k, j));
                if d <= sc.contact_distance() {
                    in_contact[i] = true;
                    in_contact[j] = true;
                }
                if d < sc.sensing_radius {
                    links.push(positions[i].into());
                    links.push(positions[j].into());
                }
            }
        }
        let spheres = positions
            .iter()
            .enumerate()
            .map(|(i, &p)| Sphere {
                pose: Pose::at(p),
                size: [diameter; 3].into(),
                color: if in_contact[i] {
                    CONTACT
                } else {
                    agent_rgba(i)
                },
            })
            .collect();
        let texts = positions
            .iter()
            .enumerate()
            .map(|(i, &p)| Text {
                pose: Pose::at(mm([p[0], p[1], p[2] + sc.body_radius + 1.0])),
                billboard: true,
                font_size: 14.0,
                scale_invariant: true,
                color: Color::rgba(0.1, 0.1, 0.1, 1.0),
                text: i.to_string(),
            })
            .collect();
        let lines = if links.is_empty() {
            Vec::new()
        } else {
            vec![Line {
                kind: LINE_LIST,
                pose: Pose::at([0.0; 3]),
                thickness: 2.0,
                scale_invariant: true,
                points: links,
                color: Color::rgba(0.55, 0.55, 0.55, 0.9),
                colors: [],
                indices: [],
            }]
        };
        let mut entities = vec![Entity::new(t, "agents", tick, spheres, lines, texts)];
        if let Ok(r) = run.reference.ticks.binary_search(&tick) {
            let navigator = Sphere {
                pose: Pose::at(mm(run.reference.x[r])),
                size: [sc.body_radius; 3].into(),
                color: Color::rgba(0.0, 0.0, 0.0, 0.85),
            };
            entities.push(Entity::new(
                t,
                "navigator",
                tick,
                vec![navigator],
                Vec::new(),
                Vec::new(),
            ));
        }
        self.write(
            Which::Scene,
            t,
            &SceneUpdate {
                deletions: [],
                entities,
            },
        )
    }
}

/// Which channel a message goes to.
#[derive(Clone, Copy)]
enum Which {
    Scene,
    Navigator,
    Metrics,
    Events,
    Pose(usize),
    Command(usize),
}

// ------------------------------------------------------------ message types
// Field names and nesting follow the schemas in `crate::foxglove`.

const IDENTITY: [f64; 4] = [0.0, 0.0, 0.0, 1.0];
const LINE_LIST: u8 = 2;
const CONTACT: Color = Color::rgba(0.84, 0.15, 0.16, 1.0);

/// `t` (s) in nanoseconds; negative times clamp to 0.
fn nanos(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

#[derive(Serialize)]
struct Time {
    sec: u64,
    nsec: u64,
}

impl Time {
    fn at(t: f64) -> Self {
        let ns = nanos(t);
        Self {
            sec: ns / 1_000_000_000,
            nsec: ns % 1_000_000_000,
        }
    }
}

#[derive(Serialize)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

impl From<[f64; 3]> for Vector3 {
    fn from(v: [f64; 3]) -> Self {
        Self {
            x: v[0],
            y: v[1],
            z: v[2],
        }
    }
}

#[derive(Serialize)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Serialize)]
struct Pose {
    position: Vector3,
    orientation: Quaternion,
}

impl Pose {
    fn new(p: [f64; 3], q: [f64; 4]) -> Self {
        Self {
            position: p.into(),
            orientation: Quaternion {
                x: q[0],
                y: q[1],
                z: q[2],
                w: q[3],
            },
        }
    }

    fn at(p: [f64; 3]) -> Self {
        Self::new(p, IDENTITY)
    }
}

#[derive(Serialize)]
struct PoseInFrame {
    timestamp: Time,
    frame_id: &'static str,
    pose: Pose,
}

impl PoseInFrame {
    fn new(t: f64, p: [f64; 3], q: [f64; 4]) -> Self {
        Self {
            timestamp: Time::at(t),
            frame_id: FRAME,
            pose: Pose::new(p, q),
        }
    }
}

#[derive(Serialize, Clone, Copy)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

impl Color {
    const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Self {
        Self { r, g, b, a }
    }
}

#[derive(Serialize)]
struct Sphere {
    pose: Pose,
    size: Vector3,
    color: Color,
}

#[derive(Serialize)]
struct Line {
    #[serde(rename = "type")]
    kind: u8,
    pose: Pose,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<Vector3>,
    color: Color,
    colors: [Color; 0],
    indices: [u32; 0],
}

#[derive(Serialize)]
struct Text {
    pose: Pose,
    billboard: bool,
    font_size: f64,
    scale_invariant: bool,
    color: Color,
    text: String,
}

#[derive(Serialize)]
struct KeyValue {
    key: &'static str,
    value: String,
}

#[derive(Serialize)]
struct Duration {
    sec: i64,
    nsec: u32,
}

/// Serialises as `[]`: a primitive list the scene never uses.
type Unused = [(); 0];

#[derive(Serialize)]
struct Entity {
    timestamp: Time,
    frame_id: &'static str,
    id: &'static str,
    lifetime: Duration,
    frame_locked: bool,
    metadata: Vec<KeyValue>,
    arrows: Unused,
    cubes: Unused,
    spheres: Vec<Sphere>,
    cylinders: Unused,
    lines: Vec<Line>,
    triangles: Unused,
    texts: Vec<Text>,
    models: Unused,
}

impl Entity {
    fn new(
        t: f64,
        id: &'static str,
        tick: u64,
        spheres: Vec<Sphere>,
        lines: Vec<Line>,
        texts: Vec<Text>,
    ) -> Self {
        Self {
            timestamp: Time::at(t),
            frame_id: FRAME,
            id,
            // Zero: the entity stays until the next update replaces it.
            lifetime: Duration { sec: 0, nsec: 0 },
            frame_locked: false,
            metadata: vec![KeyValue {
                key: "tick",
                value: tick.to_string(),
            }],
            arrows: [],
            cubes: [],
            spheres,
            cylinders: [],
            lines,
            triangles: [],
            texts,
            models: [],
        }
    }
}

#[derive(Serialize)]
struct SceneUpdate {
    deletions: Unused,
    entities: Vec<Entity>,
}

#[derive(Serialize)]
struct Command {
    tick: u64,
    t: f64,
    agent: usize,
    u: Vector3,
    norm: f64,
}

#[derive(Serialize)]
struct MetricsMessage {
    tick: u64,
    t: f64,
    min_distance: f64,
    laplacian_rank: u32,
    lambda2: f64,
    max_velocity_error: f64,
    max_formation_error: f64,
    energy: f64,
}

fn dist(p: [f64; 3], q: [f64; 3]) -> f64 {
    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
}

/// Quaternion `[x, y, z, w]` turning +x onto the direction of `v` (yaw about
/// z, then pitch); identity when `v` is about zero.
pub(crate) fn heading(v: [f64; 3]) -> [f64; 4] {
    let horizontal = v[0].hypot(v[1]);
    if horizontal.hypot(v[2]) < 1e-12 {
        return IDENTITY;
    }
    let yaw = v[1].atan2(v[0]);
    let pitch = -v[2].atan2(horizontal);
    let (sz, cz) = (yaw / 2.0).sin_cos();
    let (sy, cy) = (pitch / 2.0).sin_cos();
    // q = q_z(yaw) * q_y(pitch)
    [-sz * sy, cz * sy, sz * cy, cz * cy]
}

/// The figure palette as 0..1 RGBA, so the log and the figures agree.
fn agent_rgba(i: usize) -> Color {
    let c = crate::plot::agent_color(i);
    let unit = |v: u8| (f64::from(v) / 255.0 * 1000.0).round() / 1000.0;
    Color::rgba(unit(c.0), unit(c.1), unit(c.2), 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
        // v' = q v q*, via t = 2 q_vec x v; v' = v + w t + q_vec x t
        let (x, y, z, w) = (q[0], q[1], q[2], q[3]);
        let t = [
            2.0 * (y * v[2] - z * v[1]),
            2.0 * (z * v[0] - x * v[2]),
            2.0 * (x * v[1] - y * v[0]),
        ];
        [
            v[0] + w * t[0] + (y * t[2] - z * t[1]),
            v[1] + w * t[1] + (z * t[0] - x * t[2]),
            v[2] + w * t[2] + (x * t[1] - y * t[0]),
        ]
    }

    #[test]
    fn heading_turns_x_onto_the_velocity() {
        for v in [
            [1.0_f64, 0.0, 0.0],
            [0.0, 2.0, 0.0],
            [-1.0, -1.0, 0.5],
            [0.3, -0.2, -2.0],
        ] {
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            let r = rotate(heading(v), [1.0, 0.0, 0.0]);
            for a in 0..3 {
                assert!((r[a] - v[a] / n).abs() < 1e-12, "{v:?} -> {r:?}");
            }
        }
        assert_eq!(heading([0.0; 3]), IDENTITY);
    }

    #[test]
    fn scene_is_thinned_to_fifty_hertz() {
        let t: Vec<f64> = (0..=300).map(|k| k as f64 * 0.01).collect();
        let idx = scene_indices(&t);
        assert_eq!(idx.len(), 151);
        assert_eq!(*idx.last().unwrap(), 300);
        let slow: Vec<f64> = (0..10).map(|k| k as f64 * 0.05).collect();
        assert_eq!(scene_indices(&slow).len(), 10);
    }
}
