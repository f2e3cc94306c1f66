//! The edge cases of docs/cli.md across the binaries, as one table: each row runs a
//! binary on a small generated input (or none) and asserts the exit status and a phrase
//! of the message. Every row fails before any long work, so the table runs in seconds.

use std::path::Path;

use embodied_core::image::{GrayImage, save_gray};
use embodied_core::texture::natural_texture;

use super::{read_json, run};

/// One row: the binary, its arguments (`{dir}` is replaced by a scratch folder holding
/// `foreign/` (a folder with a user's file), `file.txt`, `texture.png`, `flat.png` and
/// `huge.png`), the exit status and a phrase of stderr.
struct Case {
    exe: &'static str,
    args: &'static str,
    code: i32,
    phrase: &'static str,
}

const fn case(exe: &'static str, args: &'static str, code: i32, phrase: &'static str) -> Case {
    Case {
        exe,
        args,
        code,
        phrase,
    }
}

const AMC: &str = env!("CARGO_BIN_EXE_amc-stabilize");
const CLEAR: &str = env!("CARGO_BIN_EXE_evr-clear");
const ES: &str = env!("CARGO_BIN_EXE_es-insert");
const INSERTION: &str = env!("CARGO_BIN_EXE_insertion-world");
const INVARIANCE: &str = env!("CARGO_BIN_EXE_ttcdist-invariance");
const JUMP: &str = env!("CARGO_BIN_EXE_evr-jump");
const LK_BENCH: &str = env!("CARGO_BIN_EXE_lk-bench");
const LK_TRACK: &str = env!("CARGO_BIN_EXE_lk-track");
const LOG_INFO: &str = env!("CARGO_BIN_EXE_log-info");
const REPRODUCE: &str = env!("CARGO_BIN_EXE_reproduce");
const TOUCH: &str = env!("CARGO_BIN_EXE_evr-touch");
const TRAJECTORY: &str = env!("CARGO_BIN_EXE_ttcdist-trajectory");

/// Classes 5 and 6: every parameter checked before the work, in its own name and units.
#[rustfmt::skip]
const RANGES: &[Case] = &[
    case(TOUCH, "--trials 0", 2, "--trials must be at least 1, got 0"),
    case(CLEAR, "--trials 0 --quick", 2, "--trials must be at least 1, got 0"),
    case(CLEAR, "--turning-radius-cm -1", 2, "--turning-radius-cm must be between 0 cm and 20 cm, got -1 cm"),
    case(INVARIANCE, "--b 0", 2, "--b must be between 0.1 and 10, got 0"),
    case(TRAJECTORY, "--max-frames 0 --euroc {dir}", 2, "--max-frames must be at least 2, got 0"),
    case(TRAJECTORY, "--sequences 11", 2, "--sequences must be 1 to 10, got 11"),
    case(TRAJECTORY, "--euroc {dir} --rect 0,0,0,5", 2, "the width and height must be positive"),
    case(TRAJECTORY, "--euroc {dir} --intrinsics {dir}/none.yaml", 2, "--intrinsics {dir}/none.yaml: no such file"),
    case(AMC, "--rolling-shutter-ms -5 {dir}/foreign", 2, "--rolling-shutter-ms must be between 0 ms and 1000 ms, got -5 ms"),
    case(AMC, "--fps 1e300 {dir}/foreign", 2, "--fps must be between 0 Hz and 1000 Hz, got 1e300 Hz"),
    case(AMC, "--downsample 0", 2, "--downsample must be 1 to 16, got 0"),
    case(AMC, "--quick --width 10", 2, "--width must be 64 px to 7680 px, got 10"),
    case(AMC, "{dir}/missing.mp4", 2, "missing.mp4 does not exist"),
    case(LK_TRACK, "--huber 5 --warp affine --template a.png --image b.png", 2, "--huber must be between 0 and 1, got 5"),
    case(LK_TRACK, "--fx 1e308 --warp rotation --template a.png --image b.png", 2, "--fx must be between 0 px and 1000000 px, got 1e308 px"),
    case(LK_TRACK, "--pyramid 0 --warp affine --template a.png --image b.png", 2, "--pyramid must be 1 to 8, got 0"),
    case(LK_TRACK, "--rect 2,2,1,1 --warp translation --template {dir}/texture.png --image {dir}/texture.png", 2, "--rect is 1 x 1 px; with --pyramid 1 it must be at least 4 x 4 px"),
    case(LK_BENCH, "--pairs 0", 2, "--pairs must be at least 1, got 0"),
    case(LK_BENCH, "--seconds-per-pair 1e9", 2, "--seconds-per-pair must be between 0 s and 60 s"),
    case(LK_BENCH, "--json {dir}/file.txt/lk.json", 2, "--json {dir}/file.txt/lk.json: cannot write beside it"),
    case(JUMP, "plan --log {dir}/log.csv --launch-angle-deg 95 --json {dir}/p.json", 2, "--launch-angle-deg must be strictly between 0 deg and 90 deg, got 95 deg"),
    case(JUMP, "plan --log {dir}/missing.csv --json {dir}/file.txt/p.json", 2, "--json {dir}/file.txt/p.json: cannot write beside it"),
    case(REPRODUCE, "--only no-such-experiment -o {dir}/r", 2, "`reproduce --list` lists them"),
    case(LOG_INFO, "{dir}/missing.mcap", 2, "missing.mcap"),
    case(INSERTION, "--campaign --trials 0", 2, "--trials must be 1 to 100000, got 0"),
    case(INSERTION, "--campaign --seconds -1", 2, "--seconds must be > 0 s, got -1 s"),
    case(INSERTION, "--stdio --lock bike", 2, "--lock bike: invalid argument"),
    case(INSERTION, "--lock dimpled", 2, "nothing to do: give --stdio, --campaign or --list"),
    case(ES, "--trials 0", 2, "--trials must be 1 to 1000, got 0"),
    case(ES, "--time-limit-s -1", 2, "--time-limit-s must be > 0 s, got -1 s"),
    case(ES, "--tables 4.3", 2, "--tables: unknown table `4.3`; there are 4.1, 4.2, 4.4"),
    case(ES, "control --stdio --depth-mm 0", 2, "--depth-mm must be > 0 mm, got 0 mm"),
    case(ES, "control --depth-mm 5", 2, "control: give --stdio"),
];

