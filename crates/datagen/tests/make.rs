//! End-to-end tests of dataset generation with small settings.

use std::collections::BTreeSet;
use std::path::Path;

use shapegrasp_datagen::{
    Config, Manifest, Outcome, PARTIAL_DIR, Source, is_complete, make_object, procedural_jobs, read_meta,
    read_split, read_view_info, run, shard, split, view_dir,
};
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::io::npy::{NpyData, npz_names, read_npz_array};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::{Occupancy, primitives};
use shapegrasp_objects::Category;
use shapegrasp_objects::collection::MeshEntry;
use shapegrasp_sensor::{Camera, DepthImage};

fn tiny(seed: u64) -> Config {
    let mut c = Config::small(seed);
    c.views = 2;
    c
}

fn no_progress(_: &shapegrasp_datagen::Job, _: &Outcome) {}

#[test]
fn shards_are_disjoint_and_cover_everything() {
    let jobs = procedural_jobs(37, 5, &[]);
    let mut seen = BTreeSet::new();
    for s in 0..4 {
        let part = shard(&jobs, s, 4).unwrap();
        assert!(part.iter().all(|j| j.index % 4 == s));
        for j in part {
            assert!(seen.insert(j.id.clone()), "{} in two shards", j.id);
        }
    }
    assert_eq!(seen.len(), 37);
    assert!(shard(&jobs, 4, 4).is_err() && shard(&jobs, 0, 0).is_err());
}

#[test]
fn split_is_deterministic_90_10_per_category() {
    let jobs = procedural_jobs(13 * 20, 9, &Category::V1);
    let s = split(&jobs, 3);
    assert_eq!(s, split(&jobs, 3));
    assert_ne!(s, split(&jobs, 4));
    assert_eq!(s.val.len(), 13 * 2);
    assert_eq!(s.train.len() + s.val.len(), jobs.len());
    // Two validation objects per category.
    for c in Category::V1 {
        let n = s.val.iter().filter(|id| id.starts_with(&format!("{}_", c.name()))).count();
        assert_eq!(n, 2, "{}", c.name());
    }
    // Every shard computes it from the full list: the shard's own list would give another split.
    let part = shard(&jobs, 0, 2).unwrap();
    assert_ne!(split(&part, 3), s);
}

/// The library's families after 2026-12-24 take turns after the 13 of before; a dataset of those
/// 13 (every dataset made before) keeps its manifest, and one with other families records them,
/// so that a resume with the wrong `--families` is refused by name.
#[test]
fn procedural_families_take_turns_and_other_than_v1_are_in_the_manifest() {
    let all = procedural_jobs(40, 2, &[]);
    assert_eq!(all[13].id, "vessel_000013");
    assert_eq!(all[16].id, "lid_000016");
    assert_eq!(all[17].id, "box_000017");
    let v1 = procedural_jobs(40, 2, &Category::V1);
    assert_eq!(v1[13].id, "box_000013");
    // The first 13 objects are the same whichever list: same family, same seed.
    assert_eq!(all[..13], v1[..13]);
    let cfg = Config::small(2);
    let m_v1 = Manifest::new(&v1, &cfg);
    assert!(!m_v1.options.contains_key("families"), "{:?}", m_v1.options.keys());
    assert_eq!(Manifest::new(&all[..13], &cfg).options, Manifest::new(&v1[..13], &cfg).options);
    let m_all = Manifest::new(&all, &cfg);
    let fam = m_all.options["families"].as_str().unwrap();
    assert!(fam.starts_with("box,can,") && fam.ends_with(",vessel,fruit,slab,lid"), "{fam}");
    let new = procedural_jobs(8, 2, &[Category::Fruit, Category::Lid]);
    assert_eq!(Manifest::new(&new, &cfg).options["families"], "fruit,lid");
    // A v1 dataset resumed with every family is refused, naming the option.
    let tmp = tempfile::tempdir().unwrap();
    m_v1.check_or_write(tmp.path()).unwrap();
    let e = m_all.check_or_write(tmp.path()).unwrap_err().to_string();
    assert!(e.contains("`families`") && e.contains("(absent)"), "{e}");
}

