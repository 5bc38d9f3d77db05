//! Scenario binding (DESIGN.md §4.1): a certificate is a claim about one named scenario, so the
//! scenario it embeds must be the one in the scenario file (`datasets/<name>/scenario.toml`, the
//! format of `datasets/README.md`). The checker reads that file itself (TOML), builds the
//! embedded form of it by its own rules, and compares the two key by key; the first
//! difference is reported with its key path and both values.
//!
//! The embedded form: `h`, `t_max` and every parameter as numbers; `init.vary` as indices into
//! the plant state; `init.base_state` the fixed values (0 for the varied coordinates); a box
//! set as the polygon of its corners `lower, (upper₀, lower₁), upper, (lower₀, upper₁)`; a
//! polygon as its vertices counter-clockwise (a clockwise list reversed, a repeated closing
//! vertex dropped). A set given by half-planes cannot be written exactly by its vertices, so
//! its embedded polygon is compared by exact containment instead: an Unsafe polygon must
//! contain the half-plane set, the Goal polygon must lie inside it.

use crate::exact::{q, Q};
use num_traits::{Signed, Zero};
use serde_json::{json, Map, Value};
use std::path::Path;

type R<T> = Result<T, String>;

/// Largest number of half-planes of one `halfplanes` set (its exact vertex enumeration is
/// cubic).
pub const MAX_HALFPLANES: usize = 64;
/// Largest scenario file read (bytes).
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

fn number(key: &str, v: Option<&toml::Value>) -> R<f64> {
    match v {
        Some(toml::Value::Float(f)) if f.is_finite() => Ok(*f),
        Some(toml::Value::Integer(i)) => Ok(*i as f64),
        Some(other) => Err(format!("{key} = {other}: must be a finite number")),
        None => Err(format!("{key}: missing")),
    }
}

fn numbers(key: &str, v: Option<&toml::Value>) -> R<Vec<f64>> {
    match v {
        Some(toml::Value::Array(a)) => a
            .iter()
            .enumerate()
            .map(|(i, x)| number(&format!("{key}[{i}]"), Some(x)))
            .collect(),
        Some(other) => Err(format!("{key} = {other}: must be an array of numbers")),
        None => Err(format!("{key}: missing")),
    }
}

fn table<'a>(key: &str, v: Option<&'a toml::Value>) -> R<&'a toml::Table> {
    v.and_then(toml::Value::as_table)
        .ok_or_else(|| format!("{key}: missing or not a table"))
}

fn string<'a>(key: &str, v: Option<&'a toml::Value>) -> R<&'a str> {
    v.and_then(toml::Value::as_str)
        .ok_or_else(|| format!("{key}: missing or not a string"))
}

