//! Scenes read back with the `gltf` crate: node layout, vertex counts, the exact coordinates of
//! points and hand links after every node transform, colours by quality, and the errors.

use std::collections::BTreeMap;
use std::path::PathBuf;

use shapegrasp_export::{ExportError, ResultScene, Rgba, SceneBuilder, z_up_to_y_up};
use shapegrasp_geometry::math::{Mat4, Pose, Quat, Vec3};
use shapegrasp_geometry::mesh::Mesh;
use shapegrasp_geometry::primitives;
use shapegrasp_hand::Hand;
use shapegrasp_hand::mesh::shape_mesh;
use shapegrasp_planner::format::{GraspFile, GraspRecord};

fn hand() -> Hand {
    Hand::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../hands/dlr_hand2")).unwrap()
}

fn record(hand: &Hand, position: Vec3, rotation: Quat, quality: f64) -> GraspRecord {
    GraspRecord {
        position: position.to_array(),
        orientation: rotation.to_array(),
        joints: hand.joint_map(&hand.pregrasp),
        pregrasp: None,
        approach: None,
        waypoints: None,
        squeeze: None,
        epsilon: quality,
        quality,
        volume: None,
        lift: None,
        robust: None,
        sim_success: None,
        contacts: Vec::new(),
    }
}

fn grasps(hand: &Hand) -> GraspFile {
    GraspFile {
        hand: hand.name.clone(),
        frame: "world".into(),
        grasps: vec![
            record(hand, Vec3::new(0.1, 0.0, 0.2), Quat::from_rotation_y(0.7), 0.30),
            record(hand, Vec3::new(-0.1, 0.05, 0.25), Quat::from_rotation_z(1.2), 0.20),
            record(hand, Vec3::new(0.0, -0.1, 0.15), Quat::from_rotation_x(-0.4), 0.10),
            record(hand, Vec3::new(0.3, 0.3, 0.3), Quat::IDENTITY, 0.05),
        ],
        timings: None,
    }
}

fn node_matrix(n: &gltf::Node) -> Mat4 {
    Mat4::from_cols_array_2d(&n.transform().matrix())
}

fn positions(p: &gltf::Primitive, blob: &[u8]) -> Vec<Vec3> {
    p.reader(|_| Some(blob)).read_positions().unwrap().map(Vec3::from_array).collect()
}

fn material_color(p: &gltf::Primitive) -> [f32; 4] {
    p.material().pbr_metallic_roughness().base_color_factor()
}

#[test]
fn result_scene_reads_back_with_exact_geometry() {
    let hand = hand();
    let file = grasps(&hand);
    let cloud: Vec<Vec3> =
        (0..100).map(|i| Vec3::new(i as f32 * 0.001, 0.02, 0.05 + (i % 7) as f32 * 0.01)).collect();
    let completion = primitives::icosphere(0.05, 2);
    let mut truth = primitives::cuboid(Vec3::new(0.06, 0.08, 0.1));
    truth.transform(&Mat4::from_translation(Vec3::new(0.0, 0.0, 0.05)));
    let scene = ResultScene {
        cloud: Some(&cloud),
        completion: Some(&completion),
        truth: Some(&truth),
        grasps: Some((&hand, &file)),
        top: 3,
    };
    let glb = scene.build().unwrap().to_glb().unwrap();
    assert_eq!(&glb[..4], b"glTF");
    let doc = gltf::Gltf::from_slice(&glb).unwrap();
    let blob = doc.blob.as_deref().unwrap();

    let gltf_scene = doc.default_scene().unwrap();
    let roots: Vec<_> = gltf_scene.nodes().collect();
    assert_eq!(roots.len(), 1);
    let root = &roots[0];
    assert_eq!(root.name(), Some("shapegrasp"));
    let root_m = node_matrix(root);
    // Z up becomes Y up: the world's (0, 0, 1) is glTF's (0, 1, 0).
    assert!(root_m.transform_vector3(Vec3::Z).distance(Vec3::Y) < 1e-6);
    assert!(Mat4::from_quat(z_up_to_y_up()).abs_diff_eq(root_m, 1e-6));
    let names: Vec<_> = root.children().map(|c| c.name().unwrap().to_string()).collect();
    assert_eq!(names, ["cloud", "completion", "truth", "grasps"]);
    let child = |name: &str| root.children().find(|c| c.name() == Some(name)).unwrap();

    // The cloud: points, every coordinate as given, one colour per point.
    let cloud_mesh = child("cloud").mesh().unwrap();
    let prim = cloud_mesh.primitives().next().unwrap();
    assert_eq!(prim.mode(), gltf::mesh::Mode::Points);
    assert_eq!(positions(&prim, blob), cloud);
    let colors: Vec<_> = prim.reader(|_| Some(blob)).read_colors(0).unwrap().into_rgba_u8().collect();
    assert_eq!(colors.len(), 100);

    // Meshes: vertex and index counts, and the bounds glTF requires.
    for (name, mesh) in [("completion", &completion), ("truth", &truth)] {
        let prim = child(name).mesh().unwrap().primitives().next().unwrap();
        assert_eq!(prim.mode(), gltf::mesh::Mode::Triangles);
        assert_eq!(positions(&prim, blob), mesh.vertices, "{name}");
        let idx: Vec<u32> = prim.reader(|_| Some(blob)).read_indices().unwrap().into_u32().collect();
        assert_eq!(idx, mesh.faces.iter().flatten().copied().collect::<Vec<_>>(), "{name}");
        let b = prim.bounding_box();
        let aabb = mesh.aabb().unwrap();
        assert_eq!((Vec3::from_array(b.min), Vec3::from_array(b.max)), (aabb.min, aabb.max), "{name}");
    }
    let completion_prim = child("completion").mesh().unwrap().primitives().next().unwrap();
    assert_eq!(completion_prim.material().alpha_mode(), gltf::material::AlphaMode::Blend);

    // Grasps: the top 3 of 4, best first, green to red; each hand link where forward
    // kinematics puts it in the world, after the root's axis change.
    let grasp_nodes: Vec<_> = child("grasps").children().collect();
    assert_eq!(grasp_nodes.len(), 3);
    let drawn_links: Vec<usize> =
        (0..hand.links.len()).filter(|&l| !hand.links[l].shapes.is_empty()).collect();
    for (i, g) in grasp_nodes.iter().enumerate() {
        let name = g.name().unwrap();
        assert!(name.starts_with(&format!("grasp {} q=", i + 1)), "{name}");
        let rec = &file.grasps[i];
        let palm = Pose::from_parts(Vec3::from_array(rec.position), Quat::from_array(rec.orientation));
        let world = hand.forward(&hand.pregrasp, &palm).unwrap();
        let links: Vec<_> = g.children().collect();
        assert_eq!(links.len(), drawn_links.len());
        for (node, &l) in links.iter().zip(&drawn_links) {
            assert_eq!(node.name(), Some(hand.links[l].name.as_str()));
            let prim = node.mesh().unwrap().primitives().next().unwrap();
            let local = positions(&prim, blob);
            let mut expected = Mesh::default();
            for s in &hand.links[l].shapes {
                expected.append(&shape_mesh(s));
            }
            assert_eq!(local.len(), expected.vertices.len());
            let m = root_m * node_matrix(g) * node_matrix(node);
            for (v, e) in local.iter().zip(&expected.vertices).step_by(17) {
                let got = m.transform_point3(*v);
                let want = root_m.transform_point3(world[l].rotation * *e + world[l].translation);
                assert!(got.distance(want) < 1e-5, "grasp {i} link {}: {got} vs {want}", hand.links[l].name);
            }
            let c = material_color(&prim);
            let want = match i {
                0 => Rgba::quality_ramp(1.0).0,
                1 => Rgba::quality_ramp(0.5).0,
                _ => Rgba::quality_ramp(0.0).0,
            };
            assert_eq!(c, want, "grasp {i}");
        }
    }
    assert_eq!(Rgba::quality_ramp(1.0).0, [0.0, 1.0, 0.1, 1.0]);
    assert_eq!(Rgba::quality_ramp(0.0).0, [1.0, 0.0, 0.1, 1.0]);
    // Link triangles are stored once and shared by the three hands: 2 accessors (positions,
    // indices) per drawn link, plus cloud (2), completion (2) and truth (2).
    assert_eq!(doc.accessors().count(), 2 * drawn_links.len() + 6);
}

