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

/// Whether `e`, met opening, reading or creating a path the user gave (an
/// input file, `--out`, `--tuned`, `--resume`), is that path's fault rather
/// than the system's: the name is too long (a component past 255 bytes, or
/// the whole past PATH_MAX), a component is not a directory, there is a
/// loop of symbolic links, permission is denied, or the file system is
/// read-only. These are bad input (exit code 2); a disk full, an I/O error
/// or a quota are not. A missing input is bad input too, but a missing file
/// where armctl writes is not the user's path, so it is left to the caller.
pub fn is_path_error(e: &std::io::Error) -> bool {
    use std::io::ErrorKind as K;
    // ELOOP (40 on Linux, 62 on the BSDs and macOS): its ErrorKind
    // (`FilesystemLoop`) is not stable.
    let is_loop =
        cfg!(unix) && e.raw_os_error() == Some(if cfg!(target_os = "linux") { 40 } else { 62 });
    is_loop
        || matches!(
            e.kind(),
            K::InvalidFilename | K::NotADirectory | K::PermissionDenied | K::ReadOnlyFilesystem
        )
}

/// A number as every message and report writes it: the shortest decimal
/// that reads back as the same `f64` (Rust's `{}`), in exponent form
/// (`1e300`, `-1.5e-9`) where its magnitude is at least 1e16 or below 1e-4;
/// `0`, `NaN`, `inf` and `-inf` as written. (The data files, runs.csv and
/// trajectory.csv, have their own shortest round-trip form.) Never longer than 24
/// characters, so no message grows with a value (1e308 is not 309 digits).
pub fn number(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e16).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A number with `decimals` digits after the point, as reports round them
/// (`{:.4}`), in exponent form with as many digits where its magnitude is
/// at least 1e16 (`1.5355e300`, not 301 digits).
pub fn fixed(x: f64, decimals: usize) -> String {
    if x.is_finite() && x.abs() >= 1e16 {
        format!("{x:.decimals$e}")
    } else {
        format!("{x:.decimals$}")
    }
}

/// [`fixed`], but a magnitude other than 0 below 1e-4, or below
/// 10^-`decimals` where that is larger, in exponent form with as many
/// digits (`1.383e-7` for 1.383e-7 at 3 decimals, not `0.000`): a number
/// that is not zero never shows as zero. Costs in `armctl tune`'s outputs.
pub fn rounded(x: f64, decimals: usize) -> String {
    let small = 1e-4_f64.max(10f64.powi(-(decimals.min(300) as i32)));
    if x != 0.0 && x.abs() < small {
        format!("{x:.decimals$e}")
    } else {
        fixed(x, decimals)
    }
}

/// A value echoed in a message ([`crate::Error::invalid`]): a number as
/// [`number`] writes it, text as [`echo`] shortens it, an integer whole.
pub trait Shown {
    /// The value as a message writes it.
    fn shown(&self) -> String;
}

impl Shown for f64 {
    fn shown(&self) -> String {
        number(*self)
    }
}

impl Shown for f32 {
    fn shown(&self) -> String {
        number(*self as f64)
    }
}

/// Text is echoed shortened; a number written out longer than that (1e300
/// in 301 digits) in [`number`]'s form, as cut it would read as another.
impl Shown for str {
    fn shown(&self) -> String {
        match self.parse::<f64>() {
            Ok(x) if self.chars().count() > ECHO_CHARS => number(x),
            _ => echo(self),
        }
    }
}

impl Shown for String {
    fn shown(&self) -> String {
        self.as_str().shown()
    }
}

macro_rules! shown_integer {
    ($($t:ty),*) => {
        $(impl Shown for $t {
            fn shown(&self) -> String {
                self.to_string()
            }
        })*
    };
}
shown_integer!(u8, u16, u32, u64, usize, i8, i16, i32, i64, isize);

impl<T: Shown + ?Sized> Shown for &T {
    fn shown(&self) -> String {
        (**self).shown()
    }
}

/// Whether `text` is a plain decimal: digits only, without sign, spaces or
/// leading zeros (`0` itself is one), so that a number has one spelling:
/// an index in a dotted key, a count on the command line or in
/// `RAYON_NUM_THREADS`.
pub fn is_plain_decimal(text: &str) -> bool {
    !text.is_empty()
        && text.bytes().all(|b| b.is_ascii_digit())
        && (text == "0" || !text.starts_with('0'))
}

