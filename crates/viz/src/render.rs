//! Top-down rendering of crest-sim maps and worlds.

use crate::canvas::{Canvas, MAX_SIDE, Px, Rgb, mix};
use crest_sim::geom::{Aabb, Obb, Vec2};
use crest_sim::road::network::{SIDEWALK_GAP, SIDEWALK_WIDTH};
use crest_sim::road::{Lane, LaneShape, LineType, Map, RoadId};
use crest_sim::world::World;

/// The colours of a picture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Theme {
    /// Off-road ground.
    pub background: Rgb,
    /// Lane surface (asphalt).
    pub road: Rgb,
    /// Sidewalks.
    pub sidewalk: Rgb,
    /// White lane lines and road edges.
    pub white: Rgb,
    /// Yellow centre lines.
    pub yellow: Rgb,
    /// Tint blended over route lanes.
    pub route: Rgb,
    /// Opacity of the route tint, in [0, 1].
    pub route_alpha: f64,
    /// Checkpoint markers (route nodes).
    pub checkpoint: Rgb,
    /// Destination marker.
    pub destination: Rgb,
    /// Ego body.
    pub ego: Rgb,
    /// Traffic car bodies.
    pub traffic: Rgb,
    /// Heading markers (front triangle) and marker rims.
    pub marker: Rgb,
    /// Vehicle outlines.
    pub outline: Rgb,
}

impl Theme {
    /// The default palette: light ground, dark asphalt, green route, red ego, blue traffic.
    pub const DEFAULT: Theme = Theme {
        background: [226, 230, 218],
        road: [84, 86, 92],
        sidewalk: [186, 180, 166],
        white: [240, 240, 240],
        yellow: [244, 196, 40],
        route: [60, 200, 110],
        route_alpha: 0.3,
        checkpoint: [250, 250, 250],
        destination: [20, 150, 70],
        ego: [228, 36, 36],
        traffic: [40, 120, 230],
        marker: [255, 255, 255],
        outline: [20, 20, 24],
    };

    /// Colour of a route lane's surface: `road` tinted by `route` at `route_alpha`.
    pub fn route_road(&self) -> Rgb {
        mix(self.road, self.route, self.route_alpha)
    }

    /// Every colour the theme draws with (for building a GIF palette).
    pub fn colors(&self) -> Vec<Rgb> {
        vec![
            self.background,
            self.road,
            self.route_road(),
            self.sidewalk,
            self.white,
            self.yellow,
            self.route,
            self.checkpoint,
            self.destination,
            self.ego,
            self.traffic,
            self.marker,
            self.outline,
        ]
    }
}

impl Default for Theme {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What to draw and at which size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Length of the picture's long side [px] when `px_per_m` is `None` (clamped to `1..=MAX_SIDE`).
    pub long_side_px: u32,
    /// Fixed scale [px/m]; overrides `long_side_px` (reduced if the picture would exceed `MAX_SIDE`).
    pub px_per_m: Option<f64>,
    /// Margin around the map's bounding box [m].
    pub margin_m: f64,
    /// Painted-line thickness [m] (drawn at least `min_line_px` wide).
    pub line_width_m: f64,
    /// Minimum painted-line thickness [px].
    pub min_line_px: f64,
    /// Broken-line dash length [m].
    pub dash_m: f64,
    /// Broken-line gap length [m].
    pub gap_m: f64,
    /// Tint the lanes of the route.
    pub route: bool,
    /// Mark the route's checkpoints (nodes).
    pub checkpoints: bool,
    /// Mark the destination.
    pub destination: bool,
    /// Draw the traffic cars.
    pub traffic: bool,
    /// Draw the ego.
    pub ego: bool,
    /// Circle the ego (in its colour) when it is drawn less than 24 px long, to find it
    /// on whole-map pictures.
    pub ego_halo: bool,
    /// Colours.
    pub theme: Theme,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            long_side_px: 1000,
            px_per_m: None,
            margin_m: 10.0,
            line_width_m: 0.15,
            min_line_px: 1.5,
            dash_m: 3.0,
            gap_m: 3.0,
            route: true,
            checkpoints: true,
            destination: true,
            traffic: true,
            ego: true,
            ego_halo: true,
            theme: Theme::DEFAULT,
        }
    }
}

/// The world-to-pixel transform of a picture (north up: world +y is picture up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// World point at the picture's top-left corner [m].
    pub top_left: Vec2,
    /// Scale [px/m].
    pub px_per_m: f64,
    /// Picture width [px].
    pub width: u32,
    /// Picture height [px].
    pub height: u32,
}

