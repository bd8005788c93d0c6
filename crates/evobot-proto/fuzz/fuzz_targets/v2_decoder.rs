//! Arbitrary bytes in arbitrary chunks into the v2 decoder. Besides "no
//! panic", it checks what the decoder promises: the buffer never exceeds
//! one maximal frame nor reallocates, every byte is accounted for, the
//! result does not depend on the chunking, and accepted frames re-encode
//! to frames the decoder accepts again.
#![no_main]

use evobot_proto::v2::{Decoder, Frame, Limits, encode};
use evobot_proto_fuzz::chunks;
use libfuzzer_sys::fuzz_target;

fn run(stream: &[u8], sizes: &[usize]) -> (Vec<Frame>, Decoder) {
    let mut decoder = Decoder::new(Limits::default());
    let capacity = decoder.buffer_capacity();
    let mut frames = Vec::new();
    let mut rest = stream;
    for &n in sizes.iter().cycle() {
        if rest.is_empty() {
            break;
        }
        let n = n.min(rest.len());
        decoder.feed(&rest[..n]);
        rest = &rest[n..];
        assert!(decoder.buffered() <= decoder.max_buffered());
        assert_eq!(decoder.buffer_capacity(), capacity);
        frames.extend(std::iter::from_fn(|| decoder.poll()));
    }
    (frames, decoder)
}

fuzz_target!(|data: &[u8]| {
    let (sizes, stream) = chunks(data);
    let (frames, decoder) = run(stream, &sizes);
    assert_eq!(
        decoder.bytes_accepted() + decoder.rejects().bytes_discarded + decoder.buffered() as u64,
        stream.len() as u64
    );
    let (frames1, decoder1) = run(stream, &[stream.len().max(1)]);
    assert_eq!(frames, frames1);
    assert_eq!(decoder.rejects(), decoder1.rejects());
    for frame in frames {
        let mut bytes = Vec::new();
        encode(&frame, &mut bytes).expect("an accepted frame re-encodes");
        let (again, _) = run(&bytes, &[bytes.len()]);
        assert_eq!(again, vec![frame]);
    }
});
