//! The mission contract: the wire types of `POST /v1/missions` and `quayplan mission`.
//!
//! A mission splits the inspection of a scene's vulnerable points into battery-limited sorties
//! over a fleet of drones, each sortie a full plan (the same pipeline and checks as
//! `POST /v1/plans`), scheduled so that airborne drones keep `separation_m` apart.

use crate::pipeline::PlanResult;
use crate::request::{ParamsInput, SceneInput, WaypointInput};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// `optimized` may reorder the points and assign them freely; `expert` keeps the experts'
/// sequence and only cuts it into sorties.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum MissionOrder {
    #[default]
    Optimized,
    Expert,
}

/// What the schedule lowers first: `makespan` (the last landing, then the total airborne time) or
/// `total_flight` (the sum of the sorties' airborne times, then the makespan).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum MissionObjective {
    #[default]
    Makespan,
    TotalFlight,
}

/// Where a drone takes off and lands: local [x, y, z] in metres, or the scene's `"start"` or
/// `"end"` point. Its schema is written by hand below.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum BaseInput {
    /// `"start"` or `"end"`.
    Named(String),
    Point([f64; 3]),
}

impl utoipa::PartialSchema for BaseInput {
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        use utoipa::openapi::schema::{
            ArrayBuilder, KnownFormat, ObjectBuilder, OneOfBuilder, SchemaFormat, Type,
        };
        OneOfBuilder::new()
            .description(Some(
                "Where the drone takes off and lands: \"start\" or \"end\" (the scene's points), \
                 or [x, y, z] in metres inside the scene's flight volume.",
            ))
            .item(
                ObjectBuilder::new()
                    .schema_type(Type::String)
                    .enum_values(Some(["start", "end"])),
            )
            .item(
                ArrayBuilder::new()
                    .items(
                        ObjectBuilder::new()
                            .schema_type(Type::Number)
                            .format(Some(SchemaFormat::KnownFormat(KnownFormat::Double))),
                    )
                    .min_items(Some(3))
                    .max_items(Some(3)),
            )
            .into()
    }
}

impl ToSchema for BaseInput {
    fn name() -> std::borrow::Cow<'static, str> {
        std::borrow::Cow::Borrowed("BaseInput")
    }
}

/// One drone of the fleet.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct DroneInput {
    /// A unique name, 1..=64 visible ASCII characters.
    pub id: String,
    pub base: BaseInput,
    /// Flight time of a full battery, seconds, in [10, 36000]; or give `battery_wh`.
    #[schema(minimum = 10.0, maximum = 36000.0)]
    pub endurance_s: Option<f64>,
    /// Energy of a full battery, Wh, in [1, 100000], instead of `endurance_s`: every sortie's
    /// energy (the power model of docs/energy.md, in `params.wind`, dwell counted) then stays
    /// within `battery_wh * (1 - reserve_fraction)`.
    #[schema(minimum = 1.0, maximum = 100000.0)]
    pub battery_wh: Option<f64>,
    /// This drone's power figures (default: `params.drone`).
    pub model: Option<crate::energy::drone_input::DroneModelInput>,
    /// Share of the endurance or battery kept in reserve, in [0, 0.9] (default 0.2).
    #[schema(minimum = 0.0, maximum = 0.9)]
    pub reserve_fraction: Option<f64>,
    /// Time on the ground between two sorties (battery swap), seconds, in [0, 36000] (default 180).
    #[schema(minimum = 0.0, maximum = 36000.0)]
    pub swap_s: Option<f64>,
    /// This drone's speed limit (default: `params.vmax_mps`), in [0.1, 100].
    #[schema(minimum = 0.1, maximum = 100.0)]
    pub vmax_mps: Option<f64>,
    /// This drone's acceleration limit (default: `params.amax_mps2`), in [0.1, 100].
    #[schema(minimum = 0.1, maximum = 100.0)]
    pub amax_mps2: Option<f64>,
}

impl DroneInput {
    /// A drone of `endurance_s` seconds of battery with the usual reserve (0.2) and battery swap
    /// (180 s), the other fields left to their defaults.
    pub fn with_endurance(id: impl Into<String>, base: BaseInput, endurance_s: f64) -> DroneInput {
        DroneInput {
            id: id.into(),
            base,
            endurance_s: Some(endurance_s),
            battery_wh: None,
            model: None,
            reserve_fraction: Some(0.2),
            swap_s: Some(180.0),
            vmax_mps: None,
            amax_mps2: None,
        }
    }
}

/// `POST /v1/missions` and `quayplan mission`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"scene": "default", "fleet": [{"id": "uav-1", "base": "start", "endurance_s": 300}, {"id": "uav-2", "base": "end", "battery_wh": 99.9}]}))]
pub struct MissionRequest {
    /// Omitted or "default": the built-in crane.
    pub scene: Option<SceneInput>,
    /// The points to inspect (vulnerable-point ids, or positions). Omitted: every vulnerable point
    /// of the scene, in expert order.
    #[schema(min_items = 1, max_items = 2000)]
    pub points: Option<Vec<WaypointInput>>,
    pub order: Option<MissionOrder>,
    /// 1 to 16 drones.
    #[schema(min_items = 1, max_items = 16)]
    pub fleet: Vec<DroneInput>,
    /// Least distance between two drones, metres, in [0, 100] (default 5): between two in the
    /// air, and between one in the air and another parked on its pad (a cube of this half-side
    /// around each pad).
    #[schema(minimum = 0.0, maximum = 100.0)]
    pub separation_m: Option<f64>,
    /// Hover time at each inspected point, seconds, in [0, 600] (default 2); counted in every
    /// sortie's duration.
    #[schema(minimum = 0.0, maximum = 600.0)]
    pub dwell_s: Option<f64>,
    /// Planning parameters of every sortie (the same as `POST /v1/plans`; method quayplan).
    pub params: Option<ParamsInput>,
    /// What the schedule lowers first (default `makespan`).
    #[serde(default)]
    pub objective: Option<MissionObjective>,
    /// When mission time 0 is, RFC 3339 with a UTC offset (e.g. `2026-12-24T08:00:00Z`): the
    /// operational intents and the fleet manifest carry absolute times from it. Omitted: their
    /// times count from 1970-01-01T00:00:00Z and say `relative: true` (docs/fleet.md).
    #[schema(format = DateTime, example = "2026-12-24T08:00:00Z")]
    pub start_time: Option<String>,
    /// Horizontal and vertical margin of the operational intents around the planned
    /// trajectory when a sortie has no tracking simulation, metres, in [0, 100] (default 2); a
    /// simulated sortie uses its `tracking.max_position_error_m` when that is larger.
    #[schema(minimum = 0.0, maximum = 100.0)]
    pub intent_buffer_m: Option<f64>,
}

