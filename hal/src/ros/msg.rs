//! The ROS 1 messages the HSR backend and `ramm deploy` exchange, with their type names and MD5
//! sums (the ones `rosmsg md5 <type>` prints; the ROS test script checks each against the
//! installed message packages).

use super::wire::{DecodeError, Reader, Time, Writer};
use std::string::String;
use std::vec::Vec;

/// A ROS message type.
pub trait Message: Sized + Send + 'static {
    /// `package/Name`.
    const TYPE: &'static str;
    /// The MD5 sum of its definition.
    const MD5: &'static str;
    /// Its full definition, dependencies included (`genpy`'s `_full_text`): sent in the
    /// publisher's connection header, where recorders store it (a bag without it is unreadable
    /// to Python tools).
    const DEFINITION: &'static str;
    /// Appends the fields.
    fn encode(&self, w: &mut Writer);
    /// Reads the fields.
    ///
    /// # Errors
    /// [`DecodeError`] on truncated or malformed fields.
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError>;

    /// The serialised message.
    fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer::new();
        self.encode(&mut w);
        w.into_bytes()
    }
    /// The message in `bytes`, which it must fill exactly.
    ///
    /// # Errors
    /// [`DecodeError`].
    fn from_bytes(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut r = Reader::new(bytes);
        let m = Self::decode(&mut r)?;
        r.finish()?;
        Ok(m)
    }
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Header {
    /// Sequence number (publishers fill it in).
    pub seq: u32,
    /// When the data was measured.
    pub stamp: Time,
    /// The frame of the data.
    pub frame_id: String,
}

impl Header {
    /// A header stamped `stamp` in `frame`.
    pub fn new(stamp: Time, frame: &str) -> Self {
        Self { seq: 0, stamp, frame_id: frame.into() }
    }
    fn encode(&self, w: &mut Writer) {
        w.u32(self.seq);
        w.time(self.stamp);
        w.string(&self.frame_id);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self { seq: r.u32()?, stamp: r.time()?, frame_id: r.string()? })
    }
}

/// `geometry_msgs/Twist`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Linear velocity `[x, y, z]`.
    pub linear: [f64; 3],
    /// Angular velocity `[x, y, z]`.
    pub angular: [f64; 3],
}

impl Twist {
    fn put(&self, w: &mut Writer) {
        w.f64s(&self.linear, true);
        w.f64s(&self.angular, true);
    }
    fn get(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self { linear: r.f64_array()?, angular: r.f64_array()? })
    }
}

impl Message for Twist {
    const TYPE: &'static str = "geometry_msgs/Twist";
    const MD5: &'static str = "9f195f881246fdfa2798d1d3eebca84a";
    const DEFINITION: &'static str = include_str!("definitions/geometry_msgs__Twist.msg");
    fn encode(&self, w: &mut Writer) {
        self.put(w);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Self::get(r)
    }
}

/// `trajectory_msgs/JointTrajectoryPoint`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointTrajectoryPoint {
    /// Positions.
    pub positions: Vec<f64>,
    /// Velocities (empty: none).
    pub velocities: Vec<f64>,
    /// Accelerations (empty: none).
    pub accelerations: Vec<f64>,
    /// Efforts (empty: none).
    pub effort: Vec<f64>,
    /// When to reach the point, from the trajectory's start.
    pub time_from_start: Time,
}

/// `trajectory_msgs/JointTrajectory`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointTrajectory {
    /// Header (a zero stamp: start now).
    pub header: Header,
    /// Joint names, in the points' order.
    pub joint_names: Vec<String>,
    /// The points.
    pub points: Vec<JointTrajectoryPoint>,
}

impl Message for JointTrajectory {
    const TYPE: &'static str = "trajectory_msgs/JointTrajectory";
    const MD5: &'static str = "65b4f94a94d1ed67169da35a02f33d3f";
    const DEFINITION: &'static str =
        include_str!("definitions/trajectory_msgs__JointTrajectory.msg");
    fn encode(&self, w: &mut Writer) {
        self.header.encode(w);
        w.strings(&self.joint_names);
        w.len(self.points.len());
        for p in &self.points {
            w.f64s(&p.positions, false);
            w.f64s(&p.velocities, false);
            w.f64s(&p.accelerations, false);
            w.f64s(&p.effort, false);
            w.time(p.time_from_start);
        }
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let header = Header::decode(r)?;
        let joint_names = r.strings()?;
        let n = r.len(24)?;
        let points = (0..n)
            .map(|_| {
                Ok(JointTrajectoryPoint {
                    positions: r.f64s()?,
                    velocities: r.f64s()?,
                    accelerations: r.f64s()?,
                    effort: r.f64s()?,
                    time_from_start: r.time()?,
                })
            })
            .collect::<Result<_, DecodeError>>()?;
        Ok(Self { header, joint_names, points })
    }
}

/// `sensor_msgs/JointState`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointState {
    /// Header.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions, by name.
    pub position: Vec<f64>,
    /// Velocities, by name (may be empty).
    pub velocity: Vec<f64>,
    /// Efforts, by name (may be empty).
    pub effort: Vec<f64>,
}

