//! The four procedural rooms. Positions are relative to the room size so a
//! config can stretch a room; furniture stands along the walls and the centre
//! (the camera's free rectangle) holds only low objects, which the camera
//! path clears in 3D. Each layout uses at least 12 classes.

mod bedroom;
mod kitchen;
mod living_room;
mod office;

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
        Layout::LivingRoom => living_room::build(&mut b, sx, sy),
        Layout::Office => office::build(&mut b, sx, sy),
        Layout::Bedroom => bedroom::build(&mut b, sx, sy),
        Layout::Kitchen => kitchen::build(&mut b, sx, sy),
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
pub(super) fn openings(b: &mut Builder, sx: f32, sy: f32) {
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

pub(super) fn book_materials() -> Vec<super::scene::Material> {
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
