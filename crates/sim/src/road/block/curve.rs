//! `C`: an arc tangent to the socket followed by a straight.
//!
//! ```text
//!        2 - - - - - - - - -      the arc's radius is that of the rightmost lane;
//!       / 3 - - - - - - - - -     lanes to its left have radius R -/+ k*w
//!      / /
//!     0 1   (socket)
//! ```

use super::{BlockCtx, Lines, Socket};
use crate::road::network::RoadKey;

/// Builds a curve: rightmost-lane radius `radius` [m], swept `angle` [rad], then a straight
/// of `length` [m]. Returns `true` if it does not cross the network.
pub(crate) fn build(ctx: &mut BlockCtx, socket: Socket, length: f64, radius: f64, angle: f64, clockwise: bool) -> bool {
    let lanes = ctx.lanes(socket.positive);
    let n = lanes.len();
    let (bend, straight) = ctx.bend(&lanes[n - 1], length, radius, angle, clockwise);
    let arc = RoadKey::new(socket.positive.to, ctx.node(0, 0));
    let mut ok = ctx.road_from(bend, n, arc, true, Lines::ROAD, true);
    ok &= ctx.adverse(arc);
    let tail = RoadKey::new(arc.to, ctx.node(0, 1));
    ok &= ctx.road_from(straight, n, tail, true, Lines::ROAD, true);
    ok &= ctx.adverse(tail);
    ctx.sockets.push(Socket::from_positive(tail));
    ok
}