/// A box as a collection file entry (category "boxes").
fn box_job(dir: &Path, index: usize, closed: bool) -> shapegrasp_datagen::Job {
    let mut mesh = primitives::cuboid(Vec3::new(0.08, 0.05, 0.12));
    if !closed {
        mesh.faces.pop();
    }
    let path = dir.join(format!("box{index}.ply"));
    shapegrasp_geometry::io::save_mesh(&path, &mesh).unwrap();
    let entry = MeshEntry { path, category: "boxes".into(), id: format!("b{index}"), scale: Vec3::ONE };
    shapegrasp_datagen::Job {
        index,
        id: format!("boxes_b{index}"),
        category: "boxes".into(),
        source: Source::File(entry),
    }
}

#[test]
fn one_object_end_to_end_files_parse_and_labels_agree() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("data");
    let mut cfg = tiny(1);
    cfg.scale_aug = true;
    let job = box_job(tmp.path(), 0, true);
    let s = run(std::slice::from_ref(&job), std::slice::from_ref(&job), &out, &cfg, &no_progress).unwrap();
    assert_eq!((s.done, s.views, s.failures.len()), (1, 2, 0));
    let obj = out.join(&job.id);
    let meta = read_meta(&obj).unwrap();
    assert_eq!(meta.category, "boxes");
    assert!((meta.size_m[2] - 0.12).abs() < 1e-5 && (meta.normalization.scale - 1.0 / 0.12).abs() < 1e-3);
    assert!((meta.volume_m3 - 0.08 * 0.05 * 0.12).abs() < 1e-8);

    // Queries: the normalised box is 2/3 x 5/12 x 1; labels agree with the analytic box and with
    // the mesh.
    let mesh = load_mesh(&obj.join("mesh.ply")).unwrap();
    let occ = Occupancy::new(&mesh).unwrap();
    let q = obj.join("queries.npz");
    let names = npz_names(&q).unwrap();
    assert!(names.iter().any(|n| n.starts_with("uniform_points")), "{names:?}");
    let pts = read_npz_array(&q, "uniform_points").unwrap().to_points("u").unwrap();
    let NpyData::U8(labels) = read_npz_array(&q, "uniform_occupancies").unwrap().data else { panic!() };
    assert_eq!(pts.len(), cfg.queries.n_uniform);
    let half = Vec3::new(0.08, 0.05, 0.12) / 0.12 / 2.0;
    let mut inside = 0;
    for (p, &l) in pts.iter().zip(&labels) {
        let analytic = p.abs().cmplt(half).all();
        let margin = (half - p.abs()).abs().min_element();
        if margin > 1e-3 {
            assert_eq!(analytic, l == 1, "{p}");
        }
        assert_eq!(occ.contains_point(*p), l == 1);
        inside += l as usize;
    }
    // Inside fraction ~ volume of the box / volume of the padded cube (1.1^3).
    let expect = (2.0 / 3.0) * (5.0 / 12.0) / 1.1f64.powi(3) * pts.len() as f64;
    assert!((inside as f64 - expect).abs() < 0.2 * expect, "{inside} vs {expect}");
    let surf = read_npz_array(&obj.join("surface.npz"), "normals").unwrap().to_points("n").unwrap();
    assert!(surf.iter().all(|n| (n.length() - 1.0).abs() < 1e-4));

    // Views: camera parses, depths load, and depth pixels on the object back-project onto the
    // box surface transformed by world_from_normalized (scale augmentation included).
    for v in 0..2 {
        let vd = view_dir(&obj, v);
        let cam = Camera::load(&vd.join("camera.json")).unwrap();
        let info = read_view_info(&vd).unwrap();
        assert!((0.8..=1.2).contains(&info.scale_z));
        let to_world = shapegrasp_datagen::from_rows(&info.world_from_normalized);
        let to_norm = to_world.inverse();
        let depth = DepthImage::load_png(&vd.join("depth.png"), cam.depth_scale).unwrap();
        let kinect = DepthImage::load_png(&vd.join("kinect.png"), cam.depth_scale).unwrap();
        assert_eq!((depth.width, kinect.width), (cam.width, cam.width));
        assert!(kinect.valid_count() > 0);
        let mut on_object = 0;
        for vv in 0..cam.height {
            for u in 0..cam.width {
                let z = depth.get(u, vv);
                if z == 0.0 {
                    continue;
                }
                let w = cam.world_from_camera.transform_point3(cam.backproject(u as f32, vv as f32, z));
                if w.z > 0.003 {
                    // Not the table: must lie on the (stretched) box surface within mm quantisation.
                    let p = to_norm.transform_point3(w);
                    let d = (p.abs() - half).max_element();
                    assert!(d.abs() < 0.02, "view {v} pixel {u},{vv}: {p} off the box by {d}");
                    on_object += 1;
                } else {
                    assert!(w.z.abs() < 0.003, "{w}");
                }
            }
        }
        assert!(on_object > 50, "{on_object}");
        assert!(image_is_rgb(&vd.join("normals.png")));
    }
    assert_eq!(read_split(&out).unwrap().train.len() + read_split(&out).unwrap().val.len(), 1);

    // The reading API: frames agree — query labels match the mesh occupancy after every transform.
    let smp = shapegrasp_datagen::read::sample(&obj, 0, 512, 7).unwrap();
    assert_eq!(smp.queries.len(), 512);
    assert!(smp.queries.iter().all(|q| q.abs().max_element() <= 0.5));
    let e = smp.cloud.iter().fold(Vec3::ZERO, |a, p| a.max(p.abs()));
    assert!((e.max_element() - 0.5).abs() < 1e-4, "{e}");
    let info = read_view_info(&view_dir(&obj, 0)).unwrap();
    let to_norm = shapegrasp_datagen::from_rows(&info.world_from_normalized).inverse();
    for (q, &l) in smp.queries.iter().zip(&smp.occupancies) {
        let p = to_norm.transform_point3(smp.world_to_sample.invert(*q));
        assert_eq!(occ.contains_point(p), l, "{q}");
    }
}

