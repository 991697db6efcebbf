//! The observation tables of the docs are the layout table's: `docs/spec.md` (every
//! feature) and `docs/model-format.md` (each encoder version's input width) hold, between
//! two marker comments, exactly what this file renders from `runtime::observation::layout`.
//! A change to the table without the docs fails here; `BLESS=1 cargo test -p runtime
//! --test observation_layout` rewrites the sections.

use runtime::observation::{Feature, Group, Unit, LAYOUT, LAYOUTS};
use std::fmt::Write;
use std::path::PathBuf;

/// `a`, `a, a + 1` or `a..b`, plus `(+ stride k)` for a repeated group.
fn indices(g: &Group, f: &Feature) -> String {
    let s = g.slot(0, f);
    let mut out = match s.width {
        1 => format!("{}", s.start),
        2 => format!("{}, {}", s.start, s.start + 1),
        _ => format!("{}..{}", s.start, s.end()),
    };
    if g.count > 1 {
        write!(out, " (+ {}k)", g.stride()).unwrap();
    }
    out
}

fn name(g: &Group, f: &Feature) -> String {
    if g.count > 1 {
        format!("`{}[k].{}`", g.name, f.name)
    } else {
        format!("`{}.{}`", g.name, f.name)
    }
}

fn range(f: &Feature) -> String {
    match f.unit {
        Unit::Flag => "{0, 1}".into(),
        _ => format!("[{}, {}]", f.range.0, f.range.1),
    }
}

fn unit(f: &Feature) -> String {
    match f.unit {
        Unit::Number => "-".into(),
        Unit::Flag => "flag".into(),
        u => format!("{} {}", f.scale, u.symbol()),
    }
}

/// Every group and every feature of the current layout (`docs/spec.md` section 5).
fn spec_table() -> String {
    let mut s = String::new();
    writeln!(
        s,
        "Encoder version {}, {} features. A policy trained against version v reads the \
         groups up to v, the prefix of this vector. The unit is what 1.0 stands for (the \
         quantity is divided by it); `-` marks a pure number (a sine, a cosine, a \
         component of a unit vector).\n",
        LAYOUT.version,
        LAYOUT.width()
    )
    .unwrap();
    s.push_str("| group | indices | repeats | since version | what |\n");
    s.push_str("| --- | --- | --- | --- | --- |\n");
    for g in LAYOUT.groups {
        let reps = match g.count {
            1 => "1".to_string(),
            n => format!("{n} (k = 0..{}), {} each", n - 1, g.stride()),
        };
        writeln!(
            s,
            "| `{}` | {}..{} | {} | {} | {} |",
            g.name,
            g.offset,
            g.end(),
            reps,
            g.since,
            g.meaning
        )
        .unwrap();
    }
    s.push_str("\n| index | feature | range | unit | meaning |\n");
    s.push_str("| --- | --- | --- | --- | --- |\n");
    for g in LAYOUT.groups {
        for f in g.features {
            writeln!(
                s,
                "| {} | {} | {} | {} | {} |",
                indices(g, f),
                name(g, f),
                range(f),
                unit(f),
                f.meaning
            )
            .unwrap();
        }
    }
    s
}

/// Each encoder version's input width (`docs/model-format.md`).
fn widths_table() -> String {
    let mut s =
        String::from("| encoder version | `dims[0]` | groups read |\n| --- | --- | --- |\n");
    for l in LAYOUTS {
        let groups: Vec<String> = l.groups.iter().map(|g| format!("`{}`", g.name)).collect();
        writeln!(
            s,
            "| {} | {} | {} |",
            l.version,
            l.width(),
            groups.join(", ")
        )
        .unwrap();
    }
    s
}

/// Checks (or with `BLESS=1` rewrites) the section of `doc` between the line starting
/// with `<!-- {marker}` and the line `<!-- /{marker} -->`.
fn check_section(doc: &str, marker: &str, want: &str) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../docs")
        .join(doc);
    let text = std::fs::read_to_string(&path).unwrap();
    let begin = format!("<!-- {marker}");
    let end = format!("<!-- /{marker} -->");
    let b = text
        .find(&begin)
        .unwrap_or_else(|| panic!("docs/{doc}: no `{begin}` line"));
    let inner = b + text[b..].find('\n').expect("marker line ends") + 1;
    let e = inner
        + text[inner..]
            .find(&end)
            .unwrap_or_else(|| panic!("docs/{doc}: no `{end}` after `{begin}`"));
    let got = &text[inner..e];
    if got == want {
        return;
    }
    if std::env::var_os("BLESS").is_some_and(|v| v == "1") {
        let new = format!("{}{}{}", &text[..inner], want, &text[e..]);
        std::fs::write(&path, new).unwrap();
        return;
    }
    panic!(
        "docs/{doc}'s `{marker}` section differs from runtime::observation::layout; \
         rewrite it with `BLESS=1 cargo test -p runtime --release --test observation_layout`.\n\
         --- in the doc\n{got}--- from the table\n{want}"
    );
}

#[test]
fn spec_observation_table_is_the_layout_table() {
    check_section("spec.md", "observation-layout", &spec_table());
}

#[test]
fn model_format_width_table_is_the_layout_table() {
    check_section("model-format.md", "encoder-widths", &widths_table());
}

#[test]
fn rendering_shows_every_feature_once() {
    let t = spec_table();
    let rows = LAYOUT
        .groups
        .iter()
        .map(|g| g.features.len())
        .sum::<usize>();
    assert_eq!(t.matches("| `").count(), rows + LAYOUT.groups.len());
    assert!(
        t.contains("| 0..12 | `recon.ranges` | [0, 1] | 30 km |"),
        "{t}"
    );
    assert!(t.contains("| 52, 53 (+ 8k) | `entity[k].centre` | [-1, 1] | 60 km |"));
    assert!(t.contains("| 45 | `shared.sam_suppressed` | {0, 1} | flag |"));
    let w = widths_table();
    assert!(
        w.contains("| 1 | 50 | `recon`, `jammer`, `shared` |"),
        "{w}"
    );
}
