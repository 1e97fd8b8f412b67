//! MetaDrive's export (`python/runtime/export_scenario.py`) as types, and its conversion into the
//! simulator's import structs. The field names are the exporter's; its docstring is the schema.

use crate::FidelityError;
use crest_sim::geom::Vec2;
use crest_sim::import::{BlockSpec, LaneGeometry, LaneSpec, RoadSpec, Scenario, ScenarioSpec, VehicleSpec, import};
use crest_sim::road::{LineType, WidthProfile};
use crest_sim::vehicle::VehicleClass;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What the exporter is asked for.
#[derive(Debug, Clone, Serialize)]
pub struct ExportRequest {
    /// Env id (a MetaDrive id of `crest_worker.py`).
    pub env: String,
    /// Scenario seeds.
    pub seeds: Vec<u64>,
    /// MetaDrive config overrides, `[key, value]`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub overrides: Vec<(String, String)>,
    /// Action sequences to replay per seed (`"1000"` → sequences of `[steer, throttle]`).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub rollouts: BTreeMap<String, Vec<Vec<[f64; 2]>>>,
    /// Record every step's full state (for the state replay).
    pub record: bool,
}

impl ExportRequest {
    /// The scenarios of `seeds` of `env`, with MetaDrive's own config.
    pub fn scenarios(env: &str, seeds: &[u64]) -> Self {
        ExportRequest { env: env.to_string(), seeds: seeds.to_vec(), overrides: Vec::new(), rollouts: BTreeMap::new(), record: false }
    }
}

/// The exporter's output.
#[derive(Debug, Clone, Deserialize)]
pub struct Export {
    /// `metadrive-simulator`'s version.
    pub metadrive_version: String,
    /// One per requested seed, in order.
    pub scenarios: Vec<ExportedScenario>,
}

/// One scenario as MetaDrive built it.
#[derive(Debug, Clone, Deserialize)]
pub struct ExportedScenario {
    /// Scenario seed.
    pub seed: u64,
    /// Block string, e.g. `IRXX`.
    pub blocks: String,
    /// The blocks with their configs and sockets.
    pub block_list: Vec<ExportedBlock>,
    /// Lane width [m].
    pub lane_width: f64,
    /// Lanes per road.
    pub lane_num: usize,
    /// Every road with its lanes (0 = leftmost).
    pub roads: Vec<ExportedRoad>,
    /// Route checkpoints (node names).
    pub route: Vec<String>,
    /// `navigation.total_length` [m].
    pub route_length: f64,
    /// The ego at reset.
    pub ego: ExportedVehicle,
    /// Traffic at reset.
    pub traffic: Vec<ExportedVehicle>,
    /// Replayed rollouts, when the request had any.
    #[serde(default)]
    pub rollouts: Vec<Vec<RecordedStep>>,
}

/// One block of the map.
#[derive(Debug, Clone, Deserialize)]
pub struct ExportedBlock {
    /// One-letter block id.
    pub id: String,
    /// The block's config (only the numeric entries are used).
    #[serde(default)]
    pub config: BTreeMap<String, ConfigValue>,
    /// Positive socket roads `(from, to)`.
    pub sockets: Vec<(String, String)>,
}

/// A block config entry: a number, or anything else (ignored).
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum ConfigValue {
    /// A number.
    Number(f64),
    /// Not a number.
    Other(serde::de::IgnoredAny),
}

/// A road and its lanes.
#[derive(Debug, Clone, Deserialize)]
pub struct ExportedRoad {
    /// Start node.
    pub from: String,
    /// End node.
    pub to: String,
    /// Lanes, 0 = leftmost.
    pub lanes: Vec<ExportedLane>,
}

/// One lane.
#[derive(Debug, Clone, Deserialize)]
pub struct ExportedLane {
    /// Geometry.
    #[serde(flatten)]
    pub shape: LaneShape,
    /// Width [m].
    pub width: f64,
    /// Left and right line.
    pub line_types: [LineName; 2],
    /// Width profile along the lane.
    #[serde(default)]
    pub profile: Profile,
    /// Speed limit [km/h], if any.
    #[serde(default)]
    pub speed_limit: Option<f64>,
}

