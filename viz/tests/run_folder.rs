//! End-to-end tests of the crate on synthetic run folders: figures, MCAP,
//! and the reader's tolerance of torn files.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::{write_run, Synth};
use foxglove::messages::{PoseInFrame, SceneUpdate};
use prost::Message as _;
use viz::plot::{FIGURE_FILES, FIGURE_SIZE};

fn synth(dimensions: usize, dt: f64, ticks: usize) -> Synth {
    Synth {
        agents: 5,
        ticks,
        dt,
        dimensions,
    }
}

/// Decodes a PNG and returns (width, height, number of distinct colours seen).
fn decode(path: &Path) -> (u32, u32, usize) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let decoder = png::Decoder::new(std::io::BufReader::new(file));
    let mut reader = decoder.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size().expect("buffer size")];
    let info = reader.next_frame(&mut buf).expect("png frame");
    let channels = info.color_type.samples();
    let mut colours = std::collections::HashSet::new();
    for px in buf[..info.buffer_size()].chunks(channels).step_by(7) {
        colours.insert(px.to_vec());
        if colours.len() > 50 {
            break;
        }
    }
    (info.width, info.height, colours.len())
}

fn check_figures(dir: &Path) {
    let written = viz::plot_run(dir).expect("plot_run");
    let names: Vec<String> = written
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, FIGURE_FILES.to_vec());
    for path in &written {
        assert!(path.starts_with(dir));
        let (w, h, colours) = decode(path);
        assert_eq!((w, h), FIGURE_SIZE, "{}", path.display());
        assert!(
            colours > 10,
            "{} looks blank ({colours} colours)",
            path.display()
        );
    }
}

/// Schema name, schema encoding and message encoding of each topic.
fn expected_schema(topic: &str) -> (&'static str, &'static str, &'static str) {
    match topic {
        "/swarm/scene" => ("foxglove.SceneUpdate", "protobuf", "protobuf"),
        "/metrics" => ("swarm.Metrics", "jsonschema", "json"),
        "/events" => ("swarm.Event", "jsonschema", "json"),
        t if t.ends_with("/pose") => ("foxglove.PoseInFrame", "protobuf", "protobuf"),
        t if t.ends_with("/command") => ("swarm.AgentCommand", "jsonschema", "json"),
        t => panic!("unexpected topic {t}"),
    }
}

/// Message counts by topic; checks every channel's schema and that every
/// message decodes in its encoding.
fn topic_counts(path: &Path) -> BTreeMap<String, usize> {
    let bytes = std::fs::read(path).unwrap();
    let mut counts = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).expect("mcap header") {
        let message = message.expect("mcap message");
        let channel = &message.channel;
        let schema = channel.schema.as_ref().expect("every channel has a schema");
        let (name, schema_encoding, encoding) = expected_schema(&channel.topic);
        assert_eq!(
            (schema.name.as_str(), schema.encoding.as_str()),
            (name, schema_encoding),
            "{}",
            channel.topic
        );
        assert_eq!(channel.message_encoding, encoding, "{}", channel.topic);
        match name {
            "foxglove.SceneUpdate" => {
                SceneUpdate::decode(&message.data[..]).expect("a SceneUpdate");
            }
            "foxglove.PoseInFrame" => {
                PoseInFrame::decode(&message.data[..]).expect("a PoseInFrame");
            }
            _ => {
                serde_json::from_slice::<serde_json::Value>(&message.data).expect("JSON");
            }
        }
        *counts.entry(channel.topic.clone()).or_insert(0) += 1;
    }
    counts
}

/// The decoded messages of one protobuf topic, with their log times.
fn decoded<M: prost::Message + Default>(path: &Path, topic: &str) -> Vec<(u64, M)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .expect("mcap header")
        .map(|m| m.expect("mcap message"))
        .filter(|m| m.channel.topic == topic)
        .map(|m| (m.log_time, M::decode(&m.data[..]).expect(topic)))
        .collect()
}

fn check_mcap(dir: &Path, ticks: usize, scene_messages: usize, agents: usize) {
    let path = viz::write_mcap(dir).expect("write_mcap");
    assert_eq!(path, dir.join("run.mcap"));
    let counts = topic_counts(&path);
    assert_eq!(counts.get("/swarm/scene"), Some(&scene_messages));
    assert_eq!(counts.get("/navigator/pose"), Some(&ticks));
    assert_eq!(counts.get("/metrics"), Some(&ticks));
    assert_eq!(counts.get("/events"), Some(&3));
    // Per-agent topics share the scene's (thinned) ticks.
    for i in 0..agents {
        assert_eq!(
            counts.get(&format!("/agents/{i}/pose")),
            Some(&scene_messages),
            "agent {i}"
        );
        assert_eq!(
            counts.get(&format!("/agents/{i}/command")),
            Some(&scene_messages),
            "agent {i}"
        );
    }
    assert_eq!(counts.len(), 4 + 2 * agents, "{counts:?}");
    check_values(dir, &path);
}

