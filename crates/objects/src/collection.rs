//! Mesh collections on disk: which meshes a folder holds, their category, id and scale.
//!
//! [`Collection::scan`] understands three layouts, per sub-folder of the root, and mixes them:
//! - **ShapeNetCore** (v1 `synset/model_id/model.obj`, or v2 `synset/model_id/models/
//!   model_normalized.obj`): category = synset folder name, id = model folder name, scale 1.
//! - **URDF objects** (`NNN/NNN.urdf` naming a mesh, as the pybullet random objects): the mesh and
//!   its scale come from the URDF's first link's visual (else collision) mesh; category = the
//!   root folder's name, id = the object folder's name.
//! - **Plain folders** of meshes (`.obj`, `.ply`, `.stl`, `.off`): category = sub-folder name,
//!   id = file stem, scale 1. Meshes directly in the root get the root folder's name.
//!
//! The order is deterministic (sorted by category, then id, then path), so object `i` of a
//! collection is the same on every machine. The YCB test objects (a path containing
//! `ycb_16k_ply`) are refused unless [`ScanOptions::allow_test_set`] is set for evaluation.

use std::path::{Path, PathBuf};

use serde::Serialize;
use shapegrasp_geometry::math::Vec3;

use crate::error::{ObjectsError, Result};

/// The folder name of the YCB test set, which must never be used for training.
pub const TEST_SET_MARKER: &str = "ycb_16k_ply";

/// Mesh file extensions a collection may hold (lower case).
pub const MESH_EXTENSIONS: [&str; 4] = ["obj", "ply", "stl", "off"];

/// One mesh of a collection.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeshEntry {
    /// The mesh file.
    pub path: PathBuf,
    /// Its category (ShapeNet synset, sub-folder name, or the root's name).
    pub category: String,
    /// Its id within the category (model folder, object folder or file stem).
    pub id: String,
    /// Scale to apply to the file's coordinates to get metres (per axis, from a URDF; else 1).
    pub scale: Vec3,
}

/// How to scan.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ScanOptions {
    /// Read the YCB test set anyway (evaluation only; never for training data).
    pub allow_test_set: bool,
}

/// A scanned collection.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Collection {
    /// The root folder.
    pub root: PathBuf,
    /// The meshes, in deterministic order.
    pub entries: Vec<MeshEntry>,
}

/// Whether `path` (as given, or resolved through links) lies in the YCB test set.
pub fn is_test_set(path: &Path) -> bool {
    let given = path.to_string_lossy().contains(TEST_SET_MARKER);
    let resolved = std::fs::canonicalize(path).is_ok_and(|p| p.to_string_lossy().contains(TEST_SET_MARKER));
    given || resolved
}

impl Collection {
    /// Scans `root` for training meshes (the YCB test set is refused).
    pub fn scan(root: &Path) -> Result<Vec<MeshEntry>> {
        Ok(Self::scan_with(root, ScanOptions::default())?.entries)
    }

    /// Scans `root` with options. Fails for a missing folder, the refused test set, a broken
    /// URDF, or a folder without meshes.
    pub fn scan_with(root: &Path, opts: ScanOptions) -> Result<Self> {
        if !opts.allow_test_set && is_test_set(root) {
            return Err(ObjectsError::TestSetRefused { path: root.into() });
        }
        let root_name = folder_name(root);
        let mut entries = Vec::new();
        for path in sorted_entries(root)? {
            if path.is_dir() {
                scan_subfolder(&path, &root_name, opts, &mut entries)?;
            } else if is_mesh_file(&path) {
                entries.push(plain_entry(path, &root_name));
            }
        }
        if entries.is_empty() {
            return Err(ObjectsError::EmptyCollection { path: root.into() });
        }
        entries.sort_by(|a, b| (&a.category, &a.id, &a.path).cmp(&(&b.category, &b.id, &b.path)));
        Ok(Self { root: root.into(), entries })
    }
}

