//! The configuration schema: for every field of a configuration table its kind, valid range,
//! unit and one-line meaning, next to the serde type that holds it.
//!
//! A configuration type owns a `SCHEMA: &[Field]` constant listing its fields in the order
//! of the type. The field's *default* is not repeated here: it is the value of the type's
//! `Default` (or serde default) instance, read by serializing it ([`describe`]), so that
//! default and type cannot drift apart. The *range* lives only here: the type's `validate`
//! checks its fields with [`check`] and adds only the rules that relate several fields.
//!
//! The same description is exported as JSON ([`describe`]; `panto::config::schema_json`
//! assembles the whole case), from which the Python layer builds its validation, its
//! messages and its documentation.

use serde_json::{json, Map, Value};

/// One bound of a numeric range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bound {
    /// The bound itself is allowed (`>=` or `<=`).
    Closed(f64),
    /// The bound itself is excluded (`>` or `<`).
    Open(f64),
}

/// What kind of value a field holds.
#[derive(Clone, Copy, Debug)]
pub enum Kind {
    /// A finite number (non-finite values serialize as JSON `null` and are refused).
    Float,
    /// An unsigned integer.
    Int,
    /// `true` or `false`.
    Bool,
    /// One of the given strings.
    Choice(&'static [&'static str]),
    /// A list of at least `min_len` finite numbers; the range applies to each.
    Floats {
        /// Fewest entries.
        min_len: usize,
    },
    /// A list of rows of finite numbers.
    Matrix,
    /// A nested table with the given fields.
    Table(&'static [Field]),
}

/// Whether a field may be left out, and what it then is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Presence {
    /// Left out, it takes the type's default value.
    Default,
    /// Left out, it is absent (an `Option` that is `None`).
    Optional,
    /// It must be given.
    Required,
}

/// One field of a configuration table.
#[derive(Clone, Copy, Debug)]
pub struct Field {
    /// Key in the table.
    pub name: &'static str,
    /// Its kind.
    pub kind: Kind,
    /// Lower bound of the value (of each entry of a list).
    pub low: Option<Bound>,
    /// Upper bound.
    pub high: Option<Bound>,
    /// Unit, SI (`""` for dimensionless).
    pub unit: &'static str,
    /// Its meaning in one line.
    pub doc: &'static str,
    /// Whether it may be left out.
    pub presence: Presence,
}

