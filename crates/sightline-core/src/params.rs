//! Parameter sets overridden by name from the command line (`--param NAME=VALUE`),
//! through their serde form, so every documented field is reachable and no list of
//! names has to be kept by hand.

use serde::Serialize;
use serde::de::DeserializeOwned;

/// Why a parameter set could not take its overrides.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// Not `NAME=VALUE`.
    #[error("{0:?}: expected NAME=VALUE")]
    Shape(String),
    /// A name the set does not have.
    #[error("unknown {what} {name:?}")]
    Unknown {
        /// What the set is ("rig parameter").
        what: &'static str,
        /// The name given.
        name: String,
    },
    /// A value that is not JSON.
    #[error("{name}: {text:?} is not a number or array: {reason}")]
    Value {
        /// The parameter.
        name: String,
        /// The value given.
        text: String,
        /// What the JSON parser said.
        reason: String,
    },
    /// A value of the wrong type, or a set that is not an object.
    #[error("{0}")]
    Type(String),
    /// A value out of its range.
    #[error("{name} = {value}: {reason}")]
    Range {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
}

/// `params` with `overrides` (`["name=value", ...]`, values as JSON: numbers, arrays,
/// and names, quoted or bare) applied. An unknown name is an error naming it and `what` ("rig parameter").
pub fn with_overrides<T: Serialize + DeserializeOwned>(
    params: &T,
    overrides: &[String],
    what: &'static str,
) -> Result<T, ParamError> {
    let mut value = serde_json::to_value(params).map_err(|e| ParamError::Type(e.to_string()))?;
    for o in overrides {
        let (key, text) = o.split_once('=').ok_or_else(|| ParamError::Shape(o.clone()))?;
        let key = key.trim();
        let map = value
            .as_object_mut()
            .ok_or_else(|| ParamError::Type("parameters are an object".into()))?;
        if !map.contains_key(key) {
            return Err(ParamError::Unknown { what, name: key.to_owned() });
        }
        // A name (a string-valued parameter) may be given bare: `compass_convention=axis`.
        let parsed: serde_json::Value = match serde_json::from_str(text.trim()) {
            Ok(v) => v,
            Err(_) if map[key].is_string() || map[key].is_null() => {
                serde_json::Value::String(text.trim().to_owned())
            }
            Err(e) => {
                let (name, text, reason) = (key.to_owned(), text.to_owned(), e.to_string());
                return Err(ParamError::Value { name, text, reason });
            }
        };
        map.insert(key.to_owned(), parsed);
    }
    serde_json::from_value(value).map_err(|e| ParamError::Type(e.to_string()))
}

/// A value picked by name from a fixed set — on the command line, in the panel, in JSON
/// — so that the set and its names live with the type, not with each front end.
pub trait Choice: Copy + PartialEq + 'static {
    /// The values offered by name, in order.
    const CHOICES: &'static [Self];

    /// Its name (lower case, as the command line takes it).
    fn name(self) -> &'static str;

    /// The offered value named `name`.
    #[must_use]
    fn from_name(name: &str) -> Option<Self> {
        Self::CHOICES.iter().copied().find(|c| c.name() == name)
    }
}

/// `Choice` and `Display` (the name) for an enum: `choices!(Mode { Raw => "raw", ... })`;
/// variants after a `;` have names but are not offered.
#[macro_export]
macro_rules! choices {
    ($t:ty { $($v:ident => $name:literal),+ $(; $($hv:ident => $hname:literal),+)? $(,)? }) => {
        impl $t {
            /// Its name (on the command line, in the panel, in JSON).
            #[must_use]
            pub fn name(self) -> &'static str {
                match self {
                    $(Self::$v => $name,)+
                    $($(Self::$hv => $hname,)+)?
                }
            }
        }

        impl $crate::params::Choice for $t {
            const CHOICES: &'static [Self] = &[$(Self::$v),+];

            fn name(self) -> &'static str {
                <$t>::name(self)
            }
        }

        impl ::std::fmt::Display for $t {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str(<$t>::name(*self))
            }
        }
    };
}