impl View {
    /// The view that shows `bounds` [m] grown by `opts.margin_m` [m] at the size asked by
    /// `opts`. Empty or non-finite bounds give a view of a 2 m box around the origin.
    pub fn fit(bounds: Option<Aabb>, opts: &RenderOptions) -> View {
        let margin = if opts.margin_m.is_finite() { opts.margin_m.max(0.0) } else { 0.0 };
        let ok = |b: &Aabb| [b.min.x, b.min.y, b.max.x, b.max.y].iter().all(|v| v.is_finite()) && b.min.x <= b.max.x && b.min.y <= b.max.y;
        let b = bounds.filter(ok).unwrap_or(Aabb { min: Vec2::new(-1.0, -1.0), max: Vec2::new(1.0, 1.0) }).expand(margin);
        let (ex, ey) = ((b.max.x - b.min.x).max(1e-6), (b.max.y - b.min.y).max(1e-6));
        let fit_scale = f64::from(opts.long_side_px.clamp(1, MAX_SIDE)) / ex.max(ey);
        let mut s = opts.px_per_m.filter(|s| s.is_finite() && *s > 0.0).unwrap_or(fit_scale);
        s = s.min(f64::from(MAX_SIDE) / ex.max(ey));
        let side = |e: f64| ((e * s).ceil() as u32).clamp(1, MAX_SIDE);
        View { top_left: Vec2::new(b.min.x, b.max.y), px_per_m: s, width: side(ex), height: side(ey) }
    }

    /// A `width × height` [px] view centred on `center` [m] at `px_per_m` [px/m] (a chase
    /// camera). Sizes are clamped to `1..=MAX_SIDE`; a bad scale becomes 1 px/m.
    pub fn centered(center: Vec2, px_per_m: f64, width: u32, height: u32) -> View {
        let s = if px_per_m.is_finite() && px_per_m > 0.0 { px_per_m } else { 1.0 };
        let (width, height) = (width.clamp(1, MAX_SIDE), height.clamp(1, MAX_SIDE));
        let half = Vec2::new(f64::from(width) / (2.0 * s), -f64::from(height) / (2.0 * s));
        View { top_left: center - half, px_per_m: s, width, height }
    }

    /// Pixel coordinates [px] of world point `p` [m].
    pub fn to_px(&self, p: Vec2) -> Px {
        [(p.x - self.top_left.x) * self.px_per_m, (self.top_left.y - p.y) * self.px_per_m]
    }

    /// World point [m] at pixel coordinates `q` [px].
    pub fn to_world(&self, q: Px) -> Vec2 {
        Vec2::new(self.top_left.x + q[0] / self.px_per_m, self.top_left.y - q[1] / self.px_per_m)
    }

    /// The pixel `(x, y)` containing world point `p` [m], if inside the picture.
    pub fn pixel_of(&self, p: Vec2) -> Option<(u32, u32)> {
        let [x, y] = self.to_px(p);
        let inside = x >= 0.0 && y >= 0.0 && x < f64::from(self.width) && y < f64::from(self.height);
        inside.then_some((x as u32, y as u32))
    }

    /// A canvas of this view's size filled with `c`.
    pub fn canvas(&self, c: Rgb) -> Canvas {
        Canvas::new(self.width, self.height, c)
    }

    /// The world box [m] the picture shows.
    pub fn world_box(&self) -> Aabb {
        let mut b = Aabb::EMPTY;
        b.include(self.top_left);
        b.include(self.to_world([f64::from(self.width), f64::from(self.height)]));
        b
    }
}

/// The view fitting the whole map of `world` (see [`View::fit`]).
pub fn map_view(map: &Map, opts: &RenderOptions) -> View {
    View::fit(map.network.bounds(), opts)
}

/// Sample count so that the chord of an arc of radius `radius` [m] deviates from it by at
/// most a quarter pixel.
fn arc_steps(radius: f64, sweep: f64, px_per_m: f64) -> usize {
    let r = (radius * px_per_m).abs().max(1e-9);
    let step = (2.0 / r).sqrt(); // sagitta r·θ²/8 <= 0.25 px
    let n = (sweep.abs() / step).ceil();
    if n.is_finite() { (n as usize).clamp(1, 720) } else { 1 }
}

