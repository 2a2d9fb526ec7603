//! The `[navigator]` section: which trajectory the reference follows, and its parameters.

use super::validate::{finite, vector};
use super::{NavigatorSection, ScenarioError, R};
use crate::trajectory::Trajectory;
use crate::Vec3;

pub(super) fn parse_trajectory(n: &NavigatorSection, dims: usize) -> R<Trajectory> {
    let vec_or = |key: &str, v: &Option<Vec<f64>>, default: Vec3| -> R<Vec3> {
        match v {
            Some(v) => vector(&format!("navigator.{key}"), v, dims),
            None => Ok(default),
        }
    };
    let num = |key: &str, v: Option<f64>| -> R<f64> {
        let v = v.ok_or_else(|| {
            ScenarioError::at(
                &format!("navigator.{key}"),
                format!("missing for trajectory `{}`", n.trajectory),
            )
        })?;
        finite(&format!("navigator.{key}"), v)?;
        Ok(v)
    };
    let unused = |allowed: &[&str]| -> R<()> {
        let given = [
            ("start", n.start.is_some()),
            ("velocity", n.velocity.is_some()),
            ("center", n.center.is_some()),
            ("radius", n.radius.is_some()),
            ("period", n.period.is_some()),
            ("climb_rate", n.climb_rate.is_some()),
            ("size", n.size.is_some()),
            ("position", n.position.is_some()),
        ];
        for (k, g) in given {
            if g && !allowed.contains(&k) {
                return Err(ScenarioError::at(
                    &format!("navigator.{k}"),
                    format!(
                        "not a parameter of trajectory `{}` (it takes: {})",
                        n.trajectory,
                        if allowed.is_empty() {
                            "none".to_string()
                        } else {
                            allowed.join(", ")
                        }
                    ),
                ));
            }
        }
        Ok(())
    };
    let positive = |key: &str, v: f64| -> R<f64> {
        if v > 0.0 {
            Ok(v)
        } else {
            Err(ScenarioError::at(
                &format!("navigator.{key}"),
                format!("must be > 0, not {v}"),
            ))
        }
    };
    Ok(match n.trajectory.as_str() {
        "paper-sine" => {
            unused(&[])?;
            Trajectory::PaperSine
        }
        "line" => {
            unused(&["start", "velocity"])?;
            Trajectory::Line {
                start: vec_or("start", &n.start, Vec3::zeros())?,
                velocity: vec_or("velocity", &n.velocity, Vec3::new(1.0, 0.0, 0.0))?,
            }
        }
        "circle" => {
            unused(&["center", "radius", "period", "climb_rate"])?;
            Trajectory::Circle {
                center: vec_or("center", &n.center, Vec3::zeros())?,
                radius: positive("radius", num("radius", n.radius)?)?,
                period: positive("period", num("period", n.period)?)?,
                climb_rate: match n.climb_rate {
                    Some(c) => num("climb_rate", Some(c))?,
                    None => 0.0,
                },
            }
        }
        "figure-eight" => {
            unused(&["center", "size", "period"])?;
            Trajectory::FigureEight {
                center: vec_or("center", &n.center, Vec3::zeros())?,
                size: positive("size", num("size", n.size)?)?,
                period: positive("period", num("period", n.period)?)?,
            }
        }
        "hover" => {
            unused(&["position"])?;
            Trajectory::Hover { position: vec_or("position", &n.position, Vec3::zeros())? }
        }
        other => {
            return Err(ScenarioError::at(
                "navigator.trajectory",
                format!("unknown trajectory `{other}` (one of paper-sine, line, circle, figure-eight, hover)"),
            ))
        }
    })
}