impl Field {
    const fn new(name: &'static str, kind: Kind, unit: &'static str, doc: &'static str) -> Self {
        Self {
            name,
            kind,
            low: None,
            high: None,
            unit,
            doc,
            presence: Presence::Default,
        }
    }
    /// A number.
    pub const fn float(name: &'static str, unit: &'static str, doc: &'static str) -> Self {
        Self::new(name, Kind::Float, unit, doc)
    }
    /// An unsigned integer.
    pub const fn int(name: &'static str, doc: &'static str) -> Self {
        Self::new(name, Kind::Int, "", doc)
    }
    /// A flag.
    pub const fn bool(name: &'static str, doc: &'static str) -> Self {
        Self::new(name, Kind::Bool, "", doc)
    }
    /// One of `choices`.
    pub const fn choice(
        name: &'static str,
        choices: &'static [&'static str],
        doc: &'static str,
    ) -> Self {
        Self::new(name, Kind::Choice(choices), "", doc)
    }
    /// A list of at least `min_len` numbers.
    pub const fn floats(
        name: &'static str,
        min_len: usize,
        unit: &'static str,
        doc: &'static str,
    ) -> Self {
        Self::new(name, Kind::Floats { min_len }, unit, doc)
    }
    /// A list of rows of numbers.
    pub const fn matrix(name: &'static str, unit: &'static str, doc: &'static str) -> Self {
        Self::new(name, Kind::Matrix, unit, doc)
    }
    /// A nested table.
    pub const fn table(name: &'static str, fields: &'static [Field], doc: &'static str) -> Self {
        Self::new(name, Kind::Table(fields), "", doc)
    }
    /// Value `>= x`.
    pub const fn min(mut self, x: f64) -> Self {
        self.low = Some(Bound::Closed(x));
        self
    }
    /// Value `> x`.
    pub const fn above(mut self, x: f64) -> Self {
        self.low = Some(Bound::Open(x));
        self
    }
    /// Value `<= x`.
    pub const fn max(mut self, x: f64) -> Self {
        self.high = Some(Bound::Closed(x));
        self
    }
    /// Value `< x`.
    pub const fn below(mut self, x: f64) -> Self {
        self.high = Some(Bound::Open(x));
        self
    }
    /// Value `>= 0`.
    pub const fn non_negative(self) -> Self {
        self.min(0.0)
    }
    /// Value `> 0`.
    pub const fn positive(self) -> Self {
        self.above(0.0)
    }
    /// May be absent.
    pub const fn optional(mut self) -> Self {
        self.presence = Presence::Optional;
        self
    }
    /// Must be given.
    pub const fn required(mut self) -> Self {
        self.presence = Presence::Required;
        self
    }

    /// Whether `x` lies in the field's range.
    pub fn contains(&self, x: f64) -> bool {
        let low_ok = match self.low {
            None => true,
            Some(Bound::Closed(b)) => x >= b,
            Some(Bound::Open(b)) => x > b,
        };
        let high_ok = match self.high {
            None => true,
            Some(Bound::Closed(b)) => x <= b,
            Some(Bound::Open(b)) => x < b,
        };
        low_ok && high_ok
    }

    /// The range in words: `"in [0, 1]"`, `"> 0"`, or `""`.
    pub fn range_text(&self) -> String {
        match (self.low, self.high) {
            (Some(l), Some(h)) => {
                let (lb, lv) = match l {
                    Bound::Closed(v) => ('[', v),
                    Bound::Open(v) => ('(', v),
                };
                let (hb, hv) = match h {
                    Bound::Closed(v) => (']', v),
                    Bound::Open(v) => (')', v),
                };
                format!("in {lb}{}, {}{hb}", num(lv), num(hv))
            }
            (Some(Bound::Closed(v)), None) => format!(">= {}", num(v)),
            (Some(Bound::Open(v)), None) => format!("> {}", num(v)),
            (None, Some(Bound::Closed(v))) => format!("<= {}", num(v)),
            (None, Some(Bound::Open(v))) => format!("< {}", num(v)),
            (None, None) => String::new(),
        }
    }

    /// What a valid value looks like, in words (the `expected` of an error).
    pub fn expected(&self) -> String {
        let range = self.range_text();
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" ({})", self.unit)
        };
        let joined = |a: &str, b: &str| {
            if b.is_empty() {
                a.to_string()
            } else {
                format!("{a} {b}")
            }
        };
        match self.kind {
            Kind::Float => format!("{}{unit}", joined("a finite number", &range)),
            Kind::Int => {
                let r = if self.high.is_none() {
                    let low = match self.low {
                        Some(Bound::Closed(v)) => v,
                        Some(Bound::Open(v)) => v + 1.0,
                        None => 0.0,
                    };
                    format!("in [{}, 2^64 - 1]", num(low))
                } else {
                    range
                };
                joined("an integer", &r)
            }
            Kind::Bool => "true or false".to_string(),
            Kind::Choice(c) => {
                let quoted: Vec<String> = c.iter().map(|s| format!("'{s}'")).collect();
                format!("one of {}", quoted.join(", "))
            }
            Kind::Floats { min_len } => {
                let each = if range.is_empty() {
                    String::new()
                } else {
                    format!(", each {range}")
                };
                format!("a list of at least {min_len} finite numbers{each}{unit}")
            }
            Kind::Matrix => format!("a list of rows of finite numbers{unit}"),
            Kind::Table(f) => {
                let keys: Vec<&str> = f.iter().map(|f| f.name).collect();
                format!("a table with the keys {}", keys.join(", "))
            }
        }
    }
}

/// A number as the messages print it: `1e+09` style for large or small magnitudes, like
/// Python's `{:g}`, so that both layers word a range alike.
pub fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    // Six significant digits; the exponent after rounding decides the notation.
    let sci = format!("{x:.5e}");
    let (mantissa, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let trim = |s: &str| -> String {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    };
    if !(-4..6).contains(&exp) {
        let sign = if exp < 0 { '-' } else { '+' };
        format!("{}e{sign}{:02}", trim(mantissa), exp.abs())
    } else {
        let decimals = (5 - exp).max(0) as usize;
        trim(&format!("{x:.decimals$}"))
    }
}

/// A field that breaks its range, with what was found there.
#[derive(Clone, Debug, PartialEq)]
pub struct Violation {
    /// Dotted name of the field.
    pub name: String,
    /// The value found, formatted.
    pub value: String,
    /// What is valid.
    pub expected: String,
}

fn value_text(v: &Value) -> String {
    match v {
        Value::Null => "a non-finite number".to_string(),
        other => {
            let t = other.to_string();
            if t.chars().count() > 80 {
                let cut: String = t.chars().take(77).collect();
                format!("{cut}...")
            } else {
                t
            }
        }
    }
}

