//! Furniture built from boxes and cylinders, and the surfaces it offers for small objects.
//!
//! Each builder works in the piece's own frame — origin at the centre of its footprint on the
//! floor, x along its width, y along its depth with the back at +y, z up — and [`Placement`]
//! carries the result into the room.

use cnnslam_core::SemanticClass;
use nalgebra::Vector2;
use rand::Rng;

use crate::geometry::{Shape, Vec3};
use crate::scene::{MaterialId, Object};

/// Where a piece stands: footprint centre on the floor and rotation about z.
#[derive(Clone, Copy, Debug)]
pub struct Placement {
    pub position: Vector2<f32>,
    pub yaw: f32,
}

impl Placement {
    fn in_room(&self, local: Vec3) -> Vec3 {
        let (s, c) = self.yaw.sin_cos();
        Vec3::new(
            self.position.x + c * local.x - s * local.y,
            self.position.y + s * local.x + c * local.y,
            local.z,
        )
    }
}

/// A horizontal rectangle that small objects may stand on.
#[derive(Clone, Copy, Debug)]
pub struct Support {
    /// Centre of the rectangle (its height is the surface height).
    pub centre: Vec3,
    pub half: Vector2<f32>,
    pub yaw: f32,
    /// Free height above the surface.
    pub clearance: f32,
    /// Shelves get rows of books; other surfaces get a mix of props.
    pub is_shelf: bool,
}

/// The kinds of furniture a room can hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Table,
    Desk,
    Chair,
    Shelf,
    Cabinet,
    Sofa,
    Bed,
    CoffeeTable,
}

impl Kind {
    /// Footprint (width, depth) and height, drawn at random within the usual sizes.
    pub fn random_size(self, rng: &mut impl Rng) -> Vec3 {
        let (w, d, h) = match self {
            Self::Table => ((1.0, 1.8), (0.7, 1.0), (0.72, 0.78)),
            Self::Desk => ((1.2, 1.6), (0.6, 0.8), (0.72, 0.76)),
            Self::Chair => ((0.42, 0.5), (0.42, 0.5), (0.8, 0.95)),
            Self::Shelf => ((0.8, 1.4), (0.3, 0.4), (1.5, 2.0)),
            Self::Cabinet => ((0.6, 1.2), (0.4, 0.55), (0.7, 1.1)),
            Self::Sofa => ((1.6, 2.2), (0.8, 0.95), (0.75, 0.9)),
            Self::Bed => ((1.4, 1.8), (1.9, 2.1), (0.45, 0.55)),
            Self::CoffeeTable => ((0.8, 1.2), (0.5, 0.7), (0.4, 0.48)),
        };
        Vec3::new(
            rng.random_range(w.0..w.1),
            rng.random_range(d.0..d.1),
            rng.random_range(h.0..h.1),
        )
    }

    /// Whether the piece normally stands with its back to a wall.
    pub fn against_wall(self) -> bool {
        matches!(
            self,
            Self::Shelf | Self::Cabinet | Self::Sofa | Self::Bed | Self::Desk
        )
    }
}

/// Materials a builder may use: `main` for the body, `accent` for legs, cushions or fronts.
#[derive(Clone, Copy, Debug)]
pub struct Materials {
    pub main: MaterialId,
    pub accent: MaterialId,
}

