//! Reading the user's files and echoing their content in messages: the one
//! place that bounds both (docs/SCENARIOS.md, "Limits of the input").

use std::io::Read;
use std::path::Path;

/// Longest echo of a value, a name or a line of a file in a message, in
/// characters.
pub const ECHO_CHARS: usize = 80;

/// Largest scenario, sweep, tuning or URDF file read (bytes): 16 MiB, far
/// above any real one (the Panda's URDF is 7 KB), so that a device or a
/// runaway file (`/dev/zero`) is refused instead of filling the memory.
pub const MAX_FILE_BYTES: u64 = 16 * 1024 * 1024;

/// `text` as a message echoes it: whole up to [`ECHO_CHARS`] characters,
/// else its first [`ECHO_CHARS`] characters, "…" and its length
/// (`yyyy…(50000 characters)`). Every echo of the user's input in an error
/// goes through here, so no message grows with the input.
pub fn echo(text: &str) -> String {
    let count = text.chars().count();
    if count <= ECHO_CHARS {
        text.to_string()
    } else {
        let head: String = text.chars().take(ECHO_CHARS).collect();
        format!("{head}…({count} characters)")
    }
}

/// The bytes of a regular file of at most [`MAX_FILE_BYTES`]; an error
/// says what is wrong (a directory, a device, a FIFO, a file too large, a
/// read error), for the caller to name the file. Reads at most the cap plus
/// one byte, whatever the file claims its size is.
pub fn read_bounded(path: &Path) -> std::result::Result<Vec<u8>, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read the file: {e}"))?;
    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a directory"
        } else {
            "not a regular file (a device, FIFO or socket)"
        };
        return Err(format!(
            "cannot read the file: it is {what}; give a regular file"
        ));
    }
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read the file: {e}"))?;
    let mut bytes = Vec::new();
    file.take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("cannot read the file: {e}"))?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(format!(
            "the file is larger than the limit of {MAX_FILE_BYTES} bytes (16 MiB)"
        ));
    }
    Ok(bytes)
}