fn scan_subfolder(dir: &Path, root_name: &str, opts: ScanOptions, out: &mut Vec<MeshEntry>) -> Result<()> {
    if !opts.allow_test_set && is_test_set(dir) {
        return Err(ObjectsError::TestSetRefused { path: dir.into() });
    }
    let children = sorted_entries(dir)?;
    let name = folder_name(dir);
    // ShapeNet synset: model folders holding model.obj (v1) or models/model_normalized.obj (v2).
    let mut shapenet = Vec::new();
    for c in children.iter().filter(|c| c.is_dir()) {
        let v1 = c.join("model.obj");
        let v2 = c.join("models").join("model_normalized.obj");
        if let Some(p) = [v1, v2].into_iter().find(|p| p.is_file()) {
            shapenet.push(MeshEntry {
                path: p,
                category: name.clone(),
                id: folder_name(c),
                scale: Vec3::ONE,
            });
        }
    }
    if !shapenet.is_empty() {
        out.extend(shapenet);
        return Ok(());
    }
    // URDF object folder.
    let urdfs: Vec<&PathBuf> = children.iter().filter(|c| has_extension(c, "urdf")).collect();
    if !urdfs.is_empty() {
        for (k, u) in urdfs.iter().enumerate() {
            let (path, scale) = urdf_mesh(u)?;
            let id = if urdfs.len() == 1 { name.clone() } else { format!("{name}_{k}") };
            out.push(MeshEntry { path, category: root_name.to_string(), id, scale });
        }
        return Ok(());
    }
    // Plain category folder.
    out.extend(children.into_iter().filter(|c| is_mesh_file(c)).map(|p| plain_entry(p, &name)));
    Ok(())
}

/// The mesh file and scale a URDF names (first link with a mesh: visual, else collision).
pub fn urdf_mesh(urdf: &Path) -> Result<(PathBuf, Vec3)> {
    let err = |message: String| ObjectsError::Urdf { path: urdf.into(), message };
    let text = std::fs::read_to_string(urdf).map_err(|e| ObjectsError::io(urdf, e))?;
    let robot = urdf_rs::read_from_string(&text).map_err(|e| err(format!("cannot parse: {e}")))?;
    let mesh = robot.links.iter().find_map(|l| {
        let visual = l.visual.iter().map(|v| &v.geometry);
        let collision = l.collision.iter().map(|c| &c.geometry);
        visual.chain(collision).find_map(|g| match g {
            urdf_rs::Geometry::Mesh { filename, scale } => Some((filename.clone(), *scale)),
            _ => None,
        })
    });
    let (filename, scale) = mesh.ok_or_else(|| err("no link has a mesh geometry".into()))?;
    let scale = scale.map(|s| Vec3::new(s[0] as f32, s[1] as f32, s[2] as f32)).unwrap_or(Vec3::ONE);
    if !(scale.is_finite() && scale.cmpgt(Vec3::ZERO).all()) {
        return Err(err(format!("mesh scale {scale:?} must be positive and finite")));
    }
    let rel = filename.strip_prefix("file://").unwrap_or(&filename);
    if rel.starts_with("package://") {
        return Err(err(format!("mesh '{filename}': package:// paths are not supported")));
    }
    let path = urdf.parent().unwrap_or(Path::new(".")).join(rel);
    if !path.is_file() {
        return Err(err(format!("mesh '{}' does not exist", path.display())));
    }
    Ok((path, scale))
}

fn plain_entry(path: PathBuf, category: &str) -> MeshEntry {
    let id = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    MeshEntry { path, category: category.to_string(), id, scale: Vec3::ONE }
}

fn sorted_entries(dir: &Path) -> Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(dir).map_err(|e| ObjectsError::io(dir, e))?;
    let mut out = Vec::new();
    for e in rd {
        let e = e.map_err(|e| ObjectsError::io(dir, e))?;
        let p = e.path();
        // Hidden files and temporary outputs are not part of a collection.
        if p.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.')) {
            continue;
        }
        out.push(p);
    }
    out.sort();
    Ok(out)
}

fn folder_name(p: &Path) -> String {
    let named = p.file_name().map(|s| s.to_string_lossy().into_owned());
    named
        .or_else(|| std::fs::canonicalize(p).ok()?.file_name().map(|s| s.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "meshes".into())
}

fn has_extension(p: &Path, ext: &str) -> bool {
    p.extension().is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case(ext))
}