/// Class 4: an output folder that no earlier run wrote is refused before any work.
#[rustfmt::skip]
const OVERWRITE: &[Case] = &[
    case(TOUCH, "--quick -o {dir}/foreign", 2, "no earlier run wrote"),
    case(CLEAR, "--quick -o {dir}/foreign", 2, "no earlier run wrote"),
    case(JUMP, "--quick -o {dir}/foreign", 2, "no earlier run wrote"),
    case(INVARIANCE, "--quick -o {dir}/foreign", 2, "no earlier run wrote"),
    case(TRAJECTORY, "--quick -o {dir}/foreign", 2, "no earlier run wrote"),
    case(AMC, "--quick -o {dir}/foreign", 2, "no earlier run wrote"),
    case(INSERTION, "--campaign --quick -o {dir}/foreign", 2, "no earlier run wrote"),
    case(ES, "--quick -o {dir}/foreign", 2, "no earlier run wrote"),
    case(REPRODUCE, "--quick -o {dir}/foreign", 2, "give an empty or new folder, or --force"),
    case(TOUCH, "--quick -o {dir}/file.txt", 2, "exists and is not a folder"),
    case(AMC, "{dir}/frames -o {dir}/stable.mp4", 2, "looks like a .mp4 file"),
];

/// Classes 1 and 11: a run that ends without an estimate exits 1 and says why; an image
/// above the pixel limit is refused from its header.
#[rustfmt::skip]
const NO_ESTIMATE: &[Case] = &[
    case(LK_TRACK, "--warp translation --template {dir}/texture.png --image {dir}/texture.png --rect 4,4,24,24 --init 500,500", 1, "the solve left the image"),
    case(LK_TRACK, "--warp affine --template {dir}/flat.png --image {dir}/flat.png", 1, "too little texture"),
    case(LK_TRACK, "--warp translation --template {dir}/huge.png --image {dir}/huge.png", 2, "is more than the limit of 67108864 pixels"),
];

/// Class 8: old spellings still parse (they reach the range check of the new name).
#[rustfmt::skip]
const ALIASES: &[Case] = &[
    case(AMC, "--hfov -30 {dir}/foreign", 2, "--hfov-deg must be > 0 deg, got -30 deg"),
    case(AMC, "--output processing --topic /cam --fps 0 {dir}/foreign", 2, "--fps must be > 0 Hz, got 0 Hz"),
    case(TRAJECTORY, "--euroc {dir} --patch 1,2,3", 2, "is not x,y,w,h (4 integers)"),
];