/// Checks the serialized table `value` against `fields`; names a bad field as
/// `prefix.name` (or `name` for an empty prefix). Type errors are serde's; this checks
/// finiteness, ranges, list lengths, choices and presence.
pub fn check(prefix: &str, value: &Value, fields: &[Field]) -> Result<(), Violation> {
    let empty = Map::new();
    let table = value.as_object().unwrap_or(&empty);
    for f in fields {
        let name = if prefix.is_empty() {
            f.name.to_string()
        } else {
            format!("{prefix}.{}", f.name)
        };
        let bad = |v: &Value| Violation {
            name: name.clone(),
            value: value_text(v),
            expected: f.expected(),
        };
        let v = match table.get(f.name) {
            None | Some(Value::Null) if f.presence == Presence::Optional => continue,
            None => {
                return Err(Violation {
                    name,
                    value: "missing".to_string(),
                    expected: f.expected(),
                })
            }
            Some(v) => v,
        };
        let num_ok = |x: &Value| x.as_f64().is_some_and(|x| x.is_finite() && f.contains(x));
        match f.kind {
            Kind::Float => {
                if !num_ok(v) {
                    return Err(bad(v));
                }
            }
            Kind::Int => {
                if !v.as_u64().is_some_and(|i| f.contains(i as f64)) {
                    return Err(bad(v));
                }
            }
            Kind::Bool => {
                if !v.is_boolean() {
                    return Err(bad(v));
                }
            }
            Kind::Choice(c) => {
                if !v.as_str().is_some_and(|s| c.contains(&s)) {
                    return Err(bad(v));
                }
            }
            Kind::Floats { min_len } => match v.as_array() {
                Some(a) if a.len() >= min_len => {
                    if let Some((i, x)) = a.iter().enumerate().find(|(_, x)| !num_ok(x)) {
                        return Err(Violation {
                            name: format!("{name}[{i}]"),
                            value: value_text(x),
                            expected: f.expected(),
                        });
                    }
                }
                _ => return Err(bad(v)),
            },
            Kind::Matrix => {
                let ok = v.as_array().is_some_and(|rows| {
                    rows.iter().all(|r| {
                        r.as_array().is_some_and(|r| {
                            r.iter().all(|x| x.as_f64().is_some_and(f64::is_finite))
                        })
                    })
                });
                if !ok {
                    return Err(bad(v));
                }
            }
            Kind::Table(inner) => check(&name, v, inner)?,
        }
    }
    Ok(())
}

/// Checks one value against its field (named `prefix.name`).
pub fn check_one(prefix: &str, field: &Field, value: Value) -> Result<(), Violation> {
    let mut table = Map::new();
    table.insert(field.name.to_string(), value);
    check(prefix, &Value::Object(table), std::slice::from_ref(field))
}

/// Checks a typed value (serialized for the purpose) against `fields`.
pub fn check_typed<T: serde::Serialize>(
    prefix: &str,
    value: &T,
    fields: &[Field],
) -> Result<(), Violation> {
    let v = serde_json::to_value(value).map_err(|e| Violation {
        name: prefix.to_string(),
        value: e.to_string(),
        expected: "a serializable table".to_string(),
    })?;
    check(prefix, &v, fields)
}

fn bound_json(b: Option<Bound>) -> (Value, bool) {
    match b {
        None => (Value::Null, false),
        Some(Bound::Closed(v)) => (json!(v), false),
        Some(Bound::Open(v)) => (json!(v), true),
    }
}

/// The description of `fields` as JSON, each field's default read from `defaults` (the
/// serialized default instance of the table): `{name: {kind, default?, required?, low,
/// low_open, high, high_open, choices, min_len, unit, doc, fields?}}`, in field order.
pub fn describe(fields: &[Field], defaults: &Value) -> Value {
    let mut out = Map::new();
    for f in fields {
        let d = defaults.get(f.name).cloned().unwrap_or(Value::Null);
        let mut m = Map::new();
        let (kind, choices, min_len) = match f.kind {
            Kind::Float => ("float", vec![], 0),
            Kind::Int => ("int", vec![], 0),
            Kind::Bool => ("bool", vec![], 0),
            Kind::Choice(c) => ("str", c.to_vec(), 0),
            Kind::Floats { min_len } => ("floats", vec![], min_len),
            Kind::Matrix => ("matrix", vec![], 0),
            Kind::Table(_) => ("table", vec![], 0),
        };
        m.insert("kind".into(), json!(kind));
        match f.presence {
            Presence::Required => {
                m.insert("required".into(), json!(true));
            }
            Presence::Optional if d.is_null() => {}
            _ => {
                if let Kind::Table(_) = f.kind {
                    m.insert("default".into(), json!({}));
                } else {
                    m.insert("default".into(), d.clone());
                }
            }
        }
        let (low, low_open) = bound_json(f.low);
        let (high, high_open) = bound_json(f.high);
        m.insert("low".into(), low);
        m.insert("low_open".into(), json!(low_open));
        m.insert("high".into(), high);
        m.insert("high_open".into(), json!(high_open));
        m.insert("choices".into(), json!(choices));
        m.insert("min_len".into(), json!(min_len));
        m.insert("unit".into(), json!(f.unit));
        m.insert("doc".into(), json!(f.doc));
        if let Kind::Table(inner) = f.kind {
            m.insert("fields".into(), describe(inner, &d));
        }
        out.insert(f.name.into(), Value::Object(m));
    }
    Value::Object(out)
}

