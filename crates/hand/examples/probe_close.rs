//! temporary
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::primitives;
use shapegrasp_hand::{CloseParams, Hand, Object, Scene};
use std::path::Path;
fn main() {
    let args: Vec<f32> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let mut hand = Hand::load(Path::new("hands/dlr_hand2")).unwrap();
    // args: f_j1 f_j2 t_j1 t_j2 gcx gcy
    for f in ["index", "middle", "ring"] {
        let d = hand.dof_index(&format!("{f}_j1")).unwrap();
        hand.pregrasp[d] = args[0].to_radians();
        let d = hand.dof_index(&format!("{f}_j2")).unwrap();
        hand.pregrasp[d] = args[1].to_radians();
    }
    let d = hand.dof_index("thumb_j1").unwrap();
    hand.pregrasp[d] = args[2].to_radians();
    let d = hand.dof_index("thumb_j2").unwrap();
    hand.pregrasp[d] = args[3].to_radians();
    hand.grasp_center = Vec3::new(args[4], args[5], 0.0);
    {
        let sphere = primitives::icosphere(0.04, 4);
        let obj = Object::new(&sphere).unwrap();
        let scene = Scene::new(&obj);
        let palm = hand.pose_facing(Vec3::ZERO, Vec3::NEG_Z, 0.0, 0.0);
        let g = hand.close_pregrasp(&scene, &palm, &CloseParams::default()).unwrap().unwrap();
        let poses = hand.forward(&g.q, &palm).unwrap();
        for l in 0..hand.links.len() {
            let t = std::time::Instant::now();
            let mut n = 0;
            for _ in 0..100 {
                if hand.link_proximity(l, &poses[l], &scene, 0.03).is_some() {
                    n += 1;
                }
            }
            println!(
                "link {} prox {:?} hits {n} {:?}",
                hand.links[l].name,
                t.elapsed() / 100,
                hand.link_proximity(l, &poses[l], &scene, 0.03).map(|p| p.gap)
            );
        }
        let t = std::time::Instant::now();
        for _ in 0..1000 {
            std::hint::black_box(obj.signed_distance(Vec3::new(0.01, 0.02, 0.05)));
        }
        println!("sd {:?}", t.elapsed() / 1000);
    }
    for r in [0.03f32, 0.04, 0.06, 0.08] {
        let sphere = primitives::icosphere(r, 4);
        let obj = Object::new(&sphere).unwrap();
        let scene = Scene::new(&obj);
        for so in [0.0f32, 0.02] {
            let palm = hand.pose_facing(Vec3::ZERO, Vec3::NEG_Z, 0.0, so);
            let t = std::time::Instant::now();
            let g = hand.close_pregrasp(&scene, &palm, &CloseParams::default()).unwrap().unwrap();
            let el = t.elapsed();
            let names: Vec<String> = g
                .contacts
                .iter()
                .map(|c| format!("{}{}", hand.links[c.link].name, if c.central { "*" } else { "" }))
                .collect();
            let maxdev = g.contacts.iter().map(|c| (c.point.length() - r).abs()).fold(0.0f32, f32::max);
            println!(
                "r {r} so {so}: steps {} backoff {:.3} fingers {:?} pen {:.4} dev {:.4} {:?} {:?}",
                g.steps, g.backoff, g.finger_contact, g.penetration.object, maxdev, el, names
            );
        }
    }
}
#[allow(dead_code)]
fn unused() {}
