//! The JSON text of a result, with the guarantee that no number in it was NaN or infinite:
//! serde_json writes those as `null`, which would pass a failed computation off as a missing
//! value. [`to_json_text`] walks the value first and names the field that is not finite.

use std::fmt;

use serde::ser::{self, Serialize};

/// `value` as compact JSON text; an error naming the first non-finite number's path
/// (`solutions[0].od`) instead of writing it as `null`.
pub fn to_json_text<T: Serialize + ?Sized>(value: &T) -> anyhow::Result<String> {
    if let Err(NonFinite(path)) = value.serialize(FiniteCheck {
        path: String::new(),
    }) {
        anyhow::bail!(
            "internal error: the result's {} is not a finite number; nothing was written",
            if path.is_empty() { "value" } else { &path }
        );
    }
    Ok(serde_json::to_string(value)?)
}

/// Where a non-finite number is (or a serialisation error's message).
#[derive(Debug)]
struct NonFinite(String);

impl fmt::Display for NonFinite {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for NonFinite {}

impl ser::Error for NonFinite {
    fn custom<T: fmt::Display>(message: T) -> Self {
        NonFinite(message.to_string())
    }
}

/// A serializer that writes nothing and fails on the first non-finite float.
struct FiniteCheck {
    path: String,
}

impl FiniteCheck {
    fn float(self, value: f64) -> Result<(), NonFinite> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(NonFinite(self.path))
        }
    }
}

/// A compound value's walker: the path so far, the next element's index, and a map's
/// pending key.
struct Compound {
    path: String,
    index: usize,
    key: Option<String>,
}

impl Compound {
    fn element<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), NonFinite> {
        let path = format!("{}[{}]", self.path, self.index);
        self.index += 1;
        value.serialize(FiniteCheck { path })
    }

    fn field<T: Serialize + ?Sized>(&mut self, key: &str, value: &T) -> Result<(), NonFinite> {
        let path = if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.path)
        };
        value.serialize(FiniteCheck { path })
    }
}

impl ser::Serializer for FiniteCheck {
    type Ok = ();
    type Error = NonFinite;
    type SerializeSeq = Compound;
    type SerializeTuple = Compound;
    type SerializeTupleStruct = Compound;
    type SerializeTupleVariant = Compound;
    type SerializeMap = Compound;
    type SerializeStruct = Compound;
    type SerializeStructVariant = Compound;

    fn serialize_bool(self, _: bool) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_i8(self, _: i8) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_i16(self, _: i16) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_i32(self, _: i32) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_i64(self, _: i64) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_u8(self, _: u8) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_u16(self, _: u16) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_u32(self, _: u32) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_u64(self, _: u64) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_f32(self, value: f32) -> Result<(), NonFinite> {
        self.float(f64::from(value))
    }
    fn serialize_f64(self, value: f64) -> Result<(), NonFinite> {
        self.float(value)
    }
    fn serialize_char(self, _: char) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_str(self, _: &str) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_none(self) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Result<(), NonFinite> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
    ) -> Result<(), NonFinite> {
        Ok(())
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<(), NonFinite> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        value: &T,
    ) -> Result<(), NonFinite> {
        Compound {
            path: self.path,
            index: 0,
            key: None,
        }
        .field(variant, value)
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Compound, NonFinite> {
        Ok(Compound {
            path: self.path,
            index: 0,
            key: None,
        })
    }
    fn serialize_tuple(self, _: usize) -> Result<Compound, NonFinite> {
        self.serialize_seq(None)
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Compound, NonFinite> {
        self.serialize_seq(None)
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Compound, NonFinite> {
        self.serialize_seq(None)
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Compound, NonFinite> {
        self.serialize_seq(None)
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Compound, NonFinite> {
        self.serialize_seq(None)
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Compound, NonFinite> {
        self.serialize_seq(None)
    }
}

/// The sequence-like walkers: each element under the next index.
macro_rules! elements {
    ($($trait:ident :: $method:ident),*) => {$(
        impl ser::$trait for Compound {
            type Ok = ();
            type Error = NonFinite;
            fn $method<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), NonFinite> {
                self.element(value)
            }
            fn end(self) -> Result<(), NonFinite> {
                Ok(())
            }
        }
    )*};
}

elements!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field,
    SerializeTupleVariant::serialize_field
);

impl ser::SerializeMap for Compound {
    type Ok = ();
    type Error = NonFinite;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, key: &T) -> Result<(), NonFinite> {
        // The key's text names the next value; keys hold no floats worth checking.
        let text = serde_json::to_value(key)
            .ok()
            .map(|v| v.as_str().map_or_else(|| v.to_string(), str::to_string))
            .unwrap_or_default();
        self.key = Some(text);
        Ok(())
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), NonFinite> {
        let key = self.key.take().unwrap_or_default();
        self.field(&key, value)
    }
    fn end(self) -> Result<(), NonFinite> {
        Ok(())
    }
}

/// The struct-like walkers: each field under its name.
macro_rules! fields {
    ($($trait:ident),*) => {$(
        impl ser::$trait for Compound {
            type Ok = ();
            type Error = NonFinite;
            fn serialize_field<T: Serialize + ?Sized>(
                &mut self,
                key: &'static str,
                value: &T,
            ) -> Result<(), NonFinite> {
                self.field(key, value)
            }
            fn end(self) -> Result<(), NonFinite> {
                Ok(())
            }
        }
    )*};
}

fields!(SerializeStruct, SerializeStructVariant);

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;
    use std::collections::BTreeMap;

    #[derive(serde::Serialize)]
    struct Solution {
        cd: f64,
        od: Option<f64>,
        path: Vec<[f64; 2]>,
    }

    #[test]
    fn finite_values_are_written_as_serde_json_writes_them() {
        let value = json!({"a": [1.5, 2, null], "b": {"c": "text"}});
        assert_eq!(
            to_json_text(&value).unwrap(),
            serde_json::to_string(&value).unwrap()
        );
        let solutions = vec![Solution {
            cd: 0.1,
            od: None,
            path: vec![[0.0, 1.0]],
        }];
        assert_eq!(
            to_json_text(&solutions).unwrap(),
            r#"[{"cd":0.1,"od":null,"path":[[0.0,1.0]]}]"#
        );
    }

    #[test]
    fn a_non_finite_number_is_an_error_naming_its_path() {
        let message = |value: &dyn erased::Check| value.check().unwrap_err().to_string();
        let solutions = vec![
            Solution {
                cd: 0.1,
                od: Some(0.2),
                path: vec![],
            },
            Solution {
                cd: 0.1,
                od: Some(0.2),
                path: vec![[0.0, 1.0], [f64::NAN, 0.0]],
            },
        ];
        assert!(message(&solutions).contains("[1].path[1][0] is not a finite number"));
        let od = vec![Solution {
            cd: 0.0,
            od: Some(f64::INFINITY),
            path: vec![],
        }];
        assert!(message(&od).contains("[0].od is not"));
        let mut map = BTreeMap::new();
        map.insert("timings", vec![1.0, f64::NEG_INFINITY]);
        assert!(message(&map).contains("timings[1] is not"));
        assert!(message(&f32::NAN).contains("the result's value is not"));
    }

    /// Lets the test pass values of different types through one closure.
    mod erased {
        pub trait Check {
            fn check(&self) -> anyhow::Result<String>;
        }
        impl<T: serde::Serialize> Check for T {
            fn check(&self) -> anyhow::Result<String> {
                super::to_json_text(self)
            }
        }
    }
}
