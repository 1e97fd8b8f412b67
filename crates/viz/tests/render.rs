//! Pixel tests of the renderer on hand-built scenes and on a generated Tut-Hard map.

use crest_sim::geom::{Obb, Vec2};
use crest_sim::road::{Lane, LineType, Map, Node, RoadId, RoadKey, RoadNetwork, Route};
use crest_sim::world::{World, WorldConfig};
use crest_viz::{Canvas, RenderOptions, Theme, View, draw_vehicle, encode_png, map_view, render_map, render_static};

const T: Theme = Theme::DEFAULT;

/// A 100 m straight one-way road along +x with two 3.5 m lanes (left lane centred on y = 0).
fn straight_map() -> Map {
    let l0 = Lane::straight(Vec2::new(0.0, 0.0), Vec2::new(100.0, 0.0), 3.5).with_lines(LineType::SolidYellow, LineType::BrokenWhite);
    let l1 = l0.offset(3.5).with_lines(LineType::BrokenWhite, LineType::Side);
    let key = RoadKey::new(Node::first(0), Node::first(1));
    let network = RoadNetwork::from_roads([(key, 0, &[l0, l1][..])]);
    Map {
        seed: 0,
        lane_width: 3.5,
        lane_num: 2,
        network,
        blocks: vec![],
        destination: key,
        route: Route { nodes: vec![key.from, key.to], roads: vec![RoadId(0)], length: 100.0 },
        seed_exact: false,
    }
}

fn at(c: &Canvas, v: &View, x: f64, y: f64) -> [u8; 3] {
    let (px, py) = v.pixel_of(Vec2::new(x, y)).expect("inside the picture");
    c.pixel(px, py).unwrap()
}

#[test]
fn straight_road_pixels() {
    let map = straight_map();
    let opts = RenderOptions { px_per_m: Some(10.0), checkpoints: false, destination: false, ..Default::default() };
    let v = map_view(&map, &opts);
    // The map's bounds plus the 10 m margin, at 10 px/m.
    let b = map.network.bounds().unwrap();
    assert_eq!(v.width, ((b.max.x - b.min.x + 20.0) * 10.0).ceil() as u32);
    assert_eq!(v.height, ((b.max.y - b.min.y + 20.0) * 10.0).ceil() as u32);
    let c = render_static(&map, &v, &opts);
    assert_eq!((c.width(), c.height()), (v.width, v.height));
    assert_eq!(at(&c, &v, 50.0, 0.0), T.route_road(), "lane 0 centre, on the route");
    assert_eq!(at(&c, &v, 50.0, 1.75), T.yellow, "left edge: solid yellow");
    assert_eq!(at(&c, &v, 50.0, -5.25), T.white, "right edge: white side line");
    assert_eq!(at(&c, &v, 50.0, -6.45), T.sidewalk, "sidewalk beyond the side line");
    assert_eq!(at(&c, &v, 50.0, 10.0), T.background);
    // The broken line between the lanes: dash [0, 3) m, gap [3, 6) m.
    assert_eq!(at(&c, &v, 1.5, -1.75), T.white);
    assert_eq!(at(&c, &v, 4.5, -1.75), T.route_road());
    assert_eq!(at(&c, &v, 7.5, -1.75), T.white);

    let no_route = RenderOptions { route: false, ..opts };
    let c = render_static(&map, &v, &no_route);
    assert_eq!(at(&c, &v, 50.0, -3.5), T.road);
}

#[test]
fn car_is_drawn_where_expected() {
    let map = straight_map();
    let opts = RenderOptions { px_per_m: Some(10.0), ..Default::default() };
    let v = map_view(&map, &opts);
    let mut c = render_static(&map, &v, &opts);
    let car = Obb::new(Vec2::new(30.0, -3.5), 0.0, 4.5, 1.8);
    draw_vehicle(&mut c, &v, &car, T.ego, &T);
    assert_eq!(at(&c, &v, 28.5, -3.5), T.ego, "rear half of the body");
    assert_eq!(at(&c, &v, 31.5, -3.5), T.marker, "heading marker at the front");
    assert_eq!(at(&c, &v, 28.5, -1.5), T.route_road(), "beside the car");
    assert_eq!(at(&c, &v, 26.0, -3.5), T.route_road(), "behind the car");
    // Turned by 90°: the marker now points to +y.
    let car = Obb::new(Vec2::new(60.0, -3.5), std::f64::consts::FRAC_PI_2, 4.5, 1.8);
    draw_vehicle(&mut c, &v, &car, T.traffic, &T);
    assert_eq!(at(&c, &v, 60.0, -5.0), T.traffic);
    assert_eq!(at(&c, &v, 60.0, -2.0), T.marker);
}

#[test]
fn empty_map_gives_a_blank_canvas() {
    let mut map = straight_map();
    map.network = RoadNetwork::new();
    let opts = RenderOptions::default();
    let v = map_view(&map, &opts);
    let c = render_static(&map, &v, &opts);
    assert_eq!(c.count_color(T.background), (c.width() * c.height()) as usize);
    // Nonsense options do not panic either.
    let bad = RenderOptions { long_side_px: 0, px_per_m: Some(f64::NAN), margin_m: f64::INFINITY, ..Default::default() };
    let c = render_static(&straight_map(), &map_view(&straight_map(), &bad), &bad);
    assert!(c.width() >= 1 && c.height() >= 1);
    let huge = RenderOptions { px_per_m: Some(1e9), ..Default::default() };
    let v = map_view(&straight_map(), &huge);
    assert!(v.width <= crest_viz::MAX_SIDE && v.height <= crest_viz::MAX_SIDE);
}

#[test]
fn tut_hard_seed_1000_picture() {
    let world = World::new(1000, &WorldConfig::tut_hard()).unwrap();
    let opts = RenderOptions::default();
    let c = render_map(&world, &opts);
    assert_eq!(c.width().max(c.height()), 1000);
    let total = (c.width() * c.height()) as f64;
    let road = (c.count_color(T.road) + c.count_color(T.route_road())) as f64 / total;
    assert!(road > 0.08, "road fraction {road}");
    assert!(c.count_color(T.ego) > 10, "ego drawn");
    assert!(c.count_color(T.traffic) > 10, "traffic drawn");
    assert!(c.count_color(T.yellow) > 100 && c.count_color(T.white) > 100 && c.count_color(T.sidewalk) > 100);
    // The ego centre pixel is the ego colour (its rear half has no marker).
    let v = map_view(world.map(), &opts);
    let e = world.ego_obb();
    let (x, y) = v.pixel_of(e.center - Vec2::from_heading(e.heading) * 1.2).unwrap();
    assert_eq!(c.pixel(x, y), Some(T.ego));
    let png = encode_png(&c);
    let mut r = png::Decoder::new(std::io::Cursor::new(png)).read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (c.width(), c.height()));
}
