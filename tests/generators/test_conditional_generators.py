"""The conditional policy generators of notebook 06: conditioning is real, saved models
load with plain Keras, sampling follows the head."""

from dataclasses import replace

import numpy as np
import pytest

from helpers.env.maps import EDGES, generate_map
from helpers.experiments.conditional import data as cd, metrics as cm
from helpers.generators import conditional as C, conditional_training as CT
from helpers.generators.gans import save_generator
from helpers.tf_setup import keras

pytestmark = pytest.mark.slow  # every test builds, and most train, Keras models

SMALL = dict(trunk=(64, 64), latent_dim=4, batch_size=64, disc_units=(64,), learning_rate=2e-3)


@pytest.fixture(scope="module")
def data():
    maps = np.stack([generate_map(e, 100 + s) for e in EDGES for s in range(60)])
    return maps, cd.optimal_policies(maps, seed=0)


def arrays(maps, policies):
    return cd.task_planes(maps), cd.one_hot(policies), cd.decision_states(maps)


def fit_small(kind, maps, policies, iterations, head="deterministic"):
    s = C.CondSettings(name=f"test_{kind}", kind=kind, head=head, iterations=iterations, **SMALL)
    return CT.fit(s, *arrays(maps, policies), seed=0)


def test_two_maps_give_different_policies_for_the_same_latent(data):
    maps, policies = data
    for kind in ("cvae", "cgan"):
        gen = fit_small(kind, maps, policies, iterations=60).generator
        z = np.zeros((2, SMALL["latent_dim"]), dtype=np.float32)
        out = C.model_outputs(gen, cd.task_planes(maps[[0, 1]]), z).argmax(axis=-1)
        assert (out[0] != out[1]).sum() > 5, kind


def test_shuffling_maps_against_policies_lowers_the_solve_rate(data):
    maps, policies = data
    shuffled = policies[np.random.default_rng(1).permutation(len(policies))]
    rates = {}
    for label, targets in (("true", policies), ("shuffled", shuffled)):
        gen = fit_small("cvae", maps, targets, iterations=400).generator
        samples = C.sample_policies(gen, cd.task_planes(maps), 2, seed=3)
        rates[label] = cm.solve_alone(samples, maps).mean()
    assert rates["true"] > rates["shuffled"] + 0.2, rates


def test_both_heads_from_one_pass_are_the_heads_of_their_own_calls(data):
    maps, policies = data
    gen = fit_small("cvae", maps, policies, iterations=2).generator
    tasks = cd.task_planes(maps[:5])
    both = C.sample_policies(gen, tasks, 3, seed=4, head=("stochastic", "deterministic"))
    for head in ("deterministic", "stochastic"):
        assert np.array_equal(both[head], C.sample_policies(gen, tasks, 3, seed=4, head=head)), head
    assert not np.array_equal(both["deterministic"], both["stochastic"])


def test_an_xla_step_trains_the_same_weights_whatever_the_process_built_before(data):
    maps, policies = data
    s = C.CondSettings(
        name="x",
        kind="cvae",
        prior="learned",
        arch="fcn",
        conv_layers=2,
        conv_channels=4,
        iterations=3,
        xla=True,
        **SMALL,
    )
    first = CT.fit(s, *arrays(maps, policies), seed=0)
    plain = CT.fit(replace(s, xla=False), *arrays(maps, policies), seed=0)  # other graphs, other variables in between
    again = CT.fit(s, *arrays(maps, policies), seed=0)
    assert np.isfinite(first.history.to_numpy()).all()
    assert CT.build(s, 0)[1]._jit_compile and not CT.build(replace(s, xla=False), 0)[1]._jit_compile
    for a, b, c in zip(first.generator.get_weights(), again.generator.get_weights(), plain.generator.get_weights()):
        assert np.array_equal(a, b)
        np.testing.assert_allclose(a, c, atol=1e-4)  # the same step, compiled otherwise


def test_saved_generators_load_with_plain_keras(data, tmp_path):
    maps, policies = data
    for kind, head in (("cgan", "stochastic"), ("vae", "deterministic")):
        gen = fit_small(kind, maps, policies, iterations=2, head=head).generator
        path = save_generator(gen, tmp_path / f"{kind}.keras")
        loaded = keras.saving.load_model(path, compile=False)
        tasks = cd.task_planes(maps[:3])
        a = C.sample_policies(gen, tasks, 4, seed=5, head=head)
        b = C.sample_policies(loaded, tasks, 4, seed=5, head=head)
        assert np.array_equal(a, b)


