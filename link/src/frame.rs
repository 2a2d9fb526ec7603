//! The link's messages between hosts: what one Zenoh sample carries, as bytes. A
//! message is a sequence of items; the samples of the run's services travel as the exact
//! bytes of their `#[repr(C)]` wire types (docs/wire.md: native byte order, no padding),
//! so a perception arrives on the far host bit for bit as the world wrote it.

use contract::wire::{Clock, Command, NeighbourSample, PerceptionHeader};
use std::fmt;

/// One item of a message.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    /// Far host -> host 0: these agents have every port they need (the world's start
    /// condition for them); host 0's link may now stand in for them.
    Ready { host: u32, agents: Vec<u32> },
    /// Host 0 -> far host: its `Ready` arrived; the link stands in for its agents.
    Welcome { host: u32 },
    /// Host 0 -> far hosts: a clock sample of the world.
    Clock(Clock),
    /// Host 0 -> the agent's host: one perception (header and neighbour slice).
    Perception {
        header: PerceptionHeader,
        neighbours: Vec<NeighbourSample>,
    },
    /// Far host -> host 0: an agent's command.
    Command(Command),
}

const READY: u8 = 1;
const WELCOME: u8 = 2;
const CLOCK: u8 = 3;
const PERCEPTION: u8 = 4;
const COMMAND: u8 = 5;

/// A message that cannot be read: the link on the other side is of another build.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameError {
    pub at: usize,
    pub why: String,
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "malformed link message at byte {}: {} (is the other host's swarm-link of this build?)",
            self.at, self.why
        )
    }
}

impl std::error::Error for FrameError {}

/// A wire type whose every byte is a field (no padding, every bit pattern valid): the
/// layout test of `contract::wire` asserts the offsets and sizes of all four.
trait Plain: Copy {
    fn write(&self, out: &mut Vec<u8>) {
        // SAFETY: `Self` is `#[repr(C)]` without padding (asserted by the layout test), so
        // all `size_of::<Self>()` bytes are initialised field bytes.
        let bytes = unsafe {
            std::slice::from_raw_parts(
                (self as *const Self).cast::<u8>(),
                std::mem::size_of::<Self>(),
            )
        };
        out.extend_from_slice(bytes);
    }

    /// `Self` from the first `size_of::<Self>()` bytes of `bytes` (the caller checked the length).
    fn read(bytes: &[u8]) -> Self {
        assert!(bytes.len() >= std::mem::size_of::<Self>());
        // SAFETY: enough bytes (asserted); every field is an integer or a float, for
        // which any bit pattern is a value; `read_unaligned` needs no alignment.
        unsafe { std::ptr::read_unaligned(bytes.as_ptr().cast::<Self>()) }
    }
}

impl Plain for Clock {}
impl Plain for Command {}
impl Plain for PerceptionHeader {}
impl Plain for NeighbourSample {}

fn put_u32(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// Append `item` to the message `out`.
pub fn encode(item: &Item, out: &mut Vec<u8>) {
    match item {
        Item::Ready { host, agents } => {
            out.push(READY);
            put_u32(out, *host);
            put_u32(out, agents.len() as u32);
            for a in agents {
                put_u32(out, *a);
            }
        }
        Item::Welcome { host } => {
            out.push(WELCOME);
            put_u32(out, *host);
        }
        Item::Clock(c) => {
            out.push(CLOCK);
            c.write(out);
        }
        Item::Perception { header, neighbours } => encode_perception(header, neighbours, out),
        Item::Command(c) => {
            out.push(COMMAND);
            c.write(out);
        }
    }
}

/// A perception straight from a received sample (no intermediate `Vec` of the caller's).
pub fn encode_perception(
    header: &PerceptionHeader,
    neighbours: &[NeighbourSample],
    out: &mut Vec<u8>,
) {
    out.push(PERCEPTION);
    let mut h = *header;
    h.neighbours = neighbours.len() as u32;
    h.write(out);
    for nb in neighbours {
        nb.write(out);
    }
}

/// Reads the items of one message in order.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, len: usize, what: &str) -> Result<&'a [u8], FrameError> {
        let end = self.at.checked_add(len).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(FrameError {
                at: self.at,
                why: format!(
                    "{what} needs {len} bytes, {} are left",
                    self.bytes.len() - self.at
                ),
            });
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn u32(&mut self, what: &str) -> Result<u32, FrameError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn plain<T: Plain>(&mut self, what: &str) -> Result<T, FrameError> {
        Ok(T::read(self.take(std::mem::size_of::<T>(), what)?))
    }

    /// `count` items of `size` bytes each, each read by `one`; refused before any is read
    /// (or allocated) when they cannot fit in what is left: a corrupt count costs nothing.
    fn many<T>(
        &mut self,
        count: usize,
        size: usize,
        what: &str,
        mut one: impl FnMut(&mut Self) -> Result<T, FrameError>,
    ) -> Result<Vec<T>, FrameError> {
        if count > (self.bytes.len() - self.at) / size {
            return Err(FrameError {
                at: self.at,
                why: format!("{count} {what} do not fit in the message"),
            });
        }
        (0..count).map(|_| one(self)).collect()
    }
}

