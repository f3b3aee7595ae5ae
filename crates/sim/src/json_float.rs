//! `#[serde(with = "crate::json_float")]`: an f64 that JSON can carry whatever its value.
//!
//! JSON has no NaN or infinity (serde_json writes both as `null`). Finite values are
//! written as numbers, exactly as without this module; NaN, +∞ and −∞ as the strings
//! `"NaN"`, `"inf"` and `"-inf"`. Reading accepts those, numbers, and `null` (as NaN,
//! what older files hold).

use std::fmt;

use serde::de::{self, Visitor};
use serde::{Deserializer, Serializer};

/// Writes `v` (a number, or `"NaN"`, `"inf"`, `"-inf"`).
pub fn serialize<S: Serializer>(v: &f64, serializer: S) -> Result<S::Ok, S::Error> {
    if v.is_finite() {
        serializer.serialize_f64(*v)
    } else if v.is_nan() {
        serializer.serialize_str("NaN")
    } else if *v > 0.0 {
        serializer.serialize_str("inf")
    } else {
        serializer.serialize_str("-inf")
    }
}

/// Reads what [`serialize`] writes (and `null` as NaN).
pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<f64, D::Error> {
    deserializer.deserialize_any(FloatVisitor)
}

struct FloatVisitor;

impl Visitor<'_> for FloatVisitor {
    type Value = f64;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a number, \"NaN\", \"inf\" or \"-inf\"")
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
        Ok(v)
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
        Ok(v as f64)
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
        Ok(v as f64)
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
        match v {
            "NaN" => Ok(f64::NAN),
            "inf" => Ok(f64::INFINITY),
            "-inf" => Ok(f64::NEG_INFINITY),
            other => Err(E::invalid_value(de::Unexpected::Str(other), &self)),
        }
    }

    fn visit_unit<E: de::Error>(self) -> Result<f64, E> {
        Ok(f64::NAN)
    }

    fn visit_none<E: de::Error>(self) -> Result<f64, E> {
        Ok(f64::NAN)
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Serialize, Deserialize)]
    struct Holder {
        #[serde(with = "super")]
        x: f64,
    }

    fn json(x: f64) -> String {
        serde_json::to_string(&Holder { x }).unwrap()
    }

    fn back(text: &str) -> f64 {
        serde_json::from_str::<Holder>(text).unwrap().x
    }

    #[test]
    fn nan_and_infinities_are_told_apart_and_read_back() {
        assert_eq!(json(f64::NAN), r#"{"x":"NaN"}"#);
        assert_eq!(json(f64::INFINITY), r#"{"x":"inf"}"#);
        assert_eq!(json(f64::NEG_INFINITY), r#"{"x":"-inf"}"#);
        assert!(back(&json(f64::NAN)).is_nan());
        assert_eq!(back(&json(f64::INFINITY)), f64::INFINITY);
        assert_eq!(back(&json(f64::NEG_INFINITY)), f64::NEG_INFINITY);
        assert!(back(r#"{"x":null}"#).is_nan());
        assert!(serde_json::from_str::<Holder>(r#"{"x":"big"}"#).is_err());
    }

    #[test]
    fn finite_values_are_written_as_plain_numbers() {
        assert_eq!(json(0.1), r#"{"x":0.1}"#);
        assert_eq!(
            json(0.1),
            serde_json::to_string(&serde_json::json!({"x": 0.1})).unwrap()
        );
        assert_eq!(back(&json(-2.5e-300)), -2.5e-300);
        assert_eq!(back(r#"{"x":3}"#), 3.0);
    }
}
