//! Reading and writing weights, optimiser states and JSON files (all writes atomic).
//!
//! Weights you can trust: every weight file is recorded by its sha256 in a JSON file beside it
//! (a model's `meta.json`, a checkpoint's `state.json`, under the key
//! [`SHA256_KEY`], a map from file name to lower-case hex), written whenever the weights are,
//! and checked by [`load_module_verified`] before the bytes are parsed. Every loaded float
//! parameter is also checked to be finite ([`check_finite`]): four bytes `ff ff ff 7f` (a NaN)
//! written into a weight file used to give a constant output and exit 0.

use std::collections::BTreeMap;
use std::path::Path;

use burn::module::{ModuleVisitor, Param};
use burn::prelude::*;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use sha2::{Digest, Sha256};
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

/// Saves the parameters of `module` (burnpack format) to `path` atomically; returns the sha256
/// (lower-case hex) of the bytes written, for the JSON record beside it ([`write_json_with_sha256`],
/// [`record_sha256`]).
pub fn save_module<M: Module>(module: &M, path: &Path) -> Result<String> {
    let bytes = module.clone().into_record().into_bytes().map_err(|e| CompletionError::corrupt(path, e))?;
    write_bytes(path, &bytes)?;
    Ok(sha256_hex(&bytes))
}

/// Loads parameters saved by [`save_module`] into `module` (which must have the same structure),
/// checking that every float parameter is finite. No checksum: see [`load_module_verified`].
pub fn load_module<M: Module>(module: M, path: &Path) -> Result<M> {
    let bytes = read_required(path, "model weights")?;
    load_module_bytes(module, bytes, path)
}

/// [`load_module`] after checking the file's sha256 against the one recorded in `record` (a
/// JSON file with a [`SHA256_KEY`] map, keyed by the weight file's name). A mismatch is a
/// [`CompletionError::Corrupt`] naming the weight file and the record; a record without an
/// entry for the file (directories written before checksums) loads with a warning.
pub fn load_module_verified<M: Module>(module: M, path: &Path, record: &Path) -> Result<M> {
    let bytes = read_required(path, "model weights")?;
    verify_sha256(&bytes, path, record)?;
    load_module_bytes(module, bytes, path)
}

/// Checks the contents `bytes` of the file `path` against the sha256 recorded for its name in
/// the JSON file `record` (see [`load_module_verified`]; no entry: a warning).
pub fn verify_sha256(bytes: &[u8], path: &Path, record: &Path) -> Result<()> {
    match recorded_sha256(record)?.get(&file_name(path)) {
        Some(expected) => {
            let actual = sha256_hex(bytes);
            if &actual != expected {
                return Err(CompletionError::corrupt(
                    path,
                    format!(
                        "sha256 {actual} differs from {expected} recorded in {}: the file is corrupt or was replaced",
                        record.display()
                    ),
                ));
            }
        }
        None => tracing::warn!(
            "{}: no sha256 recorded in {}; not verified (weights are still checked to be finite)",
            path.display(),
            record.display()
        ),
    }
    Ok(())
}

/// Loads parameters saved by [`save_module`] from memory (e.g. weights embedded in a binary),
/// checking that every float parameter is finite; errors name `path`.
pub fn load_module_bytes<M: Module>(module: M, bytes: Vec<u8>, path: &Path) -> Result<M> {
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes))
        .map_err(|e| CompletionError::corrupt(path, format!("not a burnpack weight file: {e}")))?;
    let module = module
        .try_load_record(record)
        .map_err(|e| CompletionError::corrupt(path, format!("weights do not fit the configuration: {e}")))?;
    check_finite(&module, path)?;
    Ok(module)
}

/// The key of the weight checksums in a JSON record.
pub const SHA256_KEY: &str = "sha256";

/// The sha256 of `bytes` as lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// The sha256 of a file's contents as lower-case hex.
pub fn file_sha256(path: &Path) -> Result<String> {
    Ok(sha256_hex(&read_required(path, "weight file")?))
}

fn file_name(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

#[derive(serde::Deserialize)]
struct Sha256Record {
    #[serde(default)]
    sha256: BTreeMap<String, String>,
}

#[derive(serde::Serialize)]
struct WithSha256<'a, T> {
    #[serde(flatten)]
    value: &'a T,
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    sha256: &'a BTreeMap<String, String>,
}

