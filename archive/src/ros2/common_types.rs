//! The common ROS 2 message types a schema may use without defining them: the
//! `builtin_interfaces` time types and the `std_msgs` and `geometry_msgs` messages robots
//! record most. rosbag2 stores each dependency's definition in the schema text, and those
//! definitions win; these let a hand-written schema (`std_msgs/Header header` and nothing
//! more, as the reference Python writer accepts for the time types) decode as well.
//!
//! Each is the field list of the ROS 2 interface of that name (ros2/common_interfaces and
//! ros2/rcl_interfaces, Apache-2.0), without comments, constants and default values, which do
//! not change the wire format.

/// (type name `pkg/Name`, field lines), sorted by name.
pub(super) const COMMON_TYPES: &[(&str, &str)] = &[
    ("builtin_interfaces/Duration", "int32 sec\nuint32 nanosec"),
    ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec"),
    (
        "geometry_msgs/Accel",
        "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular",
    ),
    (
        "geometry_msgs/AccelStamped",
        "std_msgs/Header header\ngeometry_msgs/Accel accel",
    ),
    ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z"),
    ("geometry_msgs/Point32", "float32 x\nfloat32 y\nfloat32 z"),
    (
        "geometry_msgs/PointStamped",
        "std_msgs/Header header\ngeometry_msgs/Point point",
    ),
    ("geometry_msgs/Polygon", "geometry_msgs/Point32[] points"),
    (
        "geometry_msgs/Pose",
        "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation",
    ),
    (
        "geometry_msgs/Pose2D",
        "float64 x\nfloat64 y\nfloat64 theta",
    ),
    (
        "geometry_msgs/PoseStamped",
        "std_msgs/Header header\ngeometry_msgs/Pose pose",
    ),
    (
        "geometry_msgs/PoseWithCovariance",
        "geometry_msgs/Pose pose\nfloat64[36] covariance",
    ),
    (
        "geometry_msgs/Quaternion",
        "float64 x\nfloat64 y\nfloat64 z\nfloat64 w",
    ),
    (
        "geometry_msgs/Transform",
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation",
    ),
    (
        "geometry_msgs/TransformStamped",
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform",
    ),
    (
        "geometry_msgs/Twist",
        "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular",
    ),
    (
        "geometry_msgs/TwistStamped",
        "std_msgs/Header header\ngeometry_msgs/Twist twist",
    ),
    (
        "geometry_msgs/TwistWithCovariance",
        "geometry_msgs/Twist twist\nfloat64[36] covariance",
    ),
    ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z"),
    (
        "geometry_msgs/Vector3Stamped",
        "std_msgs/Header header\ngeometry_msgs/Vector3 vector",
    ),
    (
        "geometry_msgs/Wrench",
        "geometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque",
    ),
    (
        "geometry_msgs/WrenchStamped",
        "std_msgs/Header header\ngeometry_msgs/Wrench wrench",
    ),
    ("std_msgs/Bool", "bool data"),
    ("std_msgs/Byte", "byte data"),
    ("std_msgs/Char", "char data"),
    (
        "std_msgs/ColorRGBA",
        "float32 r\nfloat32 g\nfloat32 b\nfloat32 a",
    ),
    ("std_msgs/Empty", ""),
    ("std_msgs/Float32", "float32 data"),
    (
        "std_msgs/Float32MultiArray",
        "std_msgs/MultiArrayLayout layout\nfloat32[] data",
    ),
    ("std_msgs/Float64", "float64 data"),
    (
        "std_msgs/Float64MultiArray",
        "std_msgs/MultiArrayLayout layout\nfloat64[] data",
    ),
    (
        "std_msgs/Header",
        "builtin_interfaces/Time stamp\nstring frame_id",
    ),
    ("std_msgs/Int16", "int16 data"),
    ("std_msgs/Int32", "int32 data"),
    (
        "std_msgs/Int32MultiArray",
        "std_msgs/MultiArrayLayout layout\nint32[] data",
    ),
    ("std_msgs/Int64", "int64 data"),
    ("std_msgs/Int8", "int8 data"),
    (
        "std_msgs/MultiArrayDimension",
        "string label\nuint32 size\nuint32 stride",
    ),
    (
        "std_msgs/MultiArrayLayout",
        "std_msgs/MultiArrayDimension[] dim\nuint32 data_offset",
    ),
    ("std_msgs/String", "string data"),
    ("std_msgs/UInt16", "uint16 data"),
    ("std_msgs/UInt32", "uint32 data"),
    ("std_msgs/UInt64", "uint64 data"),
    ("std_msgs/UInt8", "uint8 data"),
    (
        "std_msgs/UInt8MultiArray",
        "std_msgs/MultiArrayLayout layout\nuint8[] data",
    ),
];

/// The common type's field lines, if `name` (`pkg/Name`) is one.
pub fn common_type(name: &str) -> Option<&'static str> {
    COMMON_TYPES
        .binary_search_by_key(&name, |(n, _)| n)
        .ok()
        .map(|i| COMMON_TYPES[i].1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sorted_so_that_lookups_find_every_type() {
        assert!(COMMON_TYPES.windows(2).all(|w| w[0].0 < w[1].0));
        for (name, text) in COMMON_TYPES {
            assert_eq!(common_type(name), Some(*text));
        }
    }
}
