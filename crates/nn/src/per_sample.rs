//! Per-sample gradients of an MLP's last linear layer, in closed form, for a whole batch.
//!
//! For an output layer `z = W h + b` and a per-sample loss `ℓ_b` with `δ_b = ∂ℓ_b/∂z_b`,
//! the per-sample gradient is `∂ℓ_b/∂W = δ_b h_bᵀ` and `∂ℓ_b/∂b = δ_b`. These are the
//! gradient embeddings that CREST and CRAIG select coresets on.

/// Writes, for each of the `batch` samples, the flattened `[∂ℓ/∂W (out×hidden, row-major), ∂ℓ/∂b (out)]`
/// into `out` (`batch × out·(hidden+1)`, row-major).
///
/// `hidden` is the last layer's input `[batch × hidden]` and `delta` is ∂ℓ_b/∂z_b
/// `[batch × out]` (the gradient at the pre-activation output).
pub fn last_layer_grads(hidden: &[f32], delta: &[f32], batch: usize, out: &mut [f32]) {
    assert!(batch > 0 && hidden.len().is_multiple_of(batch) && delta.len().is_multiple_of(batch), "inconsistent batch");
    let h = hidden.len() / batch;
    let o = delta.len() / batch;
    let width = o * (h + 1);
    assert_eq!(out.len(), batch * width, "out has the wrong size");
    for b in 0..batch {
        let hb = &hidden[b * h..(b + 1) * h];
        let db = &delta[b * o..(b + 1) * o];
        let row = &mut out[b * width..(b + 1) * width];
        for (j, &d) in db.iter().enumerate() {
            row[j * h..(j + 1) * h].iter_mut().zip(hb).for_each(|(r, &x)| *r = d * x);
        }
        row[o * h..].copy_from_slice(db);
    }
}
