//! Verification of externally proposed grasps (e.g. the grasp network's predictions) by the
//! analytical model: the proposed configuration's penetration, the fingers closed from the
//! proposed palm pose, epsilon and optionally the pose-uncertainty check.
//!
//! The functions take candidates as `(palm pose, joints)` pairs rather than a network type, so
//! that this crate stays upstream of the grasp network (it labels the network's training data).

use serde::Serialize;
use shapegrasp_geometry::Mesh;
use shapegrasp_geometry::math::{Pose, Quat, Vec3};
use shapegrasp_hand::Hand;

use crate::error::{PlannerError, Result};
use crate::format::GraspRecord;
use crate::plan::{PlanParams, Planner, RobustnessParams};
use crate::quality::QualityEvaluator;

/// A proposed grasp: palm pose (world) and joint angles in the hand's dof order (rad).
pub type Candidate<'a> = (Pose, &'a [f32]);

/// A predicted grasp checked by the analytical model.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Verified {
    /// Epsilon of the re-closed hand (0 without force closure).
    pub epsilon: f64,
    /// Robust quality (the planner's [`crate::plan::RankBy`] quality, devalued when the +-2 cm
    /// check fails).
    pub quality: f64,
    /// Whether the predicted configuration is free of the object and the table (penetration
    /// at most 2 mm).
    pub collision_free: bool,
    /// Deepest penetration of the predicted configuration (m).
    pub penetration: f32,
    /// Whether the open hand (the pre-grasp posture nearest the predicted joints, as the
    /// planner pre-shapes it over the table) at the predicted palm pose is free of the object
    /// and the table (<= 2 mm): the hand can be brought there before closing.
    pub approach_free: bool,
    /// The pre-grasp posture the fingers were closed from (index into the hand's postures).
    pub posture: usize,
    /// Whether the closed hand stays within the planner's penetration limit (1 mm into the
    /// object and the table), as the planner requires of its own grasps.
    pub admissible: bool,
    /// Whether the re-closed grasp's open hand is free of the object and the table along its
    /// whole approach path ([`Planner::approach_is_free`]), as the planner requires of its own
    /// grasps: a robot executing it starts 5 cm back and moves the open hand in.
    pub path_free: bool,
}

impl Verified {
    /// Whether the re-closed grasp meets the planner's own requirements: within its penetration
    /// limit and with a free approach path.
    pub fn executable(&self) -> bool {
        self.admissible && self.path_free
    }
}

/// Indices of the hand's postures named in `known` (a grasp model's `GraspMeta::postures`: the
/// grasp types of its training labels); `None` or no match: all of them.
pub fn known_postures(hand: &Hand, known: Option<&[String]>) -> Vec<usize> {
    let all = 0..hand.postures.len();
    let named: Vec<usize> = match known {
        Some(names) => all.clone().filter(|&i| names.contains(&hand.postures[i].name)).collect(),
        None => Vec::new(),
    };
    if named.is_empty() { all.collect() } else { named }
}

/// The posture of `candidates` (indices into the hand's postures) nearest `q` in joint space:
/// the grasp type a prediction is of (e.g. the DLR hand's power pre-grasp or its pinch from
/// above).
pub fn nearest_posture_among(hand: &Hand, q: &[f32], candidates: &[usize]) -> usize {
    let d = |p: &[f32]| p.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum::<f32>();
    candidates
        .iter()
        .copied()
        .min_by(|&a, &b| d(&hand.postures[a].q).total_cmp(&d(&hand.postures[b].q)))
        .unwrap_or(0)
}

/// A planner on `mesh` without the robustness check (that one is asked for per call by
/// [`verify_on`]), so that one distance grid serves screening and verification.
pub fn screening_planner<'a>(hand: &'a Hand, mesh: &'a Mesh, table_z: Option<f32>) -> Result<Planner<'a>> {
    Planner::new(hand, mesh, table_z, PlanParams { robustness: None, ..PlanParams::default() })
}

/// The `predicted` grasps re-ranked by the epsilon of their fingers closed by `planner` (no
/// robustness check: a screening pass several times cheaper than verification): the indices of
/// the best `keep`, ties in predicted order. What `grasp --verify --pool` keeps.
pub fn screen(
    planner: &Planner,
    hand: &Hand,
    predicted: &[Candidate],
    keep: usize,
    known: Option<&[String]>,
) -> Result<Vec<usize>> {
    let v = verify_on(planner, hand, predicted, None, known)?;
    // Grasps the verification would score 0 (not executable) rank after all others.
    let key = |i: usize| if v[i].0.executable() { v[i].0.epsilon } else { 0.0 };
    let mut order: Vec<usize> = (0..predicted.len()).collect();
    order.sort_by(|&x, &y| key(y).total_cmp(&key(x)));
    order.truncate(keep);
    Ok(order)
}

