//! Random rooms: proportions, wall and floor finishes, doors, windows and posters, furniture
//! against the walls and in the open, props on every surface, and ceiling lights.

use cnnslam_core::SemanticClass;
use nalgebra::Vector2;
use rand::seq::IndexedRandom;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::furniture::{self, Kind, Materials, Placement, Support};
use crate::geometry::{Aabb, Shape, Vec3};
use crate::scene::{Decal, Light, MaterialId, Object, Scene, ShellSurface};
use crate::texture::{Material, PosterShape, Rgb};

/// What sort of room to furnish.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RoomKind {
    Office,
    Living,
}

/// The room generator's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoomConfig {
    pub kind: RoomKind,
    /// Smallest room size (x, y, height), metres.
    pub size_min: [f32; 3],
    /// Largest room size (x, y, height), metres.
    pub size_max: [f32; 3],
    /// Number of props to aim for (on top of the furniture).
    pub props: usize,
    /// Number of ceiling lights.
    pub lights: usize,
}

impl Default for RoomConfig {
    fn default() -> Self {
        Self {
            kind: RoomKind::Office,
            size_min: [4.0, 3.5, 2.5],
            size_max: [6.0, 5.0, 2.9],
            props: 40,
            lights: 2,
        }
    }
}

/// Keeps a vertical column around each camera position free of furniture.
const CAMERA_CLEARANCE: f32 = 0.45;

/// Draws a room size within the configured range.
pub fn random_size(config: &RoomConfig, rng: &mut impl Rng) -> Vec3 {
    let mut s = Vec3::zeros();
    for i in 0..3 {
        let (lo, hi) = (
            config.size_min[i],
            config.size_max[i].max(config.size_min[i] + 1e-3),
        );
        s[i] = rng.random_range(lo..hi);
    }
    s
}

/// Furnishes a room of `size`, keeping furniture away from `camera_positions`.
pub fn generate(
    config: &RoomConfig,
    size: Vec3,
    camera_positions: &[Vec3],
    rng: &mut impl Rng,
) -> Scene {
    let mut g = Generator {
        materials: Vec::new(),
        objects: Vec::new(),
        supports: Vec::new(),
        footprints: Vec::new(),
        size,
        cameras: camera_positions,
    };
    let shell = g.shell_materials(rng);
    let decals = g.decals(rng);
    g.furnish(config.kind, &decals, rng);
    g.props(config.props, rng);
    let lights = lights(config.lights, size, rng);
    Scene::new(
        size,
        g.materials,
        shell,
        decals,
        g.objects,
        lights,
        [0.16, 0.16, 0.17],
    )
}

struct Generator<'a> {
    materials: Vec<Material>,
    objects: Vec<Object>,
    supports: Vec<Support>,
    /// Floor footprints of placed furniture, for overlap tests.
    footprints: Vec<Aabb>,
    size: Vec3,
    cameras: &'a [Vec3],
}

fn color(rng: &mut impl Rng, base: Rgb, spread: f32) -> Rgb {
    base.map(|c| (c + rng.random_range(-spread..spread)).clamp(0.02, 0.95))
}

fn palette_color(rng: &mut impl Rng) -> Rgb {
    const PALETTE: [Rgb; 10] = [
        [0.75, 0.2, 0.15],
        [0.15, 0.35, 0.7],
        [0.9, 0.75, 0.2],
        [0.2, 0.55, 0.3],
        [0.85, 0.45, 0.1],
        [0.5, 0.25, 0.55],
        [0.1, 0.1, 0.12],
        [0.9, 0.9, 0.88],
        [0.6, 0.75, 0.85],
        [0.8, 0.5, 0.55],
    ];
    let base = *PALETTE.choose(rng).unwrap_or(&PALETTE[0]);
    color(rng, base, 0.08)
}

