//! The sensing filter: who is within `R` of whom, via a uniform grid of cell size `R`
//! so that it stays near O(n). Results are in ascending id order, so every caller
//! (simulator, world) sums and reports in the same order.

use crate::control::Neighbour;
use crate::Vec3;
use std::collections::HashMap;

type Cell = (i64, i64, i64);

/// The cell of side `cell` holding `p` (the one definition both indexes use, so they
/// group the agents alike).
fn cell_of(p: Vec3, cell: f64) -> Cell {
    let f = |x: f64| (x / cell).floor() as i64;
    (f(p.x), f(p.y), f(p.z))
}

/// A uniform grid over agent indices.
#[derive(Debug, Clone, Default)]
pub struct Grid {
    cell: f64,
    cells: HashMap<Cell, Vec<usize>>,
}

impl Grid {
    /// An empty grid with cells of side `cell` (> 0).
    pub fn new(cell: f64) -> Self {
        Self {
            cell,
            cells: HashMap::new(),
        }
    }

    /// A grid holding every position.
    pub fn build(positions: &[Vec3], cell: f64) -> Self {
        let mut g = Self::new(cell);
        for (i, p) in positions.iter().enumerate() {
            g.insert(i, *p);
        }
        g
    }

    fn key(&self, p: Vec3) -> Cell {
        cell_of(p, self.cell)
    }

    /// Refill with every position, reusing the cells' buffers (the per-tick path: no
    /// allocation once the swarm's cells exist). A cell left empty for a whole refill is
    /// dropped, so the map stays bounded as the swarm travels.
    pub fn refill(&mut self, positions: &[Vec3], cell: f64) {
        self.cell = cell;
        self.cells.retain(|_, v| {
            let keep = !v.is_empty();
            v.clear();
            keep
        });
        for (i, p) in positions.iter().enumerate() {
            self.insert(i, *p);
        }
    }

    pub fn insert(&mut self, index: usize, p: Vec3) {
        self.cells.entry(self.key(p)).or_default().push(index);
    }

    /// Indices in the 27 cells around `p` (unordered).
    pub fn candidates(&self, p: Vec3, out: &mut Vec<usize>) {
        out.clear();
        let (cx, cy, cz) = self.key(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(v) = self.cells.get(&(cx + dx, cy + dy, cz + dz)) {
                        out.extend_from_slice(v);
                    }
                }
            }
        }
    }

    /// Is any stored position (looked up in `positions`) closer than `dist` to `q`?
    /// `dist` must not exceed the cell size.
    pub fn any_within(&self, positions: &[Vec3], q: Vec3, dist: f64) -> bool {
        let mut c = Vec::new();
        self.candidates(q, &mut c);
        c.iter().any(|&j| (positions[j] - q).norm() < dist)
    }
}

/// Calls `f(i, j, d)` for every pair `i < j` with `d = |x_j - x_i| < radius`,
/// in ascending `(i, j)` order.
pub fn for_each_pair_within(positions: &[Vec3], radius: f64, mut f: impl FnMut(usize, usize, f64)) {
    let grid = Grid::build(positions, radius);
    let mut cand = Vec::new();
    for (i, &xi) in positions.iter().enumerate() {
        grid.candidates(xi, &mut cand);
        cand.retain(|&j| j > i);
        cand.sort_unstable();
        for &j in &cand {
            let d = (positions[j] - xi).norm();
            if d < radius {
                f(i, j, d);
            }
        }
    }
}

/// The sensing filter's per-tick index, rebuilt into reused buffers: the agents sorted
/// by cell with a counting sort over the box of cells they occupy, so that the cells
/// `(x, y, z - 1..=z + 1)` are one slice and a lookup is 9 slices, no hashing.
#[derive(Debug, Clone, Default)]
struct CellIndex {
    keys: Vec<Cell>,
    origin: Cell,
    /// Cells along y and along z.
    ny: i64,
    nz: i64,
    nx: i64,
    /// `order[start[c]..start[c + 1]]`: the agents of cell `c`, ascending.
    start: Vec<usize>,
    fill: Vec<usize>,
    order: Vec<usize>,
}