/// The names of the keys of a serialized table that `fields` does not list (empty when the
/// schema covers the type); for the tests that keep each `SCHEMA` complete.
pub fn unlisted(fields: &[Field], value: &Value) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(t) = value.as_object() {
        for (k, v) in t {
            match fields.iter().find(|f| f.name == k) {
                None => out.push(k.clone()),
                Some(Field {
                    kind: Kind::Table(inner),
                    ..
                }) => out.extend(unlisted(inner, v).into_iter().map(|s| format!("{k}.{s}"))),
                Some(_) => {}
            }
        }
    }
    for f in fields {
        if f.presence == Presence::Default && value.get(f.name).is_none() {
            out.push(format!("{} (listed, not in the type)", f.name));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_worded_like_python_g() {
        // Reference: Python's format(x, "g") for the same values.
        for (x, want) in [
            (0.0, "0"),
            (1e9, "1e+09"),
            (1e12, "1e+12"),
            (1e-5, "1e-05"),
            (0.5, "0.5"),
            (1000.0, "1000"),
            (2.0e9, "2e+09"),
            (1e4, "10000"),
            (20.0, "20"),
            (0.1, "0.1"),
            (3.239e7, "3.239e+07"),
            (0.01549, "0.01549"),
            (123456.7, "123457"),
            (-0.1, "-0.1"),
            (18446744073709551615.0, "1.84467e+19"),
        ] {
            assert_eq!(num(x), want, "{x}");
        }
    }

    const F: &[Field] = &[
        Field::float("a", "m", "a length").positive().max(2.0),
        Field::int("n", "a count").min(1.0).max(10.0),
        Field::float("o", "s", "optional").optional().non_negative(),
        Field::floats("l", 2, "Hz", "a list").positive(),
    ];

    #[test]
    fn check_names_the_field_and_range() {
        let ok = json!({"a": 2.0, "n": 3, "l": [1.0, 2.0]});
        assert_eq!(check("s", &ok, F), Ok(()));
        let e = check("s", &json!({"a": 0.0, "n": 3, "l": [1.0, 2.0]}), F).unwrap_err();
        assert_eq!(e.name, "s.a");
        assert_eq!(e.expected, "a finite number in (0, 2] (m)");
        let e = check("s", &json!({"a": 1.0, "n": 11, "l": [1.0, 2.0]}), F).unwrap_err();
        assert_eq!(
            (e.name.as_str(), e.expected.as_str()),
            ("s.n", "an integer in [1, 10]")
        );
        let e = check("s", &json!({"a": null, "n": 1, "l": [1.0, 2.0]}), F).unwrap_err();
        assert_eq!(e.value, "a non-finite number");
        let e = check("", &json!({"a": 1.0, "n": 1, "l": [1.0]}), F).unwrap_err();
        assert_eq!(e.name, "l");
        let e = check("", &json!({"a": 1.0, "n": 1, "l": [1.0, -2.0]}), F).unwrap_err();
        assert_eq!((e.name.as_str(), e.value.as_str()), ("l[1]", "-2.0"));
        let e = check(
            "",
            &json!({"a": 1.0, "n": 1, "o": -1.0, "l": [1.0, 3.0]}),
            F,
        )
        .unwrap_err();
        assert_eq!(e.name, "o");
    }

    #[test]
    fn describe_reads_defaults_from_the_instance() {
        let d = describe(F, &json!({"a": 1.5, "n": 2, "l": [1.0, 2.0]}));
        assert_eq!(d["a"]["default"], json!(1.5));
        assert_eq!(d["a"]["low_open"], json!(true));
        assert_eq!(d["o"].get("default"), None);
        assert_eq!(
            unlisted(F, &json!({"a": 1, "n": 1, "l": [], "x": 0})),
            vec!["x"]
        );
    }
}
