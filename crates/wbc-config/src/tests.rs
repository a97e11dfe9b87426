use super::locate::{key_at, parse_key_path, render_key_path};
use super::*;

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct Schema {
    #[serde(default)]
    time: Time,
    #[serde(default)]
    push: Vec<Push>,
}

#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
#[allow(dead_code)]
struct Time {
    rate_hz: f64,
    timeout_s: f64,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct Push {
    start_s: f64,
}

fn err(text: &str, style: KeyStyle, renamed: &[Renamed]) -> String {
    Source::new(text, "d/f.toml", style)
        .parse::<Schema>(renamed)
        .unwrap_err()
        .to_string()
}

#[test]
fn key_paths_round_trip() {
    for p in [
        "a",
        "a.b",
        "control.gains.com_stiffness[2]",
        "x[1][0].y",
        "push[2].link",
    ] {
        assert_eq!(render_key_path(&parse_key_path(p)), p);
    }
}

#[test]
fn line_column_counts_characters() {
    let text = "a = 1\nµb = 2\n";
    assert_eq!(line_column(text, 0), (1, 1));
    let off = text.find('b').unwrap();
    assert_eq!(line_column(text, off), (2, 2));
}

#[test]
fn locate_finds_nested_keys_and_array_items() {
    let text = "[control.gains]\ncom_stiffness = [1.0, 2.0, 3.0]\n\n[loop]\nrate_hz = 5.0\n";
    let s = Source::new(text, "c.toml", KeyStyle::Quoted);
    assert_eq!(s.locate("loop.rate_hz"), Some((5, 1)));
    assert_eq!(s.locate("control.gains.com_stiffness"), Some((2, 1)));
    assert_eq!(s.locate("control.gains.com_stiffness[1]"), Some((2, 23)));
    // Missing key: reported at the deepest part that exists.
    assert_eq!(s.locate("loop.mode"), Some((4, 2)));
}

#[test]
fn key_at_names_the_enclosing_key() {
    let text = "[loop]\nrate_hz = 5.0\nmode = \"x\"\n";
    let off = text.find("\"x\"").unwrap();
    assert_eq!(key_at(text, off), "loop.mode");
}

#[test]
fn both_styles_name_the_key() {
    let text = "[time]\nrate_hz = 1.0\nrate = 2\n";
    let e = err(text, KeyStyle::Quoted, &[]);
    assert!(
        e.starts_with("d/f.toml:3:1: key `time.rate`: unknown field `rate`"),
        "{e}"
    );
    let e = err(text, KeyStyle::Bare, &[]);
    assert!(
        e.starts_with("d/f.toml:3:1: time.rate: unknown field `rate`"),
        "{e}"
    );
}

#[test]
fn a_duplicate_key_is_named() {
    let e = err("[time]\nrate_hz = 1.0\nrate_hz = 2.0\n", KeyStyle::Bare, &[]);
    assert!(e.starts_with("d/f.toml:3:1: rate_hz: duplicate key"), "{e}");
}

#[test]
fn a_key_without_a_line_says_so_in_the_quoted_style() {
    let s = Source::new("", "c.toml", KeyStyle::Quoted);
    let e = s.error(&KeyError::new("model.path", "bad")).to_string();
    assert_eq!(e, "c.toml: key `model.path` (not in the file: its default): bad");
    let s = Source::new("", "p.toml", KeyStyle::Bare);
    assert_eq!(
        s.error(&KeyError::new("model", "bad")).to_string(),
        "p.toml: model: bad"
    );
}

#[test]
fn a_renamed_key_names_the_new_one_even_in_an_array_of_tables() {
    let renamed = [
        Renamed {
            old: "time.timeout",
            new: "time.timeout_s",
        },
        Renamed {
            old: "push.start",
            new: "push.start_s",
        },
    ];
    let e = err("[time]\n\ntimeout = 1.0\n", KeyStyle::Bare, &renamed);
    assert_eq!(
        e,
        "d/f.toml:3:1: time.timeout: is now `timeout_s` (time.timeout_s; keys in seconds end in `_s`)"
    );
    let e = err(
        "[[push]]\nstart_s = 1.0\n[[push]]\nstart = 2.0\n",
        KeyStyle::Bare,
        &renamed,
    );
    assert!(
        e.starts_with("d/f.toml:4:1: push[1].start: is now `start_s`"),
        "{e}"
    );
    // The new names parse.
    Source::new("[time]\ntimeout_s = 1.0\n", "f.toml", KeyStyle::Bare)
        .parse::<Schema>(&renamed)
        .unwrap();
}

#[test]
fn paths_are_relative_to_the_file() {
    let dir = std::env::temp_dir().join(format!("wbc-config-test-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("models")).unwrap();
    std::fs::write(dir.join("models/m.urdf"), "").unwrap();
    let s = Source::new("[model]\npath = \"x\"\n", dir.join("c.toml"), KeyStyle::Quoted);
    assert_eq!(
        s.resolve("model.path", Path::new("models/m.urdf")).unwrap(),
        dir.join("models/m.urdf")
    );
    let e = s
        .resolve("model.path", Path::new("m.urdf"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(":2:1: key `model.path`: `m.urdf` is not a file"),
        "{e}"
    );
    let e = s.resolve("model.path", Path::new("")).unwrap_err().to_string();
    assert!(e.contains("names no file"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(Source::new("", "c.toml", KeyStyle::Bare).dir(), Path::new("."));
}

#[test]
fn checks_name_the_key_and_print_readable_numbers() {
    assert_eq!(num(1e300), "1e300");
    assert_eq!(num(0.5), "0.5");
    assert!(positive("a", 0.0).is_err());
    assert!(non_negative("a", 0.0).is_ok());
    assert!(finite("a", f64::NAN).is_err());
    let e = each("g", &[1.0, -1.0], positive).unwrap_err();
    assert_eq!(e.to_string(), "g[1]: must be a finite number > 0, got -1");
    assert!(at_most("a", 2.0, 1.0, "m")
        .unwrap_err()
        .message
        .contains("beyond"));
    assert!(sole_interval("s", [-0.1, 0.1]).is_ok());
    assert!(sole_interval("s", [0.1, 0.2]).is_err());
    assert_eq!(
        KeyError::new("gains.k", "x").within("control").key,
        "control.gains.k"
    );
}
