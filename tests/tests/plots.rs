//! Figures, `run.mcap` and `swarm report` through the real binaries: the PNGs
//! decode at their size and are not blank, the log reads back with the mcap
//! reader with the expected channels, schemas and message counts, and the
//! report compares a paper run with the paper.

use std::collections::BTreeMap;
use std::path::Path;

use tests::{arg, assert_clean, read, run_id, sim_folder, swarm, tmp, WATCHDOG};

const FIGURES: [&str; 6] = [
    "trajectories.png",
    "distances.png",
    "velocities.png",
    "controls.png",
    "connectivity.png",
    "energy.png",
];

/// Decodes a PNG and checks its size and that it holds a drawing: a good
/// share of non-white pixels in several colours.
fn assert_figure(path: &Path, width: u32, height: u32) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{}: not a PNG: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size().expect("buffer size")];
    let info = reader
        .next_frame(&mut buf)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        (info.width, info.height),
        (width, height),
        "{}",
        path.display()
    );
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    let pixels: Vec<[u8; 3]> = buf[..info.buffer_size()]
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let inked = pixels.iter().filter(|p| **p != [255, 255, 255]).count();
    let share = inked as f64 / pixels.len() as f64;
    assert!(
        (0.02..0.9).contains(&share),
        "{}: {:.1} % of the pixels are not white",
        path.display(),
        100.0 * share
    );
    let mut colours: Vec<[u8; 3]> = pixels;
    colours.sort_unstable();
    colours.dedup();
    assert!(
        colours.len() >= 20,
        "{}: only {} colours",
        path.display(),
        colours.len()
    );
}

/// Every message of a log, by topic, with the schema name and encodings of
/// each channel. JSON messages are parsed; protobuf messages are decoded into
/// the same JSON shape (field names from the schema) by [`Protobuf`].
struct Log {
    messages: BTreeMap<String, Vec<serde_json::Value>>,
    schemas: BTreeMap<String, (String, String, String)>,
    log_times: Vec<u64>,
}

fn read_log(path: &Path) -> Log {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut log = Log {
        messages: BTreeMap::new(),
        schemas: BTreeMap::new(),
        log_times: Vec::new(),
    };
    let mut decoders: BTreeMap<String, Protobuf> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let message = message.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let ch = &message.channel;
        let schema = ch.schema.as_ref().expect("every channel has a schema");
        log.schemas.entry(ch.topic.clone()).or_insert((
            schema.name.clone(),
            schema.encoding.clone(),
            ch.message_encoding.clone(),
        ));
        let value = match ch.message_encoding.as_str() {
            "json" => serde_json::from_slice(&message.data).expect("JSON messages"),
            "protobuf" => {
                assert_eq!(schema.encoding, "protobuf", "{}", ch.topic);
                decoders
                    .entry(schema.name.clone())
                    .or_insert_with(|| Protobuf::new(&schema.data))
                    .decode(&format!(".{}", schema.name), &message.data)
            }
            other => panic!("{}: unexpected message encoding {other}", ch.topic),
        };
        log.messages
            .entry(ch.topic.clone())
            .or_default()
            .push(value);
        log.log_times.push(message.log_time);
    }
    log
}

/// One value as read off the protobuf wire.
enum Wire<'a> {
    Varint(u64),
    Fixed64(u64),
    Fixed32(u32),
    Bytes(&'a [u8]),
}

fn varint(b: &mut &[u8]) -> u64 {
    let mut value = 0u64;
    for shift in (0..64).step_by(7) {
        let (&byte, rest) = b.split_first().expect("truncated varint");
        *b = rest;
        value |= u64::from(byte & 0x7f) << shift;
        if byte & 0x80 == 0 {
            return value;
        }
    }
    panic!("varint longer than 10 bytes")
}

