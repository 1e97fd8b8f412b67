//! Where each block offers traffic: MetaDrive's `get_respawn_roads` and
//! `get_intermediate_spawn_lanes`, which its block classes define one by one. Here each rule is
//! one method over `BlockType`, because the rules group the blocks (S, C, r and R share one;
//! X and T another) and read the map around the block (the next block's socket).

use crate::road::{BlockType, Map, Node, RoadId, RoadKey, Socket};

impl Map {
    /// The socket of the previous block that block `bi` was plugged into.
    pub(crate) fn pre_block_socket(&self, bi: usize) -> Option<Socket> {
        let net = &self.network;
        self.blocks[bi - 1]
            .sockets
            .iter()
            .copied()
            .find(|s| net.roads_from(s.positive.to).iter().any(|&r| net.road(r).block as usize == bi))
    }

    /// Respawn roads of block `bi` (MetaDrive `get_respawn_roads`, after the next block took its socket).
    pub fn respawn_roads(&self, bi: usize) -> Vec<RoadKey> {
        let b = &self.blocks[bi];
        let id = |part: u8, road: u8| Node::new(bi as u16, b.kind.id() as u8, part, road);
        match b.kind {
            BlockType::First => vec![RoadKey::new(Node::first(1), Node::first(2))],
            BlockType::InRamp => vec![RoadKey::new(id(1, 0), id(1, 1))],
            BlockType::Straight | BlockType::Curve | BlockType::OutRamp => Vec::new(),
            BlockType::Intersection | BlockType::TIntersection | BlockType::Roundabout => {
                let used = (bi + 1 < self.blocks.len()).then(|| self.pre_block_socket(bi + 1)).flatten();
                b.sockets.iter().filter(|s| Some(**s) != used).map(|s| s.negative).collect()
            }
        }
    }

    /// Candidate spawn roads of block `bi` in trigger / hybrid mode (see the module docs),
    /// with `inverse` (`need_inverse_traffic`) followed by [`Map::inverse_spawn_roads`].
    pub fn intermediate_spawn_roads(&self, bi: usize, inverse: bool) -> Vec<RoadId> {
        let mut roads = self.forward_spawn_roads(bi);
        if inverse {
            roads.extend(self.inverse_spawn_roads(bi));
        }
        roads
    }

    /// The negative roads of an S, C, r or R block `bi`, which `need_inverse_traffic` adds to
    /// its candidate spawn roads (MetaDrive's `get_negative_lanes`, which MetaDrive shuffles
    /// first); none for other blocks.
    pub fn inverse_spawn_roads(&self, bi: usize) -> Vec<RoadId> {
        let net = &self.network;
        if !matches!(self.blocks[bi].kind, BlockType::Straight | BlockType::Curve | BlockType::InRamp | BlockType::OutRamp) {
            return Vec::new();
        }
        (0..net.roads().len() as u32)
            .map(RoadId)
            .filter(|&r| {
                let key = net.road(r).key;
                net.road(r).block as usize == bi && key.is_negative() && !key.is_decoration()
            })
            .collect()
    }

    fn forward_spawn_roads(&self, bi: usize) -> Vec<RoadId> {
        let net = &self.network;
        let b = &self.blocks[bi];
        let respawn: Vec<RoadId> = self.respawn_roads(bi).into_iter().filter_map(|k| net.road_id(k)).collect();
        let own = || -> Vec<RoadId> {
            (0..net.roads().len() as u32)
                .map(RoadId)
                .filter(|&r| {
                    let key = net.road(r).key;
                    net.road(r).block as usize == bi && !key.is_negative() && !key.is_decoration()
                })
                .collect()
        };
        match b.kind {
            BlockType::First => Vec::new(),
            BlockType::Straight | BlockType::Curve | BlockType::OutRamp | BlockType::InRamp => {
                let mut r = own();
                for x in &respawn {
                    if !r.contains(x) {
                        r.push(*x);
                    }
                }
                if b.kind == BlockType::InRamp
                    && let Some(s) = b.sockets.first().and_then(|s| net.road_id(s.positive))
                {
                    r.retain(|&x| x != s);
                }
                r
            }
            BlockType::Intersection | BlockType::TIntersection => respawn,
            BlockType::Roundabout => {
                let mut r = respawn;
                for part in 0..4u8 {
                    let k = RoadKey::new(Node::new(bi as u16, b'O', part, 0), Node::new(bi as u16, b'O', part, 1));
                    if let Some(id) = net.road_id(k) {
                        r.push(id);
                    }
                }
                r
            }
        }
    }
}
