//! The run's persistence against independent truth: the random stream against the
//! reference xoshiro256++/splitmix64 algorithms written out here, checkpoints bit for bit
//! through real files (and their failure modes), and safetensors parsed back by hand.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use talus::atomic::{write_atomic, write_atomic_with};
use talus::train::optim::adam::{Adam, AdamConfig, AdamState};
use talus::train::optim::lbfgs::{Lbfgs, LbfgsConfig};
use talus::train::record::checkpoint::{
    self, Checkpoint, CheckpointError, OptimiserState, Position,
};
use talus::train::record::export::{Tensor, write_safetensors};
use talus::train::record::rng::{RngState, TrainRng};

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("train_io-{name}"));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

// ---------------------------------------------------------------- random stream

/// splitmix64, as in Vigna's reference splitmix64.c.
fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9e3779b97f4a7c15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    z ^ (z >> 31)
}

/// xoshiro256++, as in Blackman & Vigna's reference xoshiro256plusplus.c.
fn xoshiro256pp(s: &mut [u64; 4]) -> u64 {
    let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
    let t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = s[3].rotate_left(45);
    result
}

#[test]
fn the_stream_is_xoshiro256pp_seeded_by_splitmix64() {
    // The reference splitmix64 against a published output (splitmix64.c, this seed).
    let mut x = 1477776061723855037u64;
    assert_eq!(splitmix64(&mut x), 1985237415132408290);

    let seed = 20240917u64;
    let mut sm = seed;
    let mut s = [0u64; 4];
    for w in &mut s {
        *w = splitmix64(&mut sm);
    }
    let mut rng = TrainRng::from_seed(seed);
    assert_eq!(rng.state(), RngState { words: s });
    for _ in 0..100 {
        assert_eq!(rng.next_u64(), xoshiro256pp(&mut s));
    }
    // uniform() is the top 53 bits scaled by 2^-53.
    for _ in 0..100 {
        let want = (xoshiro256pp(&mut s) >> 11) as f64 / 9007199254740992.0;
        assert_eq!(rng.uniform(), want);
    }
}

#[test]
fn same_seed_same_stream_and_different_seeds_differ() {
    let (mut a, mut b, mut c) = (
        TrainRng::from_seed(7),
        TrainRng::from_seed(7),
        TrainRng::from_seed(8),
    );
    let xa: Vec<u64> = (0..1000).map(|_| a.next_u64()).collect();
    let xb: Vec<u64> = (0..1000).map(|_| b.next_u64()).collect();
    let xc: Vec<u64> = (0..1000).map(|_| c.next_u64()).collect();
    assert_eq!(xa, xb);
    assert!(xa.iter().zip(&xc).all(|(a, c)| a != c));
}

#[test]
fn restoring_a_saved_state_continues_the_same_stream() {
    let mut rng = TrainRng::from_seed(42);
    for _ in 0..137 {
        rng.uniform();
    }
    let json = serde_json::to_string(&rng.state()).unwrap();
    let ahead: Vec<f64> = (0..1000).map(|_| rng.uniform_in(-2.0, 3.0)).collect();
    let mut resumed = TrainRng::from_state(&serde_json::from_str(&json).unwrap()).unwrap();
    let again: Vec<f64> = (0..1000).map(|_| resumed.uniform_in(-2.0, 3.0)).collect();
    assert_eq!(ahead, again);
    assert_eq!(resumed, rng);
    assert!(TrainRng::from_state(&RngState { words: [0; 4] }).is_err());
}

