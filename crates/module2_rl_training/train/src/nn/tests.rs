//! The MLP, its kernels and activations against plain f64 references, and their bit-for-bit
//! guarantees across builds and thread counts.
use super::activation::*;
use super::kernels::*;
use super::mlp::*;
use super::par::Par;
use anybipe_rng::Rng;
use proptest::prelude::*;
use serde::Deserialize;

fn act64(a: Activation, x: f64) -> f64 {
    match a {
        Activation::Elu => {
            if x > 0.0 {
                x
            } else {
                x.exp_m1()
            }
        }
        Activation::Tanh => x.tanh(),
        Activation::Relu => x.max(0.0),
    }
}

/// Naive triple-loop forward in f64; also returns the smallest |pre-activation| of the
/// hidden layers (to keep finite differences away from kinks).
fn ref_forward(net: &Mlp, p: &[f64], x: &[f64], batch: usize) -> (Vec<f64>, f64) {
    let mut cur = x.to_vec();
    let mut min_abs_z = f64::INFINITY;
    let last = net.num_layers() - 1;
    for (l, (wo, bo, i, o)) in net.layers().enumerate() {
        let mut next = vec![0.0; batch * o];
        for r in 0..batch {
            for c in 0..o {
                let mut s = p[bo + c];
                for k in 0..i {
                    s += cur[r * i + k] * p[wo + k * o + c];
                }
                next[r * o + c] = if l == last {
                    s
                } else {
                    min_abs_z = min_abs_z.min(s.abs());
                    act64(net.activation, s)
                };
            }
        }
        cur = next;
    }
    (cur, min_abs_z)
}

fn to64(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&a| a as f64).collect()
}

#[test]
fn layout_is_contiguous_and_matches_num_params() {
    let net = Mlp::new(&[5, 7, 6, 3], Activation::Elu);
    let lay = net.layout();
    assert_eq!(lay, vec![(0, 35, 5, 7), (42, 84, 7, 6), (90, 108, 6, 3)]);
    assert_eq!(net.num_params(), 111);
    assert_eq!(net.input_size(), 5);
    assert_eq!(net.output_size(), 3);
    for (l, &want) in lay.iter().enumerate() {
        assert_eq!(net.layer(l), want);
    }
    assert!(Mlp::try_new(&[3], Activation::Elu).is_err());
    assert!(Mlp::try_new(&[3, 0, 2], Activation::Elu).is_err());
    assert!(net.check_params(&[0.0; 110]).is_err());
}

#[test]
fn activation_math_is_accurate() {
    let mut worst = [0.0f64; 4];
    let mut x = -30.0f32;
    while x < 30.0 {
        let xd = x as f64;
        let rel = |a: f32, b: f64| ((a as f64 - b) / b.abs().max(1e-30)).abs();
        if x > -80.0 && x < 80.0 {
            worst[0] = worst[0].max(rel(exp(x), xd.exp()));
        }
        worst[1] = worst[1].max(rel(expm1(x), xd.exp_m1()));
        worst[2] = worst[2].max(rel(tanh(x), xd.tanh()));
        worst[3] = worst[3].max(rel(elu(x), act64(Activation::Elu, xd)));
        x += 0.000_731;
    }
    // Tiny inputs, where expm1 and tanh must not lose relative precision.
    for &x in &[
        1e-7f32, -1e-7, 3e-5, -3e-5, 1e-3, -1e-3, 0.0499, -0.0499, 0.1749, -0.1749,
    ] {
        let xd = x as f64;
        worst[1] = worst[1].max(((expm1(x) as f64 - xd.exp_m1()) / xd.exp_m1()).abs());
        worst[2] = worst[2].max(((tanh(x) as f64 - xd.tanh()) / xd.tanh()).abs());
    }
    assert!(
        worst.iter().all(|&w| w < 5e-7),
        "worst relative errors exp/expm1/tanh/elu: {worst:?}"
    );
    assert!(exp(-200.0) < 1e-37 && exp(-200.0) >= 0.0);
    assert!(exp(200.0).is_finite());
    assert_eq!(tanh(50.0), 1.0);
    assert_eq!(tanh(-50.0), -1.0);
    assert_eq!(elu(-50.0), -1.0);
    assert_eq!(relu(-2.0), 0.0);
    assert_eq!(relu(2.5), 2.5);
    for a in [Activation::Elu, Activation::Tanh, Activation::Relu] {
        assert!(a.apply(f32::NAN).is_nan(), "{a:?} must pass NaN through");
    }
}

