//! Fuzzing of cnnslam's parsers, for the crates' `tests/fuzz.rs` (issue 23).
//!
//! [`check`] feeds a parser random bytes and mutations of a real fixture ([`mutations`]):
//! flipped and overwritten bytes, cuts, insertions, repeated runs, length fields set to
//! 0, 2³² − 1, 2⁶⁰, 2⁶⁴ − 1, and text numbers set to `nan`, `inf`, `1e999`, `-1`. A case fails
//! when the parser panics or takes longer than [`CASE_LIMIT`]. Linking this crate installs a
//! capped allocator ([`HEAP_LIMIT`] in use at once): an allocation sized by an unchecked
//! length field fails and aborts the test binary loudly instead of being granted lazily by
//! the OS.
//!
//! The ordinary tests run [`SHORT_CASES`] cases per parser from a fixed seed (reproducible).
//! `CNNSLAM_FUZZ_SECONDS=600 cargo test --release -p CRATE --test fuzz -- --ignored` runs each
//! parser for that long from a random seed (printed) and prints how many cases it ran;
//! `CNNSLAM_FUZZ_ONLY="TUM trajectory,PLY"` runs only the parsers of those names (as the
//! reports print them), to split a long run between cores or to rerun one parser.

use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// The directory of the package whose tests are running, as `cargo test` sets it when it runs
/// them. Not `env!("CARGO_MANIFEST_DIR")`: a test binary that a shared target directory keeps
/// from a clone elsewhere (CI's, a fresh clone's) would read that clone's files.
#[must_use]
pub fn manifest_dir() -> std::path::PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .expect("CARGO_MANIFEST_DIR: run the tests with cargo test")
        .into()
}

/// The heap the whole test binary may hold at once.
pub const HEAP_LIMIT: usize = 2 << 30;

#[global_allocator]
static ALLOCATOR: cap::Cap<std::alloc::System> = cap::Cap::new(std::alloc::System, HEAP_LIMIT);

/// The longest a parser may take on one input.
pub const CASE_LIMIT: Duration = Duration::from_secs(10);

/// Cases per parser in the ordinary test run.
pub const SHORT_CASES: u32 = 300;

/// Numbers that length and count fields are set to.
const LENGTHS: [u64; 8] = [0, 1, 0x7f, 0xffff, 0xffff_ffff, 1 << 31, 1 << 60, u64::MAX];

/// Words that numbers in text are replaced with.
const WORDS: [&str; 12] = [
    "nan",
    "inf",
    "-inf",
    "1e999",
    "-1",
    "0",
    "-0",
    "18446744073709551616",
    "1e-320",
    "",
    "\n",
    "\u{0}",
];

/// One change to an input.
#[derive(Clone, Debug)]
enum Edit {
    /// Set a byte.
    Byte(usize, u8),
    /// Cut the input there.
    Truncate(usize),
    /// Insert bytes there.
    Insert(usize, Vec<u8>),
    /// Repeat the run between two places.
    Repeat(usize, usize),
    /// Write a length, little- or big-endian, 4 or 8 bytes.
    Length(usize, u64, bool, bool),
    /// Replace the number (run of digits, signs, dots) around a place with a word.
    Word(usize, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        4 => (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Byte(i, b)),
        1 => any::<usize>().prop_map(Edit::Truncate),
        2 => (any::<usize>(), prop::collection::vec(any::<u8>(), 1..32))
            .prop_map(|(i, b)| Edit::Insert(i, b)),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Edit::Repeat(a, b)),
        3 => (any::<usize>(), prop::sample::select(LENGTHS.to_vec()), any::<bool>(), any::<bool>())
            .prop_map(|(i, n, big, wide)| Edit::Length(i, n, big, wide)),
        3 => (any::<usize>(), 0..WORDS.len()).prop_map(|(i, w)| Edit::Word(i, w)),
    ]
}

fn apply(bytes: &mut Vec<u8>, edit: &Edit) {
    if bytes.is_empty() {
        if let Edit::Insert(_, b) = edit {
            bytes.extend_from_slice(b);
        }
        return;
    }
    let at = |i: &usize| i % bytes.len();
    match edit {
        Edit::Byte(i, b) => {
            let i = at(i);
            bytes[i] = *b;
        }
        Edit::Truncate(i) => {
            let i = at(i);
            bytes.truncate(i);
        }
        Edit::Insert(i, b) => {
            let i = at(i);
            bytes.splice(i..i, b.iter().copied());
        }
        Edit::Repeat(a, b) => {
            let (a, b) = (at(a), at(b));
            let (from, to) = (a.min(b), a.max(b).min(a.min(b) + 4096));
            let run = bytes[from..to].to_vec();
            bytes.splice(to..to, run);
        }
        Edit::Length(i, n, big, wide) => {
            let i = at(i);
            let field: Vec<u8> = match (*wide, *big) {
                (true, true) => n.to_be_bytes().to_vec(),
                (true, false) => n.to_le_bytes().to_vec(),
                #[expect(clippy::cast_possible_truncation)]
                (false, true) => (*n as u32).to_be_bytes().to_vec(),
                #[expect(clippy::cast_possible_truncation)]
                (false, false) => (*n as u32).to_le_bytes().to_vec(),
            };
            let end = (i + field.len()).min(bytes.len());
            bytes.splice(i..end, field);
        }
        Edit::Word(i, w) => {
            let i = at(i);
            let numeric = |b: u8| b.is_ascii_digit() || b == b'.' || b == b'-' || b == b'e';
            let (mut from, mut to) = (i, i);
            while from > 0 && numeric(bytes[from - 1]) {
                from -= 1;
            }
            while to < bytes.len() && numeric(bytes[to]) {
                to += 1;
            }
            bytes.splice(from..to, WORDS[*w].bytes());
        }
    }
}

