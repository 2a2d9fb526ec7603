//! `swarm report`: a finished run's summary again, and for the paper's own
//! scenarios a line-by-line comparison with what the paper reports (docs/model.md, Scenarios):
//! what matches, what differs and why.

use crate::cli::ReportArgs;
use crate::{exit, CmdResult, Failure};
use anyhow::{anyhow, Context};
use contract::summary::Summary;
use shared::scenario::{builtin, Scenario};
use shared::trajectory::Trajectory;

/// The figures the comparison needs, from `summary.json` or, for a run that
/// never wrote one, from the recorded files.
struct Facts {
    agents: usize,
    contact_distance: f64,
    min_distance: f64,
    min_distance_time: f64,
    min_pair: [usize; 2],
    collisions: u64,
    /// All pairs i < j at the final tick.
    final_distances: Vec<f64>,
    final_rank: usize,
    final_velocity_error: f64,
    final_formation_error: f64,
    final_t: f64,
    /// First time from which the Laplacian rank stays `n - 1` to the end.
    rank_settled_at: Option<f64>,
    /// Largest `|u_i - f_r|` at the final tick (Fig. 9: inputs end at `f_r`).
    final_control_gap: Option<f64>,
    /// `E` of eq. (19) at the first and last tick.
    energy: (f64, f64),
    /// The largest rise of `E` over one recorded step, and its time.
    energy_rise: Option<(f64, f64)>,
    interrupted: bool,
}

pub fn report(a: &ReportArgs) -> CmdResult {
    let dir = &a.run_dir;
    if !dir.is_dir() {
        return Err(Failure::bad_input(anyhow!(
            "run folder {} does not exist",
            dir.display()
        )));
    }
    let summary_path = dir.join("summary.json");
    // Why there is no summary to print, if there is none.
    let mut missing =
        "no summary.json (the run did not finish: killed or still running)".to_string();
    let summary: Option<Summary> = match std::fs::read_to_string(&summary_path) {
        // A non-finite figure is written as null, which a Summary cannot hold:
        // then the recorded files speak instead.
        Ok(text) => match serde_json::from_str(&text) {
            Ok(s) => Some(s),
            Err(e) => {
                missing = format!("summary.json does not read as a summary ({e})");
                None
            }
        },
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(anyhow!("reading {}: {e}", summary_path.display()).into()),
    };
    // The recorded data, when there is any: the rank's settling time and the
    // final controls are only there; without a summary it is all we have.
    let run = if dir.join(viz::run::TRAJECTORY_FILE).is_file() {
        match viz::read_run(dir) {
            Ok(r) => Some(r),
            Err(e) if summary.is_some() => {
                eprintln!("swarm: warning: {e:#}; comparing from summary.json alone");
                None
            }
            Err(e) => return Err(Failure::bad_input(e)),
        }
    } else {
        None
    };
    let mut facts = match (&summary, &run) {
        (Some(s), r) => {
            println!("{}", s.human());
            from_summary(s, r.as_ref())
        }
        (None, Some(r)) => {
            println!(
                "{}: {missing}; figures from the recorded data",
                dir.display()
            );
            let f = from_data(r)?;
            print_partial(&f, r);
            f
        }
        (None, None) => {
            return Err(Failure::bad_input(anyhow!(
                "{} is not a run folder: it has neither summary.json nor {}",
                dir.display(),
                viz::run::TRAJECTORY_FILE
            )))
        }
    };
    println!("  run folder     {}", dir.display());
    let scenario_path = dir.join("scenario.toml");
    let text = std::fs::read_to_string(&scenario_path)
        .with_context(|| format!("reading {}", scenario_path.display()))
        .map_err(Failure::bad_input)?;
    let scenario = Scenario::parse(&text, &[])
        .map_err(|e| Failure::bad_input(anyhow!("{}: {e}", scenario_path.display())))?;
    if let (None, Some(r)) = (&summary, &run) {
        // Without a summary, the recorded ticks say whether the run got to its end.
        facts.interrupted = r.trajectory.ticks.last() < Some(&scenario.ticks);
    }
    println!();
    for line in compare(&scenario, &facts) {
        println!("{line}");
    }
    Ok(exit::OK)
}

fn from_summary(s: &Summary, run: Option<&viz::RunData>) -> Facts {
    Facts {
        agents: s.agents,
        contact_distance: s.contact_distance,
        min_distance: s.min_distance,
        min_distance_time: s.min_distance_time,
        min_pair: s.min_distance_pair,
        collisions: s.collisions,
        final_distances: s.final_distances.clone(),
        final_rank: s.final_laplacian_rank,
        final_velocity_error: s.final_velocity_error,
        final_formation_error: s.final_formation_error,
        final_t: s.final_tick as f64 * s.dt,
        rank_settled_at: run.and_then(|r| rank_settled_at(r, s.agents)),
        final_control_gap: run.and_then(final_control_gap),
        energy: (s.energy_initial, s.energy_final),
        energy_rise: run.and_then(energy_rise),
        interrupted: s.interrupted == Some(true),
    }
}

