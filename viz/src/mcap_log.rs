//! `run.mcap`: the run as a Foxglove-compatible log.
//!
//! Owns [`write_mcap`], the topic names and the JSON message layout. Messages
//! are JSON (`message_encoding = "json"`) with JSON Schemas from
//! [`crate::foxglove`]; `log_time = publish_time = t` in nanoseconds. Topics:
//!
//! | topic | schema | rate |
//! | --- | --- | --- |
//! | `/swarm/scene` | `foxglove.SceneUpdate` | every recorded tick, thinned to at most [`SCENE_MAX_HZ`] |
//! | `/agents/<id>/pose` | `foxglove.PoseInFrame` | every recorded tick |
//! | `/agents/<id>/command` | `swarm.AgentCommand` | every recorded tick |
//! | `/navigator/pose` | `foxglove.PoseInFrame` | every reference row |
//! | `/metrics` | `swarm.Metrics` | every metrics row |
//! | `/events` | `swarm.Event` | every event |
//!
//! Chunks are zstd-compressed, so the full-rate pose and command topics stay
//! small. The scenario text is stored as the metadata record `scenario`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use serde_json::{json, Value};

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
    std::fs::rename(&tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

/// Recorded tick indices that get a scene update: at most [`SCENE_MAX_HZ`],
/// first and last included.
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
            }
            self.agents(run, k)?;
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

    fn write(writer: &mut Writer<BufWriter<File>>, channel: &mut Channel, t: f64, message: &Value) -> anyhow::Result<()> {
        let data = serde_json::to_vec(message)?;
        let time = nanos(t);
        writer.write_to_known_channel(
            &MessageHeader {
                channel_id: channel.id,
                sequence: channel.sequence,
                log_time: time,
                publish_time: time,
            },
            &data,
        )?;
        channel.sequence = channel.sequence.wrapping_add(1);
        Ok(())
    }

    fn navigator_pose(&mut self, run: &RunData, r: usize) -> anyhow::Result<()> {
        let reference = &run.reference;
        let t = reference.t[r];
        let message = pose_in_frame(t, reference.x[r], reference.v[r]);
        Self::write(&mut self.writer, &mut self.navigator, t, &message)
    }

    fn metrics_row(&mut self, run: &RunData, m: usize) -> anyhow::Result<()> {
        let metrics = &run.metrics;
        let t = metrics.t[m];
        // serde_json writes non-finite floats as null, as the schema says.
        let message = json!({
            "tick": metrics.ticks[m],
            "t": t,
            "min_distance": metrics.min_distance[m],
            "laplacian_rank": metrics.laplacian_rank[m],
            "lambda2": metrics.lambda2[m],
            "max_velocity_error": metrics.max_velocity_error[m],
            "max_formation_error": metrics.max_formation_error[m],
            "energy": metrics.energy[m],
        });
        Self::write(&mut self.writer, &mut self.metrics, t, &message)
    }

    fn event(&mut self, run: &RunData, e: usize) -> anyhow::Result<()> {
        let event = &run.events[e];
        let message = Value::Object(event.json.clone());
        Self::write(&mut self.writer, &mut self.events, event.t, &message)
    }

    fn agents(&mut self, run: &RunData, k: usize) -> anyhow::Result<()> {
        let traj = &run.trajectory;
        let t = traj.t[k];
        for i in 0..traj.agents {
            let message = pose_in_frame(t, traj.pos(k, i), traj.vel(k, i));
            Self::write(&mut self.writer, &mut self.poses[i], t, &message)?;
            let u = traj.control(k, i);
            let message = json!({
                "tick": traj.ticks[k],
                "t": t,
                "agent": i,
                "u": vec3(u),
                "norm": (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt(),
            });
            Self::write(&mut self.writer, &mut self.commands[i], t, &message)?;
        }
        Ok(())
    }

    fn scene(&mut self, run: &RunData, k: usize) -> anyhow::Result<()> {
        let traj = &run.trajectory;
        let sc = &run.scenario;
        let (n, t) = (traj.agents, traj.t[k]);
        let diameter = 2.0 * sc.body_radius;
        let positions: Vec<[f64; 3]> = (0..n).map(|i| traj.pos(k, i)).collect();
        // The scene is for the eye: millimetres keep it small; the pose topics stay exact.
        let mm = |p: [f64; 3]| p.map(|c| (c * 1000.0).round() / 1000.0);

        let mut in_contact = vec![false; n];
        let mut links = Vec::new();
        for i in 0..n {
            for j in (i + 1)..n {
                let d = dist(positions[i], positions[j]);
                if d <= sc.contact_distance() {
                    in_contact[i] = true;
                    in_contact[j] = true;
                }
                if d < sc.sensing_radius {
                    links.push(point(mm(positions[i])));
                    links.push(point(mm(positions[j])));
                }
            }
        }
        let spheres: Vec<Value> = positions
            .iter()
            .enumerate()
            .map(|(i, &p)| {
                let c = if in_contact[i] { [0.84, 0.15, 0.16, 1.0] } else { agent_rgba(i) };
                json!({ "pose": pose(mm(p), IDENTITY), "size": vec3([diameter; 3]), "color": rgba(c) })
            })
            .collect();
        let texts: Vec<Value> = positions
            .iter()
            .enumerate()
            .map(|(i, &p)| {
                let above = mm([p[0], p[1], p[2] + sc.body_radius + 1.0]);
                json!({
                    "pose": pose(above, IDENTITY),
                    "billboard": true,
                    "font_size": 14.0,
                    "scale_invariant": true,
                    "color": rgba([0.1, 0.1, 0.1, 1.0]),
                    "text": i.to_string(),
                })
            })
            .collect();
        let lines = if links.is_empty() {
            Vec::new()
        } else {
            vec![json!({
                "type": 2,
                "pose": pose([0.0; 3], IDENTITY),
                "thickness": 2.0,
                "scale_invariant": true,
                "points": links,
                "color": rgba([0.55, 0.55, 0.55, 0.9]),
                "colors": [],
                "indices": [],
            })]
        };
        let mut entities = vec![entity(t, "agents", traj.ticks[k], spheres, lines, texts)];
        if let Ok(r) = run.reference.ticks.binary_search(&traj.ticks[k]) {
            let navigator = json!({
                "pose": pose(mm(run.reference.x[r]), IDENTITY),
                "size": vec3([sc.body_radius; 3]),
                "color": rgba([0.0, 0.0, 0.0, 0.85]),
            });
            entities.push(entity(t, "navigator", traj.ticks[k], vec![navigator], Vec::new(), Vec::new()));
        }
        let message = json!({ "deletions": [], "entities": entities });
        Self::write(&mut self.writer, &mut self.scene, t, &message)
    }
}

