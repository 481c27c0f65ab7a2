//! The depth link: frames out of the encoder, chunks lost, reordered, repeated, corrupted or
//! malformed on the way, and what the controller's receive buffer publishes.

use proptest::prelude::*;
use ramm_core::obs::DEPTH_LEN;
use ramm_hal::depth_link::{
    ChunkError, DepthAssembler, HEADER_LEN, MAX_CHUNK_LEN, chunks_for, encode,
};
use ramm_hal::units::{Duration, Instant};

/// The two links' chunk sizes: a UDP datagram and a CAN FD frame.
const UDP: usize = MAX_CHUNK_LEN;
const CAN_FD: usize = 64;

/// A frame whose pixels all differ from frame to frame, with no-return pixels among them.
fn frame(k: u32) -> Vec<f32> {
    (0..DEPTH_LEN)
        .map(|i| {
            if (i as u32 + k).is_multiple_of(97) {
                0.0
            } else {
                0.3 + ((i as u32 * 7 + k * 13) % 5000) as f32 * 1e-3
            }
        })
        .collect()
}

/// What the receiver must publish for `depth`: millimetres, back in metres; no return as NaN.
fn on_the_wire(depth: &[f32]) -> Vec<u32> {
    let m = |d: f32| if d > 0.0 { (d * 1000.0).round() * 1e-3 } else { f32::NAN };
    depth.iter().map(|&d| m(d).to_bits()).collect()
}

/// A published frame in the form of [`on_the_wire`] (bits, so NaN equals NaN).
fn bits(frame: &[f32]) -> Vec<u32> {
    frame.iter().map(|d| d.to_bits()).collect()
}

fn chunks(seq: u16, age_us: u64, depth: &[f32], len: usize) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    encode(seq, Duration::from_micros(age_us), depth, len, |c| out.push(c.to_vec())).unwrap();
    out
}

fn t(us: u64) -> Instant {
    Instant::from_micros(us)
}

#[test]
fn chunk_counts_of_the_two_links() {
    assert_eq!(chunks_for(UDP), Ok(7));
    assert_eq!(chunks_for(CAN_FD), Ok(211));
    assert_eq!(chunks_for(MAX_CHUNK_LEN + 1), Err(ChunkError::Count));
    assert_eq!(chunks_for(HEADER_LEN + 2), Err(ChunkError::Count), "2 523 chunks: too many");
    assert_eq!((chunks_for(56), chunks_for(55)), (Ok(253), Err(ChunkError::Count)), "the smallest");
    let c = chunks(0, 0, &frame(0), CAN_FD);
    assert_eq!(c.len(), 211);
    assert!(c.iter().all(|c| c.len() <= CAN_FD));
}

#[test]
fn a_frame_in_order_is_published_whole_with_its_capture_time() {
    for len in [UDP, CAN_FD] {
        let mut rx = DepthAssembler::new();
        let depth = frame(1);
        let c = chunks(5, 4_000, &depth, len);
        let n = c.len();
        for (i, chunk) in c.iter().enumerate() {
            // Chunks arrive 100 µs apart; each says how old the frame is when it leaves.
            let done = rx.push(t(1_000_000 + 100 * i as u64), chunk).unwrap();
            assert_eq!(done, i == n - 1, "chunk {i} of {n}");
        }
        let (stamp, got) = rx.latest().unwrap();
        assert_eq!(bits(got), on_the_wire(&depth));
        assert_eq!(stamp, t(1_000_000 - 4_000), "the first chunk's arrival less its age");
        assert!(got.iter().filter(|d| d.is_nan()).count() >= DEPTH_LEN / 97, "no return: NaN");
        assert_eq!((rx.stats().frames, rx.stats().chunks), (1, n as u64));
        // The controller's copy-out: once per new frame.
        let (mut out, mut held) = (Box::new([0.0f32; DEPTH_LEN]), Instant::ZERO);
        assert!(rx.copy_if_new(&mut out, &mut held));
        assert_eq!((bits(&out[..]), held), (on_the_wire(&depth), stamp));
        assert!(!rx.copy_if_new(&mut out, &mut held), "the same frame is not copied again");
    }
}