/// A lane's geometry.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum LaneShape {
    /// A straight lane.
    Straight {
        /// Start of the centre line [m].
        start: [f64; 2],
        /// End of the centre line [m].
        end: [f64; 2],
    },
    /// A circular arc.
    Circular {
        /// Centre [m].
        center: [f64; 2],
        /// Radius [m].
        radius: f64,
        /// Phase of the start [rad].
        start_phase: f64,
        /// Swept angle [rad].
        angle: f64,
        /// Direction.
        clockwise: bool,
    },
}

/// A line type, in the exporter's spelling.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
#[allow(missing_docs)]
pub enum LineName {
    None,
    BrokenWhite,
    BrokenYellow,
    SolidWhite,
    SolidYellow,
    Side,
}

impl From<LineName> for LineType {
    fn from(l: LineName) -> Self {
        match l {
            LineName::None => LineType::None,
            LineName::BrokenWhite => LineType::BrokenWhite,
            LineName::BrokenYellow => LineType::BrokenYellow,
            LineName::SolidWhite => LineType::SolidWhite,
            LineName::SolidYellow => LineType::SolidYellow,
            LineName::Side => LineType::Side,
        }
    }
}

/// A lane's width profile.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
#[allow(missing_docs)]
pub enum Profile {
    #[default]
    Constant,
    Extend,
    Shrink,
}

/// A vehicle at reset.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ExportedVehicle {
    /// Lane `(from, to, index)`.
    pub lane: (String, String, usize),
    /// Longitudinal position on the lane [m].
    pub longitude: f64,
    /// Lateral offset on the lane [m].
    pub lateral: f64,
    /// Position [m].
    pub position: [f64; 2],
    /// Heading [rad].
    pub heading: f64,
    /// Vehicle class key (`default`, `s`, `m`, `l`, `xl`).
    pub class: String,
    /// Physical parameters.
    pub params: VehicleParams,
    /// Index of the block it was spawned in (traffic).
    #[serde(default)]
    pub block: u16,
}

/// A vehicle's physical parameters.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct VehicleParams {
    /// Per wheel [N].
    pub max_engine_force: f64,
    /// Per wheel [N].
    pub max_brake_force: f64,
    /// Wheel friction.
    #[serde(default)]
    pub wheel_friction: Option<f64>,
    /// Maximum steering angle [deg].
    #[serde(default)]
    pub max_steering: Option<f64>,
}

/// One step of a replayed rollout (step 0 = the state after reset).
#[derive(Debug, Clone, Deserialize)]
pub struct RecordedStep {
    /// Ego position x [m].
    pub x: f64,
    /// Ego position y [m].
    pub y: f64,
    /// Ego heading [rad].
    pub heading: f64,
    /// Ego speed [km/h].
    pub speed_kmh: f64,
    /// Reward of the step.
    #[serde(default)]
    pub reward: f64,
    /// Whether the episode terminated here.
    #[serde(default)]
    pub terminated: bool,
    /// Whether it was truncated here.
    #[serde(default)]
    pub truncated: bool,
    /// MetaDrive's event flags.
    #[serde(default)]
    pub events: BTreeMap<String, bool>,
    /// The observation (recorded rollouts only).
    #[serde(default)]
    pub obs: Option<Vec<f64>>,
    /// The ego's full state (recorded rollouts only).
    #[serde(default)]
    pub ego: Option<RecordedEgo>,
    /// Each car of step 0's export order: `[x, y, heading, vx, vy, yaw_rate]`, `None` when gone.
    #[serde(default)]
    pub traffic: Option<Vec<Option<Vec<f64>>>>,
    /// Vehicles outside that order.
    #[serde(default)]
    pub unknown: u64,
    /// Step 0 of a recorded rollout: its reset traffic in export order.
    #[serde(default)]
    pub traffic_init: Option<Vec<ExportedVehicle>>,
}

