//! Dense per-pixel depth hypotheses of a keyframe, in depth (for the CNN fusion) or in inverse
//! depth (for stereo and tracking).

/// Depth `D` (metres, 0 = none) and its variance `U` (m²), row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthMap {
    pub width: usize,
    pub height: usize,
    pub depth: Vec<f32>,
    pub variance: Vec<f32>,
}

/// Inverse depth `ρ = 1/D` (1/m, 0 = none), its variance (1/m²) and LSD-SLAM's validity
/// counter (how often stereo confirmed a hypothesis, minus how often it failed), row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct InverseDepthMap {
    pub width: usize,
    pub height: usize,
    pub inverse_depth: Vec<f32>,
    pub variance: Vec<f32>,
    pub validity: Vec<i16>,
}

impl DepthMap {
    /// The median of the known depths (> 0), `None` where there are none.
    #[must_use]
    pub fn median_depth(&self) -> Option<f32> {
        let mut known: Vec<f32> = self.depth.iter().copied().filter(|d| *d > 0.0).collect();
        (!known.is_empty()).then(|| median(&mut known))
    }

    /// First-order conversion: `ρ = 1/D`, `Var ρ = U / D⁴` (since `dρ/dD = −1/D²`).
    #[must_use]
    pub fn to_inverse(&self, validity: i16) -> InverseDepthMap {
        let mut inverse_depth = vec![0.0; self.depth.len()];
        let mut variance = vec![0.0; self.depth.len()];
        let mut valid = vec![0; self.depth.len()];
        for i in 0..self.depth.len() {
            let d = self.depth[i];
            if d > 0.0 && d.is_finite() {
                inverse_depth[i] = 1.0 / d;
                variance[i] = self.variance[i] / (d * d * d * d);
                valid[i] = validity;
            }
        }
        InverseDepthMap {
            width: self.width,
            height: self.height,
            inverse_depth,
            variance,
            validity: valid,
        }
    }
}

impl InverseDepthMap {
    /// A map with no hypotheses.
    #[must_use]
    pub fn empty(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            inverse_depth: vec![0.0; width * height],
            variance: vec![0.0; width * height],
            validity: vec![0; width * height],
        }
    }

    /// Whether pixel `i` has a hypothesis.
    #[inline]
    #[must_use]
    pub fn is_valid(&self, i: usize) -> bool {
        self.inverse_depth[i] > 0.0
    }

    /// First-order conversion back: `D = 1/ρ`, `U = Var ρ / ρ⁴`.
    #[must_use]
    pub fn to_depth(&self) -> DepthMap {
        let mut depth = vec![0.0; self.inverse_depth.len()];
        let mut variance = vec![0.0; self.inverse_depth.len()];
        for i in 0..self.inverse_depth.len() {
            let r = self.inverse_depth[i];
            if r > 0.0 {
                depth[i] = 1.0 / r;
                variance[i] = self.variance[i] / (r * r * r * r);
            }
        }
        DepthMap {
            width: self.width,
            height: self.height,
            depth,
            variance,
        }
    }

    /// Share of pixels with a hypothesis.
    #[must_use]
    pub fn density(&self) -> f64 {
        let n = self.inverse_depth.iter().filter(|&&r| r > 0.0).count();
        #[expect(clippy::cast_precision_loss)]
        let share = n as f64 / self.inverse_depth.len().max(1) as f64;
        share
    }
}

/// The middle value of `values` (the upper of the two middle ones for an even count), reordering
/// them; `values` must not be empty.
pub(crate) fn median(values: &mut [f32]) -> f32 {
    let mid = values.len() / 2;
    *values.select_nth_unstable_by(mid, f32::total_cmp).1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_are_first_order_inverses() {
        let d = DepthMap {
            width: 2,
            height: 1,
            depth: vec![2.0, 0.0],
            variance: vec![0.04, 0.0],
        };
        let inv = d.to_inverse(3);
        assert_eq!(inv.inverse_depth, vec![0.5, 0.0]);
        // σ_D = 0.2 m at 2 m: σ_ρ = 0.2 / 4 = 0.05, variance 0.0025.
        assert!((inv.variance[0] - 0.0025).abs() < 1e-9);
        assert_eq!(inv.validity, vec![3, 0]);
        let back = inv.to_depth();
        assert!((back.depth[0] - 2.0).abs() < 1e-6 && (back.variance[0] - 0.04).abs() < 1e-7);
        assert_eq!(back.depth[1], 0.0);
        assert!((inv.density() - 0.5).abs() < 1e-12);
    }
}
