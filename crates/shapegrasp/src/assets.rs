//! Where models and hands come from, so that the pipeline works from any directory.
//!
//! A model or hand is looked for, in order:
//! 1. the path given (`--completion`, `--model`, `--hand`), when it exists;
//! 2. when no path was given, or the path does not exist and is a bare name (`grasp-cpu`) or a
//!    shipped relative path (`models/grasp-cpu`, `hands/dlr_hand2`): `$SHAPEGRASP_HOME/models/NAME`
//!    or `$SHAPEGRASP_HOME/hands/NAME` (a copy of the repository's data folders, or the
//!    repository itself);
//! 3. with the `bundled` feature, the shipped weights and the default hand compiled into the
//!    library (see [`BUNDLED_MODELS`]).
//!
//! A model found nowhere is an [`Error::NotFound`] that lists every place tried. An explicit path
//! that is not a name is not replaced by another model: asking for `runs/x` and silently getting
//! the shipped model would make every figure a lie.

use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};

use shapegrasp_completion::store::sha256_hex;
use shapegrasp_completion::{CompletionModel, Device};
use shapegrasp_grasp_net::GraspPredictor;
use shapegrasp_hand::Hand;

use crate::error::{Context, Error, Result};

/// The environment variable naming a data folder with `models/` and `hands/`.
pub const HOME_VAR: &str = "SHAPEGRASP_HOME";
/// The shipped completion model's name (`models/completion-cpu`).
pub const DEFAULT_COMPLETION: &str = "completion-cpu";
/// The shipped grasp model's name (`models/grasp-cpu`).
pub const DEFAULT_GRASP: &str = "grasp-cpu";
/// The default hand's name (`hands/dlr_hand2`).
pub const DEFAULT_HAND: &str = "dlr_hand2";

/// The names of the models and hands compiled into this build (empty without `bundled`).
pub const BUNDLED_MODELS: &[&str] =
    if cfg!(feature = "bundled") { &[DEFAULT_COMPLETION, DEFAULT_GRASP, DEFAULT_HAND] } else { &[] };

/// What kind of thing is looked up (its folder under the home, and its name in messages).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Completion,
    Grasp,
    Hand,
}

impl Kind {
    fn folder(self) -> &'static str {
        if self == Kind::Hand { "hands" } else { "models" }
    }
    fn what(self) -> &'static str {
        match self {
            Kind::Completion => "completion model",
            Kind::Grasp => "grasp model",
            Kind::Hand => "hand",
        }
    }
    fn default_name(self) -> &'static str {
        match self {
            Kind::Completion => DEFAULT_COMPLETION,
            Kind::Grasp => DEFAULT_GRASP,
            Kind::Hand => DEFAULT_HAND,
        }
    }
}

/// Where a model was found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Found {
    /// A folder (or, for hands, a sidecar or URDF file) on disk.
    Path(PathBuf),
    /// Compiled into the library under this name.
    Bundled(&'static str),
}

impl std::fmt::Display for Found {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Found::Path(p) => write!(f, "{}", p.display()),
            Found::Bundled(n) => write!(f, "{n} (built in)"),
        }
    }
}

/// The name a path stands for when it does not exist: the path itself when it is one plain
/// component, or its last one when it is `<folder>/NAME` (the shipped layout, as the old
/// defaults `models/grasp-cpu` and `hands/dlr_hand2` were written).
fn name_of(path: &Path, folder: &str) -> Option<String> {
    let parts: Vec<Component> = path.components().collect();
    let plain = |c: &Component| matches!(c, Component::Normal(_));
    let name = match parts.as_slice() {
        [n] if plain(n) => n,
        [d, n] if plain(d) && plain(n) && d.as_os_str() == folder => n,
        _ => return None,
    };
    Some(name.as_os_str().to_string_lossy().into_owned())
}

/// Finds a model or hand (see the module documentation for the order).
fn locate(kind: Kind, given: Option<&Path>, home: Option<&Path>) -> Result<Found> {
    let mut looked = Vec::new();
    let name = match given {
        Some(p) if p.exists() => return Ok(Found::Path(p.to_path_buf())),
        Some(p) => {
            looked.push(p.display().to_string());
            match name_of(p, kind.folder()) {
                Some(n) => n,
                None => return Err(not_found(kind, p.display(), looked)),
            }
        }
        None => kind.default_name().to_string(),
    };
    match home {
        Some(h) => {
            let p = h.join(kind.folder()).join(&name);
            if p.exists() {
                return Ok(Found::Path(p));
            }
            looked.push(format!("{} (${HOME_VAR})", p.display()));
        }
        None => looked.push(format!("${HOME_VAR} (not set)")),
    }
    if let Some(b) = BUNDLED_MODELS.iter().find(|b| **b == name) {
        return Ok(Found::Bundled(b));
    }
    looked.push(if BUNDLED_MODELS.is_empty() {
        "the built-in models (this build has none)".to_string()
    } else {
        format!("the built-in models ({})", BUNDLED_MODELS.join(", "))
    });
    Err(not_found(kind, format_args!("\"{name}\""), looked))
}

