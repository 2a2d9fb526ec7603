//! Cleanup of runs' iceoryx2 resources: dead nodes of crashed processes, and once
//! no process of a run is alive, every file carrying the run's prefix (in /dev/shm,
//! which holds the services' static files under `crate::node::ROOT_PATH`, and under
//! /tmp/iceoryx2, where earlier versions kept them), the machine-wide management file included.

use crate::error::ListError;
use crate::node::{run_config, run_prefix, SWARM_PREFIX};
use crate::Ipc;
use iceoryx2::prelude::*;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

const SHM: &str = "/dev/shm";
/// iceoryx2's default root, where runs of earlier versions left their static files.
const IOX_ROOT: &str = "/tmp/iceoryx2";

/// What a cleanup found and did.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct CleanReport {
    pub run_id: String,
    pub alive_nodes: usize,
    pub dead_nodes_removed: usize,
    pub files_removed: usize,
}

impl std::fmt::Display for CleanReport {
    /// `run <id>: removed <d> dead node(s) and <f> file(s)[; <a> node(s) alive, left running]`
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "run {}: removed {} dead node(s) and {} file(s)",
            self.run_id, self.dead_nodes_removed, self.files_removed
        )?;
        if self.alive_nodes > 0 {
            write!(f, "; {} node(s) alive, left running", self.alive_nodes)?;
        }
        Ok(())
    }
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        match e.file_type() {
            Ok(t) if t.is_dir() => walk(&p, out),
            Ok(_) => out.push(p),
            Err(_) => {}
        }
    }
}

/// Every file of the swarm's runs (or of one prefix) in /dev/shm and /tmp/iceoryx2.
pub fn files_with_prefix(prefix: &str) -> Vec<PathBuf> {
    let mut all = Vec::new();
    walk(Path::new(SHM), &mut all);
    walk(Path::new(IOX_ROOT), &mut all);
    all.retain(|p| {
        p.file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with(prefix))
    });
    all.sort();
    all
}

/// Files of run `id` in /dev/shm only (what users see).
pub fn shm_files_of_run(id: &str) -> Vec<PathBuf> {
    let prefix = run_prefix(id);
    files_with_prefix(&prefix)
        .into_iter()
        .filter(|p| p.starts_with(SHM))
        .collect()
}

/// The run ids that have files on this machine.
pub fn runs_on_disk() -> BTreeSet<String> {
    files_with_prefix(SWARM_PREFIX)
        .iter()
        .filter_map(|p| {
            p.file_name()?
                .to_str()?
                .strip_prefix(SWARM_PREFIX)?
                .split('_')
                .next()
                .map(str::to_string)
        })
        .filter(|id| crate::node::check_run_id(id).is_ok())
        .collect()
}

/// (alive, dead) node counts of run `id`, removing the dead nodes' resources.
fn scan_nodes(id: &str) -> Result<(usize, usize), ListError> {
    let cfg = run_config(id)?;
    let (mut alive, mut dead) = (0, 0);
    Node::<Ipc>::list(&cfg, |state| {
        match state {
            NodeState::Alive(_) => alive += 1,
            NodeState::Dead(view) => {
                dead += 1;
                let _ = view.try_remove_stale_resources();
            }
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => alive += 1,
        }
        CallbackProgression::Continue
    })
    .map_err(|cause| ListError::Failed {
        run_id: id.to_string(),
        cause,
    })?;
    Ok((alive, dead))
}

fn remove_files(id: &str) -> usize {
    let files = files_with_prefix(&run_prefix(id));
    let mut n = 0;
    for f in &files {
        if std::fs::remove_file(f).is_ok() {
            n += 1;
            // Node folders under /tmp/iceoryx2/nodes/<node id>/ hold only this run's files.
            if let Some(parent) = f.parent() {
                if parent
                    .parent()
                    .and_then(|g| g.file_name())
                    .is_some_and(|g| g == "nodes")
                {
                    let _ = std::fs::remove_dir(parent);
                }
            }
        }
    }
    n
}

/// Clean run `id`: remove dead nodes' resources; if no node is alive, every file of the run.
pub fn clean_run(id: &str) -> Result<CleanReport, ListError> {
    let (alive, dead) = scan_nodes(id)?;
    let mut r = CleanReport {
        run_id: id.to_string(),
        alive_nodes: alive,
        dead_nodes_removed: dead,
        files_removed: 0,
    };
    if alive == 0 {
        r.files_removed = remove_files(id);
    }
    Ok(r)
}

fn youngest_file_age(id: &str) -> Duration {
    files_with_prefix(&run_prefix(id))
        .iter()
        .filter_map(|f| std::fs::metadata(f).ok()?.modified().ok())
        .filter_map(|m| SystemTime::now().duration_since(m).ok())
        .min()
        .unwrap_or(Duration::MAX)
}

/// Clean every run that is over: one with a dead node and no live one, or one
/// with no node at all whose files are older than `quiet` (not a run that is
/// just starting). Runs with live nodes are left alone, apart from their dead nodes.
pub fn clean_stale(except: Option<&str>, quiet: Duration) -> Vec<CleanReport> {
    let mut out = Vec::new();
    for id in runs_on_disk() {
        if Some(id.as_str()) == except {
            continue;
        }
        let Ok((alive, dead)) = scan_nodes(&id) else {
            continue;
        };
        if alive > 0 {
            if dead > 0 {
                out.push(CleanReport {
                    run_id: id,
                    alive_nodes: alive,
                    dead_nodes_removed: dead,
                    files_removed: 0,
                });
            }
            continue;
        }
        if dead > 0 || youngest_file_age(&id) >= quiet {
            let files = remove_files(&id);
            out.push(CleanReport {
                run_id: id,
                alive_nodes: 0,
                dead_nodes_removed: dead,
                files_removed: files,
            });
        }
    }
    out
}
