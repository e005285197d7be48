//! Timestamp association by the TUM RGB-D rule (`associate.py` of the benchmark tools).

/// A pair of indices into the two stamp lists that were associated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Match {
    pub first: usize,
    pub second: usize,
}

/// Associates two stamp lists one-to-one, as the TUM benchmark's `associate.py` does: every pair
/// with `|a − (b + offset)| < max_dt` is a candidate; candidates are taken greedily in order of
/// increasing difference (ties by `a`, then `b`), each stamp used at most once.
///
/// `second` must be sorted ascending (it is searched by bisection); `first` may be in any order.
/// The result is sorted by `first`'s stamps.
#[must_use]
pub fn associate(first: &[f64], second: &[f64], max_dt: f64, offset: f64) -> Vec<Match> {
    let mut candidates: Vec<(f64, usize, usize)> = Vec::new();
    for (i, &a) in first.iter().enumerate() {
        // Only stamps in (a − offset − max_dt, a − offset + max_dt) can match.
        let lo = second.partition_point(|&b| b + offset <= a - max_dt);
        for (j, &b) in second.iter().enumerate().skip(lo) {
            let diff = (a - (b + offset)).abs();
            if b + offset >= a + max_dt {
                break;
            }
            if diff < max_dt {
                candidates.push((diff, i, j));
            }
        }
    }
    candidates.sort_by(|x, y| {
        x.0.total_cmp(&y.0)
            .then(first[x.1].total_cmp(&first[y.1]))
            .then(second[x.2].total_cmp(&second[y.2]))
    });
    let mut used_first = vec![false; first.len()];
    let mut used_second = vec![false; second.len()];
    let mut matches = Vec::new();
    for (_, i, j) in candidates {
        if !used_first[i] && !used_second[j] {
            used_first[i] = true;
            used_second[j] = true;
            matches.push(Match {
                first: i,
                second: j,
            });
        }
    }
    matches.sort_by(|x, y| first[x.first].total_cmp(&first[y.first]));
    matches
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_pairs_win_and_each_stamp_is_used_once() {
        let rgb = [1.000, 1.033, 1.066, 1.100];
        let depth = [0.995, 1.030, 1.031, 1.090, 1.500];
        let m = associate(&rgb, &depth, 0.02, 0.0);
        let pairs: Vec<(usize, usize)> = m.iter().map(|m| (m.first, m.second)).collect();
        // 1.033 takes 1.031 (diff 0.002) rather than 1.030; 1.066 has nothing within 0.02;
        // 1.100 takes 1.090 (diff 0.010); 1.500 is too far from everything.
        assert_eq!(pairs, vec![(0, 0), (1, 2), (3, 3)]);
    }

    #[test]
    fn the_window_is_strict_and_offsets_shift_the_second_list() {
        let m = associate(&[1.0], &[1.5], 0.02, 0.0);
        assert!(m.is_empty());
        let m = associate(&[1.0], &[1.02], 0.02, 0.0);
        assert!(m.is_empty(), "|Δt| = max_dt is not a match");
        let m = associate(&[1.0], &[0.5], 0.02, 0.49);
        assert_eq!(
            m,
            vec![Match {
                first: 0,
                second: 0
            }]
        );
    }

    #[test]
    fn agrees_with_the_quadratic_definition() {
        // A brute-force version of associate.py on irregular stamps.
        let first: Vec<f64> = (0..200)
            .map(|i| f64::from(i) * 0.0333 + (f64::from(i) * 0.7).sin() * 0.01)
            .collect();
        let second: Vec<f64> = (0..150).map(|i| f64::from(i) * 0.045 + 0.003).collect();
        let mut cands = Vec::new();
        for (i, a) in first.iter().enumerate() {
            for (j, b) in second.iter().enumerate() {
                if (a - b).abs() < 0.02 {
                    cands.push(((a - b).abs(), i, j));
                }
            }
        }
        cands.sort_by(|x, y| x.partial_cmp(y).unwrap_or(std::cmp::Ordering::Equal));
        let (mut uf, mut us, mut want) = (vec![false; 200], vec![false; 150], Vec::new());
        for (_, i, j) in cands {
            if !uf[i] && !us[j] {
                uf[i] = true;
                us[j] = true;
                want.push(Match {
                    first: i,
                    second: j,
                });
            }
        }
        want.sort_by_key(|m| m.first);
        assert_eq!(associate(&first, &second, 0.02, 0.0), want);
    }
}