def test_a_cgan_keeps_and_saves_the_discriminator_it_trained_and_no_older_model_stays(data, tmp_path):
    from helpers.experiments.conditional import protocol as cx

    maps, policies = data
    fitted = {
        ("cgan_det", 8): fit_small("cgan", maps, policies, iterations=3),
        ("cvae", 8): fit_small("cvae", maps, policies, iterations=2),
    }
    assert fitted[("cvae", 8)].discriminator is None
    folder = tmp_path / "models" / "conditional"
    folder.mkdir(parents=True)
    for stale in ("cvae_51200.keras", "same_build_cvae_51200.keras", "cgan_det_4_discriminator.keras"):
        (folder / stale).write_bytes(b"a model an earlier run trained")
    (folder / "in_use_8.csv").write_text("role,model\n")
    paths = cx.save_models(fitted, tmp_path)
    saved = sorted(p.name for p in folder.glob("*.keras"))
    assert saved == ["cgan_det_8.keras", "cgan_det_8_discriminator.keras", "cvae_8.keras"]  # the earlier ones are gone
    assert (folder / "in_use_8.csv").exists()  # only models are pruned
    assert str(paths[("cvae", 8)]).endswith("cvae_8.keras")
    d = fitted[("cgan_det", 8)].discriminator
    loaded = keras.saving.load_model(
        tmp_path / "models" / "conditional" / "cgan_det_8_discriminator.keras", compile=False
    )
    x = [np.random.default_rng(0).random((3,) + tuple(i.shape[1:])).astype(np.float32) for i in d.inputs]
    np.testing.assert_allclose(loaded(x, training=False).numpy(), d(x, training=False).numpy(), rtol=1e-6)
    fresh = CT.build(fitted[("cgan_det", 8)].settings, seed=0)[0][1]  # the same network before training
    assert not np.allclose(fresh(x, training=False).numpy(), d(x, training=False).numpy())


def test_deterministic_head_is_one_hot_and_stochastic_head_samples(data):
    maps, policies = data
    det = fit_small("cgan", maps, policies, iterations=2).generator
    out = C.model_outputs(det, cd.task_planes(maps[:4]), np.ones((4, SMALL["latent_dim"]), dtype=np.float32))
    assert set(np.unique(out)) <= {0.0, 1.0} and np.all(out.sum(axis=-1) == 1)
    probs = np.tile(np.array([0.1, 0.2, 0.3, 0.4]), (20000, 1))
    freq = np.bincount(C.draw_actions(probs, np.random.default_rng(0)), minlength=4) / 20000
    assert np.allclose(freq, [0.1, 0.2, 0.3, 0.4], atol=0.015)


CONV = dict(conv_channels=8, conv_layers=2, vin_k=3, vin_q=4)


def test_conv_trunks_read_the_planes_as_an_image_and_reload_with_plain_keras(data, tmp_path):
    from helpers.generators.trunks import image_inputs

    maps, policies = data
    task = keras.Input((C.N_TASK,))
    image = keras.Model(task, image_inputs(None, task, 0))(cd.task_planes(maps[:2])).numpy()
    flat = maps[:2].reshape(2, 8, 8)
    for c, plane in enumerate(("H", "S", "G")):
        assert np.array_equal(image[..., c], (flat == plane).astype(np.float32))
    for kind, arch in (("cvae", "vin"), ("cgan", "fcn"), ("supervised", "vin")):
        s = C.CondSettings(name=f"t_{kind}_{arch}", kind=kind, arch=arch, iterations=3, **{**SMALL, **CONV})
        gen = CT.fit(s, *arrays(maps, policies), seed=0).generator
        assert [t.name.split(":")[0] for t in gen.inputs] == (["task"] if kind == "supervised" else ["z", "task"])
        loaded = keras.saving.load_model(save_generator(gen, tmp_path / f"{kind}_{arch}.keras"), compile=False)
        tasks = cd.task_planes(maps[:3])
        assert np.array_equal(C.sample_policies(gen, tasks, 2, seed=1), C.sample_policies(loaded, tasks, 2, seed=1))


