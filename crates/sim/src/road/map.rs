//! Procedural maps: MetaDrive's BIG (Block Incremental Generation) search, then the
//! destination and the route.
//!
//! ```text
//!   I ──socket──> block 1 ──socket──> block 2 ──> ... ──> block N (destination socket)
//!   forward: sample type (V2 probabilities or the next char of the block string), pick a
//!            socket of the last block uniformly, build with fresh parameters;
//!   on a crossing: retry with new parameters, up to MAX_TRIAL times; then drop the block and
//!            rebuild the previous one (backtracking).
//! ```
//!
//! A [`Map`] is a plain value, a deterministic function of `(seed, MapConfig)`.
//! Bit-identical maps with MetaDrive (numpy MT19937) are not a goal.

use super::block::{self, BlockParams, BlockType, BuiltBlock, Socket};
use super::network::{Node, RoadId, RoadKey, RoadNetwork};
use crate::np_random::RandomState;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt;

/// Attempts per block before backtracking (MetaDrive `BIG.MAX_TRIAL`, md-0.4.3).
pub const MAX_TRIAL: u32 = 5;
/// Safety bound on BIG steps before giving up.
const MAX_STEPS: usize = 100_000;

/// Which blocks a map is made of (MetaDrive's `map` config key).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MapSpec {
    /// That many randomly typed blocks after the first block (`map = 3`).
    Blocks(usize),
    /// The given block-ID sequence after the first block (`map = "SCX"`).
    Sequence(String),
}

/// Map generation parameters (MetaDrive's `map`, `map_config`, `random_lane_*`).
#[derive(Debug, Clone, PartialEq)]
pub struct MapConfig {
    /// Block count or block string.
    pub map: MapSpec,
    /// Lane width [m] (default 3.5).
    pub lane_width: f64,
    /// Lanes per direction (default 3).
    pub lane_num: usize,
    /// Length of the first block [m] (default 50).
    pub exit_length: f64,
    /// If true, the lane width is drawn per scenario from U[3.0, 4.5) m.
    pub random_lane_width: bool,
    /// If true, the lane count is drawn per scenario from {2, 3}.
    pub random_lane_num: bool,
    /// Draw as MetaDrive 0.4.3 does, from numpy's `RandomState` seeded by `get_np_random`, so
    /// that a seed gives MetaDrive's scenario (the map, and through [`crate::world::World`] the
    /// ego spawn and the traffic); false: the clone's own ChaCha8 draws (the same
    /// distributions). The env turns it on by default (`crest_seed_exact`); this crate's
    /// default stays false, which its statistical tests and snapshots are written against.
    pub seed_exact: bool,
}

impl Default for MapConfig {
    /// MetaDriveEnv defaults: 3 random blocks, 3 lanes of 3.5 m, 50 m first block.
    fn default() -> Self {
        Self {
            map: MapSpec::Blocks(3),
            lane_width: 3.5,
            lane_num: 3,
            exit_length: 50.0,
            random_lane_width: false,
            random_lane_num: false,
            seed_exact: false,
        }
    }
}

/// Why a map could not be generated.
#[derive(Debug, Clone, PartialEq)]
pub enum MapError {
    /// The block string has a character that is not a known block ID.
    UnknownBlock(char),
    /// The block string names a MetaDrive block the clone does not build (its ID and
    /// MetaDrive's class name): BIG never draws these (probability 0 in MetaDrive 0.4.3's
    /// distribution), only a block string asks for them.
    UnsupportedBlock(char, &'static str),
    /// Lane count outside 1..=5 or non-positive lane width / exit length.
    BadConfig(&'static str),
    /// BIG backtracked into the first block or ran out of steps.
    SearchFailed,
    /// No route from the spawn road to the destination.
    NoRoute,
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UnknownBlock(c) => write!(f, "unknown block id {c:?}"),
            Self::UnsupportedBlock(c, name) => write!(
                f,
                "block id {c:?} (MetaDrive's {name}) is not built by this clone; MetaDrive's BIG never draws it (probability 0), only a block string asks for it"
            ),
            Self::BadConfig(m) => write!(f, "bad map config: {m}"),
            Self::SearchFailed => f.write_str("block search failed"),
            Self::NoRoute => f.write_str("no route to the destination"),
        }
    }
}

impl std::error::Error for MapError {}

/// One block of a generated map.
#[derive(Debug, Clone, PartialEq)]
pub struct MapBlock {
    /// Block type.
    pub kind: BlockType,
    /// Parameters it was built with.
    pub params: BlockParams,
    /// Its sockets (exits where another block could attach).
    pub sockets: Vec<Socket>,
    /// Number of trials (parameter samples) the final version needed.
    pub trials: u32,
}

/// The navigation route from the spawn road to the destination.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// Nodes along the route (MetaDrive's checkpoints), spawn road start first.
    pub nodes: Vec<Node>,
    /// Roads along the route.
    pub roads: Vec<RoadId>,
    /// Sum of the lengths of lane 0 of every route road [m] (MetaDrive's route length).
    pub length: f64,
}

