//! JSON Schemas of the messages in `run.mcap`.
//!
//! Owns the schema text of the two Foxglove message types the log uses
//! (`foxglove.SceneUpdate`, `foxglove.PoseInFrame`, with the field names,
//! types and required lists of Foxglove's published schemas, without the
//! optional `message_id`/`lineage` additions) and of this project's own
//! `swarm.AgentCommand`, `swarm.Metrics` and `swarm.Event`. The schemas are
//! built from small pieces (time, vector, pose, colour) so every nested type
//! is spelled the same way everywhere. Nested types are inlined rather than
//! shared through `$ref` (Foxglove resolves internal references, but inlined
//! schemas read the same in every tool). Schema encoding `jsonschema`,
//! message encoding `json`, and the `foxglove.*` names are what Foxglove
//! needs to recognise a message as one of its own types.

use serde_json::{json, Value};

/// Schema name of the scene topic.
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";
/// Schema name of the pose topics.
pub const POSE_IN_FRAME: &str = "foxglove.PoseInFrame";
/// Schema name of the per-agent command topics.
pub const AGENT_COMMAND: &str = "swarm.AgentCommand";
/// Schema name of the metrics topic.
pub const METRICS: &str = "swarm.Metrics";
/// Schema name of the events topic.
pub const EVENT: &str = "swarm.Event";

fn number(description: &str) -> Value {
    json!({ "type": "number", "description": description })
}

fn object(title: &str, description: &str, properties: Value, required: &[&str]) -> Value {
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

fn time(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "properties": {
            "sec": { "type": "integer", "minimum": 0 },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 }
        },
        "description": description,
    })
}

fn duration(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "duration",
        "properties": {
            "sec": { "type": "integer" },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 }
        },
        "description": description,
    })
}

fn vector3(description: &str) -> Value {
    object(
        "foxglove.Vector3",
        description,
        json!({
            "x": number("x coordinate length"),
            "y": number("y coordinate length"),
            "z": number("z coordinate length"),
        }),
        &["x", "y", "z"],
    )
}

fn point3(description: &str) -> Value {
    object(
        "foxglove.Point3",
        description,
        json!({
            "x": number("x coordinate position"),
            "y": number("y coordinate position"),
            "z": number("z coordinate position"),
        }),
        &["x", "y", "z"],
    )
}

fn quaternion(description: &str) -> Value {
    object(
        "foxglove.Quaternion",
        description,
        json!({
            "x": number("x value"),
            "y": number("y value"),
            "z": number("z value"),
            "w": number("w value"),
        }),
        &["x", "y", "z", "w"],
    )
}

fn pose(description: &str) -> Value {
    object(
        "foxglove.Pose",
        description,
        json!({
            "position": vector3("Point denoting position in 3D space"),
            "orientation": quaternion("Quaternion denoting orientation in 3D space"),
        }),
        &["position", "orientation"],
    )
}

fn color(description: &str) -> Value {
    object(
        "foxglove.Color",
        description,
        json!({
            "r": number("Red value between 0 and 1"),
            "g": number("Green value between 0 and 1"),
            "b": number("Blue value between 0 and 1"),
            "a": number("Alpha value between 0 and 1"),
        }),
        &["r", "g", "b", "a"],
    )
}

fn array(items: Value, description: &str) -> Value {
    json!({ "type": "array", "items": items, "description": description })
}

fn boolean(description: &str) -> Value {
    json!({ "type": "boolean", "description": description })
}

fn string(description: &str) -> Value {
    json!({ "type": "string", "description": description })
}

fn indices() -> Value {
    array(
        json!({ "type": "integer", "minimum": 0 }),
        "Indices into the `points` and `colors` attribute arrays, which can be used to avoid duplicating attribute data.",
    )
}

