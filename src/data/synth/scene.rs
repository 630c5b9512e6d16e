//! Scene description: semantic classes, primitives (boxes, vertical cylinders,
//! spheres, the room's interior faces and flat decals on them), materials and
//! lights. Coordinates are the *room frame*: metres, x and y horizontal, z up,
//! the interior spans `[0, size.x] × [0, size.y] × [0, size.z]`.

use super::bvh::Bvh;
use super::texture::Texture;
use glam::Vec3;

/// The class table shared by every layout, so a class id means the same thing
/// in every synthetic scene. Index = class id; id 0 is "unlabelled".
pub const CLASS_NAMES: [&str; 27] = [
    "unlabelled",
    "wall",
    "floor",
    "ceiling",
    "door",
    "window",
    "rug",
    "picture",
    "table",
    "chair",
    "sofa",
    "cabinet",
    "shelf",
    "lamp",
    "plant",
    "bed",
    "pillow",
    "desk",
    "monitor",
    "book",
    "box",
    "counter",
    "fridge",
    "stool",
    "vase",
    "whiteboard",
    "bin",
];

/// Number of logit channels `C = K + 1` of every synthetic scene (class ids `0..C`).
pub const NUM_CLASSES: usize = CLASS_NAMES.len();

/// Class ids by name (so layouts read as prose).
pub mod class {
    pub const WALL: u16 = 1;
    pub const FLOOR: u16 = 2;
    pub const CEILING: u16 = 3;
    pub const DOOR: u16 = 4;
    pub const WINDOW: u16 = 5;
    pub const RUG: u16 = 6;
    pub const PICTURE: u16 = 7;
    pub const TABLE: u16 = 8;
    pub const CHAIR: u16 = 9;
    pub const SOFA: u16 = 10;
    pub const CABINET: u16 = 11;
    pub const SHELF: u16 = 12;
    pub const LAMP: u16 = 13;
    pub const PLANT: u16 = 14;
    pub const BED: u16 = 15;
    pub const PILLOW: u16 = 16;
    pub const DESK: u16 = 17;
    pub const MONITOR: u16 = 18;
    pub const BOOK: u16 = 19;
    pub const BOX: u16 = 20;
    pub const COUNTER: u16 = 21;
    pub const FRIDGE: u16 = 22;
    pub const STOOL: u16 = 23;
    pub const VASE: u16 = 24;
    pub const WHITEBOARD: u16 = 25;
    pub const BIN: u16 = 26;
}

/// Surface appearance: two albedos mixed by a procedural pattern.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    pub a: Vec3,
    pub b: Vec3,
    pub texture: Texture,
}

/// A solid primitive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Axis-aligned box `[min, max]`.
    Box { min: Vec3, max: Vec3 },
    /// Vertical cylinder with axis through (cx, cy), radius r, z in [z0, z1], capped.
    Cylinder {
        cx: f32,
        cy: f32,
        r: f32,
        z0: f32,
        z1: f32,
    },
    /// Sphere.
    Sphere { c: Vec3, r: f32 },
}

/// One labelled solid object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Object {
    pub shape: Shape,
    pub class: u16,
    pub material: Material,
}

/// The six interior faces of the room.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Face {
    /// z = 0; decal coordinates (x, y).
    Floor,
    /// z = size.z; (x, y).
    Ceiling,
    /// x = 0; (y, z).
    WallX0,
    /// x = size.x; (y, z).
    WallX1,
    /// y = 0; (x, z).
    WallY0,
    /// y = size.y; (x, z).
    WallY1,
}

/// A flat rectangle lying exactly in a room face (rug, poster, door, window):
/// a label boundary with no depth edge. `rect = [u0, v0, u1, v1]` in the
/// face's coordinates (see [`Face`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decal {
    pub face: Face,
    pub rect: [f32; 4],
    pub class: u16,
    pub material: Material,
}

/// A point light (no shadows).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    pub pos: Vec3,
    pub intensity: f32,
}

/// A complete room.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub size: Vec3,
    pub objects: Vec<Object>,
    /// Later decals are drawn over earlier ones on the same face.
    pub decals: Vec<Decal>,
    pub wall: Material,
    pub floor: Material,
    pub ceiling: Material,
    pub lights: Vec<Light>,
    pub ambient: f32,
    /// Horizontal rectangle `[x0, y0, x1, y1]` the camera path circles in.
    pub free: [f32; 4],
    /// Acceleration structure over `objects`; rebuild with [`Scene::rebuild_bvh`]
    /// after changing them.
    pub bvh: Bvh,
}

