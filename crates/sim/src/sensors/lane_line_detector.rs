//! MetaDrive's `LaneLineDetector` (docs/metadrive-task.md#side-and-lane-line-detectors, disabled by
//! default): like the side detector (ray 0 at heading + 90°, counter-clockwise) but also sees
//! broken lane lines. When enabled, its points replace obs idx 8.

use super::road_lines::{DetectorConfig, DistanceDetector, LineKind, RoadLines};
use crate::geom::Vec2;
use std::f64::consts::FRAC_PI_2;

/// Default range [m] (`vehicle_config["lane_line_detector"]["distance"]`).
pub const LANE_LINE_DETECTOR_DISTANCE: f64 = 20.0;

/// Rays against continuous lines, broken-line dashes and sidewalks.
#[derive(Debug, Clone)]
pub struct LaneLineDetector(DistanceDetector);

impl LaneLineDetector {
    /// `num_lasers` rays (0 = disabled, MetaDrive's default) of range `distance` [m];
    /// ray 0 points left (heading + 90°), the others follow counter-clockwise.
    pub fn new(num_lasers: usize, distance: f64) -> Self {
        let cfg = DetectorConfig { num_lasers, distance, start_phase_offset: FRAC_PI_2 };
        Self(DistanceDetector::new(cfg, &[LineKind::Continuous, LineKind::Broken, LineKind::Sidewalk]))
    }

    /// Number of rays = values written per scan.
    pub fn num_lasers(&self) -> usize {
        self.0.num_lasers()
    }

    /// Whether it is enabled (`num_lasers > 0` and `distance > 0`).
    pub fn available(&self) -> bool {
        self.0.available()
    }

    /// Scans from `origin` [m] at `heading` [rad]; writes hit distance / range (1.0 = no hit)
    /// into `out[..num_lasers]` (as many as fit).
    pub fn scan(&mut self, lines: &RoadLines, origin: Vec2, heading: f64, out: &mut [f32]) {
        self.0.scan(lines, origin, heading, out);
    }
}
