//! The soak's fault plan: the `--chaos` spec and the schedule drawn from `--seed` (the
//! same seed gives the same faults at the same times on the same targets, so a failing
//! soak can be replayed). Pure: no clock, no I/O.

use crate::duration::parse_duration;
use anyhow::{anyhow, bail, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt;

/// The kinds of fault a soak injects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum FaultKind {
    /// SIGKILL an agent; the launcher starts a new one, which rejoins.
    KillAgent,
    /// SIGSTOP an agent for `stall_for`, then SIGCONT.
    StallAgent,
    /// Toggle an agent's compute delay (SIGUSR2) on for `slow_for`, then off.
    SlowAgent,
    /// Make an agent's next command NaN, infinite or absurd (SIGUSR1).
    CorruptCommand,
    /// SIGKILL the navigator; the launcher starts a new one.
    KillNavigator,
    /// SIGKILL a host's link (`--hosts`); after `link_down_for` the launcher starts a new
    /// one. A far host's reopens its domain's services and joins host 0's again; host 0's
    /// is joined again by every far link (they say Ready again when it falls silent).
    KillLink,
    /// SIGKILL the world: the run ends, the launcher stops the rest cleanly.
    KillWorld,
}

impl FaultKind {
    pub const ALL: [FaultKind; 7] = [
        FaultKind::KillAgent,
        FaultKind::StallAgent,
        FaultKind::SlowAgent,
        FaultKind::CorruptCommand,
        FaultKind::KillNavigator,
        FaultKind::KillLink,
        FaultKind::KillWorld,
    ];

    pub fn name(self) -> &'static str {
        match self {
            FaultKind::KillAgent => "kill-agent",
            FaultKind::StallAgent => "stall-agent",
            FaultKind::SlowAgent => "slow-agent",
            FaultKind::CorruptCommand => "corrupt-command",
            FaultKind::KillNavigator => "kill-navigator",
            FaultKind::KillLink => "kill-link",
            FaultKind::KillWorld => "kill-world",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == s)
    }

    /// Mean interval under `--chaos all` (seconds).
    fn default_every(self) -> f64 {
        match self {
            FaultKind::KillAgent => 60.0,
            FaultKind::StallAgent => 90.0,
            FaultKind::SlowAgent => 90.0,
            FaultKind::CorruptCommand => 20.0,
            FaultKind::KillNavigator => 120.0,
            FaultKind::KillLink => 60.0,
            FaultKind::KillWorld => f64::INFINITY,
        }
    }

    pub fn targets_agent(self) -> bool {
        matches!(
            self,
            FaultKind::KillAgent
                | FaultKind::StallAgent
                | FaultKind::SlowAgent
                | FaultKind::CorruptCommand
        )
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// When a kind of fault fires.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum When {
    /// About once every this many seconds (one per slot, at a random time in the slot).
    Every(f64),
    /// Once, at this time of the run (seconds).
    At(f64),
    /// Once, near the end of the run (`kill-world` under `all`).
    End,
}

/// A parsed `--chaos` spec: which kinds, how often.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChaosSpec {
    pub kinds: Vec<(FaultKind, When)>,
}

impl ChaosSpec {
    /// `none`, `all`, or a comma list of `KIND`, `KIND=EVERY` (e.g. `kill-agent=30s`)
    /// and `KIND@TIME` (once, e.g. `kill-world@50s`); `all,corrupt-command=5s` overrides.
    /// `hosts`: the run's hosts (`--hosts`, 1 without): `all` has `kill-link` only with
    /// two or more, and naming it without them is an error.
    pub fn parse(s: &str, hosts: usize) -> Result<Self> {
        let mut spec = ChaosSpec::default();
        let kinds: Vec<&str> = FaultKind::ALL.iter().map(|k| k.name()).collect();
        for item in s.split(',').map(str::trim).filter(|x| !x.is_empty()) {
            if item == "none" {
                continue;
            }
            if item == "all" {
                for k in FaultKind::ALL {
                    if k == FaultKind::KillLink && hosts < 2 {
                        continue;
                    }
                    let w = if k == FaultKind::KillWorld {
                        When::End
                    } else {
                        When::Every(k.default_every())
                    };
                    spec.set(k, w);
                }
                continue;
            }
            let (name, when) = if let Some((n, e)) = item.split_once('=') {
                let every = parse_duration(e).map_err(|x| anyhow!("--chaos `{item}`: {x}"))?;
                if every <= 0.0 {
                    bail!("--chaos `{item}`: the interval must be > 0");
                }
                (n, When::Every(every))
            } else if let Some((n, at)) = item.split_once('@') {
                let at = parse_duration(at).map_err(|x| anyhow!("--chaos `{item}`: {x}"))?;
                (n, When::At(at))
            } else {
                (item, When::End)
            };
            let k = FaultKind::parse(name).ok_or_else(|| {
                anyhow!(
                    "--chaos: unknown fault `{name}` (all, none, {})",
                    kinds.join(", ")
                )
            })?;
            if k == FaultKind::KillLink && hosts < 2 {
                bail!("--chaos `{item}`: kill-link needs a run over hosts (--hosts 2 or more)");
            }
            let when = match (k, when) {
                (FaultKind::KillWorld, When::Every(_)) => {
                    bail!("--chaos `{item}`: kill-world ends the run; give a time (kill-world@50s) or none (near the end)")
                }
                (k, When::End) if k != FaultKind::KillWorld => When::Every(k.default_every()),
                (_, w) => w,
            };
            spec.set(k, when);
        }
        Ok(spec)
    }