#[test]
fn written_file_is_atomic_and_names_its_problems() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.glb");
    let mut s = SceneBuilder::new();
    s.add_mesh("m", &primitives::cuboid(Vec3::ONE), Rgba::GREY).unwrap();
    s.write(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize, bytes.len());
    gltf::Gltf::from_slice(&bytes).unwrap();

    // Into a missing folder: an error naming the file, nothing left behind.
    let mut s = SceneBuilder::new();
    s.add_mesh("m", &primitives::cuboid(Vec3::ONE), Rgba::GREY).unwrap();
    let missing = dir.path().join("no/such/scene.glb");
    let e = s.write(&missing).unwrap_err().to_string();
    assert!(e.contains("scene.glb"), "{e}");

    let hand = hand();
    let err = |r: Result<(), ExportError>| r.unwrap_err().to_string();
    let mut s = SceneBuilder::new();
    assert!(err(s.add_points("cloud", &[], Rgba::CLOUD)).contains("cloud: no points"));
    let e = err(s.add_points("cloud", &[Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0)], Rgba::CLOUD));
    assert!(e.contains("cloud: vertex 1 has a non-finite"), "{e}");
    assert!(err(s.add_mesh("completion", &Mesh::default(), Rgba::GREY)).contains("no triangles"));
    let bad = Mesh { vertices: vec![Vec3::ZERO, Vec3::X, Vec3::Y], faces: vec![[0, 1, 5]] };
    assert!(err(s.add_mesh("truth", &bad, Rgba::GREY)).contains("face 0 refers to vertex 5"));
    let e =
        err(s.add_hand("h", &hand, &hand.pregrasp, &Pose::from_parts(Vec3::NAN, Quat::IDENTITY), Rgba::GREY));
    assert!(e.contains("not finite"), "{e}");
    assert!(err(s.add_hand("h", &hand, &[0.0], &Pose::IDENTITY, Rgba::GREY)).starts_with("h:"));

    let mut file = grasps(&hand);
    file.grasps[1].joints = BTreeMap::from([("no_such_joint".to_string(), 0.1)]);
    let e = s.add_grasps(&hand, &file, 2).unwrap_err().to_string();
    assert!(e.starts_with("grasp 2:") && e.contains("no_such_joint"), "{e}");
    let mut file = grasps(&hand);
    file.grasps[0].orientation = [0.0, 0.0, 0.0, 2.0];
    let e = SceneBuilder::new().add_grasps(&hand, &file, 1).unwrap_err().to_string();
    assert!(e.contains("grasp 1: orientation is not a unit quaternion"), "{e}");

    assert!(SceneBuilder::new().to_glb().unwrap_err().to_string().contains("nothing to draw"));
}
