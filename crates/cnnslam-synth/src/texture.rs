//! Procedural surface appearance: albedo as a function of surface coordinates in metres.
//!
//! Every material mixes coarse structure (planks, tiles, bricks, poster shapes) with fine detail
//! (grain, speckle), because direct tracking needs gradients at several pyramid levels; painted
//! walls are left nearly texture-less on purpose, as in real rooms.

use nalgebra::Vector2;

/// Linear-light RGB albedo in [0, 1].
pub type Rgb = [f32; 3];

/// A shape drawn on a poster, in poster coordinates (0..1 across its width and height).
#[derive(Clone, Copy, Debug)]
pub enum PosterShape {
    Disc {
        centre: [f32; 2],
        radius: f32,
        color: Rgb,
    },
    Rect {
        min: [f32; 2],
        max: [f32; 2],
        color: Rgb,
    },
    Stripe {
        offset: f32,
        width: f32,
        slope: f32,
        color: Rgb,
    },
}

/// The appearance of a surface.
#[derive(Clone, Debug)]
pub enum Material {
    /// Flat paint with a faint low-frequency unevenness.
    Paint { color: Rgb },
    /// Wood: planks along u with ring grain and fine fibres.
    Wood {
        light: Rgb,
        dark: Rgb,
        plank_width: f32,
        seed: u32,
    },
    /// Square tiles with grout lines and a per-tile shade.
    Tiles {
        color: Rgb,
        grout: Rgb,
        size: f32,
        seed: u32,
    },
    /// Carpet: multi-octave speckle.
    Carpet { color: Rgb, seed: u32 },
    /// Running-bond brick with mortar.
    Brick { color: Rgb, mortar: Rgb, seed: u32 },
    /// Woven fabric (sofas, beds).
    Fabric { color: Rgb, seed: u32 },
    /// A poster or picture: a background with random shapes, `size` metres across.
    Poster {
        background: Rgb,
        size: [f32; 2],
        shapes: Vec<PosterShape>,
    },
    /// Book spines or box labels: bands of colour along u.
    Bands { colors: Vec<Rgb>, width: f32 },
    /// Plastic or metal with slight mottling.
    Plain { color: Rgb, seed: u32 },
    /// A window: bright, bluish sky with a frame cross.
    Window { size: [f32; 2] },
}

/// A hash of a lattice point to [0, 1).
fn hash(x: i32, y: i32, seed: u32) -> f32 {
    #[expect(clippy::cast_sign_loss)]
    let mut h = (x as u32).wrapping_mul(0x8da6_b343)
        ^ (y as u32).wrapping_mul(0xd816_3841)
        ^ seed.wrapping_mul(0xcb1a_b31f);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    #[expect(clippy::cast_precision_loss)]
    let v = (h & 0x00ff_ffff) as f32 / 16_777_216.0;
    v
}

/// Smooth value noise on a unit lattice, in [0, 1).
fn value_noise(x: f32, y: f32, seed: u32) -> f32 {
    let (xf, yf) = (x.floor(), y.floor());
    #[expect(clippy::cast_possible_truncation)]
    let (xi, yi) = (xf as i32, yf as i32);
    let (tx, ty) = (x - xf, y - yf);
    let (sx, sy) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
    let a = hash(xi, yi, seed);
    let b = hash(xi + 1, yi, seed);
    let c = hash(xi, yi + 1, seed);
    let d = hash(xi + 1, yi + 1, seed);
    let top = a + (b - a) * sx;
    let bottom = c + (d - c) * sx;
    top + (bottom - top) * sy
}

/// How much of a pattern of `frequency` (cycles per metre) survives at a pixel footprint of
/// `footprint` metres: 1 up to a quarter cycle per pixel, fading to 0 at half a cycle. Detail
/// finer than the pixels would alias (shimmer from frame to frame), which no camera shows and
/// which breaks the brightness constancy that direct tracking relies on.
fn visibility(frequency: f32, footprint: f32) -> f32 {
    (2.0 - 4.0 * frequency * footprint).clamp(0.0, 1.0)
}

/// `value` where its `frequency` is resolved, its mean `mean` where it is not.
fn band_limited(value: f32, mean: f32, frequency: f32, footprint: f32) -> f32 {
    mean + (value - mean) * visibility(frequency, footprint)
}

