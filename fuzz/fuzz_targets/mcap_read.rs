//! Fuzz target: the MCAP reader path (record scanning, chunk decompression and CRC
//! checks, CDR decoding) on arbitrary bytes must end in messages and at most one error,
//! never a panic. Seed the corpus with real files (e.g. ones `hal`'s tests record).
#![no_main]

use hal::mcap_log::{McapReader, ReaderOptions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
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
