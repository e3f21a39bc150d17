//! Network and training configurations (`configs/grasp/{cpu,tiny}.json`) and presets.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{GraspNetError, Result};

/// Architecture of both stages (one file, shared by the two runs of a model directory).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspNetConfig {
    /// Input grid resolution `R` (cells per axis).
    pub resolution: usize,
    /// Input grid half extent `h` (m); the data must use the same.
    pub half_extent: f32,
    /// 3-D CNN encoder: one stride-2 3x3x3 convolution (padding 1, ReLU) per entry with that many
    /// output channels, each halving the resolution; the result is flattened into a linear layer
    /// to the embedding.
    pub encoder_channels: Vec<usize>,
    /// Width of the grid embedding.
    pub embedding: usize,
    /// Palm positions relative to the grid centre are binned over `[-r, r]` per axis (m); a
    /// position outside falls into the edge bin.
    pub position_range: f32,
    /// Bins per pose component (stage 1).
    pub bins: usize,
    /// Fourier frequencies of the pose-component features (see `pose::push_features`).
    pub fourier: usize,
    /// Hidden width of each autoregressive head of stage 1 (two hidden layers).
    pub pose_hidden: usize,
    /// Number of stage-2 heads (5 in the paper; 1 for the single-head ablation).
    pub heads: usize,
    /// Hidden width of stage 2's trunk.
    pub joint_hidden: usize,
    /// Hidden layers of stage 2's trunk (>= 1).
    pub joint_layers: usize,
    /// Unit of the translation correction outputs (m): the network predicts `dt / scale`.
    pub translation_scale: f32,
    /// Unit of the rotation correction outputs (rad).
    pub rotation_scale: f32,
    /// Unit of the quality output (robust epsilon).
    pub quality_scale: f32,
    /// Stage 2's local geometry input: the occupancy grid sampled (trilinearly) on a lattice in
    /// the palm frame, over the box the fingers sweep, so that the joints and the quality see the
    /// shape where the fingers close rather than only through the global embedding. `None`: off
    /// (the models of sessions 1-4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub local: Option<LocalGrid>,
}

/// A lattice of `points^3` sample points over a box in the palm frame (see
/// [`GraspNetConfig::local`]); `train grasp --local-points N` fills the box from the hand
/// (`Hand::finger_workspace`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocalGrid {
    /// Lattice points per axis (>= 2).
    pub points: usize,
    /// Minimum corner of the box (palm frame, m).
    pub min: [f32; 3],
    /// Maximum corner of the box (palm frame, m).
    pub max: [f32; 3],
}

impl LocalGrid {
    /// Number of sample points (`points^3`).
    pub fn len(&self) -> usize {
        self.points.pow(3)
    }

    /// Whether the lattice is empty (never, once validated).
    pub fn is_empty(&self) -> bool {
        self.points == 0
    }

    /// The lattice points (palm frame, m), x slowest.
    pub fn lattice(&self) -> Vec<shapegrasp_geometry::math::Vec3> {
        let n = self.points;
        let at =
            |i: usize, a: usize| self.min[a] + (self.max[a] - self.min[a]) * i as f32 / (n - 1).max(1) as f32;
        let mut out = Vec::with_capacity(self.len());
        for x in 0..n {
            for y in 0..n {
                for z in 0..n {
                    out.push(shapegrasp_geometry::math::Vec3::new(at(x, 0), at(y, 1), at(z, 2)));
                }
            }
        }
        out
    }
}

impl GraspNetConfig {
    /// The `cpu` preset: R = 32, h = 0.18 m, 64 bins; predicts 1000 grasps well under 0.2 s on
    /// two cores (see the crate's `examples/predict_bench.rs`).
    pub fn cpu() -> Self {
        Self {
            resolution: 32,
            half_extent: 0.18,
            encoder_channels: vec![16, 32, 64],
            embedding: 128,
            position_range: 0.3,
            bins: 64,
            fourier: 4,
            pose_hidden: 192,
            heads: 5,
            joint_hidden: 256,
            joint_layers: 2,
            translation_scale: 0.01,
            rotation_scale: 0.1,
            quality_scale: 0.1,
            local: None,
        }
    }

    /// The `tiny` preset for tests (R = 8).
    pub fn tiny() -> Self {
        Self {
            resolution: 8,
            half_extent: 0.18,
            encoder_channels: vec![4, 8],
            embedding: 16,
            position_range: 0.3,
            bins: 16,
            fourier: 2,
            pose_hidden: 32,
            heads: 5,
            joint_hidden: 32,
            joint_layers: 1,
            translation_scale: 0.01,
            rotation_scale: 0.1,
            quality_scale: 0.1,
            local: None,
        }
    }

