//! Hand model loading, forward kinematics, mimic coupling, limits and errors on small URDFs.

use std::path::Path;

use shapegrasp_geometry::math::{Pose, Quat, Vec3};
use shapegrasp_hand::{Drive, Hand, HandError};

/// A planar two-link arm: j1 about z at the origin, a 0.1 m link, j2 about z, a 0.05 m link to a
/// fixed tip; j3 (a "distal" joint) mimics j2 with multiplier 2 and offset 0.1; a prismatic
/// slider on the root.
const ARM: &str = r#"<?xml version="1.0"?>
<robot name="arm">
  <link name="base"><collision><geometry><box size="0.02 0.02 0.02"/></geometry></collision></link>
  <link name="l1"><collision><origin xyz="0.05 0 0"/><geometry><sphere radius="0.01"/></geometry></collision></link>
  <link name="l2"/>
  <link name="l3"><collision><geometry><capsule radius="0.005" length="0.04"/></geometry></collision></link>
  <link name="tip"/>
  <link name="slider"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="2.0" effort="1" velocity="1"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/><origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="1.5" effort="1" velocity="1"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="l2"/><child link="l3"/><origin xyz="0.05 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="3.2" effort="1" velocity="1"/>
    <mimic joint="j2" multiplier="2" offset="0.1"/>
  </joint>
  <joint name="tipj" type="fixed">
    <parent link="l3"/><child link="tip"/><origin xyz="0.02 0 0" rpy="0 0 1.5707963267948966"/>
  </joint>
  <joint name="s" type="prismatic">
    <parent link="base"/><child link="slider"/><origin xyz="0 0 0.5" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.1" upper="0.1" effort="1" velocity="1"/>
  </joint>
</robot>
"#;

fn arm(sidecar: Option<&str>) -> Result<Hand, HandError> {
    Hand::from_strings(
        ARM,
        Path::new("arm.urdf"),
        sidecar.map(|s| (s, Path::new("hand.json"))),
        Path::new("."),
    )
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).length() < 1e-5
}

#[test]
fn fk_of_planar_chain_matches_hand_computation() {
    let h = arm(None).unwrap();
    assert_eq!(h.dof(), 3); // j1, j2, s; j3 is a mimic
    let (j1, j2, s) = (0.3f32, 0.4f32, 0.05f32);
    let q = [j1, j2, s];
    let poses = h.forward(&q, &Pose::IDENTITY).unwrap();
    let j3 = 2.0 * j2 + 0.1;
    let tip = poses[h.link_index("tip").unwrap()];
    let expect = Vec3::new(
        0.1 * j1.cos() + 0.05 * (j1 + j2).cos() + 0.02 * (j1 + j2 + j3).cos(),
        0.1 * j1.sin() + 0.05 * (j1 + j2).sin() + 0.02 * (j1 + j2 + j3).sin(),
        0.0,
    );
    assert!(close(tip.translation, expect), "{:?} vs {expect:?}", tip.translation);
    // Orientation: rotation about z by the joint sum plus the fixed 90 degrees.
    let rot = Quat::from_rotation_z(j1 + j2 + j3 + std::f32::consts::FRAC_PI_2);
    assert!(close(tip.rotation * Vec3::X, rot * Vec3::X) && close(tip.rotation * Vec3::Z, rot * Vec3::Z));
    // Prismatic: origin at z 0.5 rotated 90 deg about x, so its local z is world -y.
    let sl = poses[h.link_index("slider").unwrap()];
    assert!(close(sl.translation, Vec3::new(0.0, -s, 0.5)), "{:?}", sl.translation);
    // A palm pose moves everything rigidly.
    let palm = Pose::from_parts(Vec3::new(1.0, 2.0, 3.0), Quat::from_rotation_x(0.7));
    let moved = h.forward(&q, &palm).unwrap();
    for (a, b) in moved.iter().zip(&poses) {
        assert!(close(a.translation, palm.transform_point(b.translation)));
    }
}

