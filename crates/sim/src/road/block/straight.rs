//! `S`: one straight two-way road continuing the socket.
//!
//! ```text
//!   socket ====> [ (P, 0_0) straight, length U[40, 80] m ] ====> socket 0
//! ```

use super::{BlockCtx, Lines, Socket};
use crate::road::lane::LineType;
use crate::road::network::RoadKey;

/// Builds a straight of `length` [m]; returns `true` if it does not cross the network.
pub(crate) fn build(ctx: &mut BlockCtx, socket: Socket, length: f64) -> bool {
    let lanes = ctx.lanes(socket.positive);
    let basic = lanes[lanes.len() - 1];
    let lane = ctx.extend(&basic, length).with_lines(LineType::BrokenWhite, LineType::Side);
    let key = RoadKey::new(socket.positive.to, ctx.node(0, 0));
    let mut ok = ctx.road_from(lane, lanes.len(), key, true, Lines::ROAD, true);
    ok &= ctx.adverse(key);
    ctx.sockets.push(Socket::from_positive(key));
    ok
}
