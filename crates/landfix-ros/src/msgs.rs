//! The message types landfix reads, decoded from either serialisation ([`crate::wire`]).
//! Field order follows the published `.msg` definitions (ROS 1 noetic and ROS 2
//! `common_interfaces`, identical for these types apart from `Header.seq` and `Time`).

use crate::RosError;
use crate::wire::{Cursor, Encoding};

/// The types landfix understands, by their ROS 1 name (`pkg/Type`; ROS 2's `pkg/msg/Type` is
/// normalised to it by [`normalise_type`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum MsgType {
    /// `sensor_msgs/Imu`.
    Imu,
    /// `sensor_msgs/NavSatFix`.
    NavSatFix,
    /// `nav_msgs/Odometry`.
    Odometry,
    /// `geometry_msgs/TwistStamped`.
    TwistStamped,
    /// `geometry_msgs/TwistWithCovarianceStamped`.
    TwistWithCovarianceStamped,
    /// `tf2_msgs/TFMessage` (`/tf_static`).
    TfMessage,
}

impl MsgType {
    /// Every type landfix reads.
    pub const ALL: [MsgType; 6] = [
        MsgType::Imu,
        MsgType::NavSatFix,
        MsgType::Odometry,
        MsgType::TwistStamped,
        MsgType::TwistWithCovarianceStamped,
        MsgType::TfMessage,
    ];

    /// From a (normalised) type name; `None` for types landfix does not read.
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match normalise_type(name).as_str() {
            "sensor_msgs/Imu" => Self::Imu,
            "sensor_msgs/NavSatFix" => Self::NavSatFix,
            "nav_msgs/Odometry" => Self::Odometry,
            "geometry_msgs/TwistStamped" => Self::TwistStamped,
            "geometry_msgs/TwistWithCovarianceStamped" => Self::TwistWithCovarianceStamped,
            "tf2_msgs/TFMessage" => Self::TfMessage,
            _ => return None,
        })
    }

    /// True for the types that give the vehicle speed (twist).
    pub fn is_speed(self) -> bool {
        matches!(
            self,
            Self::Odometry | Self::TwistStamped | Self::TwistWithCovarianceStamped
        )
    }
}

/// `pkg/msg/Type` → `pkg/Type` (ROS 2 → ROS 1 spelling).
pub fn normalise_type(name: &str) -> String {
    name.replacen("/msg/", "/", 1)
}

/// `std_msgs/Header` without `seq`.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// `header.stamp`, integer nanoseconds (the measurement time).
    pub stamp_ns: i64,
    /// `header.frame_id`.
    pub frame_id: String,
}

/// `sensor_msgs/Imu` (covariances: only the first entry, whose −1 means "not provided").
#[derive(Debug, Clone, PartialEq)]
pub struct Imu {
    pub header: Header,
    /// Orientation quaternion (x, y, z, w): imu frame → the IMU's world frame.
    pub orientation_xyzw: [f64; 4],
    /// `orientation_covariance[0]`, rad² (−1: no orientation).
    pub orientation_var0_rad2: f64,
    /// Angular velocity in the imu frame, rad/s.
    pub angular_velocity_radps: [f64; 3],
    /// Linear acceleration (specific force, with gravity) in the imu frame, m/s².
    pub linear_acceleration_mps2: [f64; 3],
}

/// `sensor_msgs/NavSatFix`.
#[derive(Debug, Clone, PartialEq)]
pub struct NavSatFix {
    pub header: Header,
    /// `status.status`: −1 no fix, 0 fix, 1 SBAS, 2 GBAS.
    pub status: i8,
    pub latitude_deg: f64,
    pub longitude_deg: f64,
    /// Altitude above the WGS-84 ellipsoid, m.
    pub altitude_m: f64,
    /// ENU position covariance, m² (row-major).
    pub position_covariance_m2: [f64; 9],
    /// 0 unknown, 1 approximated, 2 diagonal known, 3 known.
    pub position_covariance_type: u8,
}

/// The twist of an `Odometry`, `TwistStamped` or `TwistWithCovarianceStamped`.
#[derive(Debug, Clone, PartialEq)]
pub struct Twist {
    pub header: Header,
    /// Odometry's `child_frame_id` (the frame of the twist: the base).
    pub child_frame: Option<String>,
    /// Linear velocity (Odometry: in `child_frame_id`), m/s.
    pub linear_mps: [f64; 3],
    /// Angular velocity, rad/s.
    pub angular_radps: [f64; 3],
}

