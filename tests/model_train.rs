//! Short training runs on synthetic data: both stages run, losses stay finite, the
//! classifier learns, runs are reproducible, and a NaN stops training.

mod model_common;

use burn::module::Module;
use burn::prelude::*;
use model_common::{CLASSES, DIM, synthetic_set, tiny_model, tiny_train};
use motion_studio::device::{inference_device, training_device};
use motion_studio::model::ModelError;
use motion_studio::model::{ModelConfig, TrainConfig};
use motion_studio::rng::seeded_rng;
use motion_studio::train::{Batch, Trainer};

#[test]
fn a_short_run_trains_both_stages_and_the_classifier_beats_chance() {
    let data = synthetic_set(6);
    let device = training_device();
    // A brisker schedule than the paper's so a few dozen steps show learning: the
    // cycle term carries C's supervised signal, weighted up from 0.01.
    let config = tiny_train().with_stage2_lr(2e-3).with_cycle_weight(1.0);
    let mut trainer = Trainer::new(tiny_model(), config, &device).unwrap();
    let mut rng = seeded_rng(1);
    for _ in 0..10 {
        let losses = trainer.stage1_iteration(&data, &mut rng).unwrap();
        for name in ["critic", "gp", "wasserstein", "decoder"] {
            assert!(losses.get(name).unwrap().is_finite(), "{name}");
        }
    }
    let decoder_before = trainer.nets.generator.decoder.fc1.weight.val().into_data();
    let mut first_cycle = None;
    let mut last = None;
    for _ in 0..60 {
        let losses = trainer.stage2_iteration(&data, &mut rng).unwrap();
        first_cycle.get_or_insert(losses.get("cycle").unwrap());
        last = Some(losses);
    }
    let last = last.unwrap();
    for (name, value) in &last.values {
        assert!(value.is_finite(), "{name} = {value}");
    }
    assert_eq!(trainer.step, 70);
    assert!(
        last.get("cycle").unwrap() < first_cycle.unwrap(),
        "C's cross-entropy fell"
    );
    // Stage 2 leaves the pretrained decoder alone.
    assert_eq!(
        trainer.nets.generator.decoder.fc1.weight.val().into_data(),
        decoder_before
    );

    // Accuracy of the trained classifier on fresh windows of the data.
    let inference = inference_device();
    let classifier = trainer.nets.classifier.valid();
    let batch = data.sample_windows(90, 16, &mut seeded_rng(99), &inference);
    let predicted = classifier.forward(batch.poses).argmax(1).into_data();
    let hits = predicted
        .iter::<i64>()
        .zip(&batch.labels)
        .filter(|(p, l)| *p as usize == **l)
        .count();
    let accuracy = hits as f32 / 90.0;
    assert!(
        accuracy > 0.6,
        "accuracy {accuracy} vs chance {:.2}",
        1.0 / CLASSES as f32
    );
}

#[test]
fn the_true_label_pairing_and_plain_latent_variants_train_too() {
    let data = synthetic_set(3);
    let device = training_device();
    let config = tiny_train().with_pair_real_with_classifier_label(false);
    let mut trainer = Trainer::new(tiny_model().with_residual(false), config, &device).unwrap();
    let mut rng = seeded_rng(2);
    trainer.stage1_iteration(&data, &mut rng).unwrap();
    let losses = trainer.stage2_iteration(&data, &mut rng).unwrap();
    assert_eq!(
        losses.get("c_adv"),
        Some(0.0),
        "no adversarial C term with true labels"
    );
    assert!(losses.values.iter().all(|(_, v)| v.is_finite()));
}

#[test]
fn the_pose_space_baseline_trains_without_a_decoder_and_a_finetuned_decoder_moves() {
    let data = synthetic_set(3);
    let device = training_device();
    // The pose-space RNN GAN: poses straight from the LSTM, no stage 1.
    let model = tiny_model().with_pose_space(true);
    let mut trainer = Trainer::new(model, tiny_train(), &device).unwrap();
    let mut rng = seeded_rng(6);
    let losses = trainer.stage2_iteration(&data, &mut rng).unwrap();
    assert_eq!(
        losses.get("latent_box"),
        Some(0.0),
        "no latent to keep in a box"
    );
    assert!(
        losses.values.iter().all(|(_, v)| v.is_finite()),
        "{losses:?}"
    );

    // finetune_decoder: stage 2 goes on training the pretrained decoder.
    let config = tiny_train().with_finetune_decoder(true);
    let mut trainer = Trainer::new(tiny_model(), config, &device).unwrap();
    let mut rng = seeded_rng(7);
    trainer.stage1_iteration(&data, &mut rng).unwrap();
    let before = flat(&trainer.nets.generator.decoder);
    trainer.stage2_iteration(&data, &mut rng).unwrap();
    let after = flat(&trainer.nets.generator.decoder);
    assert!(
        before.iter().zip(&after).any(|(a, b)| a != b),
        "the decoder stayed frozen"
    );
}

