//! Parameter sets overridden by name from the command line (`--param NAME=VALUE`),
//! through their serde form, so every documented field is reachable and no list of
//! names has to be kept by hand.

use serde::Serialize;
use serde::de::DeserializeOwned;

/// `params` with `overrides` (`["name=value", ...]`, values as JSON: numbers, arrays)
/// applied. An unknown name is an error naming it and `what` ("rig parameter").
pub fn with_overrides<T: Serialize + DeserializeOwned>(
    params: &T,
    overrides: &[String],
    what: &str,
) -> Result<T, String> {
    let mut value = serde_json::to_value(params).map_err(|e| e.to_string())?;
    for o in overrides {
        let (key, text) = o
            .split_once('=')
            .ok_or_else(|| format!("{o:?}: expected NAME=VALUE"))?;
        let key = key.trim();
        let map = value.as_object_mut().ok_or("parameters are an object")?;
        if !map.contains_key(key) {
            return Err(format!("unknown {what} {key:?}"));
        }
        let parsed: serde_json::Value = serde_json::from_str(text.trim())
            .map_err(|e| format!("{key}: {text:?} is not a number or array: {e}"))?;
        map.insert(key.to_owned(), parsed);
    }
    serde_json::from_value(value).map_err(|e| e.to_string())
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