    fn set(&mut self, k: FaultKind, w: When) {
        self.kinds.retain(|(x, _)| *x != k);
        self.kinds.push((k, w));
        self.kinds.sort_by_key(|(x, _)| *x);
    }
}

/// One planned fault.
#[derive(Debug, Clone, PartialEq)]
pub struct Planned {
    /// Seconds after tick 0.
    pub at: f64,
    pub kind: FaultKind,
    /// Agent id for agent faults.
    pub agent: Option<u32>,
    /// The host whose link a `kill-link` kills (0..hosts).
    pub host: Option<u32>,
    /// How long a stall, a slow phase or a link's absence lasts (seconds); 0 otherwise.
    pub hold: f64,
}

/// What the schedule needs to know about the run.
#[derive(Debug, Clone)]
pub struct PlanParams {
    pub duration: f64,
    pub agents: usize,
    /// The run's hosts (1 without `--hosts`): `kill-link` kills the link of one of them.
    pub hosts: usize,
    /// Agents started from outside (`--external`): the launcher cannot signal them, so
    /// agent faults go to the others.
    pub external: Vec<u32>,
    pub seed: u64,
    pub stall_for: f64,
    pub slow_for: f64,
    pub link_down_for: f64,
    /// No fault before this (the swarm settles in).
    pub warmup: f64,
    /// Time given to each fault to recover before the next one starts.
    pub settle: f64,
}

/// When `kill-world` fires if no time was given: near the end, after everything else.
pub fn world_kill_time(duration: f64) -> f64 {
    (duration - (duration * 0.05).clamp(1.0, 5.0)).max(0.0)
}

