//! Vehicle classes and their physical parameters (docs/metadrive-task.md#vehicle-classes, MetaDrive
//! 0.4.3 `metadrive/component/vehicle/vehicle_type.py` and `metadrive/component/pg_space.py`).

use crate::np_random::RandomState;
use rand::Rng;
use std::sync::atomic::{AtomicU64, Ordering};

/// The MetaDrive vehicle classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VehicleClass {
    /// `DefaultVehicle` ("default"): the ego car.
    Default,
    /// `SVehicle` ("s"): small traffic car.
    S,
    /// `MVehicle` ("m"): medium traffic car.
    M,
    /// `LVehicle` ("l"): large traffic car.
    L,
    /// `XLVehicle` ("xl"): truck.
    XL,
    /// `StaticDefaultVehicle`: the default car with fixed (non-random) forces.
    StaticDefault,
}

/// Traffic vehicle classes and their probabilities (`random_vehicle_type`, p = [0.2, 0.3, 0.3, 0.2]).
pub const TRAFFIC_CLASSES: [(VehicleClass, f64); 4] =
    [(VehicleClass::S, 0.2), (VehicleClass::M, 0.3), (VehicleClass::L, 0.3), (VehicleClass::XL, 0.2)];

/// MetaDrive's `random_vehicle_type` probabilities over `[s, m, l, xl, default]`.
const METADRIVE_CLASS_P: [f64; 5] = [0.2, 0.3, 0.3, 0.2, 0.0];
const METADRIVE_CLASSES: [VehicleClass; 5] = [VehicleClass::S, VehicleClass::M, VehicleClass::L, VehicleClass::XL, VehicleClass::Default];

impl VehicleClass {
    /// A traffic car's (or a broken-down car's) class from the clone's own stream, with
    /// [`TRAFFIC_CLASSES`]' probabilities.
    pub(crate) fn sample_own(rng: &mut rand_chacha::ChaCha8Rng) -> VehicleClass {
        let u: f64 = rng.random();
        let mut acc = 0.0;
        for (c, p) in TRAFFIC_CLASSES {
            acc += p;
            if u < acc {
                return c;
            }
        }
        VehicleClass::XL
    }

    /// MetaDrive's `random_vehicle_type`, drawn from the traffic manager's stream `traffic`.
    pub(crate) fn sample_metadrive(traffic: &mut RandomState) -> VehicleClass {
        METADRIVE_CLASSES[traffic.choice_p(&METADRIVE_CLASS_P)]
    }
}

/// A closed range `[lo, hi]` of a uniformly sampled parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamRange {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl ParamRange {
    const fn new(lo: f64, hi: f64) -> Self {
        Self { lo, hi }
    }
    /// Midpoint of the range.
    pub fn mid(self) -> f64 {
        0.5 * (self.lo + self.hi)
    }
    /// Uniform sample (a constant when `lo == hi`).
    pub fn sample<R: Rng + ?Sized>(self, rng: &mut R) -> f64 {
        if self.hi > self.lo { rng.random_range(self.lo..=self.hi) } else { self.lo }
    }
}

/// Physical parameters of one vehicle. Geometry is in the body frame: x forward, y left.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleParams {
    /// Chassis length (bounding box) [m].
    pub length: f64,
    /// Chassis width (bounding box) [m].
    pub width: f64,
    /// Chassis height [m].
    pub height: f64,
    /// Mass [kg].
    pub mass: f64,
    /// Front axle ahead of the centre of mass [m].
    pub front_wheelbase: f64,
    /// Rear axle behind the centre of mass [m].
    pub rear_wheelbase: f64,
    /// Lateral distance from the centre line to each wheel [m].
    pub half_track: f64,
    /// Tyre radius [m] (kept for completeness; it does not enter the planar model).
    pub tire_radius: f64,
    /// Height of the chassis node above the wheel axles' attachment, MetaDrive
    /// `CHASSIS_TO_WHEEL_AXIS` [m] (0.2; 0.3 for XL). Sets the centre-of-mass height.
    pub chassis_to_wheel_axis: f64,
    /// Engine force per wheel at full throttle [N] (all four wheels drive).
    pub max_engine_force: f64,
    /// Brake per wheel at full brake, as given to Bullet's `setBrake`: an impulse limit per
    /// 0.02 s physics substep [N s] (MetaDrive calls it a force).
    pub max_brake_force: f64,
    /// Tyre friction coefficient (Bullet `frictionSlip`) [-].
    pub wheel_friction: f64,
    /// Front-wheel angle at full steering [deg].
    pub max_steering_deg: f64,
    /// Engine cut-off speed [km/h]: no engine force while faster than this.
    pub max_speed_km_h: f64,
}