/// What a ray hit: distance parameter, unit normal facing the ray, class and material.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    pub t: f32,
    pub normal: Vec3,
    pub class: u16,
    pub material: Material,
    /// Object index, or `u32::MAX - face` for a room face (decals included).
    pub object: u32,
}

const EPS: f32 = 1e-5;

impl Shape {
    /// Smallest `t > EPS` with `o + t d` on the surface, and the outward normal.
    /// `d` need not be unit length.
    #[inline]
    pub fn intersect(&self, o: Vec3, d: Vec3, inv_d: Vec3) -> Option<(f32, Vec3)> {
        match *self {
            Shape::Box { min, max } => {
                let t0 = (min - o) * inv_d;
                let t1 = (max - o) * inv_d;
                let lo = t0.min(t1);
                let hi = t0.max(t1);
                let tn = lo.max_element();
                let tf = hi.min_element();
                if tn > tf || tn <= EPS {
                    return None;
                }
                let n = if tn == lo.x {
                    Vec3::new(-d.x.signum(), 0.0, 0.0)
                } else if tn == lo.y {
                    Vec3::new(0.0, -d.y.signum(), 0.0)
                } else {
                    Vec3::new(0.0, 0.0, -d.z.signum())
                };
                Some((tn, n))
            }
            Shape::Sphere { c, r } => {
                let oc = o - c;
                let a = d.length_squared();
                let b = oc.dot(d);
                let cc = oc.length_squared() - r * r;
                let disc = b * b - a * cc;
                if disc < 0.0 {
                    return None;
                }
                let t = (-b - disc.sqrt()) / a;
                if t <= EPS {
                    return None;
                }
                Some((t, (o + d * t - c) / r))
            }
            Shape::Cylinder { cx, cy, r, z0, z1 } => {
                let mut best: Option<(f32, Vec3)> = None;
                let (ox, oy) = (o.x - cx, o.y - cy);
                let a = d.x * d.x + d.y * d.y;
                if a > 1e-12 {
                    let b = ox * d.x + oy * d.y;
                    let c = ox * ox + oy * oy - r * r;
                    let disc = b * b - a * c;
                    if disc >= 0.0 {
                        let t = (-b - disc.sqrt()) / a;
                        let z = o.z + t * d.z;
                        if t > EPS && z >= z0 && z <= z1 {
                            let n = Vec3::new(ox + t * d.x, oy + t * d.y, 0.0) / r;
                            best = Some((t, n));
                        }
                    }
                }
                if d.z.abs() > 1e-12 {
                    for (zc, nz) in [(z0, -1.0f32), (z1, 1.0)] {
                        let t = (zc - o.z) * inv_d.z;
                        if t > EPS && best.is_none_or(|(bt, _)| t < bt) {
                            let (px, py) = (ox + t * d.x, oy + t * d.y);
                            if px * px + py * py <= r * r {
                                best = Some((t, Vec3::new(0.0, 0.0, nz)));
                            }
                        }
                    }
                }
                best
            }
        }
    }

    /// Axis-aligned bounding box `(min, max)`.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        match *self {
            Shape::Box { min, max } => (min, max),
            Shape::Sphere { c, r } => (c - Vec3::splat(r), c + Vec3::splat(r)),
            Shape::Cylinder { cx, cy, r, z0, z1 } => {
                (Vec3::new(cx - r, cy - r, z0), Vec3::new(cx + r, cy + r, z1))
            }
        }
    }
}

impl Face {
    /// The face's in-plane (u, v) coordinates of a point.
    #[inline]
    pub fn uv(self, p: Vec3) -> (f32, f32) {
        match self {
            Face::Floor | Face::Ceiling => (p.x, p.y),
            Face::WallX0 | Face::WallX1 => (p.y, p.z),
            Face::WallY0 | Face::WallY1 => (p.x, p.z),
        }
    }
}

impl Scene {
    /// Closest hit along `o + t d` (t > 0). `o` must be inside the room, so
    /// every ray hits at least a room face.
    pub fn trace(&self, o: Vec3, d: Vec3) -> Hit {
        let inv_d = d.recip();
        let (t_room, face) = self.room_exit(o, d, inv_d);
        let best = self.bvh.trace(&self.objects, o, d, inv_d, t_room);
        self.finish_hit(o, d, t_room, face, best)
    }

    /// [`Scene::trace`] without the BVH: tests every object (reference for tests).
    pub fn trace_brute(&self, o: Vec3, d: Vec3) -> Hit {
        let inv_d = d.recip();
        let (t_room, face) = self.room_exit(o, d, inv_d);
        let mut best: Option<(f32, Vec3, usize)> = None;
        let mut best_t = t_room;
        for (i, ob) in self.objects.iter().enumerate() {
            if let Some((t, n)) = ob.shape.intersect(o, d, inv_d) {
                if t < best_t {
                    best_t = t;
                    best = Some((t, n, i));
                }
            }
        }
        self.finish_hit(o, d, t_room, face, best)
    }