fn from_data(r: &viz::RunData) -> Result<Facts, Failure> {
    let tr = &r.trajectory;
    let n = tr.agents;
    let last = tr.len() - 1;
    let dist = |k: usize, i: usize, j: usize| norm(sub(tr.pos(k, i), tr.pos(k, j)));
    // d_min over the recorded ticks (every tick unless run.record_every > 1).
    let (mut min_distance, mut min_k, mut min_pair) = (f64::INFINITY, 0, [0, 0]);
    for k in 0..tr.len() {
        for i in 0..n {
            for j in i + 1..n {
                let d = dist(k, i, j);
                if d < min_distance {
                    (min_distance, min_k, min_pair) = (d, k, [i, j]);
                }
            }
        }
    }
    let mut final_distances = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            final_distances.push(dist(last, i, j));
        }
    }
    let m = &r.metrics;
    let lastm = m.ticks.len().checked_sub(1);
    Ok(Facts {
        agents: n,
        contact_distance: r.scenario.contact_distance(),
        min_distance,
        min_distance_time: tr.t[min_k],
        min_pair,
        collisions: r.contacts() as u64,
        final_distances,
        final_rank: lastm.map_or(0, |k| m.laplacian_rank[k] as usize),
        final_velocity_error: lastm.map_or(f64::NAN, |k| m.max_velocity_error[k]),
        final_formation_error: lastm.map_or(f64::NAN, |k| m.max_formation_error[k]),
        final_t: tr.t[last],
        rank_settled_at: rank_settled_at(r, n),
        final_control_gap: final_control_gap(r),
        energy: (
            m.energy.first().copied().unwrap_or(f64::NAN),
            m.energy.last().copied().unwrap_or(f64::NAN),
        ),
        energy_rise: energy_rise(r),
        interrupted: true,
    })
}

fn print_partial(f: &Facts, r: &viz::RunData) {
    println!(
        "  recorded       {} ticks to t = {:.2} s of {} agents",
        r.trajectory.len(),
        f.final_t,
        f.agents
    );
    println!(
        "  min distance   {:.4} m at t = {:.2} s (agents {} and {}); contact at 2 r_in = {}",
        f.min_distance, f.min_distance_time, f.min_pair[0], f.min_pair[1], f.contact_distance
    );
    println!("  contacts       {}", f.collisions);
    println!(
        "  last rank      {} of {}   velocity error {:.3e} m/s   formation error {:.3e} m",
        f.final_rank,
        f.agents.saturating_sub(1),
        f.final_velocity_error,
        f.final_formation_error
    );
}

fn rank_settled_at(r: &viz::RunData, n: usize) -> Option<f64> {
    let m = &r.metrics;
    let full = n.saturating_sub(1) as u32;
    if m.laplacian_rank.last() != Some(&full) {
        return None;
    }
    let k = m.laplacian_rank.iter().rposition(|&x| x != full);
    Some(match k {
        Some(k) => m.t[k + 1],
        None => m.t[0],
    })
}

fn final_control_gap(r: &viz::RunData) -> Option<f64> {
    let tr = &r.trajectory;
    let k = tr.len() - 1;
    let tick = tr.ticks[k];
    let ref_k = r.reference.ticks.iter().rposition(|&t| t == tick)?;
    let f = r.reference.f[ref_k];
    (0..tr.agents)
        .map(|i| norm(sub(tr.control(k, i), f)))
        .reduce(f64::max)
}