fn image_is_rgb(path: &Path) -> bool {
    let bytes = std::fs::read(path).unwrap();
    // PNG IHDR colour type at byte 25: 2 = RGB.
    bytes.len() > 26 && &bytes[1..4] == b"PNG" && bytes[25] == 2
}

#[test]
fn resume_after_kill_skips_complete_and_cleans_partials() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("data");
    let cfg = tiny(2);
    // Object 2 is open (made watertight in step 1); object 3 is a broken file.
    let mut broken = box_job(tmp.path(), 3, true);
    if let Source::File(e) = &broken.source {
        std::fs::write(&e.path, b"ply\nformat ascii 1.0\nelement vertex 3\n").unwrap();
    }
    broken.id = "boxes_b3".into();
    let jobs = vec![
        box_job(tmp.path(), 0, true),
        box_job(tmp.path(), 1, true),
        box_job(tmp.path(), 2, false),
        broken,
    ];
    // Object 0 complete; object 1 "killed" half-way: a partial folder with some files.
    make_object(&jobs[0], &out, &cfg).unwrap();
    let stamp = std::fs::metadata(out.join("boxes_b0/meta.json")).unwrap().modified().unwrap();
    // A killed run's folder: 4e9 is above any Linux pid, so its writer is certainly gone.
    let partial = out.join(PARTIAL_DIR).join("boxes_b1.4000000000");
    std::fs::create_dir_all(partial.join("views/0000")).unwrap();
    std::fs::write(partial.join("mesh.ply"), b"half").unwrap();
    assert!(!is_complete(&out, "boxes_b1"));

    let s = run(&jobs, &jobs, &out, &cfg, &no_progress).unwrap();
    assert_eq!((s.done, s.skipped, s.cleaned), (2, 1, 1));
    // The broken file is reported and skipped.
    assert_eq!(s.failures.len(), 1);
    assert!(s.failures[0].0 == "boxes_b3" && s.failures[0].1.contains("box3.ply"), "{:?}", s.failures);
    assert!(!out.join("boxes_b3").exists());
    // The open box went through the watertight conversion: its mesh is closed and box-sized.
    let m = shapegrasp_geometry::io::load_mesh(&out.join("boxes_b2/mesh.ply")).unwrap();
    assert!(
        shapegrasp_geometry::topology::is_watertight(&m),
        "{:?} {:?}",
        shapegrasp_geometry::topology::edge_report(&m),
        shapegrasp_geometry::io::load_mesh_with_report(&out.join("boxes_b2/mesh.ply")).unwrap().1
    );
    let ext = m.aabb().unwrap().extent();
    assert!((ext.max_element() - 1.0).abs() < 1e-4, "{ext}");
    assert!(!partial.exists());
    assert!(is_complete(&out, "boxes_b1"));
    // The complete object was not rewritten.
    assert_eq!(std::fs::metadata(out.join("boxes_b0/meta.json")).unwrap().modified().unwrap(), stamp);
    // Nothing is left in progress: the empty `.partial/` is gone too (issue 19, item 12).
    assert!(!out.join(PARTIAL_DIR).exists());

    // A second run does nothing new.
    let s2 = run(&jobs, &jobs, &out, &cfg, &no_progress).unwrap();
    assert_eq!((s2.done, s2.skipped, s2.failures.len()), (0, 3, 1));
}

