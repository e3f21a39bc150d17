//! Flag groups shared by several subcommands (flattened into each), the value parsers that
//! refuse unusable numbers at parse time, and the failure policy of long jobs.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
pub use shapegrasp::args::{finite, fraction, non_negative, positive, positive_f64, probability, resolution};
use shapegrasp::data::{JobSummary, Shard};

/// The hand.
#[derive(Args, Debug, Clone)]
pub struct HandArgs {
    /// The hand: a directory with hand.json (or one URDF), a sidecar .json, a .urdf, or a name
    /// looked for in $SHAPEGRASP_HOME/hands and the built-in hands (default: dlr_hand2).
    #[arg(long, value_name = "HAND")]
    pub hand: Option<PathBuf>,
}

/// Carving the space the depth image proves empty out of the completion.
#[derive(Args, Debug, Clone)]
pub struct CarveArgs {
    /// Carve the space the depth image proves empty (in front of the nearest reading of the
    /// 3x3 pixels each point projects to), and the space below the table, out of the completion,
    /// this many metres short of the observed surface.
    #[arg(long, default_value_t = shapegrasp::DEFAULT_CARVE_MARGIN, value_parser = non_negative, value_name = "M")]
    pub carve_margin: f32,
    /// The network's completion as it is, nothing carved (overrides --carve-margin).
    #[arg(long)]
    pub no_carve: bool,
}

impl CarveArgs {
    /// The margin, `None` with `--no-carve`.
    pub fn margin(&self) -> Option<f32> {
        (!self.no_carve).then_some(self.carve_margin)
    }
}

/// Carving the seen free space out of the completion the grasps are planned on (off by default:
/// it made better completions, not grasps that lift more often; docs/RESULTS.md, session 15).
#[derive(Args, Debug, Clone)]
pub struct GraspCarveArgs {
    /// Carve the space the depth image proves empty, and the space below the table, out of the
    /// completed mesh the grasps are closed and verified on, this many metres short of the
    /// observed surface (`complete` uses 0.002 by default); default: not carved.
    #[arg(long, value_parser = non_negative, value_name = "M")]
    pub carve_margin: Option<f32>,
}

/// Sharding of a long job over processes, and its failure policy.
#[derive(Args, Debug, Clone)]
pub struct ShardArgs {
    #[command(flatten)]
    pub shard: Shard,
    #[command(flatten)]
    pub keep: KeepGoing,
}

/// The failure policy of a long job.
#[derive(Args, Debug, Clone)]
pub struct KeepGoing {
    /// Exit successfully even when some objects failed (they are listed; the others are kept).
    #[arg(long)]
    pub keep_going: bool,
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
