//! Office: two desks with monitors and chairs, a meeting table with chairs,
//! whiteboard, cabinet, bookshelf, boxes, plant, bin and a floor lamp.

use super::super::furniture::{Builder, mat};
use super::super::scene::{Face, class};
use super::super::texture::Texture::{Checker, Grain, Noise, Stripes};
use super::{book_materials, openings};

/// Builds the room; returns the camera's free rectangle `[x0, y0, x1, y1]`.
pub(super) fn build(b: &mut Builder, sx: f32, sy: f32) -> [f32; 4] {
    openings(b, sx, sy);
    let desk = mat(
        [0.78, 0.72, 0.62],
        [0.62, 0.56, 0.46],
        Grain {
            scale: 0.35,
            axis: 0,
        },
    );
    let metal = mat(
        [0.25, 0.25, 0.27],
        [0.40, 0.40, 0.43],
        Noise { scale: 0.05 },
    );
    let seat = mat(
        [0.15, 0.20, 0.30],
        [0.25, 0.32, 0.45],
        Checker { scale: 0.04 },
    );
    let screen = mat(
        [0.04, 0.04, 0.06],
        [0.20, 0.24, 0.30],
        Noise { scale: 0.06 },
    );
    // Two desks along the low-y wall with monitors and chairs in front.
    for k in 0..2 {
        let (ox, _) = b.offset();
        let x0 = sx * 0.15 + k as f32 * (sx * 0.4) + ox;
        b.table([x0, 0.05, x0 + 1.4, 0.8], 0.74, class::DESK, desk, metal);
        b.monitor(x0 + 0.7, 0.3, 0.74, true, screen);
        b.chair(x0 + 0.7, 1.15, [0.0, 1.0], seat, metal);
    }
    // A meeting table in the middle of the far half with chairs around it.
    let (ox, oy) = b.offset();
    let (cx, cy) = (sx * 0.5 + ox, sy - 1.3 + oy);
    b.table(
        [cx - 0.8, cy - 0.45, cx + 0.8, cy + 0.45],
        0.74,
        class::TABLE,
        desk,
        metal,
    );
    for (x, y, back) in [
        (cx - 0.4, cy + 0.75, [0.0, 1.0]),
        (cx + 0.4, cy + 0.75, [0.0, 1.0]),
        (cx - 1.1, cy, [-1.0, 0.0]),
        (cx + 1.1, cy, [1.0, 0.0]),
    ] {
        b.chair(x, y, back, seat, metal);
    }
    let board = mat(
        [0.95, 0.95, 0.96],
        [0.75, 0.78, 0.85],
        Stripes {
            scale: 0.12,
            axis: 0,
        },
    );
    b.decal(
        Face::WallX0,
        [sy * 0.3, 0.9, sy * 0.3 + 1.6, 2.0],
        class::WHITEBOARD,
        board,
    );
    let cab = mat(
        [0.55, 0.58, 0.60],
        [0.42, 0.45, 0.48],
        Stripes {
            scale: 0.08,
            axis: 2,
        },
    );
    b.cuboid(
        [sx - 0.5, sy * 0.6, 0.0],
        [sx - 0.05, sy * 0.6 + 1.0, 1.2],
        class::CABINET,
        cab,
    );
    let books = book_materials();
    let wood = mat(
        [0.50, 0.36, 0.22],
        [0.36, 0.24, 0.14],
        Grain {
            scale: 0.2,
            axis: 1,
        },
    );
    b.shelf([0.05, sy - 1.4, 0.4, sy - 0.1], 2.0, 5, false, wood, &books);
    let boxm = mat(
        [0.70, 0.55, 0.35],
        [0.58, 0.44, 0.26],
        Noise { scale: 0.07 },
    );
    b.cuboid(
        [sx - 0.6, 0.1, 0.0],
        [sx - 0.15, 0.5, 0.35],
        class::BOX,
        boxm,
    );
    b.cuboid(
        [sx - 0.55, 0.15, 0.35],
        [sx - 0.25, 0.45, 0.6],
        class::BOX,
        boxm,
    );
    let pot = mat(
        [0.90, 0.90, 0.88],
        [0.70, 0.70, 0.68],
        Noise { scale: 0.06 },
    );
    let leaves = mat(
        [0.18, 0.45, 0.15],
        [0.08, 0.30, 0.08],
        Noise { scale: 0.05 },
    );
    b.plant(0.4, 0.4, 1.1, pot, leaves);
    let bin = mat(
        [0.2, 0.3, 0.5],
        [0.3, 0.4, 0.6],
        Stripes {
            scale: 0.03,
            axis: 2,
        },
    );
    b.cylinder([sx * 0.5, 0.3], 0.13, [0.0, 0.38], class::BIN, bin);
    let shade = mat(
        [0.95, 0.95, 0.90],
        [0.85, 0.85, 0.80],
        Noise { scale: 0.04 },
    );
    b.floor_lamp(sx - 0.35, sy - 0.35, metal, shade);
    [1.2, 1.6, sx - 1.2, sy - 1.5]
}