#[test]
fn procedural_object_is_deterministic() {
    let tmp = tempfile::tempdir().unwrap();
    let mut cfg = tiny(4);
    cfg.views = 1;
    let job = procedural_jobs(1, 4, &[]).remove(0);
    for k in 0..2 {
        make_object(&job, &tmp.path().join(format!("d{k}")), &cfg).unwrap();
    }
    for f in ["queries.npz", "surface.npz", "mesh.ply", "views/0000/kinect.png", "views/0000/camera.json"] {
        let a = std::fs::read(tmp.path().join("d0").join(&job.id).join(f)).unwrap();
        let b = std::fs::read(tmp.path().join("d1").join(&job.id).join(f)).unwrap();
        assert!(a == b, "{f} differs between runs");
    }
    let meta = read_meta(&tmp.path().join("d0").join(&job.id)).unwrap();
    assert!(meta.source.starts_with("procedural:"));
    assert!(meta.size_m.iter().all(|&s| s > 0.01 && s < 0.5), "{:?}", meta.size_m);
}

/// A box of the given size (file units) as a collection entry of `category`.
/// Job `index` of the mesh file at `path`, as a collection lists it (`<category>_<id>`).
fn file_job(
    index: usize,
    path: std::path::PathBuf,
    category: &str,
    id: &str,
    scale: Vec3,
) -> shapegrasp_datagen::Job {
    let entry = MeshEntry { path, category: category.into(), id: id.into(), scale };
    shapegrasp_datagen::Job {
        index,
        id: format!("{category}_{id}"),
        category: category.into(),
        source: Source::File(entry),
    }
}

fn sized_box_job(
    dir: &Path,
    index: usize,
    size: Vec3,
    category: &str,
    scale: Vec3,
) -> shapegrasp_datagen::Job {
    let mesh = primitives::cuboid(size);
    let path = dir.join(format!("sized{index}.ply"));
    shapegrasp_geometry::io::save_mesh(&path, &mesh).unwrap();
    file_job(index, path, category, &format!("s{index}"), scale)
}