    /// Checks that the sizes fit together.
    pub fn validate(&self) -> Result<()> {
        let err = |m: String| Err(GraspNetError::Config(m));
        for (name, v) in [
            ("resolution", self.resolution),
            ("embedding", self.embedding),
            ("bins", self.bins),
            ("pose_hidden", self.pose_hidden),
            ("heads", self.heads),
            ("joint_hidden", self.joint_hidden),
            ("joint_layers", self.joint_layers),
        ] {
            if v == 0 {
                return err(format!("{name} must be > 0"));
            }
        }
        if self.encoder_channels.is_empty() || self.encoder_channels.contains(&0) {
            return err("encoder_channels must be non-empty and > 0".into());
        }
        let halvings = self.encoder_channels.len();
        if !self.resolution.is_multiple_of(1 << halvings) {
            return err(format!(
                "resolution {} must be divisible by 2^{halvings} ({} encoder_channels entries)",
                self.resolution,
                self.encoder_channels.len()
            ));
        }
        for (name, v) in [
            ("half_extent", self.half_extent),
            ("position_range", self.position_range),
            ("translation_scale", self.translation_scale),
            ("rotation_scale", self.rotation_scale),
            ("quality_scale", self.quality_scale),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return err(format!("{name} {v} must be finite and > 0"));
            }
        }
        if let Some(l) = &self.local {
            if !(2..=16).contains(&l.points) {
                return err(format!("local.points {} must be in 2..=16", l.points));
            }
            if (0..3).any(|a| !(l.min[a].is_finite() && l.max[a].is_finite() && l.min[a] < l.max[a])) {
                return err(format!("local box {:?}..{:?} must be finite with min < max", l.min, l.max));
            }
        }
        Ok(())
    }

    /// Resolution of the encoder's last feature grid.
    pub fn encoder_output_resolution(&self) -> usize {
        self.resolution >> self.encoder_channels.len()
    }
}

/// Training parameters of one stage together with the network they train (the file
/// `configs/grasp/*.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspTrainConfig {
    /// The architecture (both stages).
    pub net: GraspNetConfig,
    /// Initial AdamW learning rate.
    pub learning_rate: f64,
    /// AdamW weight decay.
    pub weight_decay: f32,
    /// Views (grids) per step.
    pub batch_size: usize,
    /// Grasps drawn (with replacement, seeded) per view and step.
    pub grasps_per_view: usize,
    /// Maximum number of epochs.
    pub max_epochs: usize,
    /// Steps per epoch (default: one pass over the training views).
    pub steps_per_epoch: Option<usize>,
    /// Reduce-on-plateau patience (epochs).
    pub plateau_patience: usize,
    /// Reduce-on-plateau factor.
    pub plateau_factor: f64,
    /// Lower bound of the learning rate.
    pub min_learning_rate: f64,
    /// Early stopping after this many epochs without a better validation loss.
    pub early_stop_patience: usize,
    /// Fraction of the views (chosen by file name and seed) held out for validation.
    pub val_fraction: f64,
    /// Stage 2: standard deviation of the input-pose translation noise per axis (m).
    pub noise_translation: f32,
    /// Stage 2: standard deviation of the input-pose rotation noise per rotation-vector axis (rad).
    pub noise_rotation: f32,
    /// Stage 2: weight of the correction term.
    pub correction_weight: f32,
    /// Stage 2: weight of the quality term.
    pub quality_weight: f32,
    /// Seed of initialisation, split, batches and noise.
    pub seed: u64,
}

impl GraspTrainConfig {
    /// Training parameters for `net` with the defaults (1 cm / 5 deg pose noise).
    pub fn with_net(net: GraspNetConfig) -> Self {
        Self {
            net,
            learning_rate: 1e-3,
            weight_decay: 0.01,
            batch_size: 16,
            grasps_per_view: 32,
            max_epochs: 100,
            steps_per_epoch: None,
            plateau_patience: 5,
            plateau_factor: 0.3,
            min_learning_rate: 1e-6,
            early_stop_patience: 15,
            val_fraction: 0.1,
            noise_translation: 0.01,
            noise_rotation: 0.087_266_46, // 5 degrees
            correction_weight: 1.0,
            quality_weight: 1.0,
            seed: 0,
        }
    }

    /// The `cpu` preset.
    pub fn cpu() -> Self {
        Self::with_net(GraspNetConfig::cpu())
    }

    /// The `tiny` preset (tests).
    pub fn tiny() -> Self {
        Self { batch_size: 4, grasps_per_view: 16, max_epochs: 3, ..Self::with_net(GraspNetConfig::tiny()) }
    }

    /// A preset by name (`cpu`, `tiny`).
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "cpu" => Some(Self::cpu()),
            "tiny" => Some(Self::tiny()),
            _ => None,
        }
    }

    /// Reads and validates a configuration file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| GraspNetError::io(path, e))?;
        let cfg: Self = serde_json::from_str(&text).map_err(|e| GraspNetError::corrupt(path, e))?;
        cfg.validate().map_err(|e| GraspNetError::corrupt(path, e))?;
        Ok(cfg)
    }

    /// Checks the values.
    pub fn validate(&self) -> Result<()> {
        self.net.validate()?;
        let err = |m: String| Err(GraspNetError::Config(m));
        if self.batch_size == 0 || self.grasps_per_view == 0 {
            return err("batch_size and grasps_per_view must be > 0".into());
        }
        if self.steps_per_epoch == Some(0) {
            return err("steps_per_epoch must be > 0".into());
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return err(format!("learning_rate {} must be > 0", self.learning_rate));
        }
        if !(0.0..1.0).contains(&self.val_fraction) {
            return err(format!("val_fraction {} must be in [0, 1)", self.val_fraction));
        }
        for (name, v) in [
            ("noise_translation", self.noise_translation),
            ("noise_rotation", self.noise_rotation),
            ("correction_weight", self.correction_weight),
            ("quality_weight", self.quality_weight),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return err(format!("{name} {v} must be finite and >= 0"));
            }
        }
        Ok(())
    }
}