fn not_found(kind: Kind, name: impl std::fmt::Display, looked: Vec<String>) -> Error {
    Error::NotFound { what: format!("{} {name}", kind.what()), looked }
}

fn home() -> Option<PathBuf> {
    std::env::var_os(HOME_VAR).filter(|v| !v.is_empty()).map(PathBuf::from)
}

/// Where the completion model `given` (or the default one) is.
pub fn locate_completion(given: Option<&Path>) -> Result<Found> {
    locate(Kind::Completion, given, home().as_deref())
}

/// Where the grasp model `given` (or the default one) is.
pub fn locate_grasp(given: Option<&Path>) -> Result<Found> {
    locate(Kind::Grasp, given, home().as_deref())
}

/// Where the hand `given` (or the default one) is.
pub fn locate_hand(given: Option<&Path>) -> Result<Found> {
    locate(Kind::Hand, given, home().as_deref())
}

/// Loads a completion model (see the module documentation for where it is looked for).
pub fn load_completion(given: Option<&Path>) -> Result<CompletionModel> {
    load_completion_as(given, "completion model")
}

/// As [`load_completion`], errors saying "loading `label` ..." (`complete` calls its only model
/// just "model").
pub fn load_completion_as(given: Option<&Path>, label: &str) -> Result<CompletionModel> {
    let found = locate_completion(given)?;
    let model = match &found {
        Found::Path(p) => CompletionModel::load(p),
        Found::Bundled(_) => bundled::completion(),
    };
    model.with_context(|| format!("loading {label} {found}"))
}

/// Loads a hand (see the module documentation for where it is looked for).
pub fn load_hand(given: Option<&Path>) -> Result<Hand> {
    let found = locate_hand(given)?;
    let hand = match &found {
        Found::Path(p) => Hand::load(p),
        Found::Bundled(_) => bundled::hand(),
    };
    hand.with_context(|| format!("loading hand {found}"))
}

/// Loads a grasp model and checks that it was trained for `hand`.
pub fn load_grasp(given: Option<&Path>, hand: &Hand) -> Result<GraspPredictor> {
    let found = locate_grasp(given)?;
    let model = match &found {
        Found::Path(p) => GraspPredictor::load(p),
        Found::Bundled(_) => bundled::grasp(),
    }
    .with_context(|| format!("loading grasp model {found}"))?;
    // The model's joints must be the hand's, by name: a joint the hand lacks would keep its
    // pre-grasp value silently.
    let joints: Vec<&str> = hand.dofs.iter().map(|d| d.name.as_str()).collect();
    let meta = match &found {
        Found::Path(p) => p.join(shapegrasp_grasp_net::data::META_FILE),
        Found::Bundled(n) => {
            Path::new("<built-in>/models").join(n).join(shapegrasp_grasp_net::data::META_FILE)
        }
    };
    model.meta().check_hand(&hand.name, &joints, &meta)?;
    Ok(model)
}

/// A model's files with their sha256, as found where the model is loaded from (what a service
/// reports so that a client can tell which weights answered).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct ModelFiles {
    /// `completion` or `grasp`.
    pub kind: &'static str,
    /// The model's name: its folder's name, or the built-in name.
    pub name: String,
    /// Where it was found (a path, or `NAME (built in)`).
    pub source: String,
    /// File name -> sha256 (lower-case hex) of the bytes there now, weights and configuration.
    pub sha256: BTreeMap<String, String>,
}

/// The files of the completion and grasp models that `models` names (or the defaults), with the
/// sha256 of their contents, computed (not copied from meta.json, which records the weights
/// only and could be stale).
pub fn model_files(completion: Option<&Path>, grasp: Option<&Path>) -> Result<Vec<ModelFiles>> {
    Ok(vec![
        files_of(Kind::Completion, completion, &["config.json", "model.bpk"])?,
        files_of(Kind::Grasp, grasp, &["config.json", "meta.json", "stage1.bpk", "stage2.bpk"])?,
    ])
}

