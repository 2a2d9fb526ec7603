//! `swarm-zenoh-floor`: the two processes of the Zenoh-only ping-pong floor that `swarm
//! bench --placement remote` measures beside the links (`link::floor`). Not meant to be
//! run by hand; `ping` prints its round trips (ns) as one JSON array.

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::process::ExitCode;
use std::time::Duration;

/// The Zenoh-only ping-pong floor of `swarm bench --placement remote`.
/// Exit codes: 0 done; 1 error; 2 bad arguments.
#[derive(Parser, Debug)]
#[command(name = "swarm-zenoh-floor", version)]
struct Args {
    #[command(subcommand)]
    side: Side,
}

#[derive(Subcommand, Debug)]
enum Side {
    /// Listen, time the round trips, print them (ns) as a JSON array on stdout.
    Ping {
        /// The endpoint to listen on, tcp/HOST:PORT.
        #[arg(long, value_parser = endpoint)]
        listen: String,
        /// Names the keys (as a run id does).
        #[arg(long)]
        run_id: String,
        /// Timed round trips (after a tenth as many untimed ones).
        #[arg(long, default_value_t = 2000)]
        round_trips: u64,
        /// Bytes per message.
        #[arg(long, default_value_t = 1024)]
        bytes: usize,
    },
    /// Connect and answer every ping until the stop.
    Pong {
        /// The ping's endpoint, tcp/HOST:PORT.
        #[arg(long, value_parser = endpoint)]
        connect: String,
        #[arg(long)]
        run_id: String,
    },
}

fn endpoint(s: &str) -> Result<String, String> {
    launch::hosts::check_endpoint(s).map(|()| s.to_string())
}

const TIMEOUT: Duration = Duration::from_secs(20);

fn run(a: Args) -> Result<()> {
    match a.side {
        Side::Ping {
            listen,
            run_id,
            round_trips,
            bytes,
        } => {
            let rtt = link::floor::ping(
                &listen,
                &run_id,
                bytes,
                round_trips / 10 + 10,
                round_trips,
                TIMEOUT,
            )?;
            println!("{}", serde_json::to_string(&rtt)?);
        }
        Side::Pong { connect, run_id } => {
            link::floor::pong(&connect, &run_id, TIMEOUT)?;
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let a = Args::parse();
    match run(a) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("swarm-zenoh-floor: {e:#}");
            ExitCode::from(1)
        }
    }
}
