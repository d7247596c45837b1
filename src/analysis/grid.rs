//! Tensor grids: every combination of a few axes' points, one column per axis.

/// Every combination of the axes' points, the last axis fastest: column k holds axis k's
/// coordinate of each point.
pub fn tensor_grid(axes: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let total: usize = axes.iter().map(Vec::len).product();
    let mut cols: Vec<Vec<f64>> = axes.iter().map(|_| Vec::with_capacity(total)).collect();
    let mut stride = total;
    for (col, axis) in cols.iter_mut().zip(axes) {
        stride /= axis.len().max(1);
        col.extend((0..total).map(|i| axis[(i / stride) % axis.len()]));
    }
    cols
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_last_axis_runs_fastest() {
        let g = super::tensor_grid(&[vec![0.0, 1.0], vec![5.0, 6.0, 7.0]]);
        assert_eq!(g[0], [0.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        assert_eq!(g[1], [5.0, 6.0, 7.0, 5.0, 6.0, 7.0]);
        assert!(super::tensor_grid(&[vec![], vec![1.0]])[1].is_empty());
    }
}