const IDENTITY: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

/// `t` (s) in nanoseconds; negative times clamp to 0.
fn nanos(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

fn timestamp(t: f64) -> Value {
    let ns = nanos(t);
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

fn vec3(v: [f64; 3]) -> Value {
    json!({ "x": v[0], "y": v[1], "z": v[2] })
}

fn point(v: [f64; 3]) -> Value {
    vec3(v)
}

fn rgba(c: [f64; 4]) -> Value {
    json!({ "r": c[0], "g": c[1], "b": c[2], "a": c[3] })
}

fn pose(p: [f64; 3], q: [f64; 4]) -> Value {
    json!({
        "position": vec3(p),
        "orientation": { "x": q[0], "y": q[1], "z": q[2], "w": q[3] },
    })
}

fn pose_in_frame(t: f64, p: [f64; 3], v: [f64; 3]) -> Value {
    json!({ "timestamp": timestamp(t), "frame_id": FRAME, "pose": pose(p, heading(v)) })
}

fn entity(t: f64, id: &str, tick: u64, spheres: Vec<Value>, lines: Vec<Value>, texts: Vec<Value>) -> Value {
    json!({
        "timestamp": timestamp(t),
        "frame_id": FRAME,
        "id": id,
        "lifetime": { "sec": 0, "nsec": 0 },
        "frame_locked": false,
        "metadata": [{ "key": "tick", "value": tick.to_string() }],
        "arrows": [],
        "cubes": [],
        "spheres": spheres,
        "cylinders": [],
        "lines": lines,
        "triangles": [],
        "texts": texts,
        "models": [],
    })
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
fn agent_rgba(i: usize) -> [f64; 4] {
    let c = crate::plot::agent_color(i);
    let unit = |v: u8| (f64::from(v) / 255.0 * 1000.0).round() / 1000.0;
    [unit(c.0), unit(c.1), unit(c.2), 1.0]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
        // v' = q v q*, via t = 2 q_vec x v; v' = v + w t + q_vec x t
        let (x, y, z, w) = (q[0], q[1], q[2], q[3]);
        let t = [2.0 * (y * v[2] - z * v[1]), 2.0 * (z * v[0] - x * v[2]), 2.0 * (x * v[1] - y * v[0])];
        [
            v[0] + w * t[0] + (y * t[2] - z * t[1]),
            v[1] + w * t[1] + (z * t[0] - x * t[2]),
            v[2] + w * t[2] + (x * t[1] - y * t[0]),
        ]
    }

    #[test]
    fn heading_turns_x_onto_the_velocity() {
        for v in [[1.0_f64, 0.0, 0.0], [0.0, 2.0, 0.0], [-1.0, -1.0, 0.5], [0.3, -0.2, -2.0]] {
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