impl Message for JointState {
    const TYPE: &'static str = "sensor_msgs/JointState";
    const MD5: &'static str = "3066dcd76a6cfaef579bd0f34173e9fd";
    const DEFINITION: &'static str = include_str!("definitions/sensor_msgs__JointState.msg");
    fn encode(&self, w: &mut Writer) {
        self.header.encode(w);
        w.strings(&self.name);
        w.f64s(&self.position, false);
        w.f64s(&self.velocity, false);
        w.f64s(&self.effort, false);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            header: Header::decode(r)?,
            name: r.strings()?,
            position: r.f64s()?,
            velocity: r.f64s()?,
            effort: r.f64s()?,
        })
    }
}

/// `nav_msgs/Odometry`.
#[derive(Clone, Debug, PartialEq)]
pub struct Odometry {
    /// Header (the pose's frame, usually `odom`).
    pub header: Header,
    /// The twist's frame (the base).
    pub child_frame_id: String,
    /// Position `[x, y, z]`.
    pub position: [f64; 3],
    /// Orientation quaternion `[x, y, z, w]`.
    pub orientation: [f64; 4],
    /// Row-major 6×6 pose covariance.
    pub pose_covariance: [f64; 36],
    /// Body twist.
    pub twist: Twist,
    /// Row-major 6×6 twist covariance.
    pub twist_covariance: [f64; 36],
}

impl Default for Odometry {
    fn default() -> Self {
        Self {
            header: Header::default(),
            child_frame_id: String::new(),
            position: [0.0; 3],
            orientation: [0.0, 0.0, 0.0, 1.0],
            pose_covariance: [0.0; 36],
            twist: Twist::default(),
            twist_covariance: [0.0; 36],
        }
    }
}

impl Message for Odometry {
    const TYPE: &'static str = "nav_msgs/Odometry";
    const MD5: &'static str = "cd5e73d190d741a2f92e81eda573aca7";
    const DEFINITION: &'static str = include_str!("definitions/nav_msgs__Odometry.msg");
    fn encode(&self, w: &mut Writer) {
        self.header.encode(w);
        w.string(&self.child_frame_id);
        w.f64s(&self.position, true);
        w.f64s(&self.orientation, true);
        w.f64s(&self.pose_covariance, true);
        self.twist.put(w);
        w.f64s(&self.twist_covariance, true);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            header: Header::decode(r)?,
            child_frame_id: r.string()?,
            position: r.f64_array()?,
            orientation: r.f64_array()?,
            pose_covariance: r.f64_array()?,
            twist: Twist::get(r)?,
            twist_covariance: r.f64_array()?,
        })
    }
}

/// `sensor_msgs/Image`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Image {
    /// Header (stamp: capture time).
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`32FC1`, `16UC1`, …).
    pub encoding: String,
    /// Whether multi-byte pixels are big-endian.
    pub is_bigendian: u8,
    /// Bytes from one row to the next.
    pub step: u32,
    /// The pixels.
    pub data: Vec<u8>,
}

impl Message for Image {
    const TYPE: &'static str = "sensor_msgs/Image";
    const MD5: &'static str = "060021388200f6f0f447d0fcd9c64743";
    const DEFINITION: &'static str = include_str!("definitions/sensor_msgs__Image.msg");
    fn encode(&self, w: &mut Writer) {
        self.header.encode(w);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.encoding);
        w.u8(self.is_bigendian);
        w.u32(self.step);
        w.bytes(&self.data);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            header: Header::decode(r)?,
            height: r.u32()?,
            width: r.u32()?,
            encoding: r.string()?,
            is_bigendian: r.u8()?,
            step: r.u32()?,
            data: r.bytes()?.to_vec(),
        })
    }
}

/// `sensor_msgs/CameraInfo`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CameraInfo {
    /// Header.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Distortion model name.
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Row-major 3×3 intrinsic matrix.
    pub k: [f64; 9],
    /// Rectification rotation.
    pub r: [f64; 9],
    /// Row-major 3×4 projection matrix.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest `[x_offset, y_offset, height, width]`.
    pub roi: [u32; 4],
    /// Whether the region of interest is rectified.
    pub do_rectify: bool,
}

impl Message for CameraInfo {
    const TYPE: &'static str = "sensor_msgs/CameraInfo";
    const MD5: &'static str = "c9a58c1b0b154e0e6da7578cb991d214";
    const DEFINITION: &'static str = include_str!("definitions/sensor_msgs__CameraInfo.msg");
    fn encode(&self, w: &mut Writer) {
        self.header.encode(w);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.distortion_model);
        w.f64s(&self.d, false);
        w.f64s(&self.k, true);
        w.f64s(&self.r, true);
        w.f64s(&self.p, true);
        w.u32(self.binning_x);
        w.u32(self.binning_y);
        for v in self.roi {
            w.u32(v);
        }
        w.u8(u8::from(self.do_rectify));
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            header: Header::decode(r)?,
            height: r.u32()?,
            width: r.u32()?,
            distortion_model: r.string()?,
            d: r.f64s()?,
            k: r.f64_array()?,
            r: r.f64_array()?,
            p: r.f64_array()?,
            binning_x: r.u32()?,
            binning_y: r.u32()?,
            roi: [r.u32()?, r.u32()?, r.u32()?, r.u32()?],
            do_rectify: r.u8()? != 0,
        })
    }
}

