//! The field tables of `docs/channels.md` are the Rust layouts: regenerating them from the
//! types (`wbc_ipc::layout`) must not change a byte, and every field has its unit, frame
//! and meaning written.

use wbc_ipc::layout::{messages, sync_doc};

const DOC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/channels.md");

#[test]
fn channels_md_tables_match_the_rust_layouts() {
    let doc = std::fs::read_to_string(DOC).expect("docs/channels.md is readable");
    let synced = sync_doc(&doc, &messages()).unwrap_or_else(|e| panic!("docs/channels.md:{e}"));
    if synced.text != doc {
        let (line, (want, have)) = synced
            .text
            .lines()
            .zip(doc.lines())
            .enumerate()
            .find(|(_, (a, b))| a != b)
            .map(|(i, pair)| (i + 1, pair))
            .unwrap_or((
                doc.lines().count().min(synced.text.lines().count()) + 1,
                ("(end)", "(end)"),
            ));
        panic!(
            "docs/channels.md:{line}: layout table out of date\n  doc:  {have}\n  code: {want}\n\
             regenerate with `cargo run -p wbc-ipc --example layout -- --update docs/channels.md`"
        );
    }
    assert!(
        synced.undocumented.is_empty(),
        "docs/channels.md: fields without unit, frame, meaning: {:?}",
        synced.undocumented
    );
}
