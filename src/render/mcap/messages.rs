//! The Foxglove messages the MCAP export writes, as Rust types that serialize to the JSON of
//! the schemas in [`super::schemas`] (same field names; every field written, since Foxglove's
//! published schemas require them all).

use serde::Serialize;

/// `value` to the nearest 1/`per_unit`: JSON then carries `0.3`, not `0.30000000000000004`,
/// which makes files a seventh smaller than full precision (maze1: 537 → 463 kB). (Dividing
/// by a whole power of ten gives the double nearest the decimal, which prints shortest.)
pub fn rounded(value: f64, per_unit: f64) -> f64 {
    // (+ 0.0 turns a rounded −0 into 0.)
    (value * per_unit).round() / per_unit + 0.0
}

/// Positions are written to the micrometre and rotations to 1e-9, far below what a viewer
/// shows or a body's pose means.
pub const POSITIONS_PER_M: f64 = 1e6;
const ROTATIONS_PER_UNIT: f64 = 1e9;
const COLOURS_PER_UNIT: f64 = 1e4;

/// A time since the run's start (the MCAP log time is the same count of nanoseconds).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Time {
    pub sec: u64,
    pub nsec: u32,
}

impl Time {
    pub fn from_ns(ns: u64) -> Self {
        Self {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Duration {
    pub sec: i64,
    pub nsec: u32,
}

/// Zero: an entity that stays until it is replaced.
pub const FOREVER: Duration = Duration { sec: 0, nsec: 0 };

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vector2 {
    pub x: f64,
    pub y: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    pub const IDENTITY: Quaternion = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };

    /// A turn of `yaw_rad` about +z (counter-clockwise seen from above).
    pub fn yaw(yaw_rad: f64) -> Self {
        let half = yaw_rad / 2.0;
        Self {
            x: 0.0,
            y: 0.0,
            z: rounded(half.sin(), ROTATIONS_PER_UNIT),
            w: rounded(half.cos(), ROTATIONS_PER_UNIT),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

/// Red, green, blue and opacity, each from 0 to 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

impl Color {
    pub fn from_rgb(rgb: [u8; 3], a: f64) -> Self {
        let c = |v: u8| rounded(f64::from(v) / 255.0, COLOURS_PER_UNIT);
        Self {
            r: c(rgb[0]),
            g: c(rgb[1]),
            b: c(rgb[2]),
            a,
        }
    }

    /// The same hue, `factor` (0..1) as bright.
    pub fn darker(self, factor: f64) -> Self {
        let c = |v: f64| rounded(v * factor, COLOURS_PER_UNIT);
        Self {
            r: c(self.r),
            g: c(self.g),
            b: c(self.b),
            a: self.a,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

impl KeyValuePair {
    pub fn new(key: &str, value: impl ToString) -> Self {
        Self {
            key: key.to_string(),
            value: value.to_string(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ArrowPrimitive {
    /// The tail; identity orientation points the arrow along +x.
    pub pose: Pose,
    pub shaft_length: f64,
    pub shaft_diameter: f64,
    pub head_length: f64,
    pub head_diameter: f64,
    pub color: Color,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CubePrimitive {
    /// The centre.
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CylinderPrimitive {
    /// The centre; the flat faces are perpendicular to z.
    pub pose: Pose,
    pub size: Vector3,
    pub bottom_scale: f64,
    pub top_scale: f64,
    pub color: Color,
}

/// `LineType::LINE_STRIP`: points 0-1, 1-2, ... joined.
pub const LINE_STRIP: u8 = 0;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinePrimitive {
    #[serde(rename = "type")]
    pub line_type: u8,
    pub pose: Pose,
    /// Metres, unless `scale_invariant` (then pixels).
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Vector3>,
    pub color: Color,
    /// Per-point colours; empty: `color` for all.
    pub colors: Vec<Color>,
    /// Which points to draw, in order; empty: all.
    pub indices: Vec<u32>,
}

/// A primitive kind fleet never draws: always an empty list. (`[(); 0]` serializes as `[]`.)
pub type Unused = [(); 0];

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntity {
    pub timestamp: Time,
    pub frame_id: String,
    /// Stable across messages: a later entity of the same id on the same topic replaces it.
    pub id: String,
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: Vec<ArrowPrimitive>,
    pub cubes: Vec<CubePrimitive>,
    pub spheres: Unused,
    pub cylinders: Vec<CylinderPrimitive>,
    pub lines: Vec<LinePrimitive>,
    pub triangles: Unused,
    pub texts: Unused,
    pub models: Unused,
}

impl SceneEntity {
    /// An entity with no primitives yet, in `frame_id`, kept until replaced.
    pub fn new(timestamp: Time, frame_id: &str, id: String) -> Self {
        Self {
            timestamp,
            frame_id: frame_id.to_string(),
            id,
            lifetime: FOREVER,
            frame_locked: false,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: [],
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: [],
            texts: [],
            models: [],
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntityDeletion {
    pub timestamp: Time,
    #[serde(rename = "type")]
    pub deletion_type: u8,
    pub id: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneUpdate {
    pub deletions: Vec<SceneEntityDeletion>,
    pub entities: Vec<SceneEntity>,
}

/// `NumericType::UINT8`.
pub const UINT8: u8 = 1;

#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct PackedElementField {
    pub name: String,
    pub offset: u32,
    #[serde(rename = "type")]
    pub numeric_type: u8,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Grid {
    pub timestamp: Time,
    pub frame_id: String,
    /// The corner of cell (column 0, row 0) of `data`; the grid lies in this pose's x-y plane.
    pub pose: Pose,
    pub column_count: u32,
    pub cell_size: Vector2,
    pub row_stride: u32,
    pub cell_stride: u32,
    pub fields: Vec<PackedElementField>,
    /// The cells' bytes, base64.
    pub data: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransform {
    pub timestamp: Time,
    pub parent_frame_id: String,
    pub child_frame_id: String,
    pub translation: Vector3,
    pub rotation: Quaternion,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransforms {
    pub transforms: Vec<FrameTransform>,
}

/// `LogLevel` values.
pub const INFO: u8 = 2;
pub const WARNING: u8 = 3;
pub const ERROR: u8 = 4;

#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Log {
    pub timestamp: Time,
    pub level: u8,
    pub message: String,
    /// The node the line is about: `robot_K`, or `fleet-sim`.
    pub name: String,
    pub file: String,
    pub line: u32,
}

/// Standard base64 with padding (RFC 4648), for the Grid's bytes.
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(char::from(ALPHABET[(n >> (18 - 6 * k)) as usize & 63]));
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_rfc_examples() {
        // RFC 4648, section 10.
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded);
        }
        assert_eq!(base64(&[0xff, 0x00, 0x64]), "/wBk");
    }

    #[test]
    fn times_split_into_seconds_and_nanoseconds() {
        assert_eq!(
            Time::from_ns(2_500_000_001),
            Time {
                sec: 2,
                nsec: 500_000_001
            }
        );
    }

    #[test]
    fn an_entity_writes_every_primitive_list_even_empty_ones() {
        let entity = SceneEntity::new(Time::from_ns(0), "map", "robot/1".to_string());
        let json = serde_json::to_value(&entity).unwrap();
        for key in ["spheres", "triangles", "texts", "models", "cubes"] {
            assert_eq!(json[key], serde_json::json!([]), "{key}");
        }
        assert_eq!(json["lifetime"], serde_json::json!({"sec": 0, "nsec": 0}));
    }
}
