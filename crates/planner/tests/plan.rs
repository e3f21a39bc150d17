//! Planner tests on the repository's small three-finger test hand
//! (assets/tests/hands/tri_gripper): force closure on a sphere, determinism, distinctness, and
//! the pose-uncertainty devaluation of a fingertip-on-edge grasp on a thin box.

use std::path::PathBuf;

use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::{Mesh, primitives};
use shapegrasp_hand::Hand;
use shapegrasp_planner::plan::{PlanParams, PlannedGrasp, Planner, RankBy, pose_distance};
use shapegrasp_planner::quality::{Friction, QualityEvaluator};

fn tri_gripper() -> Hand {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/tests/hands/tri_gripper");
    Hand::load(&dir).expect("test hand loads")
}

/// A sphere of radius 3.5 cm resting on the table z = 0.
fn sphere_on_table() -> Mesh {
    let mut mesh = primitives::icosphere(0.035, 3);
    mesh.transform(&Mat4::from_translation(Vec3::new(0.0, 0.0, 0.035)));
    mesh
}

#[test]
fn plans_distinct_force_closure_grasps_on_a_sphere_deterministically() {
    let hand = tri_gripper();
    let mesh = sphere_on_table();
    let params = PlanParams { num_grasps: 4, chains: 8, ..PlanParams::default() };
    let planner = Planner::new(&hand, &mesh, Some(0.0), params.clone()).unwrap();
    let (grasps, stats) = planner.plan(7).unwrap();
    assert!(grasps.len() >= 2 && grasps.len() <= 4, "{stats:?}");
    // Twice as many were scored as kept (`rerank_pool`).
    assert!(stats.checked > grasps.len() && stats.checked <= 8, "{stats:?}");
    for (i, g) in grasps.iter().enumerate() {
        assert!(g.epsilon > 0.0, "grasp {i} not in force closure");
        assert!(g.closed.penetration.object <= 1e-3 && g.closed.penetration.table <= 1e-3);
        // Ranked by lift capacity, at least epsilon (the ball of radius epsilon is inside).
        assert!(g.lift >= g.epsilon - 1e-12, "grasp {i}: lift {} < epsilon {}", g.lift, g.epsilon);
        assert!(g.quality == g.lift || (g.quality - 0.3 * g.lift).abs() < 1e-12);
        if i > 0 {
            assert!(grasps[i - 1].quality >= g.quality, "not sorted");
        }
        for h in &grasps[..i] {
            let d = pose_distance(&g.closed.palm_pose, &h.closed.palm_pose, params.rotation_weight);
            assert!(d >= params.min_pose_distance, "grasps too close: {d}");
        }
    }
    // Same seed, one thread: the same grasps.
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let (again, _) = pool.install(|| planner.plan(7).unwrap());
    assert_eq!(again.len(), grasps.len());
    for (a, b) in again.iter().zip(&grasps) {
        assert_eq!(a.closed.q, b.closed.q);
        assert_eq!(a.epsilon, b.epsilon);
    }
    // The JSON names every joint of the hand.
    let file = planner.to_file(&grasps);
    file.validate("planned").unwrap();
    assert_eq!(
        file.grasps[0].joints.len(),
        hand.joints.iter().filter(|j| j.kind != shapegrasp_hand::JointKind::Fixed).count()
    );
    // The grip from the estimated mass: 0.18 l at 500 kg/m^3 is 90 g, 21 % of the way from the
    // light grip's 60 g (0.1 rad) to the firm grip's 200 g (0.3 rad).
    let sphere_mass = 500.0 * 4.0 / 3.0 * std::f32::consts::PI * 0.035f32.powi(3);
    let want = 0.1 + 0.2 * (sphere_mass - 0.06) / 0.14;
    for g in &file.grasps {
        let s = g.squeeze.expect("a planned grasp has a grip");
        assert!((s - want).abs() < 0.005, "squeeze {s}, want {want}");
    }
    let gripless = Planner::new(&hand, &mesh, Some(0.0), PlanParams { grip: None, ..params }).unwrap();
    assert!(gripless.to_file(&grasps).grasps.iter().all(|g| g.squeeze.is_none()));
}

