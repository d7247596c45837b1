//! Exact text for floats, for serde: each value is written as the shortest decimal that
//! parses back to the identical value of its own type (`{:e}` of f32 or f64), and parsed
//! with Rust's correctly rounded parser. NaN and ±∞ are written `NaN`, `inf`, `-inf`.

use std::fmt;

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::ser::{SerializeSeq, Serializer};

use crate::exec::Float;

fn join<F: Float>(v: &[F]) -> String {
    let mut s = String::with_capacity(v.len() * 16);
    for (i, &x) in v.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        x.push_shortest(&mut s);
    }
    s
}

fn split<F: Float, E: de::Error>(s: &str) -> Result<Vec<F>, E> {
    s.split_ascii_whitespace()
        .enumerate()
        .map(|(i, tok)| {
            F::parse_nearest(tok)
                .ok_or_else(|| E::custom(format!("number {i} is {tok:?}, not a float")))
        })
        .collect()
}

struct VecVisitor<F>(std::marker::PhantomData<F>);

impl<F: Float> Visitor<'_> for VecVisitor<F> {
    type Value = Vec<F>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a string of space-separated floats")
    }
    fn visit_str<E: de::Error>(self, s: &str) -> Result<Vec<F>, E> {
        split(s)
    }
}

/// `#[serde(with = "exact::vec")]` for `Vec<F>`: one string of space-separated values.
pub mod vec {
    use super::*;

    /// Serialises as one string.
    pub fn serialize<F: Float, S: Serializer>(v: &[F], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&join(v))
    }

    /// Deserialises from one string.
    pub fn deserialize<'de, F: Float, D: Deserializer<'de>>(d: D) -> Result<Vec<F>, D::Error> {
        d.deserialize_str(VecVisitor(std::marker::PhantomData))
    }
}

/// `#[serde(with = "exact::vecs")]` for `Vec<Vec<F>>`: a list of such strings.
pub mod vecs {
    use super::*;

    /// Serialises as a list of strings.
    pub fn serialize<F: Float, S: Serializer>(v: &[Vec<F>], s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(v.len()))?;
        for row in v {
            seq.serialize_element(&join(row))?;
        }
        seq.end()
    }

    /// Deserialises from a list of strings.
    pub fn deserialize<'de, F: Float, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<F>>, D::Error> {
        struct Rows<F>(std::marker::PhantomData<F>);
        impl<'de, F: Float> Visitor<'de> for Rows<F> {
            type Value = Vec<Vec<F>>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a list of strings of space-separated floats")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> Result<Self::Value, A::Error> {
                let mut rows = Vec::new();
                while let Some(row) = a.next_element_seed(Row::<F>(std::marker::PhantomData))? {
                    rows.push(row);
                }
                Ok(rows)
            }
        }
        struct Row<F>(std::marker::PhantomData<F>);
        impl<'de, F: Float> de::DeserializeSeed<'de> for Row<F> {
            type Value = Vec<F>;
            fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Vec<F>, D::Error> {
                d.deserialize_str(VecVisitor(std::marker::PhantomData))
            }
        }
        d.deserialize_seq(Rows(std::marker::PhantomData))
    }
}

/// `#[serde(with = "exact::scalar")]` for one `F`, as a string.
pub mod scalar {
    use super::*;

    /// Serialises as a string.
    pub fn serialize<F: Float, S: Serializer>(x: &F, s: S) -> Result<S::Ok, S::Error> {
        let mut t = String::new();
        x.push_shortest(&mut t);
        s.serialize_str(&t)
    }

    /// Deserialises from a string holding exactly one number.
    pub fn deserialize<'de, F: Float, D: Deserializer<'de>>(d: D) -> Result<F, D::Error> {
        let v: Vec<F> = d.deserialize_str(VecVisitor(std::marker::PhantomData))?;
        match v[..] {
            [x] => Ok(x),
            _ => Err(de::Error::custom(format!(
                "expected one float, found {}",
                v.len()
            ))),
        }
    }
}
