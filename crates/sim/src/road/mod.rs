//! Road geometry, road networks and procedural maps.
//!
//! * [`lane`]: straight / circular lanes and their local coordinates;
//! * [`network`]: the road graph (`(from, to)` roads of lanes), spatial queries, BFS routes;
//! * [`block`]: MetaDrive's PG blocks (I, S, C, r, R, X, T, O);
//! * [`contacts`]: exact footprint-vs-line / sidewalk contact tests (out of road,
//!   docs/metadrive-task.md#events-and-termination);
//! * [`map`]: the BIG generator, `generate(seed, &MapConfig) -> Map`, destination and route.

pub mod block;
pub mod contacts;
pub mod lane;
pub mod map;
pub mod network;

pub use block::{BlockParams, BlockType, Socket};
pub use contacts::{LineContacts, lane_line_contacts, line_contacts};
pub use lane::{Lane, LaneShape, LineType, WidthProfile};
pub use map::{Map, MapBlock, MapConfig, MapError, MapSpec, Route, generate};
pub use network::{LaneId, LaneIndex, Node, Road, RoadId, RoadKey, RoadNetwork};
