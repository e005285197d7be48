//! ROS 2 bags in MCAP as cnnslam sequences: `sensor_msgs/msg/Image` (rgb8, bgr8, mono8; depth
//! 16UC1 / 32FC1), `sensor_msgs/msg/CompressedImage` (jpeg, png), `sensor_msgs/msg/CameraInfo`
//! (plumb_bob) and ground-truth `geometry_msgs/msg/PoseStamped`, CDR-decoded into small serde
//! structs. The bag is streamed, never loaded whole.

mod contained;
mod decode;
mod error;
mod messages;
mod reader;
mod record_check;
mod sequence;
mod summary;

pub use error::{BagError, BagProblem};
pub use reader::{list_topics, BagMessage, BagReader, TopicInfo};
pub use sequence::{BagOptions, BagSequence};
