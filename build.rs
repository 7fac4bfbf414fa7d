//! Embeds every message definition the binary uses — `msg/msg/*.msg` (package `ductile_msgs`)
//! and the standard ones copied into `interfaces/<package>/msg/` — as
//! `DEFINITIONS: &[(&str, &str)]` of `("package/Type", text)`, sorted by name.

use std::path::Path;

fn collect(pkg: &str, dir: &Path, out: &mut Vec<(String, String)>) {
    // A folder that does not exist (a package with only `srv/`) must not be named: cargo treats
    // a missing rerun-if-changed path as always stale and reruns the build script every time.
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    println!("cargo:rerun-if-changed={}", dir.display());
    for e in entries.flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "msg") {
            let name = p.file_stem().unwrap().to_string_lossy().into_owned();
            println!("cargo:rerun-if-changed={}", p.display());
            out.push((format!("{pkg}/{name}"), p.canonicalize().unwrap().display().to_string()));
        }
    }
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut defs = Vec::new();
    collect("ductile_msgs", &root.join("msg/msg"), &mut defs);
    let interfaces = root.join("interfaces");
    println!("cargo:rerun-if-changed={}", interfaces.display());
    if let Ok(pkgs) = std::fs::read_dir(&interfaces) {
        for p in pkgs.flatten() {
            let pkg = p.file_name().to_string_lossy().into_owned();
            collect(&pkg, &p.path().join("msg"), &mut defs);
        }
    }
    defs.sort();
    let mut code = String::from(
        "/// `(\"package/Type\", definition text)`, sorted by name.\npub const DEFINITIONS: &[(&str, &str)] = &[\n",
    );
    for (name, path) in &defs {
        code.push_str(&format!("    ({name:?}, include_str!({path:?})),\n"));
    }
    code.push_str("];\n");
    let out = Path::new(&std::env::var("OUT_DIR").unwrap()).join("definitions.rs");
    std::fs::write(out, code).unwrap();
}
