//! Allowed ranges of numeric inputs, and a check of every number in a TOML
//! tree against them: one table per input file, shared by the validator,
//! the documentation and its test.

/// The allowed range of one numeric input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limit {
    /// Dotted key (`table.key`; array items take their array's key).
    pub key: &'static str,
    /// Unit as written in the docs ("" for none).
    pub unit: &'static str,
    /// Smallest value allowed (excluded if `min_open`).
    pub min: f64,
    /// Largest value allowed.
    pub max: f64,
    /// True when `min` itself is not allowed.
    pub min_open: bool,
}

impl Limit {
    /// min ≤ v ≤ max.
    pub const fn closed(key: &'static str, unit: &'static str, min: f64, max: f64) -> Self {
        Self { key, unit, min, max, min_open: false }
    }

    /// min < v ≤ max.
    pub const fn above(key: &'static str, unit: &'static str, min: f64, max: f64) -> Self {
        Self { key, unit, min, max, min_open: true }
    }

    /// The range as the docs write it, e.g. "> 0 to 0.1" or "0 to 1".
    pub fn range_text(&self) -> String {
        if self.min_open {
            format!("> {} to {}", number(self.min), number(self.max))
        } else {
            format!("{} to {}", number(self.min), number(self.max))
        }
    }

    /// Ok when `v` is finite and in range; else what is allowed.
    pub fn check(&self, v: f64) -> Result<(), String> {
        let low_ok = if self.min_open { v > self.min } else { v >= self.min };
        if v.is_finite() && low_ok && v <= self.max {
            return Ok(());
        }
        let unit = if self.unit.is_empty() { String::new() } else { format!(" {}", self.unit) };
        Err(format!("{} is out of range; allowed {}{unit}", number(v), self.range_text()))
    }
}

/// A number in the docs' spelling, for messages: 1e6 rather than 1000000,
/// 1e-300 rather than 300 digits.
pub fn number(v: f64) -> String {
    if v.is_finite() && v != 0.0 && (v.abs() >= 1e4 || v.abs() < 1e-2) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Checks every number in `tree` against `limits`, after mapping each
/// dotted key through `alias` (so that several tables can share limits).
/// A number with no limit is an error too: every input has a range.
/// Fails with (key, what is wrong).
pub fn check_tree(
    tree: &toml::Value,
    limits: &[Limit],
    alias: &dyn Fn(&str) -> String,
) -> Result<(), (String, String)> {
    walk(tree, "", &mut |key, v| {
        let lookup = alias(key);
        let limit = limits
            .iter()
            .find(|l| l.key == lookup)
            .ok_or_else(|| (key.to_string(), "no range is defined for this key".to_string()))?;
        limit.check(v).map_err(|m| (key.to_string(), m))
    })
}

/// A failed check: (dotted key, what is wrong).
type Refusal = (String, String);

fn walk(v: &toml::Value, key: &str, f: &mut dyn FnMut(&str, f64) -> Result<(), Refusal>) -> Result<(), Refusal> {
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                let sub = if key.is_empty() { k.clone() } else { format!("{key}.{k}") };
                walk(x, &sub, f)?;
            }
            Ok(())
        }
        toml::Value::Array(a) => a.iter().try_for_each(|x| walk(x, key, f)),
        toml::Value::Integer(i) => f(key, *i as f64),
        toml::Value::Float(x) => f(key, *x),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_number_is_checked_and_an_unlisted_one_is_refused() {
        let limits = [Limit::above("a.x", "Å", 0.0, 10.0), Limit::closed("a.n", "", 1.0, 5.0)];
        let tree: toml::Value = toml::from_str("[a]\nx = [1.0, 2.5]\nn = 3\ns = \"text\"\n").unwrap();
        assert!(check_tree(&tree, &limits, &|k| k.to_string()).is_ok());
        for (text, key) in
            [("[a]\nx = [1.0, 0.0]\nn = 3\n", "a.x"), ("[a]\nx = 1.0\nn = 6\n", "a.n"), ("[a]\ny = 1\n", "a.y")]
        {
            let tree: toml::Value = toml::from_str(text).unwrap();
            assert_eq!(check_tree(&tree, &limits, &|k| k.to_string()).unwrap_err().0, key);
        }
        let e = limits[0].check(f64::NAN).unwrap_err();
        assert!(e.contains("allowed > 0 to 10 Å"), "{e}");
        assert!(limits[0].check(f64::INFINITY).is_err() && limits[0].check(-1.0).is_err());
    }
}