/// The (field number, value) pairs of one protobuf message, in wire order.
fn wire_fields(mut b: &[u8]) -> Vec<(u64, Wire<'_>)> {
    let mut out = Vec::new();
    while !b.is_empty() {
        let key = varint(&mut b);
        let value = match key & 7 {
            0 => Wire::Varint(varint(&mut b)),
            1 => Wire::Fixed64(fixed_le(&mut b, 8)),
            2 => {
                let n = varint(&mut b) as usize;
                assert!(b.len() >= n, "truncated field");
                let (head, rest) = b.split_at(n);
                b = rest;
                Wire::Bytes(head)
            }
            5 => Wire::Fixed32(fixed_le(&mut b, 4) as u32),
            t => panic!("unsupported wire type {t}"),
        };
        out.push((key >> 3, value));
    }
    out
}

/// A field of a message type, from the schema's descriptor.
struct Field {
    name: String,
    number: u64,
    repeated: bool,
    /// `FieldDescriptorProto.Type`: 1 double, 2 float, 8 bool, 9 string, 11 message, ...
    kind: u64,
    /// For messages and enums: the full type name, `.package.Name`.
    type_name: String,
}

/// A protobuf decoder driven by the `FileDescriptorSet` an MCAP schema
/// record holds: written from the protobuf wire format and descriptor.proto's
/// field numbers only, so it shares no code with the writer.
struct Protobuf {
    types: BTreeMap<String, Vec<Field>>,
}

fn text(w: &Wire) -> String {
    match w {
        Wire::Bytes(b) => String::from_utf8(b.to_vec()).expect("UTF-8"),
        _ => panic!("expected a length-delimited string"),
    }
}

impl Protobuf {
    fn new(descriptor_set: &[u8]) -> Self {
        let mut types = BTreeMap::new();
        // FileDescriptorSet.file = 1
        for (_, file) in wire_fields(descriptor_set) {
            let Wire::Bytes(file) = file else { continue };
            let file = wire_fields(file);
            // FileDescriptorProto.package = 2, .message_type = 4
            let package = file
                .iter()
                .find(|(n, _)| *n == 2)
                .map_or(String::new(), |(_, w)| text(w));
            let scope = if package.is_empty() {
                String::new()
            } else {
                format!(".{package}")
            };
            for (n, message) in &file {
                if let (4, Wire::Bytes(message)) = (n, message) {
                    Self::add_type(&mut types, &scope, message);
                }
            }
        }
        assert!(!types.is_empty(), "an empty descriptor set");
        Self { types }
    }

    fn add_type(types: &mut BTreeMap<String, Vec<Field>>, scope: &str, message: &[u8]) {
        let parts = wire_fields(message);
        // DescriptorProto.name = 1, .field = 2, .nested_type = 3
        let name = parts.iter().find(|(n, _)| *n == 1).map(|(_, w)| text(w));
        let full = format!("{scope}.{}", name.expect("a message type has a name"));
        let mut fields = Vec::new();
        for (n, part) in &parts {
            match (n, part) {
                (2, Wire::Bytes(field)) => {
                    // FieldDescriptorProto: name 1, number 3, label 4, type 5, type_name 6
                    let mut f = Field {
                        name: String::new(),
                        number: 0,
                        repeated: false,
                        kind: 0,
                        type_name: String::new(),
                    };
                    for (k, w) in wire_fields(field) {
                        match (k, &w) {
                            (1, _) => f.name = text(&w),
                            (3, Wire::Varint(v)) => f.number = *v,
                            (4, Wire::Varint(v)) => f.repeated = *v == 3,
                            (5, Wire::Varint(v)) => f.kind = *v,
                            (6, _) => f.type_name = text(&w),
                            _ => {}
                        }
                    }
                    fields.push(f);
                }
                (3, Wire::Bytes(nested)) => Self::add_type(types, &full, nested),
                _ => {}
            }
        }
        types.insert(full, fields);
    }

