//! A room: its shell (floor, walls, ceiling, with doors, windows and posters drawn on the walls),
//! the objects inside it, the lights, and the hierarchy that makes ray queries fast.
//!
//! World frame: x and y span the floor from the corner (0, 0, 0), z points up, metres.

use cnnslam_core::SemanticClass;
use nalgebra::Vector2;

use crate::bvh::Bvh;
use crate::geometry::{Ray, Shape, ShapeHit, Vec3, T_MIN};
use crate::texture::{Material, Rgb};

/// Index into [`Scene::materials`].
pub type MaterialId = u16;

/// One solid object.
#[derive(Clone, Debug)]
pub struct Object {
    pub shape: Shape,
    pub material: MaterialId,
    pub class: SemanticClass,
}

/// The six surfaces of the room shell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShellSurface {
    Floor,
    Ceiling,
    /// The wall at x = 0.
    WallWest,
    /// The wall at x = width.
    WallEast,
    /// The wall at y = 0.
    WallSouth,
    /// The wall at y = depth.
    WallNorth,
}

/// A flat rectangle drawn on a wall (door, window, poster): `min`/`max` in the wall's (u, v)
/// coordinates, where u runs along the wall (x or y) and v is the height.
#[derive(Clone, Debug)]
pub struct Decal {
    pub wall: ShellSurface,
    pub min: Vector2<f32>,
    pub max: Vector2<f32>,
    pub material: MaterialId,
}

/// A point light.
#[derive(Clone, Copy, Debug)]
pub struct Light {
    pub position: Vec3,
    /// Radiant intensity: irradiance at 1 m, per channel.
    pub intensity: Rgb,
}

/// What a ray hit, with what shading needs.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceHit {
    /// Ray parameter: with the renderer's rays, the depth along the optical axis.
    pub t: f32,
    pub point: Vec3,
    pub normal: Vec3,
    pub uv: Vector2<f32>,
    pub material: MaterialId,
    pub class: SemanticClass,
    /// Identifies the face that was hit (object and face, or shell surface), so that the
    /// renderer can tell whether neighbouring samples lie on one flat piece of surface.
    pub surface_id: u32,
    /// Whether the face is flat (inverse depth is then affine in pixel coordinates).
    pub planar: bool,
}

/// A complete scene, immutable once built.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Room size: x, y (floor) and z (height), metres.
    pub size: Vec3,
    pub materials: Vec<Material>,
    /// Materials of floor, ceiling and the four walls, in [`ShellSurface`] order.
    pub shell_materials: [MaterialId; 6],
    pub decals: Vec<Decal>,
    pub objects: Vec<Object>,
    pub lights: Vec<Light>,
    pub ambient: Rgb,
    bvh: Bvh,
}

const SHELL_ORDER: [ShellSurface; 6] = [
    ShellSurface::Floor,
    ShellSurface::Ceiling,
    ShellSurface::WallWest,
    ShellSurface::WallEast,
    ShellSurface::WallSouth,
    ShellSurface::WallNorth,
];

impl Scene {
    /// Assembles a scene and builds its acceleration structure.
    #[must_use]
    pub fn new(
        size: Vec3,
        materials: Vec<Material>,
        shell_materials: [MaterialId; 6],
        decals: Vec<Decal>,
        objects: Vec<Object>,
        lights: Vec<Light>,
        ambient: Rgb,
    ) -> Self {
        let bounds: Vec<_> = objects.iter().map(|o| o.shape.bounds()).collect();
        Self {
            size,
            materials,
            shell_materials,
            decals,
            objects,
            lights,
            ambient,
            bvh: Bvh::build(&bounds),
        }
    }

    /// The nearest surface along a ray that starts inside the room.
    #[inline]
    #[must_use]
    pub fn intersect(&self, ray: &Ray) -> Option<SurfaceHit> {
        let (t_shell, surface) = self.shell_exit(ray)?;
        let mut nearest: Option<(usize, ShapeHit)> = None;
        self.bvh.traverse(ray, t_shell, |i, t_max| {
            if let Some(hit) = self.objects[i].shape.intersect(ray, t_max) {
                nearest = Some((i, hit));
                return Some(hit.t);
            }
            Some(t_max)
        });
        Some(match nearest {
            Some((i, hit)) => self.object_hit(i, ray, &hit),
            None => self.shell_hit(ray, t_shell, surface),
        })
    }

    /// [`Self::intersect`] for four rays from one origin (a pixel's sub-samples), sharing one
    /// walk through the hierarchy.
    #[inline]
    #[must_use]
    pub fn intersect4(&self, rays: &[Ray; 4]) -> [Option<SurfaceHit>; 4] {
        let shell = rays.each_ref().map(|r| self.shell_exit(r));
        let mut t_max = shell.map(|s| s.map_or(0.0, |(t, _)| t));
        let mut nearest: [Option<(usize, ShapeHit)>; 4] = [None; 4];
        let inv = [0, 1, 2].map(|axis| rays.each_ref().map(|r| r.inv_direction[axis]));
        self.bvh
            .traverse4(&rays[0].origin, &inv, &mut t_max, |i, t_max| {
                for lane in 0..4 {
                    if let Some(hit) = self.objects[i].shape.intersect(&rays[lane], t_max[lane]) {
                        nearest[lane] = Some((i, hit));
                        t_max[lane] = hit.t;
                    }
                }
            });
        let mut out = [None; 4];
        for lane in 0..4 {
            out[lane] = match (nearest[lane], shell[lane]) {
                (Some((i, hit)), _) => Some(self.object_hit(i, &rays[lane], &hit)),
                (None, Some((t, surface))) => Some(self.shell_hit(&rays[lane], t, surface)),
                (None, None) => None,
            };
        }
        out
    }

