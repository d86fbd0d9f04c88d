//! Scene values that take more than one JSON shape.
//!
//! `rot` is one `[axis, degrees]` or a list of them, `sca` and
//! `groundAlbedo` a number or a triple, `background` a colour or a
//! gradient, `ambientLight` a colour or `"sky"`. Each is read from the JSON
//! value by hand so that a wrong shape gets a message saying which shapes
//! are allowed, instead of serde's "did not match any variant".

use serde::Deserialize;
use serde::de::{Deserializer, Error as _};
use serde_json::Value;

/// One rotation: `degrees` counter-clockwise about `axis` (right-handed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotation {
    pub axis: [f32; 3],
    pub degrees: f32,
}

/// Rotations applied in the order written: `[["y", 90], ["x", 10]]` turns
/// about y first, then about x.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Rotations(pub Vec<Rotation>);

/// A node's scale: uniform or per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scale(pub [f32; 3]);

impl Default for Scale {
    fn default() -> Self {
        Self([1.0; 3])
    }
}

/// What a ray that leaves the scene sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Background {
    /// One colour in every direction.
    Solid([f32; 3]),
    /// Blend from `bottom` (straight down) to `top` (straight up), linear in
    /// the ray direction's y component.
    Gradient { top: [f32; 3], bottom: [f32; 3] },
}

impl Default for Background {
    fn default() -> Self {
        Self::Solid([0.0; 3])
    }
}

/// The light every surface gets besides its lights: a constant colour (the
/// seed's), or the frame's sky through its irradiance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AmbientLight {
    Constant([f32; 3]),
    /// `"sky"`: the sky's irradiance at the surface's normal, which needs
    /// a `sky` section.
    Sky,
}

/// A reflectance: grey (one number) or per channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Albedo(pub [f32; 3]);

const ROT_SHAPE: &str =
    "expected [axis, degrees] or a list of them, with axis \"x\", \"y\", \"z\" or [x, y, z]";

impl<'de> Deserialize<'de> for Rotations {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let value = Value::deserialize(d)?;
        parse_rotations(&value).map_err(D::Error::custom)
    }
}

impl<'de> Deserialize<'de> for Scale {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let value = Value::deserialize(d)?;
        let scale = match &value {
            Value::Number(_) => {
                let s = number(&value, "scale").map_err(D::Error::custom)?;
                [s; 3]
            }
            Value::Array(_) => triple(&value, "scale").map_err(D::Error::custom)?,
            _ => return Err(D::Error::custom("expected a number or [x, y, z]")),
        };
        Ok(Scale(scale))
    }
}

impl<'de> Deserialize<'de> for AmbientLight {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        const SHAPE: &str = "expected [r, g, b] or \"sky\"";
        match Value::deserialize(d)? {
            Value::String(s) if s == "sky" => Ok(AmbientLight::Sky),
            Value::String(s) => Err(D::Error::custom(format!("unknown ambient {s:?}; {SHAPE}"))),
            v @ Value::Array(_) => triple(&v, "colour")
                .map(AmbientLight::Constant)
                .map_err(D::Error::custom),
            _ => Err(D::Error::custom(SHAPE)),
        }
    }
}

impl<'de> Deserialize<'de> for Albedo {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let value = Value::deserialize(d)?;
        let albedo = match &value {
            Value::Number(_) => [number(&value, "albedo").map_err(D::Error::custom)?; 3],
            Value::Array(_) => triple(&value, "albedo").map_err(D::Error::custom)?,
            _ => return Err(D::Error::custom("expected a number or [r, g, b]")),
        };
        Ok(Albedo(albedo))
    }
}

impl<'de> Deserialize<'de> for Background {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let value = Value::deserialize(d)?;
        parse_background(&value).map_err(D::Error::custom)
    }
}

fn parse_rotations(value: &Value) -> Result<Rotations, String> {
    let Value::Array(items) = value else {
        return Err(ROT_SHAPE.into());
    };
    // A single rotation is [axis, number]; a list has arrays as elements
    // whose second entry is a number, or is empty.
    let is_single = items.len() == 2 && items[1].is_number();
    if is_single {
        return Ok(Rotations(vec![parse_rotation(value)?]));
    }
    let list = items
        .iter()
        .enumerate()
        .map(|(i, item)| parse_rotation(item).map_err(|e| format!("rotation [{i}]: {e}")))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Rotations(list))
}

fn parse_rotation(value: &Value) -> Result<Rotation, String> {
    let Value::Array(pair) = value else {
        return Err(ROT_SHAPE.into());
    };
    if pair.len() != 2 {
        return Err(ROT_SHAPE.into());
    }
    let axis = match &pair[0] {
        Value::String(s) => match s.as_str() {
            "x" | "X" => [1.0, 0.0, 0.0],
            "y" | "Y" => [0.0, 1.0, 0.0],
            "z" | "Z" => [0.0, 0.0, 1.0],
            other => return Err(format!("unknown axis {other:?}; {ROT_SHAPE}")),
        },
        v @ Value::Array(_) => {
            let axis = triple(v, "axis")?;
            if axis.iter().all(|c| *c == 0.0) {
                return Err("rotation axis is zero".into());
            }
            axis
        }
        _ => return Err(ROT_SHAPE.into()),
    };
    let degrees = number(&pair[1], "degrees")?;
    Ok(Rotation { axis, degrees })
}