#[test]
fn fingertip_on_edge_grasp_of_a_thin_box_is_devalued() {
    // A 10 x 1.6 x 10 cm box standing on the table, grasped from above with the fingers on its
    // two large faces. Deep, the fingers hold it however it shifts down; with only the
    // fingertips over its top edge, a 2 cm downward shift leaves them closing on nothing.
    let hand = tri_gripper();
    let mut mesh = primitives::cuboid(Vec3::new(0.10, 0.016, 0.10));
    mesh.transform(&Mat4::from_translation(Vec3::new(0.0, 0.0, 0.05)));
    let planner = Planner::new(&hand, &mesh, Some(0.0), PlanParams::default()).unwrap();
    let mut eval = QualityEvaluator::new(Friction::default());
    let top = Vec3::new(0.0, 0.0, 0.10);
    let score = |standoff: f32, eval: &mut QualityEvaluator| {
        let closed = planner.close_at(&hand.pose_facing(top, Vec3::NEG_Z, 0.0, standoff)).unwrap().unwrap();
        planner.score(closed, eval).unwrap()
    };
    let deep = score(-0.06, &mut eval);
    let edge = score(0.01, &mut eval);
    assert!(deep.epsilon > 0.0 && edge.epsilon > 0.0, "both hold the unshifted box");
    // Shifts are [+x, -x, +y, -y, +z, -z].
    assert!(!deep.failed_shifts[5], "deep grasp survives the downward shift: {:?}", deep.failed_shifts);
    assert!(edge.failed_shifts[5], "edge grasp loses the box when it shifts down: {:?}", edge.failed_shifts);
    assert_eq!(edge.robust, Some(false));
    assert!((edge.quality - 0.3 * edge.lift).abs() < 1e-12);
    // Without the check the same grasp keeps its epsilon.
    let unchecked =
        Planner::new(&hand, &mesh, Some(0.0), PlanParams { robustness: None, ..PlanParams::default() })
            .unwrap();
    let closed = unchecked.close_at(&hand.pose_facing(top, Vec3::NEG_Z, 0.0, 0.01)).unwrap().unwrap();
    let g = unchecked.score(closed, &mut eval).unwrap();
    assert_eq!((g.quality, g.robust), (g.lift, None));
    // Ranked by epsilon, the paper's quality, the same grasp is devalued from its epsilon.
    let by_epsilon = Planner::new(
        &hand,
        &mesh,
        Some(0.0),
        PlanParams { rank_by: RankBy::Epsilon, ..PlanParams::default() },
    )
    .unwrap();
    let closed = by_epsilon.close_at(&hand.pose_facing(top, Vec3::NEG_Z, 0.0, 0.01)).unwrap().unwrap();
    let g = by_epsilon.score(closed, &mut eval).unwrap();
    assert!((g.quality - 0.3 * g.epsilon).abs() < 1e-12, "{} vs {}", g.quality, g.epsilon);
}

/// A can (48-gon cylinder) of `radius` and `height` standing on the table z = 0.
fn can_on_table(radius: f32, height: f32) -> Mesh {
    let mesh = primitives::cylinder(radius, height, 48);
    let b = mesh.aabb().unwrap();
    mesh.transformed(&Mat4::from_translation(Vec3::new(0.0, 0.0, -b.min.z)))
}

fn dlr() -> Hand {
    Hand::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../hands/dlr_hand2")).unwrap()
}

/// A 6.6 cm x 10 cm can standing on the table: candidates that would put the open hand through
/// the table are redrawn (before, every chain of the DLR hand started below the table and the can
/// got no force-closure grasp at all), and no contact lies on the face resting on the table.
#[test]
fn dlr_plans_force_closure_grasps_of_a_can_on_the_table() {
    let hand = dlr();
    let mesh = can_on_table(0.033, 0.10);
    let params = PlanParams { num_grasps: 3, chains: 8, robustness: None, ..PlanParams::default() };
    let planner = Planner::new(&hand, &mesh, Some(0.0), params).unwrap();
    let (grasps, stats) = planner.plan(1).unwrap();
    assert!(!grasps.is_empty() && grasps[0].epsilon > 0.0, "{stats:?}");
    for g in &grasps {
        assert!(g.closed.penetration.table <= 1e-3 && g.closed.penetration.object <= 1e-3);
        for c in &g.closed.contacts {
            assert!(!(c.point.z < 1e-3 && c.normal.z < -0.5), "contact through the table: {c:?}");
        }
    }
}

