//! Serde helpers shared by the config types.

/// Serialises an `f32` as the `f64` with the same shortest decimal form, so a
/// resolved config shows `0.99` rather than `0.9900000095367432` (the exact
/// widened value). Reading it back gives the same `f32`.
pub(crate) fn f32_short<S: serde::Serializer>(x: &f32, s: S) -> Result<S::Ok, S::Error> {
    // `f32` Display is the shortest string that round-trips; it always parses as f64.
    s.serialize_f64(x.to_string().parse::<f64>().unwrap_or(*x as f64))
}
