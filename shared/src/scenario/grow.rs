//! Swarms grown for measurement at any size: the built-in lattice scenario at one
//! density, and agents scattered uniformly over a square.

use super::{builtin, Scenario};
use crate::Vec3;
use rand::Rng;

/// The built-in `lattice-50` grown to `n` agents for `duration` s at the density of 1000
/// agents in a 400 m box (`--set initial.count=1000 --set initial.box_size=400`): a box of
/// side 400 √(n / 1000) m, at least 30 m.
pub fn lattice(n: usize, duration: f64) -> Scenario {
    let side = (400.0 * (n as f64 / 1000.0).sqrt()).max(30.0);
    let sets = [
        format!("initial.count={n}"),
        format!("initial.box_size={side:?}"),
        format!("run.duration={duration:?}"),
    ];
    let text = builtin("lattice-50").expect("lattice-50 is built in");
    Scenario::parse(text, &sets).expect("lattice-50 at any n >= 1 is valid")
}

/// `n` points drawn uniformly from the square [0, side)² in the plane z = 0.
pub fn scatter(rng: &mut impl Rng, n: usize, side: f64) -> Vec<Vec3> {
    (0..n)
        .map(|_| {
            Vec3::new(
                rng.random_range(0.0..side),
                rng.random_range(0.0..side),
                0.0,
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn lattice_has_n_agents_in_its_box() {
        let s = lattice(1000, 2.0);
        assert_eq!((s.n(), s.ticks), (1000, 200));
        // lattice-50 centres its box at (28, 24).
        let dx = |x: &Vec3| (x.x - 28.0).abs();
        let dy = |x: &Vec3| (x.y - 24.0).abs();
        let half = 200.0 + 1e-9;
        assert!(s.positions.iter().all(|x| dx(x) <= half && dy(x) <= half));
        assert!(s.positions.iter().any(|x| dx(x) > 150.0));
    }

    #[test]
    fn scatter_stays_in_the_square() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let x = scatter(&mut rng, 500, 7.0);
        assert_eq!(x.len(), 500);
        assert!(x
            .iter()
            .all(|p| (0.0..7.0).contains(&p.x) && (0.0..7.0).contains(&p.y) && p.z == 0.0));
    }
}
