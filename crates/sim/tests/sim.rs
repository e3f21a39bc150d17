//! Trust in the simulator: grasps that should hold hold, grasps that should drop drop, with
//! real numbers.

use std::path::PathBuf;

use shapegrasp_geometry::Mesh;
use shapegrasp_geometry::math::{Mat4, Pose, Vec3};
use shapegrasp_geometry::primitives;
use shapegrasp_hand::Hand;
use shapegrasp_planner::plan::{PlanParams, Planner};
use shapegrasp_sim::{
    Execution, Outcome, Scene, SimObject, SimParams, Summary, robustness, settle, simulate,
};

fn dlr() -> Hand {
    Hand::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../hands/dlr_hand2")).unwrap()
}

/// A can of radius 3.3 cm and height 16 cm standing on the table at z = 0.
fn can() -> Mesh {
    let m = primitives::cylinder(0.033, 0.16, 48);
    let b = m.aabb().unwrap();
    m.transformed(&Mat4::from_translation(Vec3::new(0.0, 0.0, -b.min.z)))
}

/// A side power grasp of the can: the palm comes along -x at 11 cm height, fingers wrapping
/// horizontally; the fingers closed onto the can by the planner's closing.
fn power_grasp(hand: &Hand, mesh: &Mesh) -> Execution {
    let planner =
        Planner::new(hand, mesh, Some(0.0), PlanParams { robustness: None, ..PlanParams::default() })
            .unwrap();
    let pose = hand.pose_facing(Vec3::new(0.0, 0.0, 0.11), Vec3::NEG_X, 0.0, 0.0);
    let closed = planner.close_at(&pose).unwrap().expect("the hand can be freed");
    assert!(closed.finger_contact.iter().filter(|&&t| t).count() >= 3, "{:?}", closed.finger_contact);
    Execution {
        pose: closed.palm_pose,
        joints: closed.q.clone(),
        pregrasp: closed.q_start.clone(),
        approach: hand.approach_world(&closed.palm_pose),
        waypoints: closed.path.clone(),
        squeeze: None,
    }
}

#[test]
fn a_power_grasp_of_a_can_lifts_it_and_the_same_grasp_away_drops_it() {
    let hand = dlr();
    let mesh = can();
    let p = SimParams::default();
    let object = SimObject::new(&mesh, "can", &p).unwrap();
    // 0.55 l at 500 kg/m^3.
    assert!((object.mass.mass() - 0.2737).abs() < 2e-3, "{}", object.mass.mass());
    let scene = Scene::new(&object);
    let grasp = power_grasp(&hand, &mesh);
    let t = simulate(&hand, &scene, &grasp, &p).unwrap();
    assert_eq!(t.outcome, Outcome::Success, "{t:?}");
    assert!(t.lift > 0.13 && t.lift < 0.16, "lift {}", t.lift);
    assert!(t.slip < 0.01, "slip {}", t.slip);
    assert!(t.contacts >= 3, "{t:?}");
    assert!(t.settle_drift < 1e-3, "a can standing upright stays put: {}", t.settle_drift);
    // The same grasp 20 cm further out along -approach closes on air.
    let away = grasp.shifted(-grasp.approach * 0.20);
    let t = simulate(&hand, &scene, &away, &p).unwrap();
    assert_eq!(t.outcome, Outcome::Dropped, "{t:?}");
    assert!(t.lift.abs() < 0.005, "lift {}", t.lift);
    assert_eq!(t.contacts, 0);
    // With nothing in the way the fingers reach their targets (the grasp's joints moved on by
    // the squeeze, clamped to the limits).
    let reaches = |t: &shapegrasp_sim::Trial, squeeze: f32| {
        let mut want = grasp.joints.clone();
        for f in &hand.fingers {
            let vmax = f.closing.iter().map(|&(_, v)| v.abs()).fold(0.0f32, f32::max);
            for &(d, v) in &f.closing {
                want[d] += squeeze * v / vmax;
            }
        }
        hand.clamp(&mut want);
        for (d, (got, w)) in t.closed.iter().zip(&want).enumerate() {
            assert!(
                (got - w).abs() < 0.05,
                "dof {} reached {got}, target {w} (squeeze {squeeze})",
                hand.dofs[d].name
            );
        }
    };
    reaches(&t, p.squeeze);
    // A grasp's own squeeze (its execution plan's grip) replaces the default, and
    // `force_squeeze` restores the default.
    let gentle = Execution { squeeze: Some(0.1), ..away.clone() };
    reaches(&simulate(&hand, &scene, &gentle, &p).unwrap(), 0.1);
    let forced = SimParams { force_squeeze: true, ..p.clone() };
    reaches(&simulate(&hand, &scene, &gentle, &forced).unwrap(), p.squeeze);
}

