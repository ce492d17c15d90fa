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
