//! The leaves of a JSON document under dotted keys (`model.trunk.base_width`): the one walk
//! behind a run config's flattened form (`TrainConfig::flatten`) and the range checks of
//! `limits.rs`.

use serde_json::Value;

/// Calls `leaf(key, value)` for every value under `value` that is not an object, in
/// document order; keys join the object keys from `prefix` with `.` (no leading dot when
/// `prefix` is empty). Arrays are leaves: the caller decides whether to look inside.
pub fn for_each_leaf<'a>(prefix: &str, value: &'a Value, leaf: &mut impl FnMut(String, &'a Value)) {
    match value {
        Value::Object(map) => {
            for (k, v) in map {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                for_each_leaf(&key, v, leaf);
            }
        }
        other => leaf(prefix.to_string(), other),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_dotted_paths_and_arrays_stay_whole() {
        let doc = serde_json::json!({"a": {"b": 1, "c": {"d": "x"}}, "e": [1, 2], "f": null});
        let mut seen = Vec::new();
        for_each_leaf("", &doc, &mut |k, v| seen.push((k, v.to_string())));
        // a, e, f: alphabetical and document order alike, whichever order the map keeps.
        let expected = [
            ("a.b", "1"),
            ("a.c.d", "\"x\""),
            ("e", "[1,2]"),
            ("f", "null"),
        ];
        assert_eq!(seen, expected.map(|(k, v)| (k.to_string(), v.to_string())));
        let mut under = Vec::new();
        for_each_leaf("top", &serde_json::json!({"k": true}), &mut |k, _| {
            under.push(k)
        });
        assert_eq!(under, ["top.k"]);
    }
}
