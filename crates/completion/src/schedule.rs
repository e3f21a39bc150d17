//! Learning-rate reduction on a validation plateau and early stopping (burn has neither).

use serde::{Deserialize, Serialize};

/// Reduce-on-plateau (PyTorch's `ReduceLROnPlateau`, mode `min`, relative threshold): when the
/// monitored loss has not improved by more than `threshold` (relative) for more than `patience`
/// epochs, the learning rate is multiplied by `factor` (not below `min_lr`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReduceOnPlateau {
    /// Current learning rate.
    #[serde(with = "exact")]
    pub lr: f64,
    /// Multiplier applied on a plateau.
    #[serde(with = "exact")]
    pub factor: f64,
    /// Epochs without improvement tolerated before a reduction.
    pub patience: usize,
    /// Lower bound of the learning rate.
    #[serde(with = "exact")]
    pub min_lr: f64,
    /// Relative improvement that counts (`loss < best * (1 - threshold)`).
    #[serde(with = "exact")]
    pub threshold: f64,
    /// Best loss seen (None before the first epoch).
    #[serde(with = "exact::option")]
    pub best: Option<f64>,
    /// Epochs since the last improvement or reduction.
    pub bad_epochs: usize,
}

impl ReduceOnPlateau {
    /// A scheduler starting at `lr`.
    pub fn new(lr: f64, factor: f64, patience: usize, min_lr: f64) -> Self {
        Self { lr, factor, patience, min_lr, threshold: 1e-4, best: None, bad_epochs: 0 }
    }

    /// Records the loss of one epoch; returns true when the learning rate was reduced.
    pub fn step(&mut self, loss: f64) -> bool {
        let improved = match self.best {
            None => true,
            Some(b) => loss < b * (1.0 - self.threshold),
        };
        if improved {
            self.best = Some(loss);
            self.bad_epochs = 0;
            return false;
        }
        self.bad_epochs += 1;
        if self.bad_epochs > self.patience {
            self.bad_epochs = 0;
            let new = (self.lr * self.factor).max(self.min_lr);
            let reduced = new < self.lr;
            self.lr = new;
            return reduced;
        }
        false
    }
}

/// Early stopping: stop after `patience` epochs without a new best loss.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EarlyStopping {
    /// Epochs without improvement tolerated.
    pub patience: usize,
    /// Best loss seen.
    #[serde(with = "exact::option")]
    pub best: Option<f64>,
    /// Epoch (1-based) of the best loss.
    pub best_epoch: usize,
    /// Epochs since the best.
    pub since_best: usize,
}

impl EarlyStopping {
    /// A stopper with `patience`.
    pub fn new(patience: usize) -> Self {
        Self { patience, best: None, best_epoch: 0, since_best: 0 }
    }

    /// Records epoch `epoch`'s loss; returns true when it is a new best.
    pub fn step(&mut self, epoch: usize, loss: f64) -> bool {
        if self.best.is_none_or(|b| loss < b) {
            self.best = Some(loss);
            self.best_epoch = epoch;
            self.since_best = 0;
            true
        } else {
            self.since_best += 1;
            false
        }
    }

    /// Whether training should stop.
    pub fn should_stop(&self) -> bool {
        self.since_best >= self.patience
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plateau_reduces_after_patience_and_respects_min() {
        let mut s = ReduceOnPlateau::new(1e-3, 0.1, 2, 2e-5);
        assert!(!s.step(1.0));
        assert!(!s.step(0.5)); // improvement
        assert!(!s.step(0.5)); // bad 1
        assert!(!s.step(0.6)); // bad 2
        assert!(s.step(0.5)); // bad 3 > patience: reduce
        assert!((s.lr - 1e-4).abs() < 1e-12);
        // A tiny relative improvement (below threshold) is not an improvement.
        assert!(!s.step(0.5 * (1.0 - 1e-5)));
        assert_eq!(s.bad_epochs, 1);
        s.step(0.7);
        assert!(s.step(0.7));
        assert!((s.lr - 2e-5).abs() < 1e-12, "clamped to min_lr, got {}", s.lr);
        s.step(0.7);
        s.step(0.7);
        assert!(!s.step(0.7), "at min_lr nothing is reduced");
        assert!((s.lr - 2e-5).abs() < 1e-12);
    }

    #[test]
    fn early_stopping_counts_epochs_since_best() {
        let mut e = EarlyStopping::new(3);
        assert!(e.step(1, 1.0));
        assert!(!e.step(2, 1.1));
        assert!(!e.step(3, 1.0));
        assert!(!e.should_stop());
        assert!(!e.step(4, 1.2));
        assert!(e.should_stop());
        assert_eq!(e.best_epoch, 1);
        assert!(e.step(5, 0.9));
        assert!(!e.should_stop());
    }
}

/// Serde helpers storing `f64` values as decimal strings, which Rust parses back exactly
/// (`serde_json` without its `float_roundtrip` feature may be off by one ulp), so a resumed run
/// continues bit-for-bit.
pub(crate) mod exact {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&v.to_string())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }

    pub mod option {
        use serde::{Deserialize, Deserializer, Serializer};

        pub fn serialize<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
            match v {
                Some(x) => s.serialize_some(&x.to_string()),
                None => s.serialize_none(),
            }
        }

        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
            let s = Option::<String>::deserialize(d)?;
            s.map(|s| s.parse().map_err(serde::de::Error::custom)).transpose()
        }
    }
}
