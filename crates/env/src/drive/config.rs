//! `DriveConfig`: MetaDriveEnv's configuration keys (docs/metadrive-task.md#configuration), with
//! MetaDrive's names, defaults and units, and the course's `MetaDrive-Tut-*` presets
//! (docs/metadrive-task.md#env-ids).
//!
//! Two ways in, both strict about unknown keys as MetaDrive is:
//! * serde (`#[serde(deny_unknown_fields)]`, missing keys take their default), e.g. from a TOML
//!   or JSON config file;
//! * [`DriveConfig::set`]`(key, value)` with a dotted key and a textual value, as the CLI's
//!   `--set key=value` gives them (`vehicle_config.lidar.num_lasers=120`, `map=SCX`,
//!   `horizon=none`).
//!
//! Keys MetaDrive accepts that this clone cannot honour yet (`add_others_navi`,
//! `random_agent_model`, `enable_reverse`, non-default vehicle models, movable static objects)
//! parse, and [`DriveConfig::validate`] rejects them with [`EnvError::Config`].

use crate::api::EnvError;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Sets one field from a dotted key remainder (`None` = the field itself) and a textual value.
trait ConfigField {
    fn set_field(&mut self, rest: Option<&str>, value: &str) -> Result<(), String>;
    /// Whether `rest` (the key below this field, `None` for the field itself) names a value.
    fn has_field(rest: Option<&str>) -> bool;
}

/// Leaf values: parsed from text, no sub-keys.
trait Leaf: Sized {
    fn parse(value: &str) -> Result<Self, String>;
}

macro_rules! leaf_field {
    ($($t:ty),*) => {$(
        impl ConfigField for $t {
            fn set_field(&mut self, rest: Option<&str>, value: &str) -> Result<(), String> {
                if let Some(r) = rest {
                    return Err(format!("has no sub-key `{r}`"));
                }
                *self = <$t as Leaf>::parse(value)?;
                Ok(())
            }
            fn has_field(rest: Option<&str>) -> bool {
                rest.is_none()
            }
        }
    )*};
}

impl Leaf for bool {
    fn parse(v: &str) -> Result<Self, String> {
        match v.trim() {
            "true" | "True" | "1" => Ok(true),
            "false" | "False" | "0" => Ok(false),
            o => Err(format!("expected true or false, got `{o}`")),
        }
    }
}
impl Leaf for f64 {
    fn parse(v: &str) -> Result<Self, String> {
        match v.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(format!("expected a finite number, got `{v}`")),
        }
    }
}
impl Leaf for u64 {
    fn parse(v: &str) -> Result<Self, String> {
        v.trim().parse().map_err(|_| format!("expected a non-negative integer, got `{v}`"))
    }
}
impl Leaf for usize {
    fn parse(v: &str) -> Result<Self, String> {
        v.trim().parse().map_err(|_| format!("expected a non-negative integer, got `{v}`"))
    }
}
impl Leaf for String {
    fn parse(v: &str) -> Result<Self, String> {
        Ok(v.trim().trim_matches('"').to_string())
    }
}
impl<T: Leaf> Leaf for Option<T> {
    fn parse(v: &str) -> Result<Self, String> {
        match v.trim() {
            "none" | "None" | "null" | "" => Ok(None),
            o => T::parse(o).map(Some),
        }
    }
}
leaf_field!(bool, f64, u64, usize, String, Option<usize>, Option<bool>, MapArg, TrafficMode, HorizonAs, EgoContacts);

/// Defines a struct of MetaDrive-style config keys once (the learners' structs use
/// `crest_algo::config_struct!`): fields with docs and serde attributes, `Default`, the list of
/// keys, and the dotted-key setter.
macro_rules! metadrive_keys {
    (
        $(#[$smeta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* $field:ident : $ty:ty = $default:expr ),* $(,)?
        }
    ) => {
        $(#[$smeta])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $( $field: $default, )* }
            }
        }

        impl $name {
            /// The keys of this level, as MetaDrive names them.
            pub const KEYS: &'static [&'static str] = &[$(stringify!($field)),*];

            fn set_dotted(&mut self, key: &str, value: &str) -> Result<(), String> {
                let (head, rest) = match key.split_once('.') {
                    Some((h, r)) => (h, Some(r)),
                    None => (key, None),
                };
                match head {
                    $( stringify!($field) => self.$field.set_field(rest, value).map_err(|e| format!("`{key}`: {e}")), )*
                    _ => Err(format!("unknown key `{key}` (known here: {})", Self::KEYS.join(", "))),
                }
            }

            fn has_dotted(key: &str) -> bool {
                let (head, rest) = match key.split_once('.') {
                    Some((h, r)) => (h, Some(r)),
                    None => (key, None),
                };
                match head {
                    $( stringify!($field) => <$ty as ConfigField>::has_field(rest), )*
                    _ => false,
                }
            }
        }

        impl ConfigField for $name {
            fn set_field(&mut self, rest: Option<&str>, value: &str) -> Result<(), String> {
                match rest {
                    Some(r) => self.set_dotted(r, value),
                    None => Err("is a section; set one of its keys (e.g. `section.key=value`)".into()),
                }
            }
            fn has_field(rest: Option<&str>) -> bool {
                rest.is_some_and(Self::has_dotted)
            }
        }
    };
}

/// MetaDrive's `map` key: a block count or a block-ID string.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum MapArg {
    /// That many random BIG blocks after the first block (`map = 3`).
    Blocks(usize),
    /// A block-ID sequence after the first block (`map = "SCX"`).
    Sequence(String),
}

