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
        impl $crate::base::choice::Choice for $ty {
            const WHAT: &'static str = $what;
            const CHOICES: &'static [(Self, &'static str, &'static str)] =
                &[$(($ty::$variant, $name, $help)),+];
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str($crate::base::choice::Choice::name(*self))
            }
        }

        impl std::str::FromStr for $ty {
            type Err = $crate::error::Error;

            fn from_str(s: &str) -> $crate::error::Result<Self> {
                <Self as $crate::base::choice::Choice>::from_name(s)
            }
        }
    };
}
pub(crate) use choice;
