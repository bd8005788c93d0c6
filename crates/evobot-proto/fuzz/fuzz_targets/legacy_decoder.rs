//! Arbitrary bytes in arbitrary chunks into both legacy decoders (the
//! server's `UplinkDecoder` and the virtual robot's `CommandDecoder`): no
//! panic, and the same output and reject counts whatever the chunking.
#![no_main]

use evobot_proto::legacy::{CommandDecoder, UplinkDecoder, UplinkLimits};
use evobot_proto_fuzz::chunks;
use libfuzzer_sys::fuzz_target;

/// Feed `stream` in pieces of the given sizes (cycled) through `feed`,
/// draining with `poll` after each piece.
fn run<D, T>(
    decoder: &mut D,
    stream: &[u8],
    sizes: &[usize],
    feed: fn(&mut D, &[u8]),
    poll: fn(&mut D) -> Option<T>,
) -> Vec<T> {
    let mut out = Vec::new();
    let mut rest = stream;
    for &n in sizes.iter().cycle() {
        if rest.is_empty() {
            break;
        }
        let n = n.min(rest.len());
        feed(decoder, &rest[..n]);
        rest = &rest[n..];
        out.extend(std::iter::from_fn(|| poll(decoder)));
    }
    out
}

fuzz_target!(|data: &[u8]| {
    let (sizes, stream) = chunks(data);
    let whole = [stream.len().max(1)];

    let mut up = UplinkDecoder::new(UplinkLimits::default());
    let mut up1 = UplinkDecoder::new(UplinkLimits::default());
    let got = run(
        &mut up,
        stream,
        &sizes,
        UplinkDecoder::feed,
        UplinkDecoder::poll,
    );
    let got1 = run(
        &mut up1,
        stream,
        &whole,
        UplinkDecoder::feed,
        UplinkDecoder::poll,
    );
    assert_eq!(got, got1);
    assert_eq!(up.rejects(), up1.rejects());

    let mut cmd = CommandDecoder::new();
    let mut cmd1 = CommandDecoder::new();
    let got = run(
        &mut cmd,
        stream,
        &sizes,
        CommandDecoder::feed,
        CommandDecoder::poll,
    );
    let got1 = run(
        &mut cmd1,
        stream,
        &whole,
        CommandDecoder::feed,
        CommandDecoder::poll,
    );
    assert_eq!(got, got1);
    assert_eq!(cmd.rejects(), cmd1.rejects());
});
