//! Formation shapes: the desired offsets `p_i*` (eq. 15 spacing by default).

use crate::Vec3;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A named formation shape; `Offsets` lists them explicitly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Shape {
    /// Paper Fig. 5: rows of a triangle (n = 1, 3, 6, 10, ...).
    Triangle,
    /// Regular hexagon of radius `s` (n = 6), or with a centre agent (n = 7).
    Hexagon,
    /// Agents on the x axis, `s` apart.
    Line,
    /// Regular polygon of n with side `s`.
    Ring,
    /// Square grid, `ceil(sqrt n)` columns.
    Grid,
    /// Triangular lattice of n, filled row by row.
    Lattice,
    /// Regular octahedron with edge `s` (n = 6, 3-D).
    Octahedron,
    /// Cubic lattice of m^3 agents with edge `s` (n = 8, 27, ..., 3-D).
    Cube,
}

impl Shape {
    pub const ALL: [&'static str; 8] = [
        "triangle",
        "hexagon",
        "line",
        "ring",
        "grid",
        "lattice",
        "octahedron",
        "cube",
    ];

    pub fn name(self) -> &'static str {
        match self {
            Shape::Triangle => "triangle",
            Shape::Hexagon => "hexagon",
            Shape::Line => "line",
            Shape::Ring => "ring",
            Shape::Grid => "grid",
            Shape::Lattice => "lattice",
            Shape::Octahedron => "octahedron",
            Shape::Cube => "cube",
        }
    }

    fn needs_3d(self) -> bool {
        matches!(self, Shape::Octahedron | Shape::Cube)
    }
}

/// Why a shape cannot hold `n` agents.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FormationError {
    /// The shape is defined for other agent counts only.
    #[error("shape `{shape}` cannot hold {n} agents ({allowed})")]
    Count {
        shape: &'static str,
        n: usize,
        allowed: String,
    },
    /// A 3-D shape in a 2-D scenario.
    #[error("shape `{shape}` is 3-D; set dimensions = 3")]
    NeedsThreeD { shape: &'static str },
}