/// Reads a scenario file (capped, regular files only) and returns its embedded form.
pub fn load(path: &Path) -> R<Value> {
    let bytes = crate::files::read_capped(path, MAX_SCENARIO_BYTES)?;
    let text = String::from_utf8(bytes).map_err(|_| format!("{}: not UTF-8", path.display()))?;
    embed(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// The embedded form (as the certificate's `scenario` object) of a scenario file's text.
pub fn embed(text: &str) -> R<Value> {
    let doc: toml::Table = toml::from_str(text).map_err(|e| e.to_string().trim().to_string())?;
    let name = string("name", doc.get("name"))?;
    let plant_t = table("plant", doc.get("plant"))?;
    let kind = string("plant.kind", plant_t.get("kind"))?;
    let names = crate::plant::state_names(kind)?;
    let mut plant = Map::new();
    for (k, v) in plant_t {
        let key = format!("plant.{k}");
        let v = match v {
            toml::Value::String(s) => json!(s),
            toml::Value::Array(_) => json!(numbers(&key, Some(v))?),
            _ => json!(number(&key, Some(v))?),
        };
        plant.insert(k.clone(), v);
    }
    let init = table("init", doc.get("init"))?;
    let vary: Vec<usize> = match init.get("vary") {
        Some(toml::Value::Array(a)) => a
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let n = v.as_str().unwrap_or("");
                names.iter().position(|s| *s == n).ok_or_else(|| {
                    format!("init.vary[{i}] = {v}: not a coordinate of {kind} ({names:?})")
                })
            })
            .collect::<R<_>>()?,
        _ => return Err("init.vary: missing or not an array".into()),
    };
    let mut base = vec![0.0; names.len()];
    for (k, v) in table("init.fixed", init.get("fixed"))? {
        let i = names
            .iter()
            .position(|s| s == k)
            .ok_or_else(|| format!("init.fixed.{k}: not a coordinate of {kind}"))?;
        base[i] = number(&format!("init.fixed.{k}"), Some(v))?;
    }
    let domain = match string("init.shape", init.get("shape"))? {
        "box" => json!({"shape": "box", "lower": numbers("init.lower", init.get("lower"))?,
                        "upper": numbers("init.upper", init.get("upper"))?}),
        "disk" => json!({"shape": "disk", "center": numbers("init.center", init.get("center"))?,
                         "radius": number("init.radius", init.get("radius"))?}),
        s => return Err(format!("init.shape = {s:?}: must be \"box\" or \"disk\"")),
    };
    let extension = match init.get("extension") {
        None => Vec::new(),
        v => numbers("init.extension", v)?,
    };
    let set = |key: &str, v: &toml::Value| -> R<Value> {
        let t = v.as_table().ok_or_else(|| format!("{key}: not a table"))?;
        let k = |f: &str| format!("{key}.{f}");
        let pt = |f: &str| -> R<[f64; 2]> {
            match numbers(&k(f), t.get(f))?[..] {
                [a, b] => Ok([a, b]),
                _ => Err(format!("{}: must be a point [x, y]", k(f))),
            }
        };
        Ok(match string(&k("shape"), t.get("shape"))? {
            "disk" => json!({"shape": "disk", "center": pt("center")?,
                             "radius": number(&k("radius"), t.get("radius"))?}),
            "box" => {
                let (l, u) = (pt("lower")?, pt("upper")?);
                json!({"shape": "polygon", "vertices": [l, [u[0], l[1]], u, [l[0], u[1]]]})
            }
            "polygon" => {
                let raw = t.get("vertices").and_then(toml::Value::as_array);
                let mut v: Vec<[f64; 2]> = Vec::new();
                for (i, p) in raw
                    .ok_or_else(|| format!("{}: missing", k("vertices")))?
                    .iter()
                    .enumerate()
                {
                    let p = match numbers(&format!("{key}.vertices[{i}]"), Some(p))?[..] {
                        [a, b] => [a, b],
                        _ => return Err(format!("{key}.vertices[{i}]: must be [x, y]")),
                    };
                    if v.last() != Some(&p) {
                        v.push(p);
                    }
                }
                if v.len() > 1 && v.first() == v.last() {
                    v.pop();
                }
                if area2(&v).is_negative() {
                    v.reverse();
                }
                json!({"shape": "polygon", "vertices": v})
            }
            "halfplanes" => {
                let normals = t
                    .get("normals")
                    .and_then(toml::Value::as_array)
                    .ok_or_else(|| format!("{}: missing", k("normals")))?;
                let normals: Vec<Vec<f64>> = normals
                    .iter()
                    .enumerate()
                    .map(|(i, n)| numbers(&format!("{key}.normals[{i}]"), Some(n)))
                    .collect::<R<_>>()?;
                let offsets = numbers(&k("offsets"), t.get("offsets"))?;
                if normals.len() != offsets.len() || normals.iter().any(|n| n.len() != 2) {
                    return Err(format!("{key}: need one offset per normal [a, b]"));
                }
                if normals.len() > MAX_HALFPLANES {
                    return Err(format!(
                        "{key}: {} half-planes, the checker compares at most {MAX_HALFPLANES}",
                        normals.len()
                    ));
                }
                json!({"shape": "halfplanes", "normals": normals, "offsets": offsets})
            }
            s => return Err(format!("{}: unknown shape {s:?}", k("shape"))),
        })
    };
    let goal = set("goal", doc.get("goal").ok_or("goal: missing")?)?;
    let unsafe_sets = match doc.get("unsafe") {
        None => Vec::new(),
        Some(toml::Value::Array(a)) => a
            .iter()
            .enumerate()
            .map(|(i, v)| set(&format!("unsafe[{i}]"), v))
            .collect::<R<_>>()?,
        Some(_) => return Err("unsafe: must be an array of tables ([[unsafe]])".into()),
    };
    let input_t = table("input", doc.get("input"))?;
    let input = match string("input.kind", input_t.get("kind"))? {
        "norm" => json!({"kind": "norm", "max": number("input.max", input_t.get("max"))?}),
        "box" => json!({"kind": "box", "lower": numbers("input.lower", input_t.get("lower"))?,
                        "upper": numbers("input.upper", input_t.get("upper"))?}),
        s => return Err(format!("input.kind = {s:?}: must be \"norm\" or \"box\"")),
    };
    Ok(json!({
        "name": name,
        "plant": plant,
        "h": number("h", doc.get("h"))?,
        "t_max": number("t_max", doc.get("t_max"))?,
        "init": {"vary": vary, "domain": domain, "base_state": base, "extension": extension},
        "goal": goal,
        "unsafe": unsafe_sets,
        "input": input,
    }))
}

