//! `swarm clean`: remove the iceoryx2 resources of runs that are over (crashed or killed).

use crate::{exit, CmdResult};
use std::time::Duration;

pub fn clean(all_quiet: bool) -> CmdResult {
    let runs = transport::clean::runs_on_disk();
    if runs.is_empty() {
        println!("no swarm resources on this machine");
        return Ok(exit::OK);
    }
    let quiet = if all_quiet {
        Duration::ZERO
    } else {
        Duration::from_secs(30)
    };
    let reports = transport::clean::clean_stale(None, quiet);
    for r in &reports {
        println!(
            "run {}: removed {} dead node(s) and {} file(s){}",
            r.run_id,
            r.dead_nodes_removed,
            r.files_removed,
            if r.alive_nodes > 0 {
                format!("; {} node(s) alive, left running", r.alive_nodes)
            } else {
                String::new()
            }
        );
    }
    for id in transport::clean::runs_on_disk() {
        if !reports.iter().any(|r| r.run_id == id && r.alive_nodes == 0) {
            println!("run {id}: in use or just started, left alone");
        }
    }
    Ok(exit::OK)
}