#[test]
fn unit_size_meshes_are_put_on_the_table_at_a_real_size() {
    use shapegrasp_datagen::{MeshSize, size_range};
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("data");
    let mut cfg = tiny(4);
    cfg.views = 1;
    // ShapeNet-like: longest side 1 (file units), bottle synset -> 15..30 cm; an unknown category
    // -> 6..30 cm; a 12 cm scan keeps its size; a URDF-scaled mesh keeps its size.
    let cases = [
        (Vec3::new(0.4, 0.4, 1.0), "02876657", Vec3::ONE),
        (Vec3::new(1.0, 0.6, 0.3), "chairs", Vec3::ONE),
        (Vec3::new(0.08, 0.05, 0.12), "scans", Vec3::ONE),
        (Vec3::new(4.0, 4.0, 6.0), "blobs", Vec3::splat(0.015)),
    ];
    let mut sizes = Vec::new();
    for (k, (size, cat, scale)) in cases.iter().enumerate() {
        let job = sized_box_job(tmp.path(), k, *size, cat, *scale);
        make_object(&job, &out, &cfg).unwrap();
        let meta = read_meta(&out.join(&job.id)).unwrap();
        let got = Vec3::from_array(meta.size_m);
        // Uniform scaling: proportions kept; meta.scale maps file units to metres.
        assert!((got / got.max_element() - *size / size.max_element()).abs().max_element() < 1e-4);
        assert!((got - *size * Vec3::from_array(meta.scale)).abs().max_element() < 1e-5, "{got}");
        // The mesh stands on the table at that size in the view's world frame.
        let mesh = load_mesh(&out.join(&job.id).join("mesh.ply")).unwrap();
        let info = read_view_info(&view_dir(&out.join(&job.id), 0)).unwrap();
        let world = mesh.transformed(&shapegrasp_datagen::from_rows(&info.world_from_normalized));
        let b = world.aabb().unwrap();
        assert!(b.min.z.abs() < 1e-5 && (b.extent() - got).abs().max_element() < 1e-4, "{b:?}");
        sizes.push((got.max_element(), meta.size_source));
    }
    let (lo, hi) = size_range("02876657");
    assert!((lo..=hi).contains(&sizes[0].0) && sizes[0].1.starts_with("rescaled"), "{sizes:?}");
    let (lo, hi) = size_range("chairs");
    assert!((lo, hi) == (0.06, 0.30) && (lo..=hi).contains(&sizes[1].0), "{sizes:?}");
    assert!((sizes[2].0 - 0.12).abs() < 1e-5 && sizes[2].1.starts_with("file"), "{sizes:?}");
    assert!((sizes[3].0 - 0.09).abs() < 1e-5 && sizes[3].1 == "file (URDF scale)", "{sizes:?}");
    // Seeded: the same run seed gives the same size, another seed (almost surely) another.
    let job = sized_box_job(tmp.path(), 0, cases[0].0, cases[0].1, Vec3::ONE);
    let again = tmp.path().join("again");
    make_object(&job, &again, &cfg).unwrap();
    assert_eq!(read_meta(&again.join(&job.id)).unwrap().size_m[2], sizes[0].0);
    let other = tmp.path().join("other");
    make_object(&job, &other, &tiny(5)).unwrap();
    assert_ne!(read_meta(&other.join(&job.id)).unwrap().size_m[2], sizes[0].0);
    // MeshSize::File keeps the unit size.
    let file = tmp.path().join("file");
    let mut keep = cfg.clone();
    keep.mesh_size = MeshSize::File;
    make_object(&job, &file, &keep).unwrap();
    assert!((read_meta(&file.join(&job.id)).unwrap().size_m[2] - 1.0).abs() < 1e-5);
}

