"""The discriminator regulariser's compiled gradient (helpers/learners/a2c/regulariser.py) against TensorFlow's
autodiff."""

import numpy as np
import pytest

from a2c_reference import kernel_run
from helpers.env.frozenlake import N_STATES
from helpers.learners.a2c import kernel, nets as layout, regulariser as rg, train as a2c

LAYOUT = layout.layout(N_STATES)  # the 8x8 world's flat weights

pytestmark = pytest.mark.slow  # TensorFlow: every test builds a Keras discriminator


def actor_in_tf(tf, weights):
    """The actor's softmax table (64, 4) from tf.Variables of its weights (Keras layout)."""
    x = tf.eye(64, dtype=tf.float64)
    h1 = tf.nn.relu(x @ weights["w1"] + weights["b1"])
    h2 = tf.nn.relu(h1 @ weights["w2"] + weights["b2"])
    return tf.nn.softmax(h2 @ weights["w3"] + weights["b3"], axis=-1)


def autodiff(discriminator, p, lam, task=None, sigmoid_inside=True):
    """(R, {actor weight: dR/dw}) by tf.GradientTape through the Keras discriminator."""
    from helpers.tf_setup import tf

    nets = a2c.unpack(p[None])
    weights = {k: tf.Variable(nets[k][0]) for k in layout.ACTOR_KEYS}
    with tf.GradientTape() as tape:
        pi = tf.cast(actor_in_tf(tf, weights), tf.float32)[None]
        out = discriminator(pi if task is None else [pi, tf.constant(task[None], tf.float32)], training=False)
        log_d = tf.math.log(out) if sigmoid_inside else tf.math.log_sigmoid(out)
        value = -lam * tf.cast(tf.reduce_sum(log_d), tf.float64)
    grads = tape.gradient(value, [weights[k] for k in layout.ACTOR_KEYS])
    return float(value.numpy()), {k: g.numpy() for k, g in zip(layout.ACTOR_KEYS, grads)}


def compiled(discriminator, p, lam, task=None):
    w, sizes, first_bias = rg.export_discriminator(discriminator, task)
    g = np.zeros_like(p)
    value = rg.regulariser_gradient(p, w, sizes, first_bias, 0.2, lam, g)
    return value, {k: v[0] for k, v in a2c.unpack(g[None]).items()}


def actor_weights(seed):
    p = a2c.pack(a2c.init_nets([seed], "float64"))[0]
    rng = np.random.default_rng(seed)
    p[LAYOUT.b1 : LAYOUT.b1 + layout.H1] = rng.uniform(0, 0.5, layout.H1)  # live first-layer units at most states
    return p


def check(value, grads, ref_value, ref_grads):
    assert value == pytest.approx(ref_value, rel=1e-4)
    scale = max(np.abs(g).max() for g in ref_grads.values())
    assert scale > 0
    for k in layout.ACTOR_KEYS:
        np.testing.assert_allclose(grads[k], ref_grads[k], atol=1e-4 * scale, err_msg=k)
    for k in layout.CRITIC_KEYS:
        assert not grads[k].any()  # the regulariser touches the actor only


def test_unconditional_discriminator_gradient_matches_autodiff():
    from helpers.generators import gans

    gans.seed_everything(3)
    d = gans.build_policy_discriminator()
    p = actor_weights(5)
    check(*compiled(d, p, 0.7), *autodiff(d, p, 0.7))


def test_conditional_discriminator_gradient_matches_autodiff():
    from helpers.generators import conditional as C
    from helpers.tf_setup import seed_everything

    settings = C.CondSettings(kind="cgan", disc_units=(64, 32))
    seed_everything(4)
    d = C.build_discriminator(settings)
    task = (np.random.default_rng(6).random(C.N_TASK) < 0.1).astype(np.float64)
    p = actor_weights(7)
    check(*compiled(d, p, 1.3, task), *autodiff(d, p, 1.3, task, sigmoid_inside=False))


def test_conditional_export_needs_the_task():
    from helpers.generators import conditional as C

    d = C.build_discriminator(C.CondSettings(kind="cgan", disc_units=(8,)))
    with pytest.raises(ValueError, match="task planes"):
        rg.export_discriminator(d)


def test_learner_adds_the_regulariser_gradient_to_the_actors_update():
    # one update of plain SGD: the weights with the regulariser differ from those without it by
    # exactly -lr * (its gradient at the weights before the update)
    from dataclasses import replace

    from helpers.env.frozenlake import tables_from_maps
    from helpers.env.maps import generate_map
    from helpers.experiments.a2c.protocol import SETTINGS
    from helpers.generators import gans

    gans.seed_everything(3)
    disc = rg.export_discriminator(gans.build_policy_discriminator())
    tables = tables_from_maps(generate_map("bottom", 11, n_holes=0)[None])
    t = tables
    task = kernel.Task(t.next_state[0], t.reward[0], t.terminal[0], t.goal[0], t.start[0])
    p0 = actor_weights(5)

    def one_update(lam):
        s = replace(
            SETTINGS["plain_sgd"],
            n_episodes=1,
            warm_start=0,
            dtype="float64",
            disc_lambda=lam,
            disc_every=1,
            max_train_steps=40,
        )
        p = p0.copy()
        out, _ = kernel_run(p, task, s, np.full(64, -1), discriminator=disc)
        assert out[3] == 40  # 40 steps: the replay fills at the last one, so exactly one update
        return p

    g = np.zeros_like(p0)
    rg.regulariser_gradient(p0, *disc, rg.DISC_LEAK, 0.5, g)
    assert np.abs(g).max() > 0
    np.testing.assert_allclose(one_update(0.5) - one_update(0.0), -0.1 * g, atol=1e-12)


