//! The test that keeps docs/wire.md true: it reads the page's type and service tables
//! and asserts every type name, size, alignment, field offset and service name against
//! the Rust definitions.

use super::{
    Clock, Command, GroupPerceptionHeader, NeighbourSample, PerceptionHeader, PerceptionRecord,
    Reference,
};
use crate::names::ServiceNames;
use iceoryx2::prelude::ZeroCopySend;
use std::collections::BTreeMap;
use std::mem::{align_of, align_of_val, offset_of, size_of, size_of_val};

const PAGE: &str = include_str!("../../../docs/wire.md");

/// One row of a field table: (name, type, offset, size, alignment).
type Field = (String, String, usize, usize, usize);

/// A `### \`Type\`` section of the page: type name, size, alignment, fields.
#[derive(Debug, Default)]
struct Documented {
    type_name: String,
    size: usize,
    align: usize,
    fields: Vec<Field>,
}

fn number(s: &str) -> usize {
    s.trim()
        .parse()
        .unwrap_or_else(|_| panic!("docs/wire.md: `{s}` is not a number"))
}

/// Every `### \`Name\`` section with its header line and field table.
fn documented_types() -> BTreeMap<String, Documented> {
    let mut out = BTreeMap::new();
    let mut current: Option<String> = None;
    for line in PAGE.lines() {
        if let Some(rest) = line.strip_prefix("### `") {
            let name = rest.trim_end_matches('`').to_string();
            out.insert(name.clone(), Documented::default());
            current = Some(name);
            continue;
        }
        if line.starts_with("## ") || line.starts_with("### ") {
            current = None;
        }
        let Some(d) = current.as_ref().and_then(|c| out.get_mut(c)) else {
            continue;
        };
        if let Some(rest) = line.strip_prefix("type name `") {
            // type name `swarm.X.vN`, size S, alignment A
            let (name, rest) = rest.split_once('`').expect("closing backtick");
            d.type_name = name.to_string();
            let size = rest.split("size ").nth(1).expect("size").split(',').next();
            d.size = number(size.expect("size value"));
            d.align = number(rest.split("alignment ").nth(1).expect("alignment"));
        } else if line.starts_with("| `") {
            let cols: Vec<&str> = line.split('|').map(str::trim).collect();
            // "", field, type, offset, size, alignment, meaning, ""
            d.fields.push((
                cols[1].trim_matches('`').to_string(),
                cols[2].to_string(),
                number(cols[3]),
                number(cols[4]),
                number(cols[5]),
            ));
        }
    }
    out
}

/// The Rust side of one type: its type name, size, alignment and fields.
macro_rules! actual {
    ($t:ty, [$($f:ident),* $(,)?]) => {{
        let v = <$t>::default();
        let fields: Vec<Field> = vec![$((
            stringify!($f).to_string(),
            short_type(std::any::type_name_of_val(&v.$f)),
            offset_of!($t, $f),
            size_of_val(&v.$f),
            align_of_val(&v.$f),
        )),*];
        // SAFETY: type_name only returns the `#[type_name]` string.
        let name = unsafe { <$t as ZeroCopySend>::type_name() };
        (name.to_string(), size_of::<$t>(), align_of::<$t>(), fields)
    }};
}

/// `contract::wire::navigator_to_agent::Reference` -> `Reference`; `[f64; 3]` stays.
fn short_type(t: &str) -> String {
    t.rsplit("::").next().unwrap_or(t).to_string()
}

#[test]
fn the_pages_type_tables_are_the_rust_layouts() {
    let docs = documented_types();
    let actual = [
        (
            "PerceptionHeader",
            actual!(
                PerceptionHeader,
                [
                    tick,
                    agent,
                    neighbours,
                    x,
                    v,
                    reference,
                    published_ns,
                    tick_start_ns
                ]
            ),
        ),
        (
            "NeighbourSample",
            actual!(NeighbourSample, [id, _reserved, rel_x, rel_v]),
        ),
        (
            "GroupPerceptionHeader",
            actual!(
                GroupPerceptionHeader,
                [tick, first, agents, reference, published_ns, tick_start_ns]
            ),
        ),
        (
            "PerceptionRecord",
            actual!(PerceptionRecord, [id, neighbours, x, v]),
        ),
        ("Reference", actual!(Reference, [tick, x, v, f])),
        (
            "Command",
            actual!(
                Command,
                [
                    tick,
                    agent,
                    active,
                    infeasible,
                    u,
                    correction,
                    perception_published_ns,
                    received_ns,
                    sent_ns
                ]
            ),
        ),
        ("Clock", actual!(Clock, [tick, last_tick, stop, _reserved])),
    ];
    assert_eq!(
        docs.keys().cloned().collect::<Vec<_>>(),
        {
            let mut v: Vec<String> = actual.iter().map(|(n, _)| n.to_string()).collect();
            v.sort();
            v
        },
        "docs/wire.md documents exactly the wire types"
    );
    for (name, (type_name, size, align, fields)) in &actual {
        let d = &docs[*name];
        assert_eq!(&d.type_name, type_name, "{name}: type name");
        assert_eq!(d.size, *size, "{name}: size");
        assert_eq!(d.align, *align, "{name}: alignment");
        assert_eq!(
            &d.fields, fields,
            "{name}: fields (name, type, offset, size, alignment)"
        );
        // No padding anywhere: a foreign implementation may lay fields end to end.
        let mut end = 0;
        for (f, _, off, sz, _) in fields {
            assert_eq!(*off, end, "{name}.{f}: padding before it");
            end = off + sz;
        }
        assert_eq!(end, *size, "{name}: padding at the end");
    }
}

#[test]
fn the_pages_service_table_names_every_service_of_a_run() {
    let n = ServiceNames::new("ID");
    let built: Vec<String> = vec![
        n.perception(7).replace("/7/", "/<i>/"),
        n.group_perception(7).replace("/7/", "/<a>/"),
        n.agent_wake(7).replace("/7/", "/<i>/"),
        n.commands(),
        n.group_commands(),
        n.world_wake(),
        n.world_wake_external(),
        n.clock(),
        n.reference(),
        n.navigator_wake(),
    ]
    .into_iter()
    .map(|s| s.replace("swarm/ID/", "swarm/<ID>/"))
    .collect();
    let start = PAGE.find("## 2. Services").expect("a Services section");
    let section = &PAGE[start..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |e| e + 3)];
    let table: Vec<String> = section
        .lines()
        .filter_map(|l| l.strip_prefix("| `swarm/"))
        .map(|l| format!("swarm/{}", l.split('`').next().unwrap_or("")))
        .collect();
    assert_eq!(
        table, built,
        "docs/wire.md's service table and contract::names"
    );
}
