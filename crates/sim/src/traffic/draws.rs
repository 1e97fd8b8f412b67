//! Where the traffic's random numbers come from: the clone's own ChaCha8 stream, or MetaDrive
//! 0.4.3's numpy streams, draw for draw, so that a seed gives MetaDrive's traffic
//! (`docs/metadrive-draws.md` §4–§5).
//!
//! MetaDrive's streams, for scenario seed `s`:
//!
//! | stream | seeded with | draws |
//! |---|---|---|
//! | T, the traffic manager's | `get_np_random(s)` (another seed with `random_traffic`) | slot shuffles, classes, IDM seeds, respawn lane and longitude |
//! | E, the engine's | `get_np_random(s)`, shared with the ego, whose parameters come first | one vehicle seed per spawned car ([`VehicleClass::metadrive_params`]) |
//! | I, one per car | `get_np_random(T.randint(0, 65536))` | the lane-change timer at spawn (`randint(0, 50)`) and after each lane change (`randint(0, 25)`) |
//! | N, navigation | a fresh `get_np_random(s)` per car | the destination socket, the same one for every car |

use super::idm;
use crate::np_random::RandomState;
use crate::vehicle::{VehicleClass, VehicleParams};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Seeds of per-object streams are `randint(0, MAX_RAND_INT)` (`Randomizable.generate_seed`).
const MAX_RAND_INT: i64 = 65536;

/// The traffic's random streams.
#[derive(Debug, Clone)]
pub(super) enum Draws {
    /// The clone's own: one ChaCha8 stream for everything.
    Own(Box<ChaCha8Rng>),
    /// MetaDrive's (see the module docs).
    MetaDrive(Box<MetaDriveDraws>),
}

/// MetaDrive's traffic streams of one scenario.
#[derive(Debug, Clone)]
pub(super) struct MetaDriveDraws {
    /// T.
    traffic: RandomState,
    /// E, already past the ego's draw.
    engine: RandomState,
    /// I of each car, by car index.
    idm: Vec<RandomState>,
    /// The destination socket index every car gets (N's first draw over the sockets).
    destination: usize,
}

impl Draws {
    /// MetaDrive's streams: T and E as given (past the objects' and the ego's draws),
    /// and the destination drawn for scenario `scenario_seed` among `sockets` sockets.
    pub(super) fn metadrive(traffic: RandomState, engine: RandomState, scenario_seed: u64, sockets: usize) -> Self {
        let destination = if sockets == 0 { 0 } else { RandomState::metadrive(scenario_seed).choice(sockets) };
        Draws::MetaDrive(Box::new(MetaDriveDraws { traffic, engine, idm: Vec::new(), destination }))
    }

    /// Shuffles spawn slots (`T.shuffle(potential_vehicle_configs)`).
    pub(super) fn shuffle<T>(&mut self, slots: &mut [T]) {
        match self {
            Draws::Own(r) => slots.shuffle(r.as_mut()),
            Draws::MetaDrive(d) => d.traffic.shuffle(slots),
        }
    }

    /// Whether these are MetaDrive's draws.
    pub(super) fn is_metadrive(&self) -> bool {
        matches!(self, Draws::MetaDrive(_))
    }

    /// Shuffles a block's negative roads before they join its candidates
    /// (`need_inverse_traffic`: MetaDrive's `T.shuffle(neg_lanes)`); the clone's own draws
    /// keep them in order.
    pub(super) fn shuffle_inverse_roads<T>(&mut self, roads: &mut [T]) {
        if let Draws::MetaDrive(d) = self {
            d.traffic.shuffle(roads);
        }
    }

    /// A new car's class (`random_vehicle_type`).
    pub(super) fn class(&mut self) -> VehicleClass {
        match self {
            Draws::Own(r) => VehicleClass::sample_own(r),
            Draws::MetaDrive(d) => VehicleClass::sample_metadrive(&mut d.traffic),
        }
    }

