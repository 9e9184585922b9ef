//! Syslink codec: golden frame, every chunk size, corruption and resync, proptest round trips.

use firmware_protocol::link::syslink::{
    checksum, encode, encode_crtp, SyslinkDecoder, SyslinkError, SyslinkFrame, SyslinkType,
    MAX_DATA_LEN, MAX_FRAME_LEN,
};
use proptest::prelude::*;

/// A CRTP null poll as syslink RADIO_RAW, checksum computed by hand:
/// bytes 00 01 FF → a: 00, 01, 00 ; b: 00, 01, 01.
#[test]
fn golden_frame() {
    let mut out = [0xA5u8; 16];
    let n = encode_crtp(&[0xFF], &mut out).unwrap();
    assert_eq!(&out[..n], &[0xBC, 0xCF, 0x00, 0x01, 0xFF, 0x00, 0x01]);
    assert_eq!(out[n], 0xA5, "nothing written past the frame");
    // Battery voltage type 0x12, 4 data bytes 1.0f32 LE = 00 00 80 3F.
    let n = encode(SyslinkType::PmBatteryVoltage, &[0, 0, 0x80, 0x3F], &mut out).unwrap();
    // a: 12,16,16,16,96,d5 ; b: 12,28,3e,54,ea,bf
    assert_eq!(
        &out[..n],
        &[0xBC, 0xCF, 0x12, 0x04, 0, 0, 0x80, 0x3F, 0xD5, 0xBF]
    );
    assert_eq!(checksum(0x12, &[0, 0, 0x80, 0x3F]), [0xD5, 0xBF]);
}

#[test]
fn encoder_refuses_oversize_and_short_buffers() {
    let mut out = [0u8; MAX_FRAME_LEN];
    assert_eq!(
        encode(SyslinkType::RadioRaw, &[0; MAX_DATA_LEN + 1], &mut out),
        Err(SyslinkError::DataTooLong {
            len: MAX_DATA_LEN + 1
        })
    );
    assert_eq!(
        encode(SyslinkType::RadioRaw, &[1, 2, 3], &mut out[..8]),
        Err(SyslinkError::BufferTooSmall { needed: 9, got: 8 })
    );
    assert!(SyslinkFrame::new(SyslinkType::RadioRaw, &[0; MAX_DATA_LEN + 1]).is_err());
}

fn stream(frames: &[(u8, Vec<u8>)]) -> Vec<u8> {
    let mut out = Vec::new();
    for (kind, data) in frames {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(SyslinkType::from_byte(*kind), data, &mut buf).unwrap();
        out.extend_from_slice(&buf[..n]);
    }
    out
}

fn decode_in_chunks(bytes: &[u8], chunk: usize) -> (Vec<SyslinkFrame>, Vec<SyslinkError>) {
    let mut decoder = SyslinkDecoder::new();
    let mut frames = Vec::new();
    let mut errors = Vec::new();
    for c in bytes.chunks(chunk.max(1)) {
        decoder.feed(c, |r| match r {
            Ok(f) => frames.push(f),
            Err(e) => errors.push(e),
        });
    }
    (frames, errors)
}

#[test]
fn every_chunk_size_gives_the_same_frames() {
    let input: Vec<(u8, Vec<u8>)> = vec![
        (0x00, vec![0x7C, 0x06, 1, 2, 3]),
        (0x00, vec![]),
        (0x04, vec![60]),
        (0x00, (0..31).collect()),
        (0x13, vec![0xBC, 0xCF, 0xBC]),
        (0x00, (0..MAX_DATA_LEN as u8).collect()),
    ];
    let bytes = stream(&input);
    for chunk in 1..=bytes.len() {
        let (frames, errors) = decode_in_chunks(&bytes, chunk);
        assert!(errors.is_empty(), "chunk {chunk}: {errors:?}");
        let got: Vec<(u8, Vec<u8>)> = frames
            .iter()
            .map(|f| (f.kind.to_byte(), f.data().to_vec()))
            .collect();
        assert_eq!(got, input, "chunk size {chunk}");
    }
}

#[test]
fn garbage_between_frames_is_skipped() {
    let mut bytes = vec![0x00, 0xBC, 0x11, 0xCF, 0xBC];
    bytes.extend(stream(&[(0, vec![0xFF])]));
    bytes.extend([0xBC, 0xBC, 0xCF]); // incomplete tail stays pending
    let mut d = SyslinkDecoder::new();
    let out = d.feed_collect(&bytes);
    assert_eq!(out.len(), 1);
    assert_eq!(out[0].unwrap().data(), &[0xFF]);
    assert_eq!(d.pending_len(), 2);
    assert_eq!(d.stats().skipped_bytes, 6);
}