impl Leaf for MapArg {
    fn parse(v: &str) -> Result<Self, String> {
        let v = v.trim().trim_matches('"');
        Ok(match v.parse::<usize>() {
            Ok(n) => MapArg::Blocks(n),
            Err(_) => MapArg::Sequence(v.to_string()),
        })
    }
}

/// MetaDrive's `traffic_mode`: the simulator's own type, so one name means one thing.
pub use crest_sim::traffic::TrafficMode;

impl Leaf for TrafficMode {
    fn parse(v: &str) -> Result<Self, String> {
        match v.trim().trim_matches('"') {
            "trigger" => Ok(Self::Trigger),
            "respawn" => Ok(Self::Respawn),
            "hybrid" => Ok(Self::Hybrid),
            o => Err(format!("expected trigger, respawn or hybrid, got `{o}`")),
        }
    }
}

/// How reaching `horizon` ends the episode (docs/metadrive-task.md#events-and-termination
/// `max_step`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HorizonAs {
    /// md-0.4.1.2 (the course's version): the horizon sets `terminated` (`done`), never `truncated`.
    Terminated,
    /// md-0.4.3: the horizon sets `truncated`, not `terminated`.
    Truncated,
    /// md-0.4.3 with `truncate_as_terminate=True`: the horizon sets both flags
    /// (`MetaDriveEnv.done_function` and `BaseEnv._get_step_return`).
    Both,
}

impl Leaf for HorizonAs {
    fn parse(v: &str) -> Result<Self, String> {
        match v.trim().trim_matches('"') {
            "terminated" => Ok(Self::Terminated),
            "truncated" => Ok(Self::Truncated),
            "both" => Ok(Self::Both),
            o => Err(format!("expected terminated, truncated or both, got `{o}`")),
        }
    }
}

/// Whether the ego is a body that traffic cars and broken-down cars stop
/// ([`DriveConfig`]'s `crest_ego_contacts`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EgoContacts {
    /// On exactly when a crash does not end the episode (`crash_vehicle_done` or
    /// `crash_object_done` false). With crashes ending it, contacts would change only an
    /// episode's last observation, so the default keeps the episodes of earlier versions.
    #[serde(rename = "auto")]
    Auto,
    /// Always.
    #[serde(rename = "true")]
    On,
    /// Never: the ego passes through cars (the only behaviour before, see CHANGELOG.md).
    #[serde(rename = "false")]
    Off,
}

impl Leaf for EgoContacts {
    fn parse(v: &str) -> Result<Self, String> {
        match v.trim().trim_matches('"') {
            "auto" => Ok(Self::Auto),
            "true" | "True" | "1" => Ok(Self::On),
            "false" | "False" | "0" => Ok(Self::Off),
            o => Err(format!("expected auto, true or false, got `{o}`")),
        }
    }
}

metadrive_keys! {
    /// `map_config` (docs/metadrive-task.md#configuration).
    pub struct MapKeys {
        /// Lane width [m].
        lane_width: f64 = 3.5,
        /// Lanes per direction [count].
        lane_num: usize = 3,
        /// Length of the first block (`FirstPGBlock`) [m].
        exit_length: f64 = 50.0,
    }
}

metadrive_keys! {
    /// `vehicle_config.lidar` (docs/metadrive-task.md#configuration, #lidar).
    pub struct LidarKeys {
        /// Number of rays [count]; the observation has 19 + this many values (plus
        /// `4 · num_others`); 0 turns the lidar and the nearest-vehicle values off.
        num_lasers: usize = 240,
        /// Ray length [m]; hit distances are divided by it.
        distance: f64 = 50.0,
        /// Nearest detected vehicles described in the observation, 4 values each between the
        /// navigation and the lidar (docs/metadrive-task.md#lidar) [count]; ignored when
        /// `num_lasers` is 0.
        num_others: usize = 0,
        /// Standard deviation of Gaussian noise added to each normalised ray value [-].
        gaussian_noise: f64 = 0.0,
        /// Probability that a ray value is replaced by 0 [-].
        dropout_prob: f64 = 0.0,
        /// Also describe the others' navigation (only false supported).
        add_others_navi: bool = false,
    }
}

metadrive_keys! {
    /// `vehicle_config.side_detector` / `lane_line_detector`
    /// (docs/metadrive-task.md#side-and-lane-line-detectors).
    pub struct DetectorKeys {
        /// Number of rays [count]; 0 (default) = off. When on, its points replace obs idx 0–1
        /// (side detector) or idx 8 (lane-line detector).
        num_lasers: usize = 0,
        /// Ray length [m] (> 0 when the detector is on); hit distances are divided by it.
        distance: f64 = 50.0,
    }
}

metadrive_keys! {
    /// `vehicle_config`: the ego vehicle's parts used by this env
    /// (docs/metadrive-task.md#configuration).
    pub struct VehicleKeys {
        /// Vehicle class key (only "default" supported for the ego).
        vehicle_model: String = "default".to_string(),
        /// Lidar.
        lidar: LidarKeys = LidarKeys::default(),
        /// Side detector: rays against solid lines and sidewalks (off by default, 50 m).
        side_detector: DetectorKeys = DetectorKeys::default(),
        /// Lane-line detector: also broken lines (off by default; MetaDrive's default distance is 20 m).
        lane_line_detector: DetectorKeys = DetectorKeys { num_lasers: 0, distance: 20.0 },
        /// Spawn position along the spawn lane [m].
        spawn_longitude: f64 = 5.0,
        /// Spawn offset across the spawn lane, + right [m].
        spawn_lateral: f64 = 0.0,
        /// Spawn lane of road (">", ">>") when `random_spawn_lane_index` is false [lane index, 0 = leftmost].
        spawn_lane_index: usize = 0,
        /// Allow reversing with a negative throttle (only false supported).
        enable_reverse: bool = false,
    }
}

