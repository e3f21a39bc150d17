//! Reading and writing weights, optimiser states and JSON files (all writes atomic).

use std::path::Path;

use burn::prelude::*;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use shapegrasp_geometry::io::atomic_write;

use crate::error::{CompletionError, Result};

/// Writes `bytes` to `path` atomically.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    atomic_write(path, |w| w.write_all(bytes))?;
    Ok(())
}

/// Writes `value` as pretty JSON to `path` atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| CompletionError::corrupt(path, e))?;
    write_bytes(path, text.as_bytes())
}

/// Reads a file, reporting a missing file as [`CompletionError::Missing`] with `what`.
pub fn read_required(path: &Path, what: &str) -> Result<Vec<u8>> {
    match std::fs::read(path) {
        Ok(b) => Ok(b),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(CompletionError::Missing { path: path.to_path_buf(), what: what.into() })
        }
        Err(e) => Err(CompletionError::io(path, e)),
    }
}

/// Reads a JSON file.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let bytes = read_required(path, what)?;
    parse_json(&bytes, path)
}

/// Parses JSON read from `path` (or embedded under that name); errors name `path`.
pub fn parse_json<T: serde::de::DeserializeOwned>(bytes: &[u8], path: &Path) -> Result<T> {
    serde_json::from_slice(bytes).map_err(|e| CompletionError::corrupt(path, e))
}

/// Saves the parameters of `module` (burnpack format) to `path` atomically.
pub fn save_module<M: Module>(module: &M, path: &Path) -> Result<()> {
    let bytes = module.clone().into_record().into_bytes().map_err(|e| CompletionError::corrupt(path, e))?;
    write_bytes(path, &bytes)
}

/// Loads parameters saved by [`save_module`] into `module` (which must have the same structure).
pub fn load_module<M: Module>(module: M, path: &Path) -> Result<M> {
    load_module_bytes(module, read_required(path, "model weights")?, path)
}

/// Loads parameters saved by [`save_module`] from memory (e.g. weights embedded in a binary);
/// errors name `path`.
pub fn load_module_bytes<M: Module>(module: M, bytes: Vec<u8>, path: &Path) -> Result<M> {
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes))
        .map_err(|e| CompletionError::corrupt(path, format!("not a burnpack weight file: {e}")))?;
    module
        .try_load_record(record)
        .map_err(|e| CompletionError::corrupt(path, format!("weights do not fit the configuration: {e}")))
}