/// The sha256 of the weights (`model.bpk`) of the completion model `given` (or the default
/// one), computed from the bytes where it is loaded from: what a job's manifest records of the
/// model it used.
pub fn completion_weights_sha256(given: Option<&Path>) -> Result<String> {
    let files = files_of(Kind::Completion, given, &["model.bpk"])?;
    match files.sha256.get("model.bpk") {
        Some(sha) => Ok(sha.clone()),
        None => Err(Error::invalid(format!("completion model {}: no model.bpk", files.source))),
    }
}

fn files_of(kind: Kind, given: Option<&Path>, files: &[&str]) -> Result<ModelFiles> {
    let found = locate(kind, given, home().as_deref())?;
    let mut sha256 = BTreeMap::new();
    let name = match &found {
        Found::Path(p) => {
            for f in files {
                let bytes = std::fs::read(p.join(f))
                    .map_err(|e| shapegrasp_geometry::GeometryError::io(p.join(f), e))?;
                sha256.insert(f.to_string(), sha256_hex(&bytes));
            }
            p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| p.display().to_string())
        }
        Found::Bundled(n) => {
            for (f, bytes) in bundled::files(n) {
                sha256.insert(f.to_string(), sha256_hex(bytes));
            }
            n.to_string()
        }
    };
    let kind = if kind == Kind::Completion { "completion" } else { "grasp" };
    Ok(ModelFiles { kind, name, source: found.to_string(), sha256 })
}

/// The shipped files, compiled in. They are embedded rather than looked up next to the
/// executable because `cargo install` copies the executable alone: the installed binary must
/// run `demo`, `complete`, `grasp` and `plan` from any directory with nothing else on disk.
/// `include_bytes!` makes cargo rebuild when the files change, so the built-in copy is always
/// the repository's.
#[cfg(feature = "bundled")]
mod bundled {
    use std::path::Path;

    use shapegrasp_grasp_net::ModelBytes;

    use super::*;

    macro_rules! shipped {
        ($path:literal) => {
            include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../", $path))
        };
    }

    /// What errors call the built-in files (they have no path on disk).
    const ROOT: &str = "<built-in>";

    pub fn completion() -> Result<CompletionModel, shapegrasp_completion::CompletionError> {
        let dir = Path::new(ROOT).join("models").join(DEFAULT_COMPLETION);
        let config = shipped!("models/completion-cpu/config.json");
        let weights = shipped!("models/completion-cpu/model.bpk");
        CompletionModel::from_bytes(&dir, config, weights.to_vec(), &Device::flex())
    }

    pub fn grasp() -> Result<GraspPredictor, shapegrasp_grasp_net::GraspNetError> {
        let dir = Path::new(ROOT).join("models").join(DEFAULT_GRASP);
        let files = ModelBytes {
            config: shipped!("models/grasp-cpu/config.json"),
            meta: shipped!("models/grasp-cpu/meta.json"),
            stage1: shipped!("models/grasp-cpu/stage1.bpk"),
            stage2: shipped!("models/grasp-cpu/stage2.bpk"),
        };
        GraspPredictor::from_bytes(&dir, files)
    }

    /// The built-in files of the model `name`, by file name.
    pub fn files(name: &str) -> Vec<(&'static str, &'static [u8])> {
        match name {
            DEFAULT_COMPLETION => vec![
                ("config.json", shipped!("models/completion-cpu/config.json")),
                ("model.bpk", shipped!("models/completion-cpu/model.bpk")),
            ],
            DEFAULT_GRASP => vec![
                ("config.json", shipped!("models/grasp-cpu/config.json")),
                ("meta.json", shipped!("models/grasp-cpu/meta.json")),
                ("stage1.bpk", shipped!("models/grasp-cpu/stage1.bpk")),
                ("stage2.bpk", shipped!("models/grasp-cpu/stage2.bpk")),
            ],
            _ => Vec::new(),
        }
    }

    pub fn hand() -> Result<Hand, shapegrasp_hand::HandError> {
        // The DLR hand's collision shapes are primitives: the URDF references no mesh file.
        let dir = Path::new(ROOT).join("hands").join(DEFAULT_HAND);
        let urdf = std::str::from_utf8(shipped!("hands/dlr_hand2/dlr_hand2.urdf")).unwrap_or_default();
        let sidecar = std::str::from_utf8(shipped!("hands/dlr_hand2/hand.json")).unwrap_or_default();
        Hand::from_strings(urdf, &dir.join("dlr_hand2.urdf"), Some((sidecar, &dir.join("hand.json"))), &dir)
    }
}

