//! What the fuzz targets and the corpus generator (`src/bin/make_corpus.rs`)
//! share: how a fuzz input is split into a chunking and a stream.

/// Split a fuzz input: the first byte seeds the chunk sizes (16 sizes in
/// 1..=64, cycled by the targets), the rest is the stream. An empty input is
/// an empty stream fed one byte at a time.
///
/// ```
/// let (sizes, stream) = evobot_proto_fuzz::chunks(&[7, 1, 2, 3]);
/// assert_eq!(sizes.len(), 16);
/// assert!(sizes.iter().all(|&n| (1..=64).contains(&n)));
/// assert_eq!(stream, [1, 2, 3]);
/// ```
pub fn chunks(data: &[u8]) -> (Vec<usize>, &[u8]) {
    let Some((&seed, stream)) = data.split_first() else {
        return (vec![1], data);
    };
    let mut x = u32::from(seed) | 1;
    let sizes = (0..16)
        .map(|_| {
            // xorshift32: cheap, deterministic chunk sizes 1..=64.
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            1 + (x % 64) as usize
        })
        .collect();
    (sizes, stream)
}
