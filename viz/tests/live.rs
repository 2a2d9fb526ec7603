//! The live server through a real WebSocket client speaking the Foxglove
//! protocol (`foxglove.sdk.v1`): channels are advertised with Foxglove's
//! schemas (every agent's channels before the first frame), subscribed
//! messages decode to the frames the producer offered (scene, poses,
//! commands, metrics once per metrics tick, status, every event), the scene
//! comes at most at 30 Hz while the producer offers at about 1 kHz, and a
//! viewer that never reads does not slow the producer.
#![cfg(feature = "live")]

use std::collections::BTreeMap;
use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use foxglove::messages::{PoseInFrame, SceneUpdate};
use prost::Message as _;
use serde_json::{json, Value};
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::{Message, WebSocket};
use viz::live::{Frame, LiveOptions, LiveServer, Status};
use viz::run_log::MetricsMessage;

const AGENTS: usize = 4;
const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// Frame `k`: t = k ms; agent i at (k/100 + 8 i, 5 i, 1), moving along (1, 0.5, 0),
/// commanded u = (i, -k/1000, 0); metrics of every tenth tick; k contacts so far.
fn frame(k: u64) -> Frame {
    let t = k as f64 / 1000.0;
    let m = k - k % 10;
    Frame {
        tick: k,
        t,
        positions: (0..AGENTS).map(|i| position(k, i)).collect(),
        velocities: vec![[1.0, 0.5, 0.0]; AGENTS],
        commands: (0..AGENTS).map(|i| command(k, i)).collect(),
        navigator: Some(([k as f64 * 0.01, 0.0, 0.0], [1.0, 0.0, 0.0])),
        metrics: Some(MetricsMessage {
            tick: m,
            t: m as f64 / 1000.0,
            min_distance: 8.0,
            laplacian_rank: 3,
            energy: m as f64,
            ..MetricsMessage::default()
        }),
        status: Some(Status {
            tick: k,
            t,
            contacts: k,
            min_distance_so_far: f64::INFINITY,
            ..Status::default()
        }),
    }
}

fn command(k: u64, i: usize) -> [f64; 3] {
    [i as f64, -(k as f64) / 1000.0, 0.0]
}

fn position(k: u64, i: usize) -> [f64; 3] {
    [k as f64 * 0.01 + 8.0 * i as f64, 5.0 * i as f64, 1.0]
}

/// What the server sent.
enum Incoming {
    /// A JSON message (advertisements and server info are kept in the client).
    Text,
    Data {
        subscription: u32,
        log_time: u64,
        payload: Vec<u8>,
    },
    Other,
}

struct Client {
    ws: WebSocket<TcpStream>,
    /// Advertised channels by topic.
    channels: BTreeMap<String, Value>,
    server_name: Option<String>,
}

