//! Bedroom: double bed with pillows and headboard, night stands with lamps,
//! wardrobe, desk with a stool, shelf, plant, rug and a box.

use super::super::furniture::{Builder, mat};
use super::super::scene::{Face, class};
use super::super::texture::Texture::{Checker, Grain, Noise, Stripes};
use super::{book_materials, openings};

/// Builds the room; returns the camera's free rectangle `[x0, y0, x1, y1]`.
pub(super) fn build(b: &mut Builder, sx: f32, sy: f32) -> [f32; 4] {
    openings(b, sx, sy);
    let wood = mat(
        [0.45, 0.30, 0.18],
        [0.32, 0.20, 0.11],
        Grain {
            scale: 0.3,
            axis: 0,
        },
    );
    let sheet = mat(
        [0.88, 0.88, 0.92],
        [0.65, 0.70, 0.85],
        Checker { scale: 0.1 },
    );
    let pillow = mat(
        [0.95, 0.92, 0.85],
        [0.80, 0.75, 0.65],
        Stripes {
            scale: 0.05,
            axis: 0,
        },
    );
    // Double bed with its headboard on the high-y wall.
    let (ox, _) = b.offset();
    let (x0, x1) = (sx * 0.5 - 0.8 + ox, sx * 0.5 + 0.8 + ox);
    b.cuboid([x0, sy - 2.1, 0.0], [x1, sy - 0.05, 0.3], class::BED, wood);
    b.cuboid(
        [x0 + 0.03, sy - 2.07, 0.3],
        [x1 - 0.03, sy - 0.1, 0.52],
        class::BED,
        sheet,
    );
    b.cuboid([x0, sy - 0.12, 0.3], [x1, sy - 0.05, 1.1], class::BED, wood);
    for k in [0.27f32, 0.73] {
        let cx = x0 + k * (x1 - x0);
        b.cuboid(
            [cx - 0.3, sy - 0.55, 0.52],
            [cx + 0.3, sy - 0.15, 0.68],
            class::PILLOW,
            pillow,
        );
    }
    // Night stands with a lamp each.
    let cab = mat([0.80, 0.78, 0.72], [0.62, 0.60, 0.55], Noise { scale: 0.1 });
    let shade = mat(
        [0.95, 0.85, 0.60],
        [0.85, 0.72, 0.45],
        Stripes {
            scale: 0.04,
            axis: 2,
        },
    );
    for xc in [x0 - 0.35, x1 + 0.35] {
        b.cuboid(
            [xc - 0.25, sy - 0.5, 0.0],
            [xc + 0.25, sy - 0.05, 0.5],
            class::CABINET,
            cab,
        );
        b.cylinder([xc, sy - 0.28], 0.06, [0.5, 0.75], class::LAMP, wood);
        b.sphere([xc, sy - 0.28, 0.85], 0.13, class::LAMP, shade);
    }
    // Wardrobe, a desk with a stool, a shelf, a plant and a rug.
    b.cuboid([0.05, 0.3, 0.0], [0.65, 1.6, 2.1], class::CABINET, cab);
    let desk = mat(
        [0.90, 0.90, 0.88],
        [0.75, 0.75, 0.72],
        Noise { scale: 0.12 },
    );
    let metal = mat(
        [0.30, 0.30, 0.32],
        [0.45, 0.45, 0.48],
        Noise { scale: 0.05 },
    );
    b.table(
        [sx - 0.75, 0.4, sx - 0.05, 1.6],
        0.72,
        class::DESK,
        desk,
        metal,
    );
    let seat = mat(
        [0.75, 0.25, 0.25],
        [0.55, 0.15, 0.15],
        Checker { scale: 0.04 },
    );
    b.stool(sx - 1.0, 1.0, 0.48, seat, metal);
    let books = book_materials();
    b.shelf(
        [0.05, sy * 0.5, 0.35, sy * 0.5 + 0.9],
        1.2,
        3,
        false,
        wood,
        &books,
    );
    let pot = mat(
        [0.30, 0.30, 0.34],
        [0.45, 0.45, 0.50],
        Noise { scale: 0.06 },
    );
    let leaves = mat(
        [0.25, 0.55, 0.20],
        [0.12, 0.35, 0.10],
        Noise { scale: 0.05 },
    );
    b.plant(sx - 0.4, sy * 0.5, 1.0, pot, leaves);
    let rug = mat(
        [0.30, 0.50, 0.45],
        [0.75, 0.80, 0.70],
        Stripes {
            scale: 0.2,
            axis: 0,
        },
    );
    b.decal(
        Face::Floor,
        [x0 - 0.3, sy - 3.1, x1 + 0.3, sy - 2.15],
        class::RUG,
        rug,
    );
    let boxm = mat(
        [0.70, 0.55, 0.35],
        [0.58, 0.44, 0.26],
        Noise { scale: 0.07 },
    );
    b.cuboid([0.1, 1.7, 0.0], [0.5, 2.05, 0.3], class::BOX, boxm);
    [1.0, 0.9, sx - 1.3, sy - 2.3]
}