def test_value_iteration_module_shares_one_kernel_over_its_steps():
    s = C.CondSettings(name="t_vin", kind="supervised", arch="vin", **{**SMALL, **CONV})
    net = C.build_policy_net(s, latent=False)
    steps = [layer for layer in net.layers if layer.name == "vi_step"]
    assert len(steps) == 1 and steps[0].kernel.shape == (3, 3, 2, CONV["vin_q"])
    longer = C.build_policy_net(
        C.CondSettings(name="t_vin2", kind="supervised", arch="vin", **{**SMALL, **CONV, "vin_k": 9}), latent=False
    )
    assert longer.count_params() == net.count_params()  # more steps, the same weights


def test_same_build_baseline_is_the_generator_without_latent_or_adversary():
    from helpers.experiments.conditional import protocol as cx

    common = dict(SMALL, **CONV)
    settings = cx.model_settings(
        common,
        {
            "cvae": dict(learning_rate=1e-3, iterations=7),
            "cgan_det": dict(iterations=5),
            "cgan_stoch": dict(iterations=5),
        },
        trunks={"vin": dict(vin_k=2), "fcn": {}},
        conv_families={"fcn": ["cvae"]},
    )
    assert {k for k in settings if k.endswith("_fcn")} == {"cvae_fcn", "same_build_cvae_fcn"}
    assert {k for k in settings if k.endswith("_vin")} == {
        "cgan_det_vin",
        "cgan_stoch_vin",
        "cvae_vin",
        "cvae_prior_vin",
        "same_build_cgan_vin",
        "same_build_cvae_vin",
        "same_build_cvae_prior_vin",
    }
    assert settings["cvae_prior"] == replace(settings["cvae"], name="cvae_prior", prior="learned")
    assert cx.baseline_of("cvae_prior_vin") == "same_build_cvae_prior_vin" and settings["cvae_vin"].prior == "standard"
    assert settings["same_build_cvae_prior_vin"] == replace(
        settings["cvae_prior_vin"], name="same_build_cvae_prior_vin", kind="supervised", head="stochastic"
    )  # the prior kept
    for key in ("cvae", "cvae_vin", "cgan_det", "cgan_stoch_vin"):
        gen, base = settings[key], settings[cx.baseline_of(key)]
        assert base.kind == "supervised" and base.arch == gen.arch and base.trunk == gen.trunk
        assert (base.learning_rate, base.beta_1, base.iterations, base.batch_size) == (
            gen.learning_rate,
            gen.beta_1,
            gen.iterations,
            gen.batch_size,
        )
        g_net, b_net = C.build_policy_net(gen), CT.build(base, 0)[0][0]
        assert "z" not in [t.name.split(":")[0] for t in b_net.inputs]
        g_layers = {layer.name for layer in g_net.layers} - {"z", "z_task", "z_tiled", "z_planes", "image_z"}
        assert g_layers == {layer.name for layer in b_net.layers}, key
    assert cx.baseline_of("cgan_stoch") == cx.baseline_of("cgan_det") == "same_build_cgan"
    assert cx.baseline_of("vae") is None and settings["supervised"].arch == "relu_mlp"
    assert cx.source_name("same_build_cvae_vin", "deterministic") == "supervised, cVAE build [VIN] (argmax)"
    assert (
        cx.source_name("same_build_cvae_prior", "stochastic")
        == "supervised, cVAE build with the prior's trunk (sampled softmax)"
    )
    with pytest.raises(ValueError, match="relu_mlp"):
        C.CondSettings(kind="cvae", arch="relu_mlp")


