//! End-to-end tests of the crate on synthetic run folders: figures, MCAP,
//! and the reader's tolerance of torn files.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::{write_run, Synth};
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

fn topic_counts(path: &Path) -> BTreeMap<String, usize> {
    let bytes = std::fs::read(path).unwrap();
    let mut counts = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).expect("mcap header") {
        let message = message.expect("mcap message");
        let schema = message
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        assert_eq!(message.channel.message_encoding, "json");
        assert_eq!(schema.encoding, "jsonschema");
        serde_json::from_slice::<serde_json::Value>(&message.data).expect("message is JSON");
        *counts.entry(message.channel.topic.clone()).or_insert(0) += 1;
    }
    counts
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
