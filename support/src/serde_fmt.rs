//! How a few CSV fields are written, as serde `serialize_with`/`with` functions, so that a
//! row struct derived with serde writes the same text as the files garla has always written:
//! seconds with three decimals, curve points with six, floats in Rust's shortest `Display`
//! form (`5`, not `5.0`), and flags as `1`/`0`.

use std::fmt::Display;

use serde::{Deserialize, Deserializer, Serializer};

/// A value with three decimals (`1.500`).
pub fn fixed3<S: Serializer>(value: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(&format_args!("{value:.3}"))
}

/// A value with six decimals (`0.250000`).
pub fn fixed6<S: Serializer>(value: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(&format_args!("{value:.6}"))
}

/// A value in its `Display` form (for floats: the shortest that reads back, `5` for 5.0).
pub fn display<T: Display, S: Serializer>(value: &T, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(value)
}

/// An optional value in its `Display` form, nothing for `None`.
pub fn display_opt<T: Display, S: Serializer>(value: &Option<T>, s: S) -> Result<S::Ok, S::Error> {
    match value {
        Some(v) => s.collect_str(v),
        None => s.serialize_none(),
    }
}

/// A flag written as `1` or `0` (and read back from them).
pub mod bool_digit {
    use super::*;

    /// `1` for true, `0` for false.
    pub fn serialize<S: Serializer>(value: &bool, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(u8::from(*value))
    }

    /// `1` is true, `0` false; anything else is an error naming it.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<bool, D::Error> {
        match u8::deserialize(d)? {
            0 => Ok(false),
            1 => Ok(true),
            other => Err(serde::de::Error::custom(format!(
                "a flag must be 0 or 1, not {other}"
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Serialize, Deserialize)]
    struct Row {
        #[serde(with = "super::bool_digit")]
        flag: bool,
        #[serde(serialize_with = "super::fixed3")]
        seconds: f64,
        #[serde(serialize_with = "super::fixed6")]
        mean: f64,
        #[serde(serialize_with = "super::display")]
        weight: f32,
        #[serde(serialize_with = "super::display_opt")]
        threshold: Option<f32>,
    }

    #[test]
    fn fields_are_written_as_the_logs_always_were_and_flags_read_back() {
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(vec![]);
        for threshold in [Some(0.25), None] {
            w.serialize(Row {
                flag: threshold.is_some(),
                seconds: 1.5,
                mean: 0.25,
                weight: 5.0,
                threshold,
            })
            .unwrap();
        }
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text, "1,1.500,0.250000,5,0.25\n0,1.500,0.250000,5,\n");
        let mut r = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader("1,1.5,0.25,5,\n2,1,1,1,\n".as_bytes());
        let rows: Vec<Result<Row, _>> = r.deserialize().collect();
        assert!(rows[0].as_ref().unwrap().flag);
        let err = rows[1].as_ref().err().unwrap().to_string();
        assert!(err.contains("0 or 1, not 2"), "{err}");
    }
}
