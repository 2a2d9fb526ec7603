//! The run id: the name every shared-memory file and service of a run carries. One
//! length limit; `swarm bench` derives the limit of its prefix from it.

use anyhow::{bail, Result};
use std::fmt;

/// A checked run id: 1-[`RunId::MAX_LEN`] characters of `a-z`, `0-9` and `-`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

impl RunId {
    /// The longest run id (the transport's limit: iceoryx2's file names must stay short).
    pub const MAX_LEN: usize = 40;
    /// The longest suffix `swarm bench` appends to its prefix: `-c` or `-f` and up to
    /// four digits (9999 configurations or floors).
    pub const SUFFIX_MAX_LEN: usize = 6;
    /// The longest `swarm bench --run-id` prefix.
    pub const PREFIX_MAX_LEN: usize = Self::MAX_LEN - Self::SUFFIX_MAX_LEN;

    /// Check a run id (the transport's check: what every process applies).
    pub fn parse(s: &str) -> Result<Self> {
        transport::node::check_run_id(s)?;
        Ok(RunId(s.to_string()))
    }

    /// Check a prefix that will get a suffix of up to [`Self::SUFFIX_MAX_LEN`] characters.
    pub fn parse_prefix(s: &str) -> Result<Self> {
        let id = Self::parse(s)?;
        if s.len() > Self::PREFIX_MAX_LEN {
            bail!(
                "run id prefix `{s}` is longer than {} characters (each run of it appends up to {}: -c<k>, -f<k>)",
                Self::PREFIX_MAX_LEN,
                Self::SUFFIX_MAX_LEN
            );
        }
        Ok(id)
    }

    /// A fresh run id from the pid and the clock.
    pub fn fresh() -> Self {
        RunId(transport::node::new_run_id())
    }

    /// `<self>-<tag><k>`, e.g. `-c12`; `k` below 10000.
    pub fn with_suffix(&self, tag: char, k: usize) -> Result<Self> {
        if k >= 10_000 {
            bail!("more than 9999 runs of one prefix");
        }
        Self::parse(&format!("{}-{tag}{k}", self.0))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for RunId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_limit_is_the_transports_and_a_prefix_leaves_room_for_every_suffix() {
        let longest = "a".repeat(RunId::MAX_LEN);
        assert!(RunId::parse(&longest).is_ok());
        assert!(transport::node::check_run_id(&longest).is_ok());
        assert!(transport::node::check_run_id(&"a".repeat(RunId::MAX_LEN + 1)).is_err());
        let e = RunId::parse(&"a".repeat(RunId::MAX_LEN + 1)).unwrap_err();
        assert!(e.to_string().contains("1-40 characters"), "{e}");
        let prefix = RunId::parse_prefix(&"b".repeat(RunId::PREFIX_MAX_LEN)).unwrap();
        assert_eq!(
            prefix.with_suffix('c', 9999).unwrap().as_str().len(),
            RunId::MAX_LEN
        );
        assert!(prefix.with_suffix('c', 10_000).is_err());
        assert!(RunId::parse_prefix(&"b".repeat(RunId::PREFIX_MAX_LEN + 1)).is_err());
        for bad in ["", "Bad_Id", "a b", "x/y"] {
            assert!(RunId::parse(bad).is_err(), "{bad}");
        }
        assert!(RunId::parse(RunId::fresh().as_str()).is_ok());
    }
}
