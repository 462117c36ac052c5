//! A stream's declaration: its dimensions (and discount), declared once as iceoryx2 service
//! attributes by whoever creates the service, and checked by every producer and consumer that
//! opens it.

use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeSet, AttributeValue};
use serde::{Deserialize, Serialize};

use crate::data::{ActionSpace, Dataset};
use crate::error::{Error, Result};

const KEY_FORMAT: &str = "regimewatch.format";
const KEY_STATE_DIM: &str = "regimewatch.state_dim";
const KEY_ACTIONS: &str = "regimewatch.actions";
const KEY_FEATURES: &str = "regimewatch.n_features";
const KEY_GAMMA: &str = "regimewatch.gamma";
/// Optional: the reward features' names, a JSON array of strings (iceoryx2 allows 8 attributes
/// of at most 256 bytes each, so one attribute holds them all).
const KEY_FEATURE_NAMES: &str = "regimewatch.feature_names";
/// The longest attribute value iceoryx2 stores.
pub const MAX_ATTRIBUTE_BYTES: usize = 256;
/// Version of the wire format ([`crate::transport::payload`]).
pub const FORMAT: &str = "1";

/// What every sample of a stream has: state dimension ds, action space, number of reward
/// features q, and the discount γ the episodes are to be read with.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StreamDecl {
    pub state_dim: usize,
    pub actions: ActionSpace,
    pub n_features: usize,
    pub gamma: f64,
}

impl StreamDecl {
    /// The declaration of a dataset's stream.
    pub fn of(dataset: &Dataset) -> Self {
        StreamDecl {
            state_dim: dataset.state_dim(),
            actions: dataset.action_space(),
            n_features: dataset.n_features(),
            gamma: dataset.gamma,
        }
    }

    /// Values per action on the wire: `dim` for continuous actions, 1 for a discrete index.
    pub fn action_width(&self) -> usize {
        match self.actions {
            ActionSpace::Continuous { dim } => dim,
            ActionSpace::Discrete { .. } => 1,
        }
    }

    /// Values per step on the wire: ds + da + q.
    pub fn width(&self) -> usize {
        self.state_dim + self.action_width() + self.n_features
    }

    /// Human summary, e.g. `ds=3, actions continuous(1), q=2, gamma=0.99`.
    pub fn describe(&self) -> String {
        let actions = match self.actions {
            ActionSpace::Continuous { dim } => format!("continuous({dim})"),
            ActionSpace::Discrete { n_actions } => format!("discrete({n_actions})"),
        };
        format!(
            "ds={}, actions {actions}, q={}, gamma={}",
            self.state_dim, self.n_features, self.gamma
        )
    }

    /// Fails with a clear message when `found` (what `who` has) differs from this declaration of
    /// `service`.
    pub fn check(&self, service: &str, found: &StreamDecl, who: &str) -> Result<()> {
        if self == found {
            Ok(())
        } else {
            Err(Error::Invalid(format!(
                "dimension mismatch on stream '{service}': the stream declares {} but {who} has {}",
                self.describe(),
                found.describe()
            )))
        }
    }

    /// The service attributes that declare this stream.
    pub fn to_attributes(&self) -> Result<AttributeSpecifier> {
        self.to_attributes_named(&[])
    }

    /// The service attributes that declare this stream and its reward features' names: none,
    /// or one per feature, at most [`MAX_ATTRIBUTE_BYTES`] as a JSON array (see
    /// [`StreamDecl::declarable_names`]). Names are optional: a consumer that finds none calls
    /// the features ω1 … ωq.
    pub fn to_attributes_named(&self, feature_names: &[String]) -> Result<AttributeSpecifier> {
        let mut spec = self.dimension_attributes()?;
        if feature_names.is_empty() {
            return Ok(spec);
        }
        let json = self.declarable_names(feature_names).ok_or_else(|| {
            Error::Invalid(format!(
                "cannot declare the feature names {feature_names:?}: expected {} name(s) taking at \
                 most {MAX_ATTRIBUTE_BYTES} bytes as a JSON array",
                self.n_features
            ))
        })?;
        spec = spec
            .define(&key(KEY_FEATURE_NAMES)?, &value(&json)?)
            .map_err(|e| Error::Transport(format!("cannot declare the feature names: {e:?}")))?;
        Ok(spec)
    }

    /// The names as the attribute declares them (a JSON array), when there is one per feature
    /// and they fit in an attribute.
    pub fn declarable_names(&self, feature_names: &[String]) -> Option<String> {
        let json = serde_json::to_string(feature_names).ok()?;
        (feature_names.len() == self.n_features && json.len() <= MAX_ATTRIBUTE_BYTES)
            .then_some(json)
    }

    /// The reward features' names a service declares (empty when it declares none, or when
    /// what it declares is not one name per feature).
    pub fn feature_names(&self, attrs: &AttributeSet) -> Vec<String> {
        let names: Vec<String> = key(KEY_FEATURE_NAMES)
            .ok()
            .and_then(|k| attrs.key_value(&k, 0).map(|v| v.to_string()))
            .and_then(|v| serde_json::from_str(&v).ok())
            .unwrap_or_default();
        if names.len() == self.n_features {
            names
        } else {
            Vec::new()
        }
    }