    /// Decodes `bytes` as the message type `type_name` (`.package.Name`) into
    /// a JSON object: every scalar field present (proto3 defaults filled in),
    /// repeated fields as arrays, absent sub-messages absent.
    fn decode(&self, type_name: &str, bytes: &[u8]) -> serde_json::Value {
        use serde_json::{json, Value};
        let fields = self
            .types
            .get(type_name)
            .unwrap_or_else(|| panic!("{type_name} is not in the descriptor"));
        let mut out = serde_json::Map::new();
        for f in fields {
            let default = match f.kind {
                _ if f.repeated => json!([]),
                8 => json!(false),
                9 | 12 => json!(""),
                11 => continue,
                _ => json!(0),
            };
            out.insert(f.name.clone(), default);
        }
        for (number, wire) in wire_fields(bytes) {
            let Some(f) = fields.iter().find(|f| f.number == number) else {
                continue;
            };
            let scalar = |w: &Wire| -> Value {
                match (f.kind, w) {
                    (1, Wire::Fixed64(v)) => json!(f64::from_bits(*v)),
                    (2, Wire::Fixed32(v)) => json!(f32::from_bits(*v)),
                    (6, Wire::Fixed64(v)) => json!(v),
                    (16, Wire::Fixed64(v)) => json!(*v as i64),
                    (7, Wire::Fixed32(v)) => json!(v),
                    (15, Wire::Fixed32(v)) => json!(*v as i32),
                    (8, Wire::Varint(v)) => json!(*v != 0),
                    (3 | 5 | 14, Wire::Varint(v)) => json!(*v as i64),
                    (4 | 13, Wire::Varint(v)) => json!(v),
                    (17 | 18, Wire::Varint(v)) => json!((*v >> 1) as i64 ^ -((*v & 1) as i64)),
                    (9, w) => json!(text(w)),
                    (11, Wire::Bytes(b)) => self.decode(&f.type_name, b),
                    (12, Wire::Bytes(b)) => json!(b.to_vec()),
                    (kind, _) => panic!("field {} of type {kind}: unexpected wire type", f.name),
                }
            };
            let packed = matches!(wire, Wire::Bytes(_)) && !matches!(f.kind, 9 | 11 | 12);
            let values: Vec<Value> = match (&wire, packed) {
                (Wire::Bytes(mut b), true) => {
                    let width = match f.kind {
                        1 | 6 | 16 => 8,
                        2 | 7 | 15 => 4,
                        _ => 0,
                    };
                    let mut items = Vec::new();
                    while !b.is_empty() {
                        let w = match width {
                            8 => Wire::Fixed64(fixed_le(&mut b, 8)),
                            4 => Wire::Fixed32(fixed_le(&mut b, 4) as u32),
                            _ => Wire::Varint(varint(&mut b)),
                        };
                        items.push(scalar(&w));
                    }
                    items
                }
                _ => vec![scalar(&wire)],
            };
            if f.repeated {
                let list = out.get_mut(&f.name).unwrap().as_array_mut().unwrap();
                list.extend(values);
            } else {
                // The last value of a non-repeated field wins.
                out.insert(f.name.clone(), values.into_iter().last().unwrap());
            }
        }
        Value::Object(out)
    }
}

/// Reads an `n`-byte little-endian number.
fn fixed_le(b: &mut &[u8], n: usize) -> u64 {
    assert!(b.len() >= n, "truncated fixed-width field");
    let (head, rest) = b.split_at(n);
    *b = rest;
    head.iter()
        .rev()
        .fold(0, |acc, &byte| (acc << 8) | u64::from(byte))
}

/// Lines of a file after its header (CSV) or all of them (JSONL).
fn data_lines(path: &Path, header: bool) -> Vec<String> {
    read(path)
        .lines()
        .skip(usize::from(header))
        .map(str::to_string)
        .collect()
}

