//! The built-in scenarios, embedded in the binary.

/// Built-in scenarios, embedded in the binary: (name, TOML text).
pub const BUILTINS: &[(&str, &str)] = &[
    (
        "paper-triangle",
        include_str!("../../scenarios/paper-triangle.toml"),
    ),
    (
        "paper-hexagon",
        include_str!("../../scenarios/paper-hexagon.toml"),
    ),
    (
        "paper-hexagon-no-potential",
        include_str!("../../scenarios/paper-hexagon-no-potential.toml"),
    ),
    (
        "octahedron-helix",
        include_str!("../../scenarios/octahedron-helix.toml"),
    ),
    (
        "cube-figure-eight",
        include_str!("../../scenarios/cube-figure-eight.toml"),
    ),
    (
        "paper-hexagon-safe",
        include_str!("../../scenarios/paper-hexagon-safe.toml"),
    ),
    (
        "lattice-50",
        include_str!("../../scenarios/lattice-50.toml"),
    ),
    (
        "lattice-1000-safe",
        include_str!("../../scenarios/lattice-1000-safe.toml"),
    ),
    (
        "soak-circle",
        include_str!("../../scenarios/soak-circle.toml"),
    ),
];

/// The TOML text of a built-in scenario.
pub fn builtin(name: &str) -> Option<&'static str> {
    BUILTINS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}
