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

use super::{BlockCtx, Lines, Socket, bend_straight};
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

/// Adds the one-lane ramp road `key` made of `lane` and tests it (factor 0.95).
fn ramp_road(ctx: &mut BlockCtx, key: RoadKey, lane: Lane) -> bool {
    let ok = !ctx.crosses(&lane, 0.95);
    ctx.add_road(key, vec![lane]);
    ok
}

/// Builds an on-ramp with acceleration lane `length` [m] and taper `extension` [m].
pub(crate) fn build_in(ctx: &mut BlockCtx, socket: Socket, length: f64, extension: f64, metadrive_tapers: bool) -> bool {
    let lanes = ctx.lanes(socket.positive);
    let n = lanes.len();
    let w = lanes[0].width_at(0.0);
    let (sin, cos) = ANGLE_DEG.to_radians().sin_cos();
    let longitude_len = sin * RADIUS * 2.0 + cos * CONNECT_PART_LEN + RAMP_LEN;
    let one = n == 1;
    let mut ok = true;

    // Part 0: main road (extend, acceleration, socket).
    let extend_lane = lanes[n - 1].extend_straight(longitude_len + IN_EXTRA_PART);
    let extend = RoadKey::new(socket.positive.to, ctx.node(0, 0));
    ok &= ctx.road_from(extend_lane, n, extend, true, MAIN, true);
    let left = if one { LineType::SolidYellow } else { LineType::BrokenWhite };
    set_right_lines(ctx, extend, left, LineType::SolidWhite);
    ok &= ctx.adverse(extend);
    let neg_left = if one { LineType::None } else { LineType::BrokenWhite };
    set_right_lines(ctx, extend.neg(), neg_left, LineType::Side);

    let acc_side = extend_lane.extend_straight(length + extension);
    let acc = RoadKey::new(extend.to, ctx.node(0, 1));
    ok &= ctx.road_from(acc_side, n, acc, true, MAIN, true);
    ok &= ctx.adverse(acc);
    set_right_lines(ctx, acc, left, LineType::BrokenWhite);

    let socket_lane = acc_side.extend_straight(IN_SOCKET_LEN);
    let out = RoadKey::new(acc.to, ctx.node(0, 2));
    ok &= ctx.road_from(socket_lane, n, out, true, MAIN, true);
    ok &= ctx.adverse(out);
    ctx.sockets.push(Socket::from_positive(out));

    // Part 1: the ramp, joining one lane right of the main road's rightmost lane.
    let lateral = (1.0 - cos) * RADIUS * 2.0 + sin * CONNECT_PART_LEN + w;
    let start = extend_lane.position(IN_EXTRA_PART, lateral);
    let end = extend_lane.position(IN_EXTRA_PART + RAMP_LEN, lateral);
    let straight = ramp_lane(Lane::straight(start, end, w));
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, 0), ctx.node(1, 1)), straight);
    let (bend1, connect) = bend_straight(&straight, CONNECT_PART_LEN, RADIUS, ANGLE_DEG.to_radians(), false);
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, 1), ctx.node(1, 2)), ramp_lane(bend1));
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, 2), ctx.node(1, 3)), ramp_lane(connect));
    let (bend2, acc_lane) = bend_straight(&connect, length, RADIUS, ANGLE_DEG.to_radians(), true);
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, 3), extend.to), ramp_lane(bend2));
    let acc_lane = ramp_lane(acc_lane).with_lines(LineType::None, LineType::SolidWhite);
    ok &= ramp_road(ctx, RoadKey::new(extend.to, ctx.node(1, 4)), acc_lane);
    // Taper merging into the rightmost main lane (not tested, as in MetaDrive; with
    // `metadrive_tapers` along world +x from the acceleration lane's end, as MetaDrive's).
    let taper_end =
        if metadrive_tapers { acc_lane.end() + Vec2::new(extension, 0.0) } else { acc_lane.position(acc_lane.length + extension, -w) };
    let taper =
        Lane::straight(acc_lane.end(), taper_end, w).with_profile(WidthProfile::Shrink).with_lines(LineType::None, LineType::SolidWhite);
    ctx.add_road(RoadKey::new(ctx.node(1, 4), acc.to), vec![taper]);
    ok
}

/// Builds an off-ramp with deceleration lane `length` [m] and taper `extension` [m].
pub(crate) fn build_out(ctx: &mut BlockCtx, socket: Socket, length: f64, extension: f64, metadrive_tapers: bool) -> bool {
    let lanes = ctx.lanes(socket.positive);
    let n = lanes.len();
    let w = lanes[0].width_at(0.0);
    let (sin, cos) = ANGLE_DEG.to_radians().sin_cos();
    let longitude_len = sin * RADIUS * 2.0 + cos * CONNECT_PART_LEN + RAMP_LEN + OUT_EXTRA_LEN;
    let one = n == 1;
    let mut ok = true;

    // Part 0: main road (deceleration part, then the socket road).
    let dec_lane = lanes[n - 1].extend_straight(length + extension);
    let dec = RoadKey::new(socket.positive.to, ctx.node(0, 0));
    ok &= ctx.road_from(dec_lane, n, dec, true, MAIN, true);
    ok &= ctx.adverse(dec);
    let left = if one { LineType::SolidYellow } else { LineType::BrokenWhite };
    set_right_lines(ctx, dec, left, LineType::BrokenWhite);
    let dec_right = dec_lane;

    let extend_lane = dec_right.extend_straight(longitude_len);
    let extend = RoadKey::new(dec.to, ctx.node(0, 1));
    ok &= ctx.road_from(extend_lane, n, extend, true, MAIN, true);
    ok &= ctx.adverse(extend);
    let neg_left = if one { LineType::None } else { LineType::BrokenWhite };
    set_right_lines(ctx, extend.neg(), neg_left, LineType::Side);
    ctx.sockets.push(Socket::from_positive(extend));

    // Part 1: taper, deceleration lane, then the ramp leaving to the right. MetaDrive's taper
    // (`create_extension`) runs from one lane right of the main road's start along world +x,
    // whatever the road's heading, and the deceleration lane starts where it ends; with
    // `metadrive_tapers` so does this one, else it follows the road.
    let taper = if metadrive_tapers {
        let start = dec_right.position(0.0, w);
        Lane::straight(start, start + Vec2::new(extension, 0.0), w)
    } else {
        Lane::straight(dec_right.start(), dec_right.position(extension, w), w)
    }
    .with_profile(WidthProfile::Extend)
    .with_lines(LineType::None, LineType::SolidWhite);
    ctx.add_road(RoadKey::new(dec.from, ctx.node(1, 0)), vec![taper]);
    let deacc = Lane::straight(taper.end(), dec_right.position(dec_right.length, w), w).with_lines(LineType::None, LineType::SolidWhite);
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, 0), dec.to), deacc);
    let (bend1, connect) = bend_straight(&deacc, CONNECT_PART_LEN, RADIUS, ANGLE_DEG.to_radians(), true);
    ok &= ramp_road(ctx, RoadKey::new(dec.to, ctx.node(1, 1)), ramp_lane(bend1));
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, 1), ctx.node(1, 2)), ramp_lane(connect));
    let (bend2, straight) = bend_straight(&connect, RAMP_LEN, RADIUS, ANGLE_DEG.to_radians(), false);
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, 2), ctx.node(1, 3)), ramp_lane(bend2));
    ok &= ramp_road(ctx, RoadKey::new(ctx.node(1, 3), ctx.node(1, 4)), ramp_lane(straight));
    ok
}
