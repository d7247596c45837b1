//! The subcommands that load a spec or a run and print what a room returns: `check`,
//! `compile`, `bench`, `simulate`, `eval`, `predict`. (`train` and `sweep` have their own
//! files.)

use std::path::Path;

use super::args::{BenchArgs, CalibrateArgs, PredictArgs, SimulateArgs};
use super::error::CliError;
use super::{init_threads, load_spec, parse_sets, spec_dir, spec_dir_or_dot};
use crate::compile::report::{Format, compile_report};
use crate::lang::Model;
use crate::train::run::Precision;

/// The spec with `--set` overrides, its data paths from its own directory as given.
fn load_with_sets(spec: &Path, sets: &[String]) -> Result<Model, CliError> {
    load_spec(spec, &spec_dir_or_dot(spec), &parse_sets(sets)?)
}

/// `talus check`: the summary of a spec that checks, and what the reference solves.
pub(super) fn check(spec: &Path, sets: &[String]) -> Result<(), CliError> {
    let model = load_with_sets(spec, sets)?;
    println!("ok: {}", spec.display());
    print!("{}", crate::lang::summary::summary(&model));
    if let Some(a) = crate::fv::model_check::agreement(&model) {
        println!(
            "  reference  solves the spec's equations {}",
            a.equations.join(", ")
        );
        if let Some(note) = a.note {
            println!("             {note}");
        }
    }
    Ok(())
}

/// `talus compile`: every residual and term expanded.
pub(super) fn compile(spec: &Path, format: Format, sets: &[String]) -> Result<(), CliError> {
    let model = load_with_sets(spec, sets)?;
    print!("{}", compile_report(&model, format));
    Ok(())
}

/// `talus bench`: one step of the chosen terms timed against its GEMM floor.
pub(super) fn bench(a: BenchArgs) -> Result<(), CliError> {
    if !(a.points > 0.0 && a.points.is_finite()) {
        return Err(CliError::flag(
            "--points",
            format!("must be a positive number, got {}", a.points),
        ));
    }
    init_threads(a.threads)?;
    let overrides = parse_sets(&a.sets)?;
    let model = load_spec(&a.spec, &spec_dir(&a.spec)?, &overrides)?;
    let terms: Vec<usize> = if a.terms.is_empty() {
        (0..model.losses.len()).collect()
    } else {
        (a.terms.iter())
            .map(|n| {
                (model.losses.iter())
                    .position(|t| t.name == *n)
                    .ok_or_else(|| CliError::NoTerm(n.clone()))
            })
            .collect::<Result<_, _>>()?
    };
    let par = if a.threads > 1 {
        faer::Par::rayon(a.threads)
    } else {
        faer::Par::Seq
    };
    let cfg = crate::train::bench::BenchConfig {
        terms,
        steps: a.steps.max(1),
        warmup: 3,
        points: a.points,
        par,
        low_precision: a.precision.low_precision(),
    };
    let hidden: Vec<String> = model.network.hidden.iter().map(|h| h.to_string()).collect();
    let label = format!(
        "{} hidden [{}], {} threads, {}",
        a.spec.display(),
        hidden.join(", "),
        a.threads,
        a.precision
    );
    let label = match a.precision.low_precision() {
        Some(_) if !crate::exec::bf16::available() => {
            format!("{label} (no bfloat16 products here: they run in f32)")
        }
        Some(_) => format!("{label} on {}", crate::exec::bf16::tier().describe()),
        None => label,
    };
    let r = if a.precision == Precision::F64 {
        crate::train::bench::bench::<f64>(&model, &cfg)?
    } else {
        crate::train::bench::bench::<f32>(&model, &cfg)?
    };
    print!("{}", r.table(&label));
    Ok(())
}