impl VehicleParams {
    /// Wheelbase, front to rear axle [m].
    pub fn wheelbase(&self) -> f64 {
        self.front_wheelbase + self.rear_wheelbase
    }
    /// Front-wheel angle at full steering [rad].
    pub fn max_steering_rad(&self) -> f64 {
        self.max_steering_deg.to_radians()
    }
}

impl VehicleClass {
    /// All classes, in the order of the table in docs/metadrive-task.md#vehicle-classes.
    pub const ALL: [VehicleClass; 6] =
        [VehicleClass::Default, VehicleClass::S, VehicleClass::M, VehicleClass::L, VehicleClass::XL, VehicleClass::StaticDefault];

    /// MetaDrive's config key for the class ("default", "s", "m", "l", "xl", "static_default").
    pub fn key(self) -> &'static str {
        match self {
            VehicleClass::Default => "default",
            VehicleClass::S => "s",
            VehicleClass::M => "m",
            VehicleClass::L => "l",
            VehicleClass::XL => "xl",
            VehicleClass::StaticDefault => "static_default",
        }
    }

    /// The class for a config key (inverse of [`VehicleClass::key`]).
    pub fn from_key(key: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.key() == key)
    }

    /// Range of `max_engine_force` per wheel [N].
    pub fn engine_force_range(self) -> ParamRange {
        match self {
            VehicleClass::Default => ParamRange::new(750.0, 850.0),
            VehicleClass::S => ParamRange::new(350.0, 550.0),
            VehicleClass::M => ParamRange::new(650.0, 850.0),
            VehicleClass::L => ParamRange::new(450.0, 650.0),
            VehicleClass::XL => ParamRange::new(500.0, 700.0),
            VehicleClass::StaticDefault => ParamRange::new(800.0, 800.0),
        }
    }

    /// Range of `max_brake_force` per wheel [N s per substep, see `VehicleParams`].
    pub fn brake_force_range(self) -> ParamRange {
        match self {
            VehicleClass::Default => ParamRange::new(80.0, 180.0),
            VehicleClass::S => ParamRange::new(35.0, 80.0),
            VehicleClass::M => ParamRange::new(60.0, 150.0),
            VehicleClass::L => ParamRange::new(60.0, 120.0),
            VehicleClass::XL => ParamRange::new(50.0, 100.0),
            VehicleClass::StaticDefault => ParamRange::new(150.0, 150.0),
        }
    }

    /// Parameters with the random forces at the midpoints of their ranges
    /// (Default: 800 N engine, 130 brake).
    pub fn nominal_params(self) -> VehicleParams {
        self.params_with(self.engine_force_range().mid(), self.brake_force_range().mid())
    }

    /// Per-vehicle parameter sampling as MetaDrive's `sample_parameters` does it: engine and
    /// brake force uniform in the class ranges, everything else constant. (MetaDrive draws
    /// float32 values from its own seeded numpy RNG; the values are not reproduced bit-exactly.)
    pub fn sample_params<R: Rng + ?Sized>(self, rng: &mut R) -> VehicleParams {
        let engine = self.engine_force_range().sample(rng);
        let brake = self.brake_force_range().sample(rng);
        self.params_with(engine, brake)
    }

    /// The parameters MetaDrive 0.4.3 gives a vehicle of this class spawned from the engine's
    /// stream `engine`: the vehicle seed `v = engine.randint(0, 65536)`, its parameter-space
    /// seed `r = get_np_random(v).randint(0, 10^6)`, and one double `u =
    /// get_np_random(r).random_sample()` shared by both forces. MetaDrive's `BoxSpace(max,
    /// min)` is built with the bounds swapped, so each force is `float32(hi + (lo − hi)·u)`
    /// (`docs/metadrive-draws.md` §3).
    pub fn metadrive_params(self, engine: &mut RandomState) -> VehicleParams {
        let u = metadrive_param_draw(engine.randint(0, 65536) as usize);
        let draw = |range: ParamRange| (range.hi + (range.lo - range.hi) * u) as f32 as f64;
        self.params_with(draw(self.engine_force_range()), draw(self.brake_force_range()))
    }

    /// Parameters of this class with the given engine force [N] and brake [N s per substep].
    pub fn params_with(self, max_engine_force: f64, max_brake_force: f64) -> VehicleParams {
        // (length, width, height, mass, front, rear, half track, tyre r, chassis-to-axis,
        //  friction, max steering [deg])
        let (length, width, height, mass, front, rear, half_track, tire_radius, c2w, mu, steer) = match self {
            VehicleClass::Default | VehicleClass::StaticDefault => {
                (4.515, 1.852, 1.19, 1100.0, 1.05234, 1.4166, 0.815, 0.313, 0.2, 0.9, 40.0)
            }
            VehicleClass::S => (4.3, 1.7, 1.7, 800.0, 1.385, 1.11, 0.7, 0.376, 0.2, 0.9, 50.0),
            VehicleClass::M => (4.6, 1.85, 1.37, 1200.0, 1.285, 1.203, 0.803, 0.39, 0.2, 0.75, 45.0),
            VehicleClass::L => (4.87, 2.046, 1.85, 1300.0, 1.5301, 1.218261, 0.75, 0.429, 0.2, 0.8, 40.0),
            VehicleClass::XL => (5.74, 2.3, 2.8, 1600.0, 1.726, 1.075, 0.931, 0.37, 0.3, 0.7, 35.0),
        };
        VehicleParams {
            length,
            width,
            height,
            mass,
            front_wheelbase: front,
            rear_wheelbase: rear,
            half_track,
            tire_radius,
            chassis_to_wheel_axis: c2w,
            max_engine_force,
            max_brake_force,
            wheel_friction: mu,
            max_steering_deg: steer,
            max_speed_km_h: 80.0,
        }
    }
}

