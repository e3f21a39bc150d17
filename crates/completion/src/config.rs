//! Network configurations (`configs/completion/*.json`) and presets.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{CompletionError, Result};

/// Architecture of the VQDIF network (after ShapeFormer's VQDIF).
///
/// All point coordinates the network sees are in the normalised object frame, inside the cube
/// `[-0.5, 0.5]^3`. Grid values sit at cell centres: cell `i` of a grid of resolution `G` covers
/// `[i/G - 0.5, (i+1)/G - 0.5)` along each axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VqdifConfig {
    /// Resolution `R` of the pooled point-feature grid and of the decoded feature grid.
    pub grid_resolution: usize,
    /// Hidden width of the local PointNet.
    pub pointnet_hidden: usize,
    /// Number of residual blocks of the local PointNet (>= 1).
    pub pointnet_blocks: usize,
    /// Channels of the per-cell features pooled on the `R^3` grid.
    pub feature_dim: usize,
    /// Output channels of each stride-2 Conv3d from `R` down to `L` (one entry per halving).
    pub down_channels: Vec<usize>,
    /// Resolution `L` of the quantised latent grid.
    pub latent_resolution: usize,
    /// Dimension of a codebook vector.
    pub code_dim: usize,
    /// Number of codes `K`.
    pub codebook_size: usize,
    /// Weight of the commitment loss `||z - sg(e)||^2`.
    pub commitment: f32,
    /// Decay of the exponential moving averages of the codebook (ShapeFormer: 0.99).
    pub ema_decay: f32,
    /// A code whose moving-average usage (assignments per training step) falls below this
    /// fraction of the mean usage (batch rows / codes) is restarted on a random encoder output of
    /// the current batch.
    pub dead_code_threshold: f32,
    /// Channels of the levels of the 3-D U-Net on the `L^3` latent grid (finest first).
    pub unet_channels: Vec<usize>,
    /// Output channels of each ConvTranspose3d from `L` up to `R` (one per doubling); the last is
    /// the channel count of the feature grid the implicit decoder samples.
    pub up_channels: Vec<usize>,
    /// Width of the implicit decoder's residual MLP.
    pub mlp_width: usize,
    /// Number of residual blocks of the implicit decoder.
    pub mlp_blocks: usize,
    /// Input clouds are subsampled (seeded) to at most this many points.
    pub max_points: usize,
}

impl VqdifConfig {
    /// The `paper` preset: ShapeFormer's VQDIF-16 (R=64, L=16, K=4096; 16.9M parameters), for a
    /// GPU.
    pub fn paper() -> Self {
        Self {
            grid_resolution: 64,
            pointnet_hidden: 32,
            pointnet_blocks: 5,
            feature_dim: 32,
            down_channels: vec![64, 128],
            latent_resolution: 16,
            code_dim: 128,
            codebook_size: 4096,
            commitment: 0.25,
            ema_decay: 0.99,
            dead_code_threshold: 0.1,
            unet_channels: vec![128, 256, 512],
            up_channels: vec![64, 32],
            mlp_width: 32,
            mlp_blocks: 5,
            max_points: 16384,
        }
    }

    /// The `cpu` preset: small enough to train on two CPU cores (R=32, L=8, K=512, U-Net 64/128;
    /// 1.13M parameters). One training step at batch 8 (2048 points, 2048 queries per example)
    /// takes about 0.37 s on this 2-core machine (0.60 s before the sparse first convolution and
    /// the fused last transposed convolution); `examples/bench.rs` and `examples/layers.rs`
    /// measure it.
    pub fn cpu() -> Self {
        Self {
            grid_resolution: 32,
            pointnet_hidden: 32,
            pointnet_blocks: 3,
            feature_dim: 16,
            down_channels: vec![32, 64],
            latent_resolution: 8,
            code_dim: 64,
            codebook_size: 512,
            commitment: 0.25,
            ema_decay: 0.99,
            dead_code_threshold: 0.1,
            unet_channels: vec![64, 128],
            up_channels: vec![32, 16],
            mlp_width: 32,
            mlp_blocks: 3,
            max_points: 2048,
        }
    }

    /// The `tiny` preset for tests (under 100k parameters).
    pub fn tiny() -> Self {
        Self {
            grid_resolution: 8,
            pointnet_hidden: 8,
            pointnet_blocks: 2,
            feature_dim: 8,
            down_channels: vec![16],
            latent_resolution: 4,
            code_dim: 16,
            codebook_size: 32,
            commitment: 0.25,
            ema_decay: 0.9,
            dead_code_threshold: 0.1,
            unet_channels: vec![16, 32],
            up_channels: vec![8],
            mlp_width: 16,
            mlp_blocks: 2,
            max_points: 512,
        }
    }

    /// A preset by name (`paper`, `cpu`, `tiny`).
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(Self::paper()),
            "cpu" => Some(Self::cpu()),
            "tiny" => Some(Self::tiny()),
            _ => None,
        }
    }

    /// Reads and validates a configuration file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| CompletionError::io(path, e))?;
        let cfg: Self = serde_json::from_str(&text).map_err(|e| CompletionError::corrupt(path, e))?;
        cfg.validate().map_err(|e| CompletionError::corrupt(path, e))?;
        Ok(cfg)
    }

    /// Checks that the sizes fit together (`R = L * 2^n`, U-Net depth divides `L`, ...).
    pub fn validate(&self) -> Result<()> {
        let err = |m: String| Err(CompletionError::Config(m));
        let positive = [
            ("grid_resolution", self.grid_resolution),
            ("pointnet_hidden", self.pointnet_hidden),
            ("pointnet_blocks", self.pointnet_blocks),
            ("feature_dim", self.feature_dim),
            ("latent_resolution", self.latent_resolution),
            ("code_dim", self.code_dim),
            ("codebook_size", self.codebook_size),
            ("mlp_width", self.mlp_width),
            ("max_points", self.max_points),
        ];
        for (name, v) in positive {
            if v == 0 {
                return err(format!("{name} must be > 0"));
            }
        }
        let n = self.down_channels.len();
        if self.latent_resolution << n != self.grid_resolution {
            return err(format!(
                "grid_resolution {} must equal latent_resolution {} * 2^{} (one halving per down_channels entry)",
                self.grid_resolution, self.latent_resolution, n
            ));
        }
        if self.up_channels.len() != n {
            return err(format!(
                "up_channels needs {n} entries (as down_channels), has {}",
                self.up_channels.len()
            ));
        }
        if self.unet_channels.is_empty() {
            return err("unet_channels must not be empty".into());
        }
        let levels = self.unet_channels.len() - 1;
        if !self.latent_resolution.is_multiple_of(1 << levels) {
            return err(format!(
                "latent_resolution {} must be divisible by 2^{levels} for a {}-level U-Net",
                self.latent_resolution,
                levels + 1
            ));
        }
        if self.down_channels.iter().chain(&self.up_channels).chain(&self.unet_channels).any(|&c| c == 0) {
            return err("channel counts must be > 0".into());
        }
        if !(0.0..1.0).contains(&self.ema_decay) {
            return err(format!("ema_decay {} must be in [0, 1)", self.ema_decay));
        }
        if !(self.commitment.is_finite() && self.commitment >= 0.0) {
            return err(format!("commitment {} must be finite and >= 0", self.commitment));
        }
        Ok(())
    }

    /// Channels of the feature grid the implicit decoder samples.
    pub fn decoder_feature_dim(&self) -> usize {
        *self.up_channels.last().unwrap_or(&self.unet_channels[0])
    }
}
