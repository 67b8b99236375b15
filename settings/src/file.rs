//! Reading an input file with a bound on its size: a path given by mistake (`/dev/zero`, a
//! device, a multi-gigabyte log) fails with a message naming the limit, never reads on without
//! end or takes all the memory.

use std::io::Read;
use std::path::Path;

/// The largest configuration file read, bytes (the shipped ones are under 16 kB).
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// Reads `path` as UTF-8 text of at most `max_bytes`. The error is a message for the user: the
/// OS error's text, or what is wrong with the file.
pub fn read_bounded(path: &Path, max_bytes: u64) -> Result<String, String> {
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let mut bytes = Vec::new();
    file.take(max_bytes + 1).read_to_end(&mut bytes).map_err(|e| e.to_string())?;
    if bytes.len() as u64 > max_bytes {
        return Err(format!("larger than {max_bytes} bytes; not read further"));
    }
    String::from_utf8(bytes)
        .map_err(|e| format!("not UTF-8 text (an invalid byte at byte {})", e.utf8_error().valid_up_to() + 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_endless_device_fails_at_the_limit_and_a_small_file_reads_whole() {
        let err = read_bounded(Path::new("/dev/zero"), 1000).unwrap_err();
        assert!(err.contains("larger than 1000 bytes"), "{err}");
        let dir = std::env::temp_dir().join(format!("dujd-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (text, binary) = (dir.join("a.toml"), dir.join("b.toml"));
        std::fs::write(&text, "name = \"x\"\n").unwrap();
        std::fs::write(&binary, b"ab\xffcd").unwrap();
        assert_eq!(read_bounded(&text, 11).unwrap(), "name = \"x\"\n", "exactly the limit");
        assert!(read_bounded(&text, 10).is_err(), "one byte over");
        let err = read_bounded(&binary, 1000).unwrap_err();
        assert!(err.contains("not UTF-8") && err.contains("byte 3"), "{err}");
        assert!(read_bounded(&dir.join("missing.toml"), 1000).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