/// Finite differences (f64, central) of loss = sum(output * r) against `backward`.
fn gradient_check(act: Activation) {
    let net = Mlp::new(&[5, 7, 6, 3], act);
    let batch = 4;
    let mut rng = Rng::new(
        match act {
            Activation::Elu => 1,
            Activation::Tanh => 2,
            Activation::Relu => 3,
        },
        0,
    );
    // Draw until all hidden pre-activations are away from 0 (ReLU's kink, ELU's second
    // derivative jump).
    let (params, input) = loop {
        let params = net.init_params(&mut || rng.unit());
        let input = rng.uniform_vec(batch * 5, -(1.5), 1.5);
        let (_, min_z) = ref_forward(&net, &to64(&params), &to64(&input), batch);
        if min_z > 2e-2 {
            break (params, input);
        }
    };
    let weights = rng.uniform_vec(batch * 3, -(1.0), 1.0);

    let mut ws = Workspace::new();
    let out = net
        .forward(&params, &input, batch, &mut ws, Par::Seq)
        .to_vec();
    let mut grad = vec![0.0f32; net.num_params()];
    net.backward(&params, &mut ws, &weights, &mut grad, Par::Seq);

    // The f32 forward agrees with the f64 reference.
    let (ref_out, _) = ref_forward(&net, &to64(&params), &to64(&input), batch);
    for (a, b) in out.iter().zip(&ref_out) {
        assert!(
            (*a as f64 - b).abs() <= 1e-5 * b.abs().max(1.0),
            "{a} vs {b}"
        );
    }

    let p64 = to64(&params);
    let x64 = to64(&input);
    let w64 = to64(&weights);
    let loss = |p: &[f64]| -> f64 {
        let (o, _) = ref_forward(&net, p, &x64, batch);
        o.iter().zip(&w64).map(|(a, b)| a * b).sum()
    };
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    for k in 0..net.num_params() {
        let mut pp = p64.clone();
        pp[k] += h;
        let lp = loss(&pp);
        pp[k] -= 2.0 * h;
        let lm = loss(&pp);
        let num = (lp - lm) / (2.0 * h);
        let ana = grad[k] as f64;
        if act == Activation::Relu && num.abs() < 1e-12 {
            // A dead unit: both must be zero.
            assert_eq!(ana, 0.0, "param {k}: dead ReLU unit got gradient {ana}");
            continue;
        }
        assert!(
            (ana - num).abs() < 1e-5 + 1e-3 * num.abs(),
            "param {k}: backward {ana}, numeric {num}"
        );
        if num.abs() > 1e-4 {
            let rel = (ana - num).abs() / num.abs();
            worst = worst.max(rel);
            checked += 1;
            assert!(
                rel < 1e-3,
                "{act:?} param {k}: backward {ana}, numeric {num}, rel {rel}"
            );
        }
    }
    // ReLU leaves some units dead for some rows (zero gradients, checked above).
    assert!(
        checked > net.num_params() / 3,
        "too few parameters checked ({checked})"
    );
    eprintln!("{act:?}: {checked} gradients checked, worst relative error {worst:.2e}");
    // Tighter than the per-parameter bound: f32 backward vs f64 finite differences.
    assert!(worst < 1e-4, "{act:?}: worst relative error {worst}");

    // backward adds: a second call doubles the gradient.
    let mut grad2 = grad.clone();
    net.backward(&params, &mut ws, &weights, &mut grad2, Par::Seq);
    for (a, b) in grad.iter().zip(&grad2) {
        assert!((2.0 * a - b).abs() <= 1e-6 * a.abs().max(1e-3), "{a} {b}");
    }
}

