//! The per-run iceoryx2 config: every file of run `<id>` starts with
//! `iox2_swarm_<id>_`, so runs never meet and a crashed run's files are known by name.
//! A run spread over hosts (`swarm run --hosts`) has one iceoryx2 domain per host:
//! domain 0 is the one above, domain `h` adds `h<h>_` to the prefix and keeps its static
//! files under its own root, so two hosts' processes on one machine never meet either.

use crate::error::{InvalidRunId, NodeError};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use std::sync::atomic::{AtomicU32, Ordering};

/// The file-name prefix of every iceoryx2 file of the swarm's runs.
pub const SWARM_PREFIX: &str = "iox2_swarm_";

/// A run id: 1-40 characters of `[a-z0-9-]` (no `_`, which ends it in file names).
pub fn check_run_id(id: &str) -> Result<(), InvalidRunId> {
    if id.is_empty()
        || id.len() > 40
        || !id
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-')
    {
        return Err(InvalidRunId { id: id.to_string() });
    }
    Ok(())
}

/// A fresh run id from the pid and the clock.
pub fn new_run_id() -> String {
    let ns = crate::time::mono_ns();
    format!("r{}-{:x}", std::process::id(), ns & 0xffff_ffff)
}

/// The file prefix of run `id` (of its domain 0; every domain's starts with it).
pub fn run_prefix(id: &str) -> String {
    format!("{SWARM_PREFIX}{id}_")
}

/// The file prefix of run `id` in iceoryx2 domain `domain`.
pub fn domain_prefix(id: &str, domain: u32) -> String {
    match domain {
        0 => run_prefix(id),
        d => format!("{}h{d}_", run_prefix(id)),
    }
}

/// The domain of this process's nodes (0 unless [`set_domain`] was called).
static DOMAIN: AtomicU32 = AtomicU32::new(0);

/// Put this process's nodes ([`create_node`], [`run_config`]) into domain `domain`: set
/// once at start (`--domain`), before any node exists.
pub fn set_domain(domain: u32) {
    DOMAIN.store(domain, Ordering::Relaxed);
}

/// The domain [`set_domain`] chose.
pub fn domain() -> u32 {
    DOMAIN.load(Ordering::Relaxed)
}

/// The iceoryx2 config of run `id` in this process's domain (defaults otherwise; no
/// config file is read).
pub fn run_config(id: &str) -> Result<Config, InvalidRunId> {
    domain_config(id, domain())
}

/// The iceoryx2 config of run `id` in domain `domain`.
pub fn domain_config(id: &str, domain: u32) -> Result<Config, InvalidRunId> {
    check_run_id(id)?;
    let mut c = Config::default();
    // A checked id is at most 40 characters of [a-z0-9-]: always a valid file name.
    c.global.prefix = FileName::new(domain_prefix(id, domain).as_bytes())
        .map_err(|_| InvalidRunId { id: id.to_string() })?;
    c.global.set_root_path(&domain_root(domain));
    Ok(c)
}

/// The iceoryx2 config of run `id` ([`run_config`]) as the TOML iceoryx2 0.10 reads
/// (`Config::from_file`, and the `config/iceoryx2.toml` that its tools pick up in their
/// working directory), serialized the way `iox2 config show current` prints one.
pub fn run_config_toml(id: &str) -> anyhow::Result<String> {
    let cfg = run_config(id)?;
    toml::to_string_pretty(&cfg)
        .map_err(|e| anyhow::anyhow!("writing the iceoryx2 config of run {id} as TOML: {e}"))
}

/// Where iceoryx2 keeps the static files of the run's services and nodes: on tmpfs.
/// iceoryx2's default, `/tmp/iceoryx2/`, is on disk here, and it fsyncs every service's
/// static config as it creates it: measured (perf, a 384-agent start) as most of the
/// world's 14 s of service creation.
pub const ROOT_PATH: &str = "/dev/shm/iceoryx2/";

fn domain_root(domain: u32) -> Path {
    let root = match domain {
        0 => ROOT_PATH.to_string(),
        d => format!("{ROOT_PATH}h{d}/"),
    };
    Path::new(root.as_bytes()).expect("a valid absolute path")
}

/// Quiet iceoryx2's own logger: its warnings on expected retries are noise.
pub fn quiet_iceoryx() {
    set_log_level(LogLevel::Error);
}