/// Checks predicted grasps with `planner` (its mesh in the world frame, above its table): the
/// predicted configuration's penetration, then the fingers closed from the predicted palm pose
/// (from the nearest `known` posture), epsilon and, with `robust`, the pose-uncertainty check
/// (`None`: quality = epsilon). Returns the re-closed grasp records (same order).
pub fn verify_on(
    planner: &Planner,
    hand: &Hand,
    grasps: &[Candidate],
    robust: Option<&RobustnessParams>,
    known: Option<&[String]>,
) -> Result<Vec<(Verified, Option<GraspRecord>)>> {
    use rayon::prelude::*;
    let known = known_postures(hand, known);
    grasps
        .par_iter()
        .map_init(
            || QualityEvaluator::new(PlanParams::default().friction),
            |eval, &(pose, joints)| -> Result<(Verified, Option<GraspRecord>)> {
                let mut q = joints.to_vec();
                hand.clamp(&mut q);
                let pen = planner.penetration_at(&q, &pose)?;
                let penetration = pen.object.max(pen.table);
                let posture = nearest_posture_among(hand, &q, &known);
                let open = planner.penetration_at(&planner.preshape_posture(&pose, posture), &pose)?;
                let approach_free = open.object.max(open.table) <= 2e-3;
                let (mut admissible, mut path_free) = (false, false);
                let (epsilon, quality, record) = match planner.close_at_posture(&pose, posture)? {
                    Some(closed) => {
                        admissible = planner.admissible(&closed);
                        path_free = planner.approach_is_free(&closed);
                        let mut pg = planner.score_posture(closed, posture, eval)?;
                        if let Some(rp) = robust {
                            let failed = planner.robustness_failures(&pg.closed, rp)?;
                            let ok = !failed.iter().any(|&f| f);
                            pg.robust = Some(ok);
                            pg.failed_shifts = failed;
                            let base = planner.base_quality(pg.epsilon, pg.lift);
                            pg.quality = if ok { base } else { base * rp.factor };
                        }
                        let rec = planner.to_file(std::slice::from_ref(&pg)).grasps.pop();
                        (pg.epsilon, pg.quality, rec)
                    }
                    None => (0.0, 0.0, None),
                };
                let collision_free = penetration <= 2e-3;
                Ok((
                    Verified {
                        epsilon,
                        quality,
                        collision_free,
                        penetration,
                        approach_free,
                        posture,
                        admissible,
                        path_free,
                    },
                    record,
                ))
            },
        )
        .collect()
}

/// The fingers of `grasps` closed by `planner` from the pre-grasp posture (among `known`)
/// nearest each one's joints, at its palm pose (backed off first where the open hand is inside
/// the object, by at most `max_backoff` metres: a proposal that needs more is not near a grasp),
/// without scoring: for each, the record of the closing when it touches the object with at
/// least two fingers and is executable (within the planner's penetration limit, with a
/// free approach path), its `epsilon`, `lift` and `quality` 0 (unscored), else `None`. What
/// `grasp` writes without `--verify`: about 60 % of the cost of [`verify_on`] without
/// robustness, which also computes the wrench space (100 grasps on the demo mug: 0.62 vs 1.0 s).
pub fn close_on(
    planner: &Planner,
    hand: &Hand,
    grasps: &[Candidate],
    known: Option<&[String]>,
    max_backoff: f32,
) -> Result<Vec<Option<GraspRecord>>> {
    use rayon::prelude::*;
    let known = known_postures(hand, known);
    grasps
        .par_iter()
        .map(|&(pose, joints)| -> Result<Option<GraspRecord>> {
            let mut q = joints.to_vec();
            hand.clamp(&mut q);
            let posture = nearest_posture_among(hand, &q, &known);
            let Some(closed) = planner.close_at_posture(&pose, posture)? else { return Ok(None) };
            // A closing that touches with fewer than two fingers (e.g. backed off into the air)
            // cannot hold anything: not a grasp, whatever the network predicted for it.
            let touching = closed.finger_contact.iter().filter(|&&c| c).count();
            if touching < 2
                || closed.backoff > max_backoff
                || !(planner.admissible(&closed) && planner.approach_is_free(&closed))
            {
                return Ok(None);
            }
            let pg = crate::plan::PlannedGrasp {
                closed,
                epsilon: 0.0,
                volume: 0.0,
                lift: 0.0,
                quality: 0.0,
                robust: None,
                failed_shifts: Vec::new(),
                posture,
            };
            let mut rec = planner.to_file(std::slice::from_ref(&pg)).grasps.pop();
            if let Some(r) = rec.as_mut() {
                (r.volume, r.lift) = (None, None);
            }
            Ok(rec)
        })
        .collect()
}

/// Whether a grasp record (its joints at its pose) penetrates the mesh of `planner` and its
/// table by at most 2 mm: how the `grasp --verify` output (fingers closed onto the completed
/// mesh) fares against the TRUE mesh.
pub fn record_collision_free(hand: &Hand, planner: &Planner, record: &GraspRecord) -> Result<bool> {
    let q = hand
        .config_from_map(&record.joints)
        .map_err(|e| PlannerError::invalid("grasp record joints", e.to_string()))?;
    let pen = planner.penetration_at(&q, &record_pose(record))?;
    Ok(pen.object.max(pen.table) <= 2e-3)
}

