//! Random byte flips never panic the reader: whatever bytes a tape holds, opening and
//! streaming it ends in an error or in messages and problems.

use proptest::prelude::*;

use dovetail::tape::{Compression, Tape, WriterOptions};

use super::fixtures::Flight;
use super::quiet;

fn read_mangled(bytes: &[u8], flips: &[(usize, u8)], path: &std::path::Path) {
    let mut b = bytes.to_vec();
    for (at, mask) in flips {
        let at = at % b.len();
        b[at] ^= mask.max(&1);
    }
    std::fs::write(path, &b).unwrap();
    if let Ok(tape) = Tape::open(path, &quiet()) {
        if let Ok(mut s) = tape.messages() {
            let n = s.by_ref().count();
            assert!(n as u64 <= s.messages_seen());
        }
    }
}

fn tape_bytes(compression: Compression) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.mcap");
    let options = WriterOptions { compression, chunk_size: 8 << 10, ..Default::default() };
    Flight { seconds: 1.0, pixels: 16, ..Flight::default() }.write(&path, &options);
    std::fs::read(path).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn byte_flips_never_panic(flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..12), zstd in any::<bool>()) {
        thread_local! {
            static TAPES: (Vec<u8>, Vec<u8>) = (tape_bytes(Compression::None), tape_bytes(Compression::Zstd));
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("flipped.mcap");
        TAPES.with(|(plain, packed)| read_mangled(if zstd { packed } else { plain }, &flips, &path));
    }

    #[test]
    fn flips_in_the_header_and_summary_never_panic(at in 0usize..64, from_end in any::<bool>(), mask in 1u8..) {
        thread_local! {
            static TAPE: Vec<u8> = tape_bytes(Compression::Zstd);
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("flipped.mcap");
        TAPE.with(|t| {
            let at = if from_end { t.len() - 1 - at } else { at };
            read_mangled(t, &[(at, mask)], &path)
        });
    }
}