/// The weight checksums recorded in the JSON file `record` (empty when it has none, or when
/// the file does not exist: directories written before checksums).
pub fn recorded_sha256(record: &Path) -> Result<BTreeMap<String, String>> {
    if !record.exists() {
        return Ok(BTreeMap::new());
    }
    let r: Sha256Record = read_json(record, "weight checksum record")?;
    Ok(r.sha256)
}

/// Sets the checksum of `weights` to `sha256` in a record file that holds nothing else
/// (`{"sha256": {...}}`, e.g. a completion model's `meta.json`), creating it if needed.
pub fn record_sha256_only(record: &Path, weights: &Path, sha256: &str) -> Result<()> {
    let mut map = recorded_sha256(record)?;
    map.insert(file_name(weights), sha256.to_string());
    write_json(record, &serde_json::json!({ SHA256_KEY: map }))
}

/// Writes `value` as pretty JSON to `path` (atomically) with the checksums `sha256` (weight file
/// name -> hex) under [`SHA256_KEY`], after the value's own fields.
pub fn write_json_with_sha256<T: serde::Serialize>(
    path: &Path,
    value: &T,
    sha256: &BTreeMap<String, String>,
) -> Result<()> {
    write_json(path, &WithSha256 { value, sha256 })
}

/// Sets the checksum of the weight file `weights` (by its name) to `sha256` in the JSON record
/// `record`, which holds a `T` (read and written back with its other checksums kept).
pub fn record_sha256<T>(record: &Path, what: &str, weights: &Path, sha256: &str) -> Result<()>
where
    T: serde::Serialize + serde::de::DeserializeOwned,
{
    let value: T = read_json(record, what)?;
    let mut map = recorded_sha256(record)?;
    map.insert(file_name(weights), sha256.to_string());
    write_json_with_sha256(record, &value, &map)
}

/// The checksum state of one weight file of a model directory ([`check_weights`]).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct WeightCheck {
    /// The weight file's name.
    pub file: String,
    /// Its sha256 now (lower-case hex).
    pub sha256: String,
    /// The sha256 recorded in the record file, if any.
    pub recorded: Option<String>,
}

impl WeightCheck {
    /// Whether a checksum is recorded and the file matches it.
    pub fn verified(&self) -> bool {
        self.recorded.as_deref() == Some(self.sha256.as_str())
    }
}

/// The sha256 of every weight file (`*.bpk`) of the model directory `dir`, in name order, with
/// the checksum recorded for it in `dir/meta.json` (the record of both model kinds).
pub fn check_weights(dir: &Path) -> Result<Vec<WeightCheck>> {
    let recorded = recorded_sha256(&dir.join("meta.json"))?;
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .map_err(|e| CompletionError::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "bpk"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|p| {
            let file = file_name(p);
            Ok(WeightCheck { sha256: file_sha256(p)?, recorded: recorded.get(&file).cloned(), file })
        })
        .collect()
}

/// Checks that every float parameter of `module` is finite; the error names `path` and the
/// first parameter holding a NaN or infinity.
pub fn check_finite<M: Module>(module: &M, path: &Path) -> Result<()> {
    let mut v = FiniteCheck { path: Vec::new(), bad: None };
    module.visit(&mut v);
    match v.bad {
        None => Ok(()),
        Some((name, count, total)) => Err(CompletionError::corrupt(
            path,
            format!(
                "parameter `{name}` holds {count} non-finite values (NaN or infinity) of {total}: the weights are corrupt"
            ),
        )),
    }
}

struct FiniteCheck {
    path: Vec<String>,
    bad: Option<(String, usize, usize)>,
}

impl ModuleVisitor for FiniteCheck {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if self.bad.is_some() {
            return;
        }
        let data = param.val().into_data();
        let (mut count, mut total) = (0usize, 0usize);
        for x in data.iter::<f32>() {
            total += 1;
            count += !x.is_finite() as usize;
        }
        if count > 0 {
            self.bad = Some((self.path.join("."), count, total));
        }
    }
}