fn scene_entity() -> Value {
    let arrow = object(
        "foxglove.ArrowPrimitive",
        "A primitive representing an arrow",
        json!({
            "pose": pose("Position of the arrow's tail and orientation of the arrow. Identity orientation means the arrow points in the +x direction."),
            "shaft_length": number("Length of the arrow shaft"),
            "shaft_diameter": number("Diameter of the arrow shaft"),
            "head_length": number("Length of the arrow head"),
            "head_diameter": number("Diameter of the arrow head"),
            "color": color("Color of the arrow"),
        }),
        &[
            "pose",
            "shaft_length",
            "shaft_diameter",
            "head_length",
            "head_diameter",
            "color",
        ],
    );
    let cube = object(
        "foxglove.CubePrimitive",
        "A primitive representing a cube or rectangular prism",
        json!({
            "pose": pose("Position of the center of the cube and orientation of the cube"),
            "size": vector3("Size of the cube along each axis"),
            "color": color("Color of the cube"),
        }),
        &["pose", "size", "color"],
    );
    let sphere = object(
        "foxglove.SpherePrimitive",
        "A primitive representing a sphere or ellipsoid",
        json!({
            "pose": pose("Position of the center of the sphere and orientation of the sphere"),
            "size": vector3("Size (diameter) of the sphere along each axis"),
            "color": color("Color of the sphere"),
        }),
        &["pose", "size", "color"],
    );
    let cylinder = object(
        "foxglove.CylinderPrimitive",
        "A primitive representing a cylinder, elliptic cylinder, or truncated cone",
        json!({
            "pose": pose("Position of the center of the cylinder and orientation of the cylinder. The flat face(s) are perpendicular to the z-axis."),
            "size": vector3("Size of the cylinder's bounding box"),
            "bottom_scale": number("0-1, ratio of the diameter of the cylinder's bottom face (min z) to the bottom of the bounding box"),
            "top_scale": number("0-1, ratio of the diameter of the cylinder's top face (max z) to the top of the bounding box"),
            "color": color("Color of the cylinder"),
        }),
        &["pose", "size", "bottom_scale", "top_scale", "color"],
    );
    let line_type = json!({
        "title": "foxglove.LineType",
        "description": "Drawing primitive to use for lines",
        "oneOf": [
            { "title": "LINE_STRIP", "const": 0, "description": "Connected line segments: 0-1, 1-2, ..., (n-1)-n" },
            { "title": "LINE_LOOP", "const": 1, "description": "Closed polygon: 0-1, 1-2, ..., (n-1)-n, n-0" },
            { "title": "LINE_LIST", "const": 2, "description": "Individual line segments: 0-1, 2-3, 4-5, ..." }
        ]
    });
    let line = object(
        "foxglove.LinePrimitive",
        "A primitive representing a series of points connected by lines",
        json!({
            "type": line_type,
            "pose": pose("Origin of lines relative to reference frame"),
            "thickness": number("Line thickness"),
            "scale_invariant": boolean("Indicates whether `thickness` is a fixed size in screen pixels (true), or specified in world coordinates and scales with distance from the camera (false)"),
            "points": array(point3("A point representing a position in 3D space"), "Points along the line"),
            "color": color("Solid color to use for the whole line. Ignored if `colors` is non-empty."),
            "colors": array(color("A color in RGBA format"), "Per-point colors (if non-empty, must have the same length as `points`)."),
            "indices": indices(),
        }),
        &[
            "type",
            "pose",
            "thickness",
            "scale_invariant",
            "points",
            "color",
            "colors",
            "indices",
        ],
    );
    let triangles = object(
        "foxglove.TriangleListPrimitive",
        "A primitive representing a set of triangles or a surface tiled by triangles",
        json!({
            "pose": pose("Origin of triangles relative to reference frame"),
            "points": array(point3("A point representing a position in 3D space"), "Vertices to use for triangles, interpreted as a list of triples (0-1-2, 3-4-5, ...)"),
            "color": color("Solid color to use for the whole shape. Ignored if `colors` is non-empty."),
            "colors": array(color("A color in RGBA format"), "Per-vertex colors (if specified, must have the same length as `points`)."),
            "indices": indices(),
        }),
        &["pose", "points", "color", "colors", "indices"],
    );
    let text = object(
        "foxglove.TextPrimitive",
        "A primitive representing a text label",
        json!({
            "pose": pose("Position of the center of the text box and orientation of the text. Identity orientation means the text is oriented in the xy-plane and flows from -x to +x."),
            "billboard": boolean("Whether the text should respect `pose.orientation` (false) or always face the camera (true)"),
            "font_size": number("Font size (height of one line of text)"),
            "scale_invariant": boolean("Indicates whether `font_size` is a fixed size in screen pixels (true), or specified in world coordinates and scales with distance from the camera (false)"),
            "color": color("Color of the text"),
            "text": string("Text"),
        }),
        &[
            "pose",
            "billboard",
            "font_size",
            "scale_invariant",
            "color",
            "text",
        ],
    );
    let model = object(
        "foxglove.ModelPrimitive",
        "A primitive representing a 3D model file loaded from an external URL or embedded data",
        json!({
            "pose": pose("Origin of model relative to reference frame"),
            "scale": vector3("Scale factor to apply to the model along each axis"),
            "color": color("Solid color to use for the whole model if `override_color` is true."),
            "override_color": boolean("Whether to use the color specified in `color` instead of any materials embedded in the original model."),
            "url": string("URL pointing to model file. One of `url` or `data` should be non-empty."),
            "media_type": string("Media type of embedded model (e.g. `model/gltf-binary`). Required if `data` is provided instead of `url`. Overrides the inferred media type if `url` is provided."),
            "data": { "type": "string", "contentEncoding": "base64", "description": "Embedded model. One of `url` or `data` should be non-empty. If `data` is non-empty, `media_type` must be set to indicate the type of the data." },
        }),
        &[
            "pose",
            "scale",
            "color",
            "override_color",
            "url",
            "media_type",
            "data",
        ],
    );
    let key_value = object(
        "foxglove.KeyValuePair",
        "A key with its associated value",
        json!({ "key": string("Key"), "value": string("Value") }),
        &["key", "value"],
    );
    object(
        "foxglove.SceneEntity",
        "A visual element in a 3D scene. An entity may be composed of multiple primitives which all share the same frame of reference.",
        json!({
            "timestamp": time("Timestamp of the entity"),
            "frame_id": string("Frame of reference"),
            "id": string("Identifier for the entity. A entity will replace any prior entity on the same topic with the same `id`."),
            "lifetime": duration("Length of time (relative to `timestamp`) after which the entity should be automatically removed. Zero value indicates the entity should remain visible until it is replaced or deleted."),
            "frame_locked": boolean("Whether the entity should keep its location in the fixed frame (false) or follow the frame specified in `frame_id` as it moves relative to the fixed frame (true)"),
            "metadata": array(key_value, "Additional user-provided metadata associated with the entity. Keys must be unique."),
            "arrows": array(arrow, "Arrow primitives"),
            "cubes": array(cube, "Cube primitives"),
            "spheres": array(sphere, "Sphere primitives"),
            "cylinders": array(cylinder, "Cylinder primitives"),
            "lines": array(line, "Line primitives"),
            "triangles": array(triangles, "Triangle list primitives"),
            "texts": array(text, "Text primitives"),
            "models": array(model, "Model primitives"),
        }),
        &[
            "timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", "arrows",
            "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models",
        ],
    )
}

