//! The configuration schema (`ancf::schema`, `panto::config::schema_json`): complete for
//! every configuration type, defaults equal to the types' serde defaults, every range
//! enforced by `CaseConfig::validate`, and the presets parsed from the same TOML files as the
//! Python layer's.

use panto::ancf::schema::{self, Field};
use panto::body_vibration::BodyVibrationSpec;
use panto::config::{
    schema_json, CaseConfig, ContactParams, OutputConfig, SolverConfig, WireConfig, PRESETS,
    TOP_SCHEMA,
};
use panto::controller::ControlSpec;
use panto::pantograph::PantographParams;
use serde_json::{json, Value};

fn schema() -> Value {
    serde_json::from_str(&schema_json().expect("schema")).expect("schema is JSON")
}

/// Every table of the schema with the configuration it describes: (section, kind, fields).
fn tables(s: &Value) -> Vec<(String, Option<String>, Value)> {
    let mut out = vec![("".to_string(), None, s["top"].clone())];
    for (name, sec) in s["sections"].as_object().expect("sections") {
        if sec["tagged"].as_bool().expect("tagged") {
            for (kind, fields) in sec["kinds"].as_object().expect("kinds") {
                out.push((name.clone(), Some(kind.clone()), fields.clone()));
            }
        } else {
            out.push((name.clone(), None, sec["fields"].clone()));
        }
    }
    out
}

/// The core's field list of a table: the `SCHEMA` constant of its type (of its kind).
fn rust_fields(section: &str, kind: Option<&str>) -> &'static [Field] {
    let k = kind.unwrap_or("");
    let fields = match section {
        "" => Some(TOP_SCHEMA),
        "wire" => WireConfig::schema(k),
        "body_vibration" => BodyVibrationSpec::schema(k),
        "control" => ControlSpec::schema(k),
        "pantograph" => Some(PantographParams::SCHEMA),
        "contact" => Some(ContactParams::SCHEMA),
        "solver" => Some(SolverConfig::SCHEMA),
        "output" => Some(OutputConfig::SCHEMA),
        _ => None,
    };
    fields.unwrap_or_else(|| panic!("no schema for {section} {kind:?}"))
}

#[test]
fn schema_lists_every_field_of_every_type_with_its_serde_default() {
    // Reference: the serialized default instance of each type (serde). Every key it has
    // must be described, with the same default.
    let s = schema();
    let case = serde_json::to_value(CaseConfig::default()).expect("serialize");
    let mut missing = Vec::new();
    for (section, kind, fields) in tables(&s) {
        let value = if section.is_empty() {
            let mut top = case.as_object().expect("case").clone();
            for sec in s["order"].as_array().expect("order") {
                top.remove(sec.as_str().expect("name"));
            }
            Value::Object(top)
        } else if let Some(k) = &kind {
            // The kind's defaults: the type parsed from its kind alone (and empty required
            // lists), as a user's file that names only the kind would be.
            let mut m = json!({"kind": k});
            for (name, f) in fields.as_object().expect("fields") {
                if f.get("required").is_some() {
                    m[name] = json!([]);
                }
            }
            let mut c = case.clone();
            c[&section] = m;
            let parsed = CaseConfig::from_json(&c.to_string())
                .unwrap_or_else(|e| panic!("{section} kind {k}: {e}"));
            serde_json::to_value(parsed).expect("serialize")[&section].clone()
        } else {
            case[&section].clone()
        };
        let mut typed = value.clone();
        if let Some(t) = typed.as_object_mut() {
            t.remove("kind");
        }
        missing.extend(
            schema::unlisted(rust_fields(&section, kind.as_deref()), &typed)
                .into_iter()
                .map(|k| format!("{section}.{k} (kind {kind:?})")),
        );
        for (name, f) in fields.as_object().expect("fields") {
            if let Some(d) = f.get("default") {
                if f["kind"] == "table" {
                    continue;
                }
                assert_eq!(
                    &value[name], d,
                    "default of {section}.{name} (kind {kind:?}) differs from the type's"
                );
            } else if f.get("required").is_none() {
                assert!(
                    value.get(name).is_none_or(Value::is_null),
                    "{section}.{name} is optional in the schema but the type has a value"
                );
            }
        }
    }
    assert!(
        missing.is_empty(),
        "fields missing from the schema: {missing:?}"
    );
}

