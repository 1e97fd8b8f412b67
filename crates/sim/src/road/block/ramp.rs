//! `r` (on-ramp) and `R` (off-ramp) on a straight main road.
//!
//! ```text
//!          InRamp (r)                                 OutRamp (R)
//!  ======== 0_0 ======== 0_1 == 0_2 (socket)   ===== 0_0 ======== 0_1 (socket)
//!          /acc lane, then a taper                \ taper, decel lane
//!   ------/  (ramp: straight 15 m, arcs of         \------ ramp: arcs of 40 m / 10 deg,
//!            40 m / 10 deg, 20 m connector)                20 m connector, straight 15 m
//! ```
//!
//! Main roads are two-way with `n` lanes; ramp pieces are one-lane roads of part 1.
//! Assumption (MetaDrive's `create_extension` was not read): taper lanes have lines
//! `[None, SolidWhite]`.
//!
//! With [`BlockCtx::metadrive`] (seed-exact maps) the ramps have MetaDrive's topology: the acceleration /
//! deceleration lane is lane `n` of the main road beside it (the adverse road keeps `n`
//! lanes), the taper is a decoration road ([`crate::road::Node::decoration`]) running along
//! world +x as `create_extension` builds it, and the ramp's nodes are numbered as MetaDrive's.
//! Without it the side lane and the taper are one-lane roads of their own (part 1, nodes
//! `1_0` / `1_4`) and the taper follows the road: the clone's original maps, kept so that
//! its default maps stay as they were.

use super::{BlockCtx, Lines, Socket};
use crate::geom::Vec2;
use crate::road::lane::{Lane, LineType, WidthProfile};
use crate::road::network::RoadKey;

/// Ramp arc radius [m].
pub const RADIUS: f64 = 40.0;
/// Ramp arc angle [deg].
pub const ANGLE_DEG: f64 = 10.0;
/// Straight connector between the two ramp arcs [m].
pub const CONNECT_PART_LEN: f64 = 20.0;
/// Straight end piece of the ramp [m].
pub const RAMP_LEN: f64 = 15.0;
/// Extra main-road length before the on-ramp [m].
pub const IN_EXTRA_PART: f64 = 10.0;
/// Length of the on-ramp block's socket road [m].
pub const IN_SOCKET_LEN: f64 = 20.0;
/// Extra main-road length of the off-ramp [m].
pub const OUT_EXTRA_LEN: f64 = 15.0;
/// Speed limit of ramp lanes [km/h] (MetaDrive: 12 m/s).
pub const SPEED_LIMIT_KMH: f64 = 43.2;

/// Lines of the main road beside a ramp: solid white edge instead of a sidewalk.
const MAIN: Lines = Lines { center: LineType::SolidYellow, inner: LineType::BrokenWhite, side: LineType::SolidWhite };
/// Lines of ramp lanes.
const RAMP_LINES: [LineType; 2] = [LineType::SolidWhite, LineType::SolidWhite];

fn ramp_lane(l: Lane) -> Lane {
    l.with_lines(RAMP_LINES[0], RAMP_LINES[1]).with_speed_limit(SPEED_LIMIT_KMH)
}

/// Sets the lines of the rightmost lane of road `key`.
fn set_right_lines(ctx: &mut BlockCtx, key: RoadKey, left: LineType, right: LineType) {
    let lanes = ctx.lanes_mut(key);
    let last = lanes.len() - 1;
    lanes[last].lines = [left, right];
}

/// A straight ramp lane from `start` to `end`, built as MetaDrive builds it when `ctx` does.
fn straight(ctx: &BlockCtx, start: Vec2, end: Vec2, width: f64) -> Lane {
    if ctx.metadrive { Lane::straight_metadrive(start, end, width) } else { Lane::straight(start, end, width) }
}

/// The ramp's arc-then-straight pieces ([`BlockCtx::bend`]).
fn bend(ctx: &BlockCtx, prev: &Lane, following: f64, clockwise: bool) -> (Lane, Lane) {
    ctx.bend(prev, following, RADIUS, ANGLE_DEG.to_radians(), clockwise)
}