#[test]
fn uniform_draws_have_the_moments_and_spread_of_the_uniform_law() {
    const N: usize = 100_000;
    let mut rng = TrainRng::from_seed(1);
    let u: Vec<f64> = (0..N).map(|_| rng.uniform()).collect();
    assert!(u.iter().all(|&x| (0.0..1.0).contains(&x)));
    // Mean 1/2 with standard error √(1/12/N); variance 1/12 with standard error
    // √((1/80 − 1/144)/N). Five standard errors: a false alarm is a ~1e-6 event.
    let n = N as f64;
    let mean = u.iter().sum::<f64>() / n;
    let var = u.iter().map(|x| (x - 0.5) * (x - 0.5)).sum::<f64>() / n;
    assert!((mean - 0.5).abs() < 5.0 * (1.0 / 12.0 / n).sqrt(), "{mean}");
    assert!(
        (var - 1.0 / 12.0).abs() < 5.0 * ((1.0 / 80.0 - 1.0 / 144.0) / n).sqrt(),
        "{var}"
    );
    // χ² over 16 equal bins: 15 degrees of freedom, P(χ² > 45) ≈ 7e-5.
    let mut bins = [0usize; 16];
    for &x in &u {
        bins[(x * 16.0) as usize] += 1;
    }
    let e = n / 16.0;
    let chi2: f64 = bins.iter().map(|&b| (b as f64 - e).powi(2) / e).sum();
    assert!(chi2 < 45.0, "χ² = {chi2}");

    // [lo, hi): in range, mean (lo + hi)/2.
    let (lo, hi) = (-3.0, 5.0);
    let v: Vec<f64> = (0..N).map(|_| rng.uniform_in(lo, hi)).collect();
    assert!(v.iter().all(|&x| lo <= x && x < hi));
    let mean = v.iter().sum::<f64>() / n;
    assert!(
        (mean - 1.0).abs() < 5.0 * ((hi - lo) * (hi - lo) / 12.0 / n).sqrt(),
        "{mean}"
    );
}

#[test]
fn rand_distributions_draw_from_the_same_stream() {
    use rand::RngExt;
    let mut a = TrainRng::from_seed(3);
    let mut b = TrainRng::from_seed(3);
    let x: u64 = a.random();
    assert_eq!(x, b.next_u64());
    let k = a.random_range(10..20u32);
    assert!((10..20).contains(&k));
}

// ---------------------------------------------------------------- atomic writes

#[test]
fn atomic_writes_replace_the_file_and_leave_no_temp_file() {
    let dir = scratch("atomic");
    let path = dir.join("out.txt");
    write_atomic(&path, b"first").unwrap();
    write_atomic(&path, b"second").unwrap();
    assert_eq!(fs::read(&path).unwrap(), b"second");
    assert_eq!(listing(&dir), ["out.txt"]);

    // A writer that fails part-way: the old file survives and the temp file is gone.
    let err = write_atomic_with(&path, |w| {
        w.write_all(b"half")?;
        Err(std::io::Error::other("disk on fire"))
    })
    .unwrap_err();
    assert!(
        err.to_string().contains("out.txt") && err.to_string().contains("disk on fire"),
        "{err}"
    );
    assert_eq!(fs::read(&path).unwrap(), b"second");
    assert_eq!(listing(&dir), ["out.txt"]);

    // A directory that does not exist is an error naming the file.
    let err = write_atomic(&dir.join("missing/out.txt"), b"x").unwrap_err();
    assert!(err.to_string().contains("missing/out.txt"), "{err}");
}

// ---------------------------------------------------------------- checkpoints

/// Values that decimal round trips get wrong if anything is inexact: thirds, subnormals,
/// extremes, signed zero, non-finite values, and a spread of random magnitudes.
fn awkward_f32() -> Vec<f32> {
    let mut v = vec![
        1.0 / 3.0,
        -0.0,
        1e-40,
        f32::MIN_POSITIVE,
        f32::MAX,
        -f32::MAX,
        0.1,
        16777217.0,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
    ];
    let mut rng = TrainRng::from_seed(11);
    v.extend(
        (0..500).map(|_| {
            ((rng.uniform() - 0.5) * 10f64.powi((rng.next_u64() % 60) as i32 - 30)) as f32
        }),
    );
    v
}

fn awkward_f64() -> Vec<f64> {
    let mut v = vec![
        1.0 / 3.0,
        -0.0,
        5e-324,
        f64::MAX,
        0.1,
        2f64.powi(53) + 2.0,
        f64::NAN,
        f64::INFINITY,
    ];
    let mut rng = TrainRng::from_seed(12);
    v.extend(
        (0..500).map(|_| (rng.uniform() - 0.5) * 10f64.powi((rng.next_u64() % 600) as i32 - 300)),
    );
    v
}