/// `std_msgs/Bool`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Bool(pub bool);

impl Message for Bool {
    const TYPE: &'static str = "std_msgs/Bool";
    const MD5: &'static str = "8b94c1b53db61fb6aed406028ad6332a";
    const DEFINITION: &'static str = include_str!("definitions/std_msgs__Bool.msg");
    fn encode(&self, w: &mut Writer) {
        w.u8(u8::from(self.0));
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self(r.u8()? != 0))
    }
}

/// `std_msgs/Float64`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Float64(pub f64);

impl Message for Float64 {
    const TYPE: &'static str = "std_msgs/Float64";
    const MD5: &'static str = "fdb28210bfa9d7c91146260178d9a584";
    const DEFINITION: &'static str = include_str!("definitions/std_msgs__Float64.msg");
    fn encode(&self, w: &mut Writer) {
        w.f64(self.0);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self(r.f64()?))
    }
}

/// `std_msgs/String`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Text(pub String);

impl Message for Text {
    const TYPE: &'static str = "std_msgs/String";
    const MD5: &'static str = "992ce8a1687cec8c8bd883ec73ca41d1";
    const DEFINITION: &'static str = include_str!("definitions/std_msgs__String.msg");
    fn encode(&self, w: &mut Writer) {
        w.string(&self.0);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self(r.string()?))
    }
}

/// `std_msgs/Empty`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Empty;

impl Message for Empty {
    const TYPE: &'static str = "std_msgs/Empty";
    const MD5: &'static str = "d41d8cd98f00b204e9800998ecf8427e";
    const DEFINITION: &'static str = include_str!("definitions/std_msgs__Empty.msg");
    fn encode(&self, _: &mut Writer) {}
    fn decode(_: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self)
    }
}

/// `geometry_msgs/PointStamped`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointStamped {
    /// Header (the point's frame).
    pub header: Header,
    /// `[x, y, z]`.
    pub point: [f64; 3],
}

impl Message for PointStamped {
    const TYPE: &'static str = "geometry_msgs/PointStamped";
    const MD5: &'static str = "c63aecb41bfdfd6b7e1fac37c7cbe7bf";
    const DEFINITION: &'static str = include_str!("definitions/geometry_msgs__PointStamped.msg");
    fn encode(&self, w: &mut Writer) {
        self.header.encode(w);
        w.f64s(&self.point, true);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self { header: Header::decode(r)?, point: r.f64_array()? })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec;

    #[test]
    fn a_header_is_laid_out_as_genpy_writes_it() {
        let h = Header { seq: 7, stamp: Time { sec: 1, nsec: 2 }, frame_id: "odom".into() };
        let mut w = Writer::new();
        h.encode(&mut w);
        assert_eq!(
            w.into_bytes(),
            [7, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 4, 0, 0, 0, b'o', b'd', b'o', b'm']
        );
    }

    #[test]
    fn messages_round_trip_and_refuse_truncation_and_trailing_bytes() {
        let t = JointTrajectory {
            header: Header::new(Time { sec: 3, nsec: 4 }, "base"),
            joint_names: vec!["a".into(), "b".into()],
            points: vec![JointTrajectoryPoint {
                positions: vec![1.0, 2.0],
                time_from_start: Time { sec: 0, nsec: 100_000_000 },
                ..Default::default()
            }],
        };
        let b = t.to_bytes();
        assert_eq!(JointTrajectory::from_bytes(&b), Ok(t));
        for n in 0..b.len() {
            assert!(JointTrajectory::from_bytes(&b[..n]).is_err(), "{n} bytes decoded");
        }
        let mut long = b.clone();
        long.push(0);
        assert_eq!(JointTrajectory::from_bytes(&long), Err(DecodeError::Trailing(1)));
        let o = Odometry { position: [1.0, 2.0, 0.0], ..Default::default() };
        assert_eq!(Odometry::from_bytes(&o.to_bytes()), Ok(o));
        let c =
            CameraInfo { k: [1.0; 9], roi: [1, 2, 3, 4], do_rectify: true, ..Default::default() };
        assert_eq!(CameraInfo::from_bytes(&c.to_bytes()), Ok(c));
    }

    #[test]
    fn a_length_prefix_beyond_the_message_is_refused_before_allocating() {
        // An image claiming 4 GiB of pixels in a 40-byte message.
        let mut w = Writer::new();
        Header::default().encode(&mut w);
        w.u32(1);
        w.u32(1);
        w.string("32FC1");
        w.u8(0);
        w.u32(4);
        w.u32(u32::MAX);
        assert_eq!(Image::from_bytes(&w.into_bytes()), Err(DecodeError::Length(u32::MAX as usize)));
    }
}
