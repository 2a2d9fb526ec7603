//! A run spread over hosts (`swarm run --hosts H`): which agents each host runs, the
//! iceoryx2 domain of each (its number), and where host 0's link listens for the others'.
//! Host 0 runs the world, the navigator and the first agents; every other host runs a
//! contiguous range of agents and its own link (`swarm-link`), which joins its domain to
//! host 0's over Zenoh.

use std::ops::RangeInclusive;

/// Which hosts' processes this launcher starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Here {
    /// Every host, each in its own domain on this machine (`swarm run --hosts`).
    All,
    /// Host 0 only; the others join from elsewhere (`swarm run --hosts --remote-hosts`).
    Home,
    /// Host `h` only, joining host 0 elsewhere (`swarm host`).
    Far(u32),
}

/// The hosts of a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Hosts {
    /// The agents of host `h`, `h = 0..count`: contiguous ranges in ascending order that
    /// cover `0..n`.
    pub agents: Vec<RangeInclusive<u32>>,
    /// The Zenoh endpoint host 0's link listens on and the others' connect to, e.g.
    /// `tcp/127.0.0.1:7447`.
    pub endpoint: String,
    /// Which of them this launcher starts.
    pub here: Here,
}

impl Hosts {
    /// `n` agents over `count` hosts, in contiguous ranges as even as can be (the first
    /// hosts take one more when `count` does not divide `n`).
    pub fn split(n: usize, count: usize, endpoint: &str) -> Result<Self, String> {
        if count < 2 {
            return Err(format!("--hosts {count}: at least 2 hosts"));
        }
        if count > n {
            return Err(format!(
                "--hosts {count}: more hosts than the scenario's {n} agents"
            ));
        }
        check_endpoint(endpoint)?;
        let (base, extra) = (n / count, n % count);
        let mut agents = Vec::with_capacity(count);
        let mut first = 0;
        for h in 0..count {
            let len = base + usize::from(h < extra);
            agents.push(first as u32..=(first + len - 1) as u32);
            first += len;
        }
        Ok(Self {
            agents,
            endpoint: endpoint.to_string(),
            here: Here::All,
        })
    }

    /// Host `host` of a run whose host 0 is elsewhere: it runs `agents` (`swarm host`).
    pub fn far(host: u32, agents: RangeInclusive<u32>, endpoint: &str) -> Result<Self, String> {
        if host == 0 {
            return Err("--host 0 is the world's: `swarm run --hosts` starts it".into());
        }
        check_endpoint(endpoint)?;
        if *agents.start() == 0 {
            return Err("agent 0 runs on host 0".into());
        }
        // Only host `host`'s range is known here: host 0 is given the agents before it,
        // the hosts between an exhausted range (it contains no agent).
        let none = || {
            let mut r = 0..=0;
            r.next();
            r
        };
        let mut all = vec![0..=*agents.start() - 1];
        all.extend((1..host).map(|_| none()));
        all.push(agents);
        Ok(Self {
            agents: all,
            endpoint: endpoint.to_string(),
            here: Here::Far(host),
        })
    }

    /// Does this launcher start host `h`'s processes?
    pub fn starts_host(&self, h: u32) -> bool {
        match self.here {
            Here::All => true,
            Here::Home => h == 0,
            Here::Far(f) => h == f,
        }
    }

    /// The links this launcher starts.
    pub fn links_here(&self) -> Vec<u32> {
        (0..self.count() as u32)
            .filter(|&h| self.starts_host(h))
            .collect()
    }

    /// How many hosts.
    pub fn count(&self) -> usize {
        self.agents.len()
    }

    /// The host that runs agent `i`.
    pub fn host_of(&self, i: u32) -> u32 {
        self.agents.iter().position(|r| r.contains(&i)).unwrap_or(0) as u32
    }

    /// The agents of the hosts other than host 0, as `A-B` ranges in host order (host 0's
    /// link's `--remote`).
    pub fn remote_ranges(&self) -> String {
        self.agents[1..]
            .iter()
            .map(range_text)
            .collect::<Vec<_>>()
            .join(",")
    }
}

/// `A-B` (or `A` for one agent).
pub fn range_text(r: &RangeInclusive<u32>) -> String {
    if r.start() == r.end() {
        r.start().to_string()
    } else {
        format!("{}-{}", r.start(), r.end())
    }
}

/// Agent id ranges `A-B,C,D-E` (ascending, not overlapping).
pub fn parse_ranges(s: &str) -> Result<Vec<RangeInclusive<u32>>, String> {
    let mut out: Vec<RangeInclusive<u32>> = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (a, b) = part.split_once('-').unwrap_or((part, part));
        let (a, b): (u32, u32) = match (a.trim().parse(), b.trim().parse()) {
            (Ok(a), Ok(b)) if a <= b => (a, b),
            _ => {
                return Err(format!(
                    "`{part}` is not a range of agent ids A-B with A <= B"
                ))
            }
        };
        if out.last().is_some_and(|r| *r.end() >= a) {
            return Err(format!("`{part}`: ranges must ascend and not overlap"));
        }
        out.push(a..=b);
    }
    Ok(out)
}

