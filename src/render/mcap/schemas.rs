//! The Foxglove message schemas the MCAP export names, as JSON Schema text (the MCAP
//! registry's `jsonschema` schema encoding).
//!
//! A viewer recognises a well-known schema by its name (`foxglove.SceneUpdate`, ...) and reads
//! a JSON message by the field names and types of Foxglove's published JSON schemas (the
//! `@foxglove/schemas` package holds them). The text built here states what fleet writes: for
//! every object the same title, property names, types and `required` list as the published
//! schema, and for the scene primitives fleet never draws (spheres, triangles, texts, models)
//! only that they are arrays of those objects. `tests/mcap_check.py` holds each of these
//! against the published schema of its name, and every message against both.

use serde_json::{json, Map, Value};

/// An object schema whose properties are all required, as in Foxglove's schemas.
fn object(title: &str, properties: Vec<(&str, Value)>) -> Value {
    let required: Vec<Value> = properties.iter().map(|(k, _)| json!(k)).collect();
    let properties: Map<String, Value> = properties
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
    json!({
        "title": title,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

fn with_description(mut schema: Value, description: &str) -> Value {
    if let Some(map) = schema.as_object_mut() {
        map.insert("description".to_string(), json!(description));
    }
    schema
}

fn number() -> Value {
    json!({ "type": "number" })
}

fn string() -> Value {
    json!({ "type": "string" })
}

fn boolean() -> Value {
    json!({ "type": "boolean" })
}

fn count() -> Value {
    json!({ "type": "integer", "minimum": 0 })
}

fn array(items: Value) -> Value {
    json!({ "type": "array", "items": items })
}

/// An array of objects fleet never writes: only their kind is stated.
fn unused_array(title: &str) -> Value {
    array(json!({ "title": title, "type": "object" }))
}

/// An enumeration as Foxglove writes one: a `oneOf` of named constants.
fn one_of(title: &str, values: &[(&str, u8)]) -> Value {
    let options: Vec<Value> = values
        .iter()
        .map(|(name, value)| json!({ "title": name, "const": value }))
        .collect();
    json!({ "title": title, "oneOf": options })
}

/// A point in time (`sec` and `nsec` since the epoch; here, since the run's start).
fn time() -> Value {
    json!({
        "type": "object",
        "title": "time",
        "properties": {
            "sec": { "type": "integer", "minimum": 0 },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 },
        },
    })
}

/// A span of time (`sec` may be negative, `nsec` is the fraction).
fn duration() -> Value {
    json!({
        "type": "object",
        "title": "duration",
        "properties": {
            "sec": { "type": "integer" },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 },
        },
    })
}

fn xyz(title: &str) -> Value {
    object(
        title,
        vec![("x", number()), ("y", number()), ("z", number())],
    )
}

fn vector2() -> Value {
    object("foxglove.Vector2", vec![("x", number()), ("y", number())])
}

fn quaternion() -> Value {
    object(
        "foxglove.Quaternion",
        vec![
            ("x", number()),
            ("y", number()),
            ("z", number()),
            ("w", number()),
        ],
    )
}

fn pose() -> Value {
    object(
        "foxglove.Pose",
        vec![
            ("position", xyz("foxglove.Vector3")),
            ("orientation", quaternion()),
        ],
    )
}

fn color() -> Value {
    object(
        "foxglove.Color",
        vec![
            ("r", number()),
            ("g", number()),
            ("b", number()),
            ("a", number()),
        ],
    )
}

fn key_value_pair() -> Value {
    object(
        "foxglove.KeyValuePair",
        vec![("key", string()), ("value", string())],
    )
}

fn arrow() -> Value {
    object(
        "foxglove.ArrowPrimitive",
        vec![
            ("pose", pose()),
            ("shaft_length", number()),
            ("shaft_diameter", number()),
            ("head_length", number()),
            ("head_diameter", number()),
            ("color", color()),
        ],
    )
}

fn cube() -> Value {
    object(
        "foxglove.CubePrimitive",
        vec![
            ("pose", pose()),
            ("size", xyz("foxglove.Vector3")),
            ("color", color()),
        ],
    )
}

fn cylinder() -> Value {
    object(
        "foxglove.CylinderPrimitive",
        vec![
            ("pose", pose()),
            ("size", xyz("foxglove.Vector3")),
            ("bottom_scale", number()),
            ("top_scale", number()),
            ("color", color()),
        ],
    )
}

fn line() -> Value {
    object(
        "foxglove.LinePrimitive",
        vec![
            (
                "type",
                one_of(
                    "foxglove.LineType",
                    &[("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)],
                ),
            ),
            ("pose", pose()),
            ("thickness", number()),
            ("scale_invariant", boolean()),
            ("points", array(xyz("foxglove.Point3"))),
            ("color", color()),
            ("colors", array(color())),
            ("indices", array(count())),
        ],
    )
}

fn scene_entity() -> Value {
    object(
        "foxglove.SceneEntity",
        vec![
            ("timestamp", time()),
            ("frame_id", string()),
            ("id", string()),
            ("lifetime", duration()),
            ("frame_locked", boolean()),
            ("metadata", array(key_value_pair())),
            ("arrows", array(arrow())),
            ("cubes", array(cube())),
            ("spheres", unused_array("foxglove.SpherePrimitive")),
            ("cylinders", array(cylinder())),
            ("lines", array(line())),
            ("triangles", unused_array("foxglove.TriangleListPrimitive")),
            ("texts", unused_array("foxglove.TextPrimitive")),
            ("models", unused_array("foxglove.ModelPrimitive")),
        ],
    )
}

fn scene_entity_deletion() -> Value {
    object(
        "foxglove.SceneEntityDeletion",
        vec![
            ("timestamp", time()),
            (
                "type",
                one_of(
                    "foxglove.SceneEntityDeletionType",
                    &[("MATCHING_ID", 0), ("ALL", 1)],
                ),
            ),
            ("id", string()),
        ],
    )
}

/// `foxglove.SceneUpdate`: entities to add or replace (by id) and to delete.
pub fn scene_update() -> Value {
    with_description(
        object(
            "foxglove.SceneUpdate",
            vec![
                ("deletions", array(scene_entity_deletion())),
                ("entities", array(scene_entity())),
            ],
        ),
        "An update to the entities displayed in a 3D scene",
    )
}

/// `foxglove.Grid`: a 2D grid of cells whose bytes `fields` describe; `data` is base64.
pub fn grid() -> Value {
    let field = object(
        "foxglove.PackedElementField",
        vec![
            ("name", string()),
            ("offset", count()),
            (
                "type",
                one_of(
                    "foxglove.NumericType",
                    &[
                        ("UNKNOWN", 0),
                        ("UINT8", 1),
                        ("INT8", 2),
                        ("UINT16", 3),
                        ("INT16", 4),
                        ("UINT32", 5),
                        ("INT32", 6),
                        ("FLOAT32", 7),
                        ("FLOAT64", 8),
                    ],
                ),
            ),
        ],
    );
    with_description(
        object(
            "foxglove.Grid",
            vec![
                ("timestamp", time()),
                ("frame_id", string()),
                ("pose", pose()),
                ("column_count", count()),
                ("cell_size", vector2()),
                ("row_stride", count()),
                ("cell_stride", count()),
                ("fields", array(field)),
                (
                    "data",
                    json!({ "type": "string", "contentEncoding": "base64" }),
                ),
            ],
        ),
        "A 2D grid of data",
    )
}

fn frame_transform() -> Value {
    object(
        "foxglove.FrameTransform",
        vec![
            ("timestamp", time()),
            ("parent_frame_id", string()),
            ("child_frame_id", string()),
            ("translation", xyz("foxglove.Vector3")),
            ("rotation", quaternion()),
        ],
    )
}

/// `foxglove.FrameTransforms`: several parent → child transforms at once.
pub fn frame_transforms() -> Value {
    with_description(
        object(
            "foxglove.FrameTransforms",
            vec![("transforms", array(frame_transform()))],
        ),
        "An array of FrameTransform messages",
    )
}

/// `foxglove.Log`: a line of a log, with its level and the node that wrote it.
pub fn log() -> Value {
    with_description(
        object(
            "foxglove.Log",
            vec![
                ("timestamp", time()),
                (
                    "level",
                    one_of(
                        "foxglove.LogLevel",
                        &[
                            ("UNKNOWN", 0),
                            ("DEBUG", 1),
                            ("INFO", 2),
                            ("WARNING", 3),
                            ("ERROR", 4),
                            ("FATAL", 5),
                        ],
                    ),
                ),
                ("message", string()),
                ("name", string()),
                ("file", string()),
                ("line", count()),
            ],
        ),
        "A log message",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_object_requires_exactly_its_properties() {
        fn walk(schema: &Value, seen: &mut usize) {
            if let Some(props) = schema.get("properties").and_then(Value::as_object) {
                if schema["title"] != "time" && schema["title"] != "duration" {
                    let required: Vec<&str> = schema["required"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|v| v.as_str().unwrap())
                        .collect();
                    let names: Vec<&str> = props.keys().map(String::as_str).collect();
                    assert_eq!(required, names, "{}", schema["title"]);
                }
                *seen += 1;
                props.values().for_each(|p| walk(p, seen));
            }
            if let Some(items) = schema.get("items") {
                walk(items, seen);
            }
        }
        for schema in [scene_update(), grid(), frame_transforms(), log()] {
            let mut seen = 0;
            walk(&schema, &mut seen);
            assert!(seen >= 2, "{}", schema["title"]);
        }
    }
}