/// The robustness rules on one grasp: a finger that touched only away from its central contact
/// points must still touch after a shift (not suddenly centrally), and joints of fingers that
/// did not touch the object do not count.
#[test]
fn robustness_rules_follow_the_touching_fingers() {
    let hand = dlr();
    let mesh = can_on_table(0.033, 0.10);
    let params = PlanParams { num_grasps: 4, chains: 8, ..PlanParams::default() };
    let planner = Planner::new(&hand, &mesh, Some(0.0), params).unwrap();
    let (grasps, _) = planner.plan(1).unwrap();
    let rp = shapegrasp_planner::plan::RobustnessParams::default();
    let mut checked = 0;
    for g in &grasps {
        let checks = planner.robustness_checks(&g.closed, &rp).unwrap();
        assert_eq!(checks.len(), 6);
        assert_eq!(g.robust, Some(checks.iter().all(|c| c.passed(&rp))));
        for c in checks.iter().filter(|c| c.freed) {
            for f in 0..hand.fingers.len() {
                let lost = c.lost_fingers.contains(&f);
                if !g.closed.finger_contact[f] {
                    assert!(!lost, "a finger that never touched cannot be lost");
                } else if !g.closed.finger_touches_central(f) {
                    assert_eq!(lost, !c.touching[f], "non-central finger: lost iff it no longer touches");
                }
            }
            if let Some(d) = c.worst_dof {
                let finger =
                    hand.fingers.iter().position(|fi| fi.closing.iter().any(|&(x, _)| x == d)).unwrap();
                assert!(g.closed.finger_contact[finger], "joint change counted on a free finger");
            }
            checked += 1;
        }
    }
    assert!(checked > 0);
}

/// A 9 x 6 x 2.5 cm box lying flat on the table: the open DLR pre-grasp cannot hold it (its
/// thumb reaches 16 cm past the fingertips, so from above it stands on the table or lands on
/// the box top), the sidecar's pinch posture closes the fingertips on its sides just above the
/// table. Every returned grasp is within the 1 mm penetration limit of object and table.
#[test]
fn dlr_pinches_a_flat_box_on_the_table() {
    // The open and pinch postures only (the tabletop posture is tested on its own).
    let mut hand = dlr();
    hand.postures.truncate(2);
    let mesh = primitives::cuboid(Vec3::new(0.09, 0.06, 0.025));
    let mesh = mesh.transformed(&Mat4::from_translation(Vec3::new(0.0, 0.0, 0.0125)));
    let params = PlanParams { num_grasps: 3, chains: 12, robustness: None, ..PlanParams::default() };
    needs_posture(&hand, &mesh, params, 1, 3);
}

/// Plans `mesh` on the table (z = 0) with `hand` and seed `seed`: some force-closure grasp comes
/// from posture `posture`, every grasp is within the 1 mm penetration limit of object and table,
/// and the same hand without postures `posture..` finds no force-closure grasp at all. Returns
/// the grasps of the full hand.
fn needs_posture(
    hand: &Hand,
    mesh: &Mesh,
    params: PlanParams,
    posture: usize,
    seed: u64,
) -> Vec<PlannedGrasp> {
    let (grasps, stats) = Planner::new(hand, mesh, Some(0.0), params.clone()).unwrap().plan(seed).unwrap();
    let name = &hand.postures[posture].name;
    assert!(grasps.iter().any(|g| g.epsilon > 0.0 && g.posture == posture), "no {name} grasp: {stats:?}");
    for g in &grasps {
        assert!(g.closed.penetration.table <= 1e-3 && g.closed.penetration.object <= 1e-3);
    }
    let mut without = hand.clone();
    without.postures.truncate(posture);
    let (fewer, _) = Planner::new(&without, mesh, Some(0.0), params).unwrap().plan(seed).unwrap();
    assert!(fewer.is_empty(), "{} force-closure grasps without the {name} posture", fewer.len());
    grasps
}

/// Re-closing a planned grasp on the unshifted object (the robustness check with a zero shift)
/// reproduces it exactly: the check re-closes from the grasp's own start posture.
#[test]
fn zero_shift_recloses_to_the_same_grasp() {
    let hand = dlr();
    let mesh = can_on_table(0.033, 0.10);
    let params = PlanParams { num_grasps: 4, chains: 8, robustness: None, ..PlanParams::default() };
    let planner = Planner::new(&hand, &mesh, Some(0.0), params).unwrap();
    let (grasps, _) = planner.plan(2).unwrap();
    assert!(!grasps.is_empty());
    let rp = shapegrasp_planner::plan::RobustnessParams { shift: 0.0, ..Default::default() };
    for g in &grasps {
        for c in planner.robustness_checks(&g.closed, &rp).unwrap() {
            assert!(c.freed && c.lost_fingers.is_empty(), "{c:?}");
            assert!(c.max_joint_change < 1e-4, "{c:?}");
        }
    }
}