#[test]
fn shapenet_models_are_turned_z_up() {
    let tmp = tempfile::tempdir().unwrap();
    // A y-up "bottle" of ShapeNet size: tallest along file y.
    let dir = tmp.path().join("02876657").join("abc123");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("model.obj");
    let mesh = primitives::cuboid(Vec3::new(0.3, 1.0, 0.4));
    shapegrasp_geometry::io::save_mesh(&path, &mesh).unwrap();
    assert!(shapegrasp_datagen::is_shapenet_model(&path));
    let job = file_job(0, path, "02876657", "abc123", Vec3::ONE);
    let out = tmp.path().join("data");
    let mut cfg = tiny(2);
    cfg.views = 1;
    make_object(&job, &out, &cfg).unwrap();
    let meta = read_meta(&out.join(&job.id)).unwrap();
    let size = Vec3::from_array(meta.size_m);
    // Standing: the file's y (1.0) is world z, the file's z (0.4) lies along world y.
    let f = size.z;
    assert!((0.15..=0.30).contains(&f), "{size}");
    assert!((size - Vec3::new(0.3, 0.4, 1.0) * f).abs().max_element() < 1e-5, "{size}");
    // (A direction: the source frame is the object at rest on the table, a translation away.)
    let m = shapegrasp_datagen::from_rows(&meta.source_from_file);
    assert!((m.transform_vector3(Vec3::Y) - Vec3::Z * f).length() < 1e-5);
    assert!((Vec3::from_array(meta.scale) - Vec3::splat(f)).abs().max_element() < 1e-5);
}

/// Issue 19, item 11: a re-run with another seed or view count skipped every object and left a
/// mixed dataset; now `manifest.json` refuses it naming the option. A second writer of the
/// same objects is refused by the shard lock while the first holds it, and a live run's
/// partial folder is never removed by another run's cleaning.
#[test]
fn other_options_and_concurrent_writers_are_refused() {
    use shapegrasp_datagen::{MANIFEST_FILE, ShardLock};
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("data");
    let cfg = tiny(2);
    let jobs = vec![box_job(tmp.path(), 0, true)];
    let s = run(&jobs, &jobs, &out, &cfg, &no_progress).unwrap();
    assert_eq!(s.done, 1);
    assert!(out.join(MANIFEST_FILE).is_file());
    let manifest = out.join(MANIFEST_FILE).display().to_string();
    let mut other_seed = cfg.clone();
    other_seed.seed += 1;
    let e = run(&jobs, &jobs, &out, &other_seed, &no_progress).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "{manifest}: the dataset was made with option `seed` = 2, this run has 3: resume with the same options or choose another --out"
        )
    );
    let mut other_views = cfg.clone();
    other_views.views = 5;
    let e = run(&jobs, &jobs, &out, &other_views, &no_progress).unwrap_err().to_string();
    assert!(e.contains("option `views` = 2, this run has 5"), "{e}");
    let more = vec![box_job(tmp.path(), 0, true), box_job(tmp.path(), 1, true)];
    let e = run(&more, &more, &out, &cfg, &no_progress).unwrap_err().to_string();
    assert!(e.contains("option `object_ids_fnv1a`"), "{e}");
    // The same options resume (nothing to do).
    assert_eq!(run(&jobs, &jobs, &out, &cfg, &no_progress).unwrap().skipped, 1);

    // A live holder of the lock (this process) refuses a second run on the same objects.
    let out2 = tmp.path().join("data2");
    let lock = ShardLock::acquire(&out2, &jobs).unwrap();
    let e = run(&jobs, &jobs, &out2, &cfg, &no_progress).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{}: another run (process {})", lock.path().display(), std::process::id())),
        "{e}"
    );
    assert!(!out2.join(&jobs[0].id).exists());
    drop(lock);
    // A lock left by a killed run is taken over; a live process's partial folder is kept.
    let dead_lock = ShardLock::acquire(&out2, &jobs).unwrap();
    let path = dead_lock.path().to_path_buf();
    std::mem::forget(dead_lock);
    std::fs::write(&path, "4000000000\n").unwrap();
    let live = out2.join(PARTIAL_DIR).join(format!("{}.1", jobs[0].id));
    std::fs::create_dir_all(&live).unwrap();
    let s = run(&jobs, &jobs, &out2, &cfg, &no_progress).unwrap();
    assert_eq!((s.done, s.cleaned), (1, 0));
    assert!(live.is_dir(), "process 1 is alive: its folder stays");
    assert!(!path.exists(), "the lock is released at the end");
}

