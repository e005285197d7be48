//! Rays and the primitive shapes scenes are built from, with their exact intersections.
//!
//! Ray directions are not normalised: the renderer uses `direction = R · K⁻¹ · (u, v, 1)`, so the
//! ray parameter `t` of a hit is directly its depth along the optical axis.

use nalgebra::{Vector2, Vector3};

pub type Vec3 = Vector3<f32>;

/// A ray `origin + t · direction`.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub origin: Vec3,
    pub direction: Vec3,
    /// Component-wise reciprocal of `direction`, for slab tests.
    pub inv_direction: Vec3,
}

impl Ray {
    #[must_use]
    pub fn new(origin: Vec3, direction: Vec3) -> Self {
        Self {
            origin,
            direction,
            inv_direction: direction.map(|d| 1.0 / d),
        }
    }

    #[must_use]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.direction * t
    }
}

/// An axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub const EMPTY: Self = Self {
        min: Vec3::new(f32::INFINITY, f32::INFINITY, f32::INFINITY),
        max: Vec3::new(f32::NEG_INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY),
    };

    #[must_use]
    pub fn union(&self, other: &Self) -> Self {
        Self {
            min: self.min.inf(&other.min),
            max: self.max.sup(&other.max),
        }
    }

    #[must_use]
    pub fn centre(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    #[must_use]
    pub fn surface_area(&self) -> f32 {
        let e = (self.max - self.min).map(|v| v.max(0.0));
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    /// Slab test: the entry distance if the ray meets the box within `(0, t_max)`.
    /// Written out per axis: this is the renderer's innermost loop.
    #[inline]
    #[must_use]
    pub fn hit(&self, ray: &Ray, t_max: f32) -> Option<f32> {
        let (o, inv) = (&ray.origin, &ray.inv_direction);
        let (ax, bx) = ((self.min.x - o.x) * inv.x, (self.max.x - o.x) * inv.x);
        let (ay, by) = ((self.min.y - o.y) * inv.y, (self.max.y - o.y) * inv.y);
        let (az, bz) = ((self.min.z - o.z) * inv.z, (self.max.z - o.z) * inv.z);
        let near = ax.min(bx).max(ay.min(by)).max(az.min(bz)).max(0.0);
        let far = ax.max(bx).min(ay.max(by)).min(az.max(bz)).min(t_max);
        (near <= far).then_some(near)
    }

    /// Slab test of four rays from one origin against the box: whether any lane meets it
    /// within `(0, t_max[lane])`. Lanes are independent, so this vectorises.
    #[inline]
    #[must_use]
    pub fn hit4(&self, origin: &Vec3, inv: &[[f32; 4]; 3], t_max: &[f32; 4]) -> bool {
        let lo = self.min - origin;
        let hi = self.max - origin;
        let mut near = [0.0f32; 4];
        let mut far = *t_max;
        for axis in 0..3 {
            for lane in 0..4 {
                let a = lo[axis] * inv[axis][lane];
                let b = hi[axis] * inv[axis][lane];
                near[lane] = near[lane].max(a.min(b));
                far[lane] = far[lane].min(a.max(b));
            }
        }
        (0..4).any(|lane| near[lane] <= far[lane])
    }

    /// Whether two boxes overlap (touching counts as overlap).
    #[must_use]
    pub fn overlaps(&self, other: &Self) -> bool {
        (0..3).all(|i| self.min[i] <= other.max[i] && other.min[i] <= self.max[i])
    }

    #[must_use]
    pub fn expanded(&self, margin: f32) -> Self {
        let m = Vec3::repeat(margin);
        Self {
            min: self.min - m,
            max: self.max + m,
        }
    }

    #[must_use]
    pub fn contains(&self, p: &Vec3) -> bool {
        (0..3).all(|i| self.min[i] <= p[i] && p[i] <= self.max[i])
    }
}

/// The shapes scenes are made of. Every one rests with its axis along world z (up).
#[derive(Clone, Copy, Debug)]
pub enum Shape {
    /// A box with centre, half extents along its own axes, rotated by `yaw` about z.
    Cuboid {
        centre: Vec3,
        half: Vec3,
        /// `(cos yaw, sin yaw)`.
        yaw: Vector2<f32>,
    },
    /// A vertical cylinder standing on `base` (centre of the bottom disc).
    Cylinder {
        base: Vec3,
        radius: f32,
        height: f32,
    },
    Sphere {
        centre: Vec3,
        radius: f32,
    },
}

/// Where a ray met a shape.
#[derive(Clone, Copy, Debug)]
pub struct ShapeHit {
    pub t: f32,
    /// Unit outward normal in world coordinates.
    pub normal: Vec3,
    /// Surface coordinates in metres, for texturing.
    pub uv: Vector2<f32>,
    /// Which face: for cuboids 0..6 (±x, ±y, ±z); cylinders 0 side, 1 cap; spheres 0.
    pub face: u8,
}

/// Rotates `v` by `-yaw` about z (world to box frame).
fn to_local(v: Vec3, yaw: Vector2<f32>) -> Vec3 {
    Vec3::new(yaw.x * v.x + yaw.y * v.y, -yaw.y * v.x + yaw.x * v.y, v.z)
}

/// Rotates `v` by `yaw` about z (box to world frame).
fn to_world(v: Vec3, yaw: Vector2<f32>) -> Vec3 {
    Vec3::new(yaw.x * v.x - yaw.y * v.y, yaw.y * v.x + yaw.x * v.y, v.z)
}

/// Rejects hits closer than this, so that shadow rays leave their own surface.
pub const T_MIN: f32 = 1e-4;

impl Shape {
    /// A cuboid given by its centre, full size and yaw angle (radians).
    #[must_use]
    ///
    /// A yaw that is a multiple of 90° gives an axis-aligned box (extents swapped as needed),
    /// which intersects without rotating the ray: most furniture stands square to the walls.
    pub fn cuboid(centre: Vec3, size: Vec3, yaw: f32) -> Self {
        let (sin, cos) = yaw.sin_cos();
        let half = size * 0.5;
        let (half, yaw) = if sin.abs() < 1e-6 {
            (half, Vector2::new(1.0, 0.0))
        } else if cos.abs() < 1e-6 {
            (Vec3::new(half.y, half.x, half.z), Vector2::new(1.0, 0.0))
        } else {
            (half, Vector2::new(cos, sin))
        };
        Self::Cuboid { centre, half, yaw }
    }

    /// The world-space bounding box.
    #[must_use]
    pub fn bounds(&self) -> Aabb {
        match *self {
            Self::Cuboid { centre, half, yaw } => {
                let ex = (yaw.x * half.x).abs() + (yaw.y * half.y).abs();
                let ey = (yaw.y * half.x).abs() + (yaw.x * half.y).abs();
                let e = Vec3::new(ex, ey, half.z);
                Aabb {
                    min: centre - e,
                    max: centre + e,
                }
            }
            Self::Cylinder {
                base,
                radius,
                height,
            } => Aabb {
                min: base - Vec3::new(radius, radius, 0.0),
                max: base + Vec3::new(radius, radius, height),
            },
            Self::Sphere { centre, radius } => Aabb {
                min: centre - Vec3::repeat(radius),
                max: centre + Vec3::repeat(radius),
            },
        }
    }

    /// The nearest intersection with `t` in `(T_MIN, t_max)`.
    #[inline]
    #[must_use]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<ShapeHit> {
        match *self {
            Self::Cuboid { centre, half, yaw } => intersect_cuboid(ray, centre, half, yaw, t_max),
            Self::Cylinder {
                base,
                radius,
                height,
            } => intersect_cylinder(ray, base, radius, height, t_max),
            Self::Sphere { centre, radius } => intersect_sphere(ray, centre, radius, t_max),
        }
    }
}

