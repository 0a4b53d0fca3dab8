//! Golden bytes: the wire format, frozen. If one of these fails, the format changed: bump
//! `PROTOCOL_VERSION` and update the bytes on purpose, or undo the change.

mod support;

use support::{from_hex, goldens, HEADER};
use teleop_wire::*;

#[test]
fn encode_gives_the_golden_bytes() {
    for g in goldens() {
        let hex: String = encode(&g.envelope)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        let want: String = HEADER.iter().chain(g.body_hex).copied().collect();
        assert_eq!(hex, want, "{}", g.name);
    }
}

#[test]
fn golden_bytes_decode_to_the_message() {
    for g in goldens() {
        assert_eq!(decode(&g.bytes()), Ok(g.envelope), "{}", g.name);
    }
}

#[test]
fn encode_into_appends() {
    let gs = goldens();
    let mut buf = vec![0xaa];
    for g in &gs {
        encode_into(&g.envelope, &mut buf);
    }
    let mut want = vec![0xaa];
    for g in &gs {
        want.extend(g.bytes());
    }
    assert_eq!(buf, want);
}

#[test]
fn the_header_is_version_seq_sent_us_little_endian() {
    let e = Envelope::new(1, 2, Message::Reset);
    assert_eq!(e.version, PROTOCOL_VERSION);
    assert_eq!(
        encode(&e),
        from_hex(
            "0300_0100000000000000_0200000000000000_08000000"
                .replace('_', "")
                .as_str()
        )
    );
}

#[test]
fn every_mode_has_its_wire_index() {
    for (index, mode) in Mode::ALL.into_iter().enumerate() {
        let bytes = encode(&Envelope::new(
            0,
            0,
            Message::ModeSwitch(ModeSwitch { mode, at_seq: 0 }),
        ));
        assert_eq!(&bytes[22..26], &(index as u32).to_le_bytes(), "{mode}");
    }
}

#[test]
fn every_envelope_fits_well_inside_the_limit() {
    let longest = goldens().iter().map(|g| g.bytes().len()).max().unwrap();
    assert_eq!(longest, 18 + 4 + 4 + 3 * 8 + 4 * 8 + 1 + 8);
    assert!(longest * 8 < MAX_ENCODED_LEN);
}
