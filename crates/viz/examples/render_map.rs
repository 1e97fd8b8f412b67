//! Renders the Tut-Hard map of scenario seed 1000 (after 30 idle steps, so traffic has
//! moved) to `/tmp/map.png`, a close-up around the ego to `/tmp/map_ego.png`, and a 40-frame chase-camera GIF to `/tmp/map.gif`.

use crest_sim::world::{World, WorldConfig};
use crest_viz::{GifBuilder, RenderOptions, View, draw_actors, encode_png, render_map, render_static};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut world = World::new(1000, &WorldConfig::tut_hard())?;
    for _ in 0..30 {
        world.step([0.0, 0.5]);
    }
    let opts = RenderOptions::default();
    let png = encode_png(&render_map(&world, &opts));
    std::fs::write("/tmp/map.png", &png)?;
    println!("wrote /tmp/map.png ({} bytes), blocks {}", png.len(), world.map().block_string());

    // A close-up around the ego (chase camera, 8 px/m).
    let view = View::centered(world.ego_obb().center + crest_sim::geom::Vec2::new(40.0, 0.0), 8.0, 800, 500);
    let mut close = render_static(world.map(), &view, &opts);
    draw_actors(&mut close, &view, &world, &opts);
    std::fs::write("/tmp/map_ego.png", encode_png(&close))?;
    println!("wrote /tmp/map_ego.png");

    let mut gif = GifBuilder::new();
    for _ in 0..40 {
        let view = View::centered(world.ego_obb().center, 6.0, 400, 300);
        let mut c = render_static(world.map(), &view, &opts);
        draw_actors(&mut c, &view, &world, &opts);
        gif.push(&c, 100)?;
        world.step([0.0, 0.5]);
    }
    let bytes = gif.finish()?;
    std::fs::write("/tmp/map.gif", &bytes)?;
    println!("wrote /tmp/map.gif ({} bytes)", bytes.len());
    Ok(())
}
