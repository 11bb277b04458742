//! Generates the variable struct of the tests' tiny model (tests/lag/Lag.toml) into
//! `$OUT_DIR/Lag.rs`, as a model crate's build script does for its own tables. The library
//! itself includes nothing generated.

use std::path::Path;

fn main() {
    let table = Path::new("tests/lag/Lag.toml");
    println!("cargo:rerun-if-changed={}", table.display());
    let text = std::fs::read_to_string(table).expect("tests/lag/Lag.toml");
    let iface = fmi2_interface::Interface::from_toml(&text).unwrap_or_else(|e| panic!("{}: {e}", table.display()));
    let out = std::env::var("OUT_DIR").expect("OUT_DIR");
    std::fs::write(Path::new(&out).join("Lag.rs"), iface.rust_code("fmi2_export")).expect("write Lag.rs");
}
