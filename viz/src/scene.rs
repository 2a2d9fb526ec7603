//! The Foxglove messages of one moment of a run: the 3-D scene and the poses.
//!
//! Owns how a moment (agent positions and velocities, the navigator) is drawn
//! with Foxglove's well-known message types from the SDK: [`scene_update`]
//! builds the `foxglove.SceneUpdate` (one sphere of diameter `2 r_in` per
//! agent, red while in contact, a line between agents closer than `R`, the
//! agents' ids as text, the navigator as a small dark sphere) and
//! [`pose_in_frame`] a `foxglove.PoseInFrame` whose +x axis points along the
//! velocity. The run log ([`crate::mcap_log`]) and the live server use the
//! same functions, so a file and a live view look the same. Everything is in
//! the frame [`FRAME`]; times are simulation times (s since the run's start).

use foxglove::messages::{
    line_primitive, Color, KeyValuePair, LinePrimitive, Point3, Pose, PoseInFrame, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp, Vector3,
};

/// Frame of every pose and scene entity.
pub const FRAME: &str = "world";

/// Id of the scene entity holding the agents (spheres, links, ids).
pub const AGENTS_ENTITY: &str = "agents";
/// Id of the scene entity holding the navigator.
pub const NAVIGATOR_ENTITY: &str = "navigator";

/// Colour of an agent in contact.
const CONTACT: Color = Color {
    r: 0.84,
    g: 0.15,
    b: 0.16,
    a: 1.0,
};
const LINK: Color = Color {
    r: 0.55,
    g: 0.55,
    b: 0.55,
    a: 0.9,
};
const LABEL: Color = Color {
    r: 0.1,
    g: 0.1,
    b: 0.1,
    a: 1.0,
};
const NAVIGATOR: Color = Color {
    r: 0.0,
    g: 0.0,
    b: 0.0,
    a: 0.85,
};
const IDENTITY: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

/// One moment of a run, as the scene needs it.
#[derive(Debug, Clone, Copy)]
pub struct Moment<'a> {
    /// Tick number (kept in the entities' metadata).
    pub tick: u64,
    /// Simulation time (s).
    pub t: f64,
    /// Agent positions, agent `i` at index `i`.
    pub positions: &'a [[f64; 3]],
    /// The navigator's position `x_r`, if known at this tick.
    pub navigator: Option<[f64; 3]>,
    /// Body radius `r_in` (m): spheres have diameter `2 r_in`, contact at `d <= 2 r_in`.
    pub body_radius: f64,
    /// Sensing radius `R` (m): agents closer than `R` are linked.
    pub sensing_radius: f64,
}

/// `t` (s) in nanoseconds; negative times clamp to 0.
pub fn nanos(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

/// `t` (s) as a Foxglove timestamp (seconds saturate at `u32::MAX`).
pub fn timestamp(t: f64) -> Timestamp {
    let ns = nanos(t);
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (ns % 1_000_000_000) as u32)
}