/// Random bytes, and `fixture` with one to eight edits.
pub fn mutations(fixture: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        1 => prop::collection::vec(any::<u8>(), 0..2048),
        6 => prop::collection::vec(edit(), 1..8).prop_map(move |edits| {
            let mut bytes = fixture.clone();
            for e in &edits {
                apply(&mut bytes, e);
            }
            bytes
        }),
    ]
}

/// Runs `parse` on inputs from `strategy`: [`SHORT_CASES`] from a fixed seed, or for
/// `CNNSLAM_FUZZ_SECONDS` from a random one. Panics with the (shrunk) input that made the
/// parser panic or take longer than [`CASE_LIMIT`]; returns the cases run.
pub fn check<S>(name: &str, strategy: S, parse: impl Fn(&S::Value)) -> u64
where
    S: Strategy,
    S::Value: std::fmt::Debug,
{
    if !chosen(name) {
        eprintln!("fuzz {name}: not in CNNSLAM_FUZZ_ONLY, skipped");
        return 0;
    }
    let deadline = std::env::var("CNNSLAM_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse::<u64>().ok())
        .map(|s| Instant::now() + Duration::from_secs(s));
    let started = Instant::now();
    let config = Config {
        cases: SHORT_CASES,
        failure_persistence: None,
        ..Config::default()
    };
    let base = deadline.map(|_| clock_seed(name));
    let mut cases = 0u64;
    for batch in 0u128.. {
        let rng = match base {
            None => TestRng::deterministic_rng(RngAlgorithm::ChaCha),
            Some(base) => {
                let mut seed = [0u8; 32];
                seed[..16].copy_from_slice(&base.wrapping_add(batch).to_le_bytes());
                TestRng::from_seed(RngAlgorithm::ChaCha, &seed)
            }
        };
        let mut runner = TestRunner::new_with_rng(config.clone(), rng);
        let result = runner.run(&strategy, |input| {
            let t = Instant::now();
            parse(&input);
            prop_assert!(
                t.elapsed() < CASE_LIMIT,
                "took {:?} (limit {CASE_LIMIT:?})",
                t.elapsed()
            );
            Ok(())
        });
        if let Err(e) = result {
            panic!("fuzz {name}: {e}");
        }
        cases += u64::from(SHORT_CASES);
        if deadline.is_none_or(|d| Instant::now() >= d) {
            break;
        }
    }
    eprintln!(
        "fuzz {name}: {cases} cases in {:.0} s, no panic, no hang, no allocation over the cap",
        started.elapsed().as_secs_f64()
    );
    cases
}

/// Whether `CNNSLAM_FUZZ_ONLY` (parser names, comma-separated) is unset or names `name`.
fn chosen(name: &str) -> bool {
    std::env::var("CNNSLAM_FUZZ_ONLY")
        .map_or(true, |only| only.split(',').any(|n| n.trim() == name))
}

/// For the long, `#[ignore]`d test: fails unless `CNNSLAM_FUZZ_SECONDS` says how long.
pub fn require_long_run() {
    assert!(
        std::env::var("CNNSLAM_FUZZ_SECONDS").is_ok_and(|s| s.parse::<u64>().is_ok()),
        "set CNNSLAM_FUZZ_SECONDS to the seconds per parser"
    );
}

/// The first seed of a long run, from the clock (printed, so that a failure can be found
/// again); batch `k` of [`SHORT_CASES`] cases uses this plus `k`.
fn clock_seed(name: &str) -> u128 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    eprintln!("fuzz {name}: seed {nanos}");
    nanos
}

/// Writes `bytes` to `dir/name` for parsers that read files.
pub fn file(dir: &std::path::Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    path
}

#[cfg(test)]
mod tests {
    use proptest::strategy::ValueTree;

    use super::*;

    #[test]
    fn edits_change_the_fixture_and_never_panic() {
        let fixture = b"1305031102.175304 0.1 -2.5 3e2 0 0 0 1\n".to_vec();
        let mut changed = 0;
        check("the mutator itself", mutations(fixture.clone()), |m| {
            let _ = m.len();
        });
        let mut runner = TestRunner::new_with_rng(
            Config::default(),
            TestRng::deterministic_rng(RngAlgorithm::ChaCha),
        );
        for _ in 0..100 {
            let v = mutations(fixture.clone())
                .new_tree(&mut runner)
                .expect("tree")
                .current();
            changed += usize::from(v != fixture);
        }
        assert!(changed > 80, "{changed} of 100 changed");
    }

    #[test]
    fn a_length_edit_writes_the_field() {
        let mut bytes = vec![0u8; 16];
        apply(&mut bytes, &Edit::Length(16, 1 << 60, false, true));
        assert_eq!(bytes[..8], (1u64 << 60).to_le_bytes());
        assert_eq!(bytes.len(), 16);
    }
}