fn parse_background(value: &Value) -> Result<Background, String> {
    const SHAPE: &str = "expected [r, g, b] or {\"top\": [r, g, b], \"bottom\": [r, g, b]}";
    match value {
        Value::Array(_) => Ok(Background::Solid(triple(value, "colour")?)),
        Value::Object(map) => {
            if let Some(key) = map.keys().find(|k| *k != "top" && *k != "bottom") {
                return Err(format!("unknown field `{key}`; {SHAPE}"));
            }
            let get = |key: &str| -> Result<[f32; 3], String> {
                let v = map
                    .get(key)
                    .ok_or_else(|| format!("missing field `{key}`; {SHAPE}"))?;
                triple(v, key)
            };
            Ok(Background::Gradient {
                top: get("top")?,
                bottom: get("bottom")?,
            })
        }
        _ => Err(SHAPE.into()),
    }
}

/// A finite f32 from a JSON number.
fn number(value: &Value, what: &str) -> Result<f32, String> {
    let x = value
        .as_f64()
        .ok_or_else(|| format!("{what}: expected a number, found {value}"))?;
    let x32 = x as f32;
    if !x32.is_finite() {
        return Err(format!("{what}: {x} is not a finite 32-bit number"));
    }
    Ok(x32)
}

/// Three finite f32 from a JSON array.
fn triple(value: &Value, what: &str) -> Result<[f32; 3], String> {
    match value {
        Value::Array(items) if items.len() == 3 => Ok([
            number(&items[0], what)?,
            number(&items[1], what)?,
            number(&items[2], what)?,
        ]),
        _ => Err(format!("{what}: expected [x, y, z], found {value}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rot(json: &str) -> Result<Rotations, String> {
        serde_json::from_str(json).map_err(|e| e.to_string())
    }

    #[test]
    fn single_rotation_by_named_axis() {
        let r = rot(r#"["y", -10]"#).unwrap();
        assert_eq!(
            r.0,
            vec![Rotation {
                axis: [0.0, 1.0, 0.0],
                degrees: -10.0
            }]
        );
    }

    #[test]
    fn list_of_rotations_keeps_order() {
        let r = rot(r#"[["y", 90], [[1, 0, 0], 10]]"#).unwrap();
        assert_eq!(r.0.len(), 2);
        assert_eq!(r.0[0].axis, [0.0, 1.0, 0.0]);
        assert_eq!(r.0[1].axis, [1.0, 0.0, 0.0]);
        assert_eq!(r.0[1].degrees, 10.0);
    }

    #[test]
    fn vector_axis_single_rotation() {
        let r = rot(r#"[[0, 0, 2], 45]"#).unwrap();
        assert_eq!(r.0[0].axis, [0.0, 0.0, 2.0]);
    }

    #[test]
    fn bad_rotations_are_explained() {
        assert!(rot(r#"["w", 10]"#).unwrap_err().contains("unknown axis"));
        assert!(rot(r#"[[0, 0, 0], 10]"#).unwrap_err().contains("zero"));
        assert!(
            rot(r#""y""#)
                .unwrap_err()
                .contains("expected [axis, degrees]")
        );
        assert!(
            rot(r#"[["y", 1], ["x"]]"#)
                .unwrap_err()
                .contains("rotation [1]")
        );
        assert!(rot(r#"["y", 1e300]"#).unwrap_err().contains("finite"));
    }

    #[test]
    fn scale_number_or_triple() {
        let s: Scale = serde_json::from_str("2").unwrap();
        assert_eq!(s.0, [2.0; 3]);
        let s: Scale = serde_json::from_str("[1, 2, 3]").unwrap();
        assert_eq!(s.0, [1.0, 2.0, 3.0]);
        assert!(serde_json::from_str::<Scale>("\"big\"").is_err());
        assert!(serde_json::from_str::<Scale>("[1, 2]").is_err());
    }

    #[test]
    fn ambient_colour_or_sky() {
        let a: AmbientLight = serde_json::from_str("[0.3, 0.3, 0.3]").unwrap();
        assert_eq!(a, AmbientLight::Constant([0.3; 3]));
        let a: AmbientLight = serde_json::from_str(r#""sky""#).unwrap();
        assert_eq!(a, AmbientLight::Sky);
        let e = serde_json::from_str::<AmbientLight>(r#""skies""#).unwrap_err();
        assert!(e.to_string().contains("unknown ambient \"skies\""), "{e}");
        assert!(serde_json::from_str::<AmbientLight>("0.3").is_err());
        let g: Albedo = serde_json::from_str("0.3").unwrap();
        assert_eq!(g.0, [0.3; 3]);
        let g: Albedo = serde_json::from_str("[0.1, 0.2, 0.3]").unwrap();
        assert_eq!(g.0, [0.1, 0.2, 0.3]);
        assert!(serde_json::from_str::<Albedo>(r#""grey""#).is_err());
    }

    #[test]
    fn background_solid_or_gradient() {
        let b: Background = serde_json::from_str("[0.1, 0.2, 0.3]").unwrap();
        assert_eq!(b, Background::Solid([0.1, 0.2, 0.3]));
        let b: Background =
            serde_json::from_str(r#"{"top": [0, 0, 1], "bottom": [1, 1, 1]}"#).unwrap();
        assert!(matches!(b, Background::Gradient { .. }));
        let e = serde_json::from_str::<Background>(r#"{"top": [0, 0, 1]}"#).unwrap_err();
        assert!(e.to_string().contains("missing field `bottom`"));
        let e =
            serde_json::from_str::<Background>(r#"{"top": [0,0,1], "bottom": [1,1,1], "mid": 1}"#)
                .unwrap_err();
        assert!(e.to_string().contains("unknown field `mid`"));
    }
}
