//! The host's steal time from `/proc/stat`: CPU time the hypervisor gave to someone
//! else while this machine's virtual CPUs wanted to run. A realtime tick cannot be on
//! time while its CPU is taken away, so realtime summaries and `swarm bench` report it.

/// The machine's CPU time so far, all CPUs together (`/proc/stat`'s `cpu` line, in
/// clock ticks).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CpuTimes {
    /// user + nice + system + idle + iowait + irq + softirq + steal (guest time is
    /// already inside user and nice).
    pub total: u64,
    pub steal: u64,
}

impl CpuTimes {
    /// The aggregate `cpu ` line of the text of `/proc/stat`.
    pub fn parse(stat: &str) -> Option<CpuTimes> {
        let line = stat.lines().find(|l| l.starts_with("cpu "))?;
        let v: Vec<u64> = line
            .split_whitespace()
            .skip(1)
            .map(str::parse)
            .collect::<Result<_, _>>()
            .ok()?;
        if v.len() < 4 {
            return None;
        }
        let steal = v.get(7).copied().unwrap_or(0);
        Some(CpuTimes {
            total: v.iter().take(8).sum(),
            steal,
        })
    }

    /// Now, from `/proc/stat`; `None` where there is none.
    pub fn read() -> Option<CpuTimes> {
        CpuTimes::parse(&std::fs::read_to_string("/proc/stat").ok()?)
    }
}

/// Steal time between two readings, percent of all CPU time between them; `None` when
/// no time passed (or the readings are out of order).
pub fn steal_percent(from: CpuTimes, to: CpuTimes) -> Option<f64> {
    let total = to.total.checked_sub(from.total)?;
    let steal = to.steal.checked_sub(from.steal)?;
    (total > 0).then(|| 100.0 * steal as f64 / total as f64)
}

/// Steal time since `from` (read now); `None` if either reading is missing.
pub fn steal_percent_since(from: Option<CpuTimes>) -> Option<f64> {
    steal_percent(from?, CpuTimes::read()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    const STAT: &str = "cpu  100 20 30 800 10 0 5 35 7 0\n\
                        cpu0 50 10 15 400 5 0 3 17 3 0\n\
                        intr 1 2 3\n";

    #[test]
    fn the_aggregate_line_gives_total_and_steal() {
        let t = CpuTimes::parse(STAT).unwrap();
        assert_eq!(
            t,
            CpuTimes {
                total: 100 + 20 + 30 + 800 + 10 + 5 + 35,
                steal: 35
            }
        );
        // An old kernel without the steal column.
        assert_eq!(
            CpuTimes::parse("cpu 1 2 3 4\n"),
            Some(CpuTimes {
                total: 10,
                steal: 0
            })
        );
        assert_eq!(CpuTimes::parse("cpu0 1 2 3 4\n"), None);
        assert_eq!(CpuTimes::parse("cpu 1 x 3 4\n"), None);
    }

    #[test]
    fn steal_percent_is_the_share_of_the_interval() {
        let a = CpuTimes {
            total: 1000,
            steal: 10,
        };
        let b = CpuTimes {
            total: 1400,
            steal: 30,
        };
        assert_eq!(steal_percent(a, b), Some(5.0));
        assert_eq!(steal_percent(a, a), None);
        assert_eq!(steal_percent(b, a), None);
    }

    #[test]
    fn this_machine_has_a_reading() {
        let t = CpuTimes::read().unwrap();
        assert!(t.total > 0 && t.steal <= t.total, "{t:?}");
    }
}