#[test]
fn a_lost_chunk_publishes_nothing_and_the_next_frame_comes_through() {
    let mut rx = DepthAssembler::new();
    let a = chunks(1, 0, &frame(1), UDP);
    let b = chunks(2, 0, &frame(2), UDP);
    for (i, c) in a.iter().enumerate().filter(|(i, _)| *i != 3) {
        assert_eq!(rx.push(t(i as u64), c), Ok(false));
    }
    assert!(rx.latest().is_none(), "no partial frame");
    for c in &b {
        rx.push(t(10), c).unwrap();
    }
    assert_eq!(bits(rx.latest().unwrap().1), on_the_wire(&frame(2)));
    assert_eq!(rx.stats().incomplete, 1);
    // The missing chunk of frame 1 arriving late is stale now.
    assert_eq!(rx.push(t(11), &a[3]), Err(ChunkError::Stale));
}

#[test]
fn a_chunk_that_would_start_past_the_frame_is_refused() {
    // 80 chunks of 64 pixels: chunk 79 would start at pixel 5 056 of 5 046.
    let mut chunk = vec![0u8; HEADER_LEN];
    chunk[..2].copy_from_slice(&[0xD7, 1]);
    chunk[4..6].copy_from_slice(&79u16.to_le_bytes());
    chunk[6..8].copy_from_slice(&80u16.to_le_bytes());
    let mut rx = DepthAssembler::new();
    assert_eq!(rx.push(t(0), &chunk), Err(ChunkError::Count));
}

#[test]
fn a_restarted_camera_node_is_followed_after_a_second_without_frames() {
    use ramm_hal::depth_link::RESYNC_AFTER;
    let mut rx = DepthAssembler::new();
    for c in chunks(500, 0, &frame(1), UDP) {
        rx.push(t(0), &c).unwrap();
    }
    // The node restarts at sequence number 0: stale while frame 500 is recent ...
    let restarted = chunks(0, 0, &frame(2), UDP);
    assert_eq!(rx.push(t(100_000), &restarted[0]), Err(ChunkError::Stale));
    // ... and a new frame once nothing was published for RESYNC_AFTER.
    let later = RESYNC_AFTER.as_micros() + 1;
    for c in &restarted {
        rx.push(t(later), c).unwrap();
    }
    assert_eq!(bits(rx.latest().unwrap().1), on_the_wire(&frame(2)));
}

#[test]
fn a_corrupted_pixel_fails_the_crc_and_nothing_is_published() {
    let mut rx = DepthAssembler::new();
    let mut c = chunks(1, 0, &frame(1), UDP);
    c[2][HEADER_LEN + 10] ^= 0x01;
    for chunk in &c {
        assert_eq!(rx.push(t(0), chunk), Ok(false));
    }
    assert!(rx.latest().is_none());
    assert_eq!(rx.stats().crc_mismatch, 1);
}

#[test]
fn a_chunk_with_a_sequence_number_far_ahead_holds_the_receiver_for_the_timeout_at_most() {
    use ramm_hal::depth_link::BUILD_TIMEOUT;
    let mut rx = DepthAssembler::new();
    let mut bogus = chunks(1, 0, &frame(1), UDP)[0].clone();
    bogus[2..4].copy_from_slice(&30_000u16.to_le_bytes());
    assert_eq!(rx.push(t(0), &bogus), Ok(false));
    // Frame 2, 100 ms later: older than the frame being built, so stale.
    let f2 = chunks(2, 0, &frame(2), UDP);
    assert_eq!(rx.push(t(100_000), &f2[0]), Err(ChunkError::Stale));
    // Frame 3 after the timeout: the bogus frame is abandoned and frame 3 comes through.
    let later = BUILD_TIMEOUT.as_micros() + 1;
    for c in chunks(3, 0, &frame(3), UDP) {
        rx.push(t(later), &c).unwrap();
    }
    assert_eq!(bits(rx.latest().unwrap().1), on_the_wire(&frame(3)));
    assert_eq!(rx.stats().incomplete, 1);
}

