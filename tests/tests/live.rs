//! The live view of real runs (`swarm run --foxglove`) through the real binaries: a
//! realtime run serves the Foxglove WebSocket protocol to a real client while it goes
//! on (scene, poses, metrics, each exactly the run folder's row of the tick it
//! carries); a lockstep run with a connected client, and its viewer frozen for a while,
//! stays byte-identical to `swarm sim`: the world never waits for a viewer; and a
//! viewer that cannot serve leaves the run alone.

use foxglove::messages::{PoseInFrame, SceneUpdate};
use nix::sys::signal::Signal;
use prost::Message as _;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tests::{
    arg, assert_clean, cmd, json, read, run_id, sim_folder, tmp, wait_until, Proc, WATCHDOG,
};

/// The viewer's log of the run in `dir` (its stderr goes there too).
fn viewer_log(dir: &Path) -> String {
    read(&dir.join("logs/viewer.log"))
}
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::{Message, WebSocket};

const SUBPROTOCOL: &str = "foxglove.sdk.v1";
const AGENTS: usize = 6;

/// A port nobody listens on right now.
fn free_port() -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").expect("binding a free port");
    l.local_addr().unwrap().port()
}

/// One binary message of the Foxglove protocol: message data of a subscription.
struct Data {
    subscription: u32,
    log_time: u64,
    payload: Vec<u8>,
}

/// A Foxglove WebSocket client (`foxglove.sdk.v1`).
struct Client {
    ws: WebSocket<TcpStream>,
    /// Advertised channels by topic.
    channels: BTreeMap<String, Value>,
}

impl Client {
    /// Connect to `addr`, retrying until the server listens (up to `limit`).
    fn connect(addr: SocketAddr, limit: Duration) -> Self {
        let start = Instant::now();
        let stream = loop {
            match TcpStream::connect_timeout(&addr, Duration::from_secs(2)) {
                Ok(s) => break s,
                Err(e) if start.elapsed() < limit => {
                    let _ = e;
                    std::thread::sleep(Duration::from_millis(50));
                }
                Err(e) => panic!("nothing serves {addr} after {limit:?}: {e}"),
            }
        };
        stream
            .set_read_timeout(Some(Duration::from_secs(10)))
            .unwrap();
        let mut request = format!("ws://{addr}/").into_client_request().unwrap();
        request.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            HeaderValue::from_static(SUBPROTOCOL),
        );
        let (ws, response) = tungstenite::client(request, stream).expect("WebSocket handshake");
        assert_eq!(response.headers()["Sec-WebSocket-Protocol"], SUBPROTOCOL);
        Self {
            ws,
            channels: BTreeMap::new(),
        }
    }

    /// The next message data, keeping advertisements; `None` once the server is gone.
    fn next(&mut self) -> Option<Option<Data>> {
        let message = self.ws.read().ok()?;
        Some(match message {
            Message::Text(text) => {
                let value: Value = serde_json::from_str(&text).expect("JSON text messages");
                if value["op"] == "advertise" {
                    for ch in value["channels"].as_array().unwrap() {
                        let topic = ch["topic"].as_str().unwrap().to_string();
                        self.channels.insert(topic, ch.clone());
                    }
                }
                None
            }
            // Opcode 1, message data: subscription id (u32 LE), log time (u64 LE), payload.
            Message::Binary(b) if b.first() == Some(&1) && b.len() >= 13 => Some(Data {
                subscription: u32::from_le_bytes(b[1..5].try_into().unwrap()),
                log_time: u64::from_le_bytes(b[5..13].try_into().unwrap()),
                payload: b[13..].to_vec(),
            }),
            _ => None,
        })
    }

    /// Read until every topic of `topics` is advertised.
    fn wait_for(&mut self, topics: &[&str]) {
        let start = Instant::now();
        while !topics.iter().all(|t| self.channels.contains_key(*t)) {
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "advertised: {:?}",
                self.channels.keys()
            );
            assert!(self.next().is_some(), "the server went away");
        }
    }

    fn subscribe(&mut self, subscriptions: &[(u32, &str)]) {
        let list: Vec<Value> = subscriptions
            .iter()
            .map(|(id, topic)| json!({ "id": id, "channelId": self.channels[*topic]["id"] }))
            .collect();
        let text = json!({ "op": "subscribe", "subscriptions": list }).to_string();
        self.ws.send(Message::Text(text.into())).unwrap();
    }
}