/// Longitudinal samples [m] along a lane, fine enough for `view`.
fn lane_samples(lane: &Lane, view: &View) -> Vec<f64> {
    let n = match lane.shape {
        LaneShape::Straight { .. } => 1,
        LaneShape::Circular { radius, angle, .. } => arc_steps(radius + lane.width, angle, view.px_per_m),
    };
    let len = if lane.length.is_finite() { lane.length.max(0.0) } else { 0.0 };
    (0..=n).map(|i| len * i as f64 / n as f64).collect()
}

/// The polyline [px] at lateral offset `r(s)` [m] (+ right) along a lane.
fn lane_offset_line(lane: &Lane, view: &View, ss: &[f64], r: impl Fn(f64) -> f64) -> Vec<Px> {
    ss.iter().map(|&s| view.to_px(lane.position(s, r(s)))).collect()
}

/// The band [px] of a lane between lateral offsets `r0(s)` and `r1(s)` [m] as a polygon.
fn lane_band(lane: &Lane, view: &View, ss: &[f64], r0: impl Fn(f64) -> f64, r1: impl Fn(f64) -> f64) -> Vec<Px> {
    let mut poly = lane_offset_line(lane, view, ss, r0);
    let back = lane_offset_line(lane, view, ss, r1);
    poly.extend(back.into_iter().rev());
    poly
}

/// Polygon [px] of a lane's surface.
pub fn lane_polygon(lane: &Lane, view: &View) -> Vec<Px> {
    let ss = lane_samples(lane, view);
    lane_band(lane, view, &ss, |s| -0.5 * lane.width_at(s), |s| 0.5 * lane.width_at(s))
}

/// Polygon [px] of the sidewalk beyond a lane's right edge (as `RoadNetwork::on_sidewalk`).
pub fn sidewalk_polygon(lane: &Lane, view: &View) -> Vec<Px> {
    let ss = lane_samples(lane, view);
    let inner = |s: f64| 0.5 * lane.width_at(s) + SIDEWALK_GAP;
    lane_band(lane, view, &ss, inner, |s| inner(s) + SIDEWALK_WIDTH)
}

/// Draws one painted line of `kind` along `pts` [px].
fn draw_line(canvas: &mut Canvas, pts: &[Px], kind: LineType, view: &View, opts: &RenderOptions) {
    let t = &opts.theme;
    let w = (opts.line_width_m * view.px_per_m).max(opts.min_line_px);
    let (dash, gap) = (opts.dash_m * view.px_per_m, opts.gap_m * view.px_per_m);
    match kind {
        LineType::None => {}
        LineType::BrokenWhite => canvas.dashed_polyline(pts, w, dash, gap, t.white),
        LineType::BrokenYellow => canvas.dashed_polyline(pts, w, dash, gap, t.yellow),
        LineType::SolidWhite | LineType::Side => canvas.polyline(pts, w, t.white),
        LineType::SolidYellow => canvas.polyline(pts, w, t.yellow),
    }
}

/// Whether a lane's pixel box can touch the picture.
fn lane_visible(lane: &Lane, view: &View) -> bool {
    let b = lane.aabb(0.5 * lane.width + SIDEWALK_GAP + SIDEWALK_WIDTH + 1.0);
    b.overlaps(&view.world_box())
}

/// Middle [m] of a road's cross-section at the start (`end = false`) or end of its lanes.
fn road_middle(lanes: &[Lane], end: bool) -> Option<Vec2> {
    let (first, last) = (lanes.first()?, lanes.last()?);
    let at = |l: &Lane| if end { l.end() } else { l.start() };
    let (a, b) = (at(first), at(last));
    Some((a + b) * 0.5)
}

