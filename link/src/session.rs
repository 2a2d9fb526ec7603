//! The link's Zenoh session: peer mode, multicast and gossip scouting off, only the
//! endpoints given (host 0 listens, the others connect), and the publishers of the run's
//! traffic (reliable, blocking on congestion so no sample is dropped, not batched).

use anyhow::{anyhow, Context, Result};
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::{Session, Wait};

/// Where the session listens and what it connects to.
pub enum Endpoints<'a> {
    Listen(&'a str),
    Connect(&'a str),
}

/// Open the session.
pub fn open(endpoints: Endpoints<'_>) -> Result<Session> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, key: &str, value: String| {
        c.insert_json5(key, &value)
            .map_err(|e| anyhow!("zenoh config {key} = {value}: {e}"))
    };
    set(&mut c, "mode", "\"peer\"".into())?;
    set(&mut c, "scouting/multicast/enabled", "false".into())?;
    set(&mut c, "scouting/gossip/enabled", "false".into())?;
    let (listen, connect) = match endpoints {
        Endpoints::Listen(e) => (vec![e.to_string()], vec![]),
        Endpoints::Connect(e) => (vec![], vec![e.to_string()]),
    };
    set(&mut c, "listen/endpoints", serde_list(&listen))?;
    set(&mut c, "connect/endpoints", serde_list(&connect))?;
    // A far host may start before host 0's link listens: keep trying to connect
    // (every second at most), never give up on the first failure.
    set(&mut c, "connect/timeout_ms", "-1".into())?;
    set(&mut c, "connect/exit_on_failure", "false".into())?;
    set(&mut c, "listen/exit_on_failure", "true".into())?;
    zenoh::open(c)
        .wait()
        .map_err(|e| anyhow!("{e}"))
        .context("opening the Zenoh session")
}

fn serde_list(v: &[String]) -> String {
    let quoted: Vec<String> = v.iter().map(|e| format!("\"{e}\"")).collect();
    format!("[{}]", quoted.join(","))
}

/// A publisher for the run's traffic on `key`.
pub fn publisher(session: &Session, key: String) -> Result<Publisher<'static>> {
    session
        .declare_publisher(key.clone())
        .congestion_control(CongestionControl::Block)
        .priority(Priority::RealTime)
        .express(true)
        .wait()
        .map_err(|e| anyhow!("{e}"))
        .with_context(|| format!("declaring the Zenoh publisher {key}"))
}

/// Send one message.
pub fn put(publisher: &Publisher<'_>, bytes: Vec<u8>) -> Result<()> {
    publisher
        .put(bytes)
        .wait()
        .map_err(|e| anyhow!("{e}"))
        .with_context(|| format!("sending on {}", publisher.key_expr()))
}

/// A subscriber's queue of received messages (Zenoh's FIFO: a full queue holds the
/// sender back, it never drops).
pub type Inbox =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// Subscribe to `key`.
pub fn subscriber(session: &Session, key: String) -> Result<Inbox> {
    session
        .declare_subscriber(key.clone())
        .wait()
        .map_err(|e| anyhow!("{e}"))
        .with_context(|| format!("declaring the Zenoh subscriber {key}"))
}

/// The items of the next message, waiting up to `timeout` for one.
pub fn receive(
    inbox: &Inbox,
    timeout: std::time::Duration,
) -> Result<Option<Vec<crate::frame::Item>>> {
    match inbox.recv_timeout(timeout) {
        Ok(Some(sample)) => Ok(Some(crate::frame::decode(&sample.payload().to_bytes())?)),
        Ok(None) => Ok(None),
        Err(e) => Err(anyhow!("receiving on {}: {e}", inbox.key_expr())),
    }
}