/// `swarm run paper-triangle --foxglove ADDR`, as a user starts it.
struct Running {
    swarm: Proc,
    dir: PathBuf,
}

/// Start `paper-triangle` for `duration` s in `mode` into `dir` with its viewer on `addr`.
fn start(dir: &Path, id: &str, mode: &str, duration: &str, addr: SocketAddr) -> Running {
    let (out, addr) = (arg(dir), addr.to_string());
    let args = [
        "run",
        "paper-triangle",
        "--mode",
        mode,
        "--duration",
        duration,
        "--foxglove",
        &addr,
        "--out",
        &out,
        "--run-id",
        id,
        "--no-plots",
    ];
    Running {
        swarm: Proc::spawn(cmd("swarm", &args)),
        dir: dir.to_path_buf(),
    }
}

impl Running {
    /// The viewer's pid, once the launcher has written `processes.json`.
    fn viewer_pid(&self) -> i32 {
        let path = self.dir.join("processes.json");
        let mut pid = None;
        let found = wait_until(Duration::from_secs(60), || {
            pid = std::fs::read_to_string(&path)
                .ok()
                .and_then(|t| serde_json::from_str::<Value>(&t).ok())
                .and_then(|v| {
                    v.as_array()?
                        .iter()
                        .find(|p| p["role"] == "viewer")
                        .and_then(|p| p["pid"].as_i64())
                });
            pid.is_some()
        });
        assert!(found, "no viewer in {}", path.display());
        pid.unwrap() as i32
    }

    /// Wait for the launcher: the run must end with code 0.
    fn finish(self) -> tests::Output {
        let o = self.swarm.wait(WATCHDOG);
        o.ok();
        o
    }
}

/// The fields of a CSV file's rows, keyed by `key` of the fields.
fn rows<K: Ord>(path: &Path, key: impl Fn(&[f64]) -> K) -> BTreeMap<K, Vec<f64>> {
    let text = read(path);
    assert!(text.ends_with('\n'), "{} is torn", path.display());
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (key(&f), f)
        })
        .collect()
}

/// The tick of a log time (ns of t = tick dt).
fn tick_of(log_time: u64, dt: f64) -> u64 {
    (log_time as f64 / 1e9 / dt).round() as u64
}

/// The number `key` of a JSON object's text, parsed exactly (serde_json's default
/// parser may be one unit in the last place off).
fn number(json: &[u8], key: &str) -> f64 {
    let text = std::str::from_utf8(json).unwrap();
    let at = text
        .find(&format!("\"{key}\":"))
        .unwrap_or_else(|| panic!("{key} in {text}"));
    let rest = &text[at + key.len() + 3..];
    rest[..rest.find([',', '}']).unwrap()].parse().unwrap()
}

fn xyz(p: &foxglove::messages::Vector3) -> [f64; 3] {
    [p.x, p.y, p.z]
}