/// Twice the signed area of a polygon, exactly.
fn area2(v: &[[f64; 2]]) -> Q {
    let n = v.len();
    (0..n).fold(Q::zero(), |s, i| {
        let (a, b) = (v[i], v[(i + 1) % n]);
        s + q(a[0]) * q(b[1]) - q(a[1]) * q(b[0])
    })
}

/// Compares the certificate's embedded scenario `cert` with the file's embedded form `file`;
/// the first difference names its key path (`scenario.unsafe[2].radius`) and both values.
pub fn compare(cert: &Value, file: &Value) -> R<()> {
    diff("scenario", cert, file)
}

fn show(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 80 {
        format!(
            "{}…",
            &s[..s.char_indices().nth(77).map_or(s.len(), |c| c.0)]
        )
    } else {
        s
    }
}

fn diff(path: &str, c: &Value, f: &Value) -> R<()> {
    let differ = || {
        Err(format!(
            "{path}: the certificate says {}, the scenario file {}",
            show(c),
            show(f)
        ))
    };
    match (c, f) {
        (Value::Number(a), Value::Number(b)) => {
            if a.as_f64() == b.as_f64() {
                Ok(())
            } else {
                differ()
            }
        }
        (Value::Array(a), Value::Array(b)) => {
            if a.len() != b.len() {
                return Err(format!(
                    "{path}: the certificate has {} entries, the scenario file {}",
                    a.len(),
                    b.len()
                ));
            }
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                diff(&format!("{path}[{i}]"), x, y)?;
            }
            Ok(())
        }
        (Value::Object(a), Value::Object(b)) => {
            if b.get("shape") == Some(&json!("halfplanes")) {
                // Half-planes stand only in Goal and the Unsafe list.
                let role = if path == "scenario.goal" {
                    Role::Goal
                } else {
                    Role::Unsafe
                };
                return halfplanes(path, c, b, role);
            }
            // The scenario's own keys in the order a reader takes them in; nested keys sorted.
            let order = [
                "shape", "kind", "name", "plant", "h", "t_max", "init", "goal", "unsafe", "input",
            ];
            let mut keys: Vec<&String> = b.keys().chain(a.keys()).collect();
            keys.sort_by_key(|k| (order.iter().position(|o| o == k).unwrap_or(order.len()), *k));
            keys.dedup();
            for k in keys {
                match (a.get(k), b.get(k)) {
                    (Some(x), Some(y)) => diff(&format!("{path}.{k}"), x, y)?,
                    (None, _) => {
                        return Err(format!(
                            "{path}.{k}: missing in the certificate, {} in the scenario file",
                            show(&b[k])
                        ))
                    }
                    (_, None) => {
                        return Err(format!(
                            "{path}.{k}: {} in the certificate, absent from the scenario file",
                            show(&a[k])
                        ))
                    }
                }
            }
            Ok(())
        }
        _ if c == f => Ok(()),
        _ => differ(),
    }
}

#[derive(Clone, Copy)]
enum Role {
    Goal,
    Unsafe,
}