fn labels() -> BTreeMap<String, String> {
    BTreeMap::from([("spec".to_string(), "sha256:0123abcd".to_string())])
}

#[test]
fn checkpoints_round_trip_bit_for_bit_in_f32_and_f64() {
    let dir = scratch("roundtrip");

    let params = awkward_f32();
    let n = params.len();
    let mut adam = Adam::<f32>::new(n, AdamConfig::default()).unwrap();
    let grad: Vec<f32> = (0..n).map(|i| (i as f32 * 0.37).sin()).collect();
    let mut p: Vec<f32> = vec![0.5; n];
    for _ in 0..3 {
        adam.step(&mut p, &grad, 1e-3);
    }
    let mut rng = TrainRng::from_seed(5);
    rng.uniform();
    let ck = Checkpoint {
        position: Position {
            phase: 2,
            step: 1234,
        },
        params: params.clone(),
        optimiser: OptimiserState::Adam(adam.state().clone()),
        rng: rng.state(),
        labels: labels(),
    };
    let path = dir.join("run.ckpt.json");
    checkpoint::save(&path, &ck).unwrap();
    assert_eq!(listing(&dir), ["run.ckpt.json"], "no temp file remains");
    let back = checkpoint::load::<f32>(&path, n).unwrap();
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&back.params), bits(&params));
    let OptimiserState::Adam(AdamState { m, v, step }) = &back.optimiser else {
        panic!()
    };
    assert_eq!(
        (bits(m), bits(v), *step),
        (bits(&adam.state().m), bits(&adam.state().v), 3)
    );
    assert_eq!(
        (back.position, back.rng, &back.labels),
        (ck.position, ck.rng, &ck.labels)
    );

    // f64, with an L-BFGS state taken from a real run.
    let params = awkward_f64();
    let n = params.len();
    let mut x = vec![0.25f64; n];
    let mut lbfgs = Lbfgs::new(LbfgsConfig {
        max_iter: 4,
        ..Default::default()
    })
    .unwrap();
    lbfgs.minimize(&mut x, |x, g| {
        let mut f = 0.0;
        for (i, (&x, g)) in x.iter().zip(g.iter_mut()).enumerate() {
            let w = 1.0 + i as f64 % 7.0;
            *g = w * (x - 1.0);
            f += 0.5 * w * (x - 1.0) * (x - 1.0);
        }
        f
    });
    let ck = Checkpoint {
        position: Position { phase: 3, step: 4 },
        params: params.clone(),
        optimiser: OptimiserState::Lbfgs(lbfgs.state().clone()),
        rng: rng.state(),
        labels: BTreeMap::new(),
    };
    let path = dir.join("run64.ckpt.json");
    checkpoint::save(&path, &ck).unwrap();
    let back = checkpoint::load::<f64>(&path, n).unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&back.params), bits(&params));
    assert_eq!(
        back.optimiser, ck.optimiser,
        "L-BFGS state (no NaN in it) compares equal"
    );
}

fn small_checkpoint(dir: &Path) -> PathBuf {
    let ck = Checkpoint {
        position: Position { phase: 0, step: 10 },
        params: vec![1.5f32, -2.25, 1e-7],
        optimiser: OptimiserState::Adam(AdamState {
            m: vec![0.1; 3],
            v: vec![0.2; 3],
            step: 10,
        }),
        rng: TrainRng::from_seed(9).state(),
        labels: labels(),
    };
    let path = dir.join("small.ckpt.json");
    checkpoint::save(&path, &ck).unwrap();
    path
}