/// The manifest is shared with the facade's jobs (`data grasps`, `data grasp-train`): a folder
/// made by another job is refused naming that job, a manifest written before `job` was recorded
/// reads as `data make`'s, and the shard lock works for any list of item ids.
#[test]
fn manifests_name_their_job_and_locks_take_any_ids() {
    use shapegrasp_datagen::{MANIFEST_FILE, Manifest, ShardLock};
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("data");
    let cfg = tiny(2);
    let jobs = vec![box_job(tmp.path(), 0, true)];
    run(&jobs, &jobs, &out, &cfg, &no_progress).unwrap();
    let path = out.join(MANIFEST_FILE);
    let text = std::fs::read_to_string(&path).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["job"], "data make");
    // A pre-`job` manifest resumes as before.
    v.as_object_mut().unwrap().remove("job");
    std::fs::write(&path, v.to_string()).unwrap();
    assert_eq!(run(&jobs, &jobs, &out, &cfg, &no_progress).unwrap().skipped, 1);
    // Another job's manifest on the same folder is refused before anything is written.
    let other = Manifest::for_job("data grasps", 1, [("seed".to_string(), 2.into())].into());
    let e = other.check_or_write(&out).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "{}: this folder was made by `data make`, not `data grasps`: choose another --out",
            path.display()
        )
    );
    // Generic ids: the lock of ["a", "b"] refuses a second holder and goes when dropped.
    let lock = ShardLock::acquire_ids(&out, ["a", "b"]).unwrap();
    assert_eq!(lock.path(), ShardLock::path_of(&out, ["a", "b"]));
    assert!(
        ShardLock::acquire_ids(&out, ["a", "b"]).unwrap_err().to_string().contains("another run (process")
    );
    let other_shard = ShardLock::acquire_ids(&out, ["c"]).unwrap();
    drop((lock, other_shard));
    assert!(!out.join(PARTIAL_DIR).exists());
}

#[test]
fn objects_are_rendered_as_they_come_to_rest_on_the_table() {
    use shapegrasp_datagen::Rest;
    use shapegrasp_geometry::math::Mat4;
    // An ellipsoid (semi-axes 3, 3, 8 cm) standing nearly on its tip (tilted by 10 degrees; a
    // perfectly upright one balances forever in a solver without noise) topples and lies on
    // its long side.
    let tmp = tempfile::tempdir().unwrap();
    let mut mesh = primitives::icosphere(1.0, 3);
    mesh.transform(
        &(Mat4::from_rotation_x(10f32.to_radians()) * Mat4::from_scale(Vec3::new(0.03, 0.03, 0.08))),
    );
    let path = tmp.path().join("egg.ply");
    shapegrasp_geometry::io::save_mesh(&path, &mesh).unwrap();
    let job = file_job(0, path, "eggs", "e0", Vec3::ONE);
    let mut cfg = tiny(3);
    cfg.views = 1;
    let lying = tmp.path().join("physics");
    make_object(&job, &lying, &cfg).unwrap();
    let standing = tmp.path().join("lowest");
    let mut lowest = cfg.clone();
    lowest.rest = Rest::LowestPoint;
    make_object(&job, &standing, &lowest).unwrap();
    let (c, s) = (10f32.to_radians().cos(), 10f32.to_radians().sin());
    let tilted = 2.0 * ((0.08 * c).powi(2) + (0.03 * s).powi(2)).sqrt();
    for (out, want_height) in [(&lying, 0.06), (&standing, tilted)] {
        let dir = out.join(&job.id);
        let meta = read_meta(&dir).unwrap();
        // The view's world: the mesh on the table (z = 0) at the height it lies or stands.
        let mesh = load_mesh(&dir.join("mesh.ply")).unwrap();
        let info = read_view_info(&view_dir(&dir, 0)).unwrap();
        let world = mesh.transformed(&shapegrasp_datagen::from_rows(&info.world_from_normalized));
        let b = world.aabb().unwrap();
        assert!(b.min.z.abs() < 1e-4, "{}: {b:?}", out.display());
        assert!((b.extent().z - want_height).abs() < 0.004, "{}: {b:?}", out.display());
        assert!((meta.size_m[2] - want_height).abs() < 0.004, "{}: {:?}", out.display(), meta.size_m);
    }
    // The rest is part of the dataset's options: a resume with the other is refused.
    let jobs = [job.clone()];
    run(&jobs, &jobs, &lying, &cfg, &no_progress).unwrap();
    let refused = run(&jobs, &jobs, &lying, &lowest, &no_progress).unwrap_err().to_string();
    assert!(refused.contains("rest"), "{refused}");
}