impl CellIndex {
    /// Rebuild for `positions`; false (and unusable) when their box of cells would hold
    /// many more cells than agents: a swarm spread far apart, for the hashed [`Grid`].
    fn rebuild(&mut self, positions: &[Vec3], cell: f64) -> bool {
        self.keys.clear();
        self.keys
            .extend(positions.iter().map(|&p| cell_of(p, cell)));
        let Some(&first) = self.keys.first() else {
            return true;
        };
        let (mut lo, mut hi) = (first, first);
        for k in &self.keys {
            lo = (lo.0.min(k.0), lo.1.min(k.1), lo.2.min(k.2));
            hi = (hi.0.max(k.0), hi.1.max(k.1), hi.2.max(k.2));
        }
        let span = |a: i64, b: i64| i128::from(b) - i128::from(a) + 1;
        let cells = span(lo.0, hi.0) * span(lo.1, hi.1) * span(lo.2, hi.2);
        if cells > 4 * positions.len() as i128 + 4096 {
            return false;
        }
        // Every span is now small, so the differences below fit.
        self.origin = lo;
        self.nx = (hi.0 - lo.0) + 1;
        self.ny = (hi.1 - lo.1) + 1;
        self.nz = (hi.2 - lo.2) + 1;
        let cells = cells as usize;
        self.start.clear();
        self.start.resize(cells + 1, 0);
        for &k in &self.keys {
            let c = self.id(k);
            self.start[c + 1] += 1;
        }
        for c in 0..cells {
            self.start[c + 1] += self.start[c];
        }
        self.fill.clear();
        self.fill.extend_from_slice(&self.start[..cells]);
        self.order.resize(positions.len(), 0);
        for (i, &k) in self.keys.iter().enumerate() {
            let c = self.id(k);
            self.order[self.fill[c]] = i;
            self.fill[c] += 1;
        }
        true
    }

    fn id(&self, k: Cell) -> usize {
        (((k.0 - self.origin.0) * self.ny + (k.1 - self.origin.1)) * self.nz
            + (k.2 - self.origin.2)) as usize
    }

    /// Calls `f` with slices that hold, between them, every agent in the 27 cells
    /// around agent `i`'s (`i` too, in no particular order).
    fn for_each_slice_around(&self, i: usize, mut f: impl FnMut(&[usize])) {
        let (kx, ky, kz) = self.keys[i];
        let (ox, oy, oz) = self.origin;
        let (y0, y1) = ((ky - 1).max(oy), (ky + 1).min(oy + self.ny - 1));
        let (z0, z1) = ((kz - 1).max(oz), (kz + 1).min(oz + self.nz - 1));
        // When the z run is the whole box (always for a planar swarm), the y run of
        // z runs is one slice too.
        let whole_z = z0 == oz && z1 == oz + self.nz - 1;
        let mut cells = |a: usize, b: usize| f(&self.order[self.start[a]..self.start[b + 1]]);
        for x in (kx - 1).max(ox)..=(kx + 1).min(ox + self.nx - 1) {
            if whole_z {
                cells(self.id((x, y0, z0)), self.id((x, y1, z1)));
            } else {
                for y in y0..=y1 {
                    cells(self.id((x, y, z0)), self.id((x, y, z1)));
                }
            }
        }
    }
}

/// The sensing filter's result for one tick: every pair within `R`, each agent's count of
/// neighbours, and (from [`Perception::update`]) every agent's neighbour records in one
/// flat buffer, reused from tick to tick, agent by agent. The world runs the filter right
/// after integrating the previous tick's commands, having slept while the agents computed
/// them, on cooled caches, where a list per agent (a heap buffer each, anywhere in memory)
/// cost it more than the filter's arithmetic, and it writes the records straight into
/// shared memory ([`Perception::find`], then [`Perception::place`]) rather than into this
/// buffer first.
#[derive(Debug, Default)]
pub struct Perception {
    /// `records[start[i]..start[i + 1]]`: the neighbours of agent i with `d < R`,
    /// ascending id (empty after [`Perception::find`] alone).
    records: Vec<Neighbour>,
    /// `start[i]`: the records of the agents before `i`.
    start: Vec<usize>,
    /// Every pair within `R` once, `(i, j, |x_j - x_i|)` with `i < j`, in ascending
    /// `(i, j)` order.
    pairs: Vec<(usize, usize, f64)>,
    fill: Vec<usize>,
    cand: Vec<usize>,
    spare: Vec<usize>,
    index: CellIndex,
    grid: Grid,
}