/// Builds one piece; appends its parts to `objects` and its surfaces to `supports`.
pub fn build(
    kind: Kind,
    size: Vec3,
    at: &Placement,
    materials: Materials,
    objects: &mut Vec<Object>,
    supports: &mut Vec<Support>,
) {
    let mut b = Builder {
        at,
        objects,
        supports,
    };
    let (w, d, h) = (size.x, size.y, size.z);
    let m = materials;
    match kind {
        Kind::Table | Kind::Desk | Kind::CoffeeTable => {
            let top = 0.035;
            b.cuboid(
                Vec3::new(0.0, 0.0, h - top / 2.0),
                Vec3::new(w, d, top),
                m.main,
            );
            if kind == Kind::Desk {
                // Two side panels and a drawer block.
                for sx in [-1.0, 1.0] {
                    b.cuboid(
                        Vec3::new(sx * (w / 2.0 - 0.015), 0.0, (h - top) / 2.0),
                        Vec3::new(0.03, d * 0.95, h - top),
                        m.main,
                    );
                }
                b.cuboid(
                    Vec3::new(w / 2.0 - 0.25, 0.0, (h - top) / 2.0 + 0.1),
                    Vec3::new(0.4, d * 0.9, h - top - 0.2),
                    m.accent,
                );
            } else {
                let leg = 0.05;
                for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
                    let p = Vec3::new(sx * (w / 2.0 - leg), sy * (d / 2.0 - leg), 0.0);
                    b.cylinder(p, leg / 2.0, h - top, m.accent);
                }
            }
            b.support(
                Vec3::new(0.0, 0.0, h),
                Vector2::new(w / 2.0, d / 2.0),
                0.6,
                false,
            );
        }
        Kind::Chair => {
            let seat = 0.45;
            b.cuboid(
                Vec3::new(0.0, 0.0, seat - 0.02),
                Vec3::new(w, d, 0.04),
                m.main,
            );
            b.cuboid(
                Vec3::new(0.0, d / 2.0 - 0.02, (seat + h) / 2.0),
                Vec3::new(w, 0.04, h - seat),
                m.main,
            );
            for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
                b.cuboid(
                    Vec3::new(
                        sx * (w / 2.0 - 0.02),
                        sy * (d / 2.0 - 0.02),
                        (seat - 0.04) / 2.0,
                    ),
                    Vec3::new(0.035, 0.035, seat - 0.04),
                    m.accent,
                );
            }
        }
        Kind::Shelf => {
            let t = 0.025;
            for sx in [-1.0, 1.0] {
                b.cuboid(
                    Vec3::new(sx * (w / 2.0 - t / 2.0), 0.0, h / 2.0),
                    Vec3::new(t, d, h),
                    m.main,
                );
            }
            b.cuboid(
                Vec3::new(0.0, d / 2.0 - 0.005, h / 2.0),
                Vec3::new(w, 0.01, h),
                m.accent,
            );
            let boards = 4;
            #[expect(clippy::cast_precision_loss)]
            let gap = (h - t) / boards as f32;
            for i in 0..=boards {
                #[expect(clippy::cast_precision_loss)]
                let z = i as f32 * gap + t / 2.0;
                b.cuboid(
                    Vec3::new(0.0, 0.0, z),
                    Vec3::new(w - 2.0 * t, d - 0.01, t),
                    m.main,
                );
                if i < boards {
                    b.support(
                        Vec3::new(0.0, -0.005, z + t / 2.0),
                        Vector2::new(w / 2.0 - t - 0.01, d / 2.0 - 0.02),
                        gap - t,
                        true,
                    );
                }
            }
        }
        Kind::Cabinet => {
            b.cuboid(
                Vec3::new(0.0, 0.0, h / 2.0 + 0.03),
                Vec3::new(w, d, h - 0.06),
                m.main,
            );
            b.cuboid(
                Vec3::new(0.0, 0.0, 0.015),
                Vec3::new(w - 0.04, d - 0.04, 0.03),
                m.accent,
            );
            b.cuboid(
                Vec3::new(0.0, -d / 2.0 - 0.01, h * 0.75),
                Vec3::new(w * 0.3, 0.02, 0.02),
                m.accent,
            );
            b.support(
                Vec3::new(0.0, 0.0, h),
                Vector2::new(w / 2.0, d / 2.0),
                0.5,
                false,
            );
        }
        Kind::Sofa => {
            let seat = 0.42;
            b.cuboid(
                Vec3::new(0.0, 0.0, seat / 2.0),
                Vec3::new(w, d, seat),
                m.main,
            );
            b.cuboid(
                Vec3::new(0.0, d / 2.0 - 0.1, (seat + h) / 2.0),
                Vec3::new(w, 0.2, h - seat),
                m.main,
            );
            for sx in [-1.0, 1.0] {
                b.cuboid(
                    Vec3::new(sx * (w / 2.0 - 0.09), 0.0, seat + 0.1),
                    Vec3::new(0.18, d, 0.2),
                    m.main,
                );
            }
            b.cuboid(
                Vec3::new(0.0, 0.0, 0.03),
                Vec3::new(w - 0.1, d - 0.1, 0.06),
                m.accent,
            );
            b.support(
                Vec3::new(0.0, -0.1, seat),
                Vector2::new(w / 2.0 - 0.25, d / 2.0 - 0.3),
                0.4,
                false,
            );
        }
        Kind::Bed => {
            b.cuboid(Vec3::new(0.0, 0.0, 0.15), Vec3::new(w, d, 0.3), m.accent);
            b.cuboid(
                Vec3::new(0.0, -0.02, 0.3 + (h - 0.3) / 2.0),
                Vec3::new(w - 0.06, d - 0.08, h - 0.3),
                m.main,
            );
            b.cuboid(
                Vec3::new(0.0, d / 2.0 - 0.03, 0.5),
                Vec3::new(w, 0.06, 1.0),
                m.accent,
            );
            for sx in [-1.0, 1.0] {
                b.cuboid(
                    Vec3::new(sx * w / 4.0, d / 2.0 - 0.3, h + 0.06),
                    Vec3::new(w * 0.4, 0.35, 0.12),
                    m.main,
                );
            }
        }
    }
}

struct Builder<'a> {
    at: &'a Placement,
    objects: &'a mut Vec<Object>,
    supports: &'a mut Vec<Support>,
}

impl Builder<'_> {
    fn cuboid(&mut self, centre: Vec3, size: Vec3, material: MaterialId) {
        self.objects.push(Object {
            shape: Shape::cuboid(self.at.in_room(centre), size, self.at.yaw),
            material,
            class: SemanticClass::LargeStructure,
        });
    }

    fn cylinder(&mut self, base: Vec3, radius: f32, height: f32, material: MaterialId) {
        self.objects.push(Object {
            shape: Shape::Cylinder {
                base: self.at.in_room(base),
                radius,
                height,
            },
            material,
            class: SemanticClass::LargeStructure,
        });
    }

    fn support(&mut self, centre: Vec3, half: Vector2<f32>, clearance: f32, is_shelf: bool) {
        if half.x > 0.05 && half.y > 0.05 {
            self.supports.push(Support {
                centre: self.at.in_room(centre),
                half,
                yaw: self.at.yaw,
                clearance,
                is_shelf,
            });
        }
    }
}