#[test]
fn planar_sim_gets_six_figures_and_a_log_with_every_recorded_tick() {
    let dir = tmp();
    let out = dir.path().join("run");
    // 4 s at dt = 0.01 recorded every 2nd tick: ticks 0, 2, ..., 400 = 201 rows,
    // recorded at 50 Hz, so the log's scene keeps every one of them.
    let o = swarm(
        &[
            "sim",
            "paper-triangle",
            "--duration",
            "4",
            "--record-every",
            "2",
            "--out",
            &arg(&out),
        ],
        WATCHDOG,
    );
    o.ok();
    assert!(
        o.stdout.contains("figures        6 PNG + run.mcap"),
        "{}",
        o.stdout
    );
    for f in FIGURES {
        assert_figure(&out.join(f), 1600, 1200);
    }
    let rows = data_lines(&out.join("trajectory.csv"), true);
    assert_eq!(rows.len(), 201 * 6);

    let log = read_log(&out.join("run.mcap"));
    let mut expected: Vec<String> = vec![
        "/events".into(),
        "/metrics".into(),
        "/navigator/pose".into(),
        "/swarm/scene".into(),
    ];
    for i in 0..6 {
        expected.push(format!("/agents/{i}/command"));
        expected.push(format!("/agents/{i}/pose"));
    }
    expected.sort();
    let topics: Vec<String> = log.schemas.keys().cloned().collect();
    assert_eq!(topics, expected);
    let schema = |topic: &str| log.schemas[topic].clone();
    let json = |name: &str| (name.to_string(), "jsonschema".into(), "json".into());
    let protobuf = |name: &str| (name.to_string(), "protobuf".into(), "protobuf".into());
    assert_eq!(schema("/swarm/scene"), protobuf("foxglove.SceneUpdate"));
    assert_eq!(schema("/navigator/pose"), protobuf("foxglove.PoseInFrame"));
    assert_eq!(schema("/agents/3/pose"), protobuf("foxglove.PoseInFrame"));
    assert_eq!(schema("/agents/3/command"), json("swarm.AgentCommand"));
    assert_eq!(schema("/metrics"), json("swarm.Metrics"));
    assert_eq!(schema("/events"), json("swarm.Event"));

    let count = |topic: &str| log.messages[topic].len();
    assert_eq!(count("/swarm/scene"), 201);
    assert_eq!(count("/navigator/pose"), 201);
    assert_eq!(count("/metrics"), 201);
    let per_agent: usize = (0..6)
        .map(|i| count(&format!("/agents/{i}/pose")) + count(&format!("/agents/{i}/command")))
        .sum();
    assert_eq!(per_agent, 2 * 201 * 6, "poses and commands: ticks x agents");
    let events = data_lines(&out.join("events.jsonl"), false);
    assert!(
        !events.is_empty(),
        "the paper start is disconnected at t = 0"
    );
    assert_eq!(count("/events"), events.len());
    assert!(
        log.log_times.windows(2).all(|w| w[0] <= w[1]),
        "log times ascend"
    );
    assert_eq!(*log.log_times.last().unwrap(), 4_000_000_000);

    // The last pose of agent 5 is the last trajectory row of agent 5.
    let last: Vec<f64> = rows
        .last()
        .unwrap()
        .split(',')
        .map(|f| f.parse().unwrap())
        .collect();
    assert_eq!(last[2], 5.0, "last row is agent 5");
    let pose = log.messages["/agents/5/pose"].last().unwrap();
    assert_eq!(pose["frame_id"], "world");
    let p = &pose["pose"]["position"];
    assert_eq!(
        [p["x"].as_f64(), p["y"].as_f64(), p["z"].as_f64()],
        [Some(last[3]), Some(last[4]), Some(last[5])]
    );
    assert_eq!(pose["timestamp"]["seconds"], 4);
    assert_eq!(pose["timestamp"]["nanos"], 0);
    // A planar pose turns +x about z onto the velocity: (cos, sin) of the
    // heading angle theta = 2 atan2(q_z, q_w) is v / |v|.
    let q = &pose["pose"]["orientation"];
    let (qz, qw) = (q["z"].as_f64().unwrap(), q["w"].as_f64().unwrap());
    let theta = 2.0 * qz.atan2(qw);
    let speed = last[6].hypot(last[7]);
    assert!(speed > 0.1, "the triangle still moves at t = 4 s");
    assert!((theta.cos() - last[6] / speed).abs() < 1e-9);
    assert!((theta.sin() - last[7] / speed).abs() < 1e-9);
    // The navigator's last pose is reference.csv's last row.
    let reference: Vec<f64> = data_lines(&out.join("reference.csv"), true)
        .last()
        .unwrap()
        .split(',')
        .map(|f| f.parse().unwrap())
        .collect();
    let x = &log.messages["/navigator/pose"].last().unwrap()["pose"]["position"];
    assert_eq!(
        [x["x"].as_f64(), x["y"].as_f64(), x["z"].as_f64()],
        [Some(reference[2]), Some(reference[3]), Some(reference[4])]
    );
    let scene = log.messages["/swarm/scene"].last().unwrap();
    let agents = &scene["entities"][0];
    assert_eq!(agents["id"], "agents");
    assert_eq!(agents["spheres"].as_array().unwrap().len(), 6);
    assert_eq!(agents["spheres"][0]["size"]["x"], 6.0, "diameter 2 r_in");
}