#[test]
fn malformed_chunks_are_refused_and_counted() {
    let mut rx = DepthAssembler::new();
    let good = chunks(1, 0, &frame(1), UDP);
    let mut bad_magic = good[0].clone();
    bad_magic[0] = 0;
    let mut bad_count = good[0].clone();
    bad_count[6] = 0;
    bad_count[7] = 0;
    let mut bad_index = good[0].clone();
    bad_index[4] = 7; // of 7
    let short = good[0][..HEADER_LEN + 10].to_vec();
    let cases: [(&[u8], ChunkError); 5] = [
        (&good[0][..5], ChunkError::Header),
        (&bad_magic, ChunkError::Header),
        (&bad_count, ChunkError::Count),
        (&bad_index, ChunkError::Count),
        (&short, ChunkError::Length),
    ];
    for (chunk, want) in cases {
        assert_eq!(rx.push(t(0), chunk), Err(want));
    }
    assert_eq!(rx.stats().malformed, 5);
    // A chunk claiming another CRC for the same frame drops the frame being built.
    rx.push(t(0), &good[0]).unwrap();
    let mut other_crc = good[1].clone();
    other_crc[12] ^= 0xFF;
    assert_eq!(rx.push(t(0), &other_crc), Err(ChunkError::Inconsistent));
    assert_eq!(rx.push(t(0), &good[0]), Ok(false), "frame 1 starts again");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Three frames over a lossy link that reorders, repeats and flips bits (in the header too):
    /// whatever is published is exactly one of the frames sent, in sending order, and a frame
    /// whose chunks all arrived intact is published.
    #[test]
    fn only_whole_frames_sent_are_published(
        drop in proptest::collection::vec(any::<bool>(), 21),
        flip in proptest::collection::vec(0u8..40, 21),
        order in proptest::collection::vec(any::<u32>(), 21),
        repeat in proptest::collection::vec(0u8..8, 21),
    ) {
        let frames: Vec<Vec<f32>> = (0..3).map(frame).collect();
        let mut rx = DepthAssembler::new();
        let mut last_seen: Option<usize> = None;
        for (k, depth) in frames.iter().enumerate() {
            let mut sent: Vec<(u32, Vec<u8>)> = Vec::new();
            let mut intact = true;
            for (i, mut c) in chunks(k as u16 + 10, 0, depth, UDP).into_iter().enumerate() {
                let j = 7 * k + i;
                if drop[j] && flip[j] < 8 {
                    intact = false;
                    continue; // lost
                }
                if flip[j] == 0 {
                    let at = (order[j] as usize) % c.len();
                    c[at] ^= 1 << (order[j] % 8);
                    intact = false;
                }
                if repeat[j] == 0 {
                    sent.push((order[j] ^ 0x5555, c.clone()));
                }
                sent.push((order[j], c));
            }
            sent.sort_by_key(|(key, _)| *key);
            // Frames 300 ms apart: a frame a corrupted chunk started has timed out by the next.
            for (_, c) in &sent {
                let _ = rx.push(t(k as u64 * 300_000), c);
            }
            if let Some((_, got)) = rx.latest() {
                let which = frames.iter().position(|f| on_the_wire(f) == bits(got));
                prop_assert!(which.is_some(), "a published frame equals a frame sent");
                prop_assert!(which >= last_seen, "in sending order");
                last_seen = which;
            }
            if intact {
                prop_assert_eq!(last_seen, Some(k), "an intact frame is published");
            }
        }
    }

    /// Random chunks with a valid magic and version — random sequence numbers, indices, counts,
    /// CRCs and lengths — never panic the receiver (overflow checks on), and never publish.
    #[test]
    fn random_chunks_publish_nothing(
        chunks in proptest::collection::vec(
            (any::<u16>(), 0u16..300, 0u16..300, proptest::collection::vec(any::<u8>(), 0..1500)),
            0..50,
        )
    ) {
        let mut rx = DepthAssembler::new();
        for (seq, index, count, body) in &chunks {
            let mut c = vec![0xD7, 1];
            c.extend_from_slice(&seq.to_le_bytes());
            c.extend_from_slice(&index.to_le_bytes());
            c.extend_from_slice(&count.to_le_bytes());
            c.extend_from_slice(body);
            let _ = rx.push(t(0), &c);
        }
        prop_assert!(rx.latest().is_none());
    }
}
