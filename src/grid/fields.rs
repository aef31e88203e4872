//! Typed reads of grid values (numbers, strings, tables) with positioned errors.

use super::*;

pub(super) fn unknown_key(cx: &Ctx, k: &Key, section: &str, allowed: &[&str]) -> GridError {
    let name = k.get_ref().to_string();
    let key = if section.is_empty() {
        name.clone()
    } else {
        format!("{section} {name}")
    };
    cx.err(
        k.span(),
        key,
        GridErrorKind::UnknownKey {
            suggestion: nearest(&name, allowed.iter().copied()),
            key: name,
            expected: one_of(allowed),
        },
    )
}

pub(super) fn table_of<'t, 'i>(
    cx: &Ctx,
    v: &'t Item<'i>,
    key: &str,
    expected: &str,
) -> Result<&'t DeTable<'i>, GridError> {
    match v.get_ref() {
        DeValue::Table(t) => Ok(t),
        other => Err(cx.err(
            v.span(),
            key,
            GridErrorKind::Expected {
                expected: expected.into(),
                found: kind_name(other).into(),
            },
        )),
    }
}

pub(super) fn expected(cx: &Ctx, v: &Item, key: &str, what: &str) -> GridError {
    cx.err(
        v.span(),
        key,
        GridErrorKind::Expected {
            expected: what.into(),
            found: describe(v),
        },
    )
}

/// `an integer (5)` / `a string ("x")`: the kind and, for scalars, the text.
pub(super) fn describe(v: &Item) -> String {
    match v.get_ref() {
        DeValue::String(s) => format!("the string \"{s}\""),
        DeValue::Integer(i) => format!("the integer {i}"),
        DeValue::Float(f) => format!("the float {f}"),
        DeValue::Boolean(b) => format!("the boolean {b}"),
        other => kind_name(other).into(),
    }
}

pub(super) fn number(cx: &Ctx, v: &Item, key: &str) -> Result<f64, GridError> {
    let x = match v.get_ref() {
        DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
            .ok()
            .map(|i| i as f64),
        DeValue::Float(f) => f.as_str().parse::<f64>().ok(),
        _ => return Err(expected(cx, v, key, "a number")),
    };
    match x {
        // −0.0 is the same value of every parameter as 0.0: one value, one instance id.
        Some(x) if x == 0.0 => Ok(0.0),
        Some(x) if x.is_finite() => Ok(x),
        _ => Err(expected(cx, v, key, "a finite number")),
    }
}

pub(super) fn integer(cx: &Ctx, v: &Item, key: &str) -> Result<i64, GridError> {
    match v.get_ref() {
        DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
            .map_err(|_| expected(cx, v, key, "an integer that fits 64 bits")),
        _ => Err(expected(cx, v, key, "an integer")),
    }
}

pub(super) fn string<'t>(
    cx: &Ctx,
    v: &'t Item,
    key: &str,
    what: &str,
) -> Result<&'t str, GridError> {
    match v.get_ref() {
        DeValue::String(s) => Ok(s.as_ref()),
        _ => Err(expected(cx, v, key, what)),
    }
}

/// A TOML value as the JSON a parameter takes.
pub(super) fn to_json(cx: &Ctx, v: &Item, key: &str) -> Result<Json, GridError> {
    Ok(match v.get_ref() {
        DeValue::String(s) => Json::String(s.to_string()),
        DeValue::Integer(_) => {
            let i = integer(cx, v, key)?;
            Json::from(i)
        }
        DeValue::Float(_) => Json::from(number(cx, v, key)?),
        DeValue::Boolean(b) => Json::Bool(*b),
        DeValue::Datetime(_) => {
            return Err(expected(cx, v, key, "a number, string, boolean or array"))
        }
        DeValue::Array(a) => Json::Array(
            a.iter()
                .map(|x| to_json(cx, x, key))
                .collect::<Result<_, _>>()?,
        ),
        DeValue::Table(t) => {
            let mut m = serde_json::Map::new();
            for (k, x) in entries(t) {
                m.insert(k.get_ref().to_string(), to_json(cx, x, key)?);
            }
            Json::Object(m)
        }
    })
}

/// The parameter path a [`ParamError`] is about.
pub(super) fn err_path(e: &ParamError) -> String {
    match e {
        ParamError::OutOfRange { path, .. }
        | ParamError::UnknownPath { path, .. }
        | ParamError::WrongType { path, .. }
        | ParamError::Inconsistent { path, .. } => path.clone(),
    }
}

/// An unknown path points at the key; a bad value at the value.
pub(super) fn param_err(
    cx: &Ctx,
    e: &ParamError,
    key_span: Range<usize>,
    key: &str,
    value_span: Range<usize>,
) -> GridError {
    let span = if matches!(e, ParamError::UnknownPath { .. }) {
        key_span
    } else {
        value_span
    };
    cx.err(span, key, GridErrorKind::Param(e.clone()))
}
