//! ROS 2 data in MCAP: `ros2msg` message definitions ([`MsgDefs`]), CDR messages decoded
//! into and encoded from plain [`Value`]s ([`decode`], [`encode`]), with the common
//! `builtin_interfaces`, `std_msgs` and `geometry_msgs` types built in
//! (`common_types.rs`), a deterministic writer of ROS 2 MCAP files ([`Ros2McapWriter`]), and
//! the project's recordings exported as one ([`export_ros2`]).
//! Reading a whole bag, a rosbag2 directory or one `.mcap`, is [`crate::read_bag`]'s.

mod cdr;
mod common_types;
mod export;
mod msgdef;
mod value;
mod writer;

pub use cdr::{CdrError, decode, encode};
pub use common_types::common_type;
pub use export::{RECOGNITION_MSGDEF, RECOGNITION_TYPE, export_ros2};
pub use msgdef::{
    ArrayKind, BaseType, Field, MsgDefError, MsgDefs, MsgType, Primitive, normalize_type_name,
};
pub use value::Value;
pub use writer::{Ros2McapWriter, Ros2Topic};