/// `foxglove.SceneUpdate`.
pub fn scene_update_schema() -> Value {
    let deletion_type = json!({
        "title": "foxglove.SceneEntityDeletionType",
        "description": "Type of deletion action to perform",
        "oneOf": [
            { "title": "MATCHING_ID", "const": 0, "description": "Delete the existing entity on the same topic that has the provided `id`" },
            { "title": "ALL", "const": 1, "description": "Delete all existing entities on the same topic" }
        ]
    });
    let deletion = object(
        "foxglove.SceneEntityDeletion",
        "Command to remove previously published entities",
        json!({
            "timestamp": time("Timestamp of the deletion. Only matching entities earlier than this timestamp will be deleted."),
            "type": deletion_type,
            "id": string("Identifier which must match if `type` is `MATCHING_ID`."),
        }),
        &["timestamp", "type", "id"],
    );
    let mut schema = object(
        SCENE_UPDATE,
        "An update to the entities displayed in a 3D scene",
        json!({
            "deletions": array(deletion, "Scene entities to delete"),
            "entities": array(scene_entity(), "Scene entities to add or replace"),
        }),
        &["deletions", "entities"],
    );
    schema["$comment"] =
        json!("Same structure as Foxglove's published foxglove.SceneUpdate JSON schema");
    schema
}

