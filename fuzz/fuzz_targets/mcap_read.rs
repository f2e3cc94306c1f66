//! Fuzz target: the MCAP reader path (record scanning, chunk decompression and CRC
//! checks, CDR decoding) on arbitrary bytes must end in messages and at most one error,
//! never a panic that escapes hal. Seed the corpus with real files (e.g. ones `hal`'s
//! tests record).
//!
//! hal catches panics of the `mcap` crate's parser (some malformed records overflow its
//! arithmetic; see `tests/bad_input.rs`). libfuzzer-sys installs a panic hook that aborts
//! even on caught panics, so the target puts back a non-aborting hook: a panic that hal
//! does not catch still reaches libFuzzer and is reported.
//!
//! The `mcap` crate reserves a record's declared string length (up to 4 GiB of address
//! space, not touched) before reading it; run with `-malloc_limit_mb=4400` so libFuzzer
//! does not report that reservation as an out-of-memory.
#![no_main]

use std::sync::Once;

use hal::mcap_log::{McapReader, ReaderOptions};
use libfuzzer_sys::fuzz_target;

static HOOK: Once = Once::new();

fuzz_target!(|data: &[u8]| {
    HOOK.call_once(|| {
        let _ = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
    });
    let options = ReaderOptions {
        record_length_limit: 1 << 20,
    };
    let mut reader = McapReader::new(std::io::Cursor::new(data), options);
    let mut errors = 0;
    for item in reader.by_ref() {
        if item.is_err() {
            errors += 1;
        }
    }
    assert!(errors <= 1, "the reader ends after its first error");
    let _ = reader.warnings();
});
