//! Collects the doc comment of every parameter field in `src/params/` into a table, so `pdl
//! params`, Python and docs/model.md §11 explain each field with the words (unit, default,
//! source) its rustdoc already has: one text, never a second hand-kept copy. Written by hand
//! because no crate extracts field docs at build time without a full parser (syn would do,
//! but the params files follow one plain layout, which this reads and a test checks).

use std::fmt::Write as _;
use std::path::Path;

/// A struct's name and its fields: `(name, type, doc)`.
type Struct = (String, Vec<(String, String, String)>);

fn main() {
    let files = ["src/params/mod.rs", "src/params/braking.rs", "src/params/ecu.rs"];
    let mut structs: Vec<Struct> = Vec::new();
    let mut sections: Vec<(String, String)> = Vec::new();
    let mut profile: Vec<(String, String)> = Vec::new();
    for f in files {
        println!("cargo:rerun-if-changed={f}");
        let text = std::fs::read_to_string(f).expect("a params source file");
        let mut doc: Vec<String> = Vec::new();
        let mut current: Option<Struct> = None;
        let mut in_profile = false;
        for line in text.lines() {
            let t = line.trim();
            if let Some(d) = t.strip_prefix("///") {
                doc.push(d.trim().to_string());
                continue;
            }
            if t.starts_with("#[") {
                continue;
            }
            if let Some(rest) = t.strip_prefix("pub struct ") {
                let name = rest.trim_end_matches(" {").trim().to_string();
                if t.ends_with('{') {
                    current = Some((name, Vec::new()));
                }
            } else if t.starts_with("pub enum Profile") {
                in_profile = true;
            } else if t == "}" && line.starts_with('}') {
                if let Some(s) = current.take() {
                    structs.push(s);
                }
                in_profile = false;
            } else if let Some((_, fields)) = current.as_mut()
                && let Some(rest) = t.strip_prefix("pub ")
                && let Some((name, ty)) = rest.split_once(':')
            {
                let text = doc.join(" ");
                let ty_name = ty.trim().trim_end_matches(',').to_string();
                fields.push((name.trim().to_string(), ty_name, text.clone()));
                if current.as_ref().is_some_and(|(n, _)| n == "Params") {
                    sections.push((ty.trim().trim_end_matches(',').to_string(), name.trim().to_string()));
                }
            } else if in_profile
                && let Some((name, _)) = t.split_once(": f64")
                && !doc.is_empty()
            {
                profile.push((name.trim().to_string(), doc.join(" ")));
            }
            doc.clear();
        }
    }
    let mut out = String::from("/// `(path, doc)` of every parameter field, from its rustdoc (build.rs).\n");
    out.push_str("pub(crate) const FIELD_DOCS: &[(&str, &str)] = &[\n");
    for (ty, section) in &sections {
        let Some((_, fields)) = structs.iter().find(|(n, _)| n == ty) else {
            panic!("no struct {ty} for section {section}");
        };
        for (name, ty, doc) in fields {
            // A section nested in a section (`ecu.caliper`): its fields under both names.
            match structs.iter().find(|(n, _)| n == ty) {
                Some((_, nested)) => {
                    for (sub, _, doc) in nested {
                        let _ = writeln!(out, "    ({:?}, {:?}),", format!("{section}.{name}.{sub}"), doc);
                    }
                }
                None => {
                    let _ = writeln!(out, "    ({:?}, {:?}),", format!("{section}.{name}"), doc);
                }
            }
        }
    }
    out.push_str("];\n/// `(field, doc)` of the fields of an input profile (build.rs).\n");
    out.push_str("pub(crate) const PROFILE_DOCS: &[(&str, &str)] = &[\n");
    for (name, doc) in &profile {
        let _ = writeln!(out, "    ({name:?}, {doc:?}),");
    }
    out.push_str("];\n");
    let dest = Path::new(&std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("param_docs.rs");
    std::fs::write(dest, out).expect("OUT_DIR is writable");
}
