//! The fuzz targets of `fuzz/` (see `scripts/fuzz.sh`) as short property tests, so that
//! every `cargo test` runs each of them on a few hundred inputs: the seed files of the
//! repository mutated at random (bytes flipped, inserted, deleted, cut), and random bytes.

use std::path::Path;

use proptest::prelude::*;
use tdfalcon_fuzz_support as fuzz_targets;

fn repo(path: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

/// Every file of the given folders of the repository (sorted, so cases are reproducible).
fn seeds(folders: &[&str]) -> Vec<Vec<u8>> {
    let mut files: Vec<_> = folders
        .iter()
        .flat_map(|f| std::fs::read_dir(repo(f)).unwrap_or_else(|e| panic!("{f}: {e}")))
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no seeds in {folders:?}");
    files.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

/// One edit of a byte string.
#[derive(Debug, Clone)]
enum Edit {
    Flip(usize, u8),
    Insert(usize, Vec<u8>),
    Delete(usize, usize),
    Cut(usize),
    Splice(usize, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    // Bytes the formats care about, and any byte.
    let interesting = prop_oneof![
        Just(b'{'),
        Just(b'}'),
        Just(b'"'),
        Just(b','),
        Just(b'9'),
        Just(b'-'),
        Just(b'\n'),
        Just(b'='),
        Just(b'['),
        Just(0xff),
        any::<u8>()
    ];
    prop_oneof![
        (any::<usize>(), interesting.clone()).prop_map(|(i, b)| Edit::Flip(i, b)),
        (any::<usize>(), proptest::collection::vec(interesting, 1..8))
            .prop_map(|(i, b)| Edit::Insert(i, b)),
        (any::<usize>(), 1usize..64).prop_map(|(i, n)| Edit::Delete(i, n)),
        any::<usize>().prop_map(Edit::Cut),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Edit::Splice(a, b)),
    ]
}

fn apply(mut bytes: Vec<u8>, edits: &[Edit]) -> Vec<u8> {
    for e in edits {
        let len = bytes.len().max(1);
        match e {
            Edit::Flip(i, b) => {
                if !bytes.is_empty() {
                    bytes[i % len] = *b;
                }
            }
            Edit::Insert(i, b) => {
                let at = i % (bytes.len() + 1);
                bytes.splice(at..at, b.iter().copied());
            }
            Edit::Delete(i, n) => {
                let at = i % len;
                let end = (at + n).min(bytes.len());
                bytes.drain(at.min(end)..end);
            }
            Edit::Cut(i) => bytes.truncate(i % (bytes.len() + 1)),
            // Repeat a piece of the input elsewhere (numbers, fields, lines copied).
            Edit::Splice(a, b) => {
                let (a, b) = (a % len, b % len);
                let (from, to) = (a.min(b), a.max(b).min(a.min(b) + 64));
                let piece = bytes.get(from..to).unwrap_or_default().to_vec();
                bytes.splice(from..from, piece);
            }
        }
    }
    bytes
}

/// A seed, mutated; or plain random bytes.
fn input(folders: &'static [&'static str]) -> impl Strategy<Value = Vec<u8>> {
    let seeds = seeds(folders);
    prop_oneof![
        4 => (0..seeds.len(), proptest::collection::vec(edit(), 0..6))
            .prop_map(move |(i, edits)| apply(seeds[i].clone(), &edits)),
        1 => proptest::collection::vec(any::<u8>(), 0..256),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn rule_parser_and_renderers(data in input(&["rules", "fuzz/seeds/rules"])) {
        fuzz_targets::rules(&data);
    }

    #[test]
    fn agent_files_json(data in input(&["fuzz/seeds/agent_json"])) {
        fuzz_targets::agent_file(&data);
    }

    #[test]
    fn agent_files_binary(data in input(&["fuzz/seeds/agent_binary"])) {
        fuzz_targets::agent_binary(&data);
    }

    #[test]
    fn toml_config(data in input(&["docs/ablation/configs"])) {
        fuzz_targets::config(&data);
    }
}

/// The seeds themselves pass (the agent seeds load, so the mutations start from real files).
#[test]
fn the_seeds_are_accepted() {
    for bytes in seeds(&["fuzz/seeds/agent_json"]) {
        tdfalcon::agent::AgentFile::from_bytes(&bytes).expect("a seed agent loads");
    }
    for payload in seeds(&["fuzz/seeds/agent_binary"]) {
        fuzz_targets::agent_binary(&payload);
    }
    for text in seeds(&["docs/ablation/configs"]) {
        let text = String::from_utf8(text).unwrap();
        tdfalcon_experiment::config::Config::parse(&text, None)
            .expect("a documented config parses");
    }
}
