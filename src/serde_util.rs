//! Serde helpers shared by the config types and the metrics record.

/// Serialises an `f32` as the `f64` with the same shortest decimal form, so a
/// resolved config shows `0.99` rather than `0.9900000095367432` (the exact
/// widened value). Reading it back gives the same `f32`.
pub(crate) fn f32_short<S: serde::Serializer>(x: &f32, s: S) -> Result<S::Ok, S::Error> {
    // `f32` Display is the shortest string that round-trips; it always parses as f64.
    s.serialize_f64(x.to_string().parse::<f64>().unwrap_or(*x as f64))
}

use serde::de::{
    self, DeserializeSeed, Deserializer, IntoDeserializer, MapAccess, SeqAccess, Visitor,
};
use serde_json::Value;

/// Parses JSON written by serde_json from records with `f64`/`f32` fields
/// that may be non-finite: serde_json writes those as `null`, which plain
/// deserialisation rejects for a float. Here `null` reads back as NaN where
/// a float is expected and as `None` where an `Option` is (the sign of an
/// infinity is lost with the writer, so it too comes back as NaN).
pub(crate) fn from_json_null_as_nan<T: de::DeserializeOwned>(text: &str) -> serde_json::Result<T> {
    let v: Value = serde_json::from_str(text)?;
    T::deserialize(NullAsNan(v))
}

/// A JSON value whose `null` is NaN for float requests.
struct NullAsNan(Value);

impl<'de> Deserializer<'de> for NullAsNan {
    type Error = serde_json::Error;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Array(a) => v.visit_seq(Seq(a.into_iter())),
            Value::Object(m) => v.visit_map(Map {
                it: m.into_iter(),
                value: None,
            }),
            other => other.deserialize_any(v),
        }
    }
    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => v.visit_f64(f64::NAN),
            other => other.deserialize_f64(v),
        }
    }
    fn deserialize_f32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => v.visit_f32(f32::NAN),
            other => other.deserialize_f32(v),
        }
    }
    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => v.visit_none(),
            other => v.visit_some(NullAsNan(other)),
        }
    }
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        name: &'static str,
        variants: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, Self::Error> {
        self.0.deserialize_enum(name, variants, v)
    }
    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        v: V,
    ) -> Result<V::Value, Self::Error> {
        v.visit_newtype_struct(self)
    }
    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 char str string bytes byte_buf
        unit unit_struct seq tuple tuple_struct map struct identifier ignored_any
    }
}

struct Seq(std::vec::IntoIter<Value>);

impl<'de> SeqAccess<'de> for Seq {
    type Error = serde_json::Error;
    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, Self::Error> {
        self.0
            .next()
            .map(|v| seed.deserialize(NullAsNan(v)))
            .transpose()
    }
}

struct Map {
    it: serde_json::map::IntoIter,
    value: Option<Value>,
}

impl<'de> MapAccess<'de> for Map {
    type Error = serde_json::Error;
    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, Self::Error> {
        match self.it.next() {
            Some((k, v)) => {
                self.value = Some(v);
                seed.deserialize(k.into_deserializer()).map(Some)
            }
            None => Ok(None),
        }
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(
        &mut self,
        seed: V,
    ) -> Result<V::Value, Self::Error> {
        let v = self
            .value
            .take()
            .ok_or_else(|| de::Error::custom("map value requested before its key"))?;
        seed.deserialize(NullAsNan(v))
    }
}
