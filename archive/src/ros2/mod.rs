//! ROS 2 data in MCAP: `ros2msg` message definitions ([`MsgDefs`]), CDR messages decoded
//! into and encoded from plain [`Value`]s ([`decode`], [`encode`]), with the common
//! `builtin_interfaces`, `std_msgs` and `geometry_msgs` types built in
//! (`common_types.rs`), and a deterministic writer of ROS 2 MCAP files ([`Ros2McapWriter`]).
//! Reading a whole bag, a rosbag2 directory or one `.mcap`, is [`crate::read_bag`]'s.

mod cdr;
mod common_types;
mod msgdef;
mod value;
mod writer;

pub use cdr::{CdrError, decode, encode};
pub use common_types::common_type;
pub use msgdef::{
    ArrayKind, BaseType, Field, MsgDefError, MsgDefs, MsgType, Primitive, normalize_type_name,
};
pub use value::Value;
pub use writer::{Ros2McapWriter, Ros2Topic};
