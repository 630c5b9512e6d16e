//! Furniture built from primitives. Every builder takes a footprint on the
//! floor (room frame, metres, z up) and appends labelled objects; thin parts
//! (legs, poles, shelf boards) and objects in front of others (chairs at a
//! table, books on shelves, pillows on a sofa) give occlusion edges.

use super::scene::{Decal, Face, Material, Object, Shape, class};
use super::texture::Texture;
use glam::Vec3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A material from two sRGB-ish albedos in [0, 1] and a texture.
pub fn mat(a: [f32; 3], b: [f32; 3], texture: Texture) -> Material {
    Material {
        a: Vec3::from(a),
        b: Vec3::from(b),
        texture,
    }
}

/// Accumulates objects and decals; `jitter` is the seeded furniture offset.
pub struct Builder {
    pub objects: Vec<Object>,
    pub decals: Vec<Decal>,
    pub rng: ChaCha8Rng,
    pub jitter: f32,
}

impl Builder {
    /// A random horizontal offset in `[-jitter, jitter]²` for one furniture group.
    pub fn offset(&mut self) -> (f32, f32) {
        let j = self.jitter;
        if j <= 0.0 {
            return (0.0, 0.0);
        }
        (self.rng.random_range(-j..=j), self.rng.random_range(-j..=j))
    }

    fn push(&mut self, shape: Shape, class: u16, material: Material) {
        self.objects.push(Object {
            shape,
            class,
            material,
        });
    }

    /// Axis-aligned box.
    pub fn cuboid(&mut self, min: [f32; 3], max: [f32; 3], class: u16, m: Material) {
        self.push(
            Shape::Box {
                min: Vec3::from(min),
                max: Vec3::from(max),
            },
            class,
            m,
        );
    }

    /// Vertical capped cylinder.
    pub fn cylinder(&mut self, c: [f32; 2], r: f32, z: [f32; 2], class: u16, m: Material) {
        self.push(
            Shape::Cylinder {
                cx: c[0],
                cy: c[1],
                r,
                z0: z[0],
                z1: z[1],
            },
            class,
            m,
        );
    }

    /// Sphere.
    pub fn sphere(&mut self, c: [f32; 3], r: f32, class: u16, m: Material) {
        self.push(
            Shape::Sphere {
                c: Vec3::from(c),
                r,
            },
            class,
            m,
        );
    }

    /// A flat decal in a room face, `rect = [u0, v0, u1, v1]` (see [`Face`]).
    pub fn decal(&mut self, face: Face, rect: [f32; 4], class: u16, m: Material) {
        self.decals.push(Decal {
            face,
            rect,
            class,
            material: m,
        });
    }

    /// Table (or desk) with its top at height `h`, footprint `[x0, y0, x1, y1]`, four thin legs.
    pub fn table(&mut self, fp: [f32; 4], h: f32, class: u16, top: Material, legs: Material) {
        let [x0, y0, x1, y1] = fp;
        self.cuboid([x0, y0, h - 0.04], [x1, y1, h], class, top);
        let r = 0.022;
        let inset = 0.06;
        for (x, y) in [
            (x0 + inset, y0 + inset),
            (x1 - inset, y0 + inset),
            (x0 + inset, y1 - inset),
            (x1 - inset, y1 - inset),
        ] {
            self.cylinder([x, y], r, [0.0, h - 0.04], class, legs);
        }
    }

    /// Chair centred at (x, y); `back` = direction (unit axis, ±x or ±y) of the backrest.
    pub fn chair(&mut self, x: f32, y: f32, back: [f32; 2], seat: Material, frame: Material) {
        let s = 0.22;
        let h = 0.46;
        self.cuboid(
            [x - s, y - s, h - 0.05],
            [x + s, y + s, h],
            class::CHAIR,
            seat,
        );
        for (dx, dy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
            self.cylinder(
                [x + dx * (s - 0.03), y + dy * (s - 0.03)],
                0.016,
                [0.0, h - 0.05],
                class::CHAIR,
                frame,
            );
        }
        // Backrest: a thin slab on the `back` side, up to 0.9 m.
        let (bx, by) = (back[0], back[1]);
        let (cx, cy) = (x + bx * (s - 0.02), y + by * (s - 0.02));
        let (hx, hy) = if bx.abs() > 0.5 { (0.02, s) } else { (s, 0.02) };
        self.cuboid(
            [cx - hx, cy - hy, h],
            [cx + hx, cy + hy, 0.9],
            class::CHAIR,
            seat,
        );
    }

    /// Sofa against a wall; `fp` footprint, `back_y` true = backrest at the high-y side.
    pub fn sofa(&mut self, fp: [f32; 4], back_high_y: bool, body: Material, pillow: Material) {
        let [x0, y0, x1, y1] = fp;
        self.cuboid([x0, y0, 0.0], [x1, y1, 0.42], class::SOFA, body);
        let (by0, by1) = if back_high_y {
            (y1 - 0.2, y1)
        } else {
            (y0, y0 + 0.2)
        };
        self.cuboid([x0, by0, 0.42], [x1, by1, 0.85], class::SOFA, body);
        self.cuboid([x0, y0, 0.42], [x0 + 0.18, y1, 0.62], class::SOFA, body);
        self.cuboid([x1 - 0.18, y0, 0.42], [x1, y1, 0.62], class::SOFA, body);
        // Two pillows leaning on the backrest.
        let (py0, py1) = if back_high_y {
            (by0 - 0.14, by0)
        } else {
            (by1, by1 + 0.14)
        };
        let w = x1 - x0;
        for k in [0.3f32, 0.7] {
            let cx = x0 + k * w;
            self.cuboid(
                [cx - 0.2, py0, 0.42],
                [cx + 0.2, py1, 0.78],
                class::PILLOW,
                pillow,
            );
        }
    }