@pytest.mark.parametrize("arch", ["mlp", "vin"])
def test_a_learned_priors_same_build_baseline_is_its_prior_trunk_feeding_its_policy_net(data, arch):
    from helpers.experiments.conditional import protocol as cx

    maps, policies = data
    settings = cx.model_settings(dict(SMALL, **CONV), {"cvae": dict(iterations=3)}, trunks={"vin": dict(vin_k=2)})
    gen_s, base_s = (
        settings[cx.model_key("cvae_prior", arch)],
        settings[cx.baseline_of(cx.model_key("cvae_prior", arch))],
    )
    (enc, dec, prior), _, _ = CT.build(gen_s, 0)
    (net,), _, _ = CT.build(base_s, 0)
    assert [t.name.split(":")[0] for t in net.inputs] == ["task"]
    names = lambda model: {layer.name for layer in model.layers}  # noqa: E731
    # the prior's trunk and mean, and the decoder (the last layer, nested)
    assert names(net) - {net.layers[-1].name} | names(net.layers[-1]) == (names(prior) | names(dec)) - {"prior_log_var"}
    log_var = prior.get_layer("prior_log_var").count_params()
    assert net.count_params() == prior.count_params() - log_var + dec.count_params()
    # the weights of the generator's prior and decoder in it: it gives the decoder's output at z = the prior's mean
    for layer in prior.layers + dec.layers:
        if layer.weights and layer.name != "prior_log_var":
            (net.layers[-1] if layer in dec.layers else net).get_layer(layer.name).set_weights(layer.get_weights())
    tasks = cd.task_planes(maps[:4])
    mean = prior(tasks, training=False)[0].numpy()
    np.testing.assert_allclose(
        net(tasks, training=False).numpy(), dec([mean, tasks], training=False).numpy(), atol=1e-6
    )
    sampler = C.with_prior(dec, prior)  # and the generator with z at the prior's mean
    assert np.array_equal(
        C.sample_policies(sampler, tasks, 3, seed=2, noise_scale=0.0),
        np.repeat(C.sample_policies(net, tasks, 1, seed=2), 3, axis=1),
    )
    fitted = CT.fit(base_s, *arrays(maps, policies), seed=0)  # it trains as a supervised net
    assert list(fitted.history.columns) == ["iteration", "recon_ce"] and np.isfinite(fitted.history["recon_ce"]).all()


def test_the_stated_family_pairs_each_head_with_the_same_head_of_its_baseline_and_the_curve_keeps_order():
    import pandas as pd

    from helpers.experiments.conditional import protocol as cx

    pairs = cx.same_build_pairs(["cgan_det", "cgan_stoch_vin", "cvae", "vae", "same_build_cvae"])
    assert pairs == [
        ("cgan_det", "cGAN, deterministic head", "same_build_cgan", "supervised, cGAN build (argmax)"),
        (
            "cgan_stoch_vin",
            "cGAN (trained through samples) [VIN], stochastic head",
            "same_build_cgan_vin",
            "supervised, cGAN build [VIN] (sampled softmax)",
        ),
        ("cvae", "cVAE, deterministic head", "same_build_cvae", "supervised, cVAE build (argmax)"),
        ("cvae", "cVAE, stochastic head", "same_build_cvae", "supervised, cVAE build (sampled softmax)"),
    ]
    assert cx.sampling_pairs(["cvae", "cvae_prior_vin"]) == [
        (
            "cvae_prior_vin",
            f"cVAE, learned prior [VIN], {h} head",
            "cvae_prior_vin",
            f"cVAE, learned prior [VIN], {h} head, z at the prior's mean",
        )
        for h in C.HEADS
    ]
    table = pd.DataFrame(
        {
            "source": ["a", "b", "a", "b"],
            "train tasks": [800, 800, 3200, 3200],
            **{m: [0.1, 0.2, 0.3, 0.4] for m in ("solve alone", "solve alone low", "solve alone high")},
        }
    )
    curve = cx.data_curve(table, ["b", "a"], metrics=("solve alone",))
    assert list(curve["source"]) == ["b", "b", "a", "a"] and list(curve["train tasks"]) == [800, 3200, 800, 3200]


