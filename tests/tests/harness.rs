//! The harness runs only binaries built from the current source: a binary older than a
//! source file of its cargo dep-info is refused with the command that rebuilds it.

use std::fs::File;
use std::time::{Duration, SystemTime};

fn touch(p: &std::path::Path, t: SystemTime) {
    File::options()
        .write(true)
        .open(p)
        .unwrap()
        .set_modified(t)
        .unwrap();
}

#[test]
fn a_binary_older_than_one_of_its_sources_is_refused() {
    let d = tests::tmp();
    let (src, spaced, bin) = (
        d.path().join("main.rs"),
        d.path().join("with space.rs"),
        d.path().join("prog"),
    );
    for f in [&src, &spaced, &bin] {
        std::fs::write(f, "x").unwrap();
    }
    let dep = format!(
        "{}: {} {}\n",
        bin.display(),
        src.display(),
        spaced.display().to_string().replace(' ', "\\ ")
    );
    std::fs::write(bin.with_extension("d"), &dep).unwrap();
    assert_eq!(tests::dep_files(&dep), [src.clone(), spaced.clone()]);
    let now = SystemTime::now();
    touch(&src, now - Duration::from_secs(20));
    touch(&spaced, now - Duration::from_secs(20));
    touch(&bin, now - Duration::from_secs(10));
    assert_eq!(tests::current(&bin), Ok(()));

    touch(&spaced, now);
    let e = tests::current(&bin).unwrap_err();
    assert!(
        e.contains("older than its source") && e.contains("with space.rs"),
        "{e}"
    );
    assert!(e.contains("cargo build --release --workspace"), "{e}");

    std::fs::remove_file(&spaced).unwrap();
    let e = tests::current(&bin).unwrap_err();
    assert!(e.contains("with space.rs"), "{e}");

    std::fs::remove_file(bin.with_extension("d")).unwrap();
    let e = tests::current(&bin).unwrap_err();
    assert!(e.contains("cannot tell whether"), "{e}");
}

#[test]
fn the_workspace_binaries_are_current() {
    for b in ["swarm", "swarm-world", "swarm-navigator", "swarm-agent"] {
        let p = tests::bin(b);
        assert_eq!(tests::current(&p), Ok(()), "{b}");
        assert!(
            tests::dep_files(&std::fs::read_to_string(p.with_extension("d")).unwrap()).len() > 10
        );
    }
}