fn flat<M: Module>(module: &M) -> Vec<Vec<f32>> {
    struct Collect(Vec<Vec<f32>>);
    impl burn::module::ModuleVisitor for Collect {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            self.0
                .push(param.val().into_data().try_into_vec::<f32>().unwrap());
        }
    }
    let mut c = Collect(vec![]);
    module.visit(&mut c);
    c.0
}

#[test]
fn stage2_updates_every_parameter_of_lstm_head_classifier_and_discriminator() {
    // The same run twice, once with a zero stage-2 learning rate: every parameter the
    // stage trains must end up different. (Reading parameters before the step would
    // initialise burn's lazy parameters and hide the bug this guards against.)
    let data = synthetic_set(2);
    let run = |lr: f64| {
        let config = tiny_train().with_stage2_lr(lr);
        let mut trainer = Trainer::new(tiny_model(), config, &training_device()).unwrap();
        let mut rng = seeded_rng(4);
        trainer.stage1_iteration(&data, &mut rng).unwrap();
        trainer.stage2_iteration(&data, &mut rng).unwrap();
        let n = &trainer.nets;
        [
            ("lstm", flat(&n.generator.lstm)),
            ("head", flat(&n.generator.head)),
            ("classifier", flat(&n.classifier)),
            ("discriminator", flat(&n.discriminator)),
            ("decoder", flat(&n.generator.decoder)),
        ]
    };
    let (trained, still) = (run(1e-3), run(0.0));
    for ((name, a), (_, b)) in trained.iter().zip(&still) {
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            if *name == "decoder" {
                assert_eq!(x, y, "stage 2 changed decoder parameter {i}");
            } else {
                assert_ne!(x, y, "{name} parameter {i} did not train");
            }
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_run() {
    let data = synthetic_set(3);
    let run = || {
        let device = training_device();
        let mut trainer = Trainer::new(tiny_model(), tiny_train(), &device).unwrap();
        let mut rng = seeded_rng(5);
        let mut all = vec![trainer.stage1_iteration(&data, &mut rng).unwrap()];
        all.push(trainer.stage2_iteration(&data, &mut rng).unwrap());
        all.push(trainer.stage2_iteration(&data, &mut rng).unwrap());
        all
    };
    assert_eq!(run(), run());
}

/// Long rollouts (G runs 40 frames, C and D see 16 of them cut anywhere) train
/// reproducibly, with and without mixture clips, and train on something else than
/// the windows-only run of the same seed.
#[test]
fn a_rollout_run_is_reproducible_and_trains_on_cut_windows() {
    let data = synthetic_set(3);
    let run = |rollout: usize, mix_clips: usize| {
        let config = tiny_train().with_rollout(rollout).with_mix_clips(mix_clips);
        let mut trainer = Trainer::new(tiny_model(), config, &training_device()).unwrap();
        let mut rng = seeded_rng(9);
        trainer.stage1_iteration(&data, &mut rng).unwrap();
        let mut all = vec![trainer.stage2_iteration(&data, &mut rng).unwrap()];
        all.push(trainer.stage2_iteration(&data, &mut rng).unwrap());
        all
    };
    let rolled = run(40, 0);
    assert_eq!(rolled, run(40, 0));
    assert_ne!(rolled, run(0, 0), "the rollout changed nothing");
    // A rollout no longer than the window is the windows-only run.
    assert_eq!(run(16, 0), run(0, 0));
    let mixed = run(40, 2);
    assert!(mixed[1].get("mix_cycle").is_some());
}

#[test]
fn a_nan_loss_is_an_error_not_a_silent_continue() {
    let device = training_device();
    let mut trainer = Trainer::new(tiny_model(), tiny_train(), &device).unwrap();
    let poses = Tensor::<3>::full([4, 8, DIM], f32::NAN, &device);
    let batch = Batch {
        poses,
        labels: vec![0, 1, 2, 0],
    };
    match trainer.stage2_step(&batch, &mut seeded_rng(0)) {
        Err(ModelError::NonFinite { stage, .. }) => assert_eq!(stage, "stage2"),
        other => panic!("expected a NonFinite error, got {other:?}"),
    }
}

#[test]
fn configs_round_trip_through_toml_and_json() {
    let model = ModelConfig::new(11, 57).with_residual(false);
    let train = TrainConfig::new().with_pair_real_with_classifier_label(false);
    let model_toml = toml::to_string(&model).unwrap();
    let train_toml = toml::to_string(&train).unwrap();
    assert_eq!(toml::from_str::<ModelConfig>(&model_toml).unwrap(), model);
    assert_eq!(toml::from_str::<TrainConfig>(&train_toml).unwrap(), train);
    let json = serde_json::to_string(&model).unwrap();
    assert_eq!(serde_json::from_str::<ModelConfig>(&json).unwrap(), model);
    // The defaults are the documented ones.
    assert_eq!((model.latent, model.noise, model.v_clip), (12, 64, 1.0));
    assert_eq!(
        (train.beta1, train.beta2, train.critic_steps, train.g_steps),
        (0.5, 0.9, 5, 2)
    );
}

#[test]
fn the_classifier_label_is_one_hot_and_passes_the_softmax_gradient() {
    use motion_studio::train::stage2::straight_through_label;
    let device = training_device();
    let logits = Tensor::<2>::from_data(
        TensorData::new(vec![2.0f32, 0.0, -1.0, 0.1, 0.3, 0.2], [2, 3]),
        &device,
    )
    .require_grad();
    let gumbel = Tensor::<2>::zeros([2, 3], &device);
    let label = straight_through_label(logits.clone(), gumbel);
    let values = label.clone().into_data().try_into_vec::<f32>().unwrap();
    assert_eq!(
        values,
        vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        "exactly one-hot"
    );
    // d(label . w)/d logits is the softmax Jacobian times w: non-zero.
    let w = Tensor::<2>::from_data(
        TensorData::new(vec![1.0f32, 2.0, 3.0, 1.0, 2.0, 3.0], [2, 3]),
        &device,
    );
    let grads = (label * w).sum().backward();
    let g = logits
        .grad(&grads)
        .unwrap()
        .into_data()
        .try_into_vec::<f32>()
        .unwrap();
    assert!(g.iter().any(|v| v.abs() > 1e-3), "{g:?}");
    assert!(
        g.chunks(3).all(|row| row.iter().sum::<f32>().abs() < 1e-5),
        "softmax rows"
    );
}

#[test]
fn mixture_clips_are_logged_only_when_on() {
    let data = synthetic_set(3);
    let device = training_device();
    let config = tiny_train().with_mix_clips(8);
    let mut trainer = Trainer::new(tiny_model(), config, &device).unwrap();
    let mut rng = seeded_rng(3);
    trainer.stage1_iteration(&data, &mut rng).unwrap();
    let losses = trainer.stage2_iteration(&data, &mut rng).unwrap();
    let mix_cycle = losses.get("mix_cycle").expect("logged with mix_clips > 0");
    // A cross-entropy against two-class mixtures is at least their entropy, > 0.
    assert!(mix_cycle.is_finite() && mix_cycle > 0.0, "{mix_cycle}");

    let mut trainer = Trainer::new(tiny_model(), tiny_train(), &device).unwrap();
    let losses = trainer.stage2_iteration(&data, &mut seeded_rng(3)).unwrap();
    assert_eq!(losses.get("mix_cycle"), None);
}

#[test]
fn the_mixture_term_moves_the_generator_and_leaves_the_classifier_alone() {
    // Two runs from the same start and the same draws, the mixture term weighted 0
    // and 100: C must come out bit for bit the same (it is held constant for the
    // mixtures), G must not. One G step per iteration: with two, the second step's
    // C update reads clips of the already moved G.
    let data = synthetic_set(3);
    let device = training_device();
    let after_one_step = |weight: f64| {
        let config = (tiny_train().with_g_steps(1))
            .with_mix_clips(8)
            .with_mix_weight(weight);
        let mut trainer = Trainer::new(tiny_model(), config, &device).unwrap();
        let mut rng = seeded_rng(5);
        trainer.stage1_iteration(&data, &mut rng).unwrap();
        trainer.stage2_iteration(&data, &mut rng).unwrap();
        (
            flat(&trainer.nets.classifier),
            flat(&trainer.nets.generator.lstm),
        )
    };
    let (c_off, g_off) = after_one_step(0.0);
    let (c_on, g_on) = after_one_step(100.0);
    assert!(c_off == c_on, "the mixture term reached C");
    assert!(g_off != g_on, "the mixture term did not reach G");
}

/// The acceleration term does what it is for: from the same start and the same
/// draws, a run that weighs it heavily ends with clips that accelerate less. On the
/// pose-space path, whose untrained LSTM turns fresh noise at every frame into
/// jitter (the latent path starts out all but still).
#[test]
fn the_acceleration_term_quiets_the_clips() {
    let data = synthetic_set(3);
    let final_accel = |weight: f64| {
        let config = tiny_train()
            .with_stage2_lr(2e-3)
            .with_pose_accel_weight(weight);
        let model = tiny_model().with_pose_space(true);
        let mut trainer = Trainer::new(model, config, &training_device()).unwrap();
        let mut rng = seeded_rng(4);
        let mut last = None;
        for _ in 0..15 {
            last = Some(trainer.stage2_iteration(&data, &mut rng).unwrap());
        }
        last.unwrap()
            .get("pose_accel")
            .expect("pose_accel is logged")
    };
    let (off, on) = (final_accel(0.0), final_accel(10.0));
    assert!(off.is_finite() && off > 0.0, "{off}");
    assert!(
        on < 0.5 * off,
        "acceleration {on} with the term vs {off} without"
    );
}