/// The palm pose of a grasp record.
pub fn record_pose(r: &GraspRecord) -> Pose {
    let rotation = Quat::from_array(r.orientation).normalize();
    Pose::from_parts(Vec3::from_array(r.position), rotation)
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    fn dlr_hand() -> Hand {
        Hand::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hands/dlr_hand2")).unwrap()
    }

    /// Screening keeps the candidate whose fingers close into force closure on the mesh over
    /// a better-ranked one that touches nothing, and verification writes the closed grasp.
    #[test]
    fn screening_prefers_grasps_that_close_on_the_mesh() {
        let hand = dlr_hand();
        let sphere = shapegrasp_geometry::primitives::icosphere(0.04, 3);
        let good = hand.pose_facing(Vec3::ZERO, Vec3::NEG_Z, 0.0, 0.0);
        let far = Pose::from_parts(good.translation + Vec3::new(0.5, 0.0, 0.0), good.rotation);
        let grasps: Vec<Candidate> = vec![(far, &hand.pregrasp), (good, &hand.pregrasp)];
        let planner = screening_planner(&hand, &sphere, None).unwrap();
        let v = verify_on(&planner, &hand, &grasps, None, None).unwrap();
        assert_eq!(v[0].0.epsilon, 0.0, "the far hand touches nothing");
        assert!(v[0].1.as_ref().is_none_or(|r| r.contacts.is_empty()));
        assert!(v[1].0.epsilon > 0.0, "the hand around the sphere closes into force closure");
        let rec = v[1].1.as_ref().unwrap();
        assert!(rec.contacts.len() >= 3 && rec.epsilon == v[1].0.epsilon);
        assert_eq!(screen(&planner, &hand, &grasps, 1, None).unwrap(), vec![1]);
        // The written record is collision-free on the mesh it was closed on.
        assert!(record_collision_free(&hand, &planner, rec).unwrap());
    }

    /// A grasp whose open hand would come up through the table on its approach is not
    /// executable, however well it closes, and screening ranks it after one that is.
    #[test]
    fn a_grasp_approached_through_the_table_is_not_executable() {
        let hand = dlr_hand();
        let mut can = shapegrasp_geometry::primitives::cylinder(0.035, 0.14, 48);
        can.transform(&shapegrasp_geometry::math::Mat4::from_translation(Vec3::new(0.0, 0.0, 0.07)));
        let planner = screening_planner(&hand, &can, Some(0.0)).unwrap();
        let side = hand.pose_facing(Vec3::new(0.0, 0.0, 0.08), Vec3::NEG_X, 0.0, 0.0);
        // From the side and below, rising at 14 degrees: the closed hand clears the table, but
        // 5 cm back along the approach its fingers are in it.
        let rising = Vec3::new(-1.0, 0.0, 0.25).normalize();
        let low = hand.pose_facing(Vec3::new(0.0, 0.0, 0.10), rising, 0.0, 0.0);
        let grasps: Vec<Candidate> = vec![(low, &hand.pregrasp), (side, &hand.pregrasp)];
        let v = verify_on(&planner, &hand, &grasps, None, None).unwrap();
        let (from_below, from_side) = (&v[0].0, &v[1].0);
        assert!(from_below.admissible && from_below.epsilon > 0.0, "{from_below:?}");
        assert!(!from_below.path_free && !from_below.executable(), "{from_below:?}");
        assert!(from_side.executable() && from_side.epsilon > 0.0, "{from_side:?}");
        // By epsilon alone screening would keep the grasp from below.
        assert!(from_below.epsilon > from_side.epsilon, "{from_below:?} {from_side:?}");
        assert_eq!(screen(&planner, &hand, &grasps, 2, None).unwrap(), vec![1, 0]);
    }

    fn nearest_known_posture(hand: &Hand, q: &[f32], known: Option<&[String]>) -> usize {
        nearest_posture_among(hand, q, &known_postures(hand, known))
    }

    #[test]
    fn nearest_posture_recognises_each_pre_grasp() {
        let hand = dlr_hand();
        assert!(hand.postures.len() >= 3, "the DLR hand has a power, a pinch and a tabletop pre-grasp");
        for (i, p) in hand.postures.iter().enumerate() {
            assert_eq!(nearest_known_posture(&hand, &p.q, None), i, "posture {}", p.name);
            // A small perturbation keeps the type.
            let q: Vec<f32> = p.q.iter().map(|x| x + 0.02).collect();
            assert_eq!(nearest_known_posture(&hand, &q, None), i);
        }
        // A model trained on labels of the first two postures never gets the third.
        let known: Vec<String> = hand.postures[..2].iter().map(|p| p.name.clone()).collect();
        let third = &hand.postures[2].q;
        assert!(nearest_known_posture(&hand, third, Some(&known)) < 2);
        assert_eq!(nearest_known_posture(&hand, &hand.postures[1].q, Some(&known)), 1);
        // Unknown names fall back to all postures.
        assert_eq!(nearest_known_posture(&hand, third, Some(&["nothing".to_string()])), 2);
    }
}