fn vector(p: [f64; 3]) -> Vector3 {
    Vector3 {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

fn pose(p: [f64; 3], q: [f64; 4]) -> Pose {
    Pose {
        position: Some(vector(p)),
        orientation: Some(Quaternion {
            x: q[0],
            y: q[1],
            z: q[2],
            w: q[3],
        }),
    }
}

/// The pose of a body at `p` moving with velocity `v`, at time `t`.
pub fn pose_in_frame(t: f64, p: [f64; 3], v: [f64; 3]) -> PoseInFrame {
    PoseInFrame {
        timestamp: Some(timestamp(t)),
        frame_id: FRAME.to_string(),
        pose: Some(pose(p, heading(v))),
    }
}

/// The figure palette as 0..1 RGBA, so the scene and the figures agree.
pub fn agent_color(i: usize) -> Color {
    let c = crate::plot::agent_color(i);
    let unit = |v: u8| f64::from(v) / 255.0;
    Color {
        r: unit(c.0),
        g: unit(c.1),
        b: unit(c.2),
        a: 1.0,
    }
}

fn distance(p: [f64; 3], q: [f64; 3]) -> f64 {
    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
}

fn entity(m: &Moment<'_>, id: &str) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(m.t)),
        frame_id: FRAME.to_string(),
        id: id.to_string(),
        // No lifetime: an entity stays until the next update replaces it.
        lifetime: None,
        frame_locked: false,
        metadata: vec![KeyValuePair {
            key: "tick".to_string(),
            value: m.tick.to_string(),
        }],
        ..SceneEntity::default()
    }
}

/// The scene of one moment: the entity [`AGENTS_ENTITY`] and, if the
/// navigator is known, the entity [`NAVIGATOR_ENTITY`].
pub fn scene_update(m: &Moment<'_>) -> SceneUpdate {
    let n = m.positions.len();
    let contact = 2.0 * m.body_radius;
    let mut in_contact = vec![false; n];
    let mut links = Vec::new();
    for i in 0..n {
        for j in (i + 1)..n {
            let (p, q) = (m.positions[i], m.positions[j]);
            let d = distance(p, q);
            if d <= contact {
                in_contact[i] = true;
                in_contact[j] = true;
            }
            if d < m.sensing_radius {
                links.push(Point3 {
                    x: p[0],
                    y: p[1],
                    z: p[2],
                });
                links.push(Point3 {
                    x: q[0],
                    y: q[1],
                    z: q[2],
                });
            }
        }
    }
    let mut agents = entity(m, AGENTS_ENTITY);
    agents.spheres = m
        .positions
        .iter()
        .enumerate()
        .map(|(i, &p)| SpherePrimitive {
            pose: Some(pose(p, IDENTITY)),
            size: Some(vector([contact; 3])),
            color: Some(if in_contact[i] {
                CONTACT
            } else {
                agent_color(i)
            }),
        })
        .collect();
    agents.texts = m
        .positions
        .iter()
        .enumerate()
        .map(|(i, &p)| TextPrimitive {
            pose: Some(pose([p[0], p[1], p[2] + m.body_radius + 1.0], IDENTITY)),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: Some(LABEL),
            text: i.to_string(),
        })
        .collect();
    if !links.is_empty() {
        agents.lines = vec![LinePrimitive {
            r#type: line_primitive::Type::LineList as i32,
            pose: Some(pose([0.0; 3], IDENTITY)),
            thickness: 2.0,
            scale_invariant: true,
            points: links,
            color: Some(LINK),
            ..LinePrimitive::default()
        }];
    }
    let mut entities = vec![agents];
    if let Some(x) = m.navigator {
        let mut navigator = entity(m, NAVIGATOR_ENTITY);
        navigator.spheres = vec![SpherePrimitive {
            pose: Some(pose(x, IDENTITY)),
            size: Some(vector([m.body_radius; 3])),
            color: Some(NAVIGATOR),
        }];
        entities.push(navigator);
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// Quaternion `[x, y, z, w]` turning +x onto the direction of `v` (yaw about
/// z, then pitch); identity when `v` is about zero.
pub fn heading(v: [f64; 3]) -> [f64; 4] {
    let horizontal = v[0].hypot(v[1]);
    if horizontal.hypot(v[2]) < 1e-12 {
        return IDENTITY;
    }
    let yaw = v[1].atan2(v[0]);
    let pitch = -v[2].atan2(horizontal);
    let (sz, cz) = (yaw / 2.0).sin_cos();
    let (sy, cy) = (pitch / 2.0).sin_cos();
    // q = q_z(yaw) * q_y(pitch)
    [-sz * sy, cz * sy, sz * cy, cz * cy]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
        // v' = q v q*, via t = 2 q_vec x v; v' = v + w t + q_vec x t
        let (x, y, z, w) = (q[0], q[1], q[2], q[3]);
        let t = [
            2.0 * (y * v[2] - z * v[1]),
            2.0 * (z * v[0] - x * v[2]),
            2.0 * (x * v[1] - y * v[0]),
        ];
        [
            v[0] + w * t[0] + (y * t[2] - z * t[1]),
            v[1] + w * t[1] + (z * t[0] - x * t[2]),
            v[2] + w * t[2] + (x * t[1] - y * t[0]),
        ]
    }

    #[test]
    fn heading_turns_x_onto_the_velocity() {
        for v in [
            [1.0_f64, 0.0, 0.0],
            [0.0, 2.0, 0.0],
            [-1.0, -1.0, 0.5],
            [0.3, -0.2, -2.0],
        ] {
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            let r = rotate(heading(v), [1.0, 0.0, 0.0]);
            for a in 0..3 {
                assert!((r[a] - v[a] / n).abs() < 1e-12, "{v:?} -> {r:?}");
            }
        }
        assert_eq!(heading([0.0; 3]), IDENTITY);
    }

    #[test]
    fn timestamps_split_seconds_and_nanoseconds() {
        let ts = timestamp(12.345_678_9);
        assert_eq!((ts.sec(), ts.nsec()), (12, 345_678_900));
        assert_eq!(timestamp(-1.0), Timestamp::new(0, 0));
        assert_eq!(nanos(4.0), 4_000_000_000);
    }

    #[test]
    fn scene_marks_contacts_red_and_links_agents_within_sensing_range() {
        // 0 and 1 touch (d = 5 <= 6), 1 and 2 see each other (d = 9 < 10),
        // 3 is alone (d = 30 from 2).
        let positions = [
            [0.0, 0.0, 0.0],
            [5.0, 0.0, 0.0],
            [14.0, 0.0, 0.0],
            [44.0, 0.0, 0.0],
        ];
        let m = Moment {
            tick: 7,
            t: 0.07,
            positions: &positions,
            navigator: Some([1.0, 2.0, 3.0]),
            body_radius: 3.0,
            sensing_radius: 10.0,
        };
        let scene = scene_update(&m);
        assert_eq!(scene.entities.len(), 2);
        let agents = &scene.entities[0];
        assert_eq!(
            (agents.id.as_str(), agents.frame_id.as_str()),
            ("agents", "world")
        );
        assert_eq!(agents.metadata[0].value, "7");
        let colors: Vec<Color> = agents.spheres.iter().map(|s| s.color.unwrap()).collect();
        assert_eq!(&colors[..2], &[CONTACT, CONTACT]);
        assert_eq!(&colors[2..], &[agent_color(2), agent_color(3)]);
        assert_ne!(agent_color(2), CONTACT);
        for s in &agents.spheres {
            assert_eq!(s.size, Some(vector([6.0; 3])), "diameter 2 r_in");
        }
        // Links 0-1 and 1-2: two segments, four points.
        let xs: Vec<f64> = agents.lines[0].points.iter().map(|p| p.x).collect();
        assert_eq!(xs, [0.0, 5.0, 5.0, 14.0]);
        assert_eq!(agents.lines[0].r#type, 2, "LINE_LIST");
        let ids: Vec<&str> = agents.texts.iter().map(|t| t.text.as_str()).collect();
        assert_eq!(ids, ["0", "1", "2", "3"]);
        let navigator = &scene.entities[1];
        assert_eq!(navigator.id, "navigator");
        let p = navigator.spheres[0].pose.unwrap().position.unwrap();
        assert_eq!([p.x, p.y, p.z], [1.0, 2.0, 3.0]);

        // Far apart and no navigator: no links, one entity.
        let lonely = [[0.0; 3], [100.0, 0.0, 0.0]];
        let scene = scene_update(&Moment {
            positions: &lonely,
            navigator: None,
            ..m
        });
        assert_eq!(scene.entities.len(), 1);
        assert!(scene.entities[0].lines.is_empty());
    }
}
