//! Bounded, property-based fuzzing of the decoder (issue 6, point 4), in the normal suite.
//!
//! `properties.rs` throws random bytes and single-byte corruptions at `decode`; this file
//! fuzzes the way a coverage-guided fuzzer does, from the valid envelopes outwards: stacks of
//! mutations (bit flips, byte overwrites, NaN/∞/huge/subnormal patched into an 8-byte field,
//! another version, inserted and deleted bytes, splices of two envelopes, truncations) on
//! every golden envelope. For each result it checks the decoder's contract: it never panics;
//! what it accepts is the current version, all finite, valid and canonical; and a station's
//! [`Wire`] counts every datagram exactly once — accepted, invalid or stale — so a flood of
//! junk between valid commands loses none of the valid ones and all of the junk is counted.
//!
//! It also replays the libFuzzer corpus kept in `fuzz/corpus/` (the inputs `cargo fuzz`
//! found that reach new code), so whatever the coverage-guided runs learned is checked on
//! every `cargo test` without the fuzzer.

#[path = "../../wire/tests/support/mod.rs"]
mod support;

use proptest::prelude::*;
use std::path::Path;
use support::floats::floats;
use teleop_link::control_stream::{FrameDecoder, MAX_FRAME_LEN};
use teleop_link::datagrams::DatagramFilter;
use teleop_wire::*;

/// The decoder's contract for one input; `Err` describes the breach.
fn check_decode(bytes: &[u8]) -> Result<Option<Envelope>, String> {
    let decoded = decode(bytes);
    let Ok(env) = decoded else {
        return Ok(None);
    };
    if env.version != PROTOCOL_VERSION {
        return Err(format!("accepted version {}", env.version));
    }
    if !floats(&env.body).iter().all(|x| x.is_finite()) {
        return Err(format!("accepted a non-finite value: {env:?}"));
    }
    if let Err(e) = env.validate() {
        return Err(format!("accepted an invalid envelope ({e}): {env:?}"));
    }
    if encode(&env) != bytes {
        return Err(format!("accepted a non-canonical encoding of {env:?}"));
    }
    let filtered = DatagramFilter::new().accept(bytes);
    if (env.body.channel() == Channel::Datagram) != filtered.is_ok() {
        return Err(format!(
            "the datagram filter disagrees on {env:?}: {filtered:?}"
        ));
    }
    Ok(Some(env))
}

/// The special f64 values a hostile sender would try, as bit patterns.
const NASTY_F64: [f64; 10] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MAX,
    f64::MIN,
    f64::MIN_POSITIVE,
    5e-324, // the smallest subnormal
    -0.0,
    1e300,
    -1e300,
];

/// One mutation of an encoded envelope.
#[derive(Debug, Clone)]
enum Mutation {
    FlipBit(prop::sample::Index, u8),
    SetByte(prop::sample::Index, u8),
    /// Overwrite the 8 bytes at an offset (clamped) with one of [`NASTY_F64`].
    NastyFloat(prop::sample::Index, usize),
    Version(u16),
    Insert(prop::sample::Index, Vec<u8>),
    Delete(prop::sample::Index, usize),
    /// Keep a prefix and append the tail of another golden envelope.
    Splice(prop::sample::Index, usize, prop::sample::Index),
    Truncate(prop::sample::Index),
}

