//! The four procedural rooms. Positions are relative to the room size so a
//! config can stretch a room; furniture stands along the walls and the centre
//! (the camera's free rectangle) holds only low objects, which the camera
//! path clears in 3D. Each layout uses at least 12 classes.

use super::config::Layout;
use super::furniture::{Builder, mat};
use super::scene::{Face, Light, Scene, class};
use super::texture::Texture::{Checker, Grain, Noise, Stripes};
use glam::Vec3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Builds the room for `layout` with interior `size` (x, y, height), seeded
/// furniture offsets up to `jitter` metres and ambient light `ambient`.
pub fn build(layout: Layout, size: [f32; 3], jitter: f32, ambient: f32, seed: u64) -> Scene {
    let mut b = Builder {
        objects: Vec::new(),
        decals: Vec::new(),
        rng: ChaCha8Rng::seed_from_u64(super::mix_seed(seed, 0x1a70, 0)),
        jitter,
    };
    let [sx, sy, sz] = size;
    let free = match layout {
        Layout::LivingRoom => living_room(&mut b, sx, sy),
        Layout::Office => office(&mut b, sx, sy),
        Layout::Bedroom => bedroom(&mut b, sx, sy),
        Layout::Kitchen => kitchen(&mut b, sx, sy),
    };
    let (wall, floor) = match layout {
        Layout::LivingRoom => (
            mat(
                [0.82, 0.78, 0.70],
                [0.70, 0.66, 0.58],
                Noise { scale: 0.35 },
            ),
            mat(
                [0.55, 0.38, 0.24],
                [0.38, 0.25, 0.15],
                Grain {
                    scale: 0.3,
                    axis: 0,
                },
            ),
        ),
        Layout::Office => (
            mat(
                [0.80, 0.82, 0.84],
                [0.62, 0.66, 0.70],
                Noise { scale: 0.25 },
            ),
            mat(
                [0.42, 0.44, 0.48],
                [0.28, 0.30, 0.34],
                Noise { scale: 0.12 },
            ),
        ),
        Layout::Bedroom => (
            mat(
                [0.70, 0.76, 0.82],
                [0.56, 0.62, 0.70],
                Stripes {
                    scale: 0.3,
                    axis: 2,
                },
            ),
            mat(
                [0.62, 0.48, 0.34],
                [0.45, 0.33, 0.22],
                Grain {
                    scale: 0.25,
                    axis: 1,
                },
            ),
        ),
        Layout::Kitchen => (
            mat([0.90, 0.88, 0.80], [0.64, 0.62, 0.54], Noise { scale: 0.2 }),
            mat(
                [0.85, 0.85, 0.82],
                [0.25, 0.27, 0.30],
                Checker { scale: 0.3 },
            ),
        ),
    };
    let mut scene = Scene {
        size: Vec3::from(size),
        objects: b.objects,
        decals: b.decals,
        wall,
        floor,
        ceiling: mat([0.92, 0.92, 0.90], [0.80, 0.80, 0.78], Noise { scale: 0.5 }),
        lights: vec![
            Light {
                pos: Vec3::new(sx * 0.3, sy * 0.35, sz - 0.15),
                intensity: 0.8,
            },
            Light {
                pos: Vec3::new(sx * 0.72, sy * 0.68, sz - 0.25),
                intensity: 0.6,
            },
        ],
        ambient,
        free,
        bvh: Default::default(),
    };
    scene.rebuild_bvh();
    scene
}

/// Door and window decals plus a picture, shared by all rooms.
fn openings(b: &mut Builder, sx: f32, sy: f32) {
    let door = mat(
        [0.55, 0.36, 0.22],
        [0.42, 0.27, 0.16],
        Grain {
            scale: 0.4,
            axis: 2,
        },
    );
    b.decal(
        Face::WallY0,
        [sx * 0.7, 0.0, sx * 0.7 + 0.9, 2.05],
        class::DOOR,
        door,
    );
    let glass = mat(
        [0.62, 0.78, 0.92],
        [0.85, 0.92, 0.98],
        Stripes {
            scale: 0.25,
            axis: 2,
        },
    );
    b.decal(
        Face::WallX1,
        [sy * 0.3, 0.9, sy * 0.3 + 1.3, 2.1],
        class::WINDOW,
        glass,
    );
    let art = mat([0.85, 0.3, 0.2], [0.15, 0.3, 0.6], Checker { scale: 0.09 });
    b.decal(
        Face::WallY1,
        [sx * 0.2, 1.2, sx * 0.2 + 0.8, 1.8],
        class::PICTURE,
        art,
    );
}

fn living_room(b: &mut Builder, sx: f32, sy: f32) -> [f32; 4] {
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

fn office(b: &mut Builder, sx: f32, sy: f32) -> [f32; 4] {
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

fn bedroom(b: &mut Builder, sx: f32, sy: f32) -> [f32; 4] {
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

fn kitchen(b: &mut Builder, sx: f32, sy: f32) -> [f32; 4] {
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

fn book_materials() -> Vec<super::scene::Material> {
    [
        ([0.70, 0.15, 0.12], [0.55, 0.10, 0.08]),
        ([0.15, 0.35, 0.65], [0.10, 0.25, 0.50]),
        ([0.85, 0.75, 0.30], [0.70, 0.60, 0.20]),
        ([0.20, 0.50, 0.25], [0.12, 0.38, 0.18]),
        ([0.90, 0.90, 0.85], [0.70, 0.70, 0.65]),
        ([0.35, 0.20, 0.45], [0.25, 0.12, 0.35]),
    ]
    .into_iter()
    .map(|(a, c)| {
        mat(
            a,
            c,
            Stripes {
                scale: 0.05,
                axis: 2,
            },
        )
    })
    .collect()
}
