//! 2-D range sensors of MetaDrive's `LidarStateObservation` (docs/metadrive-task.md#lidar,
//! #side-and-lane-line-detectors).
//!
//! * [`lidar`]: 240 rays (default) against oriented boxes (vehicles, objects), obs idx 19–258;
//! * [`road_lines`]: the static road geometry the detectors see (lane lines, sidewalks) and
//!   the generic ray caster over it;
//! * [`side_detector`]: rays against solid lines and sidewalks (replaces obs idx 0–1 when on);
//! * [`lane_line_detector`]: also broken lines (replaces obs idx 8 when on).
//!
//! All scans write hit distance / range into a caller-provided `&mut [f32]` (1.0 = no hit)
//! and do not allocate in steady state.

pub mod lane_line_detector;
pub mod lidar;
pub mod road_lines;
pub mod side_detector;

pub use lane_line_detector::LaneLineDetector;
pub use lidar::{Lidar, LidarConfig};
pub use road_lines::{DetectorConfig, DistanceDetector, LineKind, RoadLines};
pub use side_detector::SideDetector;

/// The start every scan shares: `out[..min(out.len(), rays)]` filled with 1.0 (no hit), or
/// `None` when there is nothing to cast (no rays, a range that is not positive and finite, a
/// non-finite pose) and the scan is done.
pub(crate) fn begin_scan(out: &mut [f32], rays: usize, range: f64, origin: crate::geom::Vec2, heading: f64) -> Option<&mut [f32]> {
    let n = rays.min(out.len());
    let out = &mut out[..n];
    out.fill(1.0);
    let castable = n > 0 && range > 0.0 && range.is_finite() && origin.x.is_finite() && origin.y.is_finite() && heading.is_finite();
    castable.then_some(out)
}

/// Unit ray directions relative to the sensor heading: ray `i` at `offset + i*2*pi/n` [rad],
/// counter-clockwise (MetaDrive `_get_lidar_range`), as `(cos, sin)` pairs.
pub(crate) fn ray_table(n: usize, offset: f64) -> Vec<(f64, f64)> {
    let step = if n > 0 { std::f64::consts::TAU / n as f64 } else { 0.0 };
    (0..n).map(|i| (offset + i as f64 * step).sin_cos()).map(|(s, c)| (c, s)).collect()
}

/// Calls `cast(i)` for every ray `i < n` of a ring of `total` rays, `step` [rad] apart with ray 0
/// at angle 0, whose direction lies within `half` [rad] of `bearing` [rad]: the rays that can hit
/// a circle of angular half-width `half` (the broad phase shared by the lidar and the detectors).
pub(crate) fn for_rays_in_cone(bearing: f64, half: f64, step: f64, total: i64, n: usize, cast: &mut impl FnMut(usize)) {
    let k0 = ((bearing - half) / step - 1e-9).ceil() as i64;
    let k1 = ((bearing + half) / step + 1e-9).floor() as i64;
    for k in k0..=k1 {
        let i = k.rem_euclid(total) as usize;
        if i < n {
            cast(i);
        }
    }
}