/// Adds the one-lane ramp road `key` made of `lane` and tests it (factor 0.95).
fn ramp_road(ctx: &mut BlockCtx, key: RoadKey, lane: Lane) -> bool {
    let ok = !ctx.crosses(&lane, 0.95);
    ctx.add_road(key, vec![lane]);
    ok
}

/// Builds an on-ramp with acceleration lane `length` [m] and taper `extension` [m].
pub(crate) fn build_in(ctx: &mut BlockCtx, socket: Socket, length: f64, extension: f64) -> bool {
    let lanes = ctx.lanes(socket.positive);
    let n = lanes.len();
    let w = lanes[0].width_at(0.0);
    let (sin, cos) = ANGLE_DEG.to_radians().sin_cos();
    let longitude_len = sin * RADIUS * 2.0 + cos * CONNECT_PART_LEN + RAMP_LEN;
    let one = n == 1;
    let mut ok = true;

    // Part 0: main road (extend, acceleration, socket).
    let extend_lane = ctx.extend(&lanes[n - 1], longitude_len + IN_EXTRA_PART);
    let extend = RoadKey::new(socket.positive.to, ctx.node(0, 0));
    ok &= ctx.road_from(extend_lane, n, extend, true, MAIN, true);
    let left = if one { LineType::SolidYellow } else { LineType::BrokenWhite };
    set_right_lines(ctx, extend, left, LineType::SolidWhite);
    ok &= ctx.adverse(extend);
    let neg_left = if one { LineType::None } else { LineType::BrokenWhite };
    set_right_lines(ctx, extend.neg(), neg_left, LineType::Side);

    let acc_side = ctx.extend(&extend_lane, length + extension);
    let acc = RoadKey::new(extend.to, ctx.node(0, 1));
    ok &= ctx.road_from(acc_side, n, acc, true, MAIN, true);
    ok &= ctx.adverse(acc);
    set_right_lines(ctx, acc, left, LineType::BrokenWhite);

    let socket_lane = ctx.extend(&acc_side, IN_SOCKET_LEN);
    let out = RoadKey::new(acc.to, ctx.node(0, 2));
    ok &= ctx.road_from(socket_lane, n, out, true, MAIN, true);
    ok &= ctx.adverse(out);
    ctx.sockets.push(Socket::from_positive(out));

    // Part 1: the ramp, joining one lane right of the main road's rightmost lane.
    let lateral = (1.0 - cos) * RADIUS * 2.0 + sin * CONNECT_PART_LEN + w;
    let start = extend_lane.position(IN_EXTRA_PART, lateral);
    let end = extend_lane.position(IN_EXTRA_PART + RAMP_LEN, lateral);
    let straight = ramp_lane(straight(ctx, start, end, w));
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, 0), ctx.node(1, 1)), straight);
    let (bend1, connect) = bend(ctx, &straight, CONNECT_PART_LEN, false);
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, 1), ctx.node(1, 2)), ramp_lane(bend1));
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, 2), ctx.node(1, 3)), ramp_lane(connect));
    let (bend2, acc_lane) = bend(ctx, &connect, length, true);
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, 3), extend.to), ramp_lane(bend2));
    // Taper merging into the rightmost main lane (not tested, as in MetaDrive).
    let taper_end =
        if ctx.metadrive { acc_lane.end() + Vec2::new(extension, 0.0) } else { acc_lane.position(acc_lane.length + extension, -w) };
    let acc_lane = ramp_lane(acc_lane);
    let taper =
        Lane::straight(acc_lane.end(), taper_end, w).with_profile(WidthProfile::Shrink).with_lines(LineType::None, LineType::SolidWhite);
    if ctx.metadrive {
        let acc_lane = acc_lane.with_lines(LineType::BrokenWhite, LineType::SolidWhite);
        ok &= !ctx.crosses(&acc_lane, 0.95);
        ctx.push_lane(acc, acc_lane);
        ctx.add_road(ctx.decoration(), vec![taper]);
    } else {
        ok &= ramp_road(ctx, RoadKey::new(extend.to, ctx.node(1, 4)), acc_lane.with_lines(LineType::None, LineType::SolidWhite));
        ctx.add_road(RoadKey::new(ctx.node(1, 4), acc.to), vec![taper]);
    }
    ok
}