/// One `geometry_msgs/TransformStamped` of a `tf2_msgs/TFMessage`.
#[derive(Debug, Clone, PartialEq)]
pub struct Transform {
    /// Parent frame (`header.frame_id`).
    pub parent: String,
    /// `child_frame_id`.
    pub child: String,
    /// Child origin in the parent frame, m.
    pub translation_m: [f64; 3],
    /// Rotation (x, y, z, w): child-frame vectors → parent frame.
    pub rotation_xyzw: [f64; 4],
}

/// A decoded message.
#[derive(Debug, Clone, PartialEq)]
pub enum Msg {
    Imu(Imu),
    NavSatFix(NavSatFix),
    Twist(Twist),
    Tf(Vec<Transform>),
}

fn header(c: &mut Cursor<'_>) -> Result<Header, RosError> {
    if c.is_ros1() {
        c.u32()?; // seq
    }
    Ok(Header {
        stamp_ns: c.time_ns()?,
        frame_id: c.string()?,
    })
}

/// Decode one message of type `ty`; the message must be consumed exactly
/// ([`Cursor::finish`]).
pub fn decode(ty: MsgType, data: &[u8], enc: Encoding) -> Result<Msg, RosError> {
    let mut c = Cursor::new(data, enc)?;
    let msg = decode_fields(ty, &mut c)?;
    c.finish()?;
    Ok(msg)
}

fn decode_fields(ty: MsgType, c: &mut Cursor<'_>) -> Result<Msg, RosError> {
    Ok(match ty {
        MsgType::Imu => {
            let header = header(c)?;
            let orientation_xyzw = c.f64s::<4>()?;
            let ocov = c.f64s::<9>()?;
            let angular_velocity_radps = c.f64s::<3>()?;
            c.f64s::<9>()?;
            let linear_acceleration_mps2 = c.f64s::<3>()?;
            c.f64s::<9>()?;
            Msg::Imu(Imu {
                header,
                orientation_xyzw,
                orientation_var0_rad2: ocov[0],
                angular_velocity_radps,
                linear_acceleration_mps2,
            })
        }
        MsgType::NavSatFix => Msg::NavSatFix(NavSatFix {
            header: header(c)?,
            status: c.i8()?,
            latitude_deg: {
                c.u16()?; // status.service
                c.f64()?
            },
            longitude_deg: c.f64()?,
            altitude_m: c.f64()?,
            position_covariance_m2: c.f64s::<9>()?,
            position_covariance_type: c.u8()?,
        }),
        MsgType::Odometry => {
            let header = header(c)?;
            let child_frame = Some(c.string()?);
            c.f64s::<7>()?; // pose
            c.f64s::<36>()?;
            let linear_mps = c.f64s::<3>()?;
            let angular_radps = c.f64s::<3>()?;
            c.f64s::<36>()?;
            Msg::Twist(Twist {
                header,
                child_frame,
                linear_mps,
                angular_radps,
            })
        }
        MsgType::TwistStamped | MsgType::TwistWithCovarianceStamped => {
            let header = header(c)?;
            let linear_mps = c.f64s::<3>()?;
            let angular_radps = c.f64s::<3>()?;
            if ty == MsgType::TwistWithCovarianceStamped {
                c.f64s::<36>()?;
            }
            Msg::Twist(Twist {
                header,
                child_frame: None,
                linear_mps,
                angular_radps,
            })
        }
        MsgType::TfMessage => {
            // Each TransformStamped takes at least 4 + 8 + 4 + 4 + 56 bytes.
            let n = c.seq_len(76)?;
            let mut out = Vec::with_capacity(n);
            for _ in 0..n {
                let h = header(c)?;
                let child = c.string()?;
                let translation_m = c.f64s::<3>()?;
                let rotation_xyzw = c.f64s::<4>()?;
                out.push(Transform {
                    parent: h.frame_id,
                    child,
                    translation_m,
                    rotation_xyzw,
                });
            }
            Msg::Tf(out)
        }
    })
}
