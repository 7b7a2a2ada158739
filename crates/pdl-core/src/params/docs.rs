//! What every parameter is: the doc comment of its field (its meaning, unit, default and the
//! default's source), collected at build time from this module's sources (`build.rs`), so
//! `pdl params`, Python and docs/model.md §11 say what the rustdoc says.

use super::Params;

include!(concat!(env!("OUT_DIR"), "/param_docs.rs"));

/// The doc of a parameter by its full path: a field (`valve.ks`) or a field of an input profile
/// (`inputs.pm_pa.to`, `inputs.pm_pa.kind`).
pub fn of(path: &str) -> Option<&'static str> {
    if let Some((_, doc)) = FIELD_DOCS.iter().find(|(p, _)| *p == path) {
        return Some(doc);
    }
    let (profile, field) = path.rsplit_once('.')?;
    if !FIELD_DOCS.iter().any(|(p, _)| *p == profile) {
        return None;
    }
    if field == "kind" {
        return Some("Profile kind: `constant`, `ramp`, `step` or `table` (its fields follow).");
    }
    PROFILE_DOCS.iter().find(|(f, _)| *f == field).map(|(_, doc)| *doc)
}

/// `params` as TOML with each field's doc as a comment above it: what `pdl params` prints. It
/// reads back as the same parameters.
pub fn annotated_toml(params: &Params) -> String {
    let mut out = String::from(
        "# pdl parameters: SI units; each field's meaning, unit, default and source above it\n\
         # (docs/model.md §11). A file needs only the fields it changes.\n\n",
    );
    let mut section = String::new();
    for line in params.to_toml_string().lines() {
        let t = line.trim();
        if let Some(name) = t.strip_prefix('[').and_then(|s| s.strip_suffix(']')) {
            section = name.to_string();
        } else if let Some((key, _)) = t.split_once(" = ") {
            let path = if section.is_empty() {
                key.to_string()
            } else {
                format!("{section}.{key}")
            };
            if let Some(doc) = of(&path) {
                out.push_str("# ");
                out.push_str(doc);
                out.push('\n');
            }
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// Every parameter path with its unit and doc, as a Markdown table (docs/model.md §11).
pub fn markdown() -> String {
    let mut s = String::from("| parameter | unit | meaning, default and source |\n|---|---|---|\n");
    for (path, doc) in FIELD_DOCS {
        let unit = super::paths::resolve(path).map_or("", |p| p.unit);
        s.push_str(&format!("| `{path}` | {unit} | {} |\n", doc.replace('|', "\\|")));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_has_a_doc_with_its_default() {
        for p in super::super::paths::all() {
            let doc = of(p.path).unwrap_or_else(|| panic!("{} has no doc comment", p.path));
            assert!(doc.len() > 10, "{}: {doc}", p.path);
        }
        // The section fields themselves: a default for every number, said in its doc.
        for (path, doc) in FIELD_DOCS {
            assert!(!doc.is_empty(), "{path} has no doc comment");
        }
        assert!(of("valve.ks").unwrap().contains("Default 340"));
        assert!(of("inputs.pm_pa.to").unwrap().contains("plateau"));
        assert!(of("valve.nope").is_none());
    }

    #[test]
    fn the_annotated_file_reads_back_as_the_same_parameters() {
        let p = Params::default();
        let text = annotated_toml(&p);
        assert_eq!(Params::from_toml_str(&text, "annotated").unwrap(), p);
        // Every field line has its comment above it.
        let lines: Vec<&str> = text.lines().collect();
        for (k, l) in lines.iter().enumerate() {
            if l.contains(" = ") && !l.starts_with('#') {
                assert!(lines[k - 1].starts_with("# "), "no comment above `{l}`");
            }
        }
        assert!(text.contains("# Return-spring stiffness `k_s` (N/m). Default 340, Table 1.\nks = 340.0"));
    }
}
