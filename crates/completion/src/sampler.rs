//! Example samplers: a seeded uniform permutation per epoch, and the finetuning importance
//! sampler (views by their last loss, objects by inverse class frequency).

use rand::RngExt;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use shapegrasp_geometry::rng;

use crate::error::{CompletionError, Result};

/// The examples of one epoch without weighting: a permutation of `0..len` drawn from `seed`.
pub fn uniform_epoch(len: usize, seed: u64, epoch: u64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..len).collect();
    idx.shuffle(&mut rng::stream(seed, epoch));
    idx
}

/// Hard-example mining for finetuning. An object is drawn with probability proportional to
/// `1 / (number of objects of its class)`, so every class is drawn equally often; then one of its
/// views with probability proportional to that view's last training loss.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImportanceSampler {
    /// Object of every view (example).
    pub object_of_view: Vec<usize>,
    /// Class of every object.
    pub class_of_object: Vec<usize>,
    /// Last loss of every view (initially `initial_loss`).
    pub losses: Vec<f32>,
}

/// Losses are floored here so that no view becomes impossible to draw.
const MIN_LOSS: f32 = 1e-6;

impl ImportanceSampler {
    /// A sampler over views whose objects and classes are given; all views start at
    /// `initial_loss`.
    pub fn new(object_of_view: Vec<usize>, class_of_object: Vec<usize>, initial_loss: f32) -> Result<Self> {
        if object_of_view.is_empty() {
            return Err(CompletionError::Input("importance sampler: no views".into()));
        }
        if let Some(&o) = object_of_view.iter().find(|&&o| o >= class_of_object.len()) {
            return Err(CompletionError::Input(format!(
                "importance sampler: view of object {o}, but only {} objects have a class",
                class_of_object.len()
            )));
        }
        let losses = vec![initial_loss.max(MIN_LOSS); object_of_view.len()];
        Ok(Self { object_of_view, class_of_object, losses })
    }

    /// Records the latest loss of `view` (non-finite losses are ignored).
    pub fn update(&mut self, view: usize, loss: f32) {
        if loss.is_finite() && view < self.losses.len() {
            self.losses[view] = loss.max(MIN_LOSS);
        }
    }

    /// The probability of drawing each view.
    pub fn probabilities(&self) -> Vec<f64> {
        let n_obj = self.class_of_object.len();
        let n_class = self.class_of_object.iter().copied().max().map_or(0, |c| c + 1);
        let mut objects_per_class = vec![0usize; n_class];
        let mut has_view = vec![false; n_obj];
        for &o in &self.object_of_view {
            has_view[o] = true;
        }
        for (o, &c) in self.class_of_object.iter().enumerate() {
            if has_view[o] {
                objects_per_class[c] += 1;
            }
        }
        let mut loss_per_object = vec![0f64; n_obj];
        for (v, &o) in self.object_of_view.iter().enumerate() {
            loss_per_object[o] += self.losses[v] as f64;
        }
        let object_weight = |o: usize| {
            if has_view[o] { 1.0 / objects_per_class[self.class_of_object[o]] as f64 } else { 0.0 }
        };
        let total: f64 = (0..n_obj).map(object_weight).sum();
        self.object_of_view
            .iter()
            .enumerate()
            .map(|(v, &o)| object_weight(o) / total * self.losses[v] as f64 / loss_per_object[o])
            .collect()
    }

    /// Draws `n` views (with replacement) from `seed` and `epoch`.
    pub fn sample(&self, n: usize, seed: u64, epoch: u64) -> Vec<usize> {
        let p = self.probabilities();
        let mut cdf = Vec::with_capacity(p.len());
        let mut acc = 0.0;
        for x in p {
            acc += x;
            cdf.push(acc);
        }
        let mut r = rng::stream(seed, epoch);
        (0..n)
            .map(|_| {
                let u: f64 = r.random::<f64>() * acc;
                cdf.partition_point(|&c| c <= u).min(cdf.len() - 1)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_epoch_is_a_seeded_permutation() {
        let a = uniform_epoch(50, 7, 3);
        let mut s = a.clone();
        s.sort_unstable();
        assert_eq!(s, (0..50).collect::<Vec<_>>());
        assert_eq!(a, uniform_epoch(50, 7, 3));
        assert_ne!(a, uniform_epoch(50, 7, 4));
    }

    #[test]
    fn probabilities_balance_classes_and_follow_losses() {
        // Objects 0, 1, 2 of class 0, object 3 of class 1; two views per object.
        let views: Vec<usize> = (0..8).map(|v| v / 2).collect();
        let mut s = ImportanceSampler::new(views, vec![0, 0, 0, 1], 1.0).unwrap();
        s.update(6, 3.0); // object 3: view 6 has 3x the loss of view 7
        let p = s.probabilities();
        let sum: f64 = p.iter().sum();
        assert!((sum - 1.0).abs() < 1e-12);
        // Class 1 (one object) gets half of the mass, as class 0 (three objects).
        assert!((p[6] + p[7] - 0.5).abs() < 1e-12);
        assert!((p[6] - 0.375).abs() < 1e-12 && (p[7] - 0.125).abs() < 1e-12);
        for (v, pv) in p.iter().enumerate().take(6) {
            assert!((pv - 0.5 / 6.0).abs() < 1e-12, "view {v}: {pv}");
        }
    }

    #[test]
    fn sampling_frequencies_match_probabilities() {
        let views: Vec<usize> = (0..6).map(|v| v / 2).collect();
        let mut s = ImportanceSampler::new(views, vec![0, 1, 1], 1.0).unwrap();
        s.update(0, 4.0);
        s.update(3, 0.0); // floored, practically never drawn
        let p = s.probabilities();
        let n = 200_000;
        let draws = s.sample(n, 11, 0);
        let mut freq = [0usize; 6];
        for d in &draws {
            freq[*d] += 1;
        }
        for (v, (count, pv)) in freq.iter().zip(&p).enumerate() {
            let f = *count as f64 / n as f64;
            assert!((f - pv).abs() < 0.005, "view {v}: frequency {f} vs probability {pv}");
        }
        assert!(freq[3] < 5);
        assert_eq!(draws, s.sample(n, 11, 0));
    }

    #[test]
    fn bad_metadata_is_an_error() {
        assert!(ImportanceSampler::new(vec![], vec![], 1.0).is_err());
        assert!(ImportanceSampler::new(vec![0, 2], vec![0, 0], 1.0).is_err());
    }
}