#[test]
fn mimic_coupling_and_limits() {
    let h = arm(None).unwrap();
    let j3 = h.joints.iter().position(|j| j.name == "j3").unwrap();
    assert_eq!(h.joints[j3].drive, Drive::Mimic { dof: 1, multiplier: 2.0, offset: 0.1 });
    let q = [0.0, 0.7, 0.0];
    assert!((h.joint_value(j3, &q) - 1.5).abs() < 1e-6);
    let map = h.joint_map(&q);
    assert_eq!(map.len(), 4);
    assert!((map["j3"] - 1.5).abs() < 1e-6);
    let mut q = [5.0, -1.0, 0.5];
    assert!(!h.within_limits(&q, 0.0));
    h.clamp(&mut q);
    assert_eq!(q, [2.0, 0.0, 0.1]);
    assert!(h.within_limits(&q, 0.0));
    // Pre-grasp values from the sidecar are clamped into the limits; coupling from the sidecar
    // overrides the URDF mimic.
    let h = arm(Some(
        r#"{"pregrasp": {"j1": 9.0}, "couplings": [{"joint": "j3", "master": "j1", "multiplier": 0.5}]}"#,
    ))
    .unwrap();
    assert_eq!(h.pregrasp[0], 2.0);
    assert_eq!(h.joints[j3].drive, Drive::Mimic { dof: 0, multiplier: 0.5, offset: 0.0 });
    // Wrong lengths and NaN are errors, not panics.
    assert!(h.forward(&[0.0, 0.0], &Pose::IDENTITY).is_err());
    assert!(h.forward(&[0.0, f32::NAN, 0.0], &Pose::IDENTITY).is_err());
}

#[test]
fn batched_fk_equals_single() {
    let h = arm(None).unwrap();
    let qs: Vec<f32> = (0..30).map(|i| (i as f32 * 0.37).sin() * 0.1).collect();
    let palms: Vec<Pose> = (0..10)
        .map(|i| Pose::from_parts(Vec3::splat(i as f32 * 0.1), Quat::from_rotation_y(i as f32 * 0.2)))
        .collect();
    let batch = h.forward_batch(&qs, &palms).unwrap();
    let nl = h.links.len();
    for i in 0..10 {
        let single = h.forward(&qs[3 * i..3 * i + 3], &palms[i]).unwrap();
        for l in 0..nl {
            assert!(close(batch[i * nl + l].translation, single[l].translation));
        }
    }
    assert!(h.forward_batch(&qs[..29], &palms).is_err());
}