/// The last pose of every agent and the last scene match the last recorded
/// tick, and log times are simulation times.
fn check_values(dir: &Path, mcap: &Path) {
    let run = viz::read_run(dir).unwrap();
    let traj = &run.trajectory;
    let k = traj.len() - 1;
    let t_ns = (traj.t[k] * 1e9).round() as u64;
    for i in 0..traj.agents {
        let poses: Vec<(u64, PoseInFrame)> = decoded(mcap, &format!("/agents/{i}/pose"));
        let (log_time, last) = poses.last().unwrap();
        assert_eq!(*log_time, t_ns);
        assert_eq!(last.frame_id, "world");
        let p = last.pose.unwrap().position.unwrap();
        assert_eq!([p.x, p.y, p.z], traj.pos(k, i), "agent {i}");
        let ts = last.timestamp.unwrap();
        assert_eq!(
            u64::from(ts.sec()) * 1_000_000_000 + u64::from(ts.nsec()),
            t_ns
        );
    }
    let scenes: Vec<(u64, SceneUpdate)> = decoded(mcap, "/swarm/scene");
    assert!(
        scenes.windows(2).all(|w| w[0].0 < w[1].0),
        "scene times ascend"
    );
    let (log_time, scene) = scenes.last().unwrap();
    assert_eq!(*log_time, t_ns);
    let agents = &scene.entities[0];
    assert_eq!(agents.id, "agents");
    assert_eq!(agents.spheres.len(), traj.agents);
    assert_eq!(agents.texts.len(), traj.agents);
    let size = agents.spheres[0].size.unwrap();
    assert_eq!(
        [size.x, size.y, size.z],
        [2.0 * run.scenario.body_radius; 3]
    );
    let centre = agents.spheres[3].pose.unwrap().position.unwrap();
    assert_eq!([centre.x, centre.y, centre.z], traj.pos(k, 3));
    let navigator = &scene.entities[1];
    assert_eq!(navigator.id, "navigator");
    let x = navigator.spheres[0].pose.unwrap().position.unwrap();
    assert_eq!([x.x, x.y, x.z], *run.reference.x.last().unwrap());
}

#[test]
fn planar_run_gives_six_figures_and_a_log() {
    let tmp = tempfile::tempdir().unwrap();
    let s = synth(2, 0.05, 400);
    write_run(tmp.path(), &s);
    let run = viz::read_run(tmp.path()).unwrap();
    assert_eq!(
        (run.agents(), run.trajectory.len(), run.scenario.dimensions),
        (5, 400, 2)
    );
    assert_eq!(run.contacts(), 1);
    assert!(run.warnings.is_empty(), "{:?}", run.warnings);
    check_figures(tmp.path());
    // 20 Hz recording: every tick gets a scene update.
    check_mcap(tmp.path(), 400, 400, 5);
}

#[test]
fn spatial_run_gives_six_figures_and_a_thinned_scene() {
    let tmp = tempfile::tempdir().unwrap();
    let s = synth(3, 0.01, 301);
    write_run(tmp.path(), &s);
    let run = viz::read_run(tmp.path()).unwrap();
    assert_eq!(run.scenario.dimensions, 3);
    assert!(run.trajectory.x.iter().any(|p| p[2] != 0.0));
    check_figures(tmp.path());
    // 100 Hz recording thinned to 50 Hz: ticks 0, 2, ..., 300.
    check_mcap(tmp.path(), 301, 151, 5);
}

#[test]
fn torn_last_line_is_dropped() {
    let tmp = tempfile::tempdir().unwrap();
    write_run(tmp.path(), &synth(2, 0.05, 50));
    let path = tmp.path().join("trajectory.csv");
    let mut text = std::fs::read_to_string(&path).unwrap();
    // A writer killed halfway through the first row of tick 50.
    text.push_str("50,2.5,0,1.25,-3.");
    std::fs::write(&path, &text).unwrap();
    let run = viz::read_run(tmp.path()).unwrap();
    assert_eq!(run.trajectory.len(), 50);
    assert!(
        run.warnings
            .iter()
            .any(|w| w.contains("trajectory.csv:252") && w.contains("torn")),
        "{:?}",
        run.warnings
    );

    // Killed mid-tick with the line itself complete: the short tick is dropped.
    text.truncate(text.rfind('\n').unwrap() + 1);
    text.push_str("50,2.5,0,1,2,0,0,0,0,0,0,0\n50,2.5,1,1,2,0,0,0,0,0,0,0\n50,2.5,2,1,2");
    std::fs::write(&path, &text).unwrap();
    let run = viz::read_run(tmp.path()).unwrap();
    assert_eq!(run.trajectory.len(), 50);
    assert!(
        run.warnings.iter().any(|w| w.contains("incomplete")),
        "{:?}",
        run.warnings
    );

    // Torn metrics and events are tolerated too, and the figures still draw.
    for name in ["metrics.csv", "events.jsonl"] {
        let p = tmp.path().join(name);
        let mut t = std::fs::read_to_string(&p).unwrap();
        t.push_str("{\"kind\":\"conta");
        std::fs::write(&p, t).unwrap();
    }
    let run = viz::read_run(tmp.path()).unwrap();
    assert_eq!(run.events.len(), 3);
    assert_eq!(viz::plot_run(tmp.path()).unwrap().len(), 6);
}