/// Draws the static part of a map into a new canvas of `view`'s size: ground, sidewalks,
/// lane surfaces, the route tint, lane lines, checkpoints and destination (as enabled).
pub fn render_static(map: &Map, view: &View, opts: &RenderOptions) -> Canvas {
    let t = &opts.theme;
    let net = &map.network;
    let mut c = view.canvas(t.background);
    let visible: Vec<bool> = net.lanes().iter().map(|l| lane_visible(l, view)).collect();
    for (lane, _) in net.lanes().iter().zip(&visible).filter(|(l, v)| **v && l.lines[1] == LineType::Side) {
        c.fill_polygon(&sidewalk_polygon(lane, view), t.sidewalk);
    }
    for (lane, _) in net.lanes().iter().zip(&visible).filter(|(_, v)| **v) {
        c.fill_polygon(&lane_polygon(lane, view), t.road);
    }
    if opts.route {
        let polys: Vec<Vec<Px>> = map
            .route
            .roads
            .iter()
            .filter(|r| (r.0 as usize) < net.roads().len())
            .flat_map(|&r| net.road_lanes(r).iter().map(|l| lane_polygon(l, view)))
            .collect();
        c.blend_polygons(&polys, t.route, t.route_alpha);
    }
    for (i, road) in net.roads().iter().enumerate() {
        let id = RoadId(i as u32);
        for (k, lane) in net.road_lanes(id).iter().enumerate() {
            if !visible[road.lane_id(k).0 as usize] {
                continue;
            }
            let ss = lane_samples(lane, view);
            // A lane's left line is its left neighbour's right line: draw it only once.
            if k == 0 && lane.lines[0] != LineType::None {
                let pts = lane_offset_line(lane, view, &ss, |s| -0.5 * lane.width_at(s));
                draw_line(&mut c, &pts, lane.lines[0], view, opts);
            }
            if lane.lines[1] != LineType::None {
                let pts = lane_offset_line(lane, view, &ss, |s| 0.5 * lane.width_at(s));
                draw_line(&mut c, &pts, lane.lines[1], view, opts);
            }
        }
    }
    let marker_r = (1.2 * view.px_per_m).max(3.0);
    if opts.checkpoints {
        for &r in map.route.roads.iter().filter(|r| (r.0 as usize) < net.roads().len()) {
            if let Some(p) = road_middle(net.road_lanes(r), false) {
                let q = view.to_px(p);
                c.fill_circle(q, marker_r, t.outline);
                c.fill_circle(q, marker_r * 0.6, t.checkpoint);
            }
        }
    }
    if opts.destination
        && let Some(id) = net.road_id(map.destination)
        && let Some(p) = road_middle(net.road_lanes(id), true)
    {
        let q = view.to_px(p);
        let r = (0.5 * map.lane_width * map.lane_num as f64 * view.px_per_m).max(2.0 * marker_r);
        c.fill_circle(q, r, t.marker);
        c.fill_circle(q, r * 0.8, t.destination);
        c.fill_circle(q, r * 0.35, t.marker);
    }
    c
}

/// Draws a vehicle footprint `obb` [m] in `body` with a heading marker (a triangle pointing
/// forward in `theme.marker`) and, when it is at least 8 px long, a thin outline.
pub fn draw_vehicle(canvas: &mut Canvas, view: &View, obb: &Obb, body: Rgb, theme: &Theme) {
    let corners = obb.corners().map(|p| view.to_px(p));
    canvas.fill_polygon(&corners, body);
    let f = Vec2::from_heading(obb.heading);
    let l = f.perp();
    let (hl, hw) = (obb.half_length, obb.half_width);
    let tri = [obb.center + f * (0.9 * hl), obb.center + f * (0.2 * hl) + l * (0.6 * hw), obb.center + f * (0.2 * hl) - l * (0.6 * hw)];
    canvas.fill_polygon(&tri.map(|p| view.to_px(p)), theme.marker);
    if 2.0 * hl * view.px_per_m >= 8.0 {
        let mut ring = corners.to_vec();
        ring.push(corners[0]);
        ring.push(corners[1]);
        canvas.polyline(&ring, 1.0, theme.outline);
    }
}

/// Draws the moving part of `world` over `canvas`: the ego halo, traffic cars, then the ego
/// (as enabled).
pub fn draw_actors(canvas: &mut Canvas, view: &View, world: &World, opts: &RenderOptions) {
    let t = &opts.theme;
    let e = world.ego_obb();
    if opts.ego && opts.ego_halo && 2.0 * e.half_length * view.px_per_m < 24.0 {
        let r = (e.half_length * view.px_per_m + 6.0).max(10.0);
        canvas.ring(view.to_px(e.center), r - 2.0, r, t.ego);
    }
    if opts.traffic {
        for obb in world.traffic_obbs() {
            draw_vehicle(canvas, view, &obb, t.traffic, t);
        }
    }
    if opts.ego {
        draw_vehicle(canvas, view, &e, t.ego, t);
    }
}

/// The whole picture of `world`: its map fitted to the picture (see [`View::fit`]), then
/// traffic and ego at their current poses.
pub fn render_map(world: &World, opts: &RenderOptions) -> Canvas {
    let view = map_view(world.map(), opts);
    let mut c = render_static(world.map(), &view, opts);
    draw_actors(&mut c, &view, world, opts);
    c
}
