//! The scenario file as written: the TOML schema, with the span of every value that a check
//! may have to name the line of. Unknown keys are errors, so a misspelt field is never
//! silently a default.

use serde::Deserialize;
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawScenario {
    pub name: Option<String>,
    pub step_s: Option<Spanned<f64>>,
    pub cell_m: Option<Spanned<f64>>,
    pub map: Spanned<RawMap>,
    pub robots: Vec<RawRobot>,
    #[serde(default)]
    pub body: Option<Spanned<RawBody>>,
    #[serde(default)]
    pub controller: Option<Spanned<RawController>>,
    #[serde(default)]
    pub obstacles: Vec<RawObstacle>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMap {
    pub rows: Option<Spanned<String>>,
    pub file: Option<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRobot {
    pub start: Spanned<Vec<i64>>,
    pub goal: Spanned<Vec<i64>>,
    pub priority: Option<Spanned<i64>>,
}

/// `[body]`: [`crate::control::BodyParams`], every field optional.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBody {
    pub radius_m: Option<Spanned<f64>>,
    pub wheel_radius_m: Option<Spanned<f64>>,
    pub axle_length_m: Option<Spanned<f64>>,
    pub max_wheel_speed_rad_s: Option<Spanned<f64>>,
}

/// `[controller]`: [`crate::control::ControllerGains`], every field optional.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawController {
    pub kp: Option<Spanned<f64>>,
    pub ki: Option<Spanned<f64>>,
    pub kd: Option<Spanned<f64>>,
    pub control_hz: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawObstacle {
    pub waypoints: Spanned<Vec<[i64; 3]>>,
}