#[test]
fn malformed_middle_line_names_file_and_line() {
    let tmp = tempfile::tempdir().unwrap();
    write_run(tmp.path(), &synth(2, 0.05, 50));
    let path = tmp.path().join("trajectory.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[56] = lines[56].replacen(',', ",oops", 3); // line 57 of the file
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let err = viz::read_run(tmp.path()).unwrap_err().to_string();
    assert!(err.contains("trajectory.csv:57"), "{err}");

    lines = text.lines().map(String::from).collect();
    lines[30] = "3,0.15,2,1,2".into(); // too few fields, line 31
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let err = viz::read_run(tmp.path()).unwrap_err().to_string();
    assert!(
        err.contains("trajectory.csv:31") && err.contains("fields"),
        "{err}"
    );

    let events = tmp.path().join("events.jsonl");
    std::fs::write(&path, &text).unwrap();
    std::fs::write(&events, "{\"kind\":\"contact\",\"tick\":1,\"t\":0.05}\nnot json\n{\"kind\":\"x\",\"tick\":2,\"t\":0.1}\n").unwrap();
    let err = viz::read_run(tmp.path()).unwrap_err().to_string();
    assert!(err.contains("events.jsonl:2"), "{err}");
}

#[test]
fn bad_scenario_names_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    write_run(tmp.path(), &synth(2, 0.05, 20));
    let path = tmp.path().join("scenario.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(
        &path,
        text.replace("body_radius = 3.0", "body_radius = -3.0"),
    )
    .unwrap();
    let err = viz::read_run(tmp.path()).unwrap_err().to_string();
    assert!(
        err.contains("scenario.toml") && err.contains("agent.body_radius"),
        "{err}"
    );
    std::fs::write(&path, "dimensions = [\n").unwrap();
    let err = viz::read_run(tmp.path()).unwrap_err().to_string();
    assert!(
        err.contains("scenario.toml") && err.contains("line 1"),
        "{err}"
    );
}

#[test]
fn missing_optional_files_skip_their_figures() {
    let tmp = tempfile::tempdir().unwrap();
    write_run(tmp.path(), &synth(2, 0.05, 60));
    for name in ["metrics.csv", "reference.csv", "events.jsonl"] {
        std::fs::remove_file(tmp.path().join(name)).unwrap();
    }
    let written = viz::plot_run(tmp.path()).unwrap();
    assert_eq!(written.len(), 4);
    let counts = topic_counts(&viz::write_mcap(tmp.path()).unwrap());
    assert_eq!(counts.get("/agents/0/pose"), Some(&60));
    assert_eq!(counts.get("/navigator/pose"), None);
}

#[test]
fn logs_written_at_once_in_one_process_do_not_mix() {
    // Two runs of different sizes written by parallel threads: each file holds
    // its own agents only, with its own counts (the SDK's channels and sinks
    // are per file, not in its process-wide default context).
    let dirs: Vec<tempfile::TempDir> = (0..2).map(|_| tempfile::tempdir().unwrap()).collect();
    let sizes = [(4, 1500), (7, 1200)];
    for (dir, &(agents, ticks)) in dirs.iter().zip(&sizes) {
        let s = Synth {
            agents,
            ..synth(2, 0.05, ticks)
        };
        write_run(dir.path(), &s);
    }
    // Both threads start together and write several times, so the writes overlap.
    let start = std::sync::Barrier::new(dirs.len());
    std::thread::scope(|scope| {
        for dir in &dirs {
            let start = &start;
            scope.spawn(move || {
                start.wait();
                for _ in 0..3 {
                    viz::write_mcap(dir.path()).unwrap();
                }
            });
        }
    });
    for (dir, &(agents, ticks)) in dirs.iter().zip(&sizes) {
        let counts = topic_counts(&dir.path().join("run.mcap"));
        assert_eq!(counts.len(), 4 + 2 * agents, "{counts:?}");
        assert_eq!(counts["/swarm/scene"], ticks);
        assert_eq!(counts["/metrics"], ticks);
        assert_eq!(counts[&format!("/agents/{}/pose", agents - 1)], ticks);
        check_values(dir.path(), &dir.path().join("run.mcap"));
    }
}

#[test]
fn sweep_figure_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sweep.png");
    let d_min: Vec<f64> = (0..40)
        .map(|s| 5.0 + (s as f64 * 0.37).sin().abs() * 3.0)
        .collect();
    let contacts: Vec<bool> = d_min.iter().map(|&d| d <= 6.0).collect();
    assert_eq!(viz::plot_sweep(&out, &d_min, &contacts, 6.0).unwrap(), out);
    let (w, h, colours) = decode(&out);
    assert_eq!((w, h), FIGURE_SIZE);
    assert!(colours > 10);
    assert!(viz::plot_sweep(&out, &d_min, &contacts[1..], 6.0).is_err());
    assert!(viz::plot_sweep(&out, &[], &[], 6.0).is_err());
}