/// `foxglove.PoseInFrame`.
pub fn pose_in_frame_schema() -> Value {
    object(
        POSE_IN_FRAME,
        "A timestamped pose for an object or reference frame in 3D space",
        json!({
            "timestamp": time("Timestamp of pose"),
            "frame_id": string("Frame of reference for pose position and orientation"),
            "pose": pose("Pose in 3D space"),
        }),
        &["timestamp", "frame_id", "pose"],
    )
}

fn vec3_plain(description: &str) -> Value {
    object(
        "swarm.Vector3",
        description,
        json!({ "x": number("x"), "y": number("y"), "z": number("z") }),
        &["x", "y", "z"],
    )
}

/// `swarm.AgentCommand`: one agent's control input `u_i` of one tick.
pub fn agent_command_schema() -> Value {
    object(
        AGENT_COMMAND,
        "Control input u_i (eq. 10) that agent `agent` applied over tick `tick`",
        json!({
            "tick": { "type": "integer", "minimum": 0, "description": "Tick number" },
            "t": number("Time of the tick (s)"),
            "agent": { "type": "integer", "minimum": 0, "description": "Agent id" },
            "u": vec3_plain("Control input, an acceleration (m/s^2)"),
            "norm": number("|u| (m/s^2)"),
        }),
        &["tick", "t", "agent", "u", "norm"],
    )
}

fn nullable(description: &str) -> Value {
    json!({ "type": ["number", "null"], "description": format!("{description}; null if not finite") })
}

/// `swarm.Metrics`: the world's metrics of one tick (the columns of `metrics.csv`).
pub fn metrics_schema() -> Value {
    object(
        METRICS,
        "Swarm metrics of one tick",
        json!({
            "tick": { "type": "integer", "minimum": 0, "description": "Tick number" },
            "t": number("Time of the tick (s)"),
            "min_distance": nullable("Smallest pairwise distance (m)"),
            "laplacian_rank": { "type": "integer", "minimum": 0, "description": "Rank of the weighted Laplacian (n - 1 iff connected)" },
            "lambda2": nullable("Algebraic connectivity (second smallest Laplacian eigenvalue)"),
            "max_velocity_error": nullable("max_i |v_i - v_r| (m/s)"),
            "max_formation_error": nullable("max_i |x_i - p_i* - x_r| (m)"),
            "energy": nullable("Energy E of eq. (19)"),
        }),
        &[
            "tick",
            "t",
            "min_distance",
            "laplacian_rank",
            "lambda2",
            "max_velocity_error",
            "max_formation_error",
            "energy",
        ],
    )
}

/// `swarm.Event`: one line of `events.jsonl`, as written.
pub fn event_schema() -> Value {
    let mut schema = object(
        EVENT,
        "A run event (contact, connectivity_lost, connectivity_regained, deadline_miss, ...)",
        json!({
            "kind": string("Event kind"),
            "tick": { "type": "integer", "minimum": 0, "description": "Tick of the event" },
            "t": number("Time of the event (s)"),
            "i": { "type": "integer", "minimum": 0, "description": "First agent of a contact" },
            "j": { "type": "integer", "minimum": 0, "description": "Second agent of a contact" },
            "distance": number("Distance of a contact (m)"),
        }),
        &["kind", "tick", "t"],
    );
    schema["additionalProperties"] = json!(true);
    schema
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_entity_requires_every_primitive_list() {
        let schema = scene_update_schema();
        let entity = &schema["properties"]["entities"]["items"];
        let required: Vec<&str> = entity["required"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        for key in ["spheres", "lines", "texts", "models", "triangles"] {
            assert!(required.contains(&key));
            assert!(entity["properties"].get(key).is_some());
        }
        assert_eq!(schema["title"], SCENE_UPDATE);
    }
}
