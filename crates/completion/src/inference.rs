//! Inference: a trained model from a directory, encoding a cloud, decoding occupancies.

use std::path::Path;

use burn::prelude::*;
use burn::tensor::activation::sigmoid;
use rand::seq::SliceRandom;
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::rng;

use crate::config::VqdifConfig;
use crate::error::{CompletionError, Result};
use crate::host::{HostMlp, cell_major};
use crate::model::Vqdif;
use crate::store;

/// File name of the configuration in a model directory.
pub const CONFIG_FILE: &str = "config.json";
/// File name of a model's weight checksums (`{"sha256": {"model.bpk": hex}}`).
pub const META_FILE: &str = "meta.json";
/// File name of the weights in a model directory.
pub const WEIGHTS_FILE: &str = "model.bpk";

/// Queries decoded per forward pass.
const DECODE_CHUNK: usize = 65536;

/// A trained completion network ready for inference (no autodiff).
#[derive(Debug, Clone)]
pub struct CompletionModel {
    config: VqdifConfig,
    net: Vqdif,
    device: Device,
    /// The implicit decoder's weights on the host (the fast decoding path).
    host: HostMlp,
}

/// The latent of one object: the code of every latent cell and the decoded feature grid.
#[derive(Debug, Clone)]
pub struct Latent {
    /// Code index of each latent cell, `L^3` in (x, y, z) order.
    pub codes: Vec<i64>,
    /// Decoded feature grid `[1, F, R, R, R]`.
    features: Tensor<5>,
    /// The same grid on the host, `[R^3, F]` cell-major (for [`host`](crate::host) decoding).
    host_grid: Vec<f32>,
    /// Resolution of the feature grid.
    host_res: usize,
}

/// Checks that a point set is non-empty and finite; `what` names it in the error.
pub fn check_points(points: &[Vec3], what: &str) -> Result<()> {
    if points.is_empty() {
        return Err(CompletionError::Input(format!("{what} is empty")));
    }
    if let Some(i) = points.iter().position(|p| !p.is_finite()) {
        return Err(CompletionError::Input(format!("{what}: point {i} is not finite ({:?})", points[i])));
    }
    Ok(())
}

/// Errors on the first non-finite query point.
fn check_finite_queries(points: &[Vec3]) -> Result<()> {
    match points.iter().position(|p| !p.is_finite()) {
        Some(i) => Err(CompletionError::Input(format!("query point {i} is not finite ({:?})", points[i]))),
        None => Ok(()),
    }
}

/// At most `max` points of `cloud`, a seeded random subset when it has more.
pub fn subsample(cloud: &[Vec3], max: usize, seed: u64) -> Vec<Vec3> {
    if cloud.len() <= max {
        return cloud.to_vec();
    }
    let mut idx: Vec<usize> = (0..cloud.len()).collect();
    idx.shuffle(&mut rng::seeded(seed));
    idx.truncate(max);
    idx.sort_unstable();
    idx.into_iter().map(|i| cloud[i]).collect()
}

impl CompletionModel {
    /// Wraps a network (moved to inference mode on `device`).
    pub fn new(config: VqdifConfig, net: Vqdif, device: &Device) -> Self {
        let net = net.valid().to_device(device);
        let host = net.implicit_host();
        Self { config, net, device: device.clone(), host }
    }

    /// Loads `dir/config.json` and `dir/model.bpk` onto `device`.
    pub fn load_on(dir: &Path, device: &Device) -> Result<Self> {
        let config = store::read_required(&dir.join(CONFIG_FILE), "model configuration")?;
        // A bad configuration is reported before missing weights.
        Self::parse_config(dir, &config)?;
        let weights_path = dir.join(WEIGHTS_FILE);
        let weights = store::read_required(&weights_path, "model weights")?;
        store::verify_sha256(&weights, &weights_path, &dir.join(META_FILE))?;
        Self::from_bytes(dir, &config, weights, device)
    }

