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

/// Associates by evo's rule (`evo.core.sync.associate_trajectories`, nearest time): every stamp
/// of the list with fewer entries (the second list when both are equally long) takes the closest
/// stamp of the other within `max_dt` (inclusive; on a tie, the earlier one). Unlike the TUM
/// rule this is not one-to-one: two sparse stamps may share a dense one across a gap.
///
/// Both lists must be sorted ascending. `offset` is added to `second`. The result is sorted by
/// the iterated list.
#[must_use]
pub fn associate_nearest(first: &[f64], second: &[f64], max_dt: f64, offset: f64) -> Vec<Match> {
    let second_longer = second.len() > first.len();
    let (short, long): (Vec<f64>, Vec<f64>) = if second_longer {
        (first.to_vec(), second.iter().map(|b| b + offset).collect())
    } else {
        (second.to_vec(), first.iter().map(|a| a - offset).collect())
    };
    let (Some(&lo), Some(&hi)) = (long.first(), long.last()) else {
        return Vec::new();
    };
    let mut matches = Vec::new();
    for (i, &s) in short.iter().enumerate() {
        if s < lo - max_dt || s > hi + max_dt {
            continue;
        }
        let upper = long.partition_point(|&l| l <= s).min(long.len() - 1);
        let diff_upper = long[upper] - s;
        let diff_lower = if upper > 0 {
            s - long[upper - 1]
        } else {
            f64::INFINITY
        };
        let j = if diff_upper <= max_dt && diff_upper < diff_lower {
            upper
        } else if diff_lower <= max_dt && diff_lower <= diff_upper {
            upper - 1
        } else {
            continue;
        };
        matches.push(if second_longer {
            Match {
                first: i,
                second: j,
            }
        } else {
            Match {
                first: j,
                second: i,
            }
        });
    }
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
    fn the_nearest_rule_may_share_a_stamp_across_a_gap() {
        // Dense list with a gap between 1.00 and 1.05; sparse stamps inside the gap.
        let dense = [0.98, 0.99, 1.00, 1.05, 1.06];
        let sparse = [1.015, 1.035];
        let tum = associate(&dense, &sparse, 0.02, 0.0);
        let evo = associate_nearest(&dense, &sparse, 0.02, 0.0);
        assert_eq!(tum.len(), 2, "one-to-one: 1.015-1.00 and 1.035-1.05");
        let pairs: Vec<(usize, usize)> = evo.iter().map(|m| (m.first, m.second)).collect();
        // 1.015 → 1.00 (0.015 against 0.035), 1.035 → 1.05.
        assert_eq!(pairs, vec![(2, 0), (3, 1)]);
        let shared = associate_nearest(&[0.0, 1.0, 2.0, 3.0], &[1.004, 1.006], 0.01, 0.0);
        assert_eq!(
            shared.iter().map(|m| m.first).collect::<Vec<_>>(),
            vec![1, 1],
            "both take 1.0"
        );
        assert_eq!(
            associate(&[0.0, 1.0, 2.0, 3.0], &[1.004, 1.006], 0.01, 0.0).len(),
            1
        );
        // Offsets shift the second list in both directions of iteration.
        assert_eq!(associate_nearest(&[5.0, 6.0], &[4.5], 0.01, 0.5).len(), 1);
        assert_eq!(associate_nearest(&[5.0], &[4.5, 7.0], 0.01, 0.5).len(), 1);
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