    /// Bookshelf with side panels, `n` boards and rows of books; `front_high` = open towards +axis.
    #[allow(clippy::too_many_arguments)]
    pub fn shelf(
        &mut self,
        fp: [f32; 4],
        h: f32,
        n: usize,
        along_x: bool,
        wood: Material,
        book_mats: &[Material],
    ) {
        let [x0, y0, x1, y1] = fp;
        let t = 0.025;
        if along_x {
            self.cuboid([x0, y0, 0.0], [x0 + t, y1, h], class::SHELF, wood);
            self.cuboid([x1 - t, y0, 0.0], [x1, y1, h], class::SHELF, wood);
        } else {
            self.cuboid([x0, y0, 0.0], [x1, y0 + t, h], class::SHELF, wood);
            self.cuboid([x0, y1 - t, 0.0], [x1, y1, h], class::SHELF, wood);
        }
        let gap = h / n as f32;
        for i in 0..n {
            let z = 0.05 + i as f32 * gap;
            self.cuboid([x0, y0, z], [x1, y1, z + t], class::SHELF, wood);
            // Books along the board; widths and heights from the seeded RNG.
            let (lo, hi) = if along_x {
                (x0 + t, x1 - t)
            } else {
                (y0 + t, y1 - t)
            };
            let mut s = lo + 0.02;
            let mut k = 0;
            while s < hi - 0.06 && i + 1 < n {
                let bw = self.rng.random_range(0.025..0.06f32).min(hi - s);
                let bh = self.rng.random_range(0.6..0.85f32) * (gap - t);
                let m = book_mats[k % book_mats.len()];
                let zb = z + t;
                if along_x {
                    self.cuboid(
                        [s, y0 + 0.03, zb],
                        [s + bw, y1 - 0.02, zb + bh],
                        class::BOOK,
                        m,
                    );
                } else {
                    self.cuboid(
                        [x0 + 0.03, s, zb],
                        [x1 - 0.02, s + bw, zb + bh],
                        class::BOOK,
                        m,
                    );
                }
                s += bw + self.rng.random_range(0.0..0.02f32);
                k += 1;
                if self.rng.random_range(0.0..1.0f32) < 0.12 {
                    s += 0.1; // a gap in the row
                }
            }
        }
    }

    /// Floor lamp: base disc, thin pole, shade.
    pub fn floor_lamp(&mut self, x: f32, y: f32, metal: Material, shade: Material) {
        self.cylinder([x, y], 0.14, [0.0, 0.03], class::LAMP, metal);
        self.cylinder([x, y], 0.015, [0.03, 1.45], class::LAMP, metal);
        self.cylinder([x, y], 0.2, [1.45, 1.75], class::LAMP, shade);
    }

    /// Potted plant: cylindrical pot and a cluster of foliage spheres.
    pub fn plant(&mut self, x: f32, y: f32, size: f32, pot: Material, leaves: Material) {
        self.cylinder([x, y], 0.16 * size, [0.0, 0.35 * size], class::PLANT, pot);
        let z = 0.35 * size;
        self.sphere([x, y, z + 0.3 * size], 0.28 * size, class::PLANT, leaves);
        self.sphere(
            [x + 0.15 * size, y - 0.1 * size, z + 0.55 * size],
            0.2 * size,
            class::PLANT,
            leaves,
        );
        self.sphere(
            [x - 0.12 * size, y + 0.12 * size, z + 0.62 * size],
            0.17 * size,
            class::PLANT,
            leaves,
        );
    }

    /// Vase standing at height `z`: body cylinder and a ball on top.
    pub fn vase(&mut self, x: f32, y: f32, z: f32, m: Material, flower: Material) {
        self.cylinder([x, y], 0.06, [z, z + 0.25], class::VASE, m);
        self.sphere([x, y, z + 0.32], 0.08, class::PLANT, flower);
    }

    /// Desk monitor on a stand at desk height `z`, facing ±y (`facing_neg_y`) or along x.
    pub fn monitor(&mut self, x: f32, y: f32, z: f32, along_x: bool, screen: Material) {
        self.cylinder([x, y], 0.08, [z, z + 0.02], class::MONITOR, screen);
        self.cylinder([x, y], 0.02, [z + 0.02, z + 0.15], class::MONITOR, screen);
        let (hx, hy) = if along_x { (0.27, 0.02) } else { (0.02, 0.27) };
        self.cuboid(
            [x - hx, y - hy, z + 0.12],
            [x + hx, y + hy, z + 0.45],
            class::MONITOR,
            screen,
        );
    }

    /// Stool: round seat on three thin legs.
    pub fn stool(&mut self, x: f32, y: f32, h: f32, seat: Material, legs: Material) {
        self.cylinder([x, y], 0.17, [h - 0.05, h], class::STOOL, seat);
        for k in 0..3 {
            let a = k as f32 * std::f32::consts::TAU / 3.0 + 0.4;
            self.cylinder(
                [x + 0.12 * a.cos(), y + 0.12 * a.sin()],
                0.015,
                [0.0, h - 0.05],
                class::STOOL,
                legs,
            );
        }
    }
}