fn energy_rise(r: &viz::RunData) -> Option<(f64, f64)> {
    let m = &r.metrics;
    (1..m.energy.len())
        .map(|k| (m.energy[k] - m.energy[k - 1], m.t[k]))
        .filter(|(d, _)| d.is_finite())
        .max_by(|a, b| a.0.total_cmp(&b.0))
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Which of the paper's experiments a scenario is.
#[derive(Clone, Copy, PartialEq)]
enum Paper {
    /// Section 4.1, Figs. 6-10.
    Triangle,
    /// Section 4.2, Figs. 11a-13a: hexagon without `u_po`.
    HexagonNoPotential,
    /// The hexagon with the paper's own potential: not simulated in the paper.
    Hexagon,
}

const MATCH: &str = "  match    ";
const DIFFERS: &str = "  DIFFERS  ";
const NOTE: &str = "  note     ";

/// The comparison lines for `s` (one line per claim of the paper).
fn compare(s: &Scenario, f: &Facts) -> Vec<String> {
    let which = match s.name.as_str() {
        "paper-triangle" => Paper::Triangle,
        "paper-hexagon-no-potential" => Paper::HexagonNoPotential,
        "paper-hexagon" => Paper::Hexagon,
        other => {
            return vec![format!(
                "no comparison: `{other}` is not one of the paper's scenarios \
                 (paper-triangle, paper-hexagon-no-potential, paper-hexagon)"
            )]
        }
    };
    let mut out = Vec::new();
    out.push(match which {
        Paper::Triangle => "Compared with Qiao et al. (Drones 2022), Section 4.1 (triangle, Figs. 6-10):".to_string(),
        Paper::HexagonNoPotential => "Compared with Qiao et al. (Drones 2022), Section 4.2 (hexagon without u_po, Figs. 11a, 12a, 13a):".to_string(),
        Paper::Hexagon => "Compared with Qiao et al. (Drones 2022), Section 4.2 and Theorem 1 (hexagon with the paper's potential):".to_string(),
    });
    let line = |ok: bool, text: String| format!("{}{text}", if ok { MATCH } else { DIFFERS });

    // Setup: parameters the paper gives.
    let changed = paper_changes(s, which);
    if changed.is_empty() {
        out.push(format!(
            "{MATCH}setup: 6 agents, r_in = 3, r_out = 5, R = 10, k = 0.02, the paper's start positions and navigator"
        ));
    } else {
        out.push(line(
            false,
            format!("setup changed from the paper: {}", changed.join("; ")),
        ));
    }
    if f.interrupted {
        out.push(format!(
            "{NOTE}the run stopped early (t = {:.2} s): the final values are those of the last recorded tick",
            f.final_t
        ));
    }

    // Collisions: Fig. 7 (none) or Fig. 12a (some).
    let c = f.contact_distance;
    let none = f.min_distance > c;
    let where_ = format!(
        "d_min = {:.3} m at t = {:.2} s (agents {} and {}), {} contact(s)",
        f.min_distance, f.min_distance_time, f.min_pair[0], f.min_pair[1], f.collisions
    );
    match which {
        Paper::Triangle => out.push(line(
            none,
            format!("no collision, d_min > 2 r_in = {c} m (Fig. 7): {where_}"),
        )),
        Paper::Hexagon => out.push(line(
            none,
            format!("no collision by Theorem 1 (the paper shows no such run): {where_}"),
        )),
        Paper::HexagonNoPotential => out.push(line(
            !none,
            format!("agents collide without u_po, d_min < 2 r_in = {c} m (Fig. 12a): {where_}"),
        )),
    }
    if which != Paper::HexagonNoPotential && !none {
        out.push(format!(
            "{NOTE}why: the paper's draw of initial velocities is unknown and, with k = 0.02, the barrier is weak: \
             some draws reach contact (docs/model.md, Contacts); `swarm sweep {}` measures how many",
            s.name
        ));
    }

    // Formation: the distances converge to a, sqrt(3) a, 2a.
    let a = s.params.a();
    let expected = pair_distances(s);
    let gap = f
        .final_distances
        .iter()
        .zip(&expected)
        .map(|(d, e)| (d - e).abs())
        .fold(0.0, f64::max);
    let formed = expected.len() == f.final_distances.len() && gap < 1e-2;
    let levels = distinct(&f.final_distances, 0.05);
    let levels = levels
        .iter()
        .map(|v| format!("{v:.3}"))
        .collect::<Vec<_>>()
        .join(", ");
    let fig = match which {
        Paper::Triangle => "Fig. 7",
        _ => "Fig. 11a",
    };
    out.push(line(
        formed,
        format!(
            "formation reached ({fig}): final pair distances take the values {levels} m, \
             largest gap to the formation's {gap:.2e} m"
        ),
    ));
    if which == Paper::Triangle {
        out.push(format!(
            "{NOTE}the paper's text says 8, 13.68 and 16 m; the equilibrium of eqs. 10-18 is a, sqrt(3) a, 2a = {:.3}, {:.3}, {:.3} m: \
             13.68 is a slip in the paper (docs/model.md, Scenarios)",
            a,
            3f64.sqrt() * a,
            2.0 * a
        ));
    }

    // Velocities track v_r: Fig. 8 / 13a.
    let fig = match which {
        Paper::Triangle => "Fig. 8",
        _ => "Fig. 13a",
    };
    out.push(line(
        f.final_velocity_error < 1e-2,
        format!(
            "velocities track v_r ({fig}): max |v_i - v_r| = {:.2e} m/s at t = {:.2} s (formation error {:.2e} m)",
            f.final_velocity_error, f.final_t, f.final_formation_error
        ),
    ));

    // Control inputs end at f_r: Fig. 9 (x ~ 0, y slightly sinusoidal).
    if which == Paper::Triangle {
        match f.final_control_gap {
            Some(g) => out.push(line(
                g < 1e-2,
                format!(
                    "control inputs settle to the navigator's f_r = [0, sin(t/8)/3] (Fig. 9: x near 0, y a small sine): \
                     max |u_i - f_r| = {g:.2e} at the end"
                ),
            )),
            None => out.push(format!(
                "{NOTE}control inputs (Fig. 9): not compared, reference.csv has no row for the last tick"
            )),
        }
    }

    // Connectivity: Fig. 10.
    let full = f.agents.saturating_sub(1);
    let settled = match f.rank_settled_at {
        Some(t) => format!(", rank {full} from t = {t:.2} s on"),
        None => String::new(),
    };
    let fig = match which {
        Paper::Triangle => "Fig. 10",
        _ => "Lemma 1, not plotted for the hexagon",
    };
    out.push(line(
        f.final_rank == full,
        format!(
            "connected once formed, Laplacian rank {full} ({fig}): final rank {}{settled}",
            f.final_rank
        ),
    ));

    // Energy: the paper plots none; Theorem 1 argues E' <= 0 in continuous time.
    let rise = match f.energy_rise {
        Some((d, t)) if d > 0.0 => format!("; largest rise over one tick {d:.3e} at t = {t:.2} s"),
        Some(_) => "; it never rises".to_string(),
        None => String::new(),
    };
    out.push(format!(
        "{NOTE}energy E (eq. 19, not plotted in the paper) goes from {:.4} to {:.4e}{rise}",
        f.energy.0, f.energy.1
    ));

    // What the paper does not give.
    out.push(format!(
        "{NOTE}not given by the paper, so chosen here (docs/model.md, Scenarios): h = {}, dt = {} s, duration {} s, \
         initial velocities drawn uniformly from [-2, 2]^2 (the paper's draw is unknown, so transients, \
         d_min and its time differ from the paper's figures)",
        s.params.h, s.dt, s.duration
    ));
    if which == Paper::Hexagon {
        out.push(format!(
            "{NOTE}the paper runs the hexagon only without u_po (Fig. 12a) and with the potential of its ref. [28] \
             (Fig. 12b), both colliding; this run uses the paper's own potential (eq. 12) instead"
        ));
    }
    out
}

/// Differences from the paper's Section 4 setup, as `key = value (paper: value)`.
fn paper_changes(s: &Scenario, which: Paper) -> Vec<String> {
    let p = &s.params;
    let mut v = Vec::new();
    let mut num = |name: &str, got: f64, want: f64| {
        if (got - want).abs() > 1e-12 {
            v.push(format!("{name} = {got} (paper: {want})"));
        }
    };
    num("r_in", p.r_in, 3.0);
    num("r_out", p.r_out, 5.0);
    num("R", p.r_sense, 10.0);
    num("k", p.k, 0.02);
    num("k1", p.k1, 1.0);
    num("k2", p.k2, 1.0);
    let want_potential = which != Paper::HexagonNoPotential;
    if p.potential != want_potential {
        v.push(format!(
            "potential term u_po {} (paper: {})",
            if p.potential { "on" } else { "off" },
            if want_potential { "on" } else { "off" }
        ));
    }
    if s.n() != 6 {
        v.push(format!("{} agents (paper: 6)", s.n()));
    }
    if s.dimensions != 2 {
        v.push(format!("{}-D (paper: 2-D)", s.dimensions));
    }
    if !matches!(s.trajectory, Trajectory::PaperSine) {
        v.push("navigator is not the paper's x_r = [t, -64 sin(t/8)/3]".into());
    }
    // Positions and offsets: compare with the built-in, which holds the paper's.
    if let Some(reference) = builtin(&s.name).and_then(|t| Scenario::parse(t, &[]).ok()) {
        if reference.positions != s.positions {
            v.push("start positions differ from the paper's x_i(t0)".into());
        }
        if reference.offsets != s.offsets {
            v.push("formation offsets differ from the paper's".into());
        }
    }
    v
}

/// `|p_i* - p_j*|` for all pairs i < j: the final distances of a formed swarm.
fn pair_distances(s: &Scenario) -> Vec<f64> {
    let o = &s.offsets;
    let mut v = Vec::new();
    for i in 0..o.len() {
        for j in i + 1..o.len() {
            v.push((o[i] - o[j]).norm());
        }
    }
    v
}

/// The distinct values of `v` (sorted), merging those within `tol`.
fn distinct(v: &[f64], tol: f64) -> Vec<f64> {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    s.sort_by(f64::total_cmp);
    let mut out: Vec<f64> = Vec::new();
    for x in s {
        match out.last() {
            Some(&l) if x - l <= tol => {}
            _ => out.push(x),
        }
    }
    out
}
