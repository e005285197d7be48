//! A bounding volume hierarchy over the scene's objects, built once per scene with the surface
//! area heuristic, so that a ray tests a handful of boxes instead of every object.

use crate::geometry::{Aabb, Ray, Vec3};

const LEAF_SIZE: usize = 2;
const BINS: usize = 12;

#[derive(Clone, Copy, Debug)]
struct Node {
    bounds: Aabb,
    /// Leaf: index of the first item in `order`; inner: index of the second child (the first
    /// child directly follows its parent).
    offset: u32,
    /// Number of items in a leaf, 0 for inner nodes.
    count: u32,
    /// Split axis of an inner node, to visit the nearer child first.
    axis: u8,
}

/// The hierarchy; items are referred to by their index in the slice it was built from.
#[derive(Clone, Debug, Default)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
}

impl Bvh {
    /// Builds the tree over the items' bounds.
    #[must_use]
    pub fn build(bounds: &[Aabb]) -> Self {
        let mut bvh = Self {
            nodes: Vec::with_capacity(bounds.len() * 2),
            order: (0..u32::try_from(bounds.len()).unwrap_or(u32::MAX)).collect(),
        };
        if !bounds.is_empty() {
            bvh.build_node(bounds, 0, bounds.len());
        }
        bvh
    }

    fn build_node(&mut self, bounds: &[Aabb], start: usize, end: usize) -> usize {
        let index = self.nodes.len();
        let items = &self.order[start..end];
        let node_bounds = items
            .iter()
            .fold(Aabb::EMPTY, |acc, &i| acc.union(&bounds[i as usize]));
        let centroid_bounds = items.iter().fold(Aabb::EMPTY, |acc, &i| {
            let c = bounds[i as usize].centre();
            acc.union(&Aabb { min: c, max: c })
        });
        self.nodes.push(Node {
            bounds: node_bounds,
            offset: u32::try_from(start).unwrap_or(0),
            count: u32::try_from(end - start).unwrap_or(0),
            axis: 0,
        });
        if end - start <= LEAF_SIZE {
            return index;
        }
        let extent = centroid_bounds.max - centroid_bounds.min;
        let axis = extent.imax();
        if extent[axis] <= 0.0 {
            return index;
        }
        let mid = self.sah_split(bounds, start, end, axis, &centroid_bounds);
        self.build_node(bounds, start, mid);
        let second = self.build_node(bounds, mid, end);
        let node = &mut self.nodes[index];
        node.offset = u32::try_from(second).unwrap_or(0);
        node.count = 0;
        node.axis = u8::try_from(axis).unwrap_or(0);
        index
    }

    /// Partitions `order[start..end]` along `axis` at the binned SAH optimum; returns the split.
    fn sah_split(
        &mut self,
        bounds: &[Aabb],
        start: usize,
        end: usize,
        axis: usize,
        centroids: &Aabb,
    ) -> usize {
        let lo = centroids.min[axis];
        #[expect(clippy::cast_precision_loss)] // a small constant
        let scale = BINS as f32 / (centroids.max[axis] - lo);
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let bin_of = |b: &Aabb| (((b.centre()[axis] - lo) * scale) as usize).min(BINS - 1);
        let mut bin_bounds = [Aabb::EMPTY; BINS];
        let mut bin_counts = [0usize; BINS];
        for &i in &self.order[start..end] {
            let b = &bounds[i as usize];
            let k = bin_of(b);
            bin_bounds[k] = bin_bounds[k].union(b);
            bin_counts[k] += 1;
        }
        let mut best = (f32::INFINITY, 1);
        for split in 1..BINS {
            let (mut left, mut right) = (Aabb::EMPTY, Aabb::EMPTY);
            let (mut nl, mut nr) = (0, 0);
            for k in 0..split {
                left = left.union(&bin_bounds[k]);
                nl += bin_counts[k];
            }
            for k in split..BINS {
                right = right.union(&bin_bounds[k]);
                nr += bin_counts[k];
            }
            if nl == 0 || nr == 0 {
                continue;
            }
            #[expect(clippy::cast_precision_loss)]
            let cost = left.surface_area() * nl as f32 + right.surface_area() * nr as f32;
            if cost < best.0 {
                best = (cost, split);
            }
        }
        let slice = &mut self.order[start..end];
        slice.sort_by_key(|&i| bin_of(&bounds[i as usize]) >= best.1);
        let left_count = slice
            .iter()
            .filter(|&&i| bin_of(&bounds[i as usize]) < best.1)
            .count();
        if left_count == 0 || left_count == end - start {
            start + (end - start) / 2
        } else {
            start + left_count
        }
    }