/// The offsets of `n` agents in `shape` with unit distance `s`.
pub fn offsets(
    shape: Shape,
    n: usize,
    s: f64,
    dimensions: usize,
) -> Result<Vec<Vec3>, FormationError> {
    if shape.needs_3d() && dimensions != 3 {
        return Err(FormationError::NeedsThreeD {
            shape: shape.name(),
        });
    }
    let count = |allowed: &str| FormationError::Count {
        shape: shape.name(),
        n,
        allowed: allowed.to_string(),
    };
    let h3 = 3f64.sqrt() / 2.0;
    Ok(match shape {
        Shape::Triangle => {
            let rows = (1..=n).find(|r| r * (r + 1) / 2 >= n).unwrap_or(1);
            if rows * (rows + 1) / 2 != n || n == 0 {
                return Err(count("a triangular number: 1, 3, 6, 10, 15, ..."));
            }
            let mut out = Vec::with_capacity(n);
            for row in 0..rows {
                for col in 0..rows - row {
                    out.push(Vec3::new(
                        (col as f64 + row as f64 / 2.0) * s,
                        row as f64 * h3 * s,
                        0.0,
                    ));
                }
            }
            out
        }
        Shape::Hexagon => {
            if n != 6 && n != 7 {
                return Err(count("6, or 7 with a centre agent"));
            }
            let mut out: Vec<Vec3> = (0..6)
                .map(|i| {
                    Vec3::new(
                        s * (PI * i as f64 / 3.0).cos(),
                        s * (PI * i as f64 / 3.0).sin(),
                        0.0,
                    )
                })
                .collect();
            if n == 7 {
                out.push(Vec3::zeros());
            }
            out
        }
        Shape::Line => (0..n).map(|i| Vec3::new(i as f64 * s, 0.0, 0.0)).collect(),
        Shape::Ring => {
            if n < 2 {
                return Err(count("at least 2"));
            }
            let radius = s / (2.0 * (PI / n as f64).sin());
            (0..n)
                .map(|i| {
                    let th = 2.0 * PI * i as f64 / n as f64;
                    Vec3::new(radius * th.cos(), radius * th.sin(), 0.0)
                })
                .collect()
        }
        Shape::Grid => {
            let cols = (n as f64).sqrt().ceil().max(1.0) as usize;
            (0..n)
                .map(|i| Vec3::new((i % cols) as f64 * s, (i / cols) as f64 * s, 0.0))
                .collect()
        }
        Shape::Lattice => {
            let cols = (n as f64).sqrt().ceil().max(1.0) as usize;
            (0..n)
                .map(|i| {
                    let (row, col) = (i / cols, i % cols);
                    let shift = if row % 2 == 1 { 0.5 } else { 0.0 };
                    Vec3::new((col as f64 + shift) * s, row as f64 * h3 * s, 0.0)
                })
                .collect()
        }
        Shape::Octahedron => {
            if n != 6 {
                return Err(count("6"));
            }
            let q = s / 2f64.sqrt();
            vec![
                Vec3::new(q, 0.0, 0.0),
                Vec3::new(0.0, q, 0.0),
                Vec3::new(-q, 0.0, 0.0),
                Vec3::new(0.0, -q, 0.0),
                Vec3::new(0.0, 0.0, q),
                Vec3::new(0.0, 0.0, -q),
            ]
        }
        Shape::Cube => {
            let m = (1..=n).find(|m| m * m * m >= n).unwrap_or(1);
            if m * m * m != n || m < 2 {
                return Err(count("a cube number: 8, 27, 64, ..."));
            }
            (0..n)
                .map(|i| {
                    Vec3::new(
                        (i % m) as f64 * s,
                        ((i / m) % m) as f64 * s,
                        (i / (m * m)) as f64 * s,
                    )
                })
                .collect()
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair_distances(o: &[Vec3]) -> Vec<f64> {
        let mut d = Vec::new();
        for i in 0..o.len() {
            for j in i + 1..o.len() {
                d.push((o[i] - o[j]).norm());
            }
        }
        d
    }

    #[test]
    fn triangle_is_the_papers_fig5() {
        let a = 8.0;
        let o = offsets(Shape::Triangle, 6, a, 2).unwrap();
        let h = a * 3f64.sqrt() / 2.0;
        let want = [
            (0.0, 0.0),
            (a, 0.0),
            (2.0 * a, 0.0),
            (a / 2.0, h),
            (1.5 * a, h),
            (a, 2.0 * h),
        ];
        for (p, w) in o.iter().zip(want) {
            assert!(
                (p.x - w.0).abs() < 1e-12 && (p.y - w.1).abs() < 1e-12,
                "{p:?} vs {w:?}"
            );
        }
    }

    #[test]
    fn nearest_neighbours_sit_at_the_spacing() {
        for (shape, n, dims) in [
            (Shape::Hexagon, 6, 2),
            (Shape::Ring, 9, 2),
            (Shape::Grid, 12, 2),
            (Shape::Lattice, 20, 2),
            (Shape::Octahedron, 6, 3),
            (Shape::Cube, 8, 3),
            (Shape::Line, 5, 2),
        ] {
            let o = offsets(shape, n, 8.0, dims).unwrap();
            assert_eq!(o.len(), n);
            let min = pair_distances(&o).into_iter().fold(f64::INFINITY, f64::min);
            assert!((min - 8.0).abs() < 1e-9, "{shape:?}: {min}");
        }
    }

    #[test]
    fn wrong_counts_are_refused() {
        assert!(matches!(
            offsets(Shape::Triangle, 5, 8.0, 2),
            Err(FormationError::Count { .. })
        ));
        assert!(matches!(
            offsets(Shape::Cube, 9, 8.0, 3),
            Err(FormationError::Count { .. })
        ));
        assert!(matches!(
            offsets(Shape::Octahedron, 6, 8.0, 2),
            Err(FormationError::NeedsThreeD { .. })
        ));
    }
}