/// The DLR hand's fingertip pinch on the edges of a thin box lying on the table (12 x 7 x 1.8
/// cm) holds it (epsilon > 0) but is devalued: shifted 2 cm sideways, the box leaves the
/// rising sweep of the fingertips on one side, which close past it to their limits.
#[test]
fn dlr_fingertip_pinch_on_a_thin_box_is_devalued() {
    // The open and pinch postures only (the tabletop posture is tested on its own).
    let mut hand = dlr();
    hand.postures.truncate(2);
    let mesh = primitives::cuboid(Vec3::new(0.12, 0.07, 0.018));
    let mesh = mesh.transformed(&Mat4::from_translation(Vec3::new(0.0, 0.0, 0.009)));
    let params = PlanParams { num_grasps: 4, chains: 12, ..PlanParams::default() };
    let planner = Planner::new(&hand, &mesh, Some(0.0), params).unwrap();
    let (grasps, stats) = planner.plan(5).unwrap();
    let rp = shapegrasp_planner::plan::RobustnessParams::default();
    let pinches: Vec<_> = grasps.iter().filter(|g| g.posture == 1 && g.epsilon > 0.0).collect();
    assert!(!pinches.is_empty(), "{stats:?}");
    for g in pinches {
        // Only fingertips touch: no proximal phalanx and no palm contact.
        for c in &g.closed.contacts {
            let name = &hand.links[c.link].name;
            assert!(name.ends_with("distal") || name.ends_with("medial"), "{name}");
        }
        assert_eq!(g.robust, Some(false));
        assert!((g.quality - 0.3 * g.lift).abs() < 1e-12);
        let checks = planner.robustness_checks(&g.closed, &rp).unwrap();
        // A horizontal shift after which a finger that held the box closes past it.
        let swept_past = checks[..4].iter().any(|c| c.lost_fingers.iter().any(|&f| !c.touching[f]));
        assert!(swept_past, "{checks:?}");
    }
}

/// A 2 cm cube on the table (a die): the open and pinch postures give no force-closure grasp
/// (their fingertips sweep over it or stop on the table); the tabletop posture's level closing
/// moves the fingertips along the table, 2 mm above it, onto its sides. Every returned grasp is
/// within the 1 mm penetration limit of object and table, with no contact below 1 mm height.
#[test]
fn dlr_tabletop_posture_grasps_a_small_cube() {
    let hand = dlr();
    assert_eq!(hand.postures[2].name, "tabletop");
    let mesh =
        primitives::cuboid(Vec3::splat(0.02)).transformed(&Mat4::from_translation(Vec3::new(0.0, 0.0, 0.01)));
    let params = PlanParams { num_grasps: 4, chains: 12, robustness: None, ..PlanParams::default() };
    for g in needs_posture(&hand, &mesh, params, 2, 1) {
        assert!(g.closed.contacts.iter().all(|c| c.point.z > 1e-3), "contact on the table face");
    }
}

/// The narrow horizontal axis of a 20 x 2 x 1.6 cm stick turned by 30 degrees about z is its
/// 2 cm side, at 120 degrees (up to sign), to 1e-3.
#[test]
fn narrow_axis_of_a_turned_stick() {
    let a = 30f32.to_radians();
    let mesh = primitives::cuboid(Vec3::new(0.20, 0.02, 0.016))
        .transformed(&(Mat4::from_translation(Vec3::new(0.3, -0.1, 0.008)) * Mat4::from_rotation_z(a)));
    let n = shapegrasp_planner::plan::narrow_horizontal_axis(&mesh);
    let want = Vec3::new(-a.sin(), a.cos(), 0.0);
    assert!((n.dot(want).abs() - 1.0).abs() < 1e-3 && n.z == 0.0, "{n:?}");
}

/// The level-posture parameters are checked like the others: negative or non-finite values and
/// a share above one are errors naming the parameters.
#[test]
fn level_parameters_are_validated() {
    let hand = dlr();
    let mesh = primitives::cuboid(Vec3::splat(0.02));
    for params in [
        PlanParams { level_tilt: -0.1, ..PlanParams::default() },
        PlanParams { level_clearance: f32::NAN, ..PlanParams::default() },
        PlanParams { narrow_share: 1.5, ..PlanParams::default() },
    ] {
        let e = Planner::new(&hand, &mesh, Some(-0.01), params).err().expect("rejected").to_string();
        assert!(e.contains("plan parameters"), "{e}");
    }
}