    /// Visits the items whose boxes the ray meets before `t_max`, nearer subtrees first.
    /// `visit(item, t_max)` returns the new `t_max` (smaller after a hit) or `None` to stop.
    ///
    /// Children are tested at their parent, so only boxes the ray meets are pushed, nearer one
    /// on top; a popped entry whose entry distance is beyond the current `t_max` is skipped.
    #[inline]
    pub fn traverse(
        &self,
        ray: &Ray,
        mut t_max: f32,
        mut visit: impl FnMut(usize, f32) -> Option<f32>,
    ) {
        let Some(root) = self.nodes.first() else {
            return;
        };
        let Some(t_root) = root.bounds.hit(ray, t_max) else {
            return;
        };
        let mut stack = [(0u32, 0f32); 64];
        stack[0] = (0, t_root);
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let (index, t_entry) = stack[top];
            if t_entry > t_max {
                continue;
            }
            let node = &self.nodes[index as usize];
            if node.count > 0 {
                let first = node.offset as usize;
                for &item in &self.order[first..first + node.count as usize] {
                    match visit(item as usize, t_max) {
                        Some(t) => t_max = t,
                        None => return,
                    }
                }
                continue;
            }
            let (a, b) = (index + 1, node.offset);
            let hit_a = self.nodes[a as usize].bounds.hit(ray, t_max);
            let hit_b = self.nodes[b as usize].bounds.hit(ray, t_max);
            match (hit_a, hit_b) {
                (Some(ta), Some(tb)) if top + 2 <= stack.len() => {
                    let (near, far) = if ta <= tb {
                        ((a, ta), (b, tb))
                    } else {
                        ((b, tb), (a, ta))
                    };
                    stack[top] = far;
                    stack[top + 1] = near;
                    top += 2;
                }
                (Some(ta), None) => {
                    stack[top] = (a, ta);
                    top += 1;
                }
                (None, Some(tb)) => {
                    stack[top] = (b, tb);
                    top += 1;
                }
                _ => {}
            }
        }
    }

    /// Closest-hit walk for four rays sharing `origin` (component-wise inverse directions in
    /// `inv[axis][lane]`): a node is entered when any lane meets it before its `t_max`.
    /// `visit(item, t_max)` tests the item on every lane and lowers the lanes' `t_max`.
    #[inline]
    pub fn traverse4(
        &self,
        origin: &Vec3,
        inv: &[[f32; 4]; 3],
        t_max: &mut [f32; 4],
        mut visit: impl FnMut(usize, &mut [f32; 4]),
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = [0u32; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let index = stack[top];
            let node = &self.nodes[index as usize];
            if !node.bounds.hit4(origin, inv, t_max) {
                continue;
            }
            if node.count > 0 {
                let first = node.offset as usize;
                for &item in &self.order[first..first + node.count as usize] {
                    visit(item as usize, t_max);
                }
            } else if top + 2 <= stack.len() {
                let (first, second) = (index + 1, node.offset);
                let (near, far) = if inv[usize::from(node.axis)][0] >= 0.0 {
                    (first, second)
                } else {
                    (second, first)
                };
                stack[top] = far;
                stack[top + 1] = near;
                top += 2;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Shape, Vec3};

    /// The tree must find exactly what a test against every shape finds.
    #[test]
    fn agrees_with_brute_force() {
        let mut shapes = Vec::new();
        for i in 0..20 {
            for j in 0..15 {
                #[expect(clippy::cast_precision_loss)]
                let (x, y) = (i as f32 * 0.7, j as f32 * 0.9);
                shapes.push(Shape::cuboid(
                    Vec3::new(x, y, (x * 1.3 + y).sin()),
                    Vec3::new(0.3, 0.4, 0.5),
                    x + y,
                ));
            }
        }
        let bounds: Vec<_> = shapes.iter().map(Shape::bounds).collect();
        let bvh = Bvh::build(&bounds);
        for k in 0..500 {
            #[expect(clippy::cast_precision_loss)]
            let a = k as f32 * 0.0123;
            let ray = Ray::new(
                Vec3::new(-2.0, 6.0, 0.2),
                Vec3::new(a.cos(), a.sin() * 0.8, (a * 3.0).sin() * 0.3),
            );
            let brute = shapes
                .iter()
                .filter_map(|s| s.intersect(&ray, 1e9).map(|h| h.t))
                .fold(f32::INFINITY, f32::min);
            let mut best = f32::INFINITY;
            bvh.traverse(&ray, 1e9, |i, t_max| {
                if let Some(h) = shapes[i].intersect(&ray, t_max) {
                    best = best.min(h.t);
                    return Some(h.t);
                }
                Some(t_max)
            });
            assert_eq!(best.to_bits(), brute.to_bits(), "ray {k}");
        }
    }
}
