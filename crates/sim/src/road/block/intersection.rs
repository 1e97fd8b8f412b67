//! `X` (standard 4-way intersection) and `T` (X with one arm removed).
//!
//! ```text
//!                     arm 1 (straight, exit 1_0 -> 1_1)
//!                           ||
//!   arm 2 (left)  ==========++==========  arm 0 (right, exit 0_0 -> 0_1)
//!   exit 2_0 -> 2_1         ||
//!                           || arm 3: the socket we came from (entry P, exit -P)
//! ```
//!
//! For each of the 4 arms (entered in order 3, 0, 1, 2 by rotating the node list) the block
//! builds, from that arm's entry: a left turn (lane 0, CCW, radius 10 + n*w, 90 deg, lanes
//! of decreasing radius), straight lanes of `2*10 + (2n-1)*w` m, and a right turn (rightmost
//! lane, CW, radius 10, 90 deg); junction lines are NONE except the right turn's road edge.
//! Arms 0-2 get a 35 m two-way exit road which is a socket.

use super::{BlockCtx, Lines, Socket};
use crate::road::lane::{Lane, LineType};
use crate::road::network::{Node, RoadKey};
use std::f64::consts::FRAC_PI_2;

/// Turning radius of the rightmost lane [m] (constant in the standard intersection).
pub const RADIUS: f64 = 10.0;
/// Length of each exit road [m].
pub const EXIT_PART_LENGTH: f64 = 35.0;

/// Builds an X (`removed_arm` = None) or a T without arm `removed_arm` (0 right, 1 straight,
/// 2 left). Returns `true` if it does not cross the network.
pub(crate) fn build(ctx: &mut BlockCtx, socket: Socket, removed_arm: Option<usize>) -> bool {
    let mut attach = socket.positive;
    let mut attach_lanes = ctx.lanes(attach);
    let n = attach_lanes.len();
    let w = attach_lanes[0].width_at(0.0);
    let exits = [ctx.node(0, 0), ctx.node(1, 0), ctx.node(2, 0), socket.negative.from];
    let mut ok = true;
    for part in 0..4 {
        let target = |k: usize| exits[(part + k) % 4];
        let end = attach.to;
        // Left turn from lane 0.
        let left = &attach_lanes[0];
        let (bend, _) = ctx.bend(left, EXIT_PART_LENGTH, RADIUS + n as f64 * w, FRAC_PI_2, false);
        ctx.road_from(bend, n, RoadKey::new(end, target(2)), false, Lines::NONE, false);
        // Straight through.
        let len = 2.0 * RADIUS + (2 * n - 1) as f64 * w;
        let through: Vec<Lane> = attach_lanes.iter().map(|l| ctx.extend(l, len).with_lines(LineType::None, LineType::None)).collect();
        ctx.add_road(RoadKey::new(end, target(1)), through);
        // Right turn from the rightmost lane.
        let (bend, exit_lane) = ctx.bend(&attach_lanes[n - 1], EXIT_PART_LENGTH, RADIUS, FRAC_PI_2, true);
        ok &= !ctx.crosses(&bend, 1.0);
        let right_lines = Lines { center: LineType::None, inner: LineType::None, side: LineType::Side };
        ctx.road_from(bend, n, RoadKey::new(end, target(0)), true, right_lines, false);
        if part < 3 {
            let exit = RoadKey::new(ctx.node(part as u8, 0), ctx.node(part as u8, 1));
            ok &= ctx.road_from(exit_lane, n, exit, true, Lines::ROAD, true);
            ok &= ctx.adverse(exit);
            ctx.sockets.push(Socket::from_positive(exit));
            attach = exit.neg();
            attach_lanes = ctx.lanes(attach);
        }
    }
    if let Some(t) = removed_arm {
        remove_arm(ctx, socket, t);
    }
    ok
}

/// Node where traffic from arm `a` enters the junction, and node where traffic leaves via it.
fn arm_nodes(ctx: &BlockCtx, socket: Socket, a: usize) -> (Node, Node) {
    if a == 3 {
        (socket.positive.to, socket.negative.from)
    } else {
        let exit = ctx.node(a as u8, 0);
        (exit.neg(), exit)
    }
}

/// Turns the X into a T: drops every road into or out of arm `t`, its exit socket, and
/// repaints the two straight roads that now pass the missing arm (MetaDrive `_change_vis`).
fn remove_arm(ctx: &mut BlockCtx, socket: Socket, t: usize) {
    let (t_entry, t_exit) = arm_nodes(ctx, socket, t);
    for a in (0..4).filter(|&a| a != t) {
        let (entry, exit) = arm_nodes(ctx, socket, a);
        ctx.remove_road(RoadKey::new(t_entry, exit));
        ctx.remove_road(RoadKey::new(entry, t_exit));
    }
    let gone = ctx.sockets.remove(t);
    ctx.remove_road(gone.positive);
    ctx.remove_road(gone.negative);
    // The through road with the missing arm on its right gets a road edge there.
    let (before_entry, before_exit) = arm_nodes(ctx, socket, (t + 3) % 4);
    let (after_entry, after_exit) = arm_nodes(ctx, socket, (t + 1) % 4);
    for (i, key) in [RoadKey::new(before_entry, after_exit), RoadKey::new(after_entry, before_exit)].into_iter().enumerate() {
        let lanes = ctx.lanes_mut(key);
        let last = lanes.len() - 1;
        for (k, l) in lanes.iter_mut().enumerate() {
            let outside = if i == 0 { LineType::Side } else { LineType::None };
            let mut lines = [LineType::BrokenWhite, if k == last { outside } else { LineType::BrokenWhite }];
            if k == 0 {
                lines[0] = if i == 0 { LineType::BrokenYellow } else { LineType::None };
            }
            l.lines = lines;
        }
    }
}