#[test]
fn truncated_checkpoints_are_errors_that_name_the_file() {
    let dir = scratch("truncated");
    let path = small_checkpoint(&dir);
    let full = fs::read(&path).unwrap();
    let cut_path = dir.join("cut.ckpt.json");
    // Cuts spread over the file and every cut in its last 40 bytes, all short of the
    // closing brace (the file ends "}\n").
    let end = full.len() - 1;
    let cuts = (0..end)
        .step_by(end / 100 + 1)
        .chain(end.saturating_sub(40)..end);
    for len in cuts {
        fs::write(&cut_path, &full[..len]).unwrap();
        match checkpoint::load::<f32>(&cut_path, 3) {
            Err(e @ CheckpointError::Corrupt { .. }) => {
                assert!(e.to_string().contains("cut.ckpt.json"), "{e}")
            }
            other => panic!("cut at {len}: {other:?}"),
        }
    }
}

#[test]
fn missing_mismatched_and_foreign_checkpoints_are_clear_errors() {
    let dir = scratch("errors");
    let path = small_checkpoint(&dir);
    let text = fs::read_to_string(&path).unwrap();
    let load32 = |p: &Path, n| checkpoint::load::<f32>(p, n).unwrap_err();

    let e = load32(&dir.join("nope.json"), 3);
    assert!(
        matches!(e, CheckpointError::Missing { .. }) && e.to_string().contains("nope.json"),
        "{e}"
    );

    let other = dir.join("v2.json");
    assert!(text.contains("\"version\": 1"));
    fs::write(&other, text.replace("\"version\": 1", "\"version\": 2")).unwrap();
    let e = load32(&other, 3);
    assert!(
        matches!(e, CheckpointError::Version { found: 2, .. }),
        "{e}"
    );
    assert!(
        e.to_string().contains("v2.json") && e.to_string().contains("version 2"),
        "{e}"
    );

    let e = checkpoint::load::<f64>(&path, 3).unwrap_err();
    assert!(
        matches!(e, CheckpointError::Mismatch { .. }) && e.to_string().contains("f32"),
        "{e}"
    );

    let e = load32(&path, 4);
    assert!(
        matches!(e, CheckpointError::Mismatch { .. }) && e.to_string().contains("3 parameters"),
        "{e}"
    );

    fs::write(&other, text.replace("talus-checkpoint", "something-else")).unwrap();
    assert!(matches!(load32(&other, 3), CheckpointError::Corrupt { .. }));

    // A well-formed file whose numbers were edited into nonsense.
    fs::write(&other, text.replace("1.5e0", "1.5x0")).unwrap();
    let e = load32(&other, 3);
    assert!(
        matches!(e, CheckpointError::Corrupt { .. }) && e.to_string().contains("1.5x0"),
        "{e}"
    );

    // Moments that do not match the parameters.
    fs::write(&other, text.replacen("1e-1 1e-1 1e-1", "1e-1 1e-1", 1)).unwrap();
    assert!(matches!(load32(&other, 3), CheckpointError::Corrupt { .. }));
}

// ---------------------------------------------------------------- safetensors

/// An independent reader: the safetensors layout parsed with nothing but the spec.
fn parse_safetensors(bytes: &[u8]) -> (serde_json::Value, &[u8], usize) {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header = std::str::from_utf8(&bytes[8..8 + n]).unwrap();
    assert!(header.starts_with('{'));
    let trimmed = header.trim_end_matches(' ');
    assert!(trimmed.ends_with('}'), "only spaces may pad the header");
    (serde_json::from_str(trimmed).unwrap(), &bytes[8 + n..], n)
}