/// Fractal sum of `octaves` noise layers starting at `frequency` (cycles per metre), in [0, 1);
/// octaves too fine for the pixel `footprint` fade to their mean.
fn fbm(uv: Vector2<f32>, frequency: f32, octaves: u32, seed: u32, footprint: f32) -> f32 {
    let (mut sum, mut amplitude, mut norm, mut f) = (0.0, 1.0, 0.0, frequency);
    for o in 0..octaves {
        let keep = visibility(f, footprint);
        if keep > 0.0 {
            let n = value_noise(uv.x * f, uv.y * f, seed.wrapping_add(o * 7919));
            sum += amplitude * (0.5 + (n - 0.5) * keep);
        } else {
            sum += amplitude * 0.5;
        }
        norm += amplitude;
        amplitude *= 0.5;
        f *= 2.0;
    }
    sum / norm
}

/// A triangle wave in [0, 1] with period 1: a cheap stand-in for |sin|.
fn triangle(x: f32) -> f32 {
    (2.0 * (x - x.floor()) - 1.0).abs()
}

fn mix(a: Rgb, b: Rgb, t: f32) -> Rgb {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

fn scale(c: Rgb, s: f32) -> Rgb {
    [c[0] * s, c[1] * s, c[2] * s]
}

impl Material {
    /// The albedo at surface coordinates `uv` (metres), seen with a pixel footprint of
    /// `footprint` metres (detail finer than that is averaged away).
    #[must_use]
    pub fn albedo(&self, uv: Vector2<f32>, footprint: f32) -> Rgb {
        match self {
            Self::Paint { color } => scale(
                *color,
                0.97 + 0.06 * value_noise(uv.x * 1.5, uv.y * 1.5, 11),
            ),
            Self::Wood {
                light,
                dark,
                plank_width,
                seed,
            } => wood(*light, *dark, *plank_width, *seed, uv, footprint),
            Self::Tiles {
                color,
                grout,
                size,
                seed,
            } => tiles(*color, *grout, *size, *seed, uv, footprint),
            Self::Carpet { color, seed } => {
                let n = fbm(uv, 40.0, 3, *seed, footprint) * 0.6
                    + fbm(uv, 3.0, 2, seed ^ 77, footprint) * 0.4;
                scale(*color, 0.6 + 0.8 * n)
            }
            Self::Brick {
                color,
                mortar,
                seed,
            } => brick(*color, *mortar, *seed, uv, footprint),
            Self::Fabric { color, seed } => {
                let weave = band_limited(
                    triangle(uv.x * 130.0) * triangle(uv.y * 130.0),
                    0.25,
                    130.0,
                    footprint,
                );
                let n = fbm(uv, 8.0, 2, *seed, footprint);
                scale(*color, 0.75 + 0.2 * weave + 0.25 * n)
            }
            Self::Poster {
                background,
                size,
                shapes,
            } => poster(*background, *size, shapes, uv, footprint),
            Self::Bands { colors, width } => {
                #[expect(
                    clippy::cast_possible_truncation,
                    clippy::cast_sign_loss,
                    clippy::cast_precision_loss
                )]
                let band = ((uv.x / width).floor().rem_euclid(colors.len() as f32)) as usize;
                let line = fbm(uv, 60.0, 1, 5, footprint);
                scale(colors[band.min(colors.len() - 1)], 0.85 + 0.15 * line)
            }
            Self::Plain { color, seed } => {
                scale(*color, 0.85 + 0.3 * fbm(uv, 12.0, 2, *seed, footprint))
            }
            Self::Window { size } => window(*size, uv),
        }
    }

    /// Whether the point `uv` is the outside seen through a window's glass, which daylight
    /// lights rather than the room's lamps ([`crate::RenderConfig::daylight`]).
    #[must_use]
    pub fn shows_daylight(&self, uv: Vector2<f32>) -> bool {
        matches!(self, Self::Window { size } if window_pane(*size, uv))
    }
}