#[test]
fn an_open_hand_drops_the_can() {
    let hand = dlr();
    let mesh = can();
    let p = SimParams { squeeze: 0.0, ..SimParams::default() };
    let object = SimObject::new(&mesh, "can", &p).unwrap();
    let mut grasp = power_grasp(&hand, &mesh);
    grasp.joints = grasp.pregrasp.clone();
    let t = simulate(&hand, &Scene::new(&object), &grasp, &p).unwrap();
    assert_eq!(t.outcome, Outcome::Dropped, "{t:?}");
    assert!(t.lift < 0.05, "lift {}", t.lift);
}

#[test]
fn friction_decides_whether_a_heavy_can_slips_out() {
    let hand = dlr();
    let mesh = can();
    let grasp = power_grasp(&hand, &mesh);
    let run = |mu: f32| {
        // A light squeeze (0.1 rad, 2 N m per joint): the grip presses with a few newtons, so
        // whether the can stays depends on the friction.
        let p = SimParams { friction: mu, density: 5000.0, squeeze: 0.1, ..SimParams::default() };
        let object = SimObject::new(&mesh, "can", &p).unwrap();
        assert!((object.mass.mass() - 0.5).abs() < 1e-6);
        simulate(&hand, &Scene::new(&object), &grasp, &p).unwrap()
    };
    let slippery = run(0.1);
    let grippy = run(0.8);
    assert_eq!(grippy.outcome, Outcome::Success, "{grippy:?}");
    assert_eq!(slippery.outcome, Outcome::Dropped, "{slippery:?}");
    assert!(slippery.lift < grippy.lift - 0.05);
}

#[test]
fn one_seedless_run_is_deterministic_and_a_start_in_the_table_is_invalid() {
    let hand = dlr();
    let mesh = can();
    let p = SimParams::default();
    let object = SimObject::new(&mesh, "can", &p).unwrap();
    let scene = Scene::new(&object);
    let grasp = power_grasp(&hand, &mesh);
    let mut a = simulate(&hand, &scene, &grasp, &p).unwrap();
    let mut b = simulate(&hand, &scene, &grasp, &p).unwrap();
    a.wall_time = 0.0;
    b.wall_time = 0.0;
    assert_eq!(a, b);
    // 8 cm lower, the palm block is in the table.
    let low = grasp.shifted(Vec3::new(0.0, 0.0, -0.08));
    let t = simulate(&hand, &scene, &low, &p).unwrap();
    assert_eq!(t.outcome, Outcome::InvalidStart, "{t:?}");
    assert!(t.start_penetration > p.start_tolerance);
}

#[test]
fn shifts_of_two_centimetres_keep_a_centred_power_grasp() {
    let hand = dlr();
    let mesh = can();
    let p = SimParams::default();
    let object = SimObject::new(&mesh, "can", &p).unwrap();
    let grasp = power_grasp(&hand, &mesh);
    let r = robustness(&hand, &Scene::new(&object), &grasp, &p, 0.02).unwrap();
    assert_eq!(r.trials.len(), 7);
    assert_eq!(r.trials[0].outcome, Outcome::Success);
    assert!(r.share >= 4.0 / 7.0, "{:?}", r.trials.iter().map(|t| t.outcome).collect::<Vec<_>>());
}