/// A set of half-planes `{y : nᵢ·y ≤ bᵢ}` against the certificate's polygon, exactly: Goal
/// must contain every polygon vertex; an Unsafe polygon must contain every vertex of the set.
fn halfplanes(path: &str, c: &Value, f: &Map<String, Value>, role: Role) -> R<()> {
    let pts = |v: &Value| -> Option<Vec<[Q; 2]>> {
        v.as_array()?
            .iter()
            .map(|p| Some([q(p.get(0)?.as_f64()?), q(p.get(1)?.as_f64()?)]))
            .collect()
    };
    let poly = (c.get("shape") == Some(&json!("polygon")))
        .then(|| c.get("vertices").and_then(pts))
        .flatten()
        .ok_or_else(|| {
            format!("{path}: the scenario file gives half-planes, the certificate no polygon")
        })?;
    let normals = pts(&f["normals"]).unwrap_or_default();
    let offsets: Vec<Q> = f["offsets"]
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_f64).map(q).collect())
        .unwrap_or_default();
    let inside = |p: &[Q; 2]| {
        normals
            .iter()
            .zip(&offsets)
            .all(|(n, b)| &n[0] * &p[0] + &n[1] * &p[1] <= *b)
    };
    match role {
        Role::Goal => {
            if let Some(i) = poly.iter().position(|p| !inside(p)) {
                return Err(format!(
                    "{path}.vertices[{i}]: outside the scenario file's goal half-planes"
                ));
            }
        }
        Role::Unsafe => {
            // The vertices of the half-plane set: the pairwise line intersections inside it.
            let n = normals.len();
            for i in 0..n {
                for j in i + 1..n {
                    let (a, b) = (&normals[i], &normals[j]);
                    let det = &a[0] * &b[1] - &a[1] * &b[0];
                    if det.is_zero() {
                        continue;
                    }
                    let p = [
                        (&offsets[i] * &b[1] - &offsets[j] * &a[1]) / &det,
                        (&a[0] * &offsets[j] - &b[0] * &offsets[i]) / &det,
                    ];
                    let m = poly.len();
                    let in_poly = (0..m).all(|k| {
                        let (u, w) = (&poly[k], &poly[(k + 1) % m]);
                        let cr =
                            (&w[0] - &u[0]) * (&p[1] - &u[1]) - (&w[1] - &u[1]) * (&p[0] - &u[0]);
                        !cr.is_negative()
                    });
                    if inside(&p) && !in_poly {
                        return Err(format!(
                            "{path}: the certificate's polygon does not contain the scenario file's unsafe set (its vertex where half-planes {i} and {j} meet is outside)"
                        ));
                    }
                }
            }
        }
    }
    Ok(())
}