fn wood(
    light: Rgb,
    dark: Rgb,
    plank_width: f32,
    seed: u32,
    uv: Vector2<f32>,
    footprint: f32,
) -> Rgb {
    let plank = (uv.y / plank_width).floor();
    #[expect(clippy::cast_possible_truncation)]
    let plank_seed = seed.wrapping_add((plank as i32).cast_unsigned().wrapping_mul(31));
    let local_v = uv.y - plank * plank_width;
    // Rings: distorted stripes along the plank; fibres: fine streaks.
    let warp = fbm(
        Vector2::new(uv.x * 0.5, local_v),
        2.0,
        3,
        plank_seed,
        footprint,
    ) * 6.0;
    let rings = (0.5 + 0.5 * ((local_v * 45.0 + warp) * std::f32::consts::PI).sin()).powf(3.0);
    let fibres = band_limited(
        value_noise(uv.x * 8.0, local_v * 300.0, plank_seed ^ 99),
        0.5,
        300.0,
        footprint,
    );
    let shade = 0.8 + 0.35 * hash(plank_seed.cast_signed(), 3, seed);
    let seam = if local_v < 0.003 { 0.45 } else { 1.0 };
    scale(mix(light, dark, rings * 0.6 + fibres * 0.25), shade * seam)
}

fn tiles(color: Rgb, grout: Rgb, size: f32, seed: u32, uv: Vector2<f32>, footprint: f32) -> Rgb {
    let (tx, ty) = ((uv.x / size).floor(), (uv.y / size).floor());
    let (fx, fy) = (uv.x / size - tx, uv.y / size - ty);
    let g = 0.012 / size;
    if fx < g || fy < g {
        return grout;
    }
    #[expect(clippy::cast_possible_truncation)]
    let shade = 0.85 + 0.3 * hash(tx as i32, ty as i32, seed);
    let speck = fbm(uv, 50.0, 2, seed ^ 1234, footprint);
    scale(color, shade * (0.9 + 0.2 * speck))
}

fn brick(color: Rgb, mortar: Rgb, seed: u32, uv: Vector2<f32>, footprint: f32) -> Rgb {
    let (bw, bh) = (0.24, 0.075);
    let row = (uv.y / bh).floor();
    let shift = if row.rem_euclid(2.0) == 0.0 {
        0.0
    } else {
        bw * 0.5
    };
    let col = ((uv.x + shift) / bw).floor();
    let (fx, fy) = ((uv.x + shift) / bw - col, uv.y / bh - row);
    if fx < 0.04 || fy < 0.12 {
        return scale(
            mortar,
            0.9 + 0.2
                * band_limited(
                    value_noise(uv.x * 80.0, uv.y * 80.0, seed),
                    0.5,
                    80.0,
                    footprint,
                ),
        );
    }
    #[expect(clippy::cast_possible_truncation)]
    let shade = 0.75 + 0.45 * hash(col as i32, row as i32, seed);
    scale(
        color,
        shade * (0.85 + 0.3 * fbm(uv, 30.0, 2, seed ^ 5, footprint)),
    )
}

fn poster(
    background: Rgb,
    size: [f32; 2],
    shapes: &[PosterShape],
    uv: Vector2<f32>,
    footprint: f32,
) -> Rgb {
    let (x, y) = (uv.x / size[0], uv.y / size[1]);
    if !(0.03..=0.97).contains(&x) || !(0.03..=0.97).contains(&y) {
        return [0.05, 0.05, 0.05]; // frame
    }
    let mut c = background;
    for s in shapes {
        match *s {
            PosterShape::Disc {
                centre,
                radius,
                color,
            } => {
                let (dx, dy) = ((x - centre[0]) * size[0], (y - centre[1]) * size[1]);
                if dx * dx + dy * dy < radius * radius {
                    c = color;
                }
            }
            PosterShape::Rect { min, max, color } => {
                if x >= min[0] && x <= max[0] && y >= min[1] && y <= max[1] {
                    c = color;
                }
            }
            PosterShape::Stripe {
                offset,
                width,
                slope,
                color,
            } => {
                if (y - offset - slope * x).abs() < width {
                    c = color;
                }
            }
        }
    }
    scale(
        c,
        0.95 + 0.1
            * band_limited(
                value_noise(uv.x * 200.0, uv.y * 200.0, 3),
                0.5,
                200.0,
                footprint,
            ),
    )
}

