//! `ramm-hal`: how `ramm-core`'s bounded commands reach the Toyota HSR, and its measurements
//! come back.
//!
//! | module | owns | no_std |
//! |---|---|---|
//! | [`units`], [`types`] | unit-carrying scalars, time, twists, arm poses, joint states, odometry | ✓ |
//! | [`error`] | [`ErrorType`](error::ErrorType), [`Error::kind`](error::Error::kind), the `#[non_exhaustive]` [`ErrorKind`](error::ErrorKind) | ✓ |
//! | [`device`] | the device traits: base, arm, gripper, joint/odometry/depth sensors, e-stop, clock, poll | ✓ |
//! | [`limits`] | the HSR envelope from `hsr_facts.yaml` | ✓ |
//! | [`kinematics`] | arm forward kinematics to the end effector | ✓ |
//! | [`protocol`] | the ramm CAN protocol: message specs, codec, sequence counters | ✓ |
//! | [`can`] | frame type, [`CanLink`](can::CanLink), the controller-side driver [`HsrCan`](can::HsrCan), the interrupt-fed [`QueuedLink`](can::QueuedLink), candump records | ✓ |
//! | [`node`] | a simulated HSR drive/arm node (the robot side of the protocol) | ✓ |
//! | [`vbus`] | an in-process virtual CAN bus with fault injection | ✓ |
//! | [`safety`] | the safety layer every command passes through | ✓ |
//! | [`schedule`] | the drift-free 30 Hz schedule and its overrun rule; a manual clock | ✓ |
//! | [`cycle`] | one control tick through the device traits (sense → policy → safety → actuate) | ✓ |
//! | [`depth_link`] | depth frames in chunks over their own link (UDP or CAN FD): format, encoder, the controller's receive buffer | ✓ |
//! | [`operator`], [`session`] | β, goal and episodes from the operator's frames; a cycle run by them | ✓ |
//! | [`sim`] | the sim backend over any [`SimWorld`](sim::SimWorld) | ✓ |
//! | `mock` | a recording mock robot (feature `std`) | |
//! | `runner`, `rt` | the real-time runner, `SCHED_FIFO`/`mlockall` (feature `std`) | |
//! | `socketcan` | the Linux SocketCAN backend (feature `socketcan`) | |
//! | `ros` | a ROS 1 client and the HSR-B's ROS interface as a backend (feature `ros`) | |
//!
//! Backends of the device traits: [`HsrCan`](can::HsrCan) (over SocketCAN, the virtual bus or
//! an MCU driver), [`SimBackend`](sim::SimBackend) and `MockRobot`. Every command goes
//! through [`Cycle`](cycle::Cycle) and [`Safety`](safety::Safety).
//!
#![doc = include_str!("../README.md")]
#![no_std]
#![deny(missing_docs)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::unreachable,
        clippy::todo,
        clippy::unimplemented
    )
)]

#[cfg(feature = "std")]
extern crate std;

pub mod can;
pub mod cycle;
pub mod depth_link;
pub mod device;
pub mod error;
pub mod kinematics;
pub mod limits;
pub mod node;
pub mod operator;
pub mod protocol;
pub mod safety;
pub mod schedule;
pub mod session;
pub mod sim;
pub mod types;
pub mod units;
pub mod vbus;
pub mod watchdog;

#[cfg(feature = "std")]
pub mod mock;
#[cfg(feature = "ros")]
pub mod ros;
#[cfg(feature = "std")]
pub mod rt;
#[cfg(feature = "std")]
pub mod runner;
#[cfg(feature = "socketcan")]
pub mod socketcan;

/// The core this HAL carries commands for.
pub use ramm_core as core_crate;