@pytest.mark.parametrize("every", [1, 3])
def test_the_regulariser_gradient_is_recomputed_every_disc_every_updates_and_applied_at_each(every):
    # A task without reward, terminal states or a goal, and a critic of zeros: the A2C gradient is
    # exactly zero, so the actor moves by the regulariser alone. Update t must then apply the gradient
    # computed at the weights of update every * (t // every), at every update in between too.
    from dataclasses import replace

    from helpers.env.frozenlake import tables_from_maps
    from helpers.env.maps import generate_map
    from helpers.experiments.a2c.protocol import SETTINGS
    from helpers.generators import gans

    gans.seed_everything(3)
    disc = rg.export_discriminator(gans.build_policy_discriminator())
    t = tables_from_maps(generate_map("bottom", 11, n_holes=0)[None])
    reward, terminal, goal = np.zeros_like(t.reward[0]), np.zeros_like(t.terminal[0]), np.zeros_like(t.goal[0])
    p0 = actor_weights(5)
    p0[LAYOUT.v1 :] = 0.0  # the critic: V = 0 everywhere
    s = replace(
        SETTINGS["plain_sgd"],
        n_episodes=1,
        warm_start=0,
        dtype="float64",
        disc_lambda=0.5,
        disc_every=every,
        max_train_steps=47,
    )
    task = kernel.Task(t.next_state[0], reward, terminal, goal, t.start[0])
    p = p0.copy()
    out, _ = kernel_run(p, task, s, np.full(64, -1), discriminator=disc)
    assert out[3] == 47  # replay full at step 40: updates at steps 40 ... 47, eight of them
    expected, g = p0.copy(), np.zeros_like(p0)
    for update in range(8):
        if update % every == 0:
            g[:] = 0.0
            rg.regulariser_gradient(expected, *disc, rg.DISC_LEAK, 0.5, g)
        expected -= s.lr * g
    assert not p[LAYOUT.v1 :].any()
    assert np.abs(expected - p0).max() > 1e-6
    np.testing.assert_allclose(p, expected, rtol=0, atol=1e-12)


def test_the_wrong_map_control_gives_the_conditional_discriminator_another_maps_planes(monkeypatch):
    # notebook 07's wrong-map control: map i's learner must see D(pi | planes of map (i + 1) mod n), not
    # D(pi | its own map's planes); checked on the logit the compiled D computes from the bias row each
    # learner is handed, against the Keras D given the donor's planes and given the map's own planes
    from types import SimpleNamespace

    from helpers.env.maps import generate_map
    from helpers.experiments import in_use as gu, regulariser as dr
    from helpers.experiments.a2c.protocol import SETTINGS
    from helpers.experiments.conditional.data import task_planes
    from helpers.generators import conditional as C, gans
    from helpers.learners.a2c import train as a2c_train
    from helpers.tf_setup import seed_everything

    seed_everything(4)
    cond = C.build_discriminator(C.CondSettings(kind="cgan", disc_units=(32,)))
    gans.seed_everything(3)
    uncond = gans.build_policy_discriminator()
    maps = np.stack([generate_map(edge, seed) for edge, seed in (("bottom", 11), ("right", 12), ("bottom", 13))])
    donors = dr.donor_maps(maps)
    assert donors.tolist() == [1, 2, 0]
    inputs = dr.discriminator_inputs(uncond, cond, maps, donors)
    assert set(inputs) == {"unconditional D", "conditional D", gu.WRONG_MAP}
    seen = {}

    def fake_train(tables, seeds, settings, discriminator, workers):  # records what each learner is handed
        seen["bias"] = discriminator[2]
        n = len(seeds)
        return SimpleNamespace(episodes=np.zeros(n, int), solved=np.zeros(n, bool), diverged=np.zeros(n, bool))

    monkeypatch.setattr(a2c_train, "train_a2c", fake_train)
    dr.regularised_runs(
        maps, np.arange(6).reshape(3, 2), SETTINGS["plain_sgd"], inputs[gu.WRONG_MAP], 0.01, "s", gu.WRONG_MAP
    )
    w, sizes, _ = inputs[gu.WRONG_MAP]
    pi = np.random.default_rng(0).dirichlet(np.ones(4), 64).astype(np.float32)
    planes = task_planes(maps)
    keras_logit = lambda m: float(np.asarray(cond([pi[None], planes[m][None]], training=False)).reshape(-1)[0])  # noqa: E731
    for run, m in enumerate(np.repeat(np.arange(3), 2)):  # the learner of run `run` trains on map m
        logit = rg.d_logit_and_input_gradient(
            w, sizes, seen["bias"][run], pi.reshape(-1).astype(np.float64), rg.DISC_LEAK, np.empty(rg.N_POLICY)
        )
        assert logit == pytest.approx(keras_logit(donors[m]), abs=1e-4)
        assert abs(logit - keras_logit(m)) > 1e-3  # not its own map's planes
    own = inputs["conditional D"][2]
    np.testing.assert_allclose(inputs[gu.WRONG_MAP][2], own[donors])