def test_the_generators_in_use_are_each_familys_best_trunk_on_the_validation_maps():
    import pandas as pd

    from helpers.experiments.conditional import protocol as cx

    rows = [
        ("cvae", "cVAE, deterministic head", 0.90, True),
        ("cvae", "cVAE, stochastic head", 0.99, True),
        ("cvae_fcn", "cVAE [FCN], deterministic head", 0.95, True),
        ("cvae_vin", "cVAE [VIN], deterministic head", 0.97, False),  # not the targets it was trained on
        ("cgan_det", "cGAN, deterministic head", 0.80, True),
        ("cgan_det_vin", "cGAN [VIN], deterministic head", 0.85, True),
        ("same_build_cvae_fcn", "supervised, cVAE build [FCN] (argmax)", 0.99, True),
    ]
    labels = pd.DataFrame(rows, columns=["model", "source", "validation solve alone", "trained on"])
    keys = cx.in_use_keys(labels)
    assert keys == {"cvae": "cvae_fcn", "cgan": "cgan_det_vin", "supervised": "same_build_cvae_fcn"}
    prior = pd.DataFrame(
        [("cvae_prior_vin", "cVAE, learned prior [VIN], deterministic head", 0.96, True)], columns=labels.columns
    )  # the learned-prior cVAE competes for the cVAE's role
    keys = cx.in_use_keys(pd.concat([labels, prior], ignore_index=True))  # and brings its own same-build baseline
    assert keys == {"cvae": "cvae_prior_vin", "cgan": "cgan_det_vin", "supervised": "same_build_cvae_prior_vin"}


def test_the_generators_in_use_round_trip_and_a_missing_choice_is_one_line(tmp_path):
    from helpers.experiments import in_use
    from helpers.experiments.conditional import protocol as cx

    keys = {"cvae": "cvae_fcn", "cgan": "cgan_det", "supervised": "same_build_cvae_fcn"}
    cx.save_in_use(keys, 160, str(tmp_path))
    assert in_use.in_use_keys(str(tmp_path), 160) == keys
    with pytest.raises(Exception, match=r"missing artifact .*in_use_800\.csv") as err:
        in_use.load_models(str(tmp_path), 800)
    assert "\n" not in str(err.value)


def test_models_trained_in_worker_processes_are_the_in_process_models_bit_for_bit(data, tmp_path):
    from helpers.experiments.conditional import protocol as cx

    maps, policies = data
    train_set = {"maps": maps, "policy": policies}

    def small(kind, arch="mlp", **k):
        return C.CondSettings(name=f"w_{kind}_{arch}", kind=kind, arch=arch, **{"iterations": 3, **SMALL, **k})

    jobs = {
        ("cgan", 8): (small("cgan"), train_set, "random"),
        ("cvae_fcn", 8): (small("cvae", "fcn", conv_layers=2, conv_channels=4), train_set, "first"),
        ("same_build_cvae_vin", 8): (small("supervised", "vin", vin_k=2, conv_channels=4, vin_q=2), train_set, "first"),
        ("cvae_vin", 8): (small("cvae", "vin", vin_k=3, conv_channels=4, vin_q=2), train_set, "random"),
        ("supervised", 8): (small("supervised", iterations=5), train_set, "random"),
    }  # the longest: sent first
    here, there = cx.train_many(jobs, seed=3, workers=1), cx.train_many(jobs, seed=3, workers=2)
    assert list(there) == list(jobs)  # in the order of the jobs, not of sending or finishing
    reused = {key: jobs[key] for key in (("cvae_vin", 8), ("cgan", 8))}  # the same processes, after other models
    again = cx.train_many(reused, seed=3, workers=2)
    assert all(again[key].archives == there[key].archives for key in reused)
    cx.save_models(here, tmp_path / "here")
    cx.save_models(there, tmp_path / "there")
    files = sorted(p.name for p in (tmp_path / "here" / "models" / "conditional").glob("*.keras"))
    assert files == [
        "cgan_8.keras",
        "cgan_8_discriminator.keras",
        "cvae_fcn_8.keras",
        "cvae_vin_8.keras",
        "same_build_cvae_vin_8.keras",
        "supervised_8.keras",
    ]
    for name in files:  # the same archives: the same weights and names (unnamed VIN ops too), bit for bit
        assert (tmp_path / "here" / "models" / "conditional" / name).read_bytes() == (
            tmp_path / "there" / "models" / "conditional" / name
        ).read_bytes(), name
    tasks = cd.task_planes(maps[:5])
    for key in jobs:  # and the reloaded models sample the same
        assert here[key].history.equals(there[key].history) and here[key].settings == there[key].settings
        assert np.array_equal(
            C.sample_policies(here[key].generator, tasks, 3, seed=1),
            C.sample_policies(there[key].generator, tasks, 3, seed=1),
        ), key