/// `bytes` as UTF-8 text, else the message every input file gives: "not a
/// UTF-8 text file (invalid byte at offset N)", for the caller to name the
/// file.
pub fn utf8_text(bytes: &[u8]) -> std::result::Result<&str, String> {
    std::str::from_utf8(bytes).map_err(|e| {
        format!(
            "not a UTF-8 text file (invalid byte at offset {})",
            e.valid_up_to()
        )
    })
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounded_never_shows_a_number_other_than_zero_as_zero() {
        assert_eq!(rounded(1.383e-7, 3), "1.383e-7");
        assert_eq!(rounded(1.0280e-7, 4), "1.0280e-7");
        assert_eq!(rounded(0.0004, 3), "4.000e-4");
        assert_eq!(rounded(0.00012, 4), "0.0001");
        assert_eq!(rounded(0.0, 3), "0.000");
        assert_eq!(rounded(13.83349, 4), "13.8335");
        assert_eq!(rounded(-2.5e-9, 2), "-2.50e-9");
        assert_eq!(rounded(1e300, 3), "1.000e300");
        assert_eq!(rounded(f64::NAN, 3), "NaN");
    }

    #[test]
    fn a_path_error_is_the_paths_fault_and_a_full_disk_is_not() {
        let dir = std::env::temp_dir().join(format!("armctl-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("file");
        std::fs::write(&file, "x").unwrap();
        let long = dir.join("a".repeat(300));
        let loop1 = dir.join("loop1");
        let _ = std::fs::remove_file(&loop1);
        #[cfg(unix)]
        std::os::unix::fs::symlink(&loop1, &loop1).unwrap();
        for (path, what) in [
            (long.clone(), "a 300-byte name"),
            (file.join("below"), "a path below a file"),
            #[cfg(unix)]
            (loop1.join("x"), "a symbolic link loop"),
        ] {
            let e = std::fs::create_dir_all(&path).unwrap_err();
            assert!(is_path_error(&e), "{what}: {e:?}");
            let e = std::fs::metadata(&path).unwrap_err();
            assert!(is_path_error(&e), "{what}: {e:?}");
        }
        let missing = std::fs::metadata(dir.join("missing")).unwrap_err();
        assert!(!is_path_error(&missing));
        for kind in [
            std::io::ErrorKind::StorageFull,
            std::io::ErrorKind::QuotaExceeded,
            std::io::ErrorKind::Other,
        ] {
            assert!(!is_path_error(&std::io::Error::from(kind)), "{kind:?}");
        }
        // EIO.
        assert!(!is_path_error(&std::io::Error::from_raw_os_error(5)));
        assert!(is_path_error(&std::io::Error::from(
            std::io::ErrorKind::PermissionDenied
        )));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn numbers_are_short_and_round_trip() {
        for (x, want) in [
            (1.5, "1.5"),
            (1000.0, "1000"),
            (0.05, "0.05"),
            (0.0001, "0.0001"),
            (0.0, "0"),
            (-2.5e-5, "-2.5e-5"),
            (1e16, "1e16"),
            (1e308, "1e308"),
            (-f64::MAX, "-1.7976931348623157e308"),
            (f64::MIN_POSITIVE, "2.2250738585072014e-308"),
            (5e-324, "5e-324"),
            (f64::NAN, "NaN"),
            (f64::NEG_INFINITY, "-inf"),
        ] {
            let s = number(x);
            assert_eq!(s, want);
            assert!(s.len() <= 24, "{s}");
            if x.is_finite() {
                assert_eq!(s.parse::<f64>().unwrap(), x);
            }
        }
        assert_eq!(fixed(0.18620090027687325, 4), "0.1862");
        assert_eq!(fixed(1.5355413e300, 4), "1.5355e300");
        assert_eq!(fixed(-1e20, 3), "-1.000e20");
        assert_eq!(fixed(f64::INFINITY, 3), "inf");
        assert_eq!(1e300.shown(), "1e300");
        assert_eq!(u64::MAX.shown(), "18446744073709551615");
        assert_eq!("x".repeat(100).shown().chars().count(), 80 + 1 + 16);
    }
}
