//! Settings with a fixed set of named values (a covariance estimate, a baseline, an E-step, …).
//!
//! Each such enum implements [`Choice`]: the table of its values with the name they go by on
//! the command line, in reports and in JSON, and a one-line description. [`FromStr`] and
//! [`Display`] follow that table, so front ends (the CLI builds its value parsers and `--help`
//! from it) need nothing else.
//!
//! ```
//! use regimewatch::girl::CovarianceKind;
//! use regimewatch::Choice;
//!
//! let kind: CovarianceKind = "authors".parse().unwrap();
//! assert_eq!(kind, CovarianceKind::Authors);
//! assert_eq!(kind.to_string(), "authors");
//! assert!(CovarianceKind::names().any(|n| n == "ledoit-wolf"));
//! assert!("shrunk".parse::<CovarianceKind>().is_err());
//! ```
//!
//! [`FromStr`]: std::str::FromStr
//! [`Display`]: std::fmt::Display

use crate::error::{Error, Result};

/// An enum whose values are chosen by name.
pub trait Choice: Copy + PartialEq + Sized + 'static {
    /// What is being chosen, as error messages name it (e.g. `covariance`).
    const WHAT: &'static str;
    /// Every value with its name and a one-line description, in the order shown to users.
    const CHOICES: &'static [(Self, &'static str, &'static str)];

    /// The name of this value.
    fn name(self) -> &'static str {
        Self::CHOICES
            .iter()
            .find(|(v, _, _)| *v == self)
            .map(|(_, name, _)| *name)
            .expect("every value is in its CHOICES table")
    }

    /// The value of this name (exact spelling); an [`Error::Setting`] listing the names
    /// otherwise.
    fn from_name(name: &str) -> Result<Self> {
        Self::CHOICES
            .iter()
            .find(|(_, n, _)| *n == name)
            .map(|(v, _, _)| *v)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::names().collect();
                Error::setting(Self::WHAT, name, format!("one of {}", names.join(", ")))
            })
    }

    /// Every name, in order.
    fn names() -> impl Iterator<Item = &'static str> {
        Self::CHOICES.iter().map(|(_, name, _)| *name)
    }
}

/// Implements [`Choice`], `Display` and `FromStr` for an enum from its table of values.
macro_rules! choice {
    ($ty:ident, $what:literal, [$($variant:ident => $name:literal: $help:literal),+ $(,)?]) => {
        impl $crate::choice::Choice for $ty {
            const WHAT: &'static str = $what;
            const CHOICES: &'static [(Self, &'static str, &'static str)] =
                &[$(($ty::$variant, $name, $help)),+];
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str($crate::choice::Choice::name(*self))
            }
        }

        impl std::str::FromStr for $ty {
            type Err = $crate::error::Error;

            fn from_str(s: &str) -> $crate::error::Result<Self> {
                <Self as $crate::choice::Choice>::from_name(s)
            }
        }
    };
}
pub(crate) use choice;

// `fit::PolicyKind` is declared in a module being restructured; its table lives here.
choice!(PolicyKind, "policy", [
    Auto => "auto": "Gaussian for continuous actions, softmax for discrete ones",
    Gaussian => "gaussian": "Linear-Gaussian a ~ N(θᵀ[s;1], σ²I)",
    Softmax => "softmax": "Linear softmax π(a|s) ∝ exp(θ_aᵀ[s;1])",
    Mlp => "mlp": "One-hidden-layer perceptron: softmax head (discrete) or Gaussian head (continuous)",
]);
use crate::fit::PolicyKind;

#[cfg(test)]
mod tests {
    use super::Choice;

    /// Every table is complete, names are unique, and parsing inverts printing.
    fn round_trip<T: Choice + std::fmt::Debug + std::str::FromStr + std::fmt::Display>() {
        let names: Vec<&str> = T::names().collect();
        for (i, n) in names.iter().enumerate() {
            assert!(!names[..i].contains(n), "{} named twice: {n}", T::WHAT);
        }
        for &(v, name, _) in T::CHOICES {
            assert_eq!(v.to_string(), name);
            assert_eq!(T::from_name(name).unwrap(), v);
        }
        assert!(T::from_name("no-such-value").is_err());
    }

    #[test]
    fn tables_round_trip() {
        round_trip::<crate::gradient::Baseline>();
        round_trip::<crate::girl::Method>();
        round_trip::<crate::girl::CovarianceKind>();
        round_trip::<crate::fit::PolicyKind>();
        round_trip::<crate::policy::Activation>();
        round_trip::<crate::cluster::em::Likelihood>();
        round_trip::<crate::cluster::em::Init>();
        #[cfg(feature = "transport")]
        round_trip::<crate::transport::FlowControl>();
    }
}