metadrive_keys! {
    /// The MetaDriveEnv configuration (docs/metadrive-task.md#configuration), md-0.4.3 defaults,
    /// plus `horizon_as`.
    ///
    /// `environment_num` (≤ 0.4.1.x) is accepted as an alias of `num_scenarios`, the top-level
    /// `lane_width` / `lane_num` as aliases of `map_config.*`, and `truncate_as_terminate` (0.4.3)
    /// as `horizon_as=both` (true) or `horizon_as=truncated` (false).
    pub struct DriveConfig {
        /// Number of scenarios: seeds `[start_seed, start_seed + num_scenarios)` [count].
        #[serde(alias = "environment_num")]
        num_scenarios: u64 = 1,
        /// First scenario seed.
        start_seed: u64 = 0,
        /// Episode step limit [env steps of 0.1 s]; `None` = no limit (md-0.4.3 default).
        horizon: Option<usize> = None,
        /// Whether the horizon terminates (0.4.1.2), truncates (0.4.3) or both (0.4.3 with
        /// `truncate_as_terminate`).
        horizon_as: HorizonAs = HorizonAs::Truncated,
        /// Block count or block string after the first block.
        map: MapArg = MapArg::Blocks(3),
        /// Lane width, lane count, first-block length.
        map_config: MapKeys = MapKeys::default(),
        /// Draw the lane width per scenario from U[3.0, 4.5) m.
        random_lane_width: bool = false,
        /// Draw the lane count per scenario from {2, 3}.
        random_lane_num: bool = false,
        /// crest-rl's key: draw each scenario as MetaDrive 0.4.3 does (numpy's RandomState seeded like get_np_random), so a seed gives MetaDrive's map, ego spawn and forces, and traffic (docs/metadrive-draws.md); false: the clone's own ChaCha8 draws of the same distributions (the only ones before seed-exact scenarios, see CHANGELOG.md; alias crest_seed_exact_map).
        crest_seed_exact: bool = true,
        /// crest-rl's key: traffic cars behave as MetaDrive's Bullet bodies: they collide with each other, chassis against chassis, and a car spawned active drops onto the road for 2 steps before it moves; false: they pass through each other and move at once (the only behaviour before traffic bodies, see CHANGELOG.md).
        crest_traffic_bodies: bool = true,
        /// crest-rl's key: the ego is a body that traffic cars and broken-down cars stop, through the contact model of traffic pairs, as in MetaDrive (whose cones, tripods and barriers the ego drives through: those stay crash flags); `auto` (default) turns it on exactly when a crash does not end the episode (`crash_vehicle_done` or `crash_object_done` false); false: the ego passes through everything (see CHANGELOG.md).
        crest_ego_contacts: EgoContacts = EgoContacts::Auto,
        /// crest-rl's key: traffic decides when and where to go as MetaDrive 0.4.3's does: its triggers see the ego's navigation lane (localised on the lanes' bodies, as MetaDrive's `vehicle.lane`), and a car whose route moves on to the next road first targets that road's lane 0 (`IDMPolicy.move_to_next_road`), then its own lane with a new lane-change timer; false: the ego's exact-surface lane and the successor lane (the only behaviour before, see CHANGELOG.md).
        crest_traffic_routing: bool = true,
        /// crest-rl's key: the ego's line and sidewalk contacts (and so `out_of_road`) are tested on its body pose, Bullet's chassis transform one 0.02 s substep ahead of the reported pose, as MetaDrive's contact test of the chassis does; false: on the reported pose (the only behaviour before, see CHANGELOG.md).
        crest_body_line_contacts: bool = true,
        /// crest-rl's key: the ego is Bullet's raycast vehicle in 3D (the chassis on four sprung wheel rays, rolling and pitching, stepped as Bullet 2.84 steps it), which retraces MetaDrive's recorded dynamics to millimetres where the planar model drifts by metres; false: the planar model with fitted constants (the only one before, see CHANGELOG.md).
        crest_raycast_ego: bool = true,
        /// crest-rl's key: traffic cars drive Bullet's raycast vehicle too: they drop onto their springs at spawn, and a parked car settles under the idle brake for 3 s before it waits for its trigger; false: the planar model, parked cars at rest where they spawned (the only behaviour before, see CHANGELOG.md).
        crest_raycast_traffic: bool = true,
        /// Cache generated maps per seed.
        store_map: bool = true,
        /// Fraction of 10 m lane slots that get a traffic vehicle, in [0, 1] [-]
        /// (docs/metadrive-task.md#traffic).
        traffic_density: f64 = 0.1,
        /// Traffic behaviour.
        traffic_mode: TrafficMode = TrafficMode::Trigger,
        /// If false, traffic is seeded with the scenario seed (deterministic per scenario).
        random_traffic: bool = false,
        /// Also spawn traffic on opposite-direction lanes.
        need_inverse_traffic: bool = false,
        /// Probability per straight, curve or ramp block of an accident scene (cones, a
        /// barrier, or a broken-down car behind a warning tripod) [-].
        accident_prob: f64 = 0.0,
        /// Static obstacles do not move (only true is supported).
        static_traffic_object: bool = true,
        /// Spawn the ego on a uniformly random lane of the spawn road.
        random_spawn_lane_index: bool = true,
        /// Random ego vehicle class (adds 2 observation values; not supported).
        random_agent_model: bool = false,
        /// Ego vehicle parts.
        vehicle_config: VehicleKeys = VehicleKeys::default(),
        /// Reward per metre of progress along the reference lane [1/m].
        driving_reward: f64 = 1.0,
        /// Reward per step at the vehicle's top speed (scaled by speed / max speed) [-].
        speed_reward: f64 = 0.1,
        /// Scale the progress reward by the lateral factor `clip(1 − 2|d|/w, 0, 1)`.
        use_lateral_reward: bool = false,
        /// Terminal reward on arriving at the destination [-].
        success_reward: f64 = 10.0,
        /// Terminal penalty for leaving the road [-].
        out_of_road_penalty: f64 = 5.0,
        /// Terminal penalty for hitting a vehicle [-].
        crash_vehicle_penalty: f64 = 5.0,
        /// Terminal penalty for hitting an object [-].
        crash_object_penalty: f64 = 5.0,
        /// Terminal penalty for hitting a sidewalk (0.4.3) [-].
        crash_sidewalk_penalty: f64 = 0.0,
        /// Cost of hitting a vehicle [-].
        crash_vehicle_cost: f64 = 1.0,
        /// Cost of hitting an object [-].
        crash_object_cost: f64 = 1.0,
        /// Cost of leaving the road [-].
        out_of_road_cost: f64 = 1.0,
        /// Out of road = outside the reference road's lateral range (replaces the line test).
        out_of_route_done: bool = false,
        /// Leaving the road ends the episode.
        out_of_road_done: bool = true,
        /// Touching a solid line or a sidewalk counts as out of road.
        on_continuous_line_done: bool = true,
        /// Touching a broken line counts as out of road.
        on_broken_line_done: bool = false,
        /// Hitting a vehicle ends the episode.
        crash_vehicle_done: bool = true,
        /// Hitting an object ends the episode.
        crash_object_done: bool = true,
        /// Hitting a pedestrian ends the episode.
        crash_human_done: bool = true,
        /// `SafeMetaDriveEnv`'s key (`None` = absent: the other MetaDrive classes lack it); it
        /// also makes `info` carry `total_cost`, as that class's does. MetaDrive 0.4.3 reads
        /// its value nowhere, so neither true nor false changes the reward here either.
        cost_to_reward: Option<bool> = None,
    }
}