/// One flight of one drone: take off at its base, inspect `points`, land at its base.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Sortie {
    /// The drone's id.
    pub drone: String,
    /// 0-based index of this sortie among the drone's sorties.
    pub index: usize,
    /// Mission time of take-off, seconds from the mission's start.
    pub depart_s: f64,
    /// Mission time of landing (`depart_s + duration_s`).
    pub land_s: f64,
    /// Airborne time: the planned trajectory plus the dwell at every point, seconds.
    pub duration_s: f64,
    /// The drone's base, local [x, y, z] in metres.
    pub base: [f64; 3],
    /// The ids of the points this sortie inspects, in flight order.
    pub points: Vec<String>,
    /// Battery energy of the sortie: the plan's `metrics.energy_wh` plus the hover at every
    /// point for the dwell, Wh.
    #[serde(default)]
    pub energy_wh: f64,
    /// What the battery holds on landing, `battery_wh - energy_wh`, Wh (null for a drone given by
    /// `endurance_s`).
    #[serde(default)]
    pub reserve_wh: Option<f64>,
    /// The sortie's plan, with the same metrics and checks as `POST /v1/plans`. Its trajectory's
    /// time 0 is `depart_s`; dwell is the hover at each point, not drawn into the trajectory.
    pub plan: PlanResult,
}

/// Mission-wide figures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct MissionMetrics {
    /// Time from the first take-off to the last landing, seconds.
    pub makespan_s: f64,
    /// Sum of the sorties' durations, seconds.
    pub total_flight_s: f64,
    pub sorties: usize,
    pub max_sortie_s: f64,
    /// The smallest `endurance_s * (1 - reserve_fraction)` of the fleet, seconds (for a drone
    /// given by `battery_wh`: its usable energy over its planning power, docs/fleet.md).
    pub usable_endurance_s: f64,
    /// Sum of the sorties' energies, Wh.
    #[serde(default)]
    pub total_energy_wh: f64,
    /// The smallest `battery_wh * (1 - reserve_fraction)` of the drones given by `battery_wh`,
    /// Wh (null when none is).
    #[serde(default)]
    pub usable_energy_wh: Option<f64>,
    /// (total flight + swaps between sorties) / drones of this schedule's own sorties: the makespan
    /// a perfect balance of these same sorties would reach, seconds. Not a bound on other
    /// schedules (see `lower_bound_s`).
    pub balanced_bound_s: f64,
    /// A proven lower bound on the makespan of any schedule of these points with this fleet,
    /// seconds: straight lines at the drones' limits, the dwell, the swaps the batteries force
    /// (docs/missions.md). Never above `makespan_s`.
    #[serde(default)]
    pub lower_bound_s: f64,
    /// The least distance between two drones over the whole mission, airborne or parked on their
    /// pads, metres (proven with the speed bound between samples; null with one drone).
    pub min_separation_m: Option<f64>,
    pub points_total: usize,
    pub points_inspected: usize,
    pub points_missed: usize,
    /// The sorties' captures that meet `params.capture`, summed.
    #[serde(default)]
    pub captures_ok: u32,
    /// The sorties' captures that do not, summed.
    #[serde(default)]
    pub captures_failed: u32,
    /// The worst motion blur over every sortie's captures, pixels.
    #[serde(default)]
    pub worst_blur_px: f64,
    /// The worst ground sample distance over every sortie's captures, mm per pixel.
    #[serde(default)]
    pub worst_gsd_mm_px: f64,
    /// The worst incidence over every sortie's captures, degrees.
    #[serde(default)]
    pub worst_incidence_deg: f64,
}

/// A finished mission.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct MissionResult {
    pub order: MissionOrder,
    /// Every sortie, ordered by `depart_s`.
    pub sorties: Vec<Sortie>,
    pub metrics: MissionMetrics,
    /// Wall time per stage in milliseconds.
    pub timing_ms: std::collections::BTreeMap<String, f64>,
    /// The request's `start_time`, in UTC (`Z`); null when none was given.
    #[serde(default)]
    #[schema(format = DateTime)]
    pub start_time: Option<String>,
    /// The request's `intent_buffer_m` (or its default), metres.
    #[serde(default = "default_intent_buffer_m")]
    pub intent_buffer_m: f64,
}

/// `intent_buffer_m` when the request gives none, metres.
pub const DEFAULT_INTENT_BUFFER_M: f64 = 2.0;

fn default_intent_buffer_m() -> f64 {
    DEFAULT_INTENT_BUFFER_M
}
