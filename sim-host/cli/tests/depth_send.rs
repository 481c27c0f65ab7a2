//! `ramm depth-send` over a real UDP socket on loopback, received by the controller's depth-link
//! buffer: every frame sent arrives whole, and frames differ (the scene moves).

use ramm_hal::depth_link::DepthAssembler;
use ramm_hal::units::Instant;
use std::net::UdpSocket;
use std::process::Command;
use std::time::Duration;

#[test]
fn the_simulators_frames_arrive_whole_over_udp() {
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let to = rx.local_addr().unwrap().to_string();
    let frames = 6;
    let child = std::thread::spawn(move || {
        Command::new(env!("CARGO_BIN_EXE_ramm"))
            .args(["depth-send", "--to", &to, "--frames", &frames.to_string(), "--hz", "20"])
            .output()
            .unwrap()
    });
    let mut assembler = DepthAssembler::new();
    let mut buf = [0u8; 2048];
    let (mut published, mut hashes) = (0, Vec::new());
    let start = std::time::Instant::now();
    while published < frames {
        let (n, _) = rx.recv_from(&mut buf).expect("a datagram within the timeout");
        let now = Instant::from_micros(start.elapsed().as_micros() as u64);
        assert!(n <= 1472, "one datagram on a 1 500-byte MTU: {n}");
        if assembler.push(now, &buf[..n]).unwrap() {
            published += 1;
            let (stamp, frame) = assembler.latest().unwrap();
            assert!(stamp <= now);
            hashes.push(frame.iter().map(|d| d.to_bits() as u64).sum::<u64>());
            assert!(frame.iter().any(|&d| d > 0.3), "a depth image, not zeros");
        }
    }
    let out = child.join().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s = assembler.stats();
    assert_eq!((s.frames, s.chunks, s.malformed, s.incomplete), (6, 6 * 7, 0, 0));
    hashes.dedup();
    assert!(hashes.len() > 1, "the frames change as the scripted robot drives");
}

#[test]
fn bad_rates_and_chunk_sizes_are_refused() {
    for (flag, value) in
        [("--hz", "0"), ("--hz", "nan"), ("--chunk-len", "2000"), ("--chunk-len", "20")]
    {
        let out = Command::new(env!("CARGO_BIN_EXE_ramm"))
            .args(["depth-send", "--to", "127.0.0.1:9", "--frames", "1", flag, value])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(flag), "{flag} {value}: {err}");
    }
}