#[inline]
fn intersect_cuboid(
    ray: &Ray,
    centre: Vec3,
    half: Vec3,
    yaw: Vector2<f32>,
    t_max: f32,
) -> Option<ShapeHit> {
    let axis_aligned = yaw.y == 0.0;
    let (o, d, inv) = if axis_aligned {
        (ray.origin - centre, ray.direction, ray.inv_direction)
    } else {
        let d = to_local(ray.direction, yaw);
        (to_local(ray.origin - centre, yaw), d, d.map(|v| 1.0 / v))
    };
    let t0 = (-half - o).component_mul(&inv);
    let t1 = (half - o).component_mul(&inv);
    let near = t0.inf(&t1);
    let far = t0.sup(&t1);
    let (t_near, axis) = if near.x > near.y && near.x > near.z {
        (near.x, 0)
    } else if near.y > near.z {
        (near.y, 1)
    } else {
        (near.z, 2)
    };
    let t_far = far.min();
    // Scenes are seen from outside every object; hits from inside are ignored.
    if t_near > t_far || t_near <= T_MIN || t_near >= t_max {
        return None;
    }
    let p = o + d * t_near;
    let sign = if d[axis] < 0.0 { 1.0 } else { -1.0 };
    let mut n = Vec3::zeros();
    n[axis] = sign;
    let face = u8::try_from(axis * 2).unwrap_or(0) + u8::from(sign < 0.0);
    // Texture coordinates: the two other local axes, offset so that faces join up.
    let uv = match axis {
        0 => Vector2::new(p.y + half.y, p.z + half.z),
        1 => Vector2::new(p.x + half.x, p.z + half.z),
        _ => Vector2::new(p.x + half.x, p.y + half.y),
    };
    Some(ShapeHit {
        t: t_near,
        normal: if axis_aligned { n } else { to_world(n, yaw) },
        uv,
        face,
    })
}

