//! Video I/O: frame folders (PNG and JPEG, natural order, stamps from the rate), a clear
//! error when ffmpeg is missing, and a real ffmpeg round trip where ffmpeg is installed.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use embodied_core::image::Image;
use hal::video::{ColorMode, Ffmpeg, FrameFolder, VideoReader, VideoWriter, write_png_frame};
use hal::{Error, FrameImage};

fn gray(seed: usize, w: usize, h: usize) -> FrameImage {
    FrameImage::Gray(
        Image::from_fn(w, h, |x, y| {
            ((x * 7 + y * 13 + seed * 29) % 256) as f32 / 255.0
        })
        .unwrap(),
    )
}

#[test]
fn frame_folder_reads_png_and_jpeg_in_natural_order() {
    let dir = tempfile::tempdir().unwrap();
    for i in [0, 1, 2, 10] {
        let path = write_png_frame(dir.path(), i, &gray(i, 6, 4)).unwrap();
        // Rename to names that sort wrongly as plain strings.
        std::fs::rename(&path, dir.path().join(format!("f{i}.png"))).unwrap();
    }
    let rgb = Image::from_fn(6, 4, |x, _| [x as u8 * 40, 128, 255 - x as u8 * 40]).unwrap();
    let jpeg = image::RgbImage::from_raw(6, 4, rgb.as_slice().as_flattened().to_vec()).unwrap();
    jpeg.save(dir.path().join("f11.JPG")).unwrap();
    std::fs::write(dir.path().join("notes.txt"), "not a frame").unwrap();

    let folder = FrameFolder::open(dir.path(), 25.0).unwrap();
    let names: Vec<String> = folder
        .paths()
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["f0.png", "f1.png", "f2.png", "f10.png", "f11.JPG"]);
    let f3 = folder.load(3, ColorMode::Gray).unwrap();
    assert_eq!(f3.stamp_ns, 120_000_000);
    assert_eq!(
        f3.image,
        gray(10, 6, 4),
        "PNG frames of 8-bit values are exact"
    );
    let j = folder.load(4, ColorMode::Rgb).unwrap();
    let FrameImage::Rgb(j) = j.image else {
        panic!("RGB expected")
    };
    assert_eq!(j.dimensions(), (6, 4));
    assert!(
        j[(5, 0)][2].abs_diff(55) < 12,
        "JPEG decodes close to the source"
    );
    assert_eq!(
        folder.frames(ColorMode::Gray).filter(Result::is_ok).count(),
        5
    );

    let empty = tempfile::tempdir().unwrap();
    assert!(matches!(
        FrameFolder::open(empty.path(), 30.0),
        Err(Error::InvalidArgument { .. })
    ));
    assert!(FrameFolder::open(dir.path(), 0.0).is_err());
}

#[test]
fn missing_ffmpeg_is_a_clear_error_naming_the_program() {
    let missing = Ffmpeg {
        ffmpeg: PathBuf::from("/nonexistent/bin/ffmpeg"),
        ffprobe: PathBuf::from("/nonexistent/bin/ffprobe"),
    };
    assert!(!missing.is_available());
    let err = VideoReader::open("clip.mp4", ColorMode::Gray, &missing)
        .err()
        .expect("an error");
    assert!(matches!(err, Error::ProgramMissing { .. }), "{err}");
    let text = err.to_string();
    assert!(
        text.contains("ffprobe") && text.contains("install"),
        "{text}"
    );
    let err = VideoWriter::create("out.mkv", 4, 4, 30.0, ColorMode::Gray, None, &missing)
        .err()
        .expect("an error");
    assert!(err.to_string().contains("/nonexistent/bin/ffmpeg"), "{err}");
}

