//! Living room: sofa with pillows, coffee table with a vase on a rug, TV on a
//! cabinet, bookshelf, floor lamp, plants, an armchair and a bin.

use super::super::furniture::{Builder, mat};
use super::super::scene::{Face, class};
use super::super::texture::Texture::{Checker, Grain, Noise, Stripes};
use super::{book_materials, openings};

/// Builds the room; returns the camera's free rectangle `[x0, y0, x1, y1]`.
pub(super) fn build(b: &mut Builder, sx: f32, sy: f32) -> [f32; 4] {
    openings(b, sx, sy);
    let fabric = mat(
        [0.25, 0.35, 0.55],
        [0.18, 0.25, 0.42],
        Checker { scale: 0.06 },
    );
    let pillow = mat(
        [0.90, 0.70, 0.30],
        [0.80, 0.45, 0.20],
        Stripes {
            scale: 0.07,
            axis: 0,
        },
    );
    let (ox, oy) = b.offset();
    b.sofa(
        [sx * 0.3 + ox, sy - 0.95, sx * 0.3 + 2.1 + ox, sy - 0.05],
        true,
        fabric,
        pillow,
    );
    let wood = mat(
        [0.60, 0.42, 0.26],
        [0.42, 0.28, 0.16],
        Grain {
            scale: 0.25,
            axis: 0,
        },
    );
    let metal = mat(
        [0.30, 0.30, 0.32],
        [0.45, 0.45, 0.48],
        Noise { scale: 0.05 },
    );
    // Low coffee table in the middle: the camera passes over it.
    let (ox, oy2) = b.offset();
    let (cx, cy) = (sx * 0.5 + ox, sy * 0.5 + 0.3 + oy2);
    b.table(
        [cx - 0.5, cy - 0.3, cx + 0.5, cy + 0.3],
        0.42,
        class::TABLE,
        wood,
        metal,
    );
    let vase = mat(
        [0.20, 0.55, 0.50],
        [0.10, 0.35, 0.32],
        Stripes {
            scale: 0.04,
            axis: 2,
        },
    );
    let flower = mat(
        [0.85, 0.20, 0.35],
        [0.95, 0.60, 0.70],
        Noise { scale: 0.04 },
    );
    b.vase(cx + 0.2, cy, 0.42, vase, flower);
    let rug = mat(
        [0.70, 0.20, 0.18],
        [0.85, 0.75, 0.55],
        Checker { scale: 0.15 },
    );
    b.decal(
        Face::Floor,
        [cx - 1.1, cy - 0.8, cx + 1.1, cy + 0.8],
        class::RUG,
        rug,
    );
    // Cabinet with a monitor (TV) on the low-y wall, a shelf on the low-x wall.
    let cab = mat(
        [0.85, 0.85, 0.82],
        [0.70, 0.70, 0.66],
        Noise { scale: 0.15 },
    );
    b.cuboid(
        [sx * 0.25 + ox, 0.05, 0.0],
        [sx * 0.25 + 1.6 + ox, 0.5, 0.5],
        class::CABINET,
        cab,
    );
    let screen = mat(
        [0.05, 0.05, 0.07],
        [0.20, 0.22, 0.28],
        Noise { scale: 0.08 },
    );
    b.monitor(sx * 0.25 + 0.8 + ox, 0.25, 0.5, true, screen);
    let books = book_materials();
    b.shelf(
        [0.05, sy * 0.25 + oy, 0.4, sy * 0.25 + 1.2 + oy],
        1.8,
        5,
        false,
        wood,
        &books,
    );
    let shade = mat(
        [0.95, 0.90, 0.75],
        [0.85, 0.80, 0.62],
        Stripes {
            scale: 0.05,
            axis: 2,
        },
    );
    b.floor_lamp(0.35, sy - 0.35, metal, shade);
    let pot = mat(
        [0.65, 0.35, 0.22],
        [0.50, 0.26, 0.16],
        Noise { scale: 0.06 },
    );
    let leaves = mat(
        [0.20, 0.50, 0.18],
        [0.10, 0.32, 0.10],
        Noise { scale: 0.05 },
    );
    b.plant(sx - 0.35, sy - 0.4, 1.2, pot, leaves);
    b.plant(sx - 0.4, 0.5, 0.9, pot, leaves);
    // An armchair facing the coffee table.
    b.chair(sx - 0.7, sy * 0.5, [1.0, 0.0], fabric, metal);
    let bin = mat(
        [0.3, 0.3, 0.3],
        [0.5, 0.5, 0.5],
        Stripes {
            scale: 0.03,
            axis: 2,
        },
    );
    b.cylinder(
        [sx - 0.3, sy * 0.5 - 0.9],
        0.14,
        [0.0, 0.35],
        class::BIN,
        bin,
    );
    [1.0, 1.0, sx - 1.2, sy - 1.2]
}