impl RecordedStep {
    /// Whether the episode ended at this step.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// The ego's recorded state.
#[derive(Debug, Clone, Deserialize)]
pub struct RecordedEgo {
    /// Position x [m].
    pub x: f64,
    /// Position y [m].
    pub y: f64,
    /// Heading [rad].
    pub heading: f64,
    /// Velocity x [m/s].
    pub vx: f64,
    /// Velocity y [m/s].
    pub vy: f64,
    /// Speed [km/h].
    pub speed_kmh: f64,
    /// Yaw rate [rad/s].
    #[serde(default)]
    pub yaw_rate: f64,
    /// Steering state.
    pub steering: f64,
    /// Throttle/brake state.
    pub throttle_brake: f64,
    /// The action applied (`last_current_action[1]`).
    pub action: [f64; 2],
    /// `last_position` [m].
    pub last_position: [f64; 2],
    /// Current lane `(from, to, index)`.
    #[serde(default)]
    pub lane: Option<(String, String, u64)>,
    /// Reference road `(from, to)` of the navigation.
    #[serde(default)]
    pub ref_road: Option<(String, String)>,
}

/// `[x, y]` as a point.
pub fn point(p: [f64; 2]) -> Vec2 {
    Vec2::new(p[0], p[1])
}

impl ExportedLane {
    fn spec(&self) -> LaneSpec {
        let geometry = match self.shape {
            LaneShape::Straight { start, end } => LaneGeometry::Straight { start: point(start), end: point(end) },
            LaneShape::Circular { center, radius, start_phase, angle, clockwise } => {
                LaneGeometry::Circular { center: point(center), radius, start_phase, angle, clockwise }
            }
        };
        LaneSpec {
            geometry,
            width: self.width,
            lines: self.line_types.map(LineType::from),
            profile: match self.profile {
                Profile::Constant => WidthProfile::Constant,
                Profile::Extend => WidthProfile::Extend,
                Profile::Shrink => WidthProfile::Shrink,
            },
            speed_limit_kmh: self.speed_limit.unwrap_or(crest_sim::road::lane::NO_SPEED_LIMIT_KMH),
        }
    }
}

impl ExportedVehicle {
    /// The simulator's spawn spec.
    pub fn spec(&self) -> Result<VehicleSpec, String> {
        let class = VehicleClass::from_key(&self.class).ok_or_else(|| format!("unknown vehicle class `{}`", self.class))?;
        Ok(VehicleSpec {
            lane: self.lane.clone(),
            longitude: self.longitude,
            lateral: self.lateral,
            heading: self.heading,
            class,
            max_engine_force: self.params.max_engine_force,
            max_brake_force: self.params.max_brake_force,
            wheel_friction: self.params.wheel_friction,
            max_steering_deg: self.params.max_steering,
            block: self.block,
        })
    }
}

impl ExportedScenario {
    /// The simulator's import structs, with `traffic` (the export's own when `None`).
    pub fn spec_with(&self, traffic: Option<&[ExportedVehicle]>) -> Result<ScenarioSpec, FidelityError> {
        let bad = |why: String| FidelityError::Import { seed: self.seed, why };
        let blocks = self
            .block_list
            .iter()
            .map(|b| {
                let id = b.id.chars().next().ok_or_else(|| bad("empty block id".into()))?;
                let config = b
                    .config
                    .iter()
                    .filter_map(|(k, v)| if let ConfigValue::Number(x) = v { Some((k.clone(), *x)) } else { None })
                    .collect();
                Ok(BlockSpec { id, config, sockets: b.sockets.clone() })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let roads = self
            .roads
            .iter()
            .map(|r| RoadSpec { from: r.from.clone(), to: r.to.clone(), lanes: r.lanes.iter().map(ExportedLane::spec).collect() })
            .collect();
        let traffic = traffic.unwrap_or(&self.traffic).iter().map(ExportedVehicle::spec).collect::<Result<_, _>>().map_err(bad)?;
        Ok(ScenarioSpec {
            seed: self.seed,
            lane_width: self.lane_width,
            lane_num: self.lane_num,
            blocks,
            roads,
            route: self.route.clone(),
            ego: self.ego.spec().map_err(bad)?,
            traffic,
        })
    }

    /// The simulator's import structs.
    pub fn spec(&self) -> Result<ScenarioSpec, FidelityError> {
        self.spec_with(None)
    }

    /// Imports the scenario (map, ego spawn, traffic).
    pub fn import(&self) -> Result<Scenario, FidelityError> {
        import(&self.spec()?).map_err(|e| FidelityError::Import { seed: self.seed, why: e.to_string() })
    }
}

/// Parses one exported scenario from JSON text.
pub fn parse_scenario(json: &str) -> Result<ExportedScenario, FidelityError> {
    serde_json::from_str(json).map_err(|e| FidelityError::Export(e.to_string()))
}
