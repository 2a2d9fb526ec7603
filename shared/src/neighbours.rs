//! The sensing filter: who is within `R` of whom, via a uniform grid of cell size `R`
//! so that it stays near O(n). Results are in ascending id order, so every caller
//! (simulator, world) sums and reports in the same order.

use crate::control::Neighbour;
use crate::Vec3;
use std::collections::HashMap;

type Cell = (i64, i64, i64);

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
        let f = |x: f64| (x / self.cell).floor() as i64;
        (f(p.x), f(p.y), f(p.z))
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

/// Reusable buffers for the per-tick neighbour lists of all agents.
#[derive(Debug, Default)]
pub struct Perception {
    /// `lists[i]`: the neighbours of agent i with `d < R`, ascending id.
    pub lists: Vec<Vec<Neighbour>>,
    cand: Vec<usize>,
    grid: Grid,
}

impl Perception {
    /// Recompute every agent's neighbour list from the state (the sensing filter).
    pub fn update(&mut self, x: &[Vec3], v: &[Vec3], r_sense: f64) {
        let n = x.len();
        self.lists.resize_with(n, Vec::new);
        self.grid.refill(x, r_sense);
        for i in 0..n {
            self.grid.candidates(x[i], &mut self.cand);
            self.cand.sort_unstable();
            let list = &mut self.lists[i];
            list.clear();
            for &j in &self.cand {
                if j == i {
                    continue;
                }
                let rel_x = x[j] - x[i];
                if rel_x.norm() < r_sense {
                    list.push(Neighbour {
                        id: j as u32,
                        rel_x,
                        rel_v: v[j] - v[i],
                    });
                }
            }
        }
    }

    /// The most neighbours any agent has this tick.
    pub fn max_degree(&self) -> usize {
        self.lists.iter().map(Vec::len).max().unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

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
                let ids: Vec<usize> = p.lists[i].iter().map(|n| n.id as usize).collect();
                let want_i: Vec<usize> = (0..x.len()).filter(|&j| j != i && (x[j] - x[i]).norm() < r).collect();
                prop_assert_eq!(ids, want_i);
            }
        }
    }
}