#[test]
fn gradient_check_elu() {
    gradient_check(Activation::Elu);
}

#[test]
fn gradient_check_tanh() {
    gradient_check(Activation::Tanh);
}

#[test]
fn gradient_check_relu() {
    gradient_check(Activation::Relu);
}

#[test]
fn gradient_check_single_layer() {
    // No hidden layer: a linear map.
    let net = Mlp::new(&[3, 2], Activation::Tanh);
    let mut rng = Rng::new(9, 0);
    let params = net.init_params(&mut || rng.unit());
    let input = rng.uniform_vec(5 * 3, -(1.0), 1.0);
    let dout = rng.uniform_vec(5 * 2, -(1.0), 1.0);
    let mut ws = Workspace::new();
    net.forward(&params, &input, 5, &mut ws, Par::Seq);
    let mut grad = vec![0.0; net.num_params()];
    net.backward(&params, &mut ws, &dout, &mut grad, Par::Seq);
    for k in 0..3 {
        for c in 0..2 {
            let want: f32 = (0..5).map(|r| input[r * 3 + k] * dout[r * 2 + c]).sum();
            assert!((grad[k * 2 + c] - want).abs() < 1e-5);
        }
    }
    for c in 0..2 {
        let want: f32 = (0..5).map(|r| dout[r * 2 + c]).sum();
        assert!((grad[6 + c] - want).abs() < 1e-5);
    }
}

fn arb_act() -> impl Strategy<Value = Activation> {
    prop_oneof![
        Just(Activation::Elu),
        Just(Activation::Tanh),
        Just(Activation::Relu)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// The gemm forward (and `infer`) equal the naive f64 triple loop; workspace reuse
    /// across shapes and batches stays correct.
    #[test]
    fn forward_matches_naive_reference(
        sizes in prop::collection::vec(1usize..40, 2..6),
        batch in 0usize..70,
        batch2 in 1usize..70,
        act in arb_act(),
        seed in any::<u64>(),
    ) {
        let net = Mlp::new(&sizes, act);
        let mut rng = Rng::new(seed, 0);
        let params = net.init_params(&mut || rng.unit());
        let mut ws = Workspace::new();
        let mut out = Vec::new();
        let mut scratch = Vec::new();
        for b in [batch, batch2] {
            let input = rng.uniform_vec(b * net.input_size(), -(2.0), 2.0);
            let got = net.forward(&params, &input, b, &mut ws, Par::Seq).to_vec();
            let (want, _) = ref_forward(&net, &to64(&params), &to64(&input), b);
            prop_assert_eq!(got.len(), want.len());
            for (a, w) in got.iter().zip(&want) {
                prop_assert!((*a as f64 - w).abs() <= 1e-5 * w.abs().max(1.0), "{} vs {}", a, w);
            }
            net.infer(&params, &input, b, &mut out, &mut scratch, Par::Seq);
            prop_assert_eq!(&out, &got);
            prop_assert_eq!(ws.output(), &got[..]);
        }
    }
}

fn big_case() -> (Mlp, Vec<f32>, Vec<f32>, Vec<f32>, usize) {
    let net = Mlp::new(&[48, 256, 128, 12], Activation::Elu);
    let batch = 700; // not a multiple of CHUNK_ROWS
    let mut rng = Rng::new(42, 0);
    let params = net.init_params(&mut || rng.unit());
    let input = rng.uniform_vec(batch * 48, -(1.0), 1.0);
    let dout = rng.uniform_vec(batch * 12, -(1.0), 1.0);
    (net, params, input, dout, batch)
}

fn run(
    net: &Mlp,
    params: &[f32],
    input: &[f32],
    dout: &[f32],
    batch: usize,
    par: Par,
) -> (Vec<f32>, Vec<f32>) {
    let mut ws = Workspace::new();
    let out = net.forward(params, input, batch, &mut ws, par).to_vec();
    let mut grad = vec![0.0; net.num_params()];
    net.backward(params, &mut ws, dout, &mut grad, par);
    (out, grad)
}

#[test]
fn seq_is_reproducible_and_threads_agree() {
    let (net, params, input, dout, batch) = big_case();
    let (o1, g1) = run(&net, &params, &input, &dout, batch, Par::Seq);
    let (o2, g2) = run(&net, &params, &input, &dout, batch, Par::Seq);
    assert!(o1.iter().zip(&o2).all(|(a, b)| a.to_bits() == b.to_bits()));
    assert!(g1.iter().zip(&g2).all(|(a, b)| a.to_bits() == b.to_bits()));

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let (o3, g3) = pool.install(|| run(&net, &params, &input, &dout, batch, Par::Threads(2)));
    let close = |a: &[f32], b: &[f32]| {
        let scale = a.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-5 * x.abs().max(scale * 1e-2))
    };
    assert!(close(&o1, &o3), "outputs differ between Seq and Threads(2)");
    assert!(
        close(&g1, &g3),
        "gradients differ between Seq and Threads(2)"
    );

    // infer with threads equals forward with threads, bit for bit.
    let mut out = Vec::new();
    let mut scratch = Vec::new();
    pool.install(|| {
        net.infer(
            &params,
            &input,
            batch,
            &mut out,
            &mut scratch,
            Par::Threads(2),
        )
    });
    assert!(out.iter().zip(&o3).all(|(a, b)| a.to_bits() == b.to_bits()));
}