fn window(size: [f32; 2], uv: Vector2<f32>) -> Rgb {
    if window_pane(size, uv) {
        // Sky: brighter towards the top, with soft clouds.
        let cloud = fbm(uv, 1.5, 3, 42, 0.0);
        mix(
            [0.55, 0.7, 0.95],
            [0.95, 0.95, 0.97],
            cloud * 0.7 + uv.y / size[1] * 0.2,
        )
    } else {
        [0.8, 0.8, 0.78]
    }
}

/// Whether `uv` of a window `size` metres across is glass (the sky seen through it) rather
/// than its frame: a border and a middle bar 4 % of the size wide.
fn window_pane(size: [f32; 2], uv: Vector2<f32>) -> bool {
    let (x, y) = (uv.x / size[0], uv.y / size[1]);
    let frame = 0.04;
    let on_frame = x < frame
        || x > 1.0 - frame
        || y < frame
        || y > 1.0 - frame
        || (x - 0.5).abs() < frame * 0.5;
    !on_frame
}

/// Cell sizes (metres) of the two layers of clutter of [`surface_detail`]: sheets and boxes
/// of a lived-in desk at the coarse one, labels and small objects at the fine one.
const CLUTTER_CELLS: [f32; 2] = [0.3, 0.1];

/// One layer of clutter: in each square cell of `cell` metres a rectangle (with probability
/// 0.6) of its own brightness factor on the surface's, `2^(4h − 2.4)` for a hash `h` in [0, 1)
/// (log-uniform in 0.19–3.0); 1 outside it. Fades to 1 where the cells are too small for the
/// pixel `footprint`.
fn clutter(uv: Vector2<f32>, cell: f32, seed: u32, footprint: f32) -> f32 {
    let (cx, cy) = ((uv.x / cell).floor(), (uv.y / cell).floor());
    let (fx, fy) = (uv.x / cell - cx, uv.y / cell - cy);
    #[expect(clippy::cast_possible_truncation)]
    let (ix, iy) = (cx as i32, cy as i32);
    let at = |k: u32| hash(ix, iy, seed.wrapping_mul(31).wrapping_add(k));
    let (x0, y0) = (0.05 + 0.35 * at(1), 0.05 + 0.35 * at(2));
    let (x1, y1) = (x0 + 0.15 + 0.45 * at(3), y0 + 0.15 + 0.45 * at(4));
    let inside = at(0) < 0.6 && (x0..x1).contains(&fx) && (y0..y1).contains(&fy);
    let value = if inside {
        (4.0 * at(5) - 2.4).exp2()
    } else {
        1.0
    };
    band_limited(value, 1.0, 1.0 / cell, footprint)
}

