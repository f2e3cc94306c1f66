//! A first look at `hal`: record camera frames and IMU samples to an MCAP file, list its
//! topics as `log-info` does, and read the frames back through `video::FrameSource`.
//!
//! `cargo run -p hal --example hal-quickstart [OUT.mcap]`

use embodied_core::image::Image;
use hal::mcap_log::{McapRecorder, RecorderOptions};
use hal::video::FrameSource;
use hal::{FrameImage, ImageFrame, ImuSample, Message};
use nalgebra::Vector3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).map_or_else(
        || std::env::temp_dir().join("hal-quickstart.mcap"),
        Into::into,
    );
    let mut rec = McapRecorder::create(&path, RecorderOptions::default())?;
    // 1 s at 30 fps (a moving gradient) and the IMU at 200 Hz.
    for i in 0..30i64 {
        let image = Image::from_fn(64, 48, |x, y| {
            [(x as i64 * 4 + i * 8) as u8, y as u8 * 5, 90]
        })?;
        let frame = ImageFrame {
            stamp_ns: i * 33_333_333,
            camera_id: "cam0".into(),
            image: FrameImage::Rgb(image),
        };
        rec.write("/cam0/image_raw", &Message::Image(frame))?;
    }
    for i in 0..200i64 {
        let gyro = Vector3::new(0.0, 0.2, 0.0);
        let sample = ImuSample::si(i * 5_000_000, gyro, Vector3::new(0.0, 0.0, 9.81));
        rec.write("/imu0", &Message::Imu(sample))?;
    }
    rec.finish()?;
    let info = hal::info::log_info(&path)?;
    println!(
        "{} ({}): {} messages",
        info.path, info.format, info.message_count
    );
    for t in &info.topics {
        let rate = t
            .rate_hz()
            .map_or_else(|| "-".into(), |r| format!("{r:.1}"));
        println!(
            "  {:<18} {:<26} {:>4} messages, {rate} Hz",
            t.name, t.type_name, t.count
        );
    }
    let mut source = FrameSource::open(&path, Some("/cam0/image_raw"), 30.0)?;
    let mut n = 0;
    while let Some(frame) = source.next_frame()? {
        n += 1;
        if n == 1 {
            println!("first frame {} x {}", frame.width(), frame.height());
        }
    }
    println!("{n} frames at {:.2} Hz", source.fps_hz());
    Ok(())
}