/// The SHA-256 (lowercase hex) of an embedded scenario's canonical form: compact JSON, keys
/// sorted, every number as the shortest round-trip f64 (`vary` indices too, e.g. `0.0`).
pub fn sha256(v: &Value) -> String {
    use sha2::{Digest, Sha256};
    let mut s = String::new();
    canonical(v, &mut s);
    Sha256::digest(s.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn canonical(v: &Value, out: &mut String) {
    match v {
        Value::Number(n) => out.push_str(&json!(n.as_f64().unwrap_or(f64::NAN)).to_string()),
        Value::Array(a) => {
            out.push('[');
            for (i, x) in a.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                canonical(x, out);
            }
            out.push(']');
        }
        Value::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort();
            out.push('{');
            for (i, k) in keys.into_iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                out.push_str(&Value::String(k.clone()).to_string());
                out.push(':');
                canonical(&m[k], out);
            }
            out.push('}');
        }
        other => out.push_str(&other.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"
name = "t"
h = 0.02
t_max = 10
[plant]
kind = "point-mass"
bias = 1
stiffness = 1.0
damping = 0.1
[init]
vary = ["X", "Y"]
shape = "box"
lower = [-0.1, -0.1]
upper = [0.1, 0.1]
fixed = { Xdot = 0.0, Ydot = 1.0 }
[goal]
shape = "disk"
center = [2.0, 0.0]
radius = 0.1
[input]
kind = "norm"
max = 2
"#;

    fn with(extra: &str) -> Value {
        embed(&format!("{BASE}{extra}")).unwrap()
    }

    #[test]
    fn the_embedded_form_follows_the_synthesis_rules() {
        let v = with("[[unsafe]]\nshape = \"box\"\nlower = [0.9, 0.9]\nupper = [1.1, 1.2]\n");
        assert_eq!(v["init"]["vary"], json!([0, 2]));
        assert_eq!(v["init"]["base_state"], json!([0.0, 0.0, 0.0, 1.0]));
        assert_eq!(v["plant"]["bias"], json!(1.0));
        assert_eq!(
            v["unsafe"][0],
            json!({"shape": "polygon", "vertices": [[0.9, 0.9], [1.1, 0.9], [1.1, 1.2], [0.9, 1.2]]})
        );
        // A clockwise polygon with its first vertex repeated at the end is reversed, closed.
        let v =
            with("[[unsafe]]\nshape = \"polygon\"\nvertices = [[0, 0], [0, 1], [1, 0], [0, 0]]\n");
        assert_eq!(
            v["unsafe"][0]["vertices"],
            json!([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
        );
        assert!(embed("name = 1").is_err());
        assert!(embed(&BASE.replace("\"X\", \"Y\"", "\"X\", \"Z\"")).is_err());
    }

    /// A car Init over a heading: `vary` as the state indices `[0, 1, 2]`, the box as it
    /// stands (3 entries), 0 for the varied coordinates in `base_state` — what the synthesis
    /// writes.
    #[test]
    fn a_car_init_over_a_heading_is_embedded_as_the_synthesis_writes_it() {
        let car = r#"
name = "t"
h = 0.02
t_max = 10
[plant]
kind = "car"
wheelbase = 0.25
speed = [0.5, 2.5]
[init]
vary = ["X", "Y", "theta"]
shape = "box"
lower = [-0.1, -0.2, -0.3]
upper = [0.1, 0.2, 0.3]
fixed = { v = 1.5 }
[goal]
shape = "disk"
center = [2.0, 0.0]
radius = 0.1
[input]
kind = "box"
lower = [-1.5, -0.6]
upper = [1.5, 0.6]
"#;
        let v = embed(car).unwrap();
        assert_eq!(
            v["init"],
            json!({
                "vary": [0, 1, 2],
                "domain": {"shape": "box", "lower": [-0.1, -0.2, -0.3], "upper": [0.1, 0.2, 0.3]},
                "base_state": [0.0, 0.0, 0.0, 1.5],
                "extension": []
            })
        );
        // A certificate's embedded scenario with that Init compares equal; another range not.
        let mut cert = v.clone();
        compare(&cert, &v).unwrap();
        cert["init"]["domain"]["upper"][2] = json!(0.35);
        let e = compare(&cert, &v).unwrap_err();
        assert!(e.starts_with("scenario.init.domain.upper[2]"), "{e}");
    }

    #[test]
    fn half_planes_are_compared_by_containment() {
        let file = with(
            "[[unsafe]]\nshape = \"halfplanes\"\nnormals = [[1, 0], [-1, 0], [0, 1], [0, -1]]\noffsets = [1.1, -0.9, 1.1, -0.9]\n",
        );
        let mut cert = file.clone();
        let square = |lo: f64, hi: f64| json!({"shape": "polygon", "vertices": [[lo, lo], [hi, lo], [hi, hi], [lo, hi]]});
        cert["unsafe"][0] = square(0.9, 1.1);
        compare(&cert, &file).unwrap();
        // A larger polygon is a conservative Unsafe set; a smaller one is refused.
        cert["unsafe"][0] = square(0.8, 1.2);
        compare(&cert, &file).unwrap();
        cert["unsafe"][0] = square(0.95, 1.1);
        let e = compare(&cert, &file).unwrap_err();
        assert!(
            e.contains("scenario.unsafe[0]") && e.contains("does not contain"),
            "{e}"
        );
        // Goal: the polygon must lie inside the half-planes.
        let file = with("").as_object().unwrap().clone();
        let mut file = Value::Object(file);
        file["goal"] = json!({"shape": "halfplanes", "normals": [[1, 0], [-1, 0], [0, 1], [0, -1]], "offsets": [2.1, -1.9, 0.1, 0.1]});
        let mut cert = file.clone();
        cert["goal"] = json!({"shape": "polygon", "vertices": [[1.9, -0.1], [2.1, -0.1], [2.1, 0.1], [1.9, 0.1]]});
        compare(&cert, &file).unwrap();
        cert["goal"]["vertices"][1][0] = json!(2.1000001);
        let e = compare(&cert, &file).unwrap_err();
        assert!(e.contains("scenario.goal.vertices[1]"), "{e}");
        cert["goal"] = json!({"shape": "disk", "center": [2.0, 0.0], "radius": 0.1});
        assert!(compare(&cert, &file).is_err());
    }

    #[test]
    fn the_first_difference_is_named_and_the_hash_ignores_spelling() {
        let file = with("");
        let mut cert = file.clone();
        cert["input"]["max"] = json!(2.5);
        cert["h"] = json!(0.03);
        let e = compare(&cert, &file).unwrap_err();
        assert!(
            e.starts_with("scenario.h: the certificate says 0.03"),
            "{e}"
        );
        let mut a = file.clone();
        a["input"]["max"] = json!(2);
        assert_eq!(sha256(&a), sha256(&file));
        a["input"]["max"] = json!(2.0000000000000004);
        assert_ne!(sha256(&a), sha256(&file));
    }
}
