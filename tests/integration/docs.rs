//! `docs/blocks.md` is generated from the registry; this test fails when it is stale
//! (`UPDATE_DOCS=1 cargo test --test integration -- docs::` rewrites it).

#[test]
fn blocks_reference_is_in_sync_with_the_registry() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/blocks.md");
    let want = servoflow::describe::blocks_markdown(&servoflow::registry());
    if std::env::var("UPDATE_DOCS").is_ok() {
        std::fs::write(&path, &want).expect("write docs/blocks.md");
    }
    let have = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        have == want,
        "docs/blocks.md is stale: run `UPDATE_DOCS=1 cargo test --test integration -- docs::`"
    );
}
