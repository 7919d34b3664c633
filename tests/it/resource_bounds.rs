//! Bounded resources: a compression bomb is refused at the decoding budget by a
//! process whose address space is limited to 1 GB (`ulimit -v`), under this version's header
//! (which states the document's length) and under a version-4 header (which does not); a
//! scenario asking for more than memory holds is refused by `lpt scenario check`, naming the
//! file, line and field.

use flate2::Compression;
use flate2::write::ZlibEncoder;
use lpt_workbench::save;
use std::io::Write;
use std::path::PathBuf;
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lpt-bounds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A zlib stream of `mb` MiB of zeros (about 5 kB per MiB at level 1).
fn zeros_stream(mb: usize) -> Vec<u8> {
    let mut z = ZlibEncoder::new(Vec::new(), Compression::new(1));
    let chunk = vec![0u8; 1 << 20];
    for _ in 0..mb {
        z.write_all(&chunk).unwrap();
    }
    z.finish().unwrap()
}

/// `lpt run` of a script that loads `file`, in a shell whose address space is limited to 1 GB.
fn load_under_1gb(file: &std::path::Path) -> std::process::Output {
    let script = tmp(&format!("{}.lpt", file.file_name().unwrap().to_string_lossy()));
    std::fs::write(&script, format!("load {}\n", file.display())).unwrap();
    Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 1048576 && exec '{}' run --scenario quick '{}'",
            env!("CARGO_BIN_EXE_lpt"),
            script.display()
        ))
        .output()
        .unwrap()
}

#[test]
fn a_compression_bomb_is_refused_within_1_gb() {
    // 2 GiB of zeros in about 10 MB: what the inflater before the decoding budget tried to allocate in full.
    let payload = zeros_stream(2048);
    assert!(payload.len() < 12 << 20, "{} bytes", payload.len());
    let sum = save::fnv1a64(&payload);
    let v4 = [format!("{} 4 {} {sum:016x}\n", save::TAG, payload.len()).as_bytes(), &payload].concat();
    let v5_lying = save::encode(&payload, 1000);
    for (name, bytes, why) in [
        ("bomb-v4.lptsave", v4, "decoding budget"),
        ("bomb-v5.lptsave", v5_lying, "more than the declared 1000 bytes"),
    ] {
        let path = tmp(name);
        std::fs::write(&path, &bytes).unwrap();
        let out = load_under_1gb(&path);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {err}");
        assert!(err.contains(why) && err.contains(name), "{name}: {err}");
        assert!(!err.contains("memory allocation"), "{name}: {err}");
    }
}

#[test]
fn a_scenario_beyond_memory_is_refused_by_the_check() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/quick.toml")).unwrap();
    let big = text.replacen("hidden = [64, 64]", "hidden = [4096, 4096, 4096]", 1);
    assert_ne!(big, text);
    let path = tmp("big-network.toml");
    std::fs::write(&path, big).unwrap();
    let out =
        Command::new(env!("CARGO_BIN_EXE_lpt")).args(["scenario", "check"]).arg(&path).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("big-network.toml:") && err.contains("learner.hidden") && err.contains("parameters"),
        "{err}"
    );
}