/// Every item of the message `bytes`, in order.
pub fn decode(bytes: &[u8]) -> Result<Vec<Item>, FrameError> {
    let mut r = Reader { bytes, at: 0 };
    let mut items = Vec::new();
    while r.at < bytes.len() {
        let tag_at = r.at;
        let tag = r.take(1, "an item tag")?[0];
        let item = match tag {
            READY => {
                let host = r.u32("a host")?;
                let count = r.u32("an agent count")? as usize;
                let agents = r.many(count, 4, "agents", |r| r.u32("an agent id"))?;
                Item::Ready { host, agents }
            }
            WELCOME => Item::Welcome {
                host: r.u32("a host")?,
            },
            CLOCK => Item::Clock(r.plain("a clock")?),
            PERCEPTION => {
                let header: PerceptionHeader = r.plain("a perception header")?;
                let count = header.neighbours as usize;
                let size = std::mem::size_of::<NeighbourSample>();
                let neighbours = r.many(count, size, "neighbours", |r| r.plain("a neighbour"))?;
                Item::Perception { header, neighbours }
            }
            COMMAND => Item::Command(r.plain("a command")?),
            other => {
                return Err(FrameError {
                    at: tag_at,
                    why: format!("unknown item tag {other}"),
                })
            }
        };
        items.push(item);
    }
    Ok(items)
}

#[cfg(test)]
mod tests {
    use super::*;
    use contract::wire::Reference;

    fn perception(tick: u64, agent: u32, k: usize) -> Item {
        let header = PerceptionHeader {
            tick,
            agent,
            neighbours: k as u32,
            x: [1.5, -2.25, 0.0],
            v: [f64::MIN_POSITIVE, -0.0, 3.0],
            reference: Reference {
                tick,
                x: [0.1, 0.2, 0.3],
                v: [1e-300, 2.0, 0.0],
                f: [-1.0, 0.5, 0.0],
            },
            published_ns: 123_456_789,
            tick_start_ns: 123_000_000,
        };
        let neighbours = (0..k)
            .map(|j| NeighbourSample {
                id: j as u32 + 10,
                _reserved: 0,
                rel_x: [j as f64 * 0.1, 1.0 / 3.0, 0.0],
                rel_v: [-(j as f64), 7.0, 0.0],
            })
            .collect();
        Item::Perception { header, neighbours }
    }

    fn command(tick: u64, agent: u32) -> Item {
        Item::Command(Command {
            tick,
            agent,
            active: 2,
            infeasible: 1,
            u: [0.1 + 0.2, -1e-17, 0.0],
            correction: 0.5,
            perception_published_ns: 1,
            received_ns: 2,
            sent_ns: 3,
        })
    }

    #[test]
    fn every_item_comes_back_bit_for_bit_in_order() {
        let items = vec![
            Item::Ready {
                host: 1,
                agents: vec![3, 4, 5],
            },
            Item::Welcome { host: 1 },
            Item::Clock(Clock {
                tick: 41,
                last_tick: 10_000,
                stop: 0,
                _reserved: 0,
            }),
            perception(41, 3, 0),
            perception(41, 4, 5),
            command(41, 5),
        ];
        let mut bytes = Vec::new();
        for i in &items {
            encode(i, &mut bytes);
        }
        let sizes = 1 + 8 + 12 + 1 + 4 + 1 + 24 + (1 + 160) + (1 + 160 + 5 * 56) + (1 + 72);
        assert_eq!(bytes.len(), sizes);
        let back = decode(&bytes).unwrap();
        assert_eq!(back, items);
        // Bit for bit, not merely equal (-0.0 == 0.0 would pass a float comparison).
        let Item::Perception { header, .. } = &back[4] else {
            panic!("{:?}", back[4])
        };
        assert_eq!(header.v[1].to_bits(), (-0.0f64).to_bits());
    }

    #[test]
    fn a_perception_from_a_sample_encodes_as_the_item_does() {
        let Item::Perception { header, neighbours } = perception(7, 2, 3) else {
            unreachable!()
        };
        let (mut a, mut b) = (Vec::new(), Vec::new());
        encode_perception(&header, &neighbours, &mut a);
        encode(&Item::Perception { header, neighbours }, &mut b);
        assert_eq!(a, b);
    }

    #[test]
    fn a_cut_or_unknown_message_is_an_error_that_says_where() {
        let mut bytes = Vec::new();
        encode(&command(1, 0), &mut bytes);
        let e = decode(&bytes[..40]).unwrap_err();
        assert_eq!(e.at, 1);
        assert!(
            e.why.contains("a command needs 72 bytes, 39 are left"),
            "{e}"
        );
        let e = decode(&[9, 0, 0]).unwrap_err();
        assert_eq!((e.at, e.why.as_str()), (0, "unknown item tag 9"));
        // A neighbour count far beyond the message is refused before anything is allocated.
        let mut bytes = Vec::new();
        encode(&perception(1, 0, 1), &mut bytes);
        bytes[1 + 12..1 + 16].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = decode(&bytes).unwrap_err();
        assert!(e.why.contains("4294967295 neighbours do not fit"), "{e}");
        assert_eq!(decode(&[]).unwrap(), vec![]);
    }
}