/// The brightness factor of the clutter and grime that real rooms have on every surface
/// (`cnnslam synth --realistic`: the procedural materials alone have a quarter of the
/// gradients of fr1/rpy's desk, docs/real-data.md): two layers of [`clutter`] and a mottling,
/// mixed in by `amount` (0: none, factor 1):
///
/// ```text
/// f = max(0, 1 + amount · (clutter₀.₃ · clutter₀.₁ · (0.8 + 0.4 · fbm₁₅) − 1))
/// ```
///
/// `seed` tells surfaces apart, `footprint` (metres) band-limits it like the materials.
#[must_use]
pub fn surface_detail(uv: Vector2<f32>, seed: u32, footprint: f32, amount: f32) -> f32 {
    if amount <= 0.0 {
        return 1.0;
    }
    let mottle = 0.8 + 0.4 * fbm(uv, 15.0, 4, seed ^ 0x5eed, footprint);
    let layers = CLUTTER_CELLS
        .iter()
        .zip(0u32..)
        .map(|(&cell, k)| clutter(uv, cell, seed.wrapping_add(k * 977), footprint))
        .product::<f32>();
    (1.0 + amount * (layers * mottle - 1.0)).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A clutter rectangle by hand: cell (0, 0) at 0.24 m. Seed 3 draws a rectangle there
    /// (its first hash 0.303 < 0.6) of factor `2^(4 · 0.7928 − 2.4) = 1.7070`; outside it, and
    /// anywhere in the cell of seed 1 (first hash 0.727: none), the factor is 1; finer than the
    /// pixels it fades to 1.
    #[test]
    fn clutter_draws_a_rectangle_per_cell_by_its_hashes() {
        let cell = 0.24;
        let at = |k: u32| hash(0, 0, 3u32.wrapping_mul(31).wrapping_add(k));
        let (x0, y0) = (0.05 + 0.35 * at(1), 0.05 + 0.35 * at(2));
        let (x1, y1) = (x0 + 0.15 + 0.45 * at(3), y0 + 0.15 + 0.45 * at(4));
        let middle = Vector2::new(0.5 * (x0 + x1) * cell, 0.5 * (y0 + y1) * cell);
        let inside = clutter(middle, cell, 3, 0.001);
        assert!((inside - 1.7070).abs() < 1e-3, "{inside}");
        let outside = Vector2::new(0.5 * x0 * cell, 0.5 * y0 * cell);
        assert_eq!(clutter(outside, cell, 3, 0.001), 1.0);
        assert_eq!(clutter(middle, cell, 1, 0.001), 1.0);
        // Half a cell per pixel: the rectangle is not resolved and fades to the mean.
        assert_eq!(clutter(middle, cell, 3, cell * 0.5), 1.0);
        assert_eq!(surface_detail(middle, 3, 0.001, 0.0), 1.0);
    }

    /// Over many cells the detail varies by about a third, keeps the mean brightness, and
    /// scales with `amount`.
    #[test]
    fn surface_detail_varies_and_keeps_the_mean() {
        let stats = |amount: f32| {
            let vals: Vec<f32> = (0..40_000)
                .map(|i| {
                    #[expect(clippy::cast_precision_loss)]
                    let uv = Vector2::new((i % 200) as f32 * 0.011, (i / 200) as f32 * 0.013);
                    surface_detail(uv, 7, 0.001, amount)
                })
                .collect();
            let mean = vals.iter().sum::<f32>() / 40_000.0;
            let sd = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / 40_000.0).sqrt();
            (mean, sd)
        };
        let (mean, sd) = stats(1.0);
        assert!((mean - 1.0).abs() < 0.05, "mean {mean}");
        assert!((0.25..0.5).contains(&sd), "spread {sd}");
        let (half_mean, half_sd) = stats(0.5);
        assert!((half_mean - 1.0).abs() < 0.03, "mean {half_mean}");
        assert!((half_sd / sd - 0.5).abs() < 0.01, "{half_sd} vs {sd}");
    }

    #[test]
    fn noise_is_in_range_and_deterministic() {
        for i in 0..1000 {
            #[expect(clippy::cast_precision_loss)]
            let p = Vector2::new(i as f32 * 0.173, i as f32 * -0.311);
            let v = fbm(p, 3.0, 4, 9, 0.0);
            assert!((0.0..1.0).contains(&v));
            assert_eq!(v.to_bits(), fbm(p, 3.0, 4, 9, 0.0).to_bits());
        }
    }

    /// Textured materials must vary at fine scale (for tracking); paint must stay nearly flat.
    #[test]
    fn textured_materials_have_detail_and_paint_does_not() {
        let spread = |m: &Material| {
            let vals: Vec<f32> = (0..400)
                .map(|i| {
                    #[expect(clippy::cast_precision_loss)]
                    let uv =
                        Vector2::new(1.0 + (i % 20) as f32 * 0.004, 1.0 + (i / 20) as f32 * 0.004);
                    m.albedo(uv, 0.001).iter().sum::<f32>()
                })
                .collect();
            let mean = vals.iter().sum::<f32>() / 400.0;
            (vals.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / 400.0).sqrt() / mean
        };
        let paint = Material::Paint {
            color: [0.8, 0.8, 0.75],
        };
        let carpet = Material::Carpet {
            color: [0.4, 0.3, 0.3],
            seed: 1,
        };
        let wood = Material::Wood {
            light: [0.6, 0.4, 0.2],
            dark: [0.3, 0.15, 0.05],
            plank_width: 0.15,
            seed: 2,
        };
        assert!(spread(&paint) < 0.01, "paint {}", spread(&paint));
        assert!(spread(&carpet) > 0.05, "carpet {}", spread(&carpet));
        assert!(spread(&wood) > 0.05, "wood {}", spread(&wood));
    }
}
