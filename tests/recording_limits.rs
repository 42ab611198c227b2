//! Resource bounds of the recording readers (DESIGN §8): a small MCAP file holding one
//! zstd chunk that declares (and would really expand to) 1.125 GiB is refused by `swrc
//! info`, `eval`, `recover` and `replay` with an error naming the chunk, its sizes and the
//! cap, quickly and without the memory; and the writer refuses a chunk size the readers
//! would refuse. `replay` reads the file before it creates any DDS participant, so the
//! refusal needs no network.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use swrc::recording::writer::{MAX_CHUNK_BYTES, MAX_CHUNK_SIZE, RecordOptions};

/// What the chunk expands to: 1.125 GiB of zeros.
const EXPANDED: u64 = 1152 << 20;

fn dir(test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("recording_limits-{test}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn string(b: &mut Vec<u8>, s: &str) {
    b.extend((s.len() as u32).to_le_bytes());
    b.extend(s.as_bytes());
}

fn record(b: &mut Vec<u8>, op: u8, body: &[u8]) {
    b.push(op);
    b.extend((body.len() as u64).to_le_bytes());
    b.extend(body);
}

/// A zstd frame of `n` zero bytes made of RLE blocks (4 bytes per 128 KiB), with its
/// content size in the frame header: a valid frame that really decodes to `n` bytes.
fn zstd_rle_frame(n: u64) -> Vec<u8> {
    let mut f = vec![0x28, 0xb5, 0x2f, 0xfd];
    // Frame header descriptor: 8-byte content size (flag 3), single segment.
    f.push(0b1110_0000);
    f.extend(n.to_le_bytes());
    let mut left = n;
    while left > 0 {
        let size = left.min(128 << 10);
        left -= size;
        // Block header (24 bits): last block, type 1 (RLE), size; then the byte.
        let h = u32::from(left == 0) | (1 << 1) | ((size as u32) << 3);
        f.extend(&h.to_le_bytes()[..3]);
        f.push(0);
    }
    f
}

/// CRC-32 of `n` zero bytes (n a multiple of 128 KiB), without hashing them all.
fn crc_of_zeros(n: u64) -> u32 {
    let block = 128u64 << 10;
    let mut unit = crc32fast::Hasher::new();
    unit.update(&vec![0u8; block as usize]);
    let mut total = crc32fast::Hasher::new();
    // Binary expansion of the block count, doubling `unit`.
    let mut count = n / block;
    while count > 0 {
        if count & 1 == 1 {
            total.combine(&unit);
        }
        let u = unit.clone();
        unit.combine(&u);
        count >>= 1;
    }
    total.finalize()
}

/// The bomb: magic, header, one zstd chunk declaring (honestly) `n` bytes with their CRC
/// (xor `crc_flip`), data end, footer, magic. About 36 KB for `EXPANDED`.
fn bomb(path: &Path, n: u64, crc_flip: u32) -> u64 {
    let mut b = b"\x89MCAP0\r\n".to_vec();
    let mut h = Vec::new();
    string(&mut h, "ros2");
    string(&mut h, "bomb");
    record(&mut b, 0x01, &h);
    let chunk_at = b.len() as u64;
    let frame = zstd_rle_frame(n);
    let mut c = Vec::new();
    c.extend(0u64.to_le_bytes()); // message start time
    c.extend(0u64.to_le_bytes()); // message end time
    c.extend(n.to_le_bytes());
    c.extend((crc_of_zeros(n) ^ crc_flip).to_le_bytes());
    string(&mut c, "zstd");
    c.extend((frame.len() as u64).to_le_bytes());
    c.extend(&frame);
    record(&mut b, 0x06, &c);
    record(&mut b, 0x0f, &0u32.to_le_bytes());
    let mut f = Vec::new();
    f.extend(0u64.to_le_bytes());
    f.extend(0u64.to_le_bytes());
    f.extend(0u32.to_le_bytes());
    record(&mut b, 0x02, &f);
    b.extend(b"\x89MCAP0\r\n");
    fs::write(path, &b).unwrap();
    chunk_at
}

/// Runs the built binary with `args`: exit code, stdout + stderr, wall time and peak RSS
/// (bytes, from wait4's rusage). Killed (and failed) after 60 s.
fn measured(d: &Path, args: &[&str]) -> (i32, String, Duration, u64) {
    let (out_p, err_p) = (d.join("stdout"), d.join("stderr"));
    let t0 = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_swrc"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(fs::File::create(&out_p).unwrap())
        .stderr(fs::File::create(&err_p).unwrap())
        .spawn()
        .unwrap();
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: rusage is plain data, filled by wait4.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    loop {
        // SAFETY: waits for our own child, writing into the two locals.
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        assert!(r >= 0, "wait4: {}", std::io::Error::last_os_error());
        if r == pid {
            break;
        }
        if t0.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("swrc {args:?} still running after 60 s");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let wall = t0.elapsed();
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        -libc::WTERMSIG(status)
    };
    let text = format!(
        "{}{}",
        fs::read_to_string(&out_p).unwrap(),
        fs::read_to_string(&err_p).unwrap()
    );
    (code, text, wall, usage.ru_maxrss as u64 * 1024)
}

#[test]
fn the_frame_builder_makes_a_real_zstd_frame() {
    // The same file with a chunk of 9 x 128 KiB (under the cap) reads: the frame decodes to
    // its declared size and CRC (runs of 9 zero bytes parse as empty records of an unknown
    // opcode, which readers skip). With the CRC off by one bit, the chunk is refused.
    let d = dir("frame");
    let n = 9 * (128 << 10);
    let p = d.join("small.mcap");
    bomb(&p, n, 0);
    let rec = swrc::recording::Recording::open_lenient(&p).unwrap();
    assert_eq!(
        (rec.scan.chunks, rec.scan.damaged.len()),
        (1, 0),
        "{:?}",
        rec.scan.error
    );
    bomb(&p, n, 1);
    let rec = swrc::recording::Recording::open_lenient(&p).unwrap();
    assert_eq!(rec.scan.chunks, 0);
    assert!(
        rec.scan
            .error
            .unwrap()
            .reason
            .to_lowercase()
            .contains("crc")
    );
}

#[test]
fn a_decompression_bomb_is_refused_quickly_and_small() {
    let d = dir("bomb");
    let p = d.join("bomb.mcap");
    let chunk_at = bomb(&p, EXPANDED, 0);
    let size = fs::metadata(&p).unwrap().len();
    assert!(size < 64 << 10, "{size} bytes");
    assert!(EXPANDED > MAX_CHUNK_BYTES);
    let f = p.to_str().unwrap();
    let out = d.join("out.mcap");
    let o = out.to_str().unwrap();
    for args in [
        vec!["info", f],
        vec!["eval", f, "--task", "narma10"],
        vec!["recover", f, o],
        // Reads (and refuses) the file before any DDS participant exists.
        vec!["replay", f],
    ] {
        let (code, text, wall, rss) = measured(&d, &args);
        eprintln!(
            "swrc {}: exit {code}, {:.3} s, peak RSS {:.1} MB",
            args[0],
            wall.as_secs_f64(),
            rss as f64 / 1e6
        );
        assert_eq!(code, 1, "swrc {args:?}: {text}");
        let words: Vec<String> = vec![
            format!("the chunk at byte {chunk_at}"),
            format!("says {EXPANDED} uncompressed bytes"),
            format!("cap of {MAX_CHUNK_BYTES} bytes"),
            "decompression bomb".into(),
        ];
        for w in &words {
            assert!(
                text.contains(w),
                "swrc {}: '{w}' missing from: {text}",
                args[0]
            );
        }
        assert!(wall < Duration::from_secs(5), "swrc {}: {wall:?}", args[0]);
        assert!(rss < 200_000_000, "swrc {}: peak RSS {rss} bytes", args[0]);
    }
    assert!(!out.exists(), "recover wrote nothing");
}

#[test]
fn the_writer_refuses_chunks_the_readers_would_refuse() {
    let d = dir("chunk_size");
    for (size, ok) in [
        (MAX_CHUNK_SIZE, true),
        (MAX_CHUNK_SIZE + 1, false),
        (1 << 30, false),
    ] {
        let opts = RecordOptions {
            chunk_size: size,
            ..Default::default()
        };
        assert_eq!(opts.validate().is_ok(), ok, "{size}");
        if !ok {
            let e = opts.validate().unwrap_err().to_string();
            assert!(
                e.contains("chunk_size") && e.contains(&MAX_CHUNK_BYTES.to_string()),
                "{e}"
            );
            let (code, text, _, _) = measured(
                &d,
                &[
                    "record",
                    "-o",
                    d.join("x.mcap").to_str().unwrap(),
                    "--chunk-size",
                    &size.to_string(),
                ],
            );
            assert_eq!(code, 1, "{text}");
            assert!(text.contains("chunk_size"), "{text}");
            assert!(!d.join("x.mcap").exists());
        }
    }
}