/// A node of run `id` in this process's domain. Signals are ours to handle (see
/// [`crate::signals`]).
pub fn create_node(id: &str, name: &str) -> Result<Node<crate::Ipc>, NodeError> {
    create_node_in(id, name, domain())
}

/// A node of run `id` in domain `domain` (a link has one in each of two domains).
pub fn create_node_in(id: &str, name: &str, domain: u32) -> Result<Node<crate::Ipc>, NodeError> {
    create_node_of::<crate::Ipc>(id, name, domain)
}

/// A node of service type `S` (the runtime's [`crate::Ipc`], or [`crate::Standard`] for
/// the events of processes outside it).
pub fn create_node_of<S: iceoryx2::service::Service>(
    id: &str,
    name: &str,
    domain: u32,
) -> Result<Node<S>, NodeError> {
    let cfg = domain_config(id, domain)?;
    let node_name = NodeName::new(name).map_err(|cause| NodeError::InvalidName {
        node: name.to_string(),
        cause,
    })?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<S>()
        .map_err(|cause| NodeError::new(name, id, cause))
}

/// How many nodes of `node`'s run are alive besides `node` itself (a node that cannot
/// be inspected counts as alive). `None` if the nodes cannot be listed.
pub fn other_live_nodes<S: iceoryx2::service::Service>(node: &Node<S>) -> Option<usize> {
    let me = *node.id();
    let mut live = 0;
    Node::<S>::list(node.config(), |state| {
        match &state {
            NodeState::Alive(view) if *view.id() == me => {}
            NodeState::Alive(_) | NodeState::Inaccessible(_) | NodeState::Undefined(_) => live += 1,
            NodeState::Dead(_) => {}
        }
        CallbackProgression::Continue
    })
    .ok()?;
    Some(live)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::services::{self, Create, Open, Sizing};
    use contract::names::ServiceNames;

    #[test]
    fn the_run_config_toml_reads_back_as_the_run_config() {
        let id = format!("cfg-{}", std::process::id());
        let text = run_config_toml(&id).unwrap();
        assert!(
            text.contains(&format!("prefix = \"iox2_swarm_{id}_\"")),
            "{text}"
        );
        assert!(
            text.contains("root-path = \"/dev/shm/iceoryx2/\""),
            "{text}"
        );
        // Read back by iceoryx2 itself, from a file, as its tools do.
        let path = std::env::temp_dir().join(format!("swarm-{id}-iceoryx2.toml"));
        std::fs::write(&path, &text).unwrap();
        let file = FilePath::new(path.to_str().unwrap().as_bytes()).unwrap();
        let read = Config::from_file(&file);
        std::fs::remove_file(&path).unwrap();
        assert_eq!(read.unwrap(), run_config(&id).unwrap());
        assert!(run_config_toml("Bad_Id").is_err());
    }

    #[test]
    fn two_domains_of_one_run_never_meet_and_share_the_run_prefix() {
        let id = format!("u-domains-{}", std::process::id());
        let names = ServiceNames::new(&id);
        let sz = Sizing::new(2);
        assert_eq!(domain_prefix(&id, 0), run_prefix(&id));
        assert_eq!(domain_prefix(&id, 2), format!("{}h2_", run_prefix(&id)));
        {
            let home = create_node_in(&id, "home", 0).unwrap();
            let _clock = services::clock(&home, &names, sz, Create).unwrap();
            let far = create_node_in(&id, "far", 1).unwrap();
            match services::clock(&far, &names, sz, Open) {
                Err(crate::error::OpenError::NotYetCreated { .. }) => {}
                other => panic!("domain 1 must not see domain 0's clock: {other:?}"),
            }
            // The same service name is free to be created in domain 1.
            let _far_clock = services::clock(&far, &names, sz, Create).unwrap();
            let files = crate::clean::shm_files_of_run(&id);
            let far_prefix = domain_prefix(&id, 1);
            assert!(
                files.iter().any(|f| f
                    .file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with(&far_prefix))),
                "domain 1's files are the run's: {files:?}"
            );
        }
        crate::clean::clean_run(&id).unwrap();
        assert_eq!(
            crate::clean::shm_files_of_run(&id),
            Vec::<std::path::PathBuf>::new()
        );
    }
}