#[test]
fn spatial_sim_gets_projections_and_logs_its_contacts() {
    let dir = tmp();
    let out = dir.path().join("run");
    // cube-figure-eight's random start brings agents into contact within 3 s.
    swarm(
        &[
            "sim",
            "cube-figure-eight",
            "--duration",
            "3",
            "--record-every",
            "2",
            "--out",
            &arg(&out),
        ],
        WATCHDOG,
    )
    .ok();
    for f in FIGURES {
        assert_figure(&out.join(f), 1600, 1200);
    }
    let log = read_log(&out.join("run.mcap"));
    // Ticks 0, 2, ..., 300 = 151 recorded ticks of 8 agents.
    assert_eq!(log.messages["/swarm/scene"].len(), 151);
    for i in 0..8 {
        assert_eq!(log.messages[&format!("/agents/{i}/pose")].len(), 151);
        assert_eq!(log.messages[&format!("/agents/{i}/command")].len(), 151);
    }
    assert!(!log.messages.contains_key("/agents/8/pose"));
    let heights: Vec<f64> = log.messages["/agents/0/pose"]
        .iter()
        .map(|m| m["pose"]["position"]["z"].as_f64().unwrap())
        .collect();
    assert!(
        heights.iter().any(|z| z.abs() > 1.0),
        "a 3-D run moves along z"
    );
    let summary = tests::json(&out.join("summary.json"));
    let contacts = summary["collisions"].as_u64().unwrap();
    assert!(contacts > 0, "this start has contacts");
    let logged = log.messages["/events"]
        .iter()
        .filter(|e| e["kind"] == "contact")
        .count();
    assert_eq!(logged as u64, contacts);
}

#[test]
fn no_plots_and_no_mcap_leave_out_what_they_say() {
    let dir = tmp();
    let bare = dir.path().join("bare");
    let o = swarm(
        &[
            "sim",
            "paper-triangle",
            "--duration",
            "1",
            "--no-plots",
            "--out",
            &arg(&bare),
        ],
        WATCHDOG,
    );
    o.ok();
    assert!(!o.stdout.contains("figures"), "{}", o.stdout);
    let pngs = std::fs::read_dir(&bare)
        .unwrap()
        .filter(|e| {
            let name = e.as_ref().unwrap().file_name();
            let name = name.to_string_lossy();
            name.ends_with(".png") || name.ends_with(".mcap")
        })
        .count();
    assert_eq!(pngs, 0);

    let figures_only = dir.path().join("figures");
    swarm(
        &[
            "sim",
            "paper-triangle",
            "--duration",
            "1",
            "--no-mcap",
            "--out",
            &arg(&figures_only),
        ],
        WATCHDOG,
    )
    .ok();
    assert!(figures_only.join("distances.png").is_file());
    assert!(!figures_only.join("run.mcap").exists());

    // `swarm plot` makes them later, the log included.
    let o = swarm(&["plot", &arg(&bare)], WATCHDOG);
    o.ok();
    assert_eq!(o.stdout.lines().count(), 7, "6 figures and the log");
    assert_figure(&bare.join("energy.png"), 1600, 1200);
    assert!(read_log(&bare.join("run.mcap")).messages["/metrics"].len() == 101);
}

