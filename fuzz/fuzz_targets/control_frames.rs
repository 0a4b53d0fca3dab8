//! Fuzz target `control_frames`: any bytes, cut into pieces at fuzzer-chosen points, into
//! the control stream's frame decoder. It must never panic, never buffer more than one
//! frame's worth past a refusal, and hand back only frames within the size limit.
#![no_main]

use libfuzzer_sys::fuzz_target;
use teleop_wire::decode;
use teleop_link::control_stream::{FrameDecoder, LENGTH_PREFIX_LEN, MAX_FRAME_LEN};
use teleop_wire::MAX_ENCODED_LEN;

fuzz_target!(|data: &[u8]| {
    // The first byte chooses the piece size (1..=256), the rest is the stream.
    let Some((&cut, stream)) = data.split_first() else {
        return;
    };
    let piece = usize::from(cut) + 1;
    let mut decoder = FrameDecoder::new();
    let mut consumed = 0usize;
    'stream: for chunk in stream.chunks(piece) {
        decoder.push(chunk);
        loop {
            match decoder.next_frame() {
                Ok(Some(frame)) => {
                    assert!((1..=MAX_ENCODED_LEN).contains(&frame.len()));
                    consumed += LENGTH_PREFIX_LEN + frame.len();
                    let _ = decode(&frame);
                }
                Ok(None) => {
                    // Waiting for more: never more than one frame is held back.
                    assert!(decoder.buffered() < MAX_FRAME_LEN);
                    break;
                }
                Err(_) => break 'stream,
            }
        }
    }
    assert!(consumed <= stream.len());
    let _ = decoder.finish();
});
