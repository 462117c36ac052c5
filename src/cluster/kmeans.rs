//! The paper's baseline: k-means on the experts' feature expectations ψ̂_i (Tables 3 and 5),
//! and the k-means++ (D²) seeding that EM also uses on the individual ω̂_i.
//!
//! Lloyd's algorithm: assign each point to its nearest centroid (squared L2; lowest index on
//! ties), move each centroid to its points' mean, until the assignment repeats or `max_iter`.
//! A centroid left with no points is moved to the point farthest from its centroid. `n_init`
//! seeded k-means++ starts; the least inertia Σ_i ‖x_i − c_{r_i}‖² wins (ties: earlier start).

use serde::{Deserialize, Serialize};

use crate::base::rng::{self, Rng};

/// A k-means clustering.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KMeans {
    /// Cluster of each point.
    pub labels: Vec<usize>,
    /// Centroids, k of them.
    pub centroids: Vec<Vec<f64>>,
    /// Σ_i ‖x_i − c_{r_i}‖².
    pub inertia: f64,
    /// Lloyd iterations of the winning start.
    pub iterations: usize,
}

fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// k-means++ seeding: k distinct point indices, the first uniform, each next drawn with
/// probability ∝ D(x)², the squared distance to the nearest chosen point (uniform among the
/// unchosen when every D is 0).
pub fn plus_plus(points: &[&[f64]], k: usize, rng: &mut Rng) -> Vec<usize> {
    let n = points.len();
    let k = k.min(n);
    if k == 0 {
        return Vec::new();
    }
    let mut chosen = vec![rng::index(rng, n)];
    let mut d2: Vec<f64> = points.iter().map(|p| dist2(p, points[chosen[0]])).collect();
    while chosen.len() < k {
        let total: f64 = (0..n).filter(|i| !chosen.contains(i)).map(|i| d2[i]).sum();
        let next = if total > 0.0 {
            let mut u = rng::uniform(rng) * total;
            let mut pick = None;
            for i in (0..n).filter(|i| !chosen.contains(i)) {
                if d2[i] > 0.0 {
                    pick = Some(i);
                    if u < d2[i] {
                        break;
                    }
                    u -= d2[i];
                }
            }
            pick.expect("a point with positive distance")
        } else {
            let free: Vec<usize> = (0..n).filter(|i| !chosen.contains(i)).collect();
            free[rng::index(rng, free.len())]
        };
        chosen.push(next);
        for i in 0..n {
            d2[i] = d2[i].min(dist2(points[i], points[next]));
        }
    }
    chosen
}

/// k-means of `points` (all the same dimension, k ≤ n) with `n_init` seeded starts.
pub fn kmeans(points: &[Vec<f64>], k: usize, n_init: usize, seed: u64, max_iter: usize) -> KMeans {
    let refs: Vec<&[f64]> = points.iter().map(Vec::as_slice).collect();
    let mut best: Option<KMeans> = None;
    for r in 0..n_init.max(1) {
        let mut rng = rng::stream(seed, r as u64);
        let seeds = plus_plus(&refs, k, &mut rng);
        let run = lloyd(
            &refs,
            seeds.iter().map(|&i| points[i].clone()).collect(),
            max_iter,
        );
        if best.as_ref().is_none_or(|b| run.inertia < b.inertia) {
            best = Some(run);
        }
    }
    best.expect("at least one start")
}

fn lloyd(points: &[&[f64]], mut centroids: Vec<Vec<f64>>, max_iter: usize) -> KMeans {
    let n = points.len();
    let k = centroids.len();
    let dim = points.first().map_or(0, |p| p.len());
    let mut labels: Vec<usize> = vec![usize::MAX; n];
    let mut iterations = 0;
    loop {
        let new: Vec<usize> = points
            .iter()
            .map(|p| {
                (0..k)
                    .min_by(|&a, &b| dist2(p, &centroids[a]).total_cmp(&dist2(p, &centroids[b])))
                    .unwrap_or(0)
            })
            .collect();
        let changed = new != labels;
        labels = new;
        if !changed || iterations >= max_iter {
            break;
        }
        iterations += 1;
        for j in 0..k {
            let members: Vec<usize> = (0..n).filter(|&i| labels[i] == j).collect();
            if members.is_empty() {
                // Move the empty centroid to the point farthest from its own centroid.
                let far = (0..n)
                    .max_by(|&a, &b| {
                        dist2(points[a], &centroids[labels[a]])
                            .total_cmp(&dist2(points[b], &centroids[labels[b]]))
                            .then(b.cmp(&a))
                    })
                    .unwrap_or(0);
                centroids[j] = points[far].to_vec();
                continue;
            }
            let mut c = vec![0.0; dim];
            for &i in &members {
                for (cv, x) in c.iter_mut().zip(points[i]) {
                    *cv += x;
                }
            }
            c.iter_mut().for_each(|x| *x /= members.len() as f64);
            centroids[j] = c;
        }
    }
    let inertia = (0..n)
        .map(|i| dist2(points[i], &centroids[labels[i]]))
        .sum();
    KMeans {
        labels,
        centroids,
        inertia,
        iterations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kmeans_separates_three_blobs() {
        let mut pts = Vec::new();
        for (cx, cy) in [(0.0, 0.0), (10.0, 0.0), (0.0, 10.0)] {
            for t in 0..5 {
                let e = t as f64 * 0.1;
                pts.push(vec![cx + e, cy - e]);
            }
        }
        let km = kmeans(&pts, 3, 5, 7, 100);
        for b in 0..3 {
            let l = km.labels[b * 5];
            assert!(km.labels[b * 5..b * 5 + 5].iter().all(|&x| x == l));
        }
        assert_ne!(km.labels[0], km.labels[5]);
        assert_ne!(km.labels[5], km.labels[10]);
        assert_ne!(km.labels[0], km.labels[10]);
    }

    #[test]
    fn plus_plus_picks_distinct_points_even_when_they_coincide() {
        let pts = [vec![1.0], vec![1.0], vec![1.0]];
        let refs: Vec<&[f64]> = pts.iter().map(Vec::as_slice).collect();
        let mut rng = rng::seeded(1);
        let mut s = plus_plus(&refs, 3, &mut rng);
        s.sort_unstable();
        assert_eq!(s, vec![0, 1, 2]);
    }
}