    /// A new car's parameters: sampled from its class ranges when `random`, else the midpoints.
    pub(super) fn params(&mut self, class: VehicleClass, random: bool) -> VehicleParams {
        match self {
            _ if !random => class.nominal_params(),
            Draws::Own(r) => class.sample_params(r.as_mut()),
            Draws::MetaDrive(d) => class.metadrive_params(&mut d.engine),
        }
    }

    /// MetaDrive's destination socket index, the same for every car (its navigation draws from
    /// a fresh stream per car and never redraws, so its skip of sockets touching the start has
    /// no effect); `None` for the clone's own draws.
    pub(super) fn fixed_destination(&self) -> Option<usize> {
        match self {
            Draws::Own(_) => None,
            Draws::MetaDrive(d) => Some(d.destination),
        }
    }

    /// A new car's destination, one of `candidates` (MetaDrive's: the only candidate offered,
    /// [`Draws::fixed_destination`]).
    pub(super) fn destination(&mut self, candidates: &[usize]) -> usize {
        match self {
            Draws::Own(r) => candidates[r.random_range(0..candidates.len())],
            Draws::MetaDrive(_) => candidates[0],
        }
    }

    /// A respawned car's route, one of the route indices `a..b` (MetaDrive's: `a`, the only one).
    pub(super) fn respawn_route(&mut self, a: u32, b: u32) -> u32 {
        match self {
            Draws::Own(r) => r.random_range(a..b),
            Draws::MetaDrive(_) => a,
        }
    }

    /// The lane-change timer of a new (or respawned) car `car`: MetaDrive seeds the car's IDM
    /// stream from T and draws `randint(0, 50)` from it.
    pub(super) fn spawn_timer(&mut self, car: usize) -> u32 {
        match self {
            Draws::Own(r) => r.random_range(0..idm::LANE_CHANGE_FREQ),
            Draws::MetaDrive(d) => {
                let mut i = RandomState::metadrive(d.traffic.randint(0, MAX_RAND_INT) as u64);
                let timer = i.randint(0, idm::LANE_CHANGE_FREQ as i64) as u32;
                if car < d.idm.len() {
                    d.idm[car] = i;
                } else {
                    debug_assert_eq!(car, d.idm.len(), "cars get their IDM streams in index order");
                    d.idm.push(i);
                }
                timer
            }
        }
    }

    /// The timer after car `car` finished a lane change (`randint(0, 25)`).
    pub(super) fn lane_change_timer(&mut self, car: usize) -> u32 {
        match self {
            Draws::Own(r) => r.random_range(0..idm::LANE_CHANGE_FREQ / 2),
            Draws::MetaDrive(d) => d.idm[car].randint(0, (idm::LANE_CHANGE_FREQ / 2) as i64) as u32,
        }
    }

    /// A respawned car's new parameters: MetaDrive spawns a new vehicle of the same class, with
    /// fresh engine draws; the clone keeps the car's parameters (`None`).
    pub(super) fn respawn_params(&mut self, class: VehicleClass, random: bool) -> Option<VehicleParams> {
        match self {
            Draws::Own(_) => None,
            Draws::MetaDrive(_) => Some(self.params(class, random)),
        }
    }

    /// A respawned car's lane index among `n` respawn lanes and its longitude fraction in
    /// [0, 1) (`T.randint(0, n)`, then `T.rand()`).
    pub(super) fn respawn_slot(&mut self, n: usize) -> (usize, f64) {
        match self {
            Draws::Own(r) => (r.random_range(0..n), r.random::<f64>()),
            Draws::MetaDrive(d) => (d.traffic.randint(0, n as i64) as usize, d.traffic.random_sample()),
        }
    }
}

impl From<&mut ChaCha8Rng> for Draws {
    /// The clone's own stream, seeded from the first draw of `rng`.
    fn from(rng: &mut ChaCha8Rng) -> Self {
        Draws::Own(Box::new(ChaCha8Rng::seed_from_u64(rng.random())))
    }
}