#[test]
fn elementwise_passes_do_not_depend_on_threads() {
    let mut rng = Rng::new(5, 0);
    let width = 300;
    let rows = 333;
    let y: Vec<f32> = rng
        .uniform_vec(rows * width, -(2.0), 2.0)
        .into_iter()
        .map(elu)
        .collect();
    let d0 = rng.uniform_vec(rows * width, -(1.0), 1.0);
    let mut partials = vec![0.0; rows.div_ceil(CHUNK_ROWS) * width];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    let mut results = Vec::new();
    for par in [Par::Seq, Par::Threads(2), Par::Threads(3)] {
        let mut d = d0.clone();
        let mut gb = vec![0.5; width];
        pool.install(|| {
            act_grad_bias(
                &mut d,
                &y,
                width,
                Activation::Elu,
                &mut partials,
                &mut gb,
                par,
            )
        });
        let mut gb2 = vec![0.0; width];
        pool.install(|| col_sums(&d, width, &mut partials, &mut gb2, par));
        results.push((d, gb, gb2));
    }
    assert_eq!(results[0], results[1]);
    assert_eq!(results[0], results[2]);
    let (d, gb, gb2) = &results[0];
    for j in 0..width {
        let want: f64 = (0..rows)
            .map(|r| {
                let yv = y[r * width + j] as f64;
                d0[r * width + j] as f64 * if yv > 0.0 { 1.0 } else { yv + 1.0 }
            })
            .sum();
        assert!(
            (gb[j] as f64 - 0.5 - want).abs() < 1e-4,
            "{} {}",
            gb[j],
            want
        );
        assert!((gb2[j] - (gb[j] - 0.5)).abs() < 1e-4);
    }
    assert!(d.iter().all(|v| v.is_finite()));
}

/// One build of the three block kernels: its name, bias+activation, activation gradient,
/// column sums.
type KernelBuild = (
    &'static str,
    fn(&mut [f32], &[f32], Option<Activation>),
    fn(&mut [f32], &[f32], &mut [f32], usize, Activation),
    fn(&[f32], &mut [f32], usize),
);

