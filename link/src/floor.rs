//! The floor `swarm bench` holds the links against: a ping-pong of one message between
//! two processes over Zenoh sessions made as the links make theirs (peer mode, TCP,
//! explicit endpoints, no scouting; reliable, blocking, express publishers; a FIFO
//! subscriber read by a blocking receive), with nothing of the run around it.

use crate::session::{self, Endpoints, Inbox};
use anyhow::{anyhow, bail, Result};
use std::time::{Duration, Instant};
use transport::time::mono_ns;

/// The keys of run `id`'s floor.
fn keys(run_id: &str) -> (String, String) {
    (
        format!("swarm/{run_id}/floor/ping"),
        format!("swarm/{run_id}/floor/pong"),
    )
}

/// The next message's bytes, waiting up to `timeout`.
fn next(inbox: &Inbox, timeout: Duration) -> Result<Option<Vec<u8>>> {
    match inbox.recv_timeout(timeout) {
        Ok(Some(s)) => Ok(Some(s.payload().to_bytes().into_owned())),
        Ok(None) => Ok(None),
        Err(e) => Err(anyhow!("receiving on {}: {e}", inbox.key_expr())),
    }
}

/// Answer every ping with its own bytes until the empty one (the stop), or until none
/// came for `timeout`.
pub fn pong(connect: &str, run_id: &str, timeout: Duration) -> Result<u64> {
    let s = session::open(Endpoints::Connect(connect))?;
    let (ping, pong) = keys(run_id);
    let back = session::publisher(&s, pong)?;
    let inbox = session::subscriber(&s, ping)?;
    let mut answered = 0;
    loop {
        let Some(b) = next(&inbox, timeout)? else {
            bail!("no ping for {:.0} s", timeout.as_secs_f64());
        };
        if b.is_empty() {
            return Ok(answered);
        }
        session::put(&back, b)?;
        answered += 1;
    }
}

/// Listen on `listen`, wait for the pong to answer, then time `round_trips` round trips
/// of a `bytes`-byte message after `warmup` untimed ones; returns each round trip (ns).
pub fn ping(
    listen: &str,
    run_id: &str,
    bytes: usize,
    warmup: u64,
    round_trips: u64,
    timeout: Duration,
) -> Result<Vec<u64>> {
    let s = session::open(Endpoints::Listen(listen))?;
    let (ping, pong) = keys(run_id);
    let out = session::publisher(&s, ping)?;
    let inbox = session::subscriber(&s, pong)?;
    let mut msg = vec![0u8; bytes.max(8)];
    // Each message carries its number: a late answer to an earlier one is not counted.
    let mut exchange = |seq: u64, wait: Duration| -> Result<bool> {
        msg[..8].copy_from_slice(&seq.to_le_bytes());
        session::put(&out, msg.clone())?;
        let until = Instant::now() + wait;
        while let Some(left) = until.checked_duration_since(Instant::now()) {
            match next(&inbox, left)? {
                Some(b) if b.get(..8) == Some(&seq.to_le_bytes()[..]) => return Ok(true),
                Some(_) => {}
                None => break,
            }
        }
        Ok(false)
    };
    // The pong connects and subscribes in its own time: ask until it answers.
    let start = Instant::now();
    let mut seq = 0u64;
    while !exchange(seq, Duration::from_millis(20))? {
        if start.elapsed() > timeout {
            bail!(
                "the pong did not answer within {:.0} s",
                timeout.as_secs_f64()
            );
        }
        seq += 1;
    }
    let mut rtt = Vec::with_capacity(round_trips as usize);
    for k in 0..warmup + round_trips {
        seq += 1;
        let t0 = mono_ns();
        if !exchange(seq, timeout)? {
            bail!(
                "round trip {k}: no answer within {:.0} s",
                timeout.as_secs_f64()
            );
        }
        if k >= warmup {
            rtt.push(mono_ns() - t0);
        }
    }
    session::put(&out, Vec::new())?;
    // Give the stop time to leave before the session closes.
    std::thread::sleep(Duration::from_millis(50));
    Ok(rtt)
}