/// A generated map: road network, blocks, destination and route.
#[derive(Debug, Clone)]
pub struct Map {
    /// Scenario seed it was generated from.
    pub seed: u64,
    /// Lane width used [m].
    pub lane_width: f64,
    /// Lanes per direction used.
    pub lane_num: usize,
    /// All roads and lanes.
    pub network: RoadNetwork,
    /// Blocks, first block first.
    pub blocks: Vec<MapBlock>,
    /// Destination road: positive road of a socket of the last block.
    pub destination: RoadKey,
    /// Route from (">", ">>") to the destination.
    pub route: Route,
    /// Drawn as MetaDrive does ([`MapConfig::seed_exact`]); the world then also draws the
    /// ego's spawn lane as MetaDrive does.
    pub seed_exact: bool,
}

impl Map {
    /// Block-ID string, e.g. `"ICOr"`.
    pub fn block_string(&self) -> String {
        self.blocks.iter().map(|b| b.kind.id()).collect()
    }

    /// The ego spawn road (">", ">>") of the first block.
    pub fn spawn_road(&self) -> RoadId {
        self.network.road_id(RoadKey::new(Node::first(0), Node::first(1))).expect("first block road")
    }
}

/// One BIG stack entry: a block being searched for (built iff it is in the network).
struct Entry {
    kind: BlockType,
    socket: Socket,
    rng: BlockRng,
    trials: u32,
}

/// A block's own parameter stream.
enum BlockRng {
    /// The clone's: parameters drawn one by one.
    ChaCha(Box<ChaCha8Rng>),
    /// MetaDrive's `K = get_np_random(k)`: each construct draws `r = K.randint(0, 10^6)` and
    /// uses the first double of `get_np_random(r)` for all parameters.
    Numpy(Box<RandomState>),
}

/// The map's block-level stream (MetaDrive's `B`, the map manager's `get_np_random(seed)`).
enum MapRng {
    ChaCha(Box<ChaCha8Rng>),
    Numpy(Box<RandomState>),
}

/// MetaDrive's V2 block probabilities in its dict order (C, S, r, R, X, T, O).
const V2_P: [f64; 7] = [0.3, 0.1, 0.1, 0.1, 0.15, 0.15, 0.1];

#[derive(Clone, Copy, PartialEq, Eq)]
enum Step {
    Forward,
    DestructCurrent,
    SearchSibling,
    Back,
}