    fn parse_config(dir: &Path, config: &[u8]) -> Result<VqdifConfig> {
        let cfg_path = dir.join(CONFIG_FILE);
        let config: VqdifConfig = store::parse_json(config, &cfg_path)?;
        config.validate().map_err(|e| CompletionError::corrupt(&cfg_path, e))?;
        Ok(config)
    }

    /// A model from the contents of a model directory's `config.json` and `model.bpk` (e.g.
    /// embedded in a binary); errors name the files as if they were in `dir`.
    pub fn from_bytes(dir: &Path, config: &[u8], weights: Vec<u8>, device: &Device) -> Result<Self> {
        let config = Self::parse_config(dir, config)?;
        let net = store::load_module_bytes(Vqdif::new(&config, 0, device), weights, &dir.join(WEIGHTS_FILE))?;
        Ok(Self::new(config, net, device))
    }

    /// Loads a model directory onto the CPU (flex backend).
    pub fn load(dir: &Path) -> Result<Self> {
        Self::load_on(dir, &Device::flex())
    }

    /// Writes `dir/config.json`, `dir/model.bpk` and `dir/meta.json` with the weights' sha256
    /// (atomically per file, creating `dir`).
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| CompletionError::io(dir, e))?;
        store::write_json(&dir.join(CONFIG_FILE), &self.config)?;
        let sha = store::save_module(&self.net, &dir.join(WEIGHTS_FILE))?;
        store::write_json(
            &dir.join(META_FILE),
            &serde_json::json!({ store::SHA256_KEY: { WEIGHTS_FILE: sha } }),
        )
    }

    /// The architecture.
    pub fn config(&self) -> &VqdifConfig {
        &self.config
    }

    /// The network.
    pub fn net(&self) -> &Vqdif {
        &self.net
    }

    /// Encodes a partial cloud (normalised frame, `[-0.5, 0.5]^3`) to its latent. Clouds larger
    /// than `max_points` are subsampled with a fixed seed. Errors on an empty or non-finite cloud.
    pub fn encode(&self, cloud: &[Vec3]) -> Result<Latent> {
        check_points(cloud, "input cloud")?;
        let pts = subsample(cloud, self.config.max_points, 0);
        let batch = vec![0usize; pts.len()];
        let z = self.net.encode_continuous(&pts, &batch, 1, &self.device);
        let q = self.net.quantize(z);
        let codes = q.indices.into_data().try_into_vec_as::<i64>().unwrap_or_default();
        let features = self.net.decode_features(q.grid);
        let [_, f, g, _, _] = features.dims();
        let values: Vec<f32> = features.clone().into_data().iter::<f32>().collect();
        Ok(Latent { codes, features, host_grid: cell_major(&values, f, g), host_res: g })
    }

    /// Occupancy probabilities of `points` (normalised frame) given a latent, on the host
    /// decoder (the same function as the network's tensor decoder, [`Self::decode_network`]).
    pub fn decode(&self, latent: &Latent, points: &[Vec3]) -> Result<Vec<f32>> {
        check_finite_queries(points)?;
        Ok(self.host.decode(&latent.host_grid, latent.host_res, points))
    }

    /// Occupancy probabilities through the network's tensor ops, decoded in chunks (the
    /// reference for [`Self::decode`]; slower).
    pub fn decode_network(&self, latent: &Latent, points: &[Vec3]) -> Result<Vec<f32>> {
        check_finite_queries(points)?;
        let mut out = Vec::with_capacity(points.len());
        for chunk in points.chunks(DECODE_CHUNK) {
            let batch = vec![0usize; chunk.len()];
            let logits = self.net.decode_logits(latent.features.clone(), chunk, &batch);
            let p = sigmoid(logits).into_data().try_into_vec_as::<f32>();
            out.extend(p.map_err(|e| CompletionError::Input(format!("decoder output: {e:?}")))?);
        }
        Ok(out)
    }
}