def test_a_learned_prior_is_trained_through_kl_q_p_and_sampled_through():
    maps, policies = np.stack([generate_map(e, 300 + s) for e in EDGES for s in range(8)]), None
    policies = cd.optimal_policies(maps, seed=0)
    s = C.CondSettings(name="t_prior", kind="cvae", prior="learned", iterations=1, **SMALL)
    (enc, dec, prior), step, columns = CT.build(s, seed=4)
    tasks, real, mask = (np.asarray(a, np.float32) for a in arrays(maps, policies))
    rng = np.random.default_rng(0)
    batch = CT.step_inputs(s, rng, tasks, real, mask)
    mq, lq = (x.numpy().astype(np.float64) for x in enc([batch[1], batch[0]], training=True))
    mp, lp = (x.numpy().astype(np.float64) for x in prior(batch[0], training=True))
    kl = np.mean(0.5 * np.sum(lp - lq + (np.exp(lq) + (mq - mp) ** 2) / np.exp(lp) - 1.0, axis=1))  # KL(q || p)
    out = dict(zip(columns, step(*batch).numpy()))
    assert out["kl"] == pytest.approx(kl, rel=1e-4)  # before the update, dropout-free encoder and prior
    sampler = C.with_prior(dec, prior)
    eps = rng.standard_normal((3, s.latent_dim)).astype(np.float32)
    m, lv = (x.numpy() for x in prior(tasks[:3], training=False))
    np.testing.assert_allclose(
        sampler([eps, tasks[:3]], training=False).numpy(),  # z = mean + sd * eps of p(z | task)
        dec([m + np.exp(0.5 * lv) * eps, tasks[:3]], training=False).numpy(),
        rtol=1e-5,
        atol=1e-6,
    )
    with pytest.raises(ValueError, match="learned"):
        C.CondSettings(kind="cgan", prior="learned")


def test_the_data_curve_budget_keeps_the_passes_and_never_cuts_the_iterations():
    from helpers.experiments.conditional import protocol as cx

    s = C.CondSettings(name="m", kind="supervised", head="stochastic", batch_size=256, iterations=800)
    # 800 iterations of 256 are 16 passes over 12800 tasks: the roster keeps its budget, 51200 tasks get 16 passes too
    assert [cx.with_passes(s, n, 16).iterations for n in (800, 12800, 51200)] == [800, 800, 3200]
    assert cx.with_passes(s, 1000, 300).iterations == 1172  # ceil(300 * 1000 / 256), not its floor 1171
    assert cx.with_passes(s, 51200, 16).batch_size == 256 and s.iterations == 800  # nothing else changes


@pytest.mark.parametrize(
    "kind, arch, prior",
    [
        ("supervised", "relu_mlp", "standard"),
        ("supervised", "fcn", "standard"),
        ("cvae", "fcn", "learned"),
        ("cvae", "vin", "learned"),
    ],
)
def test_the_networks_of_a_larger_world_read_its_planes_and_give_a_policy_per_state(kind, arch, prior):
    from helpers.env.world import World
    from helpers.generators.trunks import image_inputs

    world = World(16, 28)
    maps, _ = cd.fresh_maps(4, np.empty((0, 16, 16), "<U1"), seed_base=3, world=world)
    policies = cd.optimal_policies(maps, seed=0)
    tasks = cd.task_planes(maps)
    assert tasks.shape == (16, 3 * world.n_states)
    task = keras.Input((tasks.shape[1],))
    image = keras.Model(task, image_inputs(None, task, 0, world.size))(tasks[:2]).numpy()
    assert image.shape == (2, 16, 16, 3) and np.array_equal(image[..., 0], (maps[:2] == "H").astype(np.float32))
    s = C.CondSettings(
        name=f"t16_{kind}_{arch}",
        kind=kind,
        arch=arch,
        prior=prior,
        head="stochastic",
        iterations=1,
        **{**SMALL, **CONV, "batch_size": 8},
    )
    f = CT.fit(s, *arrays(maps, policies), seed=0)  # builds for the maps' side and runs one training step
    assert np.isfinite(f.history.drop(columns="iteration").to_numpy()).all()
    assert f.generator.output.shape[1:] == (world.n_states, 4)
    samples = C.sample_policies(f.generator, tasks[:3], 2, seed=1, head="stochastic")
    assert samples.shape == (3, 2, world.n_states) and samples.max() < 4
