//! ROS 2 bags on the command line: `cnnslam run --mcap-in BAG --image-topic T …`,
//! `cnnslam eval run --mcap-in BAG --image-topic T --run RUN …` and `cnnslam info --mcap-in BAG.mcap`.

use std::path::Path;

use anyhow::Result;
use clap::Args;
use cnnslam_bag::{list_topics, BagOptions, BagSequence};

/// The topics of a bag that make the sequence (with `--mcap-in`).
#[derive(Args, Debug, Clone, Default)]
pub struct TopicArgs {
    /// Colour images: sensor_msgs/msg/Image (rgb8, bgr8, mono8) or CompressedImage (jpeg, png).
    #[arg(long, requires = "mcap_in")]
    pub image_topic: Option<String>,
    /// sensor_msgs/msg/CameraInfo (default: the bag's only one; --calib overrides it).
    #[arg(long, requires = "mcap_in")]
    pub camera_info_topic: Option<String>,
    /// Registered depth, sensor_msgs/msg/Image 16UC1 (mm) or 32FC1 (m): for --depth gt (and
    /// degraded-gt, --no-cnn) and for eval's depth scores.
    #[arg(long, requires = "mcap_in")]
    pub depth_topic: Option<String>,
    /// Ground-truth camera-to-world poses, geometry_msgs/msg/PoseStamped, for the ATE.
    #[arg(long, requires = "mcap_in")]
    pub pose_topic: Option<String>,
}

/// Opens `bag` as a sequence of the chosen topics.
pub fn open(bag: &Path, topics: &TopicArgs, calib: Option<&Path>) -> Result<BagSequence> {
    let calibration = calib.map(cnnslam_dataset::read_calibration).transpose()?;
    let options = BagOptions {
        image_topic: topics.image_topic.clone().unwrap_or_default(),
        camera_info_topic: topics.camera_info_topic.clone(),
        depth_topic: topics.depth_topic.clone(),
        pose_topic: topics.pose_topic.clone(),
        calibration,
    };
    Ok(BagSequence::open(bag, options)?)
}

/// What `cnnslam info --mcap-in BAG.mcap` prints: every topic with its type, count and time span.
pub fn describe(bag: &Path) -> Result<String> {
    let topics = list_topics(bag)?;
    let mut s = format!(
        "bag          {}\nformat       ROS 2 bag (MCAP)\ntopics       {}\n",
        bag.display(),
        topics.len()
    );
    for t in &topics {
        #[expect(clippy::cast_precision_loss)]
        let span = t.last_ns.saturating_sub(t.first_ns) as f64 * 1e-9;
        s.push_str(&format!(
            "  {}  {}  {} messages  {span:.3} s  ({})\n",
            t.topic, t.schema, t.messages, t.encoding
        ));
    }
    s.push_str("run it with   cnnslam run --mcap-in BAG --image-topic TOPIC [--camera-info-topic T] [--depth-topic T] [--pose-topic T]\n");
    Ok(s)
}
