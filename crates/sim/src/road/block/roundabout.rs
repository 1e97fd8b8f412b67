//! `O`: a four-armed one-way roundabout with three exit sockets.
//!
//! Each quarter `i` (entered from the socket for i = 0, else from exit i-1's negative road):
//!
//! ```text
//!   entry --(CW arc r_exit, 60 deg)--> i_0 --(CCW arc R_big, 30 deg)--> i_1
//!   i_1 --(CW arc r_exit, 60 deg)--> i_2 --(straight 35 m)--> i_3      exit i (socket), i < 3
//!   i_1 --(CCW ring arc, 60 deg)--> (i+1)_0                           ring to the next quarter
//! ```
//!
//! with `R_big = (2n-1)*w + r_inner` and the ring arc radius
//! `((2n-1)*w/2 + r_exit) / cos(60 deg) - r_exit` (radii of the rightmost lane). Quarter 3 has no exit road: its exit arc ends at
//! the socket's negative road, i.e. it leads back where we came from.

use super::{BlockCtx, Lines, Socket, bend_straight_at};
use crate::road::lane::{Lane, LineType};
use crate::road::network::RoadKey;

/// Length of each exit road [m].
pub const EXIT_PART_LENGTH: f64 = 35.0;
/// Entry / exit arc angle [deg].
pub const ANGLE_DEG: f64 = 60.0;

/// Sets lines NONE on all lanes except the rightmost's road edge (entry/exit arcs).
fn junction_lines(lanes: &mut [Lane]) {
    let last = lanes.len() - 1;
    for (k, l) in lanes.iter_mut().enumerate() {
        l.lines = [LineType::None, if k == last { LineType::Side } else { LineType::None }];
    }
}

/// Builds a roundabout with entry/exit radius `exit_radius` [m] and inner radius
/// `inner_radius` [m]. Returns `true` if it does not cross the network.
pub(crate) fn build(ctx: &mut BlockCtx, socket: Socket, exit_radius: f64, inner_radius: f64) -> bool {
    let angle = ANGLE_DEG.to_radians();
    let mut attach = socket.positive;
    let mut lanes = ctx.lanes(attach);
    let n = lanes.len();
    let w = lanes[0].width_at(0.0);
    let radius_big = (2 * n - 1) as f64 * w + inner_radius;
    let beneath = (2 * n - 1) as f64 * w / 2.0 + exit_radius;
    let radius_ring = beneath / angle.cos() - exit_radius;
    let mut ok = true;
    for part in 0..4u8 {
        // Entry arc.
        let (bend0, straight0) = ctx.bend(&lanes[n - 1], 10.0, exit_radius, angle, true);
        let k0 = RoadKey::new(attach.to, ctx.node(part, 0));
        ok &= ctx.road_from(bend0, n, k0, true, Lines::ROAD, true);
        junction_lines(ctx.lanes_mut(k0));
        // MetaDrive continues each piece from a 5 m "tool lane" ending where the last straight
        // starts; `ctx.metadrive` follows it to the bit, the clone's own maps from the arc's end.
        let tool = |l: &Lane, back: f64| Lane::straight_metadrive(l.position(-back, 0.0), l.position(0.0, 0.0), w);
        // Big arc on the ring.
        let (bend1, ring_next) = if ctx.metadrive {
            let (b, next) = ctx.bend(&tool(&straight0, 5.0), 10.0, radius_big, (2.0 * ANGLE_DEG - 90.0).to_radians(), false);
            (b, Some(next))
        } else {
            (Lane::arc_from(bend0.end(), bend0.end_heading(), radius_big, 2.0 * angle - std::f64::consts::FRAC_PI_2, false, w), None)
        };
        let k1 = RoadKey::new(k0.to, ctx.node(part, 1));
        ok &= ctx.road_from(bend1, n, k1, true, Lines::ROAD, true);
        // Exit arc and exit road.
        let (bend2, exit_lane) = match ring_next {
            Some(next) => ctx.bend(&tool(&next, 5.0), EXIT_PART_LENGTH, exit_radius, angle, true),
            None => bend_straight_at(bend1.end(), bend1.end_heading(), w, EXIT_PART_LENGTH, exit_radius, angle, true),
        };
        let end2 = if part < 3 { ctx.node(part, 2) } else { socket.negative.from };
        let k2 = RoadKey::new(k1.to, end2);
        ok &= ctx.road_from(bend2, n, k2, true, Lines::ROAD, true);
        junction_lines(ctx.lanes_mut(k2));
        let exit = RoadKey::new(end2, ctx.node(part, 3));
        if part < 3 {
            ok &= ctx.road_from(exit_lane, n, exit, true, Lines::ROAD, true);
            ctx.sockets.push(Socket::from_positive(exit));
        }
        // Ring arc to the next quarter (not checked, as in MetaDrive).
        let bend3 = match ring_next {
            Some(next) => ctx.bend(&tool(&next, 6.0), 5.0, radius_ring, (180.0 - 2.0 * ANGLE_DEG).to_radians(), false).0,
            None => Lane::arc_from(bend1.end(), bend1.end_heading(), radius_ring, std::f64::consts::PI - 2.0 * angle, false, w),
        };
        let k3 = RoadKey::new(k1.to, ctx.node((part + 1) % 4, 0));
        ctx.road_from(bend3, n, k3, true, Lines::ROAD, false);
        for (k, l) in ctx.lanes_mut(k3).iter_mut().enumerate() {
            l.lines = if k == 0 {
                [LineType::SolidYellow, if n > 1 { LineType::BrokenWhite } else { LineType::None }]
            } else {
                [LineType::BrokenWhite, LineType::BrokenWhite]
            };
        }
        if part < 3 {
            ok &= ctx.adverse(exit);
            attach = exit.neg();
            lanes = ctx.lanes(attach);
        }
    }
    ok
}
