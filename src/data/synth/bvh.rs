//! A small bounding-volume hierarchy over the scene's objects (median split
//! on the longest axis, up to 4 objects per leaf). Traversal visits the
//! nearer child first and returns exactly the closest hit that testing every
//! object would return (ties resolve to the lower object index).

use super::scene::Object;
use glam::Vec3;

#[derive(Clone, Copy, Debug, PartialEq)]
struct Node {
    min: Vec3,
    max: Vec3,
    /// Leaf: first index into `order`; inner: index of the left child (right = left + 1).
    first: u32,
    /// Number of objects (0 = inner node).
    count: u32,
}

/// The hierarchy: nodes plus the object order its leaves refer to.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
}

const LEAF: usize = 4;

impl Bvh {
    /// Builds the hierarchy over `objects` (deterministic: stable sorts only).
    pub fn build(objects: &[Object]) -> Self {
        if objects.is_empty() {
            return Self::default();
        }
        let bounds: Vec<(Vec3, Vec3)> = objects.iter().map(|o| o.shape.bounds()).collect();
        let mut order: Vec<u32> = (0..objects.len() as u32).collect();
        let mut nodes = vec![Node {
            min: Vec3::ZERO,
            max: Vec3::ZERO,
            first: 0,
            count: 0,
        }];
        // (node index, range start, range end)
        let mut todo = vec![(0usize, 0usize, objects.len())];
        while let Some((ni, s, e)) = todo.pop() {
            let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
            for &o in &order[s..e] {
                lo = lo.min(bounds[o as usize].0);
                hi = hi.max(bounds[o as usize].1);
            }
            nodes[ni].min = lo;
            nodes[ni].max = hi;
            if e - s <= LEAF {
                nodes[ni].first = s as u32;
                nodes[ni].count = (e - s) as u32;
                continue;
            }
            let ext = hi - lo;
            let axis = if ext.x >= ext.y && ext.x >= ext.z {
                0
            } else if ext.y >= ext.z {
                1
            } else {
                2
            };
            order[s..e].sort_by(|&a, &b| {
                let ca = bounds[a as usize].0[axis] + bounds[a as usize].1[axis];
                let cb = bounds[b as usize].0[axis] + bounds[b as usize].1[axis];
                ca.total_cmp(&cb)
            });
            let mid = (s + e) / 2;
            let left = nodes.len();
            for _ in 0..2 {
                nodes.push(Node {
                    min: Vec3::ZERO,
                    max: Vec3::ZERO,
                    first: 0,
                    count: 0,
                });
            }
            nodes[ni].first = left as u32;
            todo.push((left, s, mid));
            todo.push((left + 1, mid, e));
        }
        Self { nodes, order }
    }

    /// Entry distance of the ray into a node's box, if it enters before `tmax`.
    #[inline]
    fn enter(n: &Node, o: Vec3, inv_d: Vec3, tmax: f32) -> Option<f32> {
        let t0 = (n.min - o) * inv_d;
        let t1 = (n.max - o) * inv_d;
        let tn = t0.min(t1).max_element().max(0.0);
        let tf = t0.max(t1).min_element();
        (tn <= tf && tn <= tmax).then_some(tn)
    }

    /// Closest object hit with `t < tmax`: (t, outward normal, object index).
    pub fn trace(
        &self,
        objects: &[Object],
        o: Vec3,
        d: Vec3,
        inv_d: Vec3,
        tmax: f32,
    ) -> Option<(f32, Vec3, usize)> {
        if self.nodes.is_empty() {
            return None;
        }
        let mut best: Option<(f32, Vec3, usize)> = None;
        let mut best_t = tmax;
        // Stack of (node, entry distance) so a popped node is only re-checked
        // against the current best, not re-intersected.
        let mut stack = [(0u32, 0.0f32); 64];
        let mut sp = 0usize;
        let t0 = Self::enter(&self.nodes[0], o, inv_d, best_t)?;
        stack[sp] = (0, t0);
        sp += 1;
        while sp > 0 {
            sp -= 1;
            let (ni, tn) = stack[sp];
            if tn > best_t {
                continue;
            }
            let n = &self.nodes[ni as usize];
            if n.count > 0 {
                for &oi in &self.order[n.first as usize..(n.first + n.count) as usize] {
                    let oi = oi as usize;
                    if let Some((t, nn)) = objects[oi].shape.intersect(o, d, inv_d) {
                        let better = t < best_t || (t == best_t && best.is_some_and(|b| oi < b.2));
                        if better {
                            best_t = t;
                            best = Some((t, nn, oi));
                        }
                    }
                }
                continue;
            }
            let (l, r) = (n.first, n.first + 1);
            let tl = Self::enter(&self.nodes[l as usize], o, inv_d, best_t);
            let tr = Self::enter(&self.nodes[r as usize], o, inv_d, best_t);
            // Push the farther child first so the nearer one is popped next.
            match (tl, tr) {
                (Some(a), Some(b)) => {
                    let (near, far) = if a <= b {
                        ((l, a), (r, b))
                    } else {
                        ((r, b), (l, a))
                    };
                    stack[sp] = far;
                    stack[sp + 1] = near;
                    sp += 2;
                }
                (Some(a), None) => {
                    stack[sp] = (l, a);
                    sp += 1;
                }
                (None, Some(b)) => {
                    stack[sp] = (r, b);
                    sp += 1;
                }
                (None, None) => {}
            }
        }
        best
    }
}