#[test]
fn datasets_open_as_one_and_shared_objects_are_refused() {
    use shapegrasp_datagen::read::{Dataset, InputDepth};
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let cfg = tiny(4);
    let procedural = procedural_jobs(2, 4, &[]);
    run(&procedural, &procedural, &a, &cfg, &no_progress).unwrap();
    let boxes: Vec<_> = (0..2).map(|i| box_job(tmp.path(), i, true)).collect();
    run(&boxes, &boxes, &b, &cfg, &no_progress).unwrap();

    let one = |root: &Path| Dataset::open(root, "train", InputDepth::Kinect, None).unwrap();
    let (da, db) = (one(&a), one(&b));
    let both = Dataset::open_many(&[a.clone(), b.clone()], "train", InputDepth::Kinect, None).unwrap();
    // Every object of both, in the order of the roots, each from its own folder.
    let ids = |d: &Dataset| d.objects.iter().map(|o| o.id.clone()).collect::<Vec<_>>();
    assert_eq!(ids(&both), [ids(&da), ids(&db)].concat());
    assert!(both.objects.iter().all(|o| o.dir.parent() == Some(if o.category == "boxes" { &b } else { &a })));
    assert_eq!(both.num_views(), da.num_views() + db.num_views());
    // Categories merged by name, sorted, and every class index names its object's category.
    let mut cats: Vec<String> = [da.categories.clone(), db.categories.clone()].concat();
    cats.sort();
    cats.dedup();
    assert_eq!(both.categories, cats);
    assert!(both.objects.iter().all(|o| both.categories[o.class] == o.category));

    // Another procedural dataset (other seed): the same ids, other objects, so accepted.
    let c = tmp.path().join("c");
    let other = procedural_jobs(2, 5, &[]);
    run(&other, &other, &c, &tiny(5), &no_progress).unwrap();
    let ac = Dataset::open_many(&[a.clone(), c.clone()], "train", InputDepth::Kinect, None).unwrap();
    assert_eq!(ac.objects.len(), 2 * da.objects.len());
    assert_eq!(ac.objects[0].id, ac.objects[da.objects.len()].id);

    // The same root twice, and a copy of a root (the same objects), are refused by name.
    let err = Dataset::open_many(&[a.clone(), a.clone()], "train", InputDepth::Kinect, None).unwrap_err();
    assert!(err.to_string().contains("given twice"), "{err}");
    let copy = tmp.path().join("copy");
    std::fs::create_dir_all(&copy).unwrap();
    for e in std::fs::read_dir(&a).unwrap() {
        let e = e.unwrap();
        // The folder's own files only (meta.json and the views are read; queries lazily).
        if e.path().is_dir() {
            let dst = copy.join(e.file_name());
            std::fs::create_dir_all(dst.join("views/0000")).unwrap();
            std::fs::create_dir_all(dst.join("views/0001")).unwrap();
            for f in ["meta.json", "views/0000/camera.json", "views/0001/camera.json"] {
                std::fs::copy(e.path().join(f), dst.join(f)).unwrap();
            }
        } else {
            std::fs::copy(e.path(), copy.join(e.file_name())).unwrap();
        }
    }
    let err = Dataset::open_many(&[a.clone(), copy.clone()], "train", InputDepth::Kinect, None).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains(&ids(&da)[0]) && msg.contains("copy") && msg.contains(&*a.to_string_lossy()),
        "{msg}"
    );
    assert!(Dataset::open_many(&[], "train", InputDepth::Kinect, None).is_err());
}
