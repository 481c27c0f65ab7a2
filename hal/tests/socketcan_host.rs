//! The SocketCAN backend on a kernel without CAN support (this host): opening fails with an
//! error the HAL recognises as "not available here", not a crash. The real round trip runs in
//! the VM (`scripts/vm-can-test.sh`).
#![cfg(feature = "socketcan")]

use ramm_hal::socketcan::{SocketCanLink, is_unavailable};
use std::time::Duration;

/// `RAMM_EXPECT_VCAN=1` requires vcan0 to open, `=0` requires "not available here"; unset,
/// either passes and the outcome is printed.
#[test]
fn opening_vcan0_either_works_or_is_reported_as_unavailable() {
    let expect = std::env::var("RAMM_EXPECT_VCAN").ok();
    match SocketCanLink::open("vcan0", Duration::ZERO) {
        Ok(_) => {
            eprintln!("socketcan_host: this kernel has vcan0");
            assert_ne!(expect.as_deref(), Some("0"), "vcan0 opened; RAMM_EXPECT_VCAN=0");
        }
        Err(e) => {
            assert!(is_unavailable(&e), "unexpected error: {e} ({:?})", e.raw_os_error());
            eprintln!("socketcan_host: vcan0 not available here ({e})");
            assert_ne!(expect.as_deref(), Some("1"), "vcan0 did not open: {e}");
        }
    }
}

#[test]
fn error_classification() {
    use embedded_can::blocking::Can;
    use ramm_hal::can::{CanLink, LinkFault};
    let timeout = socketcan::Error::Io(std::io::ErrorKind::TimedOut.into());
    assert_eq!(SocketCanLink::classify(&timeout), LinkFault::NoFrame);
    let full = socketcan::Error::Io(std::io::Error::from_raw_os_error(libc_enobufs()));
    assert_eq!(SocketCanLink::classify(&full), LinkFault::TxFull);
    let _ = <SocketCanLink as Can>::transmit;
    // Error frames: bus-off (CAN_ERR_BUSOFF = 0x40) and a protocol violation (CAN_ERR_PROT).
    let busoff = socketcan::CanErrorFrame::new_error(0x40, &[0; 8]).unwrap().into_error();
    assert_eq!(SocketCanLink::classify(&socketcan::Error::Can(busoff)), LinkFault::BusOff);
    let prot = socketcan::CanErrorFrame::new_error(0x08, &[0, 0, 0x08, 0, 0, 0, 0, 0])
        .unwrap()
        .into_error();
    assert!(matches!(
        SocketCanLink::classify(&socketcan::Error::Can(prot)),
        LinkFault::ErrorFrame(_)
    ));
}

fn libc_enobufs() -> i32 {
    105 // ENOBUFS on Linux
}
