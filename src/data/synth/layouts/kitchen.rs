//! Kitchen: L-shaped counter with wall cabinets, fridge, dining table with
//! chairs, stools at the counter, vases with fruit, bin, plant, box and rug.

use super::super::furniture::{Builder, mat};
use super::super::scene::{Face, class};
use super::super::texture::Texture::{Checker, Grain, Noise, Stripes};
use super::openings;

/// Builds the room; returns the camera's free rectangle `[x0, y0, x1, y1]`.
pub(super) fn build(b: &mut Builder, sx: f32, sy: f32) -> [f32; 4] {
    openings(b, sx, sy);
    let front = mat(
        [0.80, 0.80, 0.76],
        [0.60, 0.62, 0.60],
        Stripes {
            scale: 0.3,
            axis: 0,
        },
    );
    let top = mat(
        [0.20, 0.20, 0.22],
        [0.45, 0.44, 0.42],
        Noise { scale: 0.04 },
    );
    // L-shaped counter along the high-y and low-x walls, wall cabinets above.
    b.cuboid(
        [0.05, sy - 0.65, 0.0],
        [sx - 0.9, sy - 0.05, 0.86],
        class::COUNTER,
        front,
    );
    b.cuboid(
        [0.05, sy - 0.67, 0.86],
        [sx - 0.9, sy - 0.05, 0.9],
        class::COUNTER,
        top,
    );
    b.cuboid(
        [0.05, 0.6, 0.0],
        [0.65, sy - 0.65, 0.86],
        class::COUNTER,
        front,
    );
    b.cuboid(
        [0.05, 0.6, 0.86],
        [0.67, sy - 0.65, 0.9],
        class::COUNTER,
        top,
    );
    let cab = mat(
        [0.55, 0.70, 0.62],
        [0.42, 0.56, 0.50],
        Noise { scale: 0.12 },
    );
    b.cuboid(
        [0.3, sy - 0.4, 1.5],
        [sx - 1.2, sy - 0.05, 2.2],
        class::CABINET,
        cab,
    );
    let fridge = mat(
        [0.85, 0.86, 0.88],
        [0.70, 0.72, 0.75],
        Stripes {
            scale: 0.15,
            axis: 2,
        },
    );
    b.cuboid(
        [sx - 0.85, sy - 0.75, 0.0],
        [sx - 0.1, sy - 0.05, 1.85],
        class::FRIDGE,
        fridge,
    );
    // Dining table with chairs and stools at the counter.
    let wood = mat(
        [0.62, 0.45, 0.28],
        [0.46, 0.31, 0.18],
        Grain {
            scale: 0.25,
            axis: 0,
        },
    );
    let metal = mat(
        [0.28, 0.28, 0.30],
        [0.42, 0.42, 0.45],
        Noise { scale: 0.05 },
    );
    let (ox, oy) = b.offset();
    let (cx, cy) = (sx * 0.55 + ox, sy * 0.42 + oy);
    b.table(
        [cx - 0.6, cy - 0.4, cx + 0.6, cy + 0.4],
        0.75,
        class::TABLE,
        wood,
        metal,
    );
    let seat = mat(
        [0.80, 0.50, 0.20],
        [0.62, 0.36, 0.12],
        Checker { scale: 0.05 },
    );
    for (x, y, back) in [
        (cx - 0.3, cy - 0.7, [0.0, -1.0]),
        (cx + 0.3, cy - 0.7, [0.0, -1.0]),
        (cx + 0.9, cy, [1.0, 0.0]),
    ] {
        b.chair(x, y, back, seat, metal);
    }
    b.stool(sx * 0.3, sy - 0.95, 0.65, seat, metal);
    b.stool(sx * 0.45, sy - 0.95, 0.65, seat, metal);
    let vase = mat(
        [0.85, 0.85, 0.90],
        [0.60, 0.62, 0.75],
        Stripes {
            scale: 0.03,
            axis: 2,
        },
    );
    let fruit = mat(
        [0.90, 0.55, 0.10],
        [0.75, 0.30, 0.05],
        Noise { scale: 0.03 },
    );
    b.vase(cx, cy, 0.75, vase, fruit);
    b.vase(sx * 0.35, sy - 0.35, 0.9, vase, fruit);
    let bin = mat(
        [0.6, 0.6, 0.62],
        [0.8, 0.8, 0.82],
        Stripes {
            scale: 0.03,
            axis: 2,
        },
    );
    b.cylinder([sx - 0.3, 0.4], 0.15, [0.0, 0.45], class::BIN, bin);
    let pot = mat(
        [0.65, 0.35, 0.22],
        [0.50, 0.26, 0.16],
        Noise { scale: 0.06 },
    );
    let leaves = mat(
        [0.22, 0.52, 0.18],
        [0.10, 0.32, 0.10],
        Noise { scale: 0.05 },
    );
    b.plant(sx - 0.35, sy * 0.4, 0.8, pot, leaves);
    let boxm = mat(
        [0.70, 0.55, 0.35],
        [0.58, 0.44, 0.26],
        Noise { scale: 0.07 },
    );
    b.cuboid([0.8, 0.1, 0.0], [1.2, 0.45, 0.3], class::BOX, boxm);
    let rug = mat(
        [0.60, 0.30, 0.20],
        [0.85, 0.70, 0.50],
        Stripes {
            scale: 0.1,
            axis: 1,
        },
    );
    b.decal(
        Face::Floor,
        [cx - 1.0, cy - 1.0, cx + 1.0, cy + 0.7],
        class::RUG,
        rug,
    );
    [1.0, 0.8, sx - 1.1, sy - 1.2]
}
