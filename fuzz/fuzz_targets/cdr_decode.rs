//! Fuzz target: every ROS 2 CDR decoder of hal on arbitrary bytes must return, not panic
//! or allocate beyond the input's size.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = hal::ros2::decode_image(data);
    let _ = hal::ros2::decode_imu(data, hal::ImuUnits::Si);
    let _ = hal::ros2::decode_pose(data);
    let _ = hal::ros2::decode_control(data, 0);
});