#[test]
fn corrupted_checksum_is_reported_with_offset_and_next_frame_survives() {
    let input = vec![(0u8, vec![1, 2, 3]), (0u8, vec![4, 5])];
    let mut bytes = stream(&input);
    bytes[7] ^= 0x01; // first frame's ck_a (offset 4 + 3)
    let (frames, errors) = decode_in_chunks(&bytes, 1);
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].data(), &[4, 5]);
    match errors.as_slice() {
        [SyslinkError::ChecksumMismatch { offset: 0, .. }] => {}
        other => panic!("{other:?}"),
    }
}

/// A corrupted length byte makes the first frame swallow the second; the decoder must
/// rescan and still find the second frame.
#[test]
fn corrupted_length_swallowing_next_frame_resyncs() {
    let input = vec![(0u8, vec![9; 4]), (0u8, vec![7, 7, 7])];
    let mut bytes = stream(&input);
    bytes[3] = 12; // claims 12 data bytes: covers the whole second frame
    bytes.extend(stream(&[(0u8, vec![1])]));
    for chunk in 1..=bytes.len() {
        let (frames, errors) = decode_in_chunks(&bytes, chunk);
        let datas: Vec<Vec<u8>> = frames.iter().map(|f| f.data().to_vec()).collect();
        assert_eq!(datas, vec![vec![7, 7, 7], vec![1]], "chunk {chunk}");
        assert_eq!(errors.len(), 1, "chunk {chunk}: {errors:?}");
    }
}

#[test]
fn oversize_length_is_an_error_not_a_stall() {
    let mut bytes = vec![0xBC, 0xCF, 0x00, 200];
    bytes.extend(stream(&[(0u8, vec![3])]));
    let (frames, errors) = decode_in_chunks(&bytes, 3);
    assert_eq!(frames.len(), 1);
    assert_eq!(
        errors,
        vec![SyslinkError::LengthTooLarge {
            offset: 0,
            len: 200
        }]
    );
}

proptest! {
    #[test]
    fn round_trip_any_frames_any_chunking(
        frames in prop::collection::vec((any::<u8>(), prop::collection::vec(any::<u8>(), 0..=MAX_DATA_LEN)), 0..8),
        chunk in 1usize..80,
    ) {
        let bytes = stream(&frames);
        let (got, errors) = decode_in_chunks(&bytes, chunk);
        prop_assert!(errors.is_empty());
        let got: Vec<(u8, Vec<u8>)> = got.iter().map(|f| (f.kind.to_byte(), f.data().to_vec())).collect();
        prop_assert_eq!(got, frames);
    }

    /// Arbitrary bytes never panic, and a valid frame after garbage is always found once
    /// enough later bytes arrive to close a candidate the garbage opened (its start bytes
    /// followed by a length that reaches past the real frame).
    #[test]
    fn garbage_then_frame_is_recovered(
        garbage in prop::collection::vec(any::<u8>(), 0..200),
        data in prop::collection::vec(any::<u8>(), 0..=30),
        chunk in 1usize..50,
    ) {
        let mut bytes = garbage.clone();
        let frame = stream(&[(0u8, data.clone())]);
        bytes.extend_from_slice(&frame);
        bytes.extend(std::iter::repeat_n(0u8, MAX_DATA_LEN + 8));
        let (got, _errors) = decode_in_chunks(&bytes, chunk);
        prop_assert!(got.iter().any(|f| f.data() == data.as_slice()), "{got:?}");
    }

    /// Flipping any one byte of a two-frame stream never loses the untouched frame, once
    /// enough later bytes arrive to close a candidate whose length byte was enlarged
    /// (unless the corruption happens to form a frame with a valid checksum, 1 in 65536).
    #[test]
    fn single_corruption_loses_at_most_the_hit_frame(
        a in prop::collection::vec(any::<u8>(), 0..=30),
        b in prop::collection::vec(any::<u8>(), 0..=30),
        pos in any::<prop::sample::Index>(),
        flip in 1u8..=255,
    ) {
        let first = stream(&[(0u8, a.clone())]);
        let mut bytes = first.clone();
        bytes.extend(stream(&[(0u8, b.clone())]));
        let i = pos.index(first.len());
        bytes[i] ^= flip;
        bytes.extend([0u8; MAX_FRAME_LEN]);
        let (got, _) = decode_in_chunks(&bytes, 1);
        let spurious = got.iter().any(|f| f.data() != &a[..] && f.data() != &b[..]);
        prop_assert!(spurious || got.iter().any(|f| f.data() == &b[..]));
    }
}