impl fmt::Display for DriveConfig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "seeds {}..{} map {:?} horizon {:?} ({:?}) traffic {} lanes {}×{} m",
            self.start_seed,
            self.start_seed + self.num_scenarios,
            self.map,
            self.horizon,
            self.horizon_as,
            self.traffic_density,
            self.map_config.lane_num,
            self.map_config.lane_width
        )
    }
}

/// The env key of seed-exact scenarios ([`DriveConfig`]'s `crest_seed_exact`).
pub const SEED_EXACT_KEY: &str = "crest_seed_exact";
/// The env key of traffic cars as Bullet bodies: collisions and landing ([`DriveConfig`]'s `crest_traffic_bodies`).
pub const TRAFFIC_BODIES_KEY: &str = "crest_traffic_bodies";
/// The env key of the ego as a body ([`DriveConfig`]'s `crest_ego_contacts`).
pub const EGO_CONTACTS_KEY: &str = "crest_ego_contacts";
/// The env key of MetaDrive's traffic routing ([`DriveConfig`]'s `crest_traffic_routing`).
pub const TRAFFIC_ROUTING_KEY: &str = "crest_traffic_routing";
/// The env key of line contacts on the ego's body pose ([`DriveConfig`]'s `crest_body_line_contacts`).
pub const BODY_LINE_CONTACTS_KEY: &str = "crest_body_line_contacts";

/// The env key of the ego's raycast dynamics ([`DriveConfig`]'s `crest_raycast_ego`).
pub const RAYCAST_EGO_KEY: &str = "crest_raycast_ego";
/// The env key of the traffic's raycast dynamics ([`DriveConfig`]'s `crest_raycast_traffic`).
pub const RAYCAST_TRAFFIC_KEY: &str = "crest_raycast_traffic";

/// The drive env ids, in the order `crest-rl envs` lists them, with one line each.
pub const DRIVE_IDS: [(&str, &str); 12] = [
    ("MetaDrive-v0", "MetaDriveEnv defaults (3 random blocks, traffic 0.1), horizon 1000 truncates (md-0.4.3/HEAD)"),
    ("MetaDrive-Tut-Easy-v0", "course env: one Straight block, seed 1000, horizon 200 (CS260R-23F)"),
    ("MetaDrive-Tut-Hard-v0", "course env: 20 scenarios from seed 1000, horizon 1000 (CS260R-23F)"),
    ("MetaDrive-Tut-Test-v0", "course env: 50 scenarios from seed 1000, horizon 1000 (CS260R-23F); holds Tut-Hard's 20 training maps"),
    ("MetaDrive-Tut-HeldOut-v0", "crest-rl: Tut-Test without Tut-Hard's maps, 30 scenarios from seed 1020, horizon 1000"),
    ("MetaDrive-Tut-1Env-v0", "course env: 1 scenario from seed 0, horizon 1000 (CS260R-23F)"),
    ("MetaDrive-Tut-5Env-v0", "course env: 5 scenarios from seed 0, horizon 1000 (CS260R-23F)"),
    ("MetaDrive-Tut-10Env-v0", "course env: 10 scenarios from seed 0, horizon 1000 (CS260R-23F)"),
    ("MetaDrive-Tut-20Env-v0", "course env: 20 scenarios from seed 0, horizon 1000 (CS260R-23F)"),
    ("MetaDrive-Tut-50Env-v0", "course env: 50 scenarios from seed 0, horizon 1000 (CS260R-23F)"),
    ("MetaDrive-Tut-100Env-v0", "course env: 100 scenarios from seed 0, horizon 1000 (CS260R-23F)"),
    (
        SAFE_ID,
        "SafeMetaDriveEnv defaults: 100 scenarios, accident_prob 0.8, traffic 0.05, crashes cost 1 and do not end the episode; horizon 1000 truncates (md-0.4.3/HEAD)",
    ),
];