fn is_mesh_file(p: &Path) -> bool {
    p.is_file() && MESH_EXTENSIONS.iter().any(|e| has_extension(p, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(p: &Path) {
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, b"v 0 0 0\n").unwrap();
    }

    const URDF: &str = r#"<robot name="blob"><link name="l"><visual><geometry>
        <mesh filename="007.obj" scale="0.015 0.015 0.02"/></geometry></visual></link></robot>"#;

    #[test]
    fn scans_shapenet_plain_and_urdf_layouts() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("mixed");
        touch(&root.join("02876657/b1/model.obj"));
        touch(&root.join("02876657/a2/model.obj"));
        touch(&root.join("03797390/m1/models/model_normalized.obj"));
        touch(&root.join("mugs/z.ply"));
        touch(&root.join("mugs/a.STL"));
        std::fs::write(root.join("mugs/readme.txt"), "not a mesh").unwrap();
        touch(&root.join("loose.off"));
        touch(&root.join(".hidden/x.obj"));
        touch(&root.join("007/007.obj"));
        std::fs::write(root.join("007/007.urdf"), URDF).unwrap();
        let c = Collection::scan_with(&root, ScanOptions::default()).unwrap();
        let got: Vec<(String, String)> =
            c.entries.iter().map(|e| (e.category.clone(), e.id.clone())).collect();
        let want = [
            ("02876657", "a2"),
            ("02876657", "b1"),
            ("03797390", "m1"),
            ("mixed", "007"),
            ("mixed", "loose"),
            ("mugs", "a"),
            ("mugs", "z"),
        ]
        .map(|(a, b)| (a.to_string(), b.to_string()));
        assert_eq!(got, want);
        let urdf = &c.entries[3];
        assert_eq!(urdf.path, root.join("007/007.obj"));
        assert_eq!(urdf.scale, Vec3::new(0.015, 0.015, 0.02));
        assert!(c.entries.iter().filter(|e| e.id != "007").all(|e| e.scale == Vec3::ONE));
        assert_eq!(c.entries[2].path, root.join("03797390/m1/models/model_normalized.obj"));
        // Same result twice (deterministic order).
        assert_eq!(Collection::scan(&root).unwrap(), c.entries);
    }

    #[test]
    fn refuses_test_set_and_reports_bad_folders() {
        let tmp = tempfile::tempdir().unwrap();
        let ycb = tmp.path().join("assets/ycb_16k_ply");
        touch(&ycb.join("002_master_chef_can.ply"));
        let e = Collection::scan(&ycb).unwrap_err();
        assert!(matches!(e, ObjectsError::TestSetRefused { .. }));
        assert!(e.to_string().contains("evaluation only"), "{e}");
        // A link to it is refused too.
        #[cfg(unix)]
        {
            let link = tmp.path().join("innocent");
            std::os::unix::fs::symlink(&ycb, &link).unwrap();
            assert!(matches!(Collection::scan(&link), Err(ObjectsError::TestSetRefused { .. })));
        }
        // A parent folder holding it as a category is refused as well.
        assert!(matches!(
            Collection::scan(&tmp.path().join("assets")),
            Err(ObjectsError::TestSetRefused { .. })
        ));
        let ok = Collection::scan_with(&ycb, ScanOptions { allow_test_set: true }).unwrap();
        assert_eq!(ok.entries.len(), 1);
        assert_eq!(ok.entries[0].category, "ycb_16k_ply");
        // Empty, missing, broken URDF.
        let empty = tmp.path().join("empty");
        std::fs::create_dir(&empty).unwrap();
        assert!(matches!(Collection::scan(&empty), Err(ObjectsError::EmptyCollection { .. })));
        let missing = Collection::scan(&tmp.path().join("nope")).unwrap_err();
        assert!(missing.to_string().contains("nope"), "{missing}");
        let bad = tmp.path().join("bad/000");
        std::fs::create_dir_all(&bad).unwrap();
        std::fs::write(bad.join("000.urdf"), "<robot name=\"x\"><link name=\"l\"/></robot>").unwrap();
        let e = Collection::scan(&tmp.path().join("bad")).unwrap_err();
        assert!(matches!(e, ObjectsError::Urdf { .. }) && e.to_string().contains("000.urdf"), "{e}");
        std::fs::write(bad.join("000.urdf"), "<robot").unwrap();
        assert!(matches!(Collection::scan(&tmp.path().join("bad")), Err(ObjectsError::Urdf { .. })));
    }

    #[test]
    fn pybullet_random_objects_when_present() {
        // CI has shared/ beside the clone; SHAPEGRASP_SHARED points elsewhere (a worktree).
        let shared = std::env::var_os("SHAPEGRASP_SHARED")
            .map(PathBuf::from)
            .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
        let dir = shared.join("assets/pybullet_random_objects");
        if !dir.is_dir() {
            eprintln!("skipping: {} not present (CI has ../shared beside the clone)", dir.display());
            return;
        }
        let c = Collection::scan(&dir).unwrap();
        assert_eq!(c.len(), 1000);
        assert!(c.iter().all(|e| e.scale == Vec3::splat(0.015) && e.category == "pybullet_random_objects"));
        assert_eq!(c[0].id, "000");
        assert!(c[999].path.ends_with("999/999.obj"));
    }
}
