//! The shipped twin record is exactly what `talus simulate --twin` makes from the reference
//! spec, and says in its header that it is synthetic.

use std::path::Path;

#[test]
fn shipped_twin_record_is_reproduced_by_the_reference_solver() {
    let (m, _, _) = talus::load::load(Path::new("specs/savage_hutter_curved.pinn"))
        .map_err(|e| e.render())
        .unwrap();
    let shipped = std::fs::read_to_string("data/exp73_twin.csv").unwrap();
    assert!(
        shipped.starts_with("# SYNTHETIC"),
        "the record must say it is synthetic"
    );
    let table = m.datasets[0]
        .table
        .as_ref()
        .expect("the reference spec's data exists");
    let times: Vec<f64> = table.rows.iter().map(|r| r[0]).collect();
    assert_eq!(times.len(), 16);
    let (made, warnings) = talus::fv::twin::twin_record(&m, &times, None, "test").unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    let rows = |s: &str| {
        s.lines()
            .filter(|l| !l.starts_with('#'))
            .map(String::from)
            .collect::<Vec<_>>()
    };
    assert_eq!(rows(&made), rows(&shipped));
}

/// `simulate --twin --noise S --seed N` (issue 35): the edges of the noiseless record plus
/// seeded N(0, S²) noise — the same file for the same seed, another for another, the noise's
/// mean and spread as asked over 400 draws — and a header that says so.
#[test]
fn a_noisy_twin_adds_seeded_gaussian_noise_and_says_so() {
    use talus::fv::twin::{EdgeNoise, twin_record, twin_record_with_noise};
    let (m, _, _) = talus::load::load(Path::new("specs/savage_hutter_curved.pinn"))
        .map_err(|e| e.render())
        .unwrap();
    let times: Vec<f64> = (0..200).map(|i| 0.5 + 0.065 * i as f64).collect();
    let edges = |text: &str| -> Vec<f64> {
        (text.lines())
            .filter(|l| !l.starts_with('#') && !l.starts_with('t'))
            .flat_map(|l| l.split(',').skip(1).map(|v| v.parse::<f64>().unwrap()))
            .collect()
    };
    let noisy = |sigma, seed| {
        let noise = Some(EdgeNoise { sigma, seed });
        twin_record_with_noise(&m, &times, None, "test", noise)
            .unwrap()
            .0
    };
    let (clean, _) = twin_record(&m, &times, None, "test").unwrap();
    let a = noisy(0.05, 7);
    assert!(a.starts_with("# SYNTHETIC"), "{a}");
    assert!(a.contains("# NOISY: seeded Gaussian noise (sigma = 0.05, seed = 7)"));
    assert!(!clean.contains("NOISY"));
    assert_eq!(a, noisy(0.05, 7), "the same seed gives the same record");
    assert_ne!(
        edges(&a),
        edges(&noisy(0.05, 8)),
        "another seed, other noise"
    );
    assert_eq!(edges(&noisy(0.0, 7)), edges(&clean), "no noise at sigma 0");
    // The added noise, up to the file's 4 decimals.
    let d: Vec<f64> = edges(&a)
        .iter()
        .zip(edges(&clean))
        .map(|(n, c)| n - c)
        .collect();
    assert_eq!(d.len(), 400);
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (d.len() - 1) as f64).sqrt();
    // Standard errors: 0.05 / 20 = 0.0025 for the mean, ~0.0018 for the spread.
    assert!(mean.abs() < 0.01, "mean {mean}");
    assert!((sd - 0.05).abs() < 0.007, "spread {sd}");
    // Gaussian, not uniform: about 4.6 % of draws beyond 2 sigma (uniform of that spread: 0).
    let far = d.iter().filter(|x| x.abs() > 0.1).count();
    assert!((5..=40).contains(&far), "{far} of 400 beyond 2 sigma");
}