impl Perception {
    /// Recompute every agent's neighbours from the state (the sensing filter): the pairs,
    /// the counts and the records ([`Perception::neighbours`]).
    pub fn update(&mut self, x: &[Vec3], v: &[Vec3], r_sense: f64) {
        self.find(x, r_sense);
        self.fill_records(x, v);
    }

    /// After [`Perception::find`] on the state `x`, `v`: the records buffer, unless it
    /// is already filled for that state.
    pub fn fill_records(&mut self, x: &[Vec3], v: &[Vec3]) {
        if self.records.len() == self.start[x.len()] {
            return;
        }
        let mut records = std::mem::take(&mut self.records);
        let empty = Neighbour {
            id: 0,
            rel_x: Vec3::zeros(),
            rel_v: Vec3::zeros(),
        };
        records.resize(self.start[x.len()], empty);
        self.place(x, v, 0..x.len(), |at, _, nb| records[at] = nb);
        self.records = records;
    }

    /// The pairs within `R` and each agent's count of neighbours, without the records:
    /// [`Perception::pairs`], [`Perception::start`] and [`Perception::place`] hold until
    /// the next call; [`Perception::neighbours`] only once [`Perception::fill_records`]
    /// has run (it holds no record before).
    ///
    /// Each pair is tested once, for `i < j`. The test is symmetric to the bit (`x_i -
    /// x_j` is exactly `-(x_j - x_i)` in floating point).
    pub fn find(&mut self, x: &[Vec3], r_sense: f64) {
        let n = x.len();
        let Self {
            records,
            start,
            pairs,
            cand,
            spare,
            index,
            grid,
            ..
        } = self;
        records.clear();
        pairs.clear();
        let indexed = index.rebuild(x, r_sense);
        if !indexed {
            grid.refill(x, r_sense);
        }
        // `norm` is `sqrt(norm_squared)`, so `norm < R` needs `norm_squared < R^2 (1 + 3
        // eps)`: a pre-test on the square (with room to spare) that rejects no neighbour.
        let r2_above = r_sense * r_sense * (1.0 + 1e-12);
        // At most n - 1 - i candidates pass for agent i.
        cand.resize(n, 0);
        for (i, &xi) in x.iter().enumerate() {
            let mut len = 0;
            let mut gather = |agents: &[usize]| {
                for &j in agents {
                    // Without a branch: whether j passes is a coin toss, and a wrong
                    // guess costs more than the arithmetic.
                    cand[len] = j;
                    let near = (x[j] - xi).norm_squared() < r2_above;
                    len += usize::from((j > i) & near);
                }
            };
            if indexed {
                index.for_each_slice_around(i, gather);
            } else {
                grid.candidates(xi, spare);
                gather(spare);
            }
            let near = &mut cand[..len];
            near.sort_unstable();
            for &j in near.iter() {
                let d = (x[j] - xi).norm();
                if d < r_sense {
                    pairs.push((i, j, d));
                }
            }
        }
        // Where each list begins: the counts of the pairs, summed.
        start.clear();
        start.resize(n + 1, 0);
        for &(i, j, _) in pairs.iter() {
            start[i + 1] += 1;
            start[j + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
    }

    /// Hands every neighbour record of the agents in `agents` to `put(at, i, record)`,
    /// each once, `at` its place in the flat buffer of every agent's list (agent `i`'s
    /// from `start(i)` to `start(i + 1)`), from the state [`Perception::find`] saw.
    ///
    /// A counting sort over the pairs in order: list `j` gets its lower neighbours while
    /// `i` counts up to `j`, then its higher ones, so every list is ascending; each entry
    /// holds its own `x_j - x_i` and `v_j - v_i`, as a per-agent scan would compute them.
    pub fn place(
        &mut self,
        x: &[Vec3],
        v: &[Vec3],
        agents: std::ops::Range<usize>,
        mut put: impl FnMut(usize, usize, Neighbour),
    ) {
        let Self {
            start, pairs, fill, ..
        } = self;
        fill.clear();
        fill.extend_from_slice(&start[agents.clone()]);
        let mut entry = |i: usize, j: usize| {
            if agents.contains(&i) {
                let at = &mut fill[i - agents.start];
                let nb = Neighbour {
                    id: j as u32,
                    rel_x: x[j] - x[i],
                    rel_v: v[j] - v[i],
                };
                put(*at, i, nb);
                *at += 1;
            }
        };
        // Pairs `(i, j)` with `i < j` ascending: none past the range's last agent counts.
        for &(i, j, _) in pairs.iter().take_while(|p| p.0 < agents.end) {
            entry(i, j);
            entry(j, i);
        }
    }

    /// Agent `i`'s neighbours, ascending id, each relative to `i`.
    pub fn neighbours(&self, i: usize) -> &[Neighbour] {
        &self.records[self.start[i]..self.start[i + 1]]
    }

    /// How many neighbour records the agents of `agents` have between them.
    pub fn records_of(&self, agents: std::ops::Range<usize>) -> usize {
        self.start[agents.end] - self.start[agents.start]
    }

    /// The records of the agents before `i`: where agent `i`'s list begins in the flat
    /// buffer ([`Perception::place`]); `start(i + 1) - start(i)` is its length.
    pub fn start(&self, i: usize) -> usize {
        self.start[i]
    }

    /// Every pair within `R` once, `(i, j, |x_j - x_i|)` with `i < j`, in ascending
    /// `(i, j)` order: the sensing graph's edges as the metrics take them.
    pub fn pairs(&self) -> &[(usize, usize, f64)] {
        &self.pairs
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The sensing filter as it was written first: every agent scans the 27 hashed cells
    /// around its own, sorts the candidates and keeps those within `r`.
    fn per_agent_scan(x: &[Vec3], v: &[Vec3], r: f64) -> Vec<Vec<Neighbour>> {
        let grid = Grid::build(x, r);
        let mut cand = Vec::new();
        (0..x.len())
            .map(|i| {
                grid.candidates(x[i], &mut cand);
                cand.sort_unstable();
                cand.iter()
                    .filter(|&&j| j != i && (x[j] - x[i]).norm() < r)
                    .map(|&j| Neighbour {
                        id: j as u32,
                        rel_x: x[j] - x[i],
                        rel_v: v[j] - v[i],
                    })
                    .collect()
            })
            .collect()
    }

    fn bits(lists: &[Vec<Neighbour>]) -> Vec<Vec<(u32, [u64; 6])>> {
        lists
            .iter()
            .map(|l| {
                l.iter()
                    .map(|nb| {
                        let (a, b) = (nb.rel_x, nb.rel_v);
                        (nb.id, [a.x, a.y, a.z, b.x, b.y, b.z].map(f64::to_bits))
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn the_filter_equals_the_per_agent_scan_to_the_bit() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut p = Perception::default();
        let r = 10.0;
        for trial in 0..200 {
            let n = rng.random_range(0..300);
            let side = rng.random_range(5.0..400.0);
            let depth = if trial % 3 == 0 { side } else { 0.0 };
            let mut x: Vec<Vec3> = (0..n)
                .map(|_| {
                    Vec3::new(
                        rng.random_range(-side..side),
                        rng.random_range(-side..side),
                        rng.random_range(-depth..=depth),
                    )
                })
                .collect();
            match trial % 5 {
                // Points on cell borders, and some exactly on top of each other.
                1 => x
                    .iter_mut()
                    .step_by(3)
                    .for_each(|p| *p = p.map(|c| (c / r).round() * r)),
                2 if n > 1 => x[n - 1] = x[0],
                // One agent far away: the box of cells is too large, the hashed grid answers.
                3 if n > 0 => x[0] = Vec3::new(1e9, -1e9, 0.0),
                _ => {}
            }
            let v: Vec<Vec3> = (0..n)
                .map(|_| {
                    Vec3::new(
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-3.0..3.0),
                        0.1,
                    )
                })
                .collect();
            p.update(&x, &v, r);
            assert_eq!(
                bits(&(0..n).map(|i| p.neighbours(i).to_vec()).collect::<Vec<_>>()),
                bits(&per_agent_scan(&x, &v, r)),
                "trial {trial}"
            );
            // Every pair once, with its distance, and two records for it.
            let mut want = Vec::new();
            for_each_pair_within(&x, r, |i, j, d| want.push((i, j, d)));
            assert_eq!(p.pairs(), want.as_slice(), "trial {trial}");
            assert_eq!(p.records_of(0..n), 2 * want.len(), "trial {trial}");
            if n >= 2 {
                let half = n / 2;
                let lower: usize = (0..half).map(|i| p.neighbours(i).len()).sum();
                assert_eq!(p.records_of(0..half), lower, "trial {trial}");
                // A group's records placed by `place` (as the world writes them into
                // shared memory): each place of its agents' lists once, the lists' bits.
                let agents = n / 3..n - n / 4;
                let lists: Vec<Vec<Neighbour>> =
                    agents.clone().map(|i| p.neighbours(i).to_vec()).collect();
                let (base, len) = (p.start(agents.start), p.records_of(agents.clone()));
                let mut placed: Vec<Option<(usize, Neighbour)>> = vec![None; len];
                p.place(&x, &v, agents.clone(), |at, i, nb| {
                    assert!(
                        placed[at - base].replace((i, nb)).is_none(),
                        "trial {trial}"
                    );
                });
                let placed: Vec<(usize, Neighbour)> = placed.into_iter().flatten().collect();
                assert_eq!(placed.len(), len, "trial {trial}");
                let by_agent: Vec<Vec<Neighbour>> = agents
                    .clone()
                    .map(|i| placed.iter().filter(|e| e.0 == i).map(|e| e.1).collect())
                    .collect();
                assert_eq!(bits(&by_agent), bits(&lists), "trial {trial}");
            }
        }
        // The pairs and counts alone leave the lists to `fill_records`, which fills them
        // as `update` does.
        let x = [
            Vec3::zeros(),
            Vec3::new(3.0, 0.0, 0.0),
            Vec3::new(30.0, 0.0, 0.0),
        ];
        let v = [Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0), Vec3::zeros()];
        p.find(&x, r);
        assert_eq!(
            (p.pairs().len(), p.start(1), p.start(2), p.start(3)),
            (1, 1, 2, 2)
        );
        p.fill_records(&x, &v);
        assert_eq!(p.neighbours(0)[0].rel_v, Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(p.neighbours(1)[0].rel_x, Vec3::new(-3.0, 0.0, 0.0));
        assert!(p.neighbours(2).is_empty());
    }

    proptest! {
        #[test]
        fn grid_finds_exactly_the_brute_force_pairs(pts in prop::collection::vec((-50.0f64..50.0, -50.0f64..50.0, -5.0f64..5.0), 1..60)) {
            let x: Vec<Vec3> = pts.iter().map(|&(a, b, c)| Vec3::new(a, b, c)).collect();
            let v = vec![Vec3::zeros(); x.len()];
            let r = 10.0;
            let mut got = Vec::new();
            for_each_pair_within(&x, r, |i, j, d| got.push((i, j, d)));
            let mut want = Vec::new();
            for i in 0..x.len() {
                for j in i + 1..x.len() {
                    let d = (x[j] - x[i]).norm();
                    if d < r { want.push((i, j, d)); }
                }
            }
            prop_assert_eq!(&got, &want);
            let mut p = Perception::default();
            p.update(&x, &v, r);
            for i in 0..x.len() {
                let ids: Vec<usize> = p.neighbours(i).iter().map(|nb| nb.id as usize).collect();
                let want_i: Vec<usize> = (0..x.len()).filter(|&j| j != i && (x[j] - x[i]).norm() < r).collect();
                prop_assert_eq!(ids, want_i);
            }
        }
    }
}