    /// The dimension attributes as (key, value) text, in the order they are declared: what
    /// another producer (e.g. `examples/python/feed.py`, through `regimewatch export`) must
    /// declare, byte for byte.
    pub fn dimension_attribute_values(&self) -> [(&'static str, String); 5] {
        let actions = match self.actions {
            ActionSpace::Continuous { dim } => format!("continuous:{dim}"),
            ActionSpace::Discrete { n_actions } => format!("discrete:{n_actions}"),
        };
        [
            (KEY_FORMAT, FORMAT.to_string()),
            (KEY_STATE_DIM, self.state_dim.to_string()),
            (KEY_ACTIONS, actions),
            (KEY_FEATURES, self.n_features.to_string()),
            (KEY_GAMMA, format!("{}", self.gamma)),
        ]
    }

    /// Every attribute [`StreamDecl::to_attributes_named`] declares, as (key, value) text: the
    /// dimensions, and the feature names when they are declarable (otherwise left out, as
    /// `feed` leaves them out).
    pub fn attribute_values(&self, feature_names: &[String]) -> Vec<(&'static str, String)> {
        let mut out = self.dimension_attribute_values().to_vec();
        if let Some(json) = self.declarable_names(feature_names) {
            out.push((KEY_FEATURE_NAMES, json));
        }
        out
    }

    fn dimension_attributes(&self) -> Result<AttributeSpecifier> {
        let mut spec = AttributeSpecifier::new();
        for (k, v) in self.dimension_attribute_values() {
            spec = spec
                .define(&key(k)?, &value(&v)?)
                .map_err(|e| Error::Transport(format!("cannot declare attribute {k}: {e:?}")))?;
        }
        Ok(spec)
    }

    /// Reads the declaration from a service's attributes; a service that is not a regimewatch
    /// stream (or of another format version) is a clear error.
    pub fn from_attributes(service: &str, attrs: &AttributeSet) -> Result<Self> {
        let get = |k: &str| -> Result<String> {
            let v = attrs.key_value(&key(k)?, 0).ok_or_else(|| {
                Error::Invalid(format!(
                    "service '{service}' declares no attribute {k}: it is not a regimewatch stream"
                ))
            })?;
            Ok(v.to_string())
        };
        let format = get(KEY_FORMAT)?;
        if format != FORMAT {
            return Err(Error::Invalid(format!(
                "service '{service}' uses stream format {format}, this build reads format {FORMAT}"
            )));
        }
        let bad = |k: &str, v: &str, expected: &str| {
            Error::Invalid(format!(
                "service '{service}' attribute {k} = {v:?}, expected {expected}"
            ))
        };
        let int = |k: &str| -> Result<usize> {
            let v = get(k)?;
            v.parse().map_err(|_| bad(k, &v, "a non-negative integer"))
        };
        let actions = get(KEY_ACTIONS)?;
        let actions = match actions.split_once(':') {
            Some(("continuous", d)) => ActionSpace::Continuous {
                dim: d
                    .parse()
                    .map_err(|_| bad(KEY_ACTIONS, &actions, "continuous:<dim>"))?,
            },
            Some(("discrete", n)) => ActionSpace::Discrete {
                n_actions: n
                    .parse()
                    .map_err(|_| bad(KEY_ACTIONS, &actions, "discrete:<n_actions>"))?,
            },
            _ => {
                return Err(bad(
                    KEY_ACTIONS,
                    &actions,
                    "continuous:<dim> or discrete:<n>",
                ))
            }
        };
        let gamma = get(KEY_GAMMA)?;
        Ok(StreamDecl {
            state_dim: int(KEY_STATE_DIM)?,
            actions,
            n_features: int(KEY_FEATURES)?,
            gamma: gamma
                .parse()
                .map_err(|_| bad(KEY_GAMMA, &gamma, "a number"))?,
        })
    }
}

fn key(k: &str) -> Result<AttributeKey> {
    AttributeKey::try_from(k).map_err(|e| Error::Transport(format!("attribute key {k}: {e:?}")))
}

fn value(v: &str) -> Result<AttributeValue> {
    AttributeValue::try_from(v).map_err(|e| Error::Transport(format!("attribute value {v}: {e:?}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mismatch_names_both_sides() {
        let a = StreamDecl {
            state_dim: 3,
            actions: ActionSpace::Continuous { dim: 1 },
            n_features: 2,
            gamma: 0.99,
        };
        let b = StreamDecl { state_dim: 4, ..a };
        assert!(a.check("s", &a, "the dataset").is_ok());
        let err = a.check("s", &b, "the dataset").unwrap_err().to_string();
        assert!(
            err.contains("declares ds=3") && err.contains("dataset has ds=4"),
            "{err}"
        );
        assert_eq!(a.width(), 6);
    }

    #[test]
    fn feature_names_ride_in_one_attribute_in_order() {
        let d = StreamDecl {
            state_dim: 3,
            actions: ActionSpace::Continuous { dim: 1 },
            n_features: 3,
            gamma: 0.99,
        };
        let names: Vec<String> = ["supply_shortfall", "flood", "drought"]
            .map(String::from)
            .to_vec();
        let spec = d.to_attributes_named(&names).unwrap();
        assert_eq!(d.feature_names(spec.attributes()), names, "order kept");
        assert_eq!(
            StreamDecl::from_attributes("s", spec.attributes()).unwrap(),
            d
        );
        // none declared: none read
        let plain = d.to_attributes().unwrap();
        assert!(d.feature_names(plain.attributes()).is_empty());
        // the wrong count, or too long for an attribute: refused, with the limit named
        assert!(d.declarable_names(&names[..2]).is_none());
        let long = vec!["x".repeat(200), "y".repeat(60), "z".into()];
        let err = d.to_attributes_named(&long).err().unwrap().to_string();
        assert!(err.contains("256 bytes"), "{err}");
    }
}