/// The id of MetaDrive's safe-RL env (`SafeMetaDriveEnv`).
pub const SAFE_ID: &str = "MetaDrive-Safe-v0";

impl DriveConfig {
    /// The preset of a registered drive id (docs/metadrive-task.md#env-ids; `MetaDrive-v0` =
    /// defaults with md-HEAD's `horizon = 1000`, truncating); `None` for other ids. The Tut ids use
    /// the course's md-0.4.1.2 semantics: the horizon terminates.
    pub fn preset(id: &str) -> Option<Self> {
        let d = Self::default();
        let tut = |start_seed: u64, n: u64, horizon: usize| Self {
            start_seed,
            num_scenarios: n,
            horizon: Some(horizon),
            horizon_as: HorizonAs::Terminated,
            ..Self::default()
        };
        Some(match id {
            "MetaDrive-v0" => Self { horizon: Some(1000), ..d },
            "MetaDrive-Tut-Easy-v0" => Self { map: MapArg::Sequence("S".into()), ..tut(1000, 1, 200) },
            "MetaDrive-Tut-Hard-v0" => tut(1000, 20, 1000),
            "MetaDrive-Tut-Test-v0" => tut(1000, 50, 1000),
            "MetaDrive-Tut-HeldOut-v0" => tut(1020, 30, 1000),
            "MetaDrive-Tut-1Env-v0" => tut(0, 1, 1000),
            "MetaDrive-Tut-5Env-v0" => tut(0, 5, 1000),
            "MetaDrive-Tut-10Env-v0" => tut(0, 10, 1000),
            "MetaDrive-Tut-20Env-v0" => tut(0, 20, 1000),
            "MetaDrive-Tut-50Env-v0" => tut(0, 50, 1000),
            "MetaDrive-Tut-100Env-v0" => tut(0, 100, 1000),
            // `SafeMetaDriveEnv.default_config` over MetaDriveEnv's, with md-HEAD's horizon as
            // for MetaDrive-v0 (0.4.3 has none, and a car that stops never ends its episode).
            SAFE_ID => Self {
                num_scenarios: 100,
                accident_prob: 0.8,
                traffic_density: 0.05,
                crash_vehicle_done: false,
                crash_object_done: false,
                cost_to_reward: Some(false),
                horizon: Some(1000),
                ..d
            },
            _ => return None,
        })
    }

    /// Whether `info` carries the episode's `total_cost` (`SafeMetaDriveEnv`'s, whose config
    /// alone has `cost_to_reward`).
    pub fn reports_total_cost(&self) -> bool {
        self.cost_to_reward.is_some()
    }