/// Runs only where ffmpeg is installed (it is not needed for the rest of the suite).
#[test]
fn ffmpeg_round_trip_when_installed() {
    let ffmpeg = Ffmpeg::default();
    if !ffmpeg.is_available() {
        println!("SKIPPED ffmpeg round trip: ffmpeg is not installed");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("clip.mkv");
    let frames: Vec<FrameImage> = (0..5).map(|i| gray(i, 16, 12)).collect();
    let mut w =
        VideoWriter::create(&path, 16, 12, 30.0, ColorMode::Gray, Some("ffv1"), &ffmpeg).unwrap();
    for f in &frames {
        w.write(f).unwrap();
    }
    assert!(
        w.write(&gray(0, 8, 8)).is_err(),
        "a frame of another size is refused"
    );
    w.finish().unwrap();

    let reader = VideoReader::open(&path, ColorMode::Gray, &ffmpeg).unwrap();
    assert_eq!((reader.width(), reader.height()), (16, 12));
    assert!((reader.fps_hz() - 30.0).abs() < 1e-9);
    // Matroska states no frame count: from the duration and the rate.
    assert_eq!(reader.frame_count(), Some(frames.len()));
    let back: Vec<_> = reader.map(|f| f.unwrap()).collect();
    assert_eq!(back.len(), frames.len());
    for (i, (a, b)) in frames.iter().zip(&back).enumerate() {
        assert_eq!(&b.image, a, "ffv1 is lossless (frame {i})");
        assert_eq!(b.stamp_ns, (i as f64 * 1e9 / 30.0).round() as i64);
    }

    // Not a video: ffprobe's complaint comes back as an error.
    let bogus = dir.path().join("bogus.mp4");
    std::fs::write(&bogus, "no video here").unwrap();
    let err = VideoReader::open(&bogus, ColorMode::Rgb, &ffmpeg)
        .err()
        .expect("an error");
    assert!(matches!(err, Error::ProgramFailed { .. }), "{err}");
}

/// A video for people to watch is 4:2:0 H.264 (what ffmpeg would pick for RGB frames,
/// 4:4:4, most players cannot play), also from frames of odd size. Runs only where ffmpeg
/// is installed.
#[test]
fn playable_h264_is_4_2_0_and_even_sized_when_installed() {
    use hal::video::Encoding;
    let ffmpeg = Ffmpeg::default();
    if !ffmpeg.is_available() {
        println!("SKIPPED playable H.264: ffmpeg is not installed");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let probe = |path: &std::path::Path| {
        let out = std::process::Command::new(&ffmpeg.ffprobe)
            .args(["-v", "error", "-select_streams", "v:0", "-show_entries"])
            .args(["stream=codec_name,pix_fmt,width,height", "-of", "csv=p=0"])
            .arg(path)
            .output()
            .unwrap();
        String::from_utf8(out.stdout).unwrap().trim().to_string()
    };
    let rgb = |w: usize, h: usize| {
        FrameImage::Rgb(Image::from_fn(w, h, |x, y| [(x * 9) as u8, (y * 7) as u8, 128]).unwrap())
    };
    for (w, h, expected) in [
        (33, 20, "h264,32,20,yuv420p"),
        (32, 19, "h264,32,18,yuv420p"),
    ] {
        let path = dir.path().join(format!("clip_{w}x{h}.mp4"));
        let mut writer = VideoWriter::create_with(
            &path,
            w,
            h,
            30.0,
            ColorMode::Rgb,
            &Encoding::playable_h264(),
            &ffmpeg,
        )
        .unwrap();
        for _ in 0..3 {
            writer.write(&rgb(w, h)).unwrap();
        }
        writer.finish().unwrap();
        assert_eq!(probe(&path), expected);
        // MP4 states its frame count.
        let reader = VideoReader::open(&path, ColorMode::Rgb, &ffmpeg).unwrap();
        assert_eq!(reader.frame_count(), Some(3));
        assert_eq!(reader.count(), 3);
    }
    // Without a pixel format ffmpeg keeps the RGB frames' chroma: the file the option avoids.
    let path = dir.path().join("default.mp4");
    let mut writer = VideoWriter::create(
        &path,
        32,
        20,
        30.0,
        ColorMode::Rgb,
        Some("libx264"),
        &ffmpeg,
    )
    .unwrap();
    writer.write(&rgb(32, 20)).unwrap();
    writer.finish().unwrap();
    assert_eq!(probe(&path), "h264,32,20,yuv444p");
}

#[test]
fn frame_source_reads_a_folder_as_rgb_at_the_given_rate() {
    use hal::video::FrameSource;
    let dir = tempfile::tempdir().unwrap();
    for i in 0..3 {
        write_png_frame(dir.path(), i, &gray(i, 5, 3)).unwrap();
    }
    let mut source = FrameSource::open(dir.path(), None, 24.0).unwrap();
    assert_eq!(source.fps_hz(), 24.0);
    assert_eq!(source.frame_count(), Some(3));
    for i in 0..3 {
        let frame = source.next_frame().unwrap().unwrap();
        // Grey frames come back in all three channels at the 8-bit level written.
        let FrameImage::Gray(g) = gray(i, 5, 3) else {
            unreachable!()
        };
        for (px, v) in frame.as_slice().iter().zip(g.as_slice()) {
            let b = (v * 255.0).round() as u8;
            assert_eq!(*px, [b, b, b]);
        }
    }
    assert!(source.next_frame().unwrap().is_none());
}

#[test]
fn frame_source_takes_an_mcap_topics_images_and_rate() {
    use hal::mcap_log::{McapRecorder, RecorderOptions};
    use hal::msg::{ImageFrame, Message};
    use hal::video::FrameSource;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cam.mcap");
    let mut rec = McapRecorder::create(&path, RecorderOptions::default()).unwrap();
    let rgb = |i: usize| {
        FrameImage::Rgb(Image::from_fn(4, 2, |x, y| [(x + 10 * i) as u8, y as u8, 7]).unwrap())
    };
    // Frames at 20 Hz on /cam, and a distractor on /other.
    for i in 0..4 {
        let frame = ImageFrame {
            stamp_ns: i as i64 * 50_000_000,
            camera_id: "cam0".into(),
            image: rgb(i),
        };
        rec.write("/cam", &Message::Image(frame.clone())).unwrap();
        let other = ImageFrame {
            image: gray(i, 3, 3),
            ..frame
        };
        rec.write("/other", &Message::Image(other)).unwrap();
    }
    rec.finish().unwrap();
    let mut source = FrameSource::open(&path, Some("/cam"), 99.0).unwrap();
    assert!((source.fps_hz() - 20.0).abs() < 1e-9, "{}", source.fps_hz());
    assert_eq!(source.frame_count(), Some(4));
    for i in 0..4 {
        let FrameImage::Rgb(want) = rgb(i) else {
            unreachable!()
        };
        assert_eq!(source.next_frame().unwrap().unwrap(), want);
    }
    assert!(source.next_frame().unwrap().is_none());
    let e = FrameSource::open(&path, Some("/nope"), 30.0).unwrap_err();
    assert!(e.to_string().contains("no topic `/nope`"), "{e}");
}

#[test]
fn frame_source_names_missing_and_empty_inputs() {
    use hal::video::FrameSource;
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no_such_video.mp4");
    let e = FrameSource::open(&missing, None, 30.0).unwrap_err();
    assert!(
        e.to_string().contains("no_such_video.mp4 does not exist"),
        "{e}"
    );
    assert!(matches!(e, Error::InvalidArgument { name: "input", .. }));
    let e = FrameSource::open(dir.path(), None, 30.0).unwrap_err();
    assert!(
        e.to_string().contains("holds no .png, .jpg or .jpeg files"),
        "{e}"
    );
}
