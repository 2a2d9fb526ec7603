//! The Foxglove layout in the repo (`docs/foxglove-layout.json`) fits what is
//! written: every panel of the layout tree is configured (and every configured
//! panel placed), and every topic and message field it shows is one that
//! `run.mcap` or the live server publishes, with that field in its schema.

use serde_json::Value;
use std::collections::BTreeSet;
use viz::run_log::{
    event_schema, metrics_schema, EVENTS_TOPIC, METRICS_TOPIC, NAVIGATOR_TOPIC, SCENE_TOPIC,
};

fn layout() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/foxglove-layout.json");
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The panel ids at the leaves of a layout tree.
fn leaves(node: &Value, out: &mut BTreeSet<String>) {
    match node {
        Value::String(id) => {
            out.insert(id.clone());
        }
        Value::Object(split) => {
            assert!(
                matches!(split["direction"].as_str(), Some("row" | "column")),
                "{split:?}"
            );
            leaves(&split["first"], out);
            leaves(&split["second"], out);
        }
        other => panic!("not a layout node: {other}"),
    }
}

/// The status topic and its schema's fields (live only).
fn status() -> (&'static str, Value) {
    #[cfg(feature = "live")]
    return (viz::live::STATUS_TOPIC, viz::live::status_schema());
    #[cfg(not(feature = "live"))]
    return ("/swarm/status", Value::Null);
}

#[test]
fn the_layout_shows_what_the_log_and_the_live_view_publish() {
    let l = layout();
    let config = l["configById"].as_object().expect("configById");
    let mut placed = BTreeSet::new();
    leaves(&l["layout"], &mut placed);
    let configured: BTreeSet<String> = config.keys().cloned().collect();
    assert_eq!(placed, configured, "panels placed vs configured");
    let kinds: BTreeSet<&str> = configured
        .iter()
        .map(|id| id.split('!').next().unwrap())
        .collect();
    assert_eq!(
        kinds,
        BTreeSet::from(["3D", "Plot", "RawMessages", "StateTransitions"])
    );

    let (status_topic, status_schema) = status();
    let fields = |topic: &str| -> Option<Value> {
        match topic {
            t if t == METRICS_TOPIC => Some(metrics_schema()),
            t if t == EVENTS_TOPIC => Some(event_schema()),
            t if t == status_topic => Some(status_schema.clone()),
            _ => None,
        }
    };
    let mut shown = BTreeSet::new();
    for (id, panel) in config {
        // Message paths `/topic.field` of plots and state transitions.
        for path in panel["paths"].as_array().into_iter().flatten() {
            let value = path["value"].as_str().unwrap();
            let (topic, field) = value.split_once('.').expect("a /topic.field path");
            shown.insert(topic.to_string());
            let schema = fields(topic).unwrap_or_else(|| panic!("{id}: unknown topic {topic}"));
            if !schema.is_null() {
                assert!(
                    schema["properties"].get(field).is_some(),
                    "{id}: {topic} has no field {field}"
                );
            }
        }
        if let Some(topic) = panel["topicPath"].as_str() {
            assert!(fields(topic).is_some(), "{id}: unknown topic {topic}");
            shown.insert(topic.to_string());
        }
        for topic in panel["topics"]
            .as_object()
            .into_iter()
            .flatten()
            .map(|t| t.0)
        {
            assert!(
                [SCENE_TOPIC, NAVIGATOR_TOPIC].contains(&topic.as_str()),
                "{id}: the 3-D panel shows {topic}"
            );
            shown.insert(topic.clone());
        }
    }
    // The scene, distances, energy, rank and the events are all on screen.
    for topic in [SCENE_TOPIC, METRICS_TOPIC, EVENTS_TOPIC] {
        assert!(shown.contains(topic), "{topic} is not shown: {shown:?}");
    }
    let paths: Vec<&str> = config
        .values()
        .flat_map(|p| p["paths"].as_array().into_iter().flatten())
        .map(|p| p["value"].as_str().unwrap())
        .collect();
    for wanted in [
        "/metrics.min_distance",
        "/metrics.energy",
        "/metrics.laplacian_rank",
        "/events.kind",
    ] {
        assert!(paths.contains(&wanted), "{wanted} not plotted: {paths:?}");
    }
}