    fn object_hit(&self, i: usize, ray: &Ray, hit: &ShapeHit) -> SurfaceHit {
        let object = &self.objects[i];
        #[expect(clippy::cast_precision_loss)]
        let offset = Vector2::new(i as f32 * 0.37, i as f32 * 0.71);
        SurfaceHit {
            t: hit.t,
            point: ray.at(hit.t),
            normal: hit.normal,
            uv: hit.uv + offset,
            material: object.material,
            class: object.class,
            surface_id: u32::try_from(i).unwrap_or(0) * 8 + u32::from(hit.face),
            planar: match object.shape {
                Shape::Cuboid { .. } => true,
                Shape::Cylinder { .. } => hit.face == 1,
                Shape::Sphere { .. } => false,
            },
        }
    }

    /// Whether anything lies strictly between `from` and `to` (shadow test). `last_blocker`
    /// is tested first and updated: neighbouring shadow rays are usually blocked by the same
    /// object, which makes shadowed areas cheap.
    #[must_use]
    pub fn occluded(&self, from: Vec3, to: Vec3, last_blocker: &mut Option<usize>) -> bool {
        let ray = Ray::new(from, to - from);
        let t_max = 1.0 - 1e-4;
        if let Some(i) = *last_blocker {
            if self.objects[i].shape.intersect(&ray, t_max).is_some() {
                return true;
            }
        }
        let mut blocker = None;
        self.bvh.traverse(&ray, t_max, |i, t_max| {
            if self.objects[i].shape.intersect(&ray, t_max).is_some() {
                blocker = Some(i);
                return None;
            }
            Some(t_max)
        });
        if blocker.is_some() {
            *last_blocker = blocker;
        }
        blocker.is_some()
    }

    /// Whether a point is inside any object (used to keep cameras and lights out of furniture).
    #[must_use]
    pub fn inside_object(&self, p: &Vec3, margin: f32) -> bool {
        self.objects
            .iter()
            .any(|o| o.shape.bounds().expanded(margin).contains(p))
    }

    /// Where a ray from inside the room leaves it through the shell.
    fn shell_exit(&self, ray: &Ray) -> Option<(f32, ShellSurface)> {
        let mut best = (f32::INFINITY, ShellSurface::Floor);
        let candidates = [
            (
                ray.direction.x,
                0,
                ShellSurface::WallWest,
                ShellSurface::WallEast,
            ),
            (
                ray.direction.y,
                1,
                ShellSurface::WallSouth,
                ShellSurface::WallNorth,
            ),
            (
                ray.direction.z,
                2,
                ShellSurface::Floor,
                ShellSurface::Ceiling,
            ),
        ];
        for (d, axis, low, high) in candidates {
            if d == 0.0 {
                continue;
            }
            let (bound, surface) = if d > 0.0 {
                (self.size[axis], high)
            } else {
                (0.0, low)
            };
            let t = (bound - ray.origin[axis]) * ray.inv_direction[axis];
            if t > T_MIN && t < best.0 {
                best = (t, surface);
            }
        }
        best.0.is_finite().then_some(best)
    }

    fn shell_hit(&self, ray: &Ray, t: f32, surface: ShellSurface) -> SurfaceHit {
        let p = ray.at(t);
        let (normal, uv) = match surface {
            ShellSurface::Floor => (Vec3::z(), Vector2::new(p.x, p.y)),
            ShellSurface::Ceiling => (-Vec3::z(), Vector2::new(p.x, p.y)),
            ShellSurface::WallWest => (Vec3::x(), Vector2::new(p.y, p.z)),
            ShellSurface::WallEast => (-Vec3::x(), Vector2::new(p.y, p.z)),
            ShellSurface::WallSouth => (Vec3::y(), Vector2::new(p.x, p.z)),
            ShellSurface::WallNorth => (-Vec3::y(), Vector2::new(p.x, p.z)),
        };
        let shell_index = SHELL_ORDER.iter().position(|s| *s == surface).unwrap_or(0);
        let mut material = self.shell_materials[shell_index];
        let mut decal_uv = uv;
        for decal in self.decals.iter().filter(|d| d.wall == surface) {
            if uv.x >= decal.min.x
                && uv.x <= decal.max.x
                && uv.y >= decal.min.y
                && uv.y <= decal.max.y
            {
                material = decal.material;
                decal_uv = uv - decal.min;
            }
        }
        SurfaceHit {
            t,
            point: p,
            normal,
            uv: decal_uv,
            surface_id: u32::MAX - u32::try_from(shell_index).unwrap_or(0),
            planar: true,
            material,
            class: if surface == ShellSurface::Floor {
                SemanticClass::Floor
            } else {
                SemanticClass::Wall
            },
        }
    }
}