/// The faults of a soak, one at a time (each gets `settle` seconds after its hold before
/// the next one), sorted by time. Deterministic in `p.seed`.
pub fn plan(spec: &ChaosSpec, p: &PlanParams) -> Vec<Planned> {
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    let world_at = spec
        .kinds
        .iter()
        .find(|(k, _)| *k == FaultKind::KillWorld)
        .map(|(_, w)| match *w {
            When::At(t) => t,
            _ => world_kill_time(p.duration),
        });
    let end = world_at.unwrap_or(p.duration);
    // Leave the last part of the run for the last recovery.
    let window_end = end - p.settle.max(2.0);
    let hold_of = |k: FaultKind| match k {
        FaultKind::StallAgent => p.stall_for,
        FaultKind::SlowAgent => p.slow_for,
        FaultKind::KillLink => p.link_down_for,
        _ => 0.0,
    };
    let mut drafts: Vec<Planned> = Vec::new();
    let owned: Vec<u32> = (0..p.agents.max(1) as u32)
        .filter(|i| !p.external.contains(i))
        .collect();
    let mut draft = |k: FaultKind, at: f64, rng: &mut ChaCha8Rng| {
        if k.targets_agent() && owned.is_empty() {
            return; // every agent is external: nothing to signal
        }
        if k == FaultKind::KillLink && p.hosts < 2 {
            return;
        }
        let agent = k
            .targets_agent()
            .then(|| owned[rng.random_range(0..owned.len())]);
        let host = (k == FaultKind::KillLink).then(|| rng.random_range(0..p.hosts as u32));
        drafts.push(Planned {
            at,
            kind: k,
            agent,
            host,
            hold: hold_of(k),
        });
    };
    // First round: one of each periodic kind, in a random order, back to back, so a
    // short soak sees every kind; then about one per interval over the rest of the run.
    let mut first: Vec<FaultKind> = spec
        .kinds
        .iter()
        .filter(|(_, w)| matches!(w, When::Every(_)))
        .map(|(k, _)| *k)
        .collect();
    for i in (1..first.len()).rev() {
        first.swap(i, rng.random_range(0..=i));
    }
    let mut t = p.warmup;
    for k in first {
        t += rng.random::<f64>();
        draft(k, t, &mut rng);
        t += hold_of(k) + p.settle;
    }
    let rest_from = t;
    for &(k, w) in &spec.kinds {
        match w {
            When::At(at) if k != FaultKind::KillWorld => draft(k, at, &mut rng),
            When::Every(every) => {
                let span = window_end - rest_from;
                let slots = (span / every).floor().max(0.0) as usize;
                if slots == 0 {
                    continue;
                }
                let len = span / slots as f64;
                for s in 0..slots {
                    let at = rest_from + len * (s as f64 + rng.random::<f64>());
                    draft(k, at, &mut rng);
                }
            }
            _ => {}
        }
    }
    drafts.sort_by(|a, b| a.at.total_cmp(&b.at).then(a.kind.cmp(&b.kind)));
    // One fault at a time: push each after the previous one's hold and settle time.
    let mut out: Vec<Planned> = Vec::new();
    let mut free_at = 0.0f64;
    for mut f in drafts {
        f.at = f.at.max(free_at);
        if f.at + f.hold > window_end {
            continue;
        }
        free_at = f.at + f.hold + p.settle;
        out.push(f);
    }
    if let Some(at) = world_at {
        out.push(Planned {
            at: at.max(free_at.min(end)),
            kind: FaultKind::KillWorld,
            agent: None,
            host: None,
            hold: 0.0,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(duration: f64, seed: u64) -> PlanParams {
        PlanParams {
            duration,
            agents: 6,
            hosts: 3,
            external: Vec::new(),
            seed,
            stall_for: 2.0,
            slow_for: 3.0,
            link_down_for: 2.0,
            warmup: 3.0,
            settle: 2.0,
        }
    }

    #[test]
    fn spec_all_has_every_kind_and_overrides_apply() {
        let s = ChaosSpec::parse("all,corrupt-command=5s", 3).unwrap();
        assert_eq!(s.kinds.len(), FaultKind::ALL.len());
        assert!(s
            .kinds
            .contains(&(FaultKind::CorruptCommand, When::Every(5.0))));
        assert!(s.kinds.contains(&(FaultKind::KillWorld, When::End)));
        let s = ChaosSpec::parse("kill-world@50s,stall-agent", 3).unwrap();
        assert_eq!(
            s.kinds,
            vec![
                (FaultKind::StallAgent, When::Every(90.0)),
                (FaultKind::KillWorld, When::At(50.0))
            ]
        );
        assert!(ChaosSpec::parse("none", 3).unwrap().kinds.is_empty());
        let e = ChaosSpec::parse("kill-everything", 3)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown fault `kill-everything`"), "{e}");
        assert!(ChaosSpec::parse("kill-world=10s", 3).is_err());
        assert!(ChaosSpec::parse("kill-agent=0s", 3).is_err());
    }

    #[test]
    fn a_one_minute_plan_has_every_kind_one_at_a_time() {
        let spec = ChaosSpec::parse("all", 3).unwrap();
        for seed in 0..50 {
            let p = params(60.0, seed);
            let plan = plan(&spec, &p);
            for k in FaultKind::ALL {
                assert!(
                    plan.iter().any(|f| f.kind == k),
                    "seed {seed}: no {k} in {plan:?}"
                );
            }
            for w in plan.windows(2) {
                assert!(
                    w[1].at >= w[0].at + w[0].hold + p.settle - 1e-9,
                    "seed {seed}: overlapping faults {w:?}"
                );
            }
            let last = plan.last().unwrap();
            assert_eq!(last.kind, FaultKind::KillWorld);
            assert!(last.at <= 60.0 && last.at >= 55.0, "{last:?}");
            assert!(plan
                .iter()
                .filter_map(|f| f.agent)
                .all(|a| (a as usize) < 6));
        }
    }

    #[test]
    fn kill_link_needs_hosts_and_targets_every_host_s_link() {
        let all = ChaosSpec::parse("all", 1).unwrap();
        assert_eq!(all.kinds.len(), FaultKind::ALL.len() - 1);
        assert!(all.kinds.iter().all(|(k, _)| *k != FaultKind::KillLink));
        let e = ChaosSpec::parse("kill-link=10s", 1)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "--chaos `kill-link=10s`: kill-link needs a run over hosts (--hosts 2 or more)"
        );
        let spec = ChaosSpec::parse("kill-link=5s", 3).unwrap();
        let plan = plan(&spec, &params(120.0, 4));
        assert!(plan.len() > 10, "{plan:?}");
        for f in &plan {
            assert_eq!((f.kind, f.agent), (FaultKind::KillLink, None));
            assert!(matches!(f.host, Some(0..=2)), "{f:?}");
        }
        for h in 0..3 {
            assert!(
                plan.iter().any(|f| f.host == Some(h)),
                "no host {h} in {plan:?}"
            );
        }
        // Without hosts a plan has none, even from a spec that has the kind.
        let p = PlanParams {
            hosts: 1,
            ..params(120.0, 4)
        };
        assert!(super::plan(&spec, &p).is_empty());
    }

    #[test]
    fn the_same_seed_gives_the_same_plan() {
        let spec = ChaosSpec::parse("all", 3).unwrap();
        let a = plan(&spec, &params(3600.0, 7));
        let b = plan(&spec, &params(3600.0, 7));
        let c = plan(&spec, &params(3600.0, 8));
        assert_eq!(a, b);
        assert_ne!(a, c);
        // An hour of `all` is hundreds of faults.
        assert!(a.len() > 200, "{}", a.len());
    }
}
