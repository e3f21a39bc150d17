//! Flag groups shared by several subcommands (flattened into each), the value parsers that
//! refuse unusable numbers at parse time, and the failure policy of long jobs.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use shapegrasp::ModelPaths;
use shapegrasp::data::{JobSummary, Shard};

/// The models of the grasp pipeline. Each is a model directory, or a name (`grasp-cpu`) looked
/// for in $SHAPEGRASP_HOME/models and then among the models built into the program.
#[derive(Args, Debug, Clone)]
pub struct ModelArgs {
    /// Completion model (default: the shipped completion-cpu).
    #[arg(long, value_name = "MODEL")]
    pub completion: Option<PathBuf>,
    /// Grasp model: config.json, meta.json, stage1.bpk, stage2.bpk (default: the shipped
    /// grasp-cpu).
    #[arg(long, value_name = "MODEL")]
    pub model: Option<PathBuf>,
}

impl ModelArgs {
    /// The facade's model paths, with `hand`.
    pub fn paths(&self, hand: &HandArgs) -> ModelPaths {
        ModelPaths { completion: self.completion.clone(), grasp: self.model.clone(), hand: hand.hand.clone() }
    }
}

/// The hand.
#[derive(Args, Debug, Clone)]
pub struct HandArgs {
    /// The hand: a directory with hand.json (or one URDF), a sidecar .json, a .urdf, or a name
    /// looked for in $SHAPEGRASP_HOME/hands and the built-in hands (default: dlr_hand2).
    #[arg(long, value_name = "HAND")]
    pub hand: Option<PathBuf>,
}

/// Sharding of a long job over processes.
#[derive(Args, Debug, Clone)]
pub struct ShardArgs {
    /// This process's shard (0-based); object i belongs to shard i % num-shards.
    #[arg(long, default_value_t = 0)]
    pub shard: usize,
    /// Number of shards.
    #[arg(long, default_value_t = 1, value_parser = positive)]
    pub num_shards: usize,
    /// Exit successfully even when some objects failed (they are listed; the others are kept).
    #[arg(long)]
    pub keep_going: bool,
}

impl ShardArgs {
    /// The facade's shard.
    pub fn shard(&self) -> Shard {
        Shard { index: self.shard, count: self.num_shards }
    }
}

/// The failure policy of long jobs: every failed item is listed on stderr after the summary;
/// any failure makes the command fail unless `keep_going`.
pub fn failure_policy(failures: &[(String, String)], total: usize, keep_going: bool) -> Result<()> {
    for (id, reason) in failures {
        eprintln!("  failed {id}: {reason}");
    }
    match failures.first() {
        Some((id, reason)) if !keep_going => bail!(
            "{} of {total} objects failed (first {id}: {reason}); --keep-going accepts the others",
            failures.len()
        ),
        _ => Ok(()),
    }
}

/// [`failure_policy`] for a job summary.
pub fn job_policy(s: &JobSummary, keep_going: bool) -> Result<()> {
    failure_policy(&s.failures, s.done + s.skipped + s.failures.len(), keep_going)
}

/// A value of type `T` for which `ok` holds, or the error "`s` is not `what`".
fn checked<T: std::str::FromStr>(s: &str, ok: impl Fn(&T) -> bool, what: &str) -> Result<T, String> {
    s.parse::<T>().ok().filter(|x| ok(x)).ok_or_else(|| format!("{s:?} is not {what}"))
}

/// A number of at least 1.
pub fn positive(s: &str) -> Result<usize, String> {
    checked(s, |&n| n >= 1, "a whole number of at least 1")
}

/// A mesh extraction resolution (MISE from a 16..31 coarse grid, doubled): 8..=1024.
pub fn resolution(s: &str) -> Result<usize, String> {
    checked(s, |n| (8..=1024).contains(n), "a resolution from 8 to 1024")
}

/// A probability strictly between 0 and 1.
pub fn probability(s: &str) -> Result<f32, String> {
    checked(s, |&p| p > 0.0 && p < 1.0, "a probability strictly between 0 and 1")
}

/// A finite number of at least 0.
pub fn non_negative(s: &str) -> Result<f32, String> {
    checked(s, |&x: &f32| x.is_finite() && x >= 0.0, "a finite number of at least 0")
}

/// A finite number above 0.
pub fn positive_f32(s: &str) -> Result<f32, String> {
    checked(s, |&x: &f32| x.is_finite() && x > 0.0, "a finite number above 0")
}

/// A finite number.
pub fn finite(s: &str) -> Result<f32, String> {
    checked(s, |x: &f32| x.is_finite(), "a finite number")
}

/// A finite number above 0 (f64).
pub fn positive_f64(s: &str) -> Result<f64, String> {
    checked(s, |&x: &f64| x.is_finite() && x > 0.0, "a finite number above 0")
}

/// A fraction from 0 to 1 (f64).
pub fn fraction(s: &str) -> Result<f64, String> {
    checked(s, |x| (0.0..=1.0).contains(x), "a number from 0 to 1")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parsers_refuse_what_would_fail_later() {
        assert!(non_negative("nan").is_err() && non_negative("-1").is_err() && non_negative("inf").is_err());
        assert_eq!(non_negative("0.02"), Ok(0.02));
        assert!(probability("2").is_err() && probability("0").is_err() && probability("nan").is_err());
        assert_eq!(probability("0.5"), Ok(0.5));
        assert!(resolution("1").is_err() && resolution("2000").is_err());
        assert_eq!(resolution("64"), Ok(64));
        assert!(positive("0").is_err() && positive("x").is_err());
        assert!(fraction("1.5").is_err());
    }

    #[test]
    fn failures_fail_the_job_unless_kept_going() {
        let f = vec![("a".to_string(), "bad mesh".to_string())];
        let e = failure_policy(&f, 3, false).unwrap_err().to_string();
        assert!(e.starts_with("1 of 3 objects failed (first a: bad mesh)"), "{e}");
        assert!(failure_policy(&f, 3, true).is_ok());
        assert!(failure_policy(&[], 3, false).is_ok());
    }
}
