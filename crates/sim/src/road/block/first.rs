//! `I`: the first block. Two straight two-way roads along +x from the origin:
//!
//! ```text
//!   ->>> <========== ->> <== ->          negative roads
//!    >   ==> >>  ==========> >>>         (">", ">>") 10 m, (">>", ">>>") exit_length - 10 m
//!    ^ (0, 0): rightmost lane centre; lane i is centred at y = (n-1-i) * w
//! ```

use super::{BlockCtx, BlockParams, BlockType, BuiltBlock, Lines, Socket};
use crate::geom::Vec2;
use crate::road::lane::{Lane, LineType};
use crate::road::network::{Node, RoadKey};

/// Length of the spawn road (">", ">>") [m] (`FirstPGBlock.ENTRANCE_LENGTH`).
pub const ENTRANCE_LENGTH: f64 = 10.0;

/// Builds the first block with `lane_num` lanes of `lane_width` [m] and total length
/// `exit_length` [m].
pub(crate) fn build(lane_width: f64, lane_num: usize, exit_length: f64) -> BuiltBlock {
    let mut ctx = BlockCtx::new(0, BlockType::First, &[]);
    let basic =
        Lane::straight(Vec2::new(0.0, 0.0), Vec2::new(ENTRANCE_LENGTH, 0.0), lane_width).with_lines(LineType::BrokenWhite, LineType::Side);
    let spawn = RoadKey::new(Node::first(0), Node::first(1));
    ctx.road_from(basic, lane_num, spawn, true, Lines::ROAD, false);
    ctx.adverse(spawn);
    let next = basic.extend_straight(exit_length - ENTRANCE_LENGTH);
    let exit = RoadKey::new(Node::first(1), Node::first(2));
    ctx.road_from(next, lane_num, exit, true, Lines::ROAD, false);
    ctx.adverse(exit);
    ctx.sockets.push(Socket::from_positive(exit));
    ctx.finish(BlockType::First, BlockParams::First { length: exit_length })
}
