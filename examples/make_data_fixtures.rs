//! Rewrites the committed loader fixtures in `fixtures/{replica,scannet,tum}`
//! (64x48, 10 frames each). Run from the repository root:
//! `cargo run --release --example make_data_fixtures`.

#[path = "../tests/data/data_fixtures.rs"]
mod data_fixtures;

fn main() {
    let root = std::path::Path::new("fixtures");
    for d in ["replica", "scannet", "tum"] {
        // Start clean so renamed files do not linger.
        let _ = std::fs::remove_dir_all(root.join(d));
    }
    data_fixtures::write_all(root);
    println!("wrote fixtures/replica, fixtures/scannet, fixtures/tum");
}
