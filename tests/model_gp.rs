//! The stage-1 critic's closed-form input gradient and its gradient penalty, checked
//! against finite differences (and the input gradient against first-order autodiff).

use burn::module::Param;
use burn::prelude::*;
use motion_studio::device::{inference_device, training_device};
use motion_studio::model::Critic;
use motion_studio::model::critic::CriticConfig;
use motion_studio::model::one_hot;
use motion_studio::rng::{seeded_rng, uniform};

const D: usize = 5;
const K: usize = 3;
const N: usize = 3;
const H: usize = 8;

fn values<const R: usize>(t: Tensor<R>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap()
}

fn tensor2(v: Vec<f32>, shape: [usize; 2], device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(v, shape), device)
}

/// A critic and inputs whose hidden pre-activations all sit at least `margin` from
/// the ReLU kink, so that central differences of step `eps` never cross it.
fn setup(device: &Device, margin: f32) -> (Critic, Vec<f32>, Vec<f32>, Vec<f32>) {
    for seed in 0..200u64 {
        device.seed(seed);
        let critic = CriticConfig::new(D, K, H).init(device);
        let mut rng = seeded_rng(seed);
        let real = uniform(&mut rng, N * D, -1.0, 1.0);
        let fake = uniform(&mut rng, N * D, -1.0, 1.0);
        let eps = uniform(&mut rng, N, 0.0, 1.0);
        let y = one_hot(&[0, 2, 1], K, device);
        let mut ok = true;
        for x in [&real, &fake] {
            let pre = critic.fc1.forward(Tensor::cat(
                vec![tensor2(x.clone(), [N, D], device), y.clone()],
                1,
            ));
            ok &= values(pre).iter().all(|a| a.abs() > margin);
        }
        let x_hat: Vec<f32> = (0..N * D)
            .map(|i| eps[i / D] * real[i] + (1.0 - eps[i / D]) * fake[i])
            .collect();
        let pre = critic
            .fc1
            .forward(Tensor::cat(vec![tensor2(x_hat, [N, D], device), y], 1));
        ok &= values(pre).iter().all(|a| a.abs() > margin);
        if ok {
            return (critic, real, fake, eps);
        }
    }
    panic!("no seed kept the pre-activations away from the kink");
}

#[test]
fn closed_form_input_gradient_matches_finite_differences_and_autodiff() {
    let device = inference_device();
    let (critic, x, _, _) = setup(&device, 0.02);
    let y = one_hot(&[0, 2, 1], K, &device);
    let closed = values(critic.input_gradient(tensor2(x.clone(), [N, D], &device), y.clone()));
    let h = 1e-3;
    for i in 0..N * D {
        let mut plus = x.clone();
        let mut minus = x.clone();
        plus[i] += h;
        minus[i] -= h;
        let fp = values(critic.forward(tensor2(plus, [N, D], &device), y.clone()));
        let fm = values(critic.forward(tensor2(minus, [N, D], &device), y.clone()));
        let row = i / D;
        let fd = (fp[row] - fm[row]) / (2.0 * h);
        assert!(
            (fd - closed[i]).abs() < 2e-3,
            "d f / d x[{i}]: fd {fd}, closed form {}",
            closed[i]
        );
    }

    // First-order autodiff of the score itself gives the same input gradient.
    let ad = training_device();
    let critic_ad = critic.to_device(&ad);
    let x_ad = tensor2(x.clone(), [N, D], &ad).require_grad();
    let y_ad = one_hot(&[0, 2, 1], K, &ad);
    let grads = critic_ad
        .forward(x_ad.clone(), y_ad.clone())
        .sum()
        .backward();
    let auto = values(x_ad.grad(&grads).expect("input gradient"));
    for (a, c) in auto.iter().zip(&closed) {
        assert!((a - c).abs() < 1e-5, "autodiff {a}, closed form {c}");
    }
}

#[test]
fn gradient_penalty_weight_gradients_match_finite_differences() {
    let ad = training_device();
    let (critic, real, fake, eps) = setup(&ad, 0.01);
    let y = one_hot(&[0, 2, 1], K, &ad);
    let lambda = 10.0;
    let penalty = |c: &Critic| {
        c.gradient_penalty(
            tensor2(real.clone(), [N, D], &ad),
            tensor2(fake.clone(), [N, D], &ad),
            y.clone(),
            tensor2(eps.clone(), [N, 1], &ad),
            lambda,
        )
    };
    let gp = penalty(&critic);
    assert!(
        values(gp.clone())[0] > 1e-3,
        "a zero penalty would make the test vacuous"
    );
    let grads = gp.backward();
    let g_w1 = values(
        critic
            .fc1
            .weight
            .val()
            .grad(&grads)
            .expect("fc1 weight grad"),
    );
    // b1 reaches the penalty only through the ReLU mask, whose derivative is zero: no
    // gradient, and the finite differences below must agree that it is zero.
    let g_b1 = critic
        .fc1
        .bias
        .as_ref()
        .unwrap()
        .val()
        .grad(&grads)
        .map(values)
        .unwrap_or(vec![0.0; H]);
    let g_w2 = values(
        critic
            .fc2
            .weight
            .val()
            .grad(&grads)
            .expect("fc2 weight grad"),
    );
    assert!(g_w1.iter().any(|g| g.abs() > 1e-3));

    let h = 1e-3;
    let check = |name: &str, analytic: &[f32], perturb: &dyn Fn(&Critic, usize, f32) -> Critic| {
        for (i, &exact) in analytic.iter().enumerate() {
            let fp = values(penalty(&perturb(&critic, i, h)))[0];
            let fm = values(penalty(&perturb(&critic, i, -h)))[0];
            let fd = (fp - fm) / (2.0 * h);
            let tol = 2e-2 * exact.abs().max(0.1);
            assert!(
                (fd - exact).abs() < tol,
                "{name}[{i}]: fd {fd}, autodiff {exact}"
            );
        }
    };
    let shift = |t: Tensor<2>, i: usize, by: f32| {
        let [r, c] = t.dims();
        let mut v = values(t.clone());
        v[i] += by;
        Param::from_tensor(tensor2(v, [r, c], &t.device()))
    };
    check("fc1.weight", &g_w1, &|c, i, by| {
        let mut c = c.clone();
        c.fc1.weight = shift(c.fc1.weight.val(), i, by);
        c
    });
    check("fc2.weight", &g_w2, &|c, i, by| {
        let mut c = c.clone();
        c.fc2.weight = shift(c.fc2.weight.val(), i, by);
        c
    });
    check("fc1.bias", &g_b1, &|c, i, by| {
        let mut c = c.clone();
        let b = c.fc1.bias.as_ref().unwrap().val();
        let mut v = values(b.clone());
        v[i] += by;
        c.fc1.bias = Some(Param::from_tensor(Tensor::from_data(
            TensorData::new(v, [H]),
            &b.device(),
        )));
        c
    });
}