#[test]
fn a_realtime_run_serves_live_frames_equal_to_its_rows() {
    let d = tmp();
    let dir = d.path().join("run");
    let id = run_id("live");
    let addr: SocketAddr = format!("127.0.0.1:{}", free_port()).parse().unwrap();
    // 100 Hz for 8 s.
    let run = start(&dir, &id, "realtime", "8", addr);

    let mut client = Client::connect(addr, Duration::from_secs(60));
    let topics = [
        "/swarm/scene",
        "/agents/2/pose",
        "/navigator/pose",
        "/metrics",
        "/events",
        "/swarm/status",
    ];
    client.wait_for(&topics);
    for (topic, schema, encoding) in [
        ("/swarm/scene", "foxglove.SceneUpdate", "protobuf"),
        ("/agents/2/pose", "foxglove.PoseInFrame", "protobuf"),
        ("/metrics", "swarm.Metrics", "json"),
        ("/swarm/status", "swarm.Status", "json"),
    ] {
        assert_eq!(client.channels[topic]["schemaName"], schema, "{topic}");
        assert_eq!(client.channels[topic]["encoding"], encoding, "{topic}");
    }
    assert!(client.channels.contains_key("/agents/5/command"));
    client.subscribe(&[
        (1, "/swarm/scene"),
        (2, "/agents/2/pose"),
        (3, "/metrics"),
        (4, "/swarm/status"),
    ]);
    let (mut scenes, mut poses, mut metrics, mut status) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let start = Instant::now();
    let window = Duration::from_secs(3);
    while start.elapsed() < window {
        let Some(next) = client.next() else { break };
        let Some(m) = next else { continue };
        let json = || serde_json::from_slice::<Value>(&m.payload).unwrap();
        match m.subscription {
            1 => scenes.push((m.log_time, SceneUpdate::decode(&m.payload[..]).unwrap())),
            2 => poses.push((m.log_time, PoseInFrame::decode(&m.payload[..]).unwrap())),
            3 => metrics.push((m.log_time, json(), m.payload.clone())),
            4 => status.push((m.log_time, json())),
            other => panic!("unknown subscription {other}"),
        }
    }
    let listened = start.elapsed().as_secs_f64();
    let progress_during = std::fs::read_to_string(dir.join("trajectory.csv"))
        .map(|t| t.lines().count())
        .unwrap_or(0);
    drop(client);
    let o = run.finish();
    assert!(
        o.stderr.contains(&format!("connect to ws://{addr}")),
        "the launcher says where to connect: {}",
        o.stderr
    );
    assert_clean(&id);

    let summary = json(&dir.join("summary.json"));
    let roles: Vec<&str> = summary["processes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["role"].as_str().unwrap())
        .collect();
    assert_eq!(
        roles.iter().filter(|r| **r == "viewer").count(),
        1,
        "{roles:?}"
    );
    assert_eq!(roles.len(), AGENTS + 3, "{roles:?}");
    assert_eq!(summary["interrupted"], false);
    assert_eq!(summary["ticks"], 800);
    let last_row = 801 * AGENTS + 1;
    assert!(
        progress_during < last_row,
        "frames came while the run went on ({progress_during} of {last_row} lines written)"
    );
    let dt = 0.01;
    let traj = rows(&dir.join("trajectory.csv"), |f| {
        (f[0] as u64, f[2] as usize)
    });
    let reference = rows(&dir.join("reference.csv"), |f| f[0] as u64);
    let metrics_rows = rows(&dir.join("metrics.csv"), |f| f[0] as u64);

    // Throttled to 30 Hz of wall time (sim time is wall time in realtime).
    assert!(
        scenes.len() >= 10,
        "{} scenes in {listened:.1} s",
        scenes.len()
    );
    assert!(
        scenes.len() as f64 <= 30.0 * listened + 3.0,
        "{} scenes in {listened:.1} s",
        scenes.len()
    );
    let mut ticks = Vec::new();
    for (log_time, scene) in &scenes {
        let tick = tick_of(*log_time, dt);
        ticks.push(tick);
        let agents = &scene.entities[0];
        assert_eq!(agents.id, "agents");
        assert_eq!(agents.metadata[0].key, "tick");
        assert_eq!(agents.metadata[0].value, tick.to_string());
        assert_eq!(agents.spheres.len(), AGENTS);
        for (i, s) in agents.spheres.iter().enumerate() {
            let row = &traj[&(tick, i)];
            let p = xyz(&s.pose.unwrap().position.unwrap());
            assert_eq!(p, [row[3], row[4], row[5]], "tick {tick} agent {i}");
            assert_eq!(s.size.unwrap().x, 6.0, "diameter 2 r_in");
        }
        let navigator = &scene.entities[1];
        assert_eq!(navigator.id, "navigator");
        let p = xyz(&navigator.spheres[0].pose.unwrap().position.unwrap());
        let r = &reference[&tick];
        assert_eq!(p, [r[2], r[3], r[4]], "navigator at tick {tick}");
    }
    assert!(ticks.windows(2).all(|w| w[0] < w[1]), "{ticks:?}");
    assert!(poses.len() >= 10, "{} poses", poses.len());
    for (log_time, pose) in &poses {
        let tick = tick_of(*log_time, dt);
        let row = &traj[&(tick, 2)];
        assert_eq!(pose.frame_id, "world");
        let p = xyz(&pose.pose.unwrap().position.unwrap());
        assert_eq!(p, [row[3], row[4], row[5]], "agent 2 at tick {tick}");
    }
    assert!(metrics.len() >= 10, "{} metrics", metrics.len());
    for (log_time, m, text) in &metrics {
        let tick = m["tick"].as_u64().unwrap();
        assert_eq!(tick_of(*log_time, dt), tick);
        let row = &metrics_rows[&tick];
        for (key, column) in [("min_distance", 2), ("laplacian_rank", 3), ("energy", 7)] {
            assert_eq!(number(text, key), row[column], "{key} at tick {tick}");
        }
    }
    assert!(status.len() >= 10, "{} status messages", status.len());
    for (_, s) in &status {
        assert_eq!(s["last_tick"], 800);
        let so_far = s["min_distance_so_far"].as_f64().unwrap();
        assert!(so_far >= summary["min_distance"].as_f64().unwrap(), "{s}");
    }
}

/// Lines of trajectory.csv written so far.
fn lines(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .map(|t| t.lines().count())
        .unwrap_or(0)
}

#[test]
fn a_lockstep_run_with_a_viewer_equals_sim_and_never_waits_for_it() {
    let d = tmp();
    let (dir, sim): (PathBuf, PathBuf) = (d.path().join("run"), d.path().join("sim"));
    let id = run_id("live-ls");
    let addr: SocketAddr = format!("127.0.0.1:{}", free_port()).parse().unwrap();
    let run = start(&dir, &id, "lockstep", "100", addr);
    let mut client = Client::connect(addr, Duration::from_secs(60));
    client.wait_for(&["/swarm/scene", "/agents/0/pose"]);
    client.subscribe(&[(1, "/swarm/scene"), (2, "/agents/0/pose")]);
    // Frames arrive: the viewer follows the world.
    let mut frames = 0;
    while frames < 5 {
        match client.next() {
            Some(Some(_)) => frames += 1,
            Some(None) => {}
            None => panic!("the server went away after {frames} frames"),
        }
    }
    // Freeze the viewer: the world goes on without it.
    let traj = dir.join("trajectory.csv");
    let viewer = nix::unistd::Pid::from_raw(run.viewer_pid());
    nix::sys::signal::kill(viewer, Signal::SIGSTOP).unwrap();
    let before = lines(&traj);
    let advanced = wait_until(Duration::from_secs(60), || {
        lines(&traj) > before + 100 * AGENTS
    });
    nix::sys::signal::kill(viewer, Signal::SIGCONT).unwrap();
    assert!(
        advanced,
        "the world stalled while the viewer was stopped ({before} -> {} lines)",
        lines(&traj)
    );
    // The client stops reading and stays connected to the end.
    run.finish();
    drop(client);
    assert_clean(&id);

    sim_folder(&sim, &arg(&dir.join("scenario.toml")), &[]);
    let (a, b) = (read(&traj), read(&sim.join("trajectory.csv")));
    assert_eq!(a.lines().count(), 10_001 * AGENTS + 1);
    assert!(
        a == b,
        "trajectory.csv of the lockstep run with a viewer differs from swarm sim"
    );
    assert!(read(&dir.join("metrics.csv")) == read(&sim.join("metrics.csv")));
    let s = json(&dir.join("summary.json"));
    assert_eq!(s["mode"], "lockstep");
    assert_eq!(s["interrupted"], false);
    let log = read(&dir.join("logs/world.log"));
    assert!(log.contains("state for viewers"), "{log}");
    let log = viewer_log(&dir);
    assert!(log.contains("viewer done end=Stopped"), "{log}");
}

#[test]
fn a_viewer_that_cannot_serve_leaves_the_run_alone() {
    let d = tmp();
    let dir = d.path().join("run");
    let id = run_id("live-taken");
    // Someone else listens on the address: the viewer cannot bind it.
    let taken = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap();
    let o = start(&dir, &id, "lockstep", "5", addr).finish();
    assert_clean(&id);
    assert!(
        o.stderr.contains("the run goes on without it"),
        "{}",
        o.stderr
    );
    let log = viewer_log(&dir);
    assert!(log.contains(&addr.to_string()), "{log}");
    let s = json(&dir.join("summary.json"));
    assert_eq!(s["interrupted"], false);
    assert_eq!(s["ticks"], 500);
    assert_eq!(
        read(&dir.join("trajectory.csv")).lines().count(),
        501 * AGENTS + 1
    );
}
