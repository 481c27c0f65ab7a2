//! ROS 1 (feature `ros`): a small native client — XML-RPC to the master and between nodes,
//! TCPROS for topics — and [`RosHsr`](hsr::RosHsr), the HSR-B's ROS interface as the HAL's
//! device traits.
//!
//! | module | owns |
//! |---|---|
//! | [`wire`] | the ROS 1 serialisation format |
//! | [`msg`] | the message types used, with their MD5 sums |
//! | [`xmlrpc`] | the XML-RPC subset of the master and slave APIs |
//! | [`node`] | a node: registration, slave API, publishers, subscribers, master watch |
//! | [`hsr`] | the HSR-B backend: topic table, joint picking, depth reprojection, stamps |
//! | [`bag`] | a reader of the bags `rosbag record` writes (format 2.0, uncompressed) |
//!
//! The client is synchronous `std::net` with a thread per connection (no async runtime): the
//! control thread never blocks on the graph, it reads the latest samples under short locks and
//! writes commands with a bounded write timeout. It speaks TCPROS only (no UDPROS), serves no
//! services, and does not read the parameter server.

pub mod bag;
pub mod hsr;
pub mod msg;
pub mod node;
pub mod wire;
pub mod xmlrpc;
