//! Reading a scenario file from disk: the one place, with a size limit, so that a wrong
//! path (`/dev/zero`, a log file) is a clear error at once instead of unbounded memory.

use std::io::Read;
use std::path::Path;

/// The largest scenario file read: far above any real scenario (a few kB).
pub const MAX_BYTES: u64 = 1 << 20;

/// The text of the scenario file `path`, at most [`MAX_BYTES`] of UTF-8.
/// Errors name the file.
pub fn read(path: &Path) -> Result<String, String> {
    let name = path.display();
    let f = std::fs::File::open(path).map_err(|e| format!("reading scenario {name}: {e}"))?;
    let mut bytes = Vec::new();
    f.take(MAX_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("reading scenario {name}: {e}"))?;
    if bytes.len() as u64 > MAX_BYTES {
        return Err(format!(
            "scenario {name} is larger than {} MiB: not a scenario file",
            MAX_BYTES >> 20
        ));
    }
    String::from_utf8(bytes).map_err(|_| format!("scenario {name} is not UTF-8 text"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_beyond_the_limit_and_a_binary_file_are_refused() {
        let e = read(Path::new("/dev/zero")).unwrap_err();
        assert!(e.contains("larger than 1 MiB"), "{e}");
        let dir = std::env::temp_dir().join(format!("scenario-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ok = dir.join("ok.toml");
        std::fs::write(&ok, "name = \"x\"\n").unwrap();
        assert_eq!(read(&ok).unwrap(), "name = \"x\"\n");
        let big = dir.join("big.toml");
        std::fs::write(&big, vec![b'#'; MAX_BYTES as usize + 1]).unwrap();
        assert!(read(&big).unwrap_err().contains("larger than"));
        let exact = dir.join("exact.toml");
        std::fs::write(&exact, vec![b'#'; MAX_BYTES as usize]).unwrap();
        assert_eq!(read(&exact).unwrap().len(), MAX_BYTES as usize);
        let bin = dir.join("bin.toml");
        std::fs::write(&bin, [0xff, 0xfe, 0x00]).unwrap();
        assert!(read(&bin).unwrap_err().contains("not UTF-8"));
        assert!(read(&dir.join("absent.toml"))
            .unwrap_err()
            .contains("absent.toml"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