/// A Zenoh TCP endpoint `tcp/HOST:PORT` (the only transport the link is built with).
pub fn check_endpoint(e: &str) -> Result<(), String> {
    let rest = e
        .strip_prefix("tcp/")
        .ok_or_else(|| format!("endpoint `{e}`: expected tcp/HOST:PORT"))?;
    let (host, port) = rest
        .rsplit_once(':')
        .ok_or_else(|| format!("endpoint `{e}`: expected tcp/HOST:PORT"))?;
    if host.is_empty() || port.parse::<u16>().is_err() {
        return Err(format!(
            "endpoint `{e}`: expected tcp/HOST:PORT with a port 0-65535"
        ));
    }
    Ok(())
}

/// A free TCP port on the loopback interface for host 0's link (asked of the kernel,
/// then released: the link binds it a moment later).
pub fn free_loopback_endpoint() -> std::io::Result<String> {
    let l = std::net::TcpListener::bind("127.0.0.1:0")?;
    Ok(format!("tcp/127.0.0.1:{}", l.local_addr()?.port()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agents_split_evenly_in_contiguous_ranges() {
        let h = Hosts::split(6, 2, "tcp/127.0.0.1:7447").unwrap();
        assert_eq!(h.agents, vec![0..=2, 3..=5]);
        assert_eq!(h.remote_ranges(), "3-5");
        assert_eq!((h.host_of(2), h.host_of(3), h.count()), (0, 1, 2));
        let h = Hosts::split(7, 3, "tcp/10.0.0.1:7447").unwrap();
        assert_eq!(h.agents, vec![0..=2, 3..=4, 5..=6]);
        assert_eq!(h.remote_ranges(), "3-4,5-6");
        let h = Hosts::split(3, 3, "tcp/h:1").unwrap();
        assert_eq!(h.remote_ranges(), "1,2");
        assert_eq!(h.links_here(), [0, 1, 2]);
    }

    #[test]
    fn each_launcher_starts_only_its_hosts() {
        let mut h = Hosts::split(6, 2, "tcp/0.0.0.0:7447").unwrap();
        h.here = Here::Home;
        assert_eq!((h.links_here(), h.starts_host(1)), (vec![0], false));
        let far = Hosts::far(2, 4..=5, "tcp/10.0.0.1:7447").unwrap();
        assert_eq!(far.links_here(), [2]);
        assert_eq!((far.host_of(4), far.host_of(5), far.host_of(3)), (2, 2, 0));
        assert_eq!(far.agents[2], 4..=5);
        assert!(!far.agents[1].contains(&0) && !far.agents[1].contains(&4));
        assert!(Hosts::far(0, 3..=5, "tcp/a:1")
            .unwrap_err()
            .contains("world's"));
        assert!(Hosts::far(1, 0..=2, "tcp/a:1")
            .unwrap_err()
            .contains("agent 0 runs on host 0"));
    }

    #[test]
    fn bad_host_counts_and_endpoints_are_refused_with_the_reason() {
        assert_eq!(
            Hosts::split(6, 1, "tcp/a:1").unwrap_err(),
            "--hosts 1: at least 2 hosts"
        );
        assert_eq!(
            Hosts::split(2, 3, "tcp/a:1").unwrap_err(),
            "--hosts 3: more hosts than the scenario's 2 agents"
        );
        for bad in ["udp/a:1", "tcp/a", "tcp/:1", "tcp/a:99999"] {
            let e = check_endpoint(bad).unwrap_err();
            assert!(e.contains(bad) && e.contains("tcp/HOST:PORT"), "{e}");
        }
        assert!(check_endpoint("tcp/[::1]:7447").is_ok());
        let e = free_loopback_endpoint().unwrap();
        assert!(
            check_endpoint(&e).is_ok() && e.starts_with("tcp/127.0.0.1:"),
            "{e}"
        );
    }

    #[test]
    fn ranges_parse_and_print_alike() {
        let r = parse_ranges("0-2, 4,6-7").unwrap();
        assert_eq!(r, vec![0..=2, 4..=4, 6..=7]);
        assert_eq!(
            r.iter().map(range_text).collect::<Vec<_>>(),
            ["0-2", "4", "6-7"]
        );
        assert!(parse_ranges("3-1").unwrap_err().contains("A <= B"));
        assert!(parse_ranges("0-3,2-5").unwrap_err().contains("ascend"));
        assert_eq!(parse_ranges("").unwrap(), vec![]);
    }
}