fn mutation(goldens_n: usize) -> impl Strategy<Value = Mutation> {
    use prop::sample::Index;
    prop_oneof![
        (any::<Index>(), 0u8..8).prop_map(|(i, b)| Mutation::FlipBit(i, b)),
        (any::<Index>(), any::<u8>()).prop_map(|(i, b)| Mutation::SetByte(i, b)),
        (any::<Index>(), 0..NASTY_F64.len()).prop_map(|(i, k)| Mutation::NastyFloat(i, k)),
        any::<u16>().prop_map(Mutation::Version),
        (any::<Index>(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(i, b)| Mutation::Insert(i, b)),
        (any::<Index>(), 1usize..16).prop_map(|(i, n)| Mutation::Delete(i, n)),
        (any::<Index>(), 0..goldens_n, any::<Index>())
            .prop_map(|(i, g, j)| Mutation::Splice(i, g, j)),
        any::<Index>().prop_map(Mutation::Truncate),
    ]
}

fn apply(bytes: &mut Vec<u8>, m: &Mutation, goldens: &[Vec<u8>]) {
    let len = bytes.len();
    match m {
        Mutation::FlipBit(i, bit) if len > 0 => bytes[i.index(len)] ^= 1 << bit,
        Mutation::SetByte(i, b) if len > 0 => bytes[i.index(len)] = *b,
        Mutation::NastyFloat(i, k) if len >= 8 => {
            let at = i.index(len - 7);
            bytes[at..at + 8].copy_from_slice(&NASTY_F64[*k].to_le_bytes());
        }
        Mutation::Version(v) if len >= 2 => bytes[..2].copy_from_slice(&v.to_le_bytes()),
        Mutation::Insert(i, extra) => {
            let at = i.index(len + 1);
            bytes.splice(at..at, extra.iter().copied());
        }
        Mutation::Delete(i, n) if len > 0 => {
            let at = i.index(len);
            bytes.drain(at..(at + n).min(len));
        }
        Mutation::Splice(i, g, j) => {
            let other = &goldens[*g];
            bytes.truncate(i.index(len + 1));
            bytes.extend_from_slice(&other[j.index(other.len())..]);
        }
        Mutation::Truncate(i) => bytes.truncate(i.index(len + 1)),
        _ => {}
    }
}

fn golden_bytes() -> Vec<Vec<u8>> {
    support::goldens().iter().map(|g| g.bytes()).collect()
}

fn command(seq: u64, x: f64) -> Envelope {
    Envelope::new(
        seq,
        seq % 1_000_000_000,
        Message::PositionCommand(PositionCommand {
            x_mm: [0.0, 0.0, x],
            xdot_mm_s: [0.0; 3],
            model_version: None,
        }),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4_000))]

    #[test]
    fn stacked_mutations_of_valid_envelopes_are_refused_or_valid_and_canonical(
        start in 0usize..14,
        mutations in prop::collection::vec(mutation(14), 1..6),
    ) {
        let goldens = golden_bytes();
        prop_assert_eq!(goldens.len(), 14);
        let mut bytes = goldens[start].clone();
        for m in &mutations {
            apply(&mut bytes, m, &goldens);
        }
        if let Err(breach) = check_decode(&bytes) {
            prop_assert!(false, "{} after {:?}: {:02x?}", breach, mutations, bytes);
        }
    }

    #[test]
    fn a_wire_counts_every_datagram_once_and_keeps_every_newer_valid_command(
        junk in prop::collection::vec(
            (0usize..14, prop::collection::vec(mutation(14), 1..4)),
            1..40,
        ),
        replay_every in 2usize..6,
    ) {
        // Valid commands 1..=n interleaved with mutated junk and with replays of an older
        // command: the valid ones all arrive in order, every refused one is counted invalid,
        // every replay stale.
        let goldens = golden_bytes();
        let mut wire = Wire::default();
        let (mut valid_n, mut invalid_n, mut stale_n, mut extra_n) = (0u64, 0u64, 0u64, 0u64);
        let mut next_seq = 20u64;
        for (k, (start, mutations)) in junk.iter().enumerate() {
            let seq = next_seq;
            next_seq += 10;
            let good = command(seq, k as f64 * 0.1);
            let got = wire.receive(&encode(&good), Channel::Datagram);
            prop_assert_eq!(got, Some(good));
            valid_n += 1;
            let mut bad = goldens[*start].clone();
            for m in mutations {
                apply(&mut bad, m, &goldens);
            }
            match wire.receive(&bad, Channel::Datagram) {
                // A mutation can land on another valid envelope: then it is judged like one.
                Some(env) => {
                    prop_assert_eq!(check_decode(&bad), Ok(Some(env)));
                    extra_n += 1;
                    if matches!(env.body, Message::PositionCommand(_)) && env.seq >= next_seq {
                        // A valid newer command after all: the next good one must be newer still.
                        match env.seq.checked_add(10) {
                            Some(s) => next_seq = s,
                            None => break,
                        }
                    }
                }
                None if decode(&bad).is_err() => invalid_n += 1,
                None => stale_n += 1,
            }
            if k % replay_every == replay_every - 1 {
                // A replay of the first command: older than everything accepted since.
                prop_assert_eq!(wire.receive(&encode(&command(10, 0.0)), Channel::Datagram), None);
                stale_n += 1;
            }
        }
        let c = wire.counters();
        prop_assert_eq!(c.received, valid_n + extra_n);
        prop_assert_eq!(c.invalid, invalid_n);
        prop_assert_eq!(c.stale, stale_n);
    }

    #[test]
    fn control_frames_cut_anywhere_are_reassembled_or_refused(
        frames in prop::collection::vec((0usize..14, prop::collection::vec(mutation(14), 0..3)), 1..12),
        piece in 1usize..64,
        bogus_len in prop_oneof![Just(0u16), (MAX_ENCODED_LEN as u16 + 1)..=u16::MAX],
        bogus_at in any::<prop::sample::Index>(),
    ) {
        // Length-prefixed envelopes (some mutated) in pieces of `piece` bytes, with one bogus
        // length prefix somewhere: every frame before it comes out whole and in order, the
        // bogus one is refused, and nothing is buffered beyond one frame.
        let goldens = golden_bytes();
        let mut stream = Vec::new();
        let mut sent = Vec::new();
        let bogus_index = bogus_at.index(frames.len() + 1);
        for (k, (start, mutations)) in frames.iter().enumerate() {
            if k == bogus_index {
                break;
            }
            let mut body = goldens[*start].clone();
            for m in mutations {
                apply(&mut body, m, &goldens);
            }
            if body.is_empty() || body.len() > MAX_ENCODED_LEN {
                body = goldens[*start].clone();
            }
            stream.extend_from_slice(&(body.len() as u16).to_le_bytes());
            stream.extend_from_slice(&body);
            sent.push(body);
        }
        if bogus_index < frames.len() {
            stream.extend_from_slice(&bogus_len.to_le_bytes());
            stream.extend_from_slice(&[0xAB; 8]);
        }
        let mut decoder = FrameDecoder::new();
        let mut got = Vec::new();
        let mut refused = None;
        'read: for chunk in stream.chunks(piece) {
            decoder.push(chunk);
            loop {
                match decoder.next_frame() {
                    Ok(Some(frame)) => got.push(frame),
                    Ok(None) => {
                        prop_assert!(decoder.buffered() < MAX_FRAME_LEN);
                        break;
                    }
                    Err(e) => {
                        refused = Some(e);
                        break 'read;
                    }
                }
            }
        }
        prop_assert_eq!(&got, &sent);
        prop_assert_eq!(refused.is_some(), bogus_index < frames.len());
        if refused.is_none() {
            prop_assert_eq!(decoder.finish(), Ok(()));
            prop_assert_eq!(decoder.buffered(), 0);
        }
    }
}

