//! `crest-viz`: top-down pictures of crest-sim maps and worlds, in pure Rust.
//!
//! * [`canvas`]: an RGB8 [`Canvas`] with filled polygons, thick and dashed polylines, discs,
//!   and text ([`Canvas::text`]) in the built-in bitmap font of [`font`];
//! * [`render`]: [`render_map`] draws lanes, sidewalks, painted lines, route, destination,
//!   traffic and ego, through a world-to-pixel [`View`];
//! * [`encode`]: [`encode_png`] and the animated-GIF [`GifBuilder`].
//!
//! Nothing here does IO: encoders return the file's bytes.
//!
//! ```
//! use crest_sim::world::{World, WorldConfig};
//! let world = World::new(1000, &WorldConfig::tut_hard()).unwrap();
//! let opts = crest_viz::RenderOptions { long_side_px: 200, ..Default::default() };
//! let png = crest_viz::encode_png(&crest_viz::render_map(&world, &opts));
//! assert_eq!(&png[1..4], b"PNG");
//! ```

pub mod canvas;
pub mod encode;
pub mod font;
pub mod label;
pub mod render;

pub use canvas::{Anchor, Canvas, MAX_SIDE, Px, Rgb, mix};
pub use encode::{GifBuilder, VizError, default_palette, encode_gif, encode_png, palette_with};
pub use label::label_width;
pub use render::{
    RenderOptions, Theme, View, draw_actors, draw_vehicle, lane_polygon, map_view, render_map, render_static, sidewalk_polygon,
};