/// `talus calibrate`: the spec's params fitted with the reference solver (the baseline of
/// an inverse problem).
pub(super) fn calibrate(a: CalibrateArgs) -> Result<(), CliError> {
    let overrides = parse_sets(&a.sets)?;
    let model = load_spec(&a.spec, &spec_dir(&a.spec)?, &overrides)?;
    if let Some(c) = a.cells {
        crate::fv::outputs::check_cells(Some(c))?;
    }
    let request = crate::calibrate::CalibrationRequest {
        grid: a.grid,
        rounds: a.rounds,
        cells: a.cells,
    };
    let total = a.grid.pow(model.params.len().min(2) as u32) * (a.rounds + 1);
    let mut done = 0;
    let started = std::time::Instant::now();
    // Progress on a terminal only: a log gets the result, not a line per solve.
    let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let c = crate::calibrate::calibrate(&model, &request, |e| {
        done += 1;
        if tty {
            let at: Vec<String> = e.shown.iter().map(|v| format!("{v:.4}")).collect();
            eprint!(
                "\r  solve {done}/{total}: ({}) misfit {:.3e}   ",
                at.join(", "),
                e.misfit
            );
        }
    })?;
    if tty {
        eprintln!();
    }
    if let Some(path) = &a.out {
        crate::atomic::write_atomic(path, c.csv().as_bytes())?;
        println!("wrote {} ({} solves)", path.display(), c.evaluations.len());
        if let Some(map) = c.surface() {
            let fig = crate::analysis::plot::Figure::new(format!(
                "log10 edge misfit over {} and {}",
                c.names[0], c.names[1]
            ))
            .with_caption("the solver's, on the first round's grid; white: no edges");
            let f = crate::analysis::plot::plot_heat_map(&path.with_extension(""), &fig, &map)
                .map_err(crate::calibrate::CalibrateError::from)?;
            println!("wrote {}", f.png.display());
        }
    }
    println!("calibrated: {}", c.describe());
    println!("  wall time {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}

pub(super) fn simulate(a: SimulateArgs) -> Result<(), CliError> {
    let overrides = parse_sets(&a.sets)?;
    // The solver needs no data: the spec may read the record this run writes.
    let loaded = crate::load::load_for_solver(&a.spec, &spec_dir(&a.spec)?, &overrides);
    let model = loaded.map(super::warned).map_err(super::refused)?;
    if let Some(path) = &a.twin {
        let command: Vec<String> = std::env::args().collect();
        let command = format!("talus {}", command[1..].join(" "));
        let noise = a.noise.map(|sigma| crate::fv::twin::EdgeNoise {
            sigma,
            seed: a.seed.unwrap_or(0),
        });
        let request = crate::fv::outputs::TwinRequest {
            path,
            times: &a.times,
            cells: a.cells,
            noise,
            force: a.force,
            command: &command,
        };
        let warnings = crate::fv::outputs::write_twin(&model, &request)?;
        for w in warnings {
            eprintln!("warning: {w}");
        }
        let noisy = noise.map_or(String::new(), |n| {
            format!(", NOISY: sigma {}, seed {}", n.sigma, n.seed)
        });
        println!(
            "wrote {} ({} rows, SYNTHETIC{noisy})",
            path.display(),
            a.times.len()
        );
        return Ok(());
    }
    let s = crate::fv::outputs::simulate_into(&model, a.cells, &a.times, &a.out)?;
    // The outflow is mass the budget accounts for; the budget error is what it does not.
    let outflow = if s.outflow > 0.0 {
        format!(
            "{:.2} % of the mass left through the open end; ",
            100.0 * s.outflow
        )
    } else {
        String::new()
    };
    println!(
        "simulated to t = {} on {} cells: {} snapshots, {outflow}mass budget error {:.1e}; wrote {}",
        s.t_final,
        s.cells,
        s.snapshots,
        s.mass_budget_error,
        a.out.display()
    );
    Ok(())
}

/// `talus eval`: exit 0 scored, 3 a failed result (a collapsed or a diverged run), 1 an
/// error.
pub(super) fn eval(run: &Path) -> i32 {
    match crate::evaluate::evaluate(run) {
        Ok(e) => {
            print!("{}", e.report.render_table());
            for f in &e.files {
                println!("wrote {}", f.display());
            }
            // A failed evaluation (a collapsed run) is a result, reported as such; the exit
            // code says so for scripts.
            if e.report.is_failed() { 3 } else { 0 }
        }
        Err(e) => {
            eprintln!("error: {e}");
            // A run that failed is a failed result, as a collapsed one is.
            if matches!(e, crate::evaluate::EvalError::RunFailed(_)) {
                3
            } else {
                1
            }
        }
    }
}

/// `talus predict`: the fields at the points asked for, as CSV on stdout or in a file.
pub(super) fn predict(a: PredictArgs) -> Result<(), CliError> {
    use crate::predict::{Points, parse_grid, predict, split_fields};
    let points = match (&a.at, &a.grid) {
        (Some(file), _) => Points::Csv(file.clone()),
        (None, Some(g)) => Points::Grid(parse_grid(g)?),
        (None, None) => unreachable!("clap requires one of --at, --grid"),
    };
    let fields: Vec<String> = a.fields.iter().flat_map(|f| split_fields(f)).collect();
    let p = predict(&a.run, &points, &fields)?;
    for w in &p.outside {
        eprintln!("warning: {w}");
    }
    let csv = p.to_csv();
    match &a.out {
        Some(path) => {
            crate::atomic::write_atomic(path, csv.as_bytes())?;
            eprintln!(
                "wrote {} ({} points, {} fields)",
                path.display(),
                p.values.first().map_or(0, Vec::len),
                p.columns.len() - p.n_coords
            );
        }
        None => {
            use std::io::Write;
            let mut out = std::io::stdout().lock();
            // A closed pipe (`| head`) ends the output; it is not an error.
            let _ = out.write_all(csv.as_bytes());
        }
    }
    Ok(())
}
