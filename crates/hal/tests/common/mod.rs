//! Shared helpers of the hal integration tests: a deterministic mix of messages.
#![allow(dead_code)]

use embodied_core::image::Image;
use hal::{Control, FrameImage, ImageFrame, ImuSample, Message, Pose, TactileFrame};
use nalgebra::{UnitQuaternion, Vector3};

/// A tiny deterministic generator (SplitMix64), so the tests need no RNG crate.
pub struct Seq(pub u64);

impl Seq {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [-1, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// `(topic, message)` pairs: IMU at 200 Hz, camera (grey f32 with arbitrary bits) and
/// RGB at 20 Hz, tactile, ground-truth poses and controls at 50 Hz, over `duration_ms`.
pub fn mixed_messages(seed: u64, duration_ms: i64) -> Vec<(String, Message)> {
    let mut rng = Seq(seed);
    let mut out = Vec::new();
    let t0 = 1_700_000_000_000_000_000i64;
    for ms in 0..duration_ms {
        let t = t0 + ms * 1_000_000 + 17;
        if ms % 5 == 0 {
            let s = ImuSample::si(
                t,
                Vector3::new(rng.unit(), rng.unit(), rng.unit()),
                Vector3::new(rng.unit() * 9.81, rng.unit(), 9.81 + rng.unit()),
            );
            out.push(("/imu".to_string(), Message::Imu(s)));
            let raw =
                ImuSample::unknown_units(t, Vector3::new(1.0, 2.0, rng.unit()), Vector3::zeros());
            out.push(("/imu_raw".to_string(), Message::Imu(raw)));
        }
        if ms % 50 == 0 {
            let (w, h) = (7, 5);
            let gray: Vec<f32> = (0..w * h).map(|_| rng.unit() as f32).collect();
            out.push((
                "/cam0/image_raw".to_string(),
                Message::Image(ImageFrame {
                    stamp_ns: t,
                    camera_id: "cam0".to_string(),
                    image: FrameImage::Gray(Image::from_vec(w, h, gray).unwrap()),
                }),
            ));
            let rgb: Vec<[u8; 3]> = (0..w * h)
                .map(|_| {
                    let v = rng.next_u64().to_le_bytes();
                    [v[0], v[1], v[2]]
                })
                .collect();
            out.push((
                "/cam1/image_color".to_string(),
                Message::Image(ImageFrame {
                    stamp_ns: t,
                    camera_id: "cam1".to_string(),
                    image: FrameImage::Rgb(Image::from_vec(w, h, rgb).unwrap()),
                }),
            ));
            let tact: Vec<f32> = (0..12).map(|_| (rng.unit() as f32).abs()).collect();
            out.push((
                "/tactile".to_string(),
                Message::Tactile(TactileFrame {
                    stamp_ns: t,
                    sensor_id: "finger_left".to_string(),
                    image: FrameImage::Gray(Image::from_vec(4, 3, tact).unwrap()),
                }),
            ));
        }
        if ms % 20 == 0 {
            out.push((
                "/ground_truth".to_string(),
                Message::Pose(Pose {
                    stamp_ns: t,
                    frame_id: "world".to_string(),
                    position: Vector3::new(rng.unit(), rng.unit(), rng.unit()),
                    orientation: UnitQuaternion::from_euler_angles(
                        rng.unit(),
                        rng.unit(),
                        rng.unit(),
                    ),
                }),
            ));
            out.push((
                "/cmd".to_string(),
                Message::Control(
                    Control::new(
                        t,
                        vec!["vx".into(), "vy".into(), "wz".into()],
                        vec![rng.unit(), rng.unit(), rng.unit()],
                    )
                    .unwrap(),
                ),
            ));
        }
    }
    out
}

/// Pixel-exact equality of messages (f32 compared by bits, so even NaN payloads count).
pub fn assert_same(a: &Message, b: &Message) {
    match (a, b) {
        (Message::Image(x), Message::Image(y)) => {
            assert_eq!(x.stamp_ns, y.stamp_ns);
            assert_eq!(x.camera_id, y.camera_id);
            assert_same_image(&x.image, &y.image);
        }
        (Message::Tactile(x), Message::Tactile(y)) => {
            assert_eq!(x.stamp_ns, y.stamp_ns);
            assert_eq!(x.sensor_id, y.sensor_id);
            assert_same_image(&x.image, &y.image);
        }
        _ => assert_eq!(a, b),
    }
}

fn assert_same_image(a: &FrameImage, b: &FrameImage) {
    match (a, b) {
        (FrameImage::Gray(x), FrameImage::Gray(y)) => {
            assert_eq!(x.dimensions(), y.dimensions());
            let bx: Vec<u32> = x.as_slice().iter().map(|v| v.to_bits()).collect();
            let by: Vec<u32> = y.as_slice().iter().map(|v| v.to_bits()).collect();
            assert_eq!(bx, by);
        }
        _ => assert_eq!(a, b),
    }
}
