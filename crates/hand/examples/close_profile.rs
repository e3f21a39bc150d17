//! Timing of finger closing from planner-like candidate poses on one mesh:
//! `cargo run --release -p shapegrasp-hand --example close_profile -- MESH [N]`.
//! Candidates: an area-weighted surface point, approach along the inward normal, random roll,
//! grasp centre up to one object radius inside (as the planner draws them). Prints the mean and
//! median time of `back_off` and of a whole `close`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::RngExt;
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::rng;
use shapegrasp_geometry::sample::SurfaceSampler;
use shapegrasp_hand::{CloseParams, Hand, Object, Scene};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mesh_path = PathBuf::from(
        args.get(1).map_or("/work/shared/assets/ycb_16k_ply/005_tomato_soup_can.ply", |s| s.as_str()),
    );
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(40);
    let hand = Hand::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hands/dlr_hand2")).unwrap();
    let mesh = if mesh_path.as_os_str() == "can" {
        let mut m = shapegrasp_geometry::primitives::cylinder(0.033, 0.10, 48);
        let b = m.aabb().unwrap();
        m.transform(&shapegrasp_geometry::math::Mat4::from_translation(
            -b.min.z * shapegrasp_geometry::math::Vec3::Z,
        ));
        m
    } else {
        load_mesh(&mesh_path).unwrap()
    };
    let t = Instant::now();
    let object = Object::new(&mesh).unwrap();
    println!(
        "{} tris, Object::new {:?} grid {:?}",
        mesh.faces.len(),
        t.elapsed(),
        object.grid().map(|g| g.spacing())
    );
    let b = mesh.aabb().unwrap();
    let scene = Scene::new(&object).with_table(b.min.z);
    let sampler = SurfaceSampler::new(&mesh).unwrap();
    let mut r = rng::seeded(1);
    let params = CloseParams::default();
    let (mut tb, mut tc) = (Vec::new(), Vec::new());
    let mut steps = 0;
    let mut contacts = 0;
    for _ in 0..n {
        let (p, nrm, _) = sampler.draw(&mesh, &mut r);
        let roll = std::f32::consts::TAU * r.random::<f32>();
        let depth = object.radius * r.random::<f32>();
        let palm = hand.pose_facing(p, -nrm, roll, -depth);
        let t = Instant::now();
        let _ = hand.back_off(&scene, &palm, &hand.pregrasp, &params).unwrap();
        tb.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        if let Some(g) = hand.close_pregrasp(&scene, &palm, &params).unwrap() {
            if std::env::var_os("VERBOSE").is_some() {
                println!(
                    "fingers {:?} backoff {:.3} pen {:?} contacts {}",
                    g.finger_contact,
                    g.backoff,
                    g.penetration,
                    g.contacts.len()
                );
            }
            steps += g.steps;
            contacts += g.contacts.len();
        }
        tc.push(t.elapsed().as_secs_f64());
    }
    let stat = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (1e3 * v.iter().sum::<f64>() / v.len() as f64, 1e3 * v[v.len() / 2], 1e3 * v[v.len() - 1])
    };
    println!("back_off ms mean/median/max {:?}", stat(&mut tb));
    println!("close    ms mean/median/max {:?}", stat(&mut tc));
    println!("steps per close {:.1}, contacts {:.1}", steps as f64 / n as f64, contacts as f64 / n as f64);
}