/// The kernel builds this CPU can run: the baseline and, where supported, AVX2 and AVX-512
/// (each called directly, not through the dispatch).
fn kernel_builds() -> Vec<KernelBuild> {
    let mut out: Vec<KernelBuild> = vec![(
        "baseline",
        |y, b, a| bias_act_block_impl(y, b, a),
        |d, y, p, w, a| act_grad_block_impl(d, y, p, w, a),
        |d, p, w| col_sums_block_impl(d, p, w),
    )];
    #[cfg(target_arch = "x86_64")]
    {
        if use_avx2() {
            // SAFETY (all three): the CPU has AVX2, checked just above.
            out.push((
                "avx2",
                |y, b, a| unsafe { bias_act_block_avx2(y, b, a) },
                |d, y, p, w, a| unsafe { act_grad_block_avx2(d, y, p, w, a) },
                |d, p, w| unsafe { col_sums_block_avx2(d, p, w) },
            ));
        }
        if use_avx512() {
            // SAFETY (all three): the CPU has AVX-512F, checked just above.
            out.push((
                "avx512",
                |y, b, a| unsafe { bias_act_block_avx512(y, b, a) },
                |d, y, p, w, a| unsafe { act_grad_block_avx512(d, y, p, w, a) },
                |d, p, w| unsafe { col_sums_block_avx512(d, p, w) },
            ));
        }
    }
    out
}

#[test]
fn every_kernel_build_agrees_bit_for_bit_with_the_scalar_code() {
    let mut rng = Rng::new(6, 0);
    let width = 37;
    let rows = 150;
    let z = rng.uniform_vec(rows * width, -(6.0), 6.0);
    let b = rng.uniform_vec(width, -(1.0), 1.0);
    let d0 = rng.uniform_vec(rows * width, -(1.0), 1.0);
    let builds = kernel_builds();
    eprintln!(
        "kernel builds checked: {:?}",
        builds.iter().map(|k| k.0).collect::<Vec<_>>()
    );
    for act in [
        None,
        Some(Activation::Elu),
        Some(Activation::Tanh),
        Some(Activation::Relu),
    ] {
        // The scalar activation, element by element, is the reference.
        let want: Vec<f32> = (0..rows * width)
            .map(|k| match act {
                None => z[k] + b[k % width],
                Some(a) => a.apply(z[k] + b[k % width]),
            })
            .collect();
        let mut reference: Option<(Vec<f32>, Vec<f32>, Vec<f32>)> = None;
        for (name, bias_act_k, act_grad_k, col_sums_k) in &builds {
            let mut y = z.clone();
            bias_act_k(&mut y, &b, act);
            assert!(
                y.iter().zip(&want).all(|(p, q)| p.to_bits() == q.to_bits()),
                "{name} {act:?}"
            );
            let Some(a) = act else { continue };
            let mut d = d0.clone();
            let mut p = vec![0.0; rows.div_ceil(CHUNK_ROWS) * width];
            act_grad_k(&mut d, &y, &mut p, width, a);
            let mut sums = vec![0.0; rows.div_ceil(CHUNK_ROWS) * width];
            col_sums_k(&d, &mut sums, width);
            match &reference {
                None => reference = Some((d, p, sums)),
                Some((d1, p1, s1)) => {
                    assert_eq!(&d, d1, "{name} {act:?}");
                    assert_eq!(&p, p1, "{name} {act:?}");
                    assert_eq!(&sums, s1, "{name} {act:?}");
                }
            }
        }
    }
}