    /// Rebuilds the BVH (call after editing `objects`).
    pub fn rebuild_bvh(&mut self) {
        self.bvh = Bvh::build(&self.objects);
    }

    fn finish_hit(
        &self,
        o: Vec3,
        d: Vec3,
        t_room: f32,
        face: Face,
        best: Option<(f32, Vec3, usize)>,
    ) -> Hit {
        if let Some((t, n, i)) = best {
            let ob = &self.objects[i];
            return Hit {
                t,
                normal: n,
                class: ob.class,
                material: ob.material,
                object: i as u32,
            };
        }
        let p = o + d * t_room;
        let (u, v) = face.uv(p);
        let decal = self.decals.iter().rev().find(|dc| {
            dc.face == face
                && u >= dc.rect[0]
                && u <= dc.rect[2]
                && v >= dc.rect[1]
                && v <= dc.rect[3]
        });
        let (class, material) = match (decal, face) {
            (Some(dc), _) => (dc.class, dc.material),
            (None, Face::Floor) => (class::FLOOR, self.floor),
            (None, Face::Ceiling) => (class::CEILING, self.ceiling),
            (None, _) => (class::WALL, self.wall),
        };
        let normal = match face {
            Face::Floor => Vec3::Z,
            Face::Ceiling => -Vec3::Z,
            Face::WallX0 => Vec3::X,
            Face::WallX1 => -Vec3::X,
            Face::WallY0 => Vec3::Y,
            Face::WallY1 => -Vec3::Y,
        };
        Hit {
            t: t_room,
            normal,
            class,
            material,
            object: u32::MAX - face as u32,
        }
    }

    /// Where a ray from inside leaves the room box, and through which face.
    #[inline]
    fn room_exit(&self, o: Vec3, d: Vec3, inv_d: Vec3) -> (f32, Face) {
        let axis = |dv: f32, iv: f32, ov: f32, hi: f32, lo_face: Face, hi_face: Face| {
            if dv > 0.0 {
                ((hi - ov) * iv, hi_face)
            } else if dv < 0.0 {
                (-ov * iv, lo_face)
            } else {
                (f32::INFINITY, lo_face)
            }
        };
        let s = self.size;
        let cands = [
            axis(d.x, inv_d.x, o.x, s.x, Face::WallX0, Face::WallX1),
            axis(d.y, inv_d.y, o.y, s.y, Face::WallY0, Face::WallY1),
            axis(d.z, inv_d.z, o.z, s.z, Face::Floor, Face::Ceiling),
        ];
        let mut best = cands[0];
        for c in &cands[1..] {
            if c.0 < best.0 {
                best = *c;
            }
        }
        best
    }

    /// Lambertian shading of a hit point: `albedo · (ambient + (1 − ambient) · Σ diffuse)`.
    /// `footprint` is the surface size of one (sub)pixel in metres, used to band-limit the texture.
    #[inline]
    pub fn shade(&self, hit: &Hit, p: Vec3, footprint: f32) -> Vec3 {
        let t = hit.material.texture.eval(p, hit.normal, footprint);
        let albedo = hit.material.a.lerp(hit.material.b, t);
        let mut diffuse = 0.0f32;
        for l in &self.lights {
            let to = l.pos - p;
            let d2 = to.length_squared();
            let cos = hit.normal.dot(to) / d2.sqrt();
            if cos > 0.0 {
                diffuse += l.intensity * cos / (1.0 + 0.08 * d2);
            }
        }
        let light = self.ambient + (1.0 - self.ambient) * diffuse.min(1.5);
        (albedo * light).clamp(Vec3::ZERO, Vec3::ONE)
    }

    /// Class ids used by any object, decal or room face (sorted, unique).
    pub fn classes_used(&self) -> Vec<u16> {
        let mut v: Vec<u16> = [class::WALL, class::FLOOR, class::CEILING]
            .into_iter()
            .chain(self.objects.iter().map(|o| o.class))
            .chain(self.decals.iter().map(|d| d.class))
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    /// Distance from a point to the nearest object bounding box or room face.
    pub fn clearance(&self, p: Vec3) -> f32 {
        let mut best = p.min_element().min((self.size - p).min_element());
        for o in &self.objects {
            let (lo, hi) = o.shape.bounds();
            let q = p.clamp(lo, hi);
            best = best.min((p - q).length());
        }
        best
    }
}
