//! CPU placement of a run's processes: which CPUs the world, the navigator and the
//! agents are pinned to (each process pins itself at start, before its threads exist).

use anyhow::{bail, Result};

/// The placements a user chooses from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlacementKind {
    /// `split` when the processes wait `paced` (the agents poll on CPUs of their own),
    /// `one-core` for a few agents in one blocking process at fast realtime ticks, else
    /// `default` ([`crate::auto::placement`]).
    Auto,
    /// The kernel decides.
    Default,
    /// World and navigator on CPU 0, agents on the other CPUs.
    Split,
    /// Everything on CPU 0.
    OneCore,
}

impl PlacementKind {
    /// `auto`, `default`, `split` or `one-core`.
    pub fn name(self) -> &'static str {
        match self {
            PlacementKind::Auto => "auto",
            PlacementKind::Default => "default",
            PlacementKind::Split => "split",
            PlacementKind::OneCore => "one-core",
        }
    }
}

/// The CPU lists (as `--cpus` takes them) of each role; `None`: not pinned.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Placement {
    pub name: String,
    pub world: Option<String>,
    pub navigator: Option<String>,
    pub agents: Option<String>,
}

impl Default for Placement {
    /// The kernel decides for every role (`default`).
    fn default() -> Self {
        Self::every_role(PlacementKind::Default, None)
    }
}

impl Placement {
    /// `kind`'s placement with every role on `cpus` (`None`: not pinned).
    fn every_role(kind: PlacementKind, cpus: Option<&str>) -> Self {
        Placement {
            name: kind.name().into(),
            world: cpus.map(String::from),
            navigator: cpus.map(String::from),
            agents: cpus.map(String::from),
        }
    }

    /// The placement on this machine.
    pub fn new(kind: PlacementKind) -> Result<Self> {
        Self::for_cores(kind, crate::auto::cores())
    }

    /// The placement on a machine with `cores` CPUs (`split` needs two or more; `auto`
    /// is resolved first, by [`crate::auto::placement`], else taken as `default`).
    pub fn for_cores(kind: PlacementKind, cores: usize) -> Result<Self> {
        let all = |c| Self::every_role(kind, c);
        Ok(match kind {
            PlacementKind::Default | PlacementKind::Auto => all(None),
            PlacementKind::OneCore => all(Some("0")),
            PlacementKind::Split => {
                if cores < 2 {
                    bail!("placement `split` needs 2 or more CPUs; this machine has {cores}");
                }
                let rest = if cores == 2 {
                    "1".to_string()
                } else {
                    format!("1-{}", cores - 1)
                };
                Placement {
                    agents: Some(rest),
                    ..all(Some("0"))
                }
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_puts_the_agents_on_every_cpu_but_the_first() {
        let p = Placement::for_cores(PlacementKind::Split, 4).unwrap();
        assert_eq!(p.world.as_deref(), Some("0"));
        assert_eq!(p.navigator.as_deref(), Some("0"));
        assert_eq!(p.agents.as_deref(), Some("1-3"));
        let p = Placement::for_cores(PlacementKind::Split, 2).unwrap();
        assert_eq!(p.agents.as_deref(), Some("1"));
        let e = Placement::for_cores(PlacementKind::Split, 1).unwrap_err();
        assert!(e.to_string().contains("needs 2 or more CPUs"), "{e}");
        let p = Placement::for_cores(PlacementKind::OneCore, 8).unwrap();
        assert_eq!(
            (p.name.as_str(), p.agents.as_deref()),
            ("one-core", Some("0"))
        );
        assert_eq!(
            Placement::for_cores(PlacementKind::Default, 8)
                .unwrap()
                .world,
            None
        );
        assert_eq!(
            Placement::default(),
            Placement::for_cores(PlacementKind::Default, 8).unwrap()
        );
    }
}
