//! Computes the renderer's build id: a hash of everything that decides the
//! bytes of a rendered image (the library's sources, the locked dependency
//! versions, the compiler and the target). The farm gives a job's tasks
//! only to workers of the build that started it, so a frame is
//! byte-identical whichever machine rendered which tile.

use std::path::{Path, PathBuf};
use std::process::Command;

use sha2::{Digest, Sha256};

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let mut files = Vec::new();
    collect(&manifest.join("src"), &mut files);
    files.retain(|f| !f.starts_with(manifest.join("src/bin")));
    files.push(manifest.join("Cargo.toml"));
    files.push(manifest.join("../Cargo.lock"));
    files.sort();

    let mut hash = Sha256::new();
    for file in &files {
        println!("cargo:rerun-if-changed={}", file.display());
        let relative = file.strip_prefix(&manifest).unwrap_or(file);
        hash.update(relative.to_string_lossy().as_bytes());
        hash.update([0]);
        // A file that cannot be read (no Cargo.lock outside the workspace)
        // still changes the hash through its name.
        hash.update(std::fs::read(file).unwrap_or_default());
        hash.update([0]);
    }
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let version = Command::new(rustc)
        .arg("-vV")
        .output()
        .map(|o| o.stdout)
        .unwrap_or_default();
    hash.update(&version);
    hash.update(std::env::var("TARGET").unwrap_or_default().as_bytes());

    let digest = hash.finalize();
    let hex: String = digest[..6].iter().map(|b| format!("{b:02x}")).collect();
    println!("cargo:rustc-env=DUSK_BUILD_HASH={hex}");
    println!("cargo:rerun-if-env-changed=RUSTC");
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            println!("cargo:rerun-if-changed={}", path.display());
            collect(&path, out);
        } else {
            out.push(path);
        }
    }
}