#[test]
fn urdf_and_sidecar_errors_name_file_and_element() {
    let missing_parent =
        ARM.replace(r#"<parent link="l1"/><child link="l2"/>"#, r#"<parent link="nope"/><child link="l2"/>"#);
    let e = Hand::from_strings(&missing_parent, Path::new("bad.urdf"), None, Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.urdf") && e.contains("joint \"j2\"") && e.contains("nope"), "{e}");

    let bad_number =
        ARM.replace(r#"<origin xyz="0.1 0 0" rpy="0 0 0"/>"#, r#"<origin xyz="0.1 zero 0" rpy="0 0 0"/>"#);
    let e =
        Hand::from_strings(&bad_number, Path::new("num.urdf"), None, Path::new(".")).unwrap_err().to_string();
    assert!(e.contains("num.urdf"), "{e}");

    let nan =
        ARM.replace(r#"<origin xyz="0.1 0 0" rpy="0 0 0"/>"#, r#"<origin xyz="0.1 NaN 0" rpy="0 0 0"/>"#);
    let e = Hand::from_strings(&nan, Path::new("nan.urdf"), None, Path::new(".")).unwrap_err().to_string();
    assert!(e.contains("nan.urdf") && e.contains("j2"), "{e}");

    let bad_mimic = ARM.replace(r#"<mimic joint="j2""#, r#"<mimic joint="j9""#);
    let e =
        Hand::from_strings(&bad_mimic, Path::new("m.urdf"), None, Path::new(".")).unwrap_err().to_string();
    assert!(e.contains("m.urdf") && e.contains("j9"), "{e}");

    let e = arm(Some(r#"{"contact_points": {"nolink": [{"xyz": [0, 0, 0]}]}}"#)).unwrap_err().to_string();
    assert!(e.contains("hand.json") && e.contains("contact_points.nolink"), "{e}");
    let e = arm(Some(r#"{"pregrasp": {"j1": 1.0,}}"#)).unwrap_err().to_string();
    assert!(e.contains("hand.json") && e.contains("line 1"), "{e}");
    let e = arm(Some(r#"{"fingers": [{"name": "f", "closing": {"j3": 1.0}}]}"#)).unwrap_err().to_string();
    assert!(e.contains("fingers[0].closing.j3"), "{e}");
    let e = Hand::load(Path::new("/nonexistent/hand.json")).unwrap_err().to_string();
    assert!(e.contains("/nonexistent/hand.json"), "{e}");
}

#[test]
fn cylinder_becomes_capsule_and_mesh_fit_encloses() {
    let h = arm(None).unwrap();
    let l3 = h.link_index("l3").unwrap();
    match h.links[l3].shapes[0] {
        shapegrasp_hand::Shape::Capsule { a, b, radius } => {
            assert!(close(a, Vec3::new(0.0, 0.0, -0.02)) && close(b, Vec3::new(0.0, 0.0, 0.02)));
            assert_eq!(radius, 0.005);
        }
        ref s => panic!("{s:?}"),
    }
    let pts: Vec<Vec3> = shapegrasp_geometry::primitives::cylinder(0.01, 0.1, 24).vertices;
    let Some(shapegrasp_hand::Shape::Capsule { a, b, radius }) = shapegrasp_hand::model::fit_capsule(&pts)
    else {
        panic!()
    };
    assert!((radius - 0.01).abs() < 1e-5);
    for p in pts {
        let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
        assert!((p - a.lerp(b, t)).length() <= radius + 1e-5);
    }
}

#[test]
fn sidecar_postures_default_to_the_pregrasp_and_are_checked() {
    // Without `postures`: one posture, the pre-grasp with the grasp centre and approach.
    let h = arm(Some(r#"{"pregrasp": {"j1": 0.5}, "grasp_center": [0.1, 0, 0], "approach": [0, 0, 2]}"#))
        .unwrap();
    assert_eq!(h.postures.len(), 1);
    assert_eq!(h.postures[0].name, "open");
    assert_eq!(h.postures[0].q, h.pregrasp);
    assert!(close(h.postures[0].grasp_center, Vec3::new(0.1, 0.0, 0.0)));
    assert!(close(h.postures[0].approach, Vec3::Z));
    // An extra posture: listed joints set (clamped into the limits), the others keep the
    // pre-grasp value; its own grasp centre and (normalised) approach.
    let h = arm(Some(
        r#"{"pregrasp": {"j1": 0.5, "j2": 0.2}, "grasp_center": [0.1, 0, 0],
            "postures": [{"name": "pinch", "joints": {"j2": 9.0}, "grasp_center": [0.2, 0, 0],
                          "approach": [3, 4, 0]},
                         {"name": "same", "joints": {}}]}"#,
    ))
    .unwrap();
    assert_eq!(h.postures.len(), 3);
    assert_eq!(h.postures[1].name, "pinch");
    assert_eq!(h.postures[1].q, vec![0.5, 1.5, 0.0]);
    assert!(close(h.postures[1].grasp_center, Vec3::new(0.2, 0.0, 0.0)));
    assert!(close(h.postures[1].approach, Vec3::new(0.6, 0.8, 0.0)));
    assert_eq!(h.postures[2].q, h.pregrasp);
    assert!(close(h.postures[2].grasp_center, Vec3::new(0.1, 0.0, 0.0)));
    // A posture's palm pose puts its grasp centre at the target, its approach along `dir`.
    let pose = h.pose_facing_posture(
        h.postures[1].grasp_center,
        h.postures[1].approach,
        Vec3::new(1.0, 2.0, 3.0),
        Vec3::NEG_Z,
        0.3,
        0.0,
    );
    assert!(close(pose.transform_point(h.postures[1].grasp_center), Vec3::new(1.0, 2.0, 3.0)));
    assert!(close(pose.rotation * h.postures[1].approach, Vec3::NEG_Z));
    // Errors name the file and the element.
    let e = arm(Some(r#"{"postures": [{"name": "p", "joints": {"j9": 0.1}}]}"#)).unwrap_err().to_string();
    assert!(e.contains("hand.json") && e.contains("postures[0].joints.j9"), "{e}");
    let e = arm(Some(r#"{"postures": [{"name": "p", "joints": {}, "approach": [0, 0, 0]}]}"#))
        .unwrap_err()
        .to_string();
    assert!(e.contains("postures[0].approach"), "{e}");
    assert!(arm(Some(r#"{"postures": [{"joints": {}}]}"#)).is_err(), "a posture needs a name");
}

/// Level closing ([`ClosingMode::Level`]) of the planar arm: the tip keeps its coordinate along
/// the posture's approach (palm y) while j1 and j2 (and the mimic j3) turn, so it runs along a
/// straight line (analytic: the line y = y0), where fixed-ratio closing swings it along an arc.
#[test]
fn level_closing_keeps_the_tip_on_a_line() {
    use shapegrasp_hand::{CloseParams, ClosingMode, Object, Scene};
    let h = arm(Some(
        r#"{"fingers": [{"name": "f", "closing": {"j1": 1.0, "j2": 0.5}, "tip": {"link": "tip"}}],
            "postures": [{"name": "level", "joints": {"j1": 1.0, "j2": 0.2}, "approach": [0, 1, 0],
                          "closing": "level"}]}"#,
    ))
    .unwrap();
    let p = &h.postures[1];
    assert_eq!(p.closing, ClosingMode::Level { axis: Vec3::Y });
    assert_eq!(h.postures[0].closing, ClosingMode::Joint);
    let far = shapegrasp_geometry::primitives::icosphere(0.01, 2)
        .transformed(&shapegrasp_geometry::math::Mat4::from_translation(Vec3::splat(5.0)));
    let object = Object::new(&far).unwrap();
    let scene = Scene::new(&object);
    let tip = |q: &[f32]| h.forward(q, &Pose::IDENTITY).unwrap()[h.link_index("tip").unwrap()].translation;
    let start = tip(&p.q);
    for steps in [2, 5, 10, 400] {
        let params = CloseParams { max_steps: steps, ..CloseParams::default() };
        let g = h.close_mode(&scene, &Pose::IDENTITY, &p.q, p.closing, &params).unwrap().unwrap();
        let end = tip(&g.q);
        assert!((end.y - start.y).abs() < 5e-4, "{steps} steps: y {} -> {}", start.y, end.y);
        // Along the level line, the direction nearer the fixed closing velocities (1, 0.5).
        let along = (g.q[0] - p.q[0]) + 0.5 * (g.q[1] - p.q[1]);
        assert!(along > 0.0, "closes: {:?} -> {:?}", p.q, g.q);
        if steps == 400 {
            assert!((end.x - start.x).abs() > 0.1, "the tip travels: x {} -> {}", start.x, end.x);
            // The recorded path: driving the joints piecewise-linearly through its waypoints
            // keeps the tip on the line (to the path tolerance times the arm's ~0.2 m reach),
            // where the straight joint line from start to end leaves it by centimetres.
            assert!(!g.path.is_empty(), "level closing is not a straight joint line");
            let mut knots = vec![g.q_start.clone()];
            knots.extend(g.path.iter().cloned());
            knots.push(g.q.clone());
            let lerp = |a: &[f32], b: &[f32], t: f32| -> Vec<f32> {
                a.iter().zip(b).map(|(x, y)| x + (y - x) * t).collect()
            };
            let worst = knots
                .windows(2)
                .flat_map(|w| (0..=20).map(move |i| (w, i as f32 / 20.0)))
                .map(|(w, t)| (tip(&lerp(&w[0], &w[1], t)).y - start.y).abs())
                .fold(0.0f32, f32::max);
            assert!(worst < 0.005, "along the waypoints the tip leaves the line by {worst} m");
            let mid = tip(&lerp(&g.q_start, &g.q, 0.5)).y - start.y;
            assert!(mid.abs() > 0.01, "the straight joint line leaves it by {mid} m");
        }
        assert_eq!(g.mode, p.closing);
    }
    // The same start closed at the fixed ratios leaves the line by centimetres; its motion is
    // two straight joint lines: both joints until j1 reaches its upper limit, then j2 alone
    // (one waypoint, at the corner).
    let g = h.close(&scene, &Pose::IDENTITY, &p.q, &CloseParams::default()).unwrap().unwrap();
    assert!((tip(&g.q).y - start.y).abs() > 0.02, "fixed ratios: y {} -> {}", start.y, tip(&g.q).y);
    assert_eq!(g.path.len(), 1, "fixed-ratio closing without contact: {:?}", g.path);
    let corner = &g.path[0];
    assert!((corner[0] - h.dofs[0].upper).abs() < 1e-4, "corner {corner:?}");
    assert!((corner[1] - (p.q[1] + 0.5 * (h.dofs[0].upper - p.q[0]))).abs() < 1e-3, "corner {corner:?}");
    // Level closing needs a tip on every finger, on the finger's own links.
    let e = arm(Some(
        r#"{"fingers": [{"name": "f", "closing": {"j1": 1.0, "j2": 0.5}}],
            "postures": [{"name": "level", "joints": {}, "closing": "level"}]}"#,
    ))
    .unwrap_err()
    .to_string();
    assert!(e.contains("hand.json") && e.contains("postures[0].closing"), "{e}");
    let e = arm(Some(r#"{"fingers": [{"name": "f", "closing": {"j1": 1.0}, "tip": {"link": "base"}}]}"#))
        .unwrap_err()
        .to_string();
    assert!(e.contains("fingers[0].tip.link"), "{e}");
    let e = arm(Some(r#"{"fingers": [{"name": "f", "closing": {"j1": 1.0}, "tip": {"link": "nope"}}]}"#))
        .unwrap_err()
        .to_string();
    assert!(e.contains("fingers[0].tip.link"), "{e}");
    assert!(arm(Some(r#"{"postures": [{"name": "p", "joints": {}, "closing": "curl"}]}"#)).is_err());
}