#[test]
fn init_is_within_bounds_and_varied() {
    let net = Mlp::new(&[30, 64, 16, 2], Activation::Elu);
    let mut rng = Rng::new(77, 0);
    let mut params = vec![f32::NAN; net.num_params()];
    net.init(&mut params, &mut || rng.unit());
    for (wo, bo, i, o) in net.layers() {
        let bound = 1.0 / (i as f32).sqrt();
        let layer = &params[wo..bo + o];
        assert!(
            layer.iter().all(|v| v.abs() <= bound),
            "layer with in={i} exceeds {bound}"
        );
        let (lo, hi) = layer
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        // Spread over most of the range, and not all equal.
        assert!(hi - lo > bound, "layer with in={i}: range [{lo}, {hi}]");
        let mean = layer.iter().sum::<f32>() / layer.len() as f32;
        assert!(mean.abs() < 0.2 * bound, "mean {mean}");
        // Biases are drawn too.
        assert!(params[bo..bo + o].iter().any(|&v| v != 0.0));
    }
    // The extreme draws of uniform01 map inside the bounds.
    let mut p = vec![0.0; net.num_params()];
    net.init(&mut p, &mut || 0.0);
    assert!((p[0] + 1.0 / 30f32.sqrt()).abs() < 1e-7);
}

#[test]
fn workspace_reuse_does_not_allocate_after_growth() {
    let (net, params, input, dout, batch) = big_case();
    let mut ws = Workspace::new();
    let mut grad = vec![0.0; net.num_params()];
    net.forward(&params, &input, batch, &mut ws, Par::Seq);
    net.backward(&params, &mut ws, &dout, &mut grad, Par::Seq);
    let ptrs = |ws: &Workspace| {
        let mut v = vec![
            ws.input.as_ptr() as usize,
            ws.grad_a.as_ptr() as usize,
            ws.grad_b.as_ptr() as usize,
            ws.partials.as_ptr() as usize,
        ];
        v.extend(ws.acts.iter().map(|a| a.as_ptr() as usize));
        v
    };
    let before = ptrs(&ws);
    // A smaller batch, then the same one again: the same buffers, correct results.
    let small = 100;
    let o_small = net
        .forward(&params, &input[..small * 48], small, &mut ws, Par::Seq)
        .to_vec();
    let mut g_small = vec![0.0; net.num_params()];
    net.backward(
        &params,
        &mut ws,
        &dout[..small * 12],
        &mut g_small,
        Par::Seq,
    );
    assert_eq!(ptrs(&ws), before);
    let (o_ref, g_ref) = run(
        &net,
        &params,
        &input[..small * 48],
        &dout[..small * 12],
        small,
        Par::Seq,
    );
    assert_eq!(o_small, o_ref);
    assert_eq!(g_small, g_ref);
}

#[test]
#[should_panic(expected = "workspace holds a forward")]
fn backward_rejects_a_foreign_workspace() {
    let a = Mlp::new(&[3, 4, 2], Activation::Elu);
    let b = Mlp::new(&[3, 5, 2], Activation::Elu);
    let mut ws = Workspace::new();
    a.forward(&vec![0.1; a.num_params()], &[0.0; 6], 2, &mut ws, Par::Seq);
    let mut g = vec![0.0; b.num_params()];
    b.backward(
        &vec![0.1; b.num_params()],
        &mut ws,
        &[0.0; 4],
        &mut g,
        Par::Seq,
    );
}

#[test]
fn serde_names_are_lowercase() {
    // Checked through the serde data model without a format crate: the derived variant names.
    use serde::de::IntoDeserializer;
    use serde::de::value::{Error, StrDeserializer};
    let de: StrDeserializer<'_, Error> = "tanh".into_deserializer();
    assert_eq!(Activation::deserialize(de).unwrap(), Activation::Tanh);
    let de: StrDeserializer<'_, Error> = "elu".into_deserializer();
    assert_eq!(Activation::deserialize(de).unwrap(), Activation::Elu);
    let de: StrDeserializer<'_, Error> = "Elu".into_deserializer();
    assert!(Activation::deserialize(de).is_err());
}
