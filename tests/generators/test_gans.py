"""The two GANs: shapes, the straight-through one-hot, seeded repeatability, save/load."""

import dataclasses

import numpy as np
import pytest

from helpers.env.maps import EDGES, generate_map
from helpers.generators import gans, keras_io
from helpers.tf_setup import keras, tf

pytestmark = pytest.mark.slow  # TensorFlow: every test builds, and most train, Keras models

TINY = gans.with_settings(gans.REWARD_SETTINGS, name="test", iterations=3)


def synthetic_rewards(n=40, seed=0):
    """Stand-in reward vectors: ~1 at a goal on an edge in the s' block, ~0 elsewhere."""
    rng = np.random.default_rng(seed)
    w = np.abs(rng.normal(0, 1e-3, (n, 132)))
    for i in range(n):
        goal = np.argmax(generate_map(EDGES[i % 4], i).reshape(-1) == "G")
        w[i, 68 + goal] = 1.0
    return w


def synthetic_policies(n=40, seed=0):
    return np.random.default_rng(seed).integers(0, 4, (n, 64))


def test_reward_scaling_round_trip_and_refusal():
    w = synthetic_rewards(5)
    y = gans.scale_rewards(w)
    assert y.dtype == np.float32 and 0 < y.min() and y.max() < 1
    np.testing.assert_allclose(gans.unscale_rewards(y), w, atol=1e-6)
    with pytest.raises(ValueError):
        gans.scale_rewards(np.array([0.0, 1.2]))


def test_architectures_follow_the_dissertation():
    gan = gans.build_reward_gan(TINY, seed=0)
    g_units = [layer.units for layer in gan.generator.layers if isinstance(layer, keras.layers.Dense)]
    d_units = [layer.units for layer in gan.discriminator.layers if isinstance(layer, keras.layers.Dense)]
    assert g_units == [256, 512, 1024, 132] and d_units == [512, 256, 1]
    drop = [layer.rate for layer in gan.generator.layers if isinstance(layer, keras.layers.Dropout)]
    bn = [layer.momentum for layer in gan.generator.layers if isinstance(layer, keras.layers.BatchNormalization)]
    assert drop == [0.2] * 3 and bn == [0.8] * 3
    assert gan.generator.input_shape == (None, 16) and gan.generator.output_shape == (None, 132)
    assert gan.g_optimizer.beta_1 == 0.5 and float(gan.d_optimizer.learning_rate) == pytest.approx(1e-4)
    pgan = gans.build_policy_gan(gans.with_settings(gans.POLICY_SETTINGS, iterations=3), seed=0)
    assert pgan.generator.output_shape == (None, 64, 4)
    assert [layer.units for layer in pgan.generator.layers if isinstance(layer, keras.layers.Dense)] == [
        256,
        512,
        1024,
        256,
    ]
    assert [layer.units for layer in pgan.discriminator.layers if isinstance(layer, keras.layers.Dense)] == [256, 1]


def test_straight_through_one_hot_is_exact_and_passes_gradients():
    logits = tf.Variable(np.random.default_rng(1).normal(size=(5, 64, 4)).astype("float32"))
    with tf.GradientTape() as tape:
        probs = tf.nn.softmax(logits)
        out = gans.straight_through_one_hot(probs)
        loss = tf.reduce_sum(out * tf.range(4, dtype=tf.float32))
    out = out.numpy()
    assert set(np.unique(out)) == {0.0, 1.0}
    np.testing.assert_array_equal(out.sum(-1), 1.0)
    np.testing.assert_array_equal(out.argmax(-1), probs.numpy().argmax(-1))
    assert np.abs(tape.gradient(loss, logits).numpy()).sum() > 0


def train_tiny(kind, seed):
    if kind == "reward":
        gan, data = gans.build_reward_gan(TINY, seed=seed), gans.scale_rewards(synthetic_rewards())
    else:
        gan = gans.build_policy_gan(gans.with_settings(gans.POLICY_SETTINGS, iterations=3), seed=seed)
        data = gans.policies_one_hot(synthetic_policies())
    z = gans.latent_noise(4, seed=9, latent_dim=16)
    history, snaps = gans.train_gan(gan, data, 3, seed=seed, snapshot_at=(0, 3), snapshot_z=z)
    return gan, history, snaps


@pytest.mark.parametrize("kind", ["reward", "policy"])
def test_seeded_training_is_repeatable_and_moves_the_weights(kind):
    gan_a, hist_a, snaps_a = train_tiny(kind, seed=3)
    gan_b, hist_b, snaps_b = train_tiny(kind, seed=3)
    assert list(hist_a.columns) == ["iteration", *gans.HISTORY_COLUMNS] and len(hist_a) == 3
    np.testing.assert_array_equal(hist_a.to_numpy(), hist_b.to_numpy())
    for a, b in zip(
        gan_a.generator.get_weights() + gan_a.discriminator.get_weights(),
        gan_b.generator.get_weights() + gan_b.discriminator.get_weights(),
    ):
        np.testing.assert_array_equal(a, b)
    assert sorted(snaps_a) == [0, 3]
    assert not np.array_equal(snaps_a[0], snaps_a[3])  # the generator trained
    fresh = (
        gans.build_reward_gan(TINY, seed=3)
        if kind == "reward"
        else gans.build_policy_gan(gans.with_settings(gans.POLICY_SETTINGS, iterations=3), seed=3)
    )
    moved = [
        not np.array_equal(a, b) for a, b in zip(fresh.discriminator.get_weights(), gan_a.discriminator.get_weights())
    ]
    assert all(moved)  # Keras-3 GAN trap: D must train