#[test]
fn extra_rounds_search_on_only_while_grasps_are_missing() {
    let hand = tri_gripper();
    let mesh = sphere_on_table();
    // Enough distinct grasps after the first round: no extra chains.
    let few = PlanParams { num_grasps: 1, chains: 8, ..PlanParams::default() };
    let (grasps, stats) = Planner::new(&hand, &mesh, Some(0.0), few).unwrap().plan(7).unwrap();
    assert_eq!((grasps.len(), stats.extra_chains), (1, 0), "{stats:?}");
    // More grasps asked than one round finds: up to three more rounds of 8 chains, and at least
    // as many distinct grasps as one round alone gives.
    let many = PlanParams { num_grasps: 200, chains: 8, ..PlanParams::default() };
    let one = PlanParams { extra_rounds: 0, ..many.clone() };
    let (g1, s1) = Planner::new(&hand, &mesh, Some(0.0), one).unwrap().plan(7).unwrap();
    let (g4, s4) = Planner::new(&hand, &mesh, Some(0.0), many).unwrap().plan(7).unwrap();
    assert_eq!((s1.extra_chains, s4.extra_chains), (0, 24), "{s4:?}");
    assert!(s4.evaluations > s1.evaluations && g4.len() > g1.len(), "{} vs {}", g4.len(), g1.len());
}

/// The execution plan's approach: the open hand of a side grasp of a can travels in free space;
/// the same hand turned to come up from under the table would start in it.
#[test]
fn a_kept_grasp_has_a_free_approach_path() {
    let hand = dlr();
    let mesh = can_on_table(0.033, 0.16);
    let params = PlanParams { robustness: None, ..PlanParams::default() };
    let planner = Planner::new(&hand, &mesh, Some(0.0), params.clone()).unwrap();
    let pose = hand.pose_facing(Vec3::new(0.0, 0.0, 0.11), Vec3::NEG_X, 0.0, 0.0);
    let closed = planner.close_at(&pose).unwrap().expect("the hand can be freed");
    assert!(planner.approach_is_free(&closed));
    // Approaching upwards from 5 cm under the palm pose: the start is under the table.
    let mut up = closed.clone();
    up.palm_pose = hand.pose_facing(Vec3::new(0.0, 0.0, 0.03), Vec3::Z, 0.0, 0.0);
    let start = up.palm_pose.translation - hand.approach_world(&up.palm_pose) * 0.05;
    assert!(start.z < -0.01, "{start:?}");
    assert!(!planner.approach_is_free(&up));
    // Not checked when the distance is 0.
    let unchecked =
        Planner::new(&hand, &mesh, Some(0.0), PlanParams { approach_distance: 0.0, ..params }).unwrap();
    assert!(unchecked.approach_is_free(&up));
}

#[test]
fn contact_sharpness_is_zero_on_a_face_right_at_an_edge_and_the_tangent_angle_on_a_cylinder() {
    let hand = tri_gripper();
    // A 10 cm cube on the table: mid-face 0, 2 mm from an edge the next face at 90 degrees.
    let mut cube = primitives::cuboid(Vec3::splat(0.10));
    cube.transform(&Mat4::from_translation(Vec3::new(0.0, 0.0, 0.05)));
    let planner = Planner::new(&hand, &cube, Some(0.0), PlanParams::default()).unwrap();
    let mid = planner.contact_sharpness(Vec3::new(0.05, 0.0, 0.05), Vec3::X);
    assert!(mid < 1e-3, "mid-face {mid}");
    let edge = planner.contact_sharpness(Vec3::new(0.05, 0.0, 0.098), Vec3::X);
    assert!((edge - std::f32::consts::FRAC_PI_2).abs() < 1e-3, "near the top edge {edge}");
    // A can of 9 mm radius: the widest tangent offset (6 mm round the side) sees the surface
    // turned by atan(6 / (9 + 6)); a 48-gon's faces are within 7.5 degrees of that.
    let can = can_on_table(0.009, 0.1);
    let planner = Planner::new(&hand, &can, Some(0.0), PlanParams::default()).unwrap();
    let side = planner.contact_sharpness(Vec3::new(0.009, 0.0, 0.05), Vec3::X);
    let want = (6.0f32 / 15.0).atan();
    assert!((side - want).abs() < 0.14, "cylinder side {side}, want {want}");
}