impl Generator<'_> {
    fn add(&mut self, m: Material) -> MaterialId {
        self.materials.push(m);
        MaterialId::try_from(self.materials.len() - 1).unwrap_or(0)
    }

    fn seed(rng: &mut impl Rng) -> u32 {
        rng.random()
    }

    fn wood(&mut self, rng: &mut impl Rng) -> MaterialId {
        let light = color(rng, [0.62, 0.42, 0.24], 0.12);
        let dark = light.map(|c| c * rng.random_range(0.35..0.6));
        let plank_width = rng.random_range(0.08..0.2);
        let seed = Self::seed(rng);
        self.add(Material::Wood {
            light,
            dark,
            plank_width,
            seed,
        })
    }

    fn shell_materials(&mut self, rng: &mut impl Rng) -> [MaterialId; 6] {
        let floor = match rng.random_range(0..3) {
            0 => self.wood(rng),
            1 => {
                let (c, s) = (color(rng, [0.7, 0.68, 0.62], 0.15), Self::seed(rng));
                let size = rng.random_range(0.3..0.6);
                self.add(Material::Tiles {
                    color: c,
                    grout: [0.35, 0.34, 0.32],
                    size,
                    seed: s,
                })
            }
            _ => {
                let (c, s) = (color(rng, [0.45, 0.35, 0.3], 0.15), Self::seed(rng));
                self.add(Material::Carpet { color: c, seed: s })
            }
        };
        let ceiling = self.add(Material::Paint {
            color: [0.88, 0.88, 0.86],
        });
        let paint = color(rng, [0.78, 0.76, 0.7], 0.12);
        let walls = self.add(Material::Paint { color: paint });
        let accent = if rng.random_bool(0.5) {
            let (c, s) = (color(rng, [0.6, 0.3, 0.22], 0.1), Self::seed(rng));
            self.add(Material::Brick {
                color: c,
                mortar: [0.7, 0.68, 0.64],
                seed: s,
            })
        } else {
            let c = color(rng, [0.55, 0.6, 0.65], 0.2);
            self.add(Material::Paint { color: c })
        };
        let accent_wall = rng.random_range(0..4);
        let mut out = [floor, ceiling, walls, walls, walls, walls];
        out[2 + accent_wall] = accent;
        out
    }

    fn wall_length(&self, wall: ShellSurface) -> f32 {
        match wall {
            ShellSurface::WallWest | ShellSurface::WallEast => self.size.y,
            _ => self.size.x,
        }
    }

    fn decals(&mut self, rng: &mut impl Rng) -> Vec<Decal> {
        const WALLS: [ShellSurface; 4] = [
            ShellSurface::WallWest,
            ShellSurface::WallEast,
            ShellSurface::WallSouth,
            ShellSurface::WallNorth,
        ];
        let mut decals: Vec<Decal> = Vec::new();
        let door = self.wood(rng);
        let window = self.add(Material::Window { size: [1.2, 1.2] });
        let mut wanted: Vec<(MaterialId, [f32; 2], f32)> = vec![(door, [0.9, 2.05], 0.0)];
        for _ in 0..rng.random_range(1..=2) {
            wanted.push((window, [1.2, 1.2], 0.9));
        }
        for _ in 0..rng.random_range(3..=6) {
            let size = [rng.random_range(0.4..1.0), rng.random_range(0.4..0.9)];
            let poster = self.poster(size, rng);
            wanted.push((poster, size, rng.random_range(1.1..1.5)));
        }
        for (material, size, bottom) in wanted {
            for _ in 0..50 {
                let wall = *WALLS.choose(rng).unwrap_or(&WALLS[0]);
                let length = self.wall_length(wall);
                if length < size[0] + 0.6 {
                    continue;
                }
                let u = rng.random_range(0.3..length - size[0] - 0.3);
                let min = Vector2::new(u, bottom);
                let max = Vector2::new(u + size[0], (bottom + size[1]).min(self.size.z - 0.05));
                let clear = decals.iter().all(|d| {
                    d.wall != wall
                        || max.x + 0.1 < d.min.x
                        || d.max.x + 0.1 < min.x
                        || max.y < d.min.y
                        || d.max.y < min.y
                });
                if clear {
                    decals.push(Decal {
                        wall,
                        min,
                        max,
                        material,
                    });
                    break;
                }
            }
        }
        decals
    }

    fn poster(&mut self, size: [f32; 2], rng: &mut impl Rng) -> MaterialId {
        let background = palette_color(rng);
        let shapes = (0..rng.random_range(3..9))
            .map(|_| {
                let c = palette_color(rng);
                match rng.random_range(0..3) {
                    0 => PosterShape::Disc {
                        centre: [rng.random(), rng.random()],
                        radius: rng.random_range(0.03..0.25),
                        color: c,
                    },
                    1 => {
                        let (x, y): (f32, f32) = (rng.random(), rng.random());
                        PosterShape::Rect {
                            min: [x, y],
                            max: [
                                x + rng.random_range(0.05..0.5),
                                y + rng.random_range(0.05..0.5),
                            ],
                            color: c,
                        }
                    }
                    _ => PosterShape::Stripe {
                        offset: rng.random(),
                        width: rng.random_range(0.01..0.08),
                        slope: rng.random_range(-1.0..1.0),
                        color: c,
                    },
                }
            })
            .collect();
        self.add(Material::Poster {
            background,
            size,
            shapes,
        })
    }

    fn furnish(&mut self, kind: RoomKind, decals: &[Decal], rng: &mut impl Rng) {
        let list: &[(Kind, usize)] = match kind {
            RoomKind::Office => &[
                (Kind::Desk, 3),
                (Kind::Chair, 4),
                (Kind::Shelf, 2),
                (Kind::Cabinet, 2),
                (Kind::Table, 1),
            ],
            RoomKind::Living => &[
                (Kind::Sofa, 2),
                (Kind::CoffeeTable, 1),
                (Kind::Shelf, 2),
                (Kind::Cabinet, 1),
                (Kind::Table, 1),
                (Kind::Chair, 3),
                (Kind::Bed, 1),
            ],
        };
        for &(kind, count) in list {
            for _ in 0..count {
                self.place_furniture(kind, decals, rng);
            }
        }
    }

    fn place_furniture(&mut self, kind: Kind, decals: &[Decal], rng: &mut impl Rng) {
        let size = kind.random_size(rng);
        for _ in 0..60 {
            let at = if kind.against_wall() || rng.random_bool(0.3) {
                self.against_wall(size, rng)
            } else {
                Placement {
                    position: Vector2::new(
                        rng.random_range(0.6..(self.size.x - 0.6).max(0.7)),
                        rng.random_range(0.6..(self.size.y - 0.6).max(0.7)),
                    ),
                    yaw: rng.random_range(0.0..std::f32::consts::TAU),
                }
            };
            let footprint = footprint(&at, size);
            let in_room = footprint.min.x >= 0.0
                && footprint.min.y >= 0.0
                && footprint.max.x <= self.size.x
                && footprint.max.y <= self.size.y;
            let free = self
                .footprints
                .iter()
                .all(|f| !f.expanded(0.05).overlaps(&footprint));
            let clear_of_cameras = self.cameras.iter().all(|c| {
                !footprint
                    .expanded(CAMERA_CLEARANCE)
                    .contains(&Vec3::new(c.x, c.y, 0.0))
            });
            let clear_of_door = decals.iter().filter(|d| d.min.y == 0.0).all(|d| {
                let door = door_footprint(d, self.size);
                !door.overlaps(&footprint)
            });
            if in_room && free && clear_of_cameras && clear_of_door {
                let materials = self.furniture_materials(kind, rng);
                self.footprints.push(footprint);
                furniture::build(
                    kind,
                    size,
                    &at,
                    materials,
                    &mut self.objects,
                    &mut self.supports,
                );
                return;
            }
        }
    }

    fn against_wall(&self, size: Vec3, rng: &mut impl Rng) -> Placement {
        use std::f32::consts::{FRAC_PI_2, PI};
        let gap = 0.01;
        // The piece's back (+y local) faces the wall.
        let (sx, sy) = (self.size.x, self.size.y);
        match rng.random_range(0..4) {
            0 => Placement {
                position: Vector2::new(rng.random_range(0.0..sx), sy - size.y / 2.0 - gap),
                yaw: 0.0,
            },
            1 => Placement {
                position: Vector2::new(rng.random_range(0.0..sx), size.y / 2.0 + gap),
                yaw: PI,
            },
            2 => Placement {
                position: Vector2::new(size.y / 2.0 + gap, rng.random_range(0.0..sy)),
                yaw: FRAC_PI_2,
            },
            _ => Placement {
                position: Vector2::new(sx - size.y / 2.0 - gap, rng.random_range(0.0..sy)),
                yaw: -FRAC_PI_2,
            },
        }
    }

    fn furniture_materials(&mut self, kind: Kind, rng: &mut impl Rng) -> Materials {
        match kind {
            Kind::Sofa | Kind::Bed => {
                let (c, s) = (palette_color(rng), Self::seed(rng));
                let main = self.add(Material::Fabric { color: c, seed: s });
                let accent = self.wood(rng);
                Materials { main, accent }
            }
            Kind::Chair | Kind::Desk if rng.random_bool(0.5) => {
                let (c, s) = (palette_color(rng), Self::seed(rng));
                let main = self.add(Material::Plain { color: c, seed: s });
                let accent = self.add(Material::Plain {
                    color: [0.2, 0.2, 0.22],
                    seed: s ^ 1,
                });
                Materials { main, accent }
            }
            _ => {
                let main = self.wood(rng);
                let accent = if rng.random_bool(0.5) {
                    main
                } else {
                    let s = Self::seed(rng);
                    self.add(Material::Plain {
                        color: [0.25, 0.25, 0.27],
                        seed: s,
                    })
                };
                Materials { main, accent }
            }
        }
    }

    /// Books in rows on shelves; then `target` boxes, cans, bottles and balls on tables, sofas,
    /// cabinets and the floor.
    fn props(&mut self, target: usize, rng: &mut impl Rng) {
        let supports = self.supports.clone();
        for s in supports.iter().filter(|s| s.is_shelf) {
            self.books(s, rng);
        }
        // Books do not count towards the target: tables, sofas and the floor get theirs too.
        let start = self.objects.len();
        let mut tries = 0;
        let surfaces: Vec<&Support> = supports.iter().filter(|s| !s.is_shelf).collect();
        while self.objects.len() - start < target && tries < target * 20 {
            tries += 1;
            if !surfaces.is_empty() && rng.random_bool(0.8) {
                let s = *surfaces.choose(rng).unwrap_or(&surfaces[0]);
                let x = rng.random_range(-s.half.x..s.half.x) * 0.85;
                let y = rng.random_range(-s.half.y..s.half.y) * 0.85;
                let (sn, cs) = s.yaw.sin_cos();
                let p = Vec3::new(
                    s.centre.x + cs * x - sn * y,
                    s.centre.y + sn * x + cs * y,
                    s.centre.z,
                );
                self.prop(p, s.clearance, rng);
            } else {
                let p = Vec3::new(
                    rng.random_range(0.2..self.size.x - 0.2),
                    rng.random_range(0.2..self.size.y - 0.2),
                    0.0,
                );
                self.prop(p, 0.5, rng);
            }
        }
    }

    fn books(&mut self, s: &Support, rng: &mut impl Rng) {
        let (sn, cs) = s.yaw.sin_cos();
        let mut x = -s.half.x;
        while x < s.half.x - 0.05 {
            if rng.random_bool(0.15) {
                x += rng.random_range(0.05..0.3);
                continue;
            }
            let run_colors: Vec<Rgb> = (0..3).map(|_| palette_color(rng)).collect();
            let width = rng.random_range(0.02..0.05);
            let material = self.add(Material::Bands {
                colors: run_colors,
                width: 0.013,
            });
            let height = rng.random_range(0.15..0.3f32).min(s.clearance - 0.02);
            let depth = rng.random_range(0.14..0.22f32).min(2.0 * s.half.y);
            let lx = x + width / 2.0;
            let ly = s.half.y - depth / 2.0;
            let centre = Vec3::new(
                s.centre.x + cs * lx - sn * ly,
                s.centre.y + sn * lx + cs * ly,
                s.centre.z + height / 2.0,
            );
            if height > 0.05 {
                self.push_prop(
                    Shape::cuboid(centre, Vec3::new(width, depth, height), s.yaw),
                    material,
                );
            }
            x += width + 0.002;
        }
    }

    fn prop(&mut self, base: Vec3, clearance: f32, rng: &mut impl Rng) {
        let seed = Self::seed(rng);
        let c = palette_color(rng);
        let (shape, material) = match rng.random_range(0..5) {
            0 | 1 => {
                let size = Vec3::new(
                    rng.random_range(0.08..0.35),
                    rng.random_range(0.08..0.3),
                    rng.random_range(0.05..0.3),
                );
                let m = if rng.random_bool(0.5) {
                    Material::Bands {
                        colors: vec![c, palette_color(rng)],
                        width: size.x / 3.0,
                    }
                } else {
                    Material::Plain { color: c, seed }
                };
                (
                    Shape::cuboid(
                        base + Vec3::new(0.0, 0.0, size.z / 2.0),
                        size,
                        rng.random_range(0.0..3.2),
                    ),
                    m,
                )
            }
            2 | 3 => {
                let radius = rng.random_range(0.03..0.08);
                let height = rng.random_range(0.08..0.3);
                (
                    Shape::Cylinder {
                        base,
                        radius,
                        height,
                    },
                    Material::Plain { color: c, seed },
                )
            }
            _ => {
                let radius = rng.random_range(0.04..0.12);
                (
                    Shape::Sphere {
                        centre: base + Vec3::new(0.0, 0.0, radius),
                        radius,
                    },
                    Material::Plain { color: c, seed },
                )
            }
        };
        let b = shape.bounds();
        let fits = b.max.z - base.z <= clearance
            && b.min.x > 0.02
            && b.min.y > 0.02
            && b.max.x < self.size.x - 0.02
            && b.max.y < self.size.y - 0.02;
        let free = self.objects.iter().all(|o| {
            let ob = o.shape.bounds();
            // Props may rest on furniture (touching from below) but not intersect other things.
            !ob.overlaps(&b.expanded(-0.002)) || ob.max.z <= base.z + 1e-3
        });
        let clear_of_cameras = self.cameras.iter().all(|p| !b.expanded(0.3).contains(p));
        if fits && free && clear_of_cameras {
            let material = self.add(material);
            self.push_prop(shape, material);
        }
    }

    fn push_prop(&mut self, shape: Shape, material: MaterialId) {
        self.objects.push(Object {
            shape,
            material,
            class: SemanticClass::SmallStructure,
        });
    }
}

