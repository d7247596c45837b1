//! Edge extraction of reference-solver snapshots (the rule itself is tested in analysis_edges)
//! and the CSV writers, against hand-worked cases.

use talus::fv::{
    EdgeRow, EdgeSampling, Edges, FvError, Grid, MassSample, Snapshot, write_edges_csv,
    write_mass_csv, write_snapshots_csv,
};

fn four_cells() -> Snapshot {
    Snapshot {
        t: 1.5,
        grid: Grid {
            x_min: 0.0,
            x_max: 4.0,
            cells: 4,
        },
        h: vec![0.0, 1.0, 1.0, 0.0],
        u: vec![0.0, 0.5, -0.25, 0.0],
    }
}

#[test]
fn depth_is_linear_between_cell_centres() {
    let s = four_cells();
    // Centres at 0.5, 1.5, 2.5, 3.5; constant in the outer half cells.
    let table = [
        (0.0, 0.0),
        (0.5, 0.0),
        (1.0, 0.5),
        (1.25, 0.75),
        (2.0, 1.0),
        (3.0, 0.5),
        (3.75, 0.0),
        (4.0, 0.0),
    ];
    for (x, h) in table {
        assert!(
            (s.depth_at(x) - h).abs() < 1e-15,
            "h({x}) = {}",
            s.depth_at(x)
        );
    }
    assert_eq!(s.mass(), 2.0);
    // 9 points 0, 0.5, ..., 4: wet (h > 0.25) at 1.0 ..= 3.0.
    let sampling = EdgeSampling {
        n_points: 9,
        threshold: 0.25,
    };
    assert_eq!(
        s.edges(&sampling).unwrap(),
        Edges::Single {
            rear: 1.0,
            front: 3.0
        }
    );
    assert_eq!(sampling.points(0.0, 4.0).last(), Some(&4.0));
}

#[test]
fn bad_sampling_is_an_error() {
    let s = four_cells();
    let one_point = EdgeSampling {
        n_points: 1,
        threshold: 0.1,
    };
    assert!(matches!(
        s.edges(&one_point),
        Err(FvError::BadParameter {
            name: "n_points",
            ..
        })
    ));
    let nan = EdgeSampling {
        n_points: 10,
        threshold: f64::NAN,
    };
    assert!(matches!(
        s.edges(&nan),
        Err(FvError::BadParameter {
            name: "threshold",
            ..
        })
    ));
}

#[test]
fn csv_writers() {
    let mut out = Vec::new();
    write_snapshots_csv(&mut out, &[four_cells()]).unwrap();
    assert_eq!(
        String::from_utf8(out).unwrap(),
        "t,x,h,u\n1.5,0.5,0,0\n1.5,1.5,1,0.5\n1.5,2.5,1,-0.25\n1.5,3.5,0,0\n"
    );

    let rows = [
        EdgeRow {
            t: 0.9,
            edges: Edges::Single {
                rear: 0.25,
                front: 2.75,
            },
        },
        EdgeRow {
            t: 1.7,
            edges: Edges::Dry,
        },
        EdgeRow {
            t: 2.5,
            edges: Edges::Split {
                rear: 1.0,
                front: 4.5,
                segments: vec![(1.0, 2.0), (3.0, 4.5)],
            },
        },
    ];
    let mut out = Vec::new();
    write_edges_csv(&mut out, &rows).unwrap();
    assert_eq!(
        String::from_utf8(out).unwrap(),
        "t,x_front,x_rear,segments\n0.9,2.75,0.25,1\n1.7,,,0\n2.5,4.5,1,2\n"
    );

    let mut out = Vec::new();
    let m = MassSample {
        t: 0.5,
        mass: 1.25,
        outflow: 0.125,
        wall_inflow: 0.0,
    };
    write_mass_csv(&mut out, &[m]).unwrap();
    assert_eq!(
        String::from_utf8(out).unwrap(),
        "t,mass,outflow,wall_inflow\n0.5,1.25,0.125,0\n"
    );
}