#[test]
fn presets_parse_and_paper2013_is_the_schema_default() {
    for (name, _) in PRESETS {
        let c = CaseConfig::preset(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        c.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    // The paper's case: body vibration on (the PSD input), 300 km/h, equal to the schema
    // defaults field by field.
    let p = CaseConfig::preset("paper2013").expect("paper2013");
    assert_eq!(p, CaseConfig::default());
    assert_eq!(p.body_vibration.kind(), "psd");
    assert_eq!(CaseConfig::paper2013(200.0).speed_kmh, 200.0);
    assert_eq!(
        CaseConfig::from_json("{}").expect("empty case"),
        CaseConfig::default()
    );
}

/// A value just outside a bound: `b` scaled away by 1e-9 relative (1e-9 absolute at 0).
fn outside(b: f64, below: bool) -> f64 {
    let step = if b == 0.0 { 1e-9 } else { b.abs() * 1e-9 };
    if below {
        b - step
    } else {
        b + step
    }
}

#[test]
fn validate_refuses_each_field_just_outside_its_schema_range() {
    // Reference: the schema's own bounds. For every numeric field of every table, the case
    // that has the table (its kind's defaults on the paper case, or the preset en50318 for
    // the catenary) is made invalid in that one field; validate must name the field.
    let s = schema();
    let mut checked = 0;
    for (section, kind, fields) in tables(&s) {
        let base = match kind.as_deref() {
            Some("catenary") => serde_json::to_value(CaseConfig::preset("en50318").expect("p")),
            _ => serde_json::to_value(CaseConfig::default()),
        }
        .expect("serialize");
        let mut stack: Vec<(Vec<String>, Value)> = vec![(vec![], fields.clone())];
        while let Some((path, fields)) = stack.pop() {
            for (name, f) in fields.as_object().expect("fields") {
                let mut p = path.clone();
                p.push(name.clone());
                if f["kind"] == "table" {
                    stack.push((p, f["fields"].clone()));
                    continue;
                }
                if f["kind"] != "float" && f["kind"] != "int" && f["kind"] != "floats" {
                    continue;
                }
                for (bound, below) in [("low", true), ("high", false)] {
                    let Some(b) = f[bound].as_f64() else { continue };
                    let open = f[&format!("{bound}_open")].as_bool().unwrap_or(false);
                    let bad = if open { b } else { outside(b, below) };
                    if f["kind"] == "int" && (bad.fract() != 0.0 || bad < 0.0) {
                        // Integers: one past the bound; below 0 is not representable.
                        if below && b == 0.0 {
                            continue;
                        }
                    }
                    let bad_v = match f["kind"].as_str() {
                        Some("int") => json!(if below { b as i64 - 1 } else { b as i64 + 1 }),
                        Some("floats") => json!([bad, bad]),
                        _ => json!(bad),
                    };
                    if bad_v.as_i64().is_some_and(|i| i < 0) {
                        continue;
                    }
                    let mut c = base.clone();
                    let table = if section.is_empty() {
                        &mut c
                    } else {
                        &mut c[&section]
                    };
                    if let Some(k) = &kind {
                        if table["kind"] != json!(k) {
                            let mut m = json!({"kind": k});
                            for (n, g) in fields.as_object().expect("f") {
                                if let Some(d) = g.get("default") {
                                    m[n] = d.clone();
                                }
                            }
                            *table = m;
                        }
                    }
                    let mut slot = table;
                    for key in &p[..p.len() - 1] {
                        slot = &mut slot[key];
                    }
                    slot[&p[p.len() - 1]] = bad_v.clone();
                    let full = if section.is_empty() {
                        p.join(".")
                    } else {
                        format!("{section}.{}", p.join("."))
                    };
                    let parsed = match CaseConfig::from_json(&c.to_string()) {
                        Ok(parsed) => parsed,
                        // A value serde itself refuses (a negative integer) is refused too.
                        Err(_) => continue,
                    };
                    let err = match parsed.validate() {
                        Ok(()) => panic!("{full} = {bad_v} ({kind:?}) was accepted"),
                        Err(e) => e.to_string(),
                    };
                    assert!(
                        err.contains(&format!("`{full}")),
                        "{full} = {bad_v}: the error does not name the field: {err}"
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 80, "only {checked} bounds probed");
}