/// The floor rectangle a piece covers.
fn footprint(at: &Placement, size: Vec3) -> Aabb {
    let shape = Shape::cuboid(
        Vec3::new(at.position.x, at.position.y, 0.5),
        Vec3::new(size.x, size.y, 1.0),
        at.yaw,
    );
    let b = shape.bounds();
    Aabb {
        min: Vec3::new(b.min.x, b.min.y, 0.0),
        max: Vec3::new(b.max.x, b.max.y, 0.0),
    }
}

/// The floor area in front of a door, kept free.
fn door_footprint(door: &Decal, room: Vec3) -> Aabb {
    let (u0, u1) = (door.min.x - 0.1, door.max.x + 0.1);
    let reach = 1.0;
    let (min, max) = match door.wall {
        ShellSurface::WallWest => (Vec3::new(0.0, u0, 0.0), Vec3::new(reach, u1, 0.0)),
        ShellSurface::WallEast => (
            Vec3::new(room.x - reach, u0, 0.0),
            Vec3::new(room.x, u1, 0.0),
        ),
        ShellSurface::WallSouth => (Vec3::new(u0, 0.0, 0.0), Vec3::new(u1, reach, 0.0)),
        _ => (
            Vec3::new(u0, room.y - reach, 0.0),
            Vec3::new(u1, room.y, 0.0),
        ),
    };
    Aabb { min, max }
}

/// Lights spread along the room's long axis, just below the ceiling, with warm-white colour.
fn lights(count: usize, size: Vec3, rng: &mut impl Rng) -> Vec<Light> {
    let count = count.max(1);
    (0..count)
        .map(|i| {
            #[expect(clippy::cast_precision_loss)]
            let f = (i as f32 + 0.5) / count as f32;
            let along_x = size.x >= size.y;
            let jitter = Vector2::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3));
            let (x, y) = if along_x {
                (size.x * f, size.y * 0.5)
            } else {
                (size.x * 0.5, size.y * f)
            };
            #[expect(clippy::cast_precision_loss)]
            let power = 4.2 / (count as f32).sqrt() * rng.random_range(0.85..1.15);
            Light {
                position: Vec3::new(x + jitter.x, y + jitter.y, size.z - 0.25),
                intensity: [power, power * 0.96, power * 0.88],
            }
        })
        .collect()
}
