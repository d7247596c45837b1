use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use std::time::Instant;
fn main() {
    let r = 384;
    let w = 32;
    let o = 2;
    let a = Mat::<f32>::from_fn(r, w, |i, j| ((i * 7 + j) % 13) as f32 * 0.01);
    let g = Mat::<f32>::from_fn(r, o, |i, j| ((i * 5 + j) % 11) as f32 * 0.01);
    let wt = Mat::<f32>::from_fn(o, w, |i, j| ((i * 3 + j) % 7) as f32 * 0.01);
    let mut z = Mat::<f32>::zeros(r, o);
    let mut ab = Mat::<f32>::zeros(r, w);
    let mut dw = Mat::<f32>::zeros(o, w);
    let reps = 20000;
    let time = |f: &mut dyn FnMut()| {
        for _ in 0..100 {
            f();
        }
        let t = Instant::now();
        for _ in 0..reps {
            f();
        }
        t.elapsed().as_secs_f64() / reps as f64 * 1e6
    };
    for _ in 0..2 {
        let t1 = time(&mut || {
            matmul(
                z.as_mut(),
                Accum::Replace,
                a.as_ref(),
                wt.transpose(),
                1.0,
                Par::Seq,
            )
        });
        let t2 = time(&mut || {
            matmul(
                dw.as_mut(),
                Accum::Add,
                g.transpose(),
                a.as_ref(),
                1.0,
                Par::Seq,
            )
        });
        let t3 = time(&mut || {
            matmul(
                ab.as_mut(),
                Accum::Replace,
                g.as_ref(),
                wt.as_ref(),
                1.0,
                Par::Seq,
            )
        });
        let t2b = time(&mut || {
            matmul(
                dw.as_mut().transpose_mut(),
                Accum::Add,
                a.transpose(),
                g.as_ref(),
                1.0,
                Par::Seq,
            )
        });
        let g32 = Mat::<f32>::from_fn(r, w, |i, j| ((i * 5 + j) % 11) as f32 * 0.01);
        let mut dw32 = Mat::<f32>::zeros(w, w);
        let t6 = time(&mut || {
            matmul(
                dw32.as_mut(),
                Accum::Add,
                g32.transpose(),
                a.as_ref(),
                1.0,
                Par::Seq,
            )
        });
        let t7 = time(&mut || {
            matmul(
                dw32.as_mut().transpose_mut(),
                Accum::Add,
                a.transpose(),
                g32.as_ref(),
                1.0,
                Par::Seq,
            )
        });
        let t8 = time(&mut || {
            matmul(
                ab.as_mut(),
                Accum::Replace,
                g32.as_ref(),
                dw32.as_ref(),
                1.0,
                Par::Seq,
            )
        });
        println!(
            "out dW transposed {t2b:.2} us; 32x32 dW {t6:.2} us, transposed {t7:.2} us; 32 Ā {t8:.2} us"
        );
        let t9 = time(&mut || {
            for j in 0..o {
                matmul(
                    dw.as_mut().row_mut(j).transpose_mut().as_mat_mut(),
                    Accum::Add,
                    a.transpose(),
                    g.col(j).as_mat(),
                    1.0,
                    Par::Seq,
                )
            }
        });
        println!("out dW as {o} GEMVs {t9:.2} us");
        // naive loops for comparison
        let t4 = time(&mut || {
            let (zs, asl, ws) = (z.as_mut(), a.as_ref(), wt.as_ref());
            let mut zs = zs;
            for j in 0..o {
                for i in 0..r {
                    zs[(i, j)] = 0.0;
                }
                for k in 0..w {
                    let c = ws[(j, k)];
                    for i in 0..r {
                        zs[(i, j)] += asl[(i, k)] * c;
                    }
                }
            }
        });
        let t5 = time(&mut || {
            matmul(
                ab.as_mut(),
                Accum::Replace,
                a.as_ref(),
                Mat::<f32>::zeros(w, w).as_ref(),
                1.0,
                Par::Seq,
            )
        });
        println!(
            "out fwd {t1:.2} us, out dW {t2:.2} us, out Ā {t3:.2} us, naive fwd {t4:.2} us; 32x32 fwd (incl alloc) {t5:.2} us"
        );
    }
}
