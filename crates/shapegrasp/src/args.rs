//! Value parsers for numbers given as text (command-line flags): each refuses what would fail
//! later (a NaN shift, a probability of 2, a resolution of 1) with a one-line reason. Used by the
//! options' `clap` derives (feature `clap`) and by the CLI.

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