/// Builds an off-ramp with deceleration lane `length` [m] and taper `extension` [m].
pub(crate) fn build_out(ctx: &mut BlockCtx, socket: Socket, length: f64, extension: f64) -> bool {
    let lanes = ctx.lanes(socket.positive);
    let n = lanes.len();
    let w = lanes[0].width_at(0.0);
    let (sin, cos) = ANGLE_DEG.to_radians().sin_cos();
    let longitude_len = sin * RADIUS * 2.0 + cos * CONNECT_PART_LEN + RAMP_LEN + OUT_EXTRA_LEN;
    let one = n == 1;
    let mut ok = true;

    // Part 0: main road (deceleration part, then the socket road).
    let dec_lane = ctx.extend(&lanes[n - 1], length + extension);
    let dec = RoadKey::new(socket.positive.to, ctx.node(0, 0));
    ok &= ctx.road_from(dec_lane, n, dec, true, MAIN, true);
    ok &= ctx.adverse(dec);
    let left = if one { LineType::SolidYellow } else { LineType::BrokenWhite };
    set_right_lines(ctx, dec, left, LineType::BrokenWhite);
    let dec_right = dec_lane;

    let extend_lane = ctx.extend(&dec_right, longitude_len);
    let extend = RoadKey::new(dec.to, ctx.node(0, 1));
    ok &= ctx.road_from(extend_lane, n, extend, true, MAIN, true);
    ok &= ctx.adverse(extend);
    let neg_left = if one { LineType::None } else { LineType::BrokenWhite };
    set_right_lines(ctx, extend.neg(), neg_left, LineType::Side);
    ctx.sockets.push(Socket::from_positive(extend));

    // Part 1: taper, deceleration lane, then the ramp leaving to the right. MetaDrive's taper
    // (`create_extension`) runs from one lane right of the main road's start along world +x,
    // whatever the road's heading, and the deceleration lane starts where it ends; so does
    // this one when building as MetaDrive, else it follows the road.
    let (taper_start, taper_end) = if ctx.metadrive {
        let start = dec_right.position(0.0, w);
        (start, start + Vec2::new(extension, 0.0))
    } else {
        (dec_right.start(), dec_right.position(extension, w))
    };
    let taper =
        Lane::straight(taper_start, taper_end, w).with_profile(WidthProfile::Extend).with_lines(LineType::None, LineType::SolidWhite);
    let deacc_start = if ctx.metadrive { taper_end } else { taper.end() };
    let deacc = straight(ctx, deacc_start, dec_right.position(dec_right.length, w), w);
    // The ramp's nodes after the deceleration lane: MetaDrive's `1_0 ..`, or `1_1 ..` after
    // the clone's own taper and deceleration roads.
    let first = if ctx.metadrive {
        ok &= !ctx.crosses(&deacc, 0.95);
        ctx.add_road(ctx.decoration(), vec![taper]);
        ctx.push_lane(dec, deacc.with_lines(LineType::BrokenWhite, LineType::SolidWhite));
        0
    } else {
        ctx.add_road(RoadKey::new(dec.from, ctx.node(1, 0)), vec![taper]);
        ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, 0), dec.to), deacc.with_lines(LineType::None, LineType::SolidWhite));
        1
    };
    let (bend1, connect) = bend(ctx, &deacc, CONNECT_PART_LEN, true);
    ok &= ramp_road(ctx, RoadKey::new(dec.to, ctx.node(1, first)), ramp_lane(bend1));
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, first), ctx.node(1, first + 1)), ramp_lane(connect));
    let (bend2, last) = bend(ctx, &connect, RAMP_LEN, false);
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, first + 1), ctx.node(1, first + 2)), ramp_lane(bend2));
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, first + 2), ctx.node(1, first + 3)), ramp_lane(last));
    ok
}