/// 1,000 random grasps around a box (random palm poses near it, random joints within the
/// limits), on short phases: every trial ends in one of the four outcomes with finite numbers,
/// none panics.
#[test]
fn a_thousand_random_grasps_neither_panic_nor_produce_nan() {
    use rand::{RngExt, SeedableRng};
    let hand = dlr();
    let mesh = {
        let m = primitives::cuboid(Vec3::new(0.06, 0.08, 0.10));
        m.transformed(&Mat4::from_translation(Vec3::new(0.0, 0.0, 0.05)))
    };
    let p = SimParams {
        settle_time: 0.02,
        approach_time: 0.03,
        close_time: 0.05,
        squeeze_time: 0.03,
        lift_time: 0.06,
        hold_time: 0.03,
        ..SimParams::default()
    };
    let object = SimObject::new(&mesh, "box", &p).unwrap();
    let scene = Scene::new(&object);
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut draw = |lo: f32, hi: f32| lo + (hi - lo) * r.random::<f32>();
    let grasps: Vec<Execution> = (0..1000)
        .map(|_| {
            let dir = Vec3::new(draw(-1.0, 1.0), draw(-1.0, 1.0), draw(-1.0, 0.2)).normalize_or(Vec3::NEG_Z);
            let target = Vec3::new(draw(-0.05, 0.05), draw(-0.05, 0.05), draw(0.0, 0.15));
            let pose: Pose = hand.pose_facing(target, dir, draw(-3.2, 3.2), draw(-0.02, 0.08));
            let mut q = |_: usize| -> Vec<f32> { hand.dofs.iter().map(|d| draw(d.lower, d.upper)).collect() };
            let (joints, pregrasp) = (q(0), q(1));
            Execution {
                pose,
                joints,
                pregrasp,
                approach: hand.approach_world(&pose),
                waypoints: Vec::new(),
                squeeze: None,
            }
        })
        .collect();
    let trials = shapegrasp_sim::simulate_all(&hand, &scene, &grasps, &p).unwrap();
    let s = Summary::of(&trials);
    assert_eq!(s.trials, 1000);
    assert_eq!(s.success + s.dropped + s.invalid_start + s.sim_error, 1000);
    for t in &trials {
        assert!(t.lift.is_finite() && t.slip.is_finite() && t.start_penetration.is_finite(), "{t:?}");
    }
    // Random hands mostly start inside the box or the table, and most others close on nothing.
    assert!(s.invalid_start > 100 && s.dropped > 100, "{s:?}");
    assert!(s.sim_error < 10, "{s:?}");
}

/// An ellipsoid (half-axes 2, 3 and 6 cm) standing on the table at z = 0 on its long axis,
/// tilted by 3 degrees (as a mesh put down by its lowest point can be).
fn standing_ellipsoid() -> Mesh {
    let m = primitives::icosphere(1.0, 3).transformed(
        &(Mat4::from_rotation_x(3f32.to_radians()) * Mat4::from_scale(Vec3::new(0.02, 0.03, 0.06))),
    );
    let b = m.aabb().unwrap();
    m.transformed(&Mat4::from_translation(Vec3::new(0.0, 0.0, -b.min.z)))
}

#[test]
fn settling_finds_where_an_object_comes_to_rest() {
    let p = SimParams::default();
    // A can on its flat base stays where it stands.
    let can = SimObject::new(&can(), "can", &p).unwrap();
    let rest = settle(&Scene::new(&can), &p, 3.0).unwrap();
    assert!(rest.drift < 3e-3, "{rest:?}");
    assert!(rest.pose.rotation.angle_between(Pose::IDENTITY.rotation) < 0.02, "{rest:?}");
    // An ellipsoid balanced on its long axis falls over: its centre of mass ends about its
    // shortest half-axis (2 cm) above the table, not 6 cm, lying still.
    let mesh = standing_ellipsoid();
    let e = SimObject::new(&mesh, "ellipsoid", &p).unwrap();
    let rest = settle(&Scene::new(&e), &p, 6.0).unwrap();
    let com = rest.pose * e.mass.local_com;
    assert!(rest.at_rest, "{rest:?}");
    assert!((0.018..0.024).contains(&com.z), "centre of mass at {com:?}");
    assert!(rest.drift > 0.03, "{rest:?}");
    // Settled again from there, it stays.
    let again = settle(&Scene { object_pose: rest.pose, ..Scene::new(&e) }, &p, 3.0).unwrap();
    assert!(again.drift < 2e-3, "{again:?}");
    assert!(settle(&Scene::new(&e), &p, f32::NAN).is_err());
}