/// The corpus directory of one fuzz target, at the workspace root.
fn corpus(target: &str) -> Vec<(String, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/corpus")
        .join(target);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot read the fuzz corpus {}: {e}", dir.display()))
        .map(|entry| entry.expect("a corpus entry").path())
        .filter(|p| p.is_file())
        .map(|p| {
            let bytes = std::fs::read(&p).expect("a readable corpus file");
            (p.file_name().unwrap().to_string_lossy().into_owned(), bytes)
        })
        .collect();
    files.sort();
    files
}

#[test]
fn the_libfuzzer_decode_corpus_keeps_the_contract() {
    let files = corpus("decode");
    // The 14 golden seeds at least, plus whatever the fuzzer kept.
    assert!(files.len() >= 14, "only {} corpus files", files.len());
    let mut accepted_n = 0;
    for (name, bytes) in &files {
        match check_decode(bytes) {
            Ok(Some(_)) => accepted_n += 1,
            Ok(None) => {}
            Err(breach) => panic!("corpus file {name}: {breach}"),
        }
        let mut wire = Wire::default();
        wire.receive(bytes, Channel::Datagram);
        let c = wire.counters();
        assert_eq!(c.received + c.invalid + c.stale, 1, "{name}");
    }
    // The golden seeds are valid envelopes, so some inputs are accepted: the check above is
    // not vacuous.
    assert!(accepted_n >= 14, "{accepted_n} accepted");
}

#[test]
fn the_libfuzzer_control_frames_corpus_never_breaks_the_frame_decoder() {
    let files = corpus("control_frames");
    assert!(!files.is_empty());
    let mut frames_n = 0;
    for (name, bytes) in &files {
        let Some((&cut, stream)) = bytes.split_first() else {
            continue;
        };
        let mut decoder = FrameDecoder::new();
        'read: for chunk in stream.chunks(usize::from(cut) + 1) {
            decoder.push(chunk);
            loop {
                match decoder.next_frame() {
                    Ok(Some(frame)) => {
                        assert!((1..=MAX_ENCODED_LEN).contains(&frame.len()), "{name}");
                        frames_n += 1;
                        let _ = check_decode(&frame).unwrap_or_else(|b| panic!("{name}: {b}"));
                    }
                    Ok(None) => break,
                    Err(_) => break 'read,
                }
            }
        }
    }
    assert!(frames_n > 0, "no corpus file held a whole frame");
}