/// Generates the map of scenario `seed` for `cfg`.
pub fn generate(seed: u64, cfg: &MapConfig) -> Result<Map, MapError> {
    let mut rng = if cfg.seed_exact {
        MapRng::Numpy(Box::new(RandomState::metadrive(seed)))
    } else {
        MapRng::ChaCha(Box::new(ChaCha8Rng::seed_from_u64(seed)))
    };
    let (lane_width, lane_num) = match &mut rng {
        MapRng::ChaCha(r) => (
            if cfg.random_lane_width { r.random_range(3.0..4.5) } else { cfg.lane_width },
            if cfg.random_lane_num { r.random_range(2..=3) } else { cfg.lane_num },
        ),
        // PGMapManager.add_random_to_map: rand()·(4.5 − 3.0) + 3.0, then randint(2, 4), from
        // the map manager's own stream (seeded like BIG's, but a separate generator).
        MapRng::Numpy(_) => {
            let mut m = RandomState::metadrive(seed);
            (
                if cfg.random_lane_width { m.random_sample() * (4.5 - 3.0) + 3.0 } else { cfg.lane_width },
                if cfg.random_lane_num { m.randint(2, 4) as usize } else { cfg.lane_num },
            )
        }
    };
    if !(1..=5).contains(&lane_num) {
        return Err(MapError::BadConfig("lane_num must be in 1..=5"));
    }
    let valid = lane_width.is_finite() && lane_width > 0.0 && cfg.exit_length > block::ENTRANCE_LENGTH;
    if !valid {
        return Err(MapError::BadConfig("lane_width must be > 0 and exit_length > 10 m"));
    }
    let (target, sequence) = match &cfg.map {
        MapSpec::Blocks(n) => (*n, None),
        MapSpec::Sequence(s) => {
            let seq: Vec<BlockType> = s.chars().map(BlockType::parse_id).collect::<Result<_, _>>()?;
            (seq.len(), Some(seq))
        }
    };

    // `built[0]` is the first block; `stack[i]` is built iff `built.len() > i + 1`.
    let mut built: Vec<BuiltBlock> = vec![block::build_first(lane_width, lane_num, cfg.exit_length)];
    let mut stack: Vec<Entry> = Vec::new();
    let mut step = Step::Forward;
    // One trial: sample fresh parameters and build; keep the block only if it fits.
    let construct = |e: &mut Entry, built: &mut Vec<BuiltBlock>| -> bool {
        e.trials += 1;
        let params = match &mut e.rng {
            BlockRng::ChaCha(r) => BlockParams::sample(e.kind, cfg.exit_length, r),
            BlockRng::Numpy(k) => {
                let r = k.randint(0, 1_000_000) as u64;
                BlockParams::from_metadrive_draw(e.kind, cfg.exit_length, RandomState::metadrive(r).random_sample())
            }
        };
        let (b, ok) = block::build(built.len() as u16, e.kind, params, e.socket, built, cfg.seed_exact);
        if ok {
            built.push(b);
        }
        ok
    };
    let mut steps = 0;
    while !(stack.len() == target && step == Step::Forward) {
        steps += 1;
        if steps > MAX_STEPS {
            return Err(MapError::SearchFailed);
        }
        match step {
            Step::Forward => {
                let last = built.last().expect("first block");
                let n_sockets = last.sockets.len();
                // MetaDrive's order: block type (int maps only), socket, block seed.
                let (kind, socket, block_rng) = match &mut rng {
                    MapRng::ChaCha(r) => {
                        let kind = sequence.as_ref().map_or_else(|| BlockType::sample_v2(r), |s| s[stack.len()]);
                        let socket = last.sockets[r.random_range(0..n_sockets)];
                        (kind, socket, BlockRng::ChaCha(Box::new(ChaCha8Rng::seed_from_u64(r.random()))))
                    }
                    MapRng::Numpy(b) => {
                        let kind = sequence.as_ref().map_or_else(|| BlockType::V2_DISTRIBUTION[b.choice_p(&V2_P)].0, |s| s[stack.len()]);
                        let socket = last.sockets[b.choice(n_sockets)];
                        let mut k = RandomState::metadrive(b.randint(0, 10_000) as u64);
                        // The block constructor samples once; construct_block samples again.
                        k.randint(0, 1_000_000);
                        (kind, socket, BlockRng::Numpy(Box::new(k)))
                    }
                };
                let mut e = Entry { kind, socket, rng: block_rng, trials: 0 };
                let ok = construct(&mut e, &mut built);
                stack.push(e);
                step = if ok { Step::Forward } else { Step::DestructCurrent };
            }
            Step::DestructCurrent => {
                // A failed trial was never added to the network.
                let top = stack.last().expect("entry");
                step = if top.trials < MAX_TRIAL { Step::SearchSibling } else { Step::Back };
            }
            Step::SearchSibling => {
                let top = stack.last_mut().expect("entry");
                step = if top.trials >= MAX_TRIAL {
                    Step::Back
                } else if construct(top, &mut built) {
                    Step::Forward
                } else {
                    Step::DestructCurrent
                };
            }
            Step::Back => {
                stack.pop();
                if stack.is_empty() {
                    // MetaDrive raises here: the first block cannot be rebuilt.
                    return Err(MapError::SearchFailed);
                }
                built.pop();
                step = Step::SearchSibling;
            }
        }
    }
    assemble(seed, lane_width, lane_num, built, &stack, cfg.seed_exact)
}

/// Builds the [`Map`] value: network, blocks, destination and route.
fn assemble(
    seed: u64,
    lane_width: f64,
    lane_num: usize,
    built: Vec<BuiltBlock>,
    stack: &[Entry],
    seed_exact: bool,
) -> Result<Map, MapError> {
    let network = RoadNetwork::from_roads(built.iter().flat_map(|b| b.roads.iter().map(move |r| (r.key, b.index, r.lanes.as_slice()))));
    let blocks: Vec<MapBlock> = built
        .iter()
        .enumerate()
        .map(|(i, b)| MapBlock {
            kind: b.kind,
            params: b.params,
            sockets: b.sockets.clone(),
            trials: if i == 0 { 1 } else { stack[i - 1].trials },
        })
        .collect();
    // Destination: a socket of the last block, drawn from a stream of its own (MetaDrive's
    // navigation: `get_np_random(seed).choice(last block's sockets)`).
    let start = Node::first(0);
    let last = blocks.last().expect("first block");
    let destination = if seed_exact {
        last.sockets[RandomState::metadrive(seed).choice(last.sockets.len())].positive
    } else {
        let mut nav_rng = ChaCha8Rng::seed_from_u64(seed);
        nav_rng.set_stream(1);
        let candidates: Vec<Socket> = last.sockets.iter().copied().filter(|s| !s.has_node(start)).collect();
        let pool = if candidates.is_empty() { last.sockets.clone() } else { candidates };
        pool[nav_rng.random_range(0..pool.len())].positive
    };
    let nodes = network.shortest_path(start, destination.to).ok_or(MapError::NoRoute)?;
    let roads = network.path_roads(&nodes);
    let length = roads.iter().map(|&r| network.road_lanes(r)[0].length).sum();
    Ok(Map { seed, lane_width, lane_num, network, blocks, destination, route: Route { nodes, roads, length }, seed_exact })
}
