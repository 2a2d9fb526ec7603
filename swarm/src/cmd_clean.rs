//! `swarm clean`: remove the iceoryx2 resources of runs that are over (crashed or killed).

use crate::cli::CleanArgs;
use crate::{exit, CmdResult};
use std::time::Duration;

pub fn clean(a: &CleanArgs) -> CmdResult {
    if !a.runs.is_empty() {
        for id in a.runs.iter().map(|r| r.as_str()) {
            if transport::clean::files_with_prefix(&transport::node::run_prefix(id)).is_empty() {
                println!("run {id}: nothing to remove");
                continue;
            }
            println!("{}", transport::clean::clean_run(id)?);
        }
        return Ok(exit::OK);
    }
    let runs = transport::clean::runs_on_disk();
    if runs.is_empty() {
        println!("no swarm resources on this machine");
        return Ok(exit::OK);
    }
    let quiet = if a.now {
        Duration::ZERO
    } else {
        Duration::from_secs(30)
    };
    let reports = transport::clean::clean_stale(None, quiet);
    for r in &reports {
        println!("{r}");
    }
    for id in transport::clean::runs_on_disk() {
        if !reports.iter().any(|r| r.run_id == id && r.alive_nodes == 0) {
            println!("run {id}: in use or just started, left alone");
        }
    }
    Ok(exit::OK)
}