/// The scratch inputs of the table.
fn scratch(dir: &Path) {
    std::fs::create_dir_all(dir.join("foreign")).unwrap();
    std::fs::write(dir.join("foreign/thesis.tex"), "mine").unwrap();
    std::fs::write(dir.join("file.txt"), "a file").unwrap();
    std::fs::create_dir_all(dir.join("frames")).unwrap();
    let tex = natural_texture(48, 40, 7).unwrap();
    save_gray(dir.join("texture.png"), &tex).unwrap();
    save_gray(dir.join("frames/0000.png"), &tex).unwrap();
    save_gray(dir.join("flat.png"), &GrayImage::new(32, 32, 0.5).unwrap()).unwrap();
    // One row more than 8192 x 8192 = MAX_PIXELS: a small file of a huge image.
    image::GrayImage::new(8192, 8193)
        .save(dir.join("huge.png"))
        .unwrap();
}

#[test]
fn every_edge_case_exits_with_its_status_and_says_why_in_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    scratch(dir);
    let d = dir.display().to_string();
    let mut failures = Vec::new();
    for c in [RANGES, OVERWRITE, NO_ESTIMATE, ALIASES]
        .into_iter()
        .flatten()
    {
        let args: Vec<String> = c
            .args
            .split_whitespace()
            .map(|a| a.replace("{dir}", &d))
            .collect();
        let name = Path::new(c.exe).file_name().unwrap().to_string_lossy();
        let r = run(c.exe, &args);
        let phrase = c.phrase.replace("{dir}", &d);
        // Class 7: one style (ours, or clap's for usage errors), no backtrace even with
        // RUST_BACKTRACE=1.
        let prefix = if c.code == 1 { "warning" } else { "error" };
        let styled =
            r.stderr.contains(&format!("{name}: {prefix}: ")) || r.stderr.starts_with("error: ");
        if r.code != Some(c.code)
            || !r.stderr.contains(&phrase)
            || !styled
            || r.stderr.to_lowercase().contains("backtrace")
        {
            failures.push(format!(
                "{name} {}: status {:?} (expected {}), {phrase:?} expected in:\n{}",
                args.join(" "),
                r.code,
                c.code,
                r.stderr
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // Nothing refused touched the user's folder or left a partial one beside it.
    assert_eq!(
        std::fs::read_to_string(dir.join("foreign/thesis.tex")).unwrap(),
        "mine"
    );
    let left: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".partial-") || n.contains(".old-"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn every_binary_documents_exit_status_and_output_policy_in_help() {
    for exe in [
        AMC, CLEAR, ES, INSERTION, INVARIANCE, JUMP, LK_BENCH, LK_TRACK, LOG_INFO, REPRODUCE,
        TOUCH, TRAJECTORY,
    ] {
        let r = run(exe, ["--help"]).ok();
        for phrase in [
            "Exit status: 0 done; 1 ran",
            "2 refused or failed",
            ".embodied-out",
        ] {
            assert!(r.stdout.contains(phrase), "{exe}: {phrase:?} not in --help");
        }
    }
}

#[test]
fn a_rerun_into_the_same_folder_replaces_it_and_force_replaces_a_foreign_one() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let args = |out: &Path| {
        vec![
            "--quick".to_string(),
            "--seed".into(),
            "2".into(),
            "--b".into(),
            "1".into(),
            "-o".into(),
            out.display().to_string(),
        ]
    };
    run(INVARIANCE, args(&out)).ok();
    std::fs::write(out.join("stale.csv"), "from another run").unwrap();
    run(INVARIANCE, args(&out)).ok();
    assert!(
        !out.join("stale.csv").exists(),
        "a stale file survived the rerun"
    );
    let json = read_json(&out.join("results.json"));
    assert_eq!(json["runs"].as_array().unwrap().len(), 2);
    // A folder of the user's own needs --force, and is then replaced as a whole.
    let mine = tmp.path().join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "x").unwrap();
    run(INVARIANCE, args(&mine)).fails(2, "--force");
    let mut forced = args(&mine);
    forced.push("--force".into());
    let r = run(INVARIANCE, forced).ok();
    assert!(!mine.join("notes.txt").exists());
    assert!(mine.join("results.json").exists());
    // Class 9: progress reaches a pipe as plain lines (stderr is not a terminal here).
    assert!(!r.stderr.contains('\r'), "{}", r.stderr);
}