#[test]
fn multi_process_run_gets_its_figures_and_log() {
    let dir = tmp();
    let out = dir.path().join("run");
    let id = run_id("plots");
    let o = swarm(
        &[
            "run",
            "paper-triangle",
            "--duration",
            "1",
            "--run-id",
            &id,
            "--out",
            &arg(&out),
        ],
        WATCHDOG,
    );
    o.ok();
    assert_clean(&id);
    assert!(
        o.stdout.contains("figures        6 PNG + run.mcap"),
        "{}",
        o.stdout
    );
    assert_figure(&out.join("trajectories.png"), 1600, 1200);
    let log = read_log(&out.join("run.mcap"));
    assert_eq!(log.messages["/metrics"].len(), 101);
    assert_eq!(log.messages["/navigator/pose"].len(), 101);
    // 101 ticks at 100 Hz thinned to 50 Hz: ticks 0, 2, ..., 100.
    assert_eq!(log.messages["/agents/0/pose"].len(), 51);
}

#[test]
fn report_compares_paper_runs_with_the_paper() {
    let dir = tmp();
    let out = dir.path().join("triangle");
    sim_folder(&out, "paper-triangle", &[]);
    let o = swarm(&["report", &arg(&out)], WATCHDOG);
    o.ok();
    let text = &o.stdout;
    for line in [
        "paper-triangle [sim]: 6 agents, 2-D, 10000 ticks of dt = 0.01 s (100 s)",
        "Compared with Qiao et al. (Drones 2022), Section 4.1",
        "  match    setup: 6 agents, r_in = 3, r_out = 5, R = 10, k = 0.02",
        "  match    no collision, d_min > 2 r_in = 6 m (Fig. 7): d_min = 6.708 m",
        "  match    formation reached (Fig. 7): final pair distances take the values 8.000, 13.856, 16.000 m",
        "13.68 is a slip in the paper",
        "  match    velocities track v_r (Fig. 8)",
        "  match    control inputs settle to the navigator's f_r",
        "  match    connected once formed, Laplacian rank 5 (Fig. 10): final rank 5, rank 5 from t = 1.60 s on",
        "  note     not given by the paper, so chosen here (docs/model.md, Scenarios): h = 0.9, dt = 0.01 s, duration 100 s",
    ] {
        assert!(text.contains(line), "missing `{line}` in\n{text}");
    }
    assert!(!text.contains("DIFFERS"), "{text}");

    let out = dir.path().join("hexagon");
    sim_folder(&out, "paper-hexagon-no-potential", &[]);
    let o = swarm(&["report", &arg(&out)], WATCHDOG);
    o.ok();
    assert!(
        o.stdout
            .contains("  match    agents collide without u_po, d_min < 2 r_in = 6 m (Fig. 12a)"),
        "{}",
        o.stdout
    );

    // A changed parameter is named as a difference from the paper.
    let out = dir.path().join("changed");
    sim_folder(
        &out,
        "paper-triangle",
        &["--duration", "2", "--set", "control.k=0.05"],
    );
    let o = swarm(&["report", &arg(&out)], WATCHDOG);
    o.ok();
    assert!(
        o.stdout
            .contains("  DIFFERS  setup changed from the paper: k = 0.05 (paper: 0.02)"),
        "{}",
        o.stdout
    );
}

#[test]
fn report_of_another_scenario_says_there_is_nothing_to_compare() {
    let dir = tmp();
    let out = dir.path().join("run");
    sim_folder(&out, "octahedron-helix", &["--duration", "1"]);
    let o = swarm(&["report", &arg(&out)], WATCHDOG);
    o.ok();
    assert!(
        o.stdout
            .contains("no comparison: `octahedron-helix` is not one of the paper's scenarios"),
        "{}",
        o.stdout
    );
}

