//! A batch through the network: checked, planned, split into one range of points per thread,
//! each range into chunks that go through [`Net::chunk_forward`] / [`Net::chunk_backward`];
//! the threads meet only to gather the outputs and sum their gradient accumulators. The
//! threads are the process's team, as for the fused pass.

use super::{Mode, Net, NetError};
use crate::compile::JetSet;
use crate::exec::Float;
use crate::exec::jets::JetPlan;
use crate::exec::team::with_team;
use crate::exec::workspace::{Sizes, ThreadState, Workspace, chunks};
use faer::MatRef;

impl<F: Float> Net<F> {
    pub(crate) fn run_forward(
        &self,
        ws: &mut Workspace<F>,
        inputs: &[&[F]],
        jets: &JetSet,
        mode: Mode,
    ) -> Result<(), NetError> {
        let n_in = self.config.n_in;
        if inputs.len() != n_in {
            return Err(NetError::InputCount {
                expected: n_in,
                got: inputs.len(),
            });
        }
        let n = inputs[0].len();
        if let Some((index, c)) = inputs.iter().enumerate().find(|(_, c)| c.len() != n) {
            return Err(NetError::InputLen {
                index,
                expected: n,
                got: c.len(),
            });
        }
        for &comp in jets.comps() {
            if let Some(input) = comp.max_index().filter(|&i| i >= n_in) {
                return Err(NetError::JetInput { comp, input, n_in });
            }
        }
        if ws.jets.as_ref() != Some(jets) {
            ws.plan = Some(JetPlan::new(jets));
            ws.jets = Some(jets.clone());
        }
        let (k, requested) = {
            let plan = ws.plan.as_ref().expect("set above");
            (plan.len(), plan.n_requested)
        };
        let chunk = ws.chunk_rows.div_ceil(k).max(1);
        let threads = ws.par.degree().max(1).min(n.div_ceil(chunk).max(1));
        let sizes = Sizes {
            n,
            comps: k,
            requested,
            n_params: self.params.len(),
            threads,
            chunk,
            store_z: self.config.activation.needs_z(),
        };
        ws.prepare(sizes, &self.config);
        let plan = ws.plan.as_ref().expect("prepared");
        for_each_thread(&mut ws.threads, |ts| {
            self.forward_thread(ts, plan, inputs, chunk, mode)
        });
        if mode == Mode::Full {
            let req = plan.n_requested;
            for o in 0..self.config.n_out {
                for kk in 0..req {
                    for ts in &ws.threads {
                        let dst = o * req * n + kk * n + ts.p0;
                        let src = (o * req + kk) * ts.np;
                        ws.out[dst..dst + ts.np].copy_from_slice(&ts.out[src..src + ts.np]);
                    }
                }
            }
        }
        ws.ready = true;
        Ok(())
    }

    fn forward_thread(
        &self,
        ts: &mut ThreadState<F>,
        plan: &JetPlan,
        inputs: &[&[F]],
        chunk: usize,
        mode: Mode,
    ) {
        let ThreadState {
            p0, np, bufs, out, ..
        } = ts;
        let (p0, np) = (*p0, *np);
        if mode == Mode::Full {
            self.normalise(inputs, p0, np, &mut bufs.xhat);
        }
        for (start, len) in chunks(np, chunk) {
            let (xhat, c) = bufs.forward_parts();
            self.chunk_forward(plan, xhat, np, start, len, c, mode);
            if mode == Mode::Full {
                let rows = plan.len() * len;
                let req = plan.n_requested;
                for j in 0..self.config.n_out {
                    let col = &bufs.o[j * rows..(j + 1) * rows];
                    for kk in 0..req {
                        let dst = &mut out[(j * req + kk) * np + start..][..len];
                        dst.copy_from_slice(&col[kk * len..(kk + 1) * len]);
                    }
                }
            }
        }
    }

    pub(crate) fn run_backward(
        &self,
        ws: &mut Workspace<F>,
        adjoint: MatRef<'_, F>,
        grad: &mut [F],
        mode: Mode,
    ) -> Result<(), NetError> {
        let shape = match (&ws.shape, ws.ready) {
            (Some(s), true)
                if s.config == self.config
                    && s.sizes.store_z == self.config.activation.needs_z() =>
            {
                s.sizes
            }
            _ => return Err(NetError::NoForward),
        };
        if grad.len() != self.params.len() {
            return Err(NetError::ParamLen {
                what: "gradient",
                expected: self.params.len(),
                got: grad.len(),
            });
        }
        let (er, ec) = (shape.requested * shape.n, self.config.n_out);
        if adjoint.nrows() != er || adjoint.ncols() != ec {
            return Err(NetError::AdjointShape {
                rows: adjoint.nrows(),
                cols: adjoint.ncols(),
                expected_rows: er,
                expected_cols: ec,
            });
        }
        let plan = ws.plan.as_ref().expect("prepared");
        for_each_thread(&mut ws.threads, |ts| {
            self.backward_thread(ts, plan, adjoint, shape.n, shape.chunk, mode)
        });
        // Sum the batch's gradient first, then add it, so `grad` gets exactly + ∂L/∂θ.
        let (first, rest) = ws.threads.split_first_mut().expect("at least one thread");
        for ts in rest {
            for (g, t) in first.grad.iter_mut().zip(&ts.grad) {
                *g += *t;
            }
        }
        for (g, t) in grad.iter_mut().zip(&first.grad) {
            *g += *t;
        }
        Ok(())
    }

    fn backward_thread(
        &self,
        ts: &mut ThreadState<F>,
        plan: &JetPlan,
        adjoint: MatRef<'_, F>,
        n: usize,
        chunk: usize,
        mode: Mode,
    ) {
        let ThreadState {
            p0, np, bufs, grad, ..
        } = ts;
        let (p0, np) = (*p0, *np);
        let k = plan.len();
        let req = plan.n_requested;
        grad.fill(<F as Float>::zero());
        for (start, len) in chunks(np, chunk) {
            let rows = k * len;
            if mode == Mode::Full {
                for j in 0..self.config.n_out {
                    let src = adjoint.col(j);
                    for kk in 0..k {
                        let dst = &mut bufs.o[j * rows + kk * len..][..len];
                        if kk >= req {
                            dst.fill(<F as Float>::zero());
                            continue;
                        }
                        let r0 = kk * n + p0 + start;
                        match src.try_as_col_major() {
                            Some(c) => dst.copy_from_slice(&c.as_slice()[r0..r0 + len]),
                            None => dst
                                .iter_mut()
                                .enumerate()
                                .for_each(|(q, v)| *v = src[r0 + q]),
                        }
                    }
                }
            }
            let (xhat, c) = bufs.adjoint_parts();
            self.chunk_backward(plan, xhat, np, start, len, c, grad, mode);
        }
    }
}

/// Runs `f` on every thread's state, each on its own thread of the process's team (the one
/// the fused pass runs on).
fn for_each_thread<F: Float>(
    threads: &mut [ThreadState<F>],
    f: impl Fn(&mut ThreadState<F>) + Sync + Send,
) {
    with_team(threads.len(), |team| team.run_each(threads, |_, ts| f(ts)));
}