impl Client {
    fn connect(addr: SocketAddr) -> Self {
        let stream = TcpStream::connect_timeout(&addr, Duration::from_secs(5)).expect("connect");
        stream
            .set_read_timeout(Some(Duration::from_secs(10)))
            .unwrap();
        let mut request = format!("ws://{addr}/").into_client_request().unwrap();
        request.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            HeaderValue::from_static(SUBPROTOCOL),
        );
        let (ws, response) = tungstenite::client(request, stream).expect("WebSocket handshake");
        assert_eq!(
            response.headers()["Sec-WebSocket-Protocol"],
            SUBPROTOCOL,
            "the server speaks the protocol asked for"
        );
        Self {
            ws,
            channels: BTreeMap::new(),
            server_name: None,
        }
    }

    fn next(&mut self) -> Incoming {
        match self.ws.read().expect("a message within 10 s") {
            Message::Text(text) => {
                let value: Value = serde_json::from_str(&text).expect("JSON text messages");
                match value["op"].as_str() {
                    Some("advertise") => {
                        for ch in value["channels"].as_array().unwrap() {
                            let topic = ch["topic"].as_str().unwrap().to_string();
                            self.channels.insert(topic, ch.clone());
                        }
                    }
                    Some("serverInfo") => {
                        self.server_name = value["name"].as_str().map(str::to_string);
                    }
                    _ => {}
                }
                Incoming::Text
            }
            // Opcode 1, message data: subscription id (u32 LE), log time (u64 LE), payload.
            Message::Binary(b) if b.first() == Some(&1) && b.len() >= 13 => Incoming::Data {
                subscription: u32::from_le_bytes(b[1..5].try_into().unwrap()),
                log_time: u64::from_le_bytes(b[5..13].try_into().unwrap()),
                payload: b[13..].to_vec(),
            },
            _ => Incoming::Other,
        }
    }

    /// Reads until every topic in `topics` is advertised.
    fn wait_for(&mut self, topics: &[&str]) {
        let start = Instant::now();
        while !topics.iter().all(|t| self.channels.contains_key(*t)) {
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "{:?}",
                self.channels.keys()
            );
            self.next();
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

#[test]
fn a_foxglove_client_gets_throttled_frames_that_match_the_producer() {
    let mut options = LiveOptions::new(3.0, 10.0);
    options.addr = "127.0.0.1:0".parse().unwrap();
    options.agents = AGENTS;
    let server = LiveServer::start(&options).expect("the server starts");
    let addr = server.local_addr();
    assert_ne!(addr.port(), 0);

    // Before the first frame, every channel is advertised.
    let mut early = Client::connect(addr);
    let mut all: Vec<String> = ["/swarm/scene", "/navigator/pose", "/metrics", "/events"]
        .map(String::from)
        .into();
    all.push("/swarm/status".into());
    for i in 0..AGENTS {
        all.push(format!("/agents/{i}/pose"));
        all.push(format!("/agents/{i}/command"));
    }
    let wanted: Vec<&str> = all.iter().map(String::as_str).collect();
    early.wait_for(&wanted);
    assert_eq!(
        early.channels.len(),
        wanted.len(),
        "{:?}",
        early.channels.keys()
    );
    for (topic, name) in [
        ("/metrics", "swarm.Metrics"),
        ("/events", "swarm.Event"),
        ("/swarm/status", "swarm.Status"),
        ("/agents/2/command", "swarm.AgentCommand"),
    ] {
        let ch = &early.channels[topic];
        assert_eq!(ch["schemaName"], name, "{topic}");
        assert_eq!(ch["encoding"], "json", "{topic}");
        assert_eq!(ch["schemaEncoding"], "jsonschema", "{topic}");
    }
    // `early` stays connected, subscribed to nothing, until the end.

    let stop = AtomicBool::new(false);
    std::thread::scope(|scope| {
        // The producer: about 1 kHz, timing every offer.
        let producer = scope.spawn(|| {
            let (mut k, mut slowest) = (0u64, Duration::ZERO);
            while !stop.load(Ordering::Relaxed) {
                let f = frame(k);
                let start = Instant::now();
                server.offer(f);
                if k % 100 == 0 {
                    let event = json!({ "kind": "contact", "tick": k, "t": k as f64 / 1000.0 });
                    server.log_event(k as f64 / 1000.0, event.to_string().as_bytes());
                }
                slowest = slowest.max(start.elapsed());
                k += 1;
                std::thread::sleep(Duration::from_millis(1));
            }
            (k, slowest)
        });

        let topics = ["/swarm/scene", "/agents/1/pose", "/navigator/pose"];
        // A viewer that subscribes and then never reads.
        let mut stalled = Client::connect(addr);
        stalled.wait_for(&topics);
        stalled.subscribe(&[(1, "/swarm/scene"), (2, "/agents/1/pose")]);

        let mut client = Client::connect(addr);
        client.wait_for(&topics);
        assert_eq!(client.server_name.as_deref(), Some("swarm"));
        for (topic, name) in [
            ("/swarm/scene", "foxglove.SceneUpdate"),
            ("/agents/1/pose", "foxglove.PoseInFrame"),
            ("/navigator/pose", "foxglove.PoseInFrame"),
        ] {
            let ch = &client.channels[topic];
            assert_eq!(ch["schemaName"], name, "{topic}");
            assert_eq!(ch["encoding"], "protobuf", "{topic}");
            assert_eq!(ch["schemaEncoding"], "protobuf", "{topic}");
            assert!(!ch["schema"].as_str().unwrap().is_empty(), "{topic}");
        }
        assert_eq!(server.clients(), 3);
        client.subscribe(&[
            (1, "/swarm/scene"),
            (2, "/agents/1/pose"),
            (3, "/agents/1/command"),
            (4, "/metrics"),
            (5, "/swarm/status"),
            (6, "/events"),
        ]);

        let window = Duration::from_millis(1500);
        let start = Instant::now();
        let (mut scenes, mut poses) = (Vec::new(), Vec::new());
        let mut json_messages: BTreeMap<u32, Vec<(u64, Value)>> = BTreeMap::new();
        while start.elapsed() < window {
            let Incoming::Data {
                subscription,
                log_time,
                payload,
            } = client.next()
            else {
                continue;
            };
            match subscription {
                1 => scenes.push((log_time, SceneUpdate::decode(&payload[..]).unwrap())),
                2 => poses.push((log_time, PoseInFrame::decode(&payload[..]).unwrap())),
                3..=6 => json_messages
                    .entry(subscription)
                    .or_default()
                    .push((log_time, serde_json::from_slice(&payload).unwrap())),
                other => panic!("unknown subscription {other}"),
            }
        }
        let elapsed = start.elapsed().as_secs_f64();
        stop.store(true, Ordering::Relaxed);
        let (offered, slowest) = producer.join().unwrap();
        drop(stalled);

        // Throttled: about 1000 frames a second offered, at most 30 scenes a
        // second published (a frame already queued at the start may add one).
        assert!(offered as f64 > 100.0 * elapsed, "{offered} frames offered");
        let limit = 30.0 * elapsed + 2.0;
        assert!(
            (scenes.len() as f64) <= limit,
            "{} scenes in {elapsed:.2} s",
            scenes.len()
        );
        assert!(
            scenes.len() >= 5,
            "{} scenes in {elapsed:.2} s",
            scenes.len()
        );
        assert!(poses.len() >= 5, "{} poses", poses.len());
        // Never waiting on the viewers: even with one that reads nothing, an
        // offer returned within scheduling noise.
        assert!(
            slowest < Duration::from_millis(250),
            "an offer took {slowest:?}"
        );

        // Each message is the frame of its log time (t = k ms).
        for (log_time, pose) in &poses {
            assert_eq!(log_time % 1_000_000, 0, "log time is t = k ms");
            let k = log_time / 1_000_000;
            assert_eq!(pose.frame_id, "world");
            let p = pose.pose.unwrap().position.unwrap();
            assert_eq!([p.x, p.y, p.z], position(k, 1));
            let q = pose.pose.unwrap().orientation.unwrap();
            assert_eq!([q.x, q.y, q.z, q.w], viz::scene::heading([1.0, 0.5, 0.0]));
            let ts = pose.timestamp.unwrap();
            assert_eq!(
                u64::from(ts.sec()) * 1_000_000_000 + u64::from(ts.nsec()),
                *log_time
            );
        }
        for (log_time, scene) in &scenes {
            let k = log_time / 1_000_000;
            let agents = &scene.entities[0];
            assert_eq!(agents.id, "agents");
            assert_eq!(agents.spheres.len(), AGENTS);
            for (i, sphere) in agents.spheres.iter().enumerate() {
                let c = sphere.pose.unwrap().position.unwrap();
                assert_eq!([c.x, c.y, c.z], position(k, i));
                assert_eq!(sphere.size.unwrap().x, 6.0, "diameter 2 r_in");
            }
            // Neighbours 8 m apart are within R = 10: three links.
            assert_eq!(agents.lines[0].points.len(), 6);
            assert_eq!(scene.entities[1].id, "navigator");
        }
        let times: Vec<u64> = scenes.iter().map(|(t, _)| *t).collect();
        assert!(times.windows(2).all(|w| w[0] < w[1]), "scene times ascend");

        // Commands, metrics and status are the frames' too.
        let json_of = |id: u32| json_messages.get(&id).cloned().unwrap_or_default();
        let commands = json_of(3);
        assert!(commands.len() >= 5, "{} commands", commands.len());
        for (log_time, c) in &commands {
            let k = log_time / 1_000_000;
            assert_eq!(c["tick"], k);
            assert_eq!(c["agent"], 1);
            let u = command(k, 1);
            assert_eq!(
                [&c["u"]["x"], &c["u"]["y"], &c["u"]["z"]],
                u.map(|x| json!(x)).each_ref()
            );
        }
        let metrics = json_of(4);
        assert!(metrics.len() >= 5, "{} metrics", metrics.len());
        let ticks: Vec<u64> = metrics
            .iter()
            .map(|(_, m)| m["tick"].as_u64().unwrap())
            .collect();
        assert!(
            ticks.windows(2).all(|w| w[0] < w[1]),
            "each metrics tick once: {ticks:?}"
        );
        for (log_time, m) in &metrics {
            let tick = m["tick"].as_u64().unwrap();
            assert_eq!(tick % 10, 0);
            assert_eq!(*log_time, tick * 1_000_000);
            assert_eq!(m["energy"], tick as f64);
            assert_eq!(m["laplacian_rank"], 3);
        }
        let status = json_of(5);
        assert!(status.len() >= 5, "{} status messages", status.len());
        for (log_time, st) in &status {
            assert_eq!(st["contacts"], log_time / 1_000_000);
            assert!(
                st["min_distance_so_far"].is_null(),
                "infinite is null: {st}"
            );
        }
        // Every event logged while subscribed arrived, none thinned away.
        let events = json_of(6);
        assert!(events.len() >= 5, "{} events", events.len());
        let event_ticks: Vec<u64> = events
            .iter()
            .map(|(_, e)| e["tick"].as_u64().unwrap())
            .collect();
        assert!(
            event_ticks.windows(2).all(|w| w[1] == w[0] + 100),
            "{event_ticks:?}"
        );
        for (log_time, e) in &events {
            assert_eq!(e["kind"], "contact");
            assert_eq!(*log_time, e["tick"].as_u64().unwrap() * 1_000_000);
        }

        let stats = server.stats();
        assert_eq!(stats.offered, offered);
        eprintln!(
            "live: {offered} frames offered, {} scenes and {} poses received in {elapsed:.2} s, slowest offer {slowest:?}, {stats:?}",
            scenes.len(),
            poses.len()
        );
    });
    drop(early);
    let stats = server.stop();
    assert_eq!(
        stats.published + stats.replaced + stats.busy,
        stats.offered,
        "{stats:?}"
    );
    assert_eq!(stats.events, stats.offered.div_ceil(100), "{stats:?}");
}

#[test]
fn a_taken_address_is_an_error_naming_it() {
    let mut options = LiveOptions::new(3.0, 10.0);
    options.addr = "127.0.0.1:0".parse().unwrap();
    let first = LiveServer::start(&options).unwrap();
    options.addr = first.local_addr();
    let err = LiveServer::start(&options)
        .err()
        .expect("the port is taken");
    assert!(
        format!("{err:#}").contains(&first.local_addr().to_string()),
        "{err:#}"
    );
    options.scene_hz = 0.0;
    assert!(LiveServer::start(&options).is_err());
}