#[test]
fn safetensors_export_parses_back_by_hand() {
    let dir = scratch("export");
    let w: Vec<f32> = vec![1.0, -2.0, 0.5, 3.25, -0.0, 1e-3];
    let b: Vec<f32> = vec![0.1, 0.2, 0.3];
    let out: Vec<f32> = vec![7.0];
    let meta = BTreeMap::from([
        ("activation".to_string(), "tanh".to_string()),
        ("format".to_string(), "pt".to_string()),
    ]);
    let path = dir.join("weights.safetensors");
    let tensors = [
        Tensor {
            name: "layers.0.weight",
            shape: &[3, 2],
            data: &w,
        },
        Tensor {
            name: "layers.0.bias",
            shape: &[3],
            data: &b,
        },
        Tensor {
            name: "scale",
            shape: &[],
            data: &out,
        },
    ];
    write_safetensors(&path, &tensors, &meta).unwrap();
    assert_eq!(listing(&dir), ["weights.safetensors"]);

    let bytes = fs::read(&path).unwrap();
    let (header, data, n) = parse_safetensors(&bytes);
    assert_eq!((8 + n) % 8, 0, "data starts 8-byte aligned");
    assert_eq!(header["__metadata__"]["activation"], "tanh");
    assert_eq!(header["__metadata__"]["format"], "pt");
    assert_eq!(header.as_object().unwrap().len(), 4);
    let expected = [
        ("layers.0.weight", vec![3, 2], &w),
        ("layers.0.bias", vec![3], &b),
        ("scale", vec![], &out),
    ];
    // The file orders tensors as the writer likes (the safetensors crate: by dtype, then
    // name); they must tile the data bytes with no gap, in the order of their offsets.
    let offsets = |name: &str| {
        let t = &header[name];
        (
            t["data_offsets"][0].as_u64().unwrap() as usize,
            t["data_offsets"][1].as_u64().unwrap() as usize,
        )
    };
    let mut in_file: Vec<_> = expected.iter().collect();
    in_file.sort_by_key(|(name, _, _)| offsets(name).0);
    let mut end = 0;
    for (name, shape, values) in in_file {
        let t = &header[*name];
        assert_eq!(t["dtype"], "F32");
        assert_eq!(t["shape"], serde_json::json!(shape));
        let (lo, hi) = offsets(name);
        assert_eq!(lo, end, "tensors are contiguous");
        assert_eq!(hi - lo, 4 * values.len());
        let got: Vec<u32> = data[lo..hi]
            .chunks(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(got, values.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
        end = hi;
    }
    // The safetensors project's own reader agrees.
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    for (name, shape, values) in &expected {
        let v = st.tensor(name).unwrap();
        assert_eq!(v.dtype(), safetensors::Dtype::F32);
        assert_eq!(v.shape(), &shape[..]);
        let got: Vec<f32> = (v.data().chunks(4))
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(got.len(), values.len());
        assert!(
            got.iter()
                .zip(values.iter())
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
    }
    assert_eq!(end, data.len(), "no bytes after the last tensor");

    // f64: dtype F64, eight bytes a value.
    let path64 = dir.join("w64.safetensors");
    let v = [std::f64::consts::PI, -1e-300];
    write_safetensors(
        &path64,
        &[Tensor {
            name: "w",
            shape: &[1, 2],
            data: &v,
        }],
        &BTreeMap::new(),
    )
    .unwrap();
    let bytes = fs::read(&path64).unwrap();
    let (header, data, _) = parse_safetensors(&bytes);
    assert_eq!(header["w"]["dtype"], "F64");
    assert!(header.get("__metadata__").is_none());
    assert_eq!(data.len(), 16);
    assert_eq!(f64::from_le_bytes(data[8..].try_into().unwrap()), -1e-300);
}

#[test]
fn safetensors_export_rejects_bad_tensors_without_writing() {
    let dir = scratch("export-bad");
    let path = dir.join("w.safetensors");
    let d = [1.0f32, 2.0, 3.0];
    let none = BTreeMap::new();
    for (tensors, word) in [
        (
            vec![Tensor {
                name: "a",
                shape: &[2, 2][..],
                data: &d[..],
            }],
            "shape",
        ),
        (
            vec![
                Tensor {
                    name: "a",
                    shape: &[3],
                    data: &d,
                },
                Tensor {
                    name: "a",
                    shape: &[3],
                    data: &d,
                },
            ],
            "two tensors",
        ),
        (
            vec![Tensor {
                name: "__metadata__",
                shape: &[3],
                data: &d,
            }],
            "cannot name",
        ),
    ] {
        let e = write_safetensors(&path, &tensors, &none).unwrap_err();
        assert!(
            e.to_string().contains(word) && e.to_string().contains("w.safetensors"),
            "{e}"
        );
    }
    assert!(listing(&dir).is_empty());
}