    /// Sets one key from text, e.g. `set("vehicle_config.lidar.num_lasers", "120")`;
    /// unknown keys and unparsable values are [`EnvError::Config`] errors.
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), EnvError> {
        let key = key.trim();
        let r = match key {
            "environment_num" => self.set_dotted("num_scenarios", value),
            "crest_seed_exact_map" => self.set_dotted(SEED_EXACT_KEY, value),
            "lane_width" | "lane_num" | "exit_length" => self.set_dotted(&format!("map_config.{key}"), value),
            "truncate_as_terminate" => <bool as Leaf>::parse(value).map(|t| {
                self.horizon_as = if t { HorizonAs::Both } else { HorizonAs::Truncated };
            }),
            _ => self.set_dotted(key, value),
        };
        r.map_err(EnvError::Config)
    }

    /// Whether `key` sets [`SEED_EXACT_KEY`] (itself or its alias).
    pub fn is_seed_exact_key(key: &str) -> bool {
        matches!(key.trim(), SEED_EXACT_KEY | "crest_seed_exact_map")
    }

    /// Whether [`DriveConfig::set`] knows `key` (whatever its value).
    pub fn knows(key: &str) -> bool {
        match key.trim() {
            "environment_num" | "lane_width" | "lane_num" | "exit_length" | "truncate_as_terminate" | "crest_seed_exact_map" => true,
            k => Self::has_dotted(k),
        }
    }

    /// Applies `key=value` overrides in order (see [`DriveConfig::set`]), then validates.
    pub fn with_overrides<'a>(mut self, overrides: impl IntoIterator<Item = (&'a str, &'a str)>) -> Result<Self, EnvError> {
        for (k, v) in overrides {
            self.set(k, v)?;
        }
        self.validate()?;
        Ok(self)
    }

    /// Observation length [count] (docs/metadrive-task.md#observation): 6 ego + side part (2 or
    /// side-detector rays) + lane part (1 or lane-line-detector rays) + 10 navigation + (if the
    /// lidar is on) `4 · num_others` + lidar rays.
    pub fn obs_dim(&self) -> usize {
        let v = &self.vehicle_config;
        super::obs::obs_len(v.side_detector.num_lasers, v.lane_line_detector.num_lasers, v.lidar.num_lasers, v.lidar.num_others)
    }

    /// Scenario seed for a `reset(Some(seed))` (docs/metadrive-task.md#scenario-selection): a seed
    /// inside `[start_seed, start_seed + num_scenarios)` is used as is (MetaDrive's rule); any
    /// other seed (Gymnasium-style small seeds, e.g. a vector env's `seed + i`) maps to
    /// `start_seed + seed mod num_scenarios`.
    pub fn scenario_for_seed(&self, seed: u64) -> u64 {
        let n = self.num_scenarios.max(1);
        if seed >= self.start_seed && seed - self.start_seed < n { seed } else { self.start_seed + seed % n }
    }

    /// Checks ranges ([`DriveConfig::check_values`]) and rejects keys this clone cannot honour yet.
    pub fn validate(&self) -> Result<(), EnvError> {
        self.check_values()?;
        let v = &self.vehicle_config;
        let unsupported = [
            (v.lidar.add_others_navi, "vehicle_config.lidar.add_others_navi"),
            (v.enable_reverse, "vehicle_config.enable_reverse"),
            (v.vehicle_model != "default", "vehicle_config.vehicle_model other than \"default\""),
            (self.random_agent_model, "random_agent_model"),
            (
                !self.static_traffic_object && self.accident_prob >= crest_sim::objects::MIN_ACCIDENT_PROB,
                "static_traffic_object = false with accident_prob > 0 (objects pushed by collisions)",
            ),
        ];
        if let Some((_, what)) = unsupported.iter().find(|(on, _)| *on) {
            return Err(EnvError::Config(format!("{what} is not supported by this clone yet")));
        }
        Ok(())
    }

    /// Checks that every value lies in its range (what MetaDrive itself would also have to
    /// reject, or silently misbehave on): also applied to `metadrive:` ids by the bridge.
    pub fn check_values(&self) -> Result<(), EnvError> {
        let bad = |m: String| Err(EnvError::Config(m));
        let v = &self.vehicle_config;
        if self.num_scenarios == 0 {
            return bad("num_scenarios must be ≥ 1".into());
        }
        if self.start_seed.checked_add(self.num_scenarios).is_none() {
            return bad("start_seed + num_scenarios overflows".into());
        }
        if self.horizon == Some(0) {
            return bad("horizon must be ≥ 1 (or none)".into());
        }
        // MetaDrive's BIG search slows and then fails as maps grow; 100 blocks still build.
        const MAX_BLOCKS: usize = 100;
        if let MapArg::Blocks(n) = self.map
            && !(1..=MAX_BLOCKS).contains(&n)
        {
            return bad(format!("map must be 1..={MAX_BLOCKS} blocks, got {n}"));
        }
        if let MapArg::Sequence(s) = &self.map
            && s.is_empty()
        {
            return bad("map must name at least one block".into());
        }
        if let MapArg::Sequence(s) = &self.map
            && s.chars().count() > MAX_BLOCKS
        {
            return bad(format!("map must be at most {MAX_BLOCKS} blocks, got {}", s.chars().count()));
        }
        if let MapArg::Sequence(s) = &self.map
            && let Some(e) = s.chars().find_map(|c| crest_sim::road::BlockType::parse_id(c).err())
        {
            return bad(format!("map {s:?}: {e}"));
        }
        let floats = [
            ("driving_reward", self.driving_reward),
            ("speed_reward", self.speed_reward),
            ("success_reward", self.success_reward),
            ("out_of_road_penalty", self.out_of_road_penalty),
            ("crash_vehicle_penalty", self.crash_vehicle_penalty),
            ("crash_object_penalty", self.crash_object_penalty),
            ("crash_sidewalk_penalty", self.crash_sidewalk_penalty),
            ("crash_vehicle_cost", self.crash_vehicle_cost),
            ("crash_object_cost", self.crash_object_cost),
            ("out_of_road_cost", self.out_of_road_cost),
            ("vehicle_config.spawn_longitude", v.spawn_longitude),
            ("vehicle_config.spawn_lateral", v.spawn_lateral),
        ];
        if let Some((k, x)) = floats.iter().find(|(_, x)| !x.is_finite()) {
            return bad(format!("{k} must be finite, got {x}"));
        }
        let m = &self.map_config;
        if !(1..=5).contains(&m.lane_num) {
            return bad(format!("map_config.lane_num must be in 1..=5, got {}", m.lane_num));
        }
        if !(m.lane_width > 0.0 && m.lane_width <= 10.0) {
            return bad(format!("map_config.lane_width must be in (0, 10] m, got {}", m.lane_width));
        }
        // A map's lane grid grows with the exit length: 1e8 m took 4 s to build, 1e12 m asked
        // for 12 TB (found by fuzzing the Python API). MetaDrive's default is 50 m.
        const MAX_EXIT_LENGTH: f64 = 100_000.0;
        if !(m.exit_length > crest_sim::road::block::ENTRANCE_LENGTH && m.exit_length <= MAX_EXIT_LENGTH) {
            return bad(format!("map_config.exit_length must exceed 10 m and be at most {MAX_EXIT_LENGTH} m, got {}", m.exit_length));
        }
        if !(0.0..=1.0).contains(&self.traffic_density) {
            return bad(format!("traffic_density must be in [0, 1], got {}", self.traffic_density));
        }
        if !(0.0..=1.0).contains(&self.accident_prob) {
            return bad(format!("accident_prob must be in [0, 1], got {}", self.accident_prob));
        }
        if v.lidar.distance.is_nan() || v.lidar.distance <= 0.0 {
            return bad("vehicle_config.lidar.distance must be > 0".into());
        }
        if !(0.0..=f64::MAX).contains(&v.lidar.gaussian_noise) || !(0.0..=1.0).contains(&v.lidar.dropout_prob) {
            return bad("vehicle_config.lidar: gaussian_noise must be ≥ 0 and dropout_prob in [0, 1]".into());
        }
        if v.lidar.num_lasers > 4096 {
            return bad("vehicle_config.lidar.num_lasers must be ≤ 4096".into());
        }
        if v.lidar.num_others > 1024 {
            return bad("vehicle_config.lidar.num_others must be ≤ 1024".into());
        }
        for (name, d) in [("side_detector", &v.side_detector), ("lane_line_detector", &v.lane_line_detector)] {
            if d.num_lasers > 4096 {
                return bad(format!("vehicle_config.{name}.num_lasers must be ≤ 4096"));
            }
            if !(d.distance.is_finite() && d.distance >= 0.0) || (d.num_lasers > 0 && d.distance <= 0.0) {
                return bad(format!("vehicle_config.{name}.distance must be finite, ≥ 0, and > 0 when num_lasers > 0, got {}", d.distance));
            }
        }
        if v.spawn_lane_index >= m.lane_num && !self.random_spawn_lane_index && !self.random_lane_num {
            return bad(format!("vehicle_config.spawn_lane_index {} ≥ lane_num {}", v.spawn_lane_index, m.lane_num));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_metadrive_0_4_3() {
        // docs/metadrive-task.md#configuration.
        let c = DriveConfig::default();
        assert_eq!((c.start_seed, c.num_scenarios, c.horizon), (0, 1, None));
        assert_eq!(c.map, MapArg::Blocks(3));
        assert_eq!((c.map_config.lane_width, c.map_config.lane_num, c.map_config.exit_length), (3.5, 3, 50.0));
        assert_eq!((c.traffic_density, c.traffic_mode, c.random_traffic), (0.1, TrafficMode::Trigger, false));
        assert!(c.random_spawn_lane_index && !c.random_lane_width && !c.random_lane_num);
        // docs/metadrive-task.md#configuration.
        assert_eq!((c.success_reward, c.out_of_road_penalty, c.crash_vehicle_penalty, c.crash_object_penalty), (10.0, 5.0, 5.0, 5.0));
        assert_eq!((c.driving_reward, c.speed_reward, c.use_lateral_reward, c.crash_sidewalk_penalty), (1.0, 0.1, false, 0.0));
        assert!(c.out_of_road_done && c.on_continuous_line_done && !c.on_broken_line_done && !c.out_of_route_done);
        assert!(c.crash_vehicle_done && c.crash_object_done && c.crash_human_done);
        assert_eq!((c.vehicle_config.lidar.num_lasers, c.vehicle_config.lidar.distance), (240, 50.0));
        assert_eq!((c.vehicle_config.spawn_longitude, c.vehicle_config.lane_line_detector.distance), (5.0, 20.0));
        assert_eq!(c.obs_dim(), 259);
        c.validate().unwrap();
    }

    #[test]
    fn presets_match_the_course_ids_and_metadrive_v0() {
        let p = |id: &str| DriveConfig::preset(id).unwrap();
        let e = p("MetaDrive-Tut-Easy-v0");
        assert_eq!((e.map.clone(), e.num_scenarios, e.horizon, e.start_seed), (MapArg::Sequence("S".into()), 1, Some(200), 1000));
        let h = p("MetaDrive-Tut-Hard-v0");
        assert_eq!((h.start_seed, h.num_scenarios, h.horizon, h.map.clone()), (1000, 20, Some(1000), MapArg::Blocks(3)));
        assert_eq!(h.horizon_as, HorizonAs::Terminated);
        let t = p("MetaDrive-Tut-Test-v0");
        assert_eq!((t.start_seed, t.num_scenarios, t.horizon), (1000, 50, Some(1000)));
        for n in [1u64, 5, 10, 20, 50, 100] {
            let c = p(&format!("MetaDrive-Tut-{n}Env-v0"));
            assert_eq!((c.start_seed, c.num_scenarios, c.horizon, c.horizon_as), (0, n, Some(1000), HorizonAs::Terminated));
        }
        let g = p("MetaDrive-v0");
        assert_eq!((g.horizon, g.horizon_as), (Some(1000), HorizonAs::Truncated));
        for (id, _) in DRIVE_IDS {
            p(id).validate().unwrap();
        }
        assert!(DriveConfig::preset("MetaDrive-Tut-2Env-v0").is_none());
    }

    #[test]
    fn set_parses_dotted_keys_and_aliases() {
        let mut c = DriveConfig::default();
        c.set("environment_num", "20").unwrap();
        c.set("vehicle_config.lidar.num_lasers", "120").unwrap();
        c.set("map", "SCX").unwrap();
        c.set("horizon", "500").unwrap();
        c.set("lane_width", "4").unwrap();
        c.set("traffic_mode", "respawn").unwrap();
        c.set("truncate_as_terminate", "true").unwrap();
        c.set("use_lateral_reward", "True").unwrap();
        assert_eq!((c.num_scenarios, c.vehicle_config.lidar.num_lasers, c.horizon), (20, 120, Some(500)));
        assert_eq!((c.map.clone(), c.map_config.lane_width, c.traffic_mode), (MapArg::Sequence("SCX".into()), 4.0, TrafficMode::Respawn));
        // MetaDrive 0.4.3's truncate_as_terminate sets both flags at the horizon.
        assert_eq!(c.horizon_as, HorizonAs::Both);
        c.set("truncate_as_terminate", "false").unwrap();
        assert_eq!(c.horizon_as, HorizonAs::Truncated);
        assert!(c.use_lateral_reward);
        c.set("map", "5").unwrap();
        c.set("horizon", "none").unwrap();
        assert_eq!((c.map.clone(), c.horizon), (MapArg::Blocks(5), None));
        assert_eq!(c.obs_dim(), 139);
        for (k, v) in [
            ("no_such_key", "1"),
            ("vehicle_config.lidar.nope", "1"),
            ("vehicle_config", "1"),
            ("horizon.x", "1"),
            ("traffic_density", "abc"),
            ("traffic_density", "nan"),
            ("num_scenarios", "-1"),
            ("out_of_road_done", "yes"),
        ] {
            assert!(matches!(c.set(k, v), Err(EnvError::Config(_))), "{k}={v} accepted");
        }
    }

    #[test]
    fn validate_rejects_bad_and_unsupported() {
        let ok = DriveConfig::default();
        for (k, v) in [
            ("num_scenarios", "0"),
            ("horizon", "0"),
            ("map", "SZ"),
            ("map", "SyC"),
            ("lane_num", "9"),
            ("lane_width", "0"),
            ("accident_prob", "2"),
            ("vehicle_config.lidar.add_others_navi", "true"),
            ("vehicle_config.side_detector.distance", "-1"),
            ("vehicle_config.lidar.num_others", "5000"),
            ("random_agent_model", "true"),
            ("vehicle_config.vehicle_model", "xl"),
            ("exit_length", "5"),
            ("exit_length", "1e12"),
            ("exit_length", "inf"),
        ] {
            assert!(ok.clone().with_overrides([(k, v)]).is_err(), "{k}={v} passed validation");
        }
        // A detector that is on needs a positive range.
        let zero = [("vehicle_config.lane_line_detector.num_lasers", "4"), ("vehicle_config.lane_line_detector.distance", "0")];
        assert!(ok.clone().with_overrides(zero).is_err());
        assert!(ok.clone().with_overrides([zero[1]]).is_ok(), "range 0 is fine while the detector is off");
        // Static objects are supported, movable ones only while there are none.
        assert!(ok.clone().with_overrides([("accident_prob", "0.8")]).is_ok());
        let movable = [("accident_prob", "0.8"), ("static_traffic_object", "false")];
        assert!(ok.clone().with_overrides(movable).is_err());
        assert!(ok.clone().with_overrides([movable[1]]).is_ok(), "nothing to move without objects");
    }

    #[test]
    fn detectors_and_num_others_set_obs_dim() {
        // docs/metadrive-task.md#observation: side points replace 2 values, lane-line points 1, 4
        // per nearest vehicle.
        let with = |kv: &[(&str, &str)]| DriveConfig::default().with_overrides(kv.iter().copied()).unwrap();
        let c = with(&[("vehicle_config.side_detector.num_lasers", "120")]);
        assert_eq!((c.obs_dim(), c.vehicle_config.side_detector.distance), (259 - 2 + 120, 50.0));
        let c = with(&[("vehicle_config.lane_line_detector.num_lasers", "20"), ("vehicle_config.lane_line_detector.distance", "10")]);
        assert_eq!((c.obs_dim(), c.vehicle_config.lane_line_detector.distance), (259 - 1 + 20, 10.0));
        assert_eq!(with(&[("vehicle_config.lidar.num_others", "4")]).obs_dim(), 275);
        // Without lidar there are no nearest-vehicle values either (MetaDrive).
        assert_eq!(with(&[("vehicle_config.lidar.num_others", "4"), ("vehicle_config.lidar.num_lasers", "0")]).obs_dim(), 19);
        let d = DriveConfig::default().vehicle_config;
        assert_eq!((d.side_detector.num_lasers, d.lane_line_detector.num_lasers, d.lidar.num_others), (0, 0, 0));
    }

    #[test]
    fn scenario_for_seed_keeps_in_range_seeds_and_wraps_others() {
        let h = DriveConfig::preset("MetaDrive-Tut-Hard-v0").unwrap();
        assert_eq!(h.scenario_for_seed(1007), 1007);
        assert_eq!(h.scenario_for_seed(3), 1003);
        assert_eq!(h.scenario_for_seed(1020), 1000);
        let e = DriveConfig::preset("MetaDrive-Tut-Easy-v0").unwrap();
        assert!((0..50).all(|s| e.scenario_for_seed(s) == 1000));
    }

    #[test]
    fn serde_rejects_unknown_keys_and_fills_defaults() {
        let c: DriveConfig = serde_json::from_str(
            r#"{"environment_num": 20, "start_seed": 1000, "map": "S",
            "vehicle_config": {"lidar": {"num_lasers": 72}}}"#,
        )
        .unwrap();
        assert_eq!((c.num_scenarios, c.start_seed, c.map.clone()), (20, 1000, MapArg::Sequence("S".into())));
        assert_eq!((c.vehicle_config.lidar.num_lasers, c.vehicle_config.lidar.distance), (72, 50.0));
        let c: DriveConfig = serde_json::from_str(r#"{"map": 4, "horizon_as": "terminated"}"#).unwrap();
        assert_eq!((c.map, c.horizon_as), (MapArg::Blocks(4), HorizonAs::Terminated));
        assert!(serde_json::from_str::<DriveConfig>(r#"{"mapp": 3}"#).is_err());
        assert!(serde_json::from_str::<DriveConfig>(r#"{"vehicle_config": {"lidar": {"lasers": 3}}}"#).is_err());
        let back: DriveConfig = serde_json::from_str(&serde_json::to_string(&DriveConfig::default()).unwrap()).unwrap();
        assert_eq!(back, DriveConfig::default());
    }
}