fn intersect_cylinder(
    ray: &Ray,
    base: Vec3,
    radius: f32,
    height: f32,
    t_max: f32,
) -> Option<ShapeHit> {
    let o = ray.origin - base;
    let d = ray.direction;
    let mut best: Option<ShapeHit> = None;
    // Side: (ox + t dx)² + (oy + t dy)² = r².
    let a = d.x * d.x + d.y * d.y;
    if a > 0.0 {
        let b = o.x * d.x + o.y * d.y;
        let c = o.x * o.x + o.y * o.y - radius * radius;
        let disc = b * b - a * c;
        if disc >= 0.0 {
            let t = (-b - disc.sqrt()) / a;
            let z = o.z + t * d.z;
            if t > T_MIN && t < t_max && (0.0..=height).contains(&z) {
                let px = o.x + t * d.x;
                let py = o.y + t * d.y;
                best = Some(ShapeHit {
                    t,
                    normal: Vec3::new(px / radius, py / radius, 0.0),
                    uv: Vector2::new(py.atan2(px) * radius, z),
                    face: 0,
                });
            }
        }
    }
    // Caps: the top from above, the bottom from below.
    if d.z != 0.0 {
        let (cap_z, normal_z) = if o.z > height {
            (height, 1.0)
        } else {
            (0.0, -1.0)
        };
        let t = (cap_z - o.z) / d.z;
        let limit = best.map_or(t_max, |h| h.t);
        if t > T_MIN && t < limit {
            let px = o.x + t * d.x;
            let py = o.y + t * d.y;
            if px * px + py * py <= radius * radius {
                best = Some(ShapeHit {
                    t,
                    normal: Vec3::new(0.0, 0.0, normal_z),
                    uv: Vector2::new(px + radius, py + radius),
                    face: 1,
                });
            }
        }
    }
    best
}

fn intersect_sphere(ray: &Ray, centre: Vec3, radius: f32, t_max: f32) -> Option<ShapeHit> {
    let o = ray.origin - centre;
    let d = ray.direction;
    let a = d.norm_squared();
    let b = o.dot(&d);
    let c = o.norm_squared() - radius * radius;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    if t <= T_MIN || t >= t_max {
        return None;
    }
    let n = (o + d * t) / radius;
    Some(ShapeHit {
        t,
        normal: n,
        uv: Vector2::new(n.y.atan2(n.x) * radius, n.z.acos() * radius),
        face: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cuboid_hit_distance_and_normal() {
        let s = Shape::cuboid(Vec3::new(0.0, 5.0, 0.0), Vec3::new(2.0, 2.0, 2.0), 0.0);
        let r = Ray::new(Vec3::zeros(), Vec3::new(0.0, 1.0, 0.0));
        let h = s.intersect(&r, 100.0).expect("hit");
        assert!((h.t - 4.0).abs() < 1e-5);
        assert!((h.normal - Vec3::new(0.0, -1.0, 0.0)).norm() < 1e-6);
        // Rotated by 45°, the nearest corner is at distance 5 − √2.
        let s = Shape::cuboid(
            Vec3::new(0.0, 5.0, 0.0),
            Vec3::new(2.0, 2.0, 2.0),
            std::f32::consts::FRAC_PI_4,
        );
        let h = s.intersect(&r, 100.0).expect("hit");
        assert!((h.t - (5.0 - 2f32.sqrt())).abs() < 1e-4);
        let b = s.bounds();
        assert!((b.max.x - 2f32.sqrt()).abs() < 1e-5);
    }

    #[test]
    fn cylinder_side_and_cap() {
        let c = Shape::Cylinder {
            base: Vec3::new(3.0, 0.0, 0.0),
            radius: 0.5,
            height: 1.0,
        };
        let side = c
            .intersect(
                &Ray::new(Vec3::new(0.0, 0.0, 0.5), Vec3::new(1.0, 0.0, 0.0)),
                10.0,
            )
            .expect("side");
        assert!((side.t - 2.5).abs() < 1e-5 && side.face == 0);
        let cap = c
            .intersect(
                &Ray::new(Vec3::new(3.0, 0.0, 3.0), Vec3::new(0.0, 0.0, -1.0)),
                10.0,
            )
            .expect("cap");
        assert!((cap.t - 2.0).abs() < 1e-5 && cap.face == 1 && cap.normal.z > 0.99);
    }

    #[test]
    fn sphere_with_unnormalised_direction() {
        let s = Shape::Sphere {
            centre: Vec3::new(0.0, 0.0, 10.0),
            radius: 1.0,
        };
        let h = s
            .intersect(&Ray::new(Vec3::zeros(), Vec3::new(0.0, 0.0, 2.0)), 100.0)
            .expect("hit");
        assert!((h.t - 4.5).abs() < 1e-5);
    }

    #[test]
    fn aabb_slab_test() {
        let b = Aabb {
            min: Vec3::new(1.0, -1.0, -1.0),
            max: Vec3::new(2.0, 1.0, 1.0),
        };
        let r = Ray::new(Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(b.hit(&r, 10.0), Some(1.0));
        assert_eq!(b.hit(&r, 0.5), None);
        let r = Ray::new(Vec3::zeros(), Vec3::new(0.0, 1.0, 0.0));
        assert_eq!(b.hit(&r, 10.0), None);
    }
}