/// Without `bundled`, [`locate`] never returns [`Found::Bundled`].
#[cfg(not(feature = "bundled"))]
mod bundled {
    use super::*;

    pub fn files(_name: &str) -> Vec<(&'static str, &'static [u8])> {
        Vec::new()
    }
    fn none<T>() -> Result<T> {
        Err(Error::invalid("this build has no built-in models"))
    }
    pub fn completion() -> Result<CompletionModel> {
        none()
    }
    pub fn grasp() -> Result<GraspPredictor> {
        none()
    }
    pub fn hand() -> Result<Hand> {
        none()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_stand_for_missing_shipped_paths_only() {
        assert_eq!(name_of(Path::new("grasp-cpu"), "models").as_deref(), Some("grasp-cpu"));
        assert_eq!(name_of(Path::new("models/grasp-cpu"), "models").as_deref(), Some("grasp-cpu"));
        assert_eq!(name_of(Path::new("hands/dlr_hand2"), "hands").as_deref(), Some("dlr_hand2"));
        assert_eq!(name_of(Path::new("runs/grasp-cpu"), "models"), None);
        assert_eq!(name_of(Path::new("/abs/grasp-cpu"), "models"), None);
        assert_eq!(name_of(Path::new("../grasp-cpu"), "models"), None);
    }

    #[test]
    fn a_missing_model_lists_every_place_tried() {
        let home = tempfile::tempdir().unwrap();
        let e = locate(Kind::Grasp, Some(Path::new("models/nothing")), Some(home.path())).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("grasp model \"nothing\" not found; looked in: models/nothing, "), "{msg}");
        assert!(msg.contains(&home.path().join("models/nothing").display().to_string()), "{msg}");
        assert!(msg.contains("built-in models"), "{msg}");
        // An explicit path that is not a name is tried alone.
        let e = locate(Kind::Grasp, Some(Path::new("/no/such/run")), Some(home.path())).unwrap_err();
        assert_eq!(e.to_string(), "grasp model /no/such/run not found; looked in: /no/such/run");
    }

    #[test]
    fn the_home_comes_before_the_built_in_models() {
        let home = tempfile::tempdir().unwrap();
        let dir = home.path().join("models").join(DEFAULT_GRASP);
        std::fs::create_dir_all(&dir).unwrap();
        assert_eq!(locate(Kind::Grasp, None, Some(home.path())).unwrap(), Found::Path(dir.clone()));
        assert_eq!(
            locate(Kind::Grasp, Some(Path::new("models/grasp-cpu")), Some(home.path())).unwrap(),
            Found::Path(dir)
        );
        let empty = tempfile::tempdir().unwrap();
        let found = locate(Kind::Hand, None, Some(empty.path()));
        if cfg!(feature = "bundled") {
            assert_eq!(found.unwrap(), Found::Bundled(DEFAULT_HAND));
        } else {
            assert!(found.is_err());
        }
    }

    /// The checksums reported for the built-in weights are the ones meta.json records for the
    /// repository's files.
    #[cfg(feature = "bundled")]
    #[test]
    fn built_in_checksums_match_the_recorded_ones() {
        let files = model_files(None, None).unwrap();
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
        for m in &files {
            let meta: serde_json::Value =
                serde_json::from_slice(&std::fs::read(root.join(&m.name).join("meta.json")).unwrap())
                    .unwrap();
            let recorded = meta["sha256"].as_object().unwrap();
            assert!(!recorded.is_empty());
            for (f, sha) in recorded {
                assert_eq!(m.sha256.get(f).map(String::as_str), sha.as_str(), "{} {f}", m.name);
            }
        }
        assert_eq!(files.iter().map(|m| m.kind).collect::<Vec<_>>(), ["completion", "grasp"]);
    }

    /// The built-in files are the repository's: the same hand as loading hands/dlr_hand2.
    #[cfg(feature = "bundled")]
    #[test]
    fn the_built_in_hand_is_the_shipped_one() {
        let disk = Hand::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hands/dlr_hand2")).unwrap();
        let built_in = bundled::hand().unwrap();
        assert_eq!(built_in.name, disk.name);
        assert_eq!(built_in.pregrasp, disk.pregrasp);
        assert_eq!(built_in.dof(), disk.dof());
        assert_eq!(built_in.joint_map(&built_in.pregrasp), disk.joint_map(&disk.pregrasp));
    }
}