def test_sampling_units_and_save_load(tmp_path):
    gan, _, _ = train_tiny("reward", seed=0)
    w = gans.sample_rewards(gan.generator, 7, seed=11)
    assert w.shape == (7, 132)
    # back in reward units: the inference-mode sigmoid output y, mapped by (y - 0.05) / 0.9
    y = gan.generator(gans.latent_noise(7, 11, 16), training=False).numpy().astype(np.float64)
    np.testing.assert_allclose(w, (y - 0.05) / 0.9, rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(w, gans.sample_rewards(gan.generator, 7, seed=11))
    path = tmp_path / "reward_generator.keras"
    gans.save_generator(gan.generator, path)
    loaded = keras.saving.load_model(path)  # plain load, no custom objects
    np.testing.assert_array_equal(gans.sample_rewards(loaded, 7, seed=11), w)

    pgan, _, _ = train_tiny("policy", seed=0)
    p = gans.sample_policies(pgan.generator, 7, seed=11)
    assert p.shape == (7, 64) and np.issubdtype(p.dtype, np.integer) and p.min() >= 0 and p.max() <= 3
    ppath = tmp_path / "policy_generator.keras"
    gans.save_generator(pgan.generator, ppath)
    ploaded = keras.saving.load_model(ppath)
    out = ploaded(gans.latent_noise(7, 11, 16)).numpy()
    assert out.shape == (7, 64, 4) and set(np.unique(out)) == {0.0, 1.0}
    np.testing.assert_array_equal(gans.sample_policies(ploaded, 7, seed=11), p)


def test_saves_are_byte_identical_across_time(tmp_path):
    """Two saves of the same weights, seconds apart, give the same file (fingerprints stay valid)."""
    import time

    from helpers.artifacts import digest

    gan, _, _ = train_tiny("reward", seed=0)
    gans.save_generator(gan.generator, tmp_path / "a.keras")
    time.sleep(2.1)  # zip entry times have 2 s resolution
    gans.save_generator(gan.generator, tmp_path / "b.keras")
    assert digest(tmp_path / "a.keras") == digest(tmp_path / "b.keras")
    loaded = keras.saving.load_model(tmp_path / "b.keras")
    np.testing.assert_array_equal(gans.sample_rewards(loaded, 5, seed=1), gans.sample_rewards(gan.generator, 5, seed=1))


def test_shared_object_ids_are_renumbered_by_first_appearance():
    # Keras numbers shared objects by memory address, which differs between processes
    config = {
        "layers": [
            {"dtype": {"shared_object_id": 140604089252688}},
            {"dtype": {"shared_object_id": 139649455760592}},
            {"dtype": {"shared_object_id": 140604089252688}, "units": 3},
        ]
    }
    again = {
        "layers": [
            {"dtype": {"shared_object_id": 5}},
            {"dtype": {"shared_object_id": 9}},
            {"dtype": {"shared_object_id": 5}, "units": 3},
        ]
    }
    out = keras_io.renumber_shared_objects(config, {})
    assert out == keras_io.renumber_shared_objects(again, {})
    assert [layer["dtype"]["shared_object_id"] for layer in out["layers"]] == [1, 2, 1] and out["layers"][2][
        "units"
    ] == 3


def test_load_generator_names_the_notebook(tmp_path):
    from helpers.artifacts import ArtifactError

    with pytest.raises(ArtifactError, match="02_reward_gan"):
        gans.load_generator(tmp_path / "reward_generator.keras")


def test_noise_schedule():
    constant = gans.with_settings(TINY, instance_noise=0.05)
    assert gans.noise_std(constant, 0, 10) == gans.noise_std(constant, 9, 10) == 0.05
    decay = gans.with_settings(TINY, instance_noise=0.1, final_noise=0.0)
    assert gans.noise_std(decay, 0, 11) == pytest.approx(0.1)
    assert gans.noise_std(decay, 5, 11) == pytest.approx(0.05)
    assert gans.noise_std(decay, 10, 11) == pytest.approx(0.0)


def test_minibatch_std_column_sees_the_batch_spread():
    x = np.random.default_rng(0).normal(size=(6, 5)).astype("float32")
    out = keras.ops.convert_to_numpy(gans.minibatch_std(x))
    assert out.shape == (6, 6)
    np.testing.assert_allclose(out[:, -1], x.std(axis=0).mean(), rtol=1e-5)
    same = keras.ops.convert_to_numpy(gans.minibatch_std(np.repeat(x[:1], 6, axis=0)))
    np.testing.assert_allclose(same[:, -1], 0.0, atol=1e-7)
    d = gans.build_reward_discriminator(gans.with_settings(TINY, minibatch_std=True))
    assert d.get_layer("fc1").kernel.shape == (133, 512)


def test_working_setting_changes_only_the_instance_noise():
    diss, work = gans.REWARD_SETTINGS, gans.REWARD_WORKING
    differ = {k for k in dataclasses.asdict(diss) if getattr(diss, k) != getattr(work, k)}
    assert differ == {"name", "instance_noise"}
    gan_a, hist_a, _ = train_noisy(seed=4)
    _, hist_b, _ = train_noisy(seed=4)
    np.testing.assert_array_equal(hist_a.to_numpy(), hist_b.to_numpy())


def train_noisy(seed):
    settings = gans.with_settings(gans.REWARD_WORKING, iterations=3)
    return gans.fit_gan("reward", settings, gans.scale_rewards(synthetic_rewards()), seed)