#[test]
fn torn_run_without_summary_still_plots_and_reports() {
    let dir = tmp();
    let out = dir.path().join("run");
    sim_folder(&out, "paper-triangle", &["--duration", "2"]);
    // What a killed writer leaves: no summary, a last line cut in half.
    std::fs::remove_file(out.join("summary.json")).unwrap();
    for file in ["trajectory.csv", "metrics.csv"] {
        let path = out.join(file);
        let text = read(&path);
        std::fs::write(&path, &text[..text.len() - 9]).unwrap();
    }
    let o = swarm(&["plot", &arg(&out)], WATCHDOG);
    o.ok();
    assert!(o.stderr.contains("torn last line"), "{}", o.stderr);
    assert_figure(&out.join("distances.png"), 1600, 1200);
    // The torn tick (200) is dropped from the log: ticks 0..199 remain.
    let log = read_log(&out.join("run.mcap"));
    assert_eq!(log.messages["/metrics"].len(), 200);

    let o = swarm(&["report", &arg(&out)], WATCHDOG);
    o.ok();
    assert!(o.stdout.contains("no summary.json"), "{}", o.stdout);
    assert!(
        o.stdout
            .contains("  note     the run stopped early (t = 1.99 s)"),
        "{}",
        o.stdout
    );
}

#[test]
fn plot_and_report_of_a_missing_folder_exit_2_naming_it() {
    let dir = tmp();
    let missing = dir.path().join("no-such-run");
    for command in ["plot", "report"] {
        let o = swarm(&[command, &arg(&missing)], WATCHDOG);
        o.expect_code(2);
        assert!(
            o.stderr
                .contains(&format!("run folder {} does not exist", missing.display())),
            "{}",
            o.stderr
        );
    }
    // A folder that is not a run folder.
    let o = swarm(&["plot", &arg(dir.path())], WATCHDOG);
    o.expect_code(2);
    assert!(
        o.stderr
            .contains("is not a run folder: it has no trajectory.csv"),
        "{}",
        o.stderr
    );
    // A malformed line names the file and line.
    let out = dir.path().join("run");
    sim_folder(&out, "paper-triangle", &["--duration", "1"]);
    let path = out.join("trajectory.csv");
    let text = read(&path).replacen("\n0,0,3,", "\n0,0,3,oops", 1);
    std::fs::write(&path, text).unwrap();
    let o = swarm(&["plot", &arg(&out)], WATCHDOG);
    o.expect_code(2);
    assert!(o.stderr.contains("trajectory.csv:5:"), "{}", o.stderr);
    assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
}

#[test]
fn sweep_draws_its_contact_rate_and_d_min_distribution() {
    let dir = tmp();
    let out = dir.path().join("sweep");
    let o = swarm(
        &[
            "sweep",
            "paper-triangle",
            "--seeds",
            "6",
            "--duration",
            "5",
            "--out",
            &arg(&out),
        ],
        WATCHDOG,
    );
    o.ok();
    assert!(
        o.stdout
            .contains(&format!("figure: {}", out.join("sweep.png").display())),
        "{}",
        o.stdout
    );
    assert_figure(&out.join("sweep.png"), 1600, 1200);
}

#[test]
fn report_falls_back_to_the_files_when_the_summary_holds_a_null() {
    let dir = tmp();
    let out = dir.path().join("run");
    sim_folder(&out, "paper-triangle", &["--duration", "2"]);
    // summary.json writes a non-finite figure as null.
    let path = out.join("summary.json");
    let mut summary = tests::json(&path);
    summary["energy_initial"] = serde_json::Value::Null;
    std::fs::write(&path, summary.to_string()).unwrap();
    let o = swarm(&["report", &arg(&out)], WATCHDOG);
    o.ok();
    assert!(
        o.stdout.contains("summary.json does not read as a summary"),
        "{}",
        o.stdout
    );
    assert!(
        o.stdout
            .contains("  recorded       201 ticks to t = 2.00 s of 6 agents"),
        "{}",
        o.stdout
    );
    assert!(!o.stdout.contains("stopped early"), "{}", o.stdout);
    assert!(
        o.stdout
            .contains("  match    no collision, d_min > 2 r_in = 6 m"),
        "{}",
        o.stdout
    );
}