/// `u` of [`VehicleClass::metadrive_params`] for each vehicle seed `v` in `[0, 65536)`, kept
/// once computed (`u64::MAX`, a NaN, until then): every traffic car of every reset draws one,
/// and seeding two generators for it costs more than the rest of the car's spawn.
static PARAM_DRAWS: [AtomicU64; 65536] = [const { AtomicU64::new(u64::MAX) }; 65536];

/// `get_np_random(get_np_random(v).randint(0, 10^6)).random_sample()`, through [`PARAM_DRAWS`].
fn metadrive_param_draw(v: usize) -> f64 {
    let kept = PARAM_DRAWS[v].load(Ordering::Relaxed);
    if kept != u64::MAX {
        return f64::from_bits(kept);
    }
    let r = RandomState::metadrive_uncached(v as u64).randint(0, 1_000_000) as u64;
    let u = RandomState::metadrive_uncached(r).random_sample();
    PARAM_DRAWS[v].store(u.to_bits(), Ordering::Relaxed);
    u
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The kept draw is the two seeded generators' draw (MetaDrive's `get_np_random` chain),
    /// the first time and every time after.
    #[test]
    fn kept_parameter_draws_equal_fresh_ones() {
        for v in [0usize, 1, 2, 77, 4_096, 31_337, 65_535] {
            let r = RandomState::metadrive_uncached(v as u64).randint(0, 1_000_000) as u64;
            let want = RandomState::metadrive_uncached(r).random_sample();
            assert_eq!(metadrive_param_draw(v).to_bits(), want.to_bits(), "v {v}");
            assert_eq!(metadrive_param_draw(v).to_bits(), want.to_bits(), "v {v}, kept");
        }
    }
}
