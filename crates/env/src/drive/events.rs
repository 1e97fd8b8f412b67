//! The geometric tests behind MetaDrive's out-of-road events
//! (docs/metadrive-task.md#events-and-termination): which painted lines and sidewalks the ego's
//! footprint touches.
//!
//! The implementation lives in `crest_sim::road::contacts` and is shared with
//! `crest_sim::world::World` (one exact test for both): every line band ends with its lane
//! (`s ∈ [0, L]`), straight lanes by the separating-axis theorem, arcs by clipping the
//! footprint to the arc's sector. This module re-exports it under the env's names.

use crest_sim::geom::Vec2;
use crest_sim::road::RoadNetwork;

pub use crest_sim::road::contacts::{
    LINE_HALF_WIDTH, LineContacts as Contacts, SIDEWALK_GAP, SIDEWALK_WIDTH, lane_line_contacts as lane_contacts, line_contacts as contacts,
};

/// Whether the ego centre `p` [m] is on any lane surface (MetaDrive `on_lane`).
pub fn on_lane(net: &RoadNetwork, p: Vec2) -> bool {
    net.on_road(p)
}
