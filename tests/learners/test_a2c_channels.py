"""The warm-start channels of the compiled learner (helpers/learners/a2c/channels.py and the channels' modules):
each gradient against a plain numpy / tf.GradientTape computation of the same loss on the same
weights and batch, the kernel's bookkeeping of mu and of the prior's schedule, and the learner
with every channel off bit-identical to the code before the channels."""

import hashlib
from dataclasses import replace

import numpy as np
import pytest

from a2c_reference import kernel_run
from helpers.env.frozenlake import N_STATES, tables_from_maps
from helpers.env.maps import generate_map
from helpers.experiments.a2c.protocol import SETTINGS
from helpers.learners.a2c import kernel, nets, offpolicy, prior
from helpers.learners.a2c.train import A2CSettings, init_nets, pack, train_a2c, unpack

LAYOUT = nets.layout(N_STATES)  # the 8x8 world's flat weights

F64 = replace(SETTINGS["plain_sgd"], dtype="float64", flush_subnormals=False)


def task_of(tables, zero=False):
    """The first task of ``tables`` for the kernel; ``zero``: without reward, terminal states or goal."""
    t = tables
    if zero:
        return kernel.Task(
            t.next_state[0],
            np.zeros_like(t.reward[0]),
            np.zeros_like(t.terminal[0]),
            np.zeros_like(t.goal[0]),
            t.start[0],
        )
    return kernel.Task(t.next_state[0], t.reward[0], t.terminal[0], t.goal[0], t.start[0])


def weights(seed):
    """Fresh float64 weights with live first-layer units at most states and a non-zero critic."""
    p = pack(init_nets([seed], "float64"))[0]
    rng = np.random.default_rng(seed)
    p[LAYOUT.b1 : LAYOUT.b1 + nets.H1] = rng.uniform(0, 0.5, nets.H1)
    p[LAYOUT.c1 : LAYOUT.c1 + nets.HC] = rng.uniform(0, 0.5, nets.HC)
    return p


def numpy_nets(p):
    """(pi (64, 4), V (64,)) of the flat weights p, in numpy."""
    w = {k: v[0] for k, v in unpack(p[None]).items()}
    h2 = np.maximum(np.maximum(w["w1"] + w["b1"], 0) @ w["w2"] + w["b2"], 0)
    logits = h2 @ w["w3"] + w["b3"]
    pi = np.exp(logits - logits.max(1, keepdims=True))
    return pi / pi.sum(1, keepdims=True), np.maximum(w["v1"] + w["c1"], 0) @ w["v2"][:, 0] + w["c2"][0]


def autodiff(p, loss_of):
    """{weight: d loss / d weight} by tf.GradientTape; loss_of(logits (64, 4), V (64,)) -> scalar."""
    from helpers.tf_setup import tf

    w = {k: tf.Variable(v[0]) for k, v in unpack(p[None]).items()}
    with tf.GradientTape() as tape:
        x = tf.eye(64, dtype=tf.float64)
        h2 = tf.nn.relu(tf.nn.relu(x @ w["w1"] + w["b1"]) @ w["w2"] + w["b2"])
        values = (tf.nn.relu(x @ w["v1"] + w["c1"]) @ w["v2"])[:, 0] + w["c2"][0]
        loss = loss_of(h2 @ w["w3"] + w["b3"], values)
    grads = tape.gradient(loss, list(w.values()))
    return float(loss.numpy()), {k: np.zeros_like(w[k].numpy()) if g is None else g.numpy() for k, g in zip(w, grads)}


def assert_same_gradient(g, ref):
    ours = {k: v[0] for k, v in unpack(g[None]).items()}
    scale = max(np.abs(v).max() for v in ref.values())
    assert scale > 0
    for k in ours:
        np.testing.assert_allclose(ours[k], ref[k], rtol=0, atol=1e-9 * scale, err_msg=k)


# ----------------------------------------------------------------------------- prior and distillation
@pytest.mark.slow  # TensorFlow's autodiff is the reference
def test_prior_gradient_is_beta_times_the_mean_kl_to_the_warm_policy():
    from helpers.tf_setup import tf

    p, warm, beta = weights(3), np.random.default_rng(1).integers(0, 4, 64), 0.7
    target = tf.constant(np.eye(4)[warm])  # pi_warm: one-hot, so KL(pi_warm || pi) = -sum pi_warm log pi
    value, ref = autodiff(
        p,
        lambda logits, v: (
            beta
            * tf.reduce_mean(
                tf.reduce_sum(target * (tf.math.log(tf.maximum(target, 1e-300)) - tf.nn.log_softmax(logits)), axis=1)
            )
        ),
    )
    g = np.zeros_like(p)
    assert prior.prior_gradient(p, warm, beta, g) == pytest.approx(value, rel=1e-12)
    assert_same_gradient(g, ref)
    assert not g[LAYOUT.v1 :].any()  # the actor only


@pytest.mark.slow  # TensorFlow's autodiff is the reference
def test_distillation_is_gradient_descent_on_the_cross_entropy_and_reports_its_fit():
    from helpers.tf_setup import tf

    p, warm, lr, steps = weights(4), np.random.default_rng(2).integers(0, 4, 64), 0.3, 4
    expected = p.copy()
    for _ in range(steps):  # the same steps, each gradient by autodiff
        _, ref = autodiff(
            expected,
            lambda logits, v: tf.reduce_mean(
                tf.nn.sparse_softmax_cross_entropy_with_logits(labels=warm, logits=logits)
            ),
        )
        expected -= lr * pack({k: g[None] for k, g in ref.items()})[0]
    fit = prior.distil(p, warm, steps, lr)
    np.testing.assert_allclose(p, expected, rtol=0, atol=1e-12)
    assert fit == np.mean(numpy_nets(p)[0].argmax(1) == warm)


def test_distillation_in_train_a2c_fits_the_warm_policy_costs_no_episode_and_skips_standard_runs():
    maps = np.stack([generate_map(e, 40 + i) for i, e in enumerate(["bottom", "right", "top"])])
    warm = np.random.default_rng(3).integers(0, 4, (3, 64))
    warm[2] = -1
    s = replace(SETTINGS["dissertation"], n_episodes=1, warm_start=0, distil_steps=300)
    res = train_a2c(tables_from_maps(maps), [1, 2, 3], s, warm)
    assert (res.distil_fit[:2] == 1.0).all() and np.isnan(res.distil_fit[2])
    assert (res.distil_seconds[:2] > 0).all() and res.distil_seconds[2] == 0
    assert (res.stopped_at == 1).all()


# ----------------------------------------------------------------------------- V-trace
def replay_memory(seed, n=40, n_off=28):
    """A replay memory as the kernel keeps it: a ring of n slots whose chronological order starts
    after ``newest``; consecutive steps of one episode chain (s' of t = s of t + 1); the first
    ``n_off`` steps are off-policy (mu > 0, some far below pi so that rho is truncated)."""
    rng = np.random.default_rng(seed)
    newest = int(rng.integers(n))
    order = [(newest + 1 + k) % n for k in range(n)]
    s, a, r, s2 = (np.zeros(n, np.int64) for _ in range(4))
    cont, link, mu = np.ones(n), np.zeros(n, np.bool_), np.zeros(n)
    state = int(rng.integers(6))
    for k, t in enumerate(order):
        s[t], a[t], s2[t] = state, rng.integers(4), rng.integers(6)
        r[t] = rng.random() < 0.3
        link[t] = rng.random() < 0.8
        cont[t] = 1.0 if link[t] or rng.random() < 0.5 else 0.0  # an episode ends at a terminal or a truncation
        mu[t] = rng.choice([0.02, 0.125, 0.625, 0.9]) if k < n_off else 0.0
        state = s2[t] if link[t] else int(rng.integers(6))
    return (s, a, r.astype(float), s2, cont, link, mu), newest, order


def vtrace_state(settings, memory):
    """The V-trace channel's state for one run with the replay memory's mu and link flags."""
    vt = offpolicy.start(offpolicy.settings_record(settings, settings.dtype), len(memory[0]))
    vt.link[:], vt.mu[:] = memory[5], memory[6]
    return vt


def vtrace_reference(p, memory, newest, order, gamma, rho_bar, c_bar):
    """(targets, advantages) per slot, by Espeholt et al.'s sum (eq. 1) walked forward from each step."""
    s, a, r, s2, cont, link, mu = memory
    pi, V = numpy_nets(p)
    position = {t: k for k, t in enumerate(order)}
    ratio = np.where(mu > 0, pi[s, a] / np.where(mu > 0, mu, 1.0), 1.0)

    def chained(t):  # the next slot if step t's trace goes on there
        k = position[t]
        nxt = order[k + 1] if k + 1 < len(order) else None
        return nxt if nxt is not None and link[t] and mu[nxt] > 0 else None

    target = r + gamma * cont * V[s2]  # on-policy slots: the 1-step TD target
    for t0 in np.nonzero(mu > 0)[0]:
        total, coef, t = 0.0, 1.0, t0
        while t is not None:
            total += coef * min(rho_bar, ratio[t]) * (r[t] + gamma * cont[t] * V[s2[t]] - V[s[t]])
            coef *= gamma * min(c_bar, ratio[t])
            t = chained(t)
        target[t0] = V[s[t0]] + total
    adv = target - V[s]
    for t in np.nonzero(mu > 0)[0]:
        v_next = target[chained(t)] if chained(t) is not None else V[s2[t]]
        adv[t] = min(rho_bar, ratio[t]) * (r[t] + gamma * cont[t] * v_next - V[s[t]])
    return target, adv


@pytest.mark.slow  # TensorFlow's autodiff is the reference
@pytest.mark.parametrize("seed", [0, 1])
def test_vtrace_gradient_matches_espeholts_targets_under_autodiff(seed):
    from helpers.tf_setup import tf

    p = weights(5 + seed)
    memory, newest, order = replay_memory(seed)
    s, a = memory[0], memory[1]
    settings = replace(F64, offpolicy=True, rho_bar=1.0, c_bar=0.7)
    batch = np.sort(np.random.default_rng(seed).choice(40, 30, replace=False))
    target, adv = vtrace_reference(p, memory, newest, order, 0.975, 1.0, 0.7)
    ratio = numpy_nets(p)[0][s, a] / np.where(memory[6] > 0, memory[6], 1)
    assert (ratio[memory[6] > 0] > 1).any() and (ratio[memory[6] > 0] < 0.7).any()  # both truncations bite
    b = batch

    def loss(logits, values):
        v_b = tf.gather(values, s[b])
        critic = tf.reduce_mean(tf.square(v_b - target[b]))
        log_pi = tf.gather_nd(tf.nn.log_softmax(logits), np.stack([s[b], a[b]], 1))
        return critic - tf.reduce_mean(adv[b] * log_pi)

    _, ref = autodiff(p, loss)
    g, vt = np.zeros_like(p), vtrace_state(settings, memory)
    offpolicy.vtrace_gradient(p, *memory[:5], newest, batch, settings.hyper(), vt, g, nets.workspace(p, 30))
    np.testing.assert_allclose(vt.target, target, rtol=0, atol=1e-12)
    assert_same_gradient(g, ref)


def test_vtrace_on_on_policy_transitions_is_plain_a2c():
    p = weights(8)
    memory, newest, _ = replay_memory(2, n_off=0)
    s, a, r, s2, cont, link, mu = memory
    hp, batch, vt = F64.hyper(), np.arange(5, 35), vtrace_state(replace(F64, offpolicy=True), memory)
    g, g_a2c = np.zeros_like(p), np.zeros_like(p)
    offpolicy.vtrace_gradient(p, s, a, r, s2, cont, newest, batch, hp, vt, g, nets.workspace(p, 30))
    nets.a2c_gradient(p, s, a, r, s2, cont, batch, hp, g_a2c, nets.workspace(p, 30))
    np.testing.assert_allclose(g, g_a2c, rtol=1e-12, atol=1e-15)


def test_the_kernel_stores_the_behaviour_probability_it_acted_with():
    # One episode of 40 steps with plain SGD: the replay fills at the last step, so exactly one
    # update, at the weights p0. Re-acting those 40 steps here gives the memory the kernel must
    # have held (mu = eps/4 + (1 - eps)[a = warm(s)] with eps = 0.5); the update is then -lr * g.
    t = tables_from_maps(generate_map("bottom", 11, n_holes=0)[None])
    p0, warm, key = weights(9), np.zeros(64, np.int64), nets.learner_keys([1])[0]
    st = replace(F64, offpolicy=True, n_episodes=1, warm_start=1, max_train_steps=40)
    p = p0.copy()
    out, ch = kernel_run(p, task_of(t), st, warm)
    assert out[3] == 40
    s, a, r, s2, cont, link, mu = (
        np.zeros(40, np.int64),
        np.zeros(40, np.int64),
        np.zeros(40),
        np.zeros(40, np.int64),
        np.ones(40),
        np.ones(40, np.bool_),
        np.zeros(40),
    )
    h1, h2, logits, state = np.empty(nets.H1), np.empty(nets.H2), np.empty(4), t.start[0]
    u = nets.uniforms(np.array([key] * 40), np.arange(40, dtype=np.uint64), st.n_draws)
    for i in range(40):
        act, _ = nets.choose_action(
            p0, state, u[i, 0], u[i, 1], u[i, 2], 0.5, 0, False, h1, h2, logits, np.empty((2, 4))
        )
        s[i], a[i], s2[i], r[i] = state, act, t.next_state[0][state, act], t.reward[0][state, act]
        mu[i] = 0.125 + (0.5 if act == 0 else 0.0)
        state = s2[i]
    link[39] = False  # the episode's last step (a truncation)
    assert 0 < (a == 0).sum() < 40
    np.testing.assert_array_equal(ch.offpolicy.mu, mu)
    np.testing.assert_array_equal(ch.offpolicy.link, link)
    batch = np.empty(30, np.int64)
    kernel.replay_batch(u[39, 3:], np.empty(40, np.int64), batch)
    g = np.zeros_like(p0)
    vt = vtrace_state(st, (s, a, r, s2, cont, link, mu))
    offpolicy.vtrace_gradient(p0, s, a, r, s2, cont, 39, batch, st.hyper(), vt, g, nets.workspace(p0, 30))
    np.testing.assert_allclose(p, p0 - st.lr * g, rtol=0, atol=1e-13)


def test_a_truncated_episodes_last_step_is_not_linked_into_the_next_episode():
    # A warm policy that pushes into the top wall forever (no holes, no exploration): every episode
    # is truncated after 7 steps, and the next one starts again at S. V-trace's chain must stop at
    # each truncation: the link flag of an episode's last allowed step is False, every other True.
    t = tables_from_maps(generate_map("bottom", 11, n_holes=0)[None])
    up = np.full(64, 3, np.int64)
    st = replace(F64, offpolicy=True, n_episodes=8, warm_start=8, eps_start=0.0, max_train_steps=7)
    out, ch = kernel_run(weights(13), task_of(t), st, up)
    assert out[0] == 8 and out[3] == 56 and out[4] == 0  # every episode played to its step limit
    steps = np.arange(56 - 40, 56)  # the steps the replay memory holds, by slot (step % 40)
    expected = np.empty(40, np.bool_)
    expected[steps % 40] = steps % 7 != 6
    np.testing.assert_array_equal(ch.offpolicy.link, expected)
    assert (ch.offpolicy.mu == 1.0).all()  # acted by the warm policy alone: mu = 1


# ----------------------------------------------------------------------------- the prior's schedule
@pytest.mark.parametrize("episodes, every", [(3, 1), (0, 1), (3, 4)])
def test_the_prior_follows_its_schedule_through_the_kernel(episodes, every):
    # A task without reward, terminals or goal and a critic of zeros: the A2C gradient is zero, so
    # the actor moves by the prior alone. Episodes of 25 steps, replay full at step 40: 11 updates in
    # episode 1, 25 in each later one, with beta * max(1 - episode / episodes, 0) (constant for 0).
    t = tables_from_maps(generate_map("bottom", 11, n_holes=0)[None])
    p0, warm = weights(10), np.random.default_rng(4).integers(0, 4, 64)
    p0[LAYOUT.v1 :] = 0.0
    st = replace(
        F64, n_episodes=4, warm_start=0, prior_beta=0.8, prior_episodes=episodes, prior_every=every, max_train_steps=25
    )
    p = p0.copy()
    kernel_run(p, task_of(t, zero=True), st, warm)
    expected, g, n = p0.copy(), np.zeros_like(p0), 0
    for episode, updates in ((1, 11), (2, 25), (3, 25)):
        beta = 0.8 * (max(1 - episode / episodes, 0) if episodes else 1)
        for _ in range(updates if beta > 0 else 0):
            if n % every == 0:
                prior.prior_gradient(expected, warm, beta, g)
            n += 1
            expected -= st.lr * g
    assert not p[LAYOUT.v1 :].any() and np.abs(p - p0).max() > 1e-3
    np.testing.assert_allclose(p, expected, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- all channels off
DIGEST_BEFORE_CHANNELS = "9ade44625b8fcf2f7f3cec76d60c7a102703164e0155ddbbb2c98abcde38d918"


def test_with_every_channel_off_the_learner_is_bit_identical_to_the_code_before_them():
    # 16 short runs (half warm-started by behaviour, as the dissertation does) under two settings;
    # the digest of their outcomes, critic values, diagnostics and greedy policies was computed by
    # the same lines on main's code before the channels existed (commit b4a8f06).
    maps = np.stack([generate_map(e, 30 + i) for i, e in enumerate(["bottom", "right", "top", "left"] * 2)])
    warm = np.random.default_rng(2).integers(0, 4, (8, 64))
    warm[::2] = -1
    h = hashlib.sha256()
    for name in ("dissertation", "plain_sgd_sampled"):
        r = train_a2c(
            tables_from_maps(maps), np.arange(8) + 100, replace(SETTINGS[name], n_episodes=120, warm_start=40), warm
        )
        for x in (r.episodes, r.env_steps, r.solved, r.diverged, r.values, r.diagnostics, r.policy):
            h.update(np.ascontiguousarray(x).tobytes())
    assert h.hexdigest() == DIGEST_BEFORE_CHANNELS


@pytest.mark.parametrize(
    "change, words",
    [
        (dict(offpolicy=True, warm_start=0), "needs warm_start > 0"),
        (dict(prior_beta=-1.0), "prior_beta must be 0"),
        (dict(rho_bar=0.0), "rho_bar must be positive"),
        (dict(distil_steps=-1), "distil_steps must be 0"),
        (dict(prior_every=0), "prior_every must be at least 1"),
        (dict(resample_patience=-2), "resample_patience must be 0"),
    ],
)
def test_bad_channel_settings_are_refused_by_name(change, words):
    with pytest.raises(ValueError, match=words):
        A2CSettings(**change)


def test_behaviour_probability_is_the_epsilon_greedy_mix_over_the_warm_action():
    assert offpolicy.behaviour_probability(2, 2, 0.4) == pytest.approx(0.1 + 0.6)
    assert offpolicy.behaviour_probability(1, 2, 0.4) == pytest.approx(0.1)


# ----------------------------------------------------------------------------- uptake: the recorded KL
def test_warm_kl_is_the_mean_cross_entropy_to_the_warm_actions():
    p, warm = weights(12), np.random.default_rng(5).integers(0, 4, 64)
    pi, _ = numpy_nets(p)
    assert prior.warm_kl(p, warm) == pytest.approx(-np.log(pi[np.arange(64), warm]).mean(), rel=1e-12)
    # the prior's loss at beta 1 is the same quantity
    assert prior.warm_kl(p, warm) == pytest.approx(prior.prior_gradient(p, warm, 1.0, np.zeros_like(p)), rel=1e-12)
    shifted = (warm + 1) % 4  # a planted bug (the KL toward other actions) would not match
    assert prior.warm_kl(p, shifted) != pytest.approx(-np.log(pi[np.arange(64), warm]).mean(), rel=1e-6)


def test_recording_the_kl_changes_no_run_and_records_before_every_kth_episode():
    maps = np.stack([generate_map(e, 40 + i) for i, e in enumerate(["bottom", "right", "top", "left"])])
    warm = np.random.default_rng(3).integers(0, 4, (4, 64))
    warm[3] = -1  # a standard run: nothing recorded
    st = replace(SETTINGS["dissertation"], n_episodes=30, warm_start=0, prior_beta=0.5)
    off, on = (train_a2c(tables_from_maps(maps), np.arange(4) + 7, replace(st, kl_every=k), warm) for k in (0, 7))
    for name in ("episodes", "stopped_at", "solved", "env_steps", "diverged", "policy", "diagnostics"):
        np.testing.assert_array_equal(getattr(off, name), getattr(on, name), err_msg=name)
    assert off.kl.shape == (4, 0) and on.kl.shape == (4, 5)  # before episodes 0, 7, 14, 21, 28
    assert np.isnan(on.kl[3]).all()
    for i in range(3):  # recorded while the run was going, NaN once it stopped
        went = np.arange(5) * 7 < on.stopped_at[i]
        assert np.isfinite(on.kl[i, went]).all() and np.isnan(on.kl[i, ~went]).all()
    p0 = pack(init_nets([7], st.dtype))[0]  # before episode 0: the fresh actor's KL
    assert on.kl[0, 0] == pytest.approx(prior.warm_kl(p0, warm[0]), rel=1e-6)


def test_weights_are_chosen_by_the_lowest_restricted_mean_ties_to_the_smaller_weight():
    import pandas as pd

    from helpers.experiments.a2c.channels import chosen_weights

    rows = []
    for beta, episodes in ((0.1, [10, 10]), (0.3, [4, 6]), (1.0, [5, 5]), (3.0, [20, 20])):  # 0.3 and 1.0 tie at 5
        rows += [
            dict(
                setting="s",
                channel="prior",
                beta=beta,
                decay_episodes=0,
                **{"lambda": 0.0},
                patience=0,
                map=m,
                episodes=e,
                solved=True,
                diverged=False,
            )
            for m, e in enumerate(episodes)
        ]
    chosen, table = chosen_weights(pd.DataFrame(rows), cap=30)
    assert chosen.beta.tolist() == [0.3] and table.chosen.sum() == 1
    assert table.loc[table.beta == 0.3, "restricted mean episodes"].item() == pytest.approx(5)


def test_resampling_is_swept_at_the_plain_priors_beta_over_the_patiences_only():
    from helpers.experiments.a2c.channels import resample_grid, sweep_grid

    grid = resample_grid(0.3, [10, 30])
    assert grid.channel.tolist() == ["prior_resample"] * 2 and grid.patience.tolist() == [10, 30]
    assert [c["prior_beta"] for c in grid.changes] == [0.3, 0.3] and (grid.beta == 0.3).all()
    assert [c["resample_patience"] for c in grid.changes] == [10, 30]
    assert "prior_resample" not in set(sweep_grid([0.1, 1.0], [100], [0.01]).channel)  # not crossed with the betas


# ----------------------------------------------------------------------------- resampling the warm policy
def test_goal_distances_are_the_shortest_path_lengths_of_the_conditional_targets():
    from helpers.experiments.conditional.data import UNREACHABLE, goal_distances

    maps = np.stack([generate_map(e, 60 + i) for i, e in enumerate(["bottom", "right", "top", "left"] * 3)])
    tables, expected = tables_from_maps(maps), goal_distances(maps)
    for i in range(len(maps)):
        got = prior.goal_distances(tables.next_state[i], tables.terminal[i], tables.goal[i])
        np.testing.assert_array_equal(np.where(expected[i] == UNREACHABLE, N_STATES, expected[i]), got)


def test_the_greedy_walk_reports_the_closest_it_came_to_the_goal():
    t = tables_from_maps(np.stack([generate_map(e, 70 + i) for i, e in enumerate(["bottom", "left"] * 4)]))
    for i in range(len(t.start)):
        p = weights(20 + i)
        dist = prior.goal_distances(t.next_state[i], t.terminal[i], t.goal[i])
        policy, s, seen, closest = kernel.greedy_policy(p), t.start[i], set(), None
        closest = dist[s]
        for _ in range(40):  # the walk of greedy_reaches_goal, written out
            seen.add(s)
            s = t.next_state[i][s, policy[s]]
            closest = min(closest, dist[s])
            if t.terminal[i][s] or s in seen:
                break
        assert prior.greedy_closest(p, t.start[i], t.next_state[i], t.terminal[i], dist, 40) == closest
        # distance 0 along the walk is the solve check the kernel uses when it resamples
        assert (closest == 0) == kernel.greedy_reaches_goal(
            p, t.start[i], t.next_state[i], t.terminal[i], t.goal[i], 40
        )


@pytest.mark.parametrize("patience, decay, every", [(2, 0, 1), (3, 4, 1), (2, 3, 4)])
def test_without_progress_the_prior_moves_to_the_next_sample_and_its_decay_restarts(patience, decay, every):
    # A task without reward, terminals or goal and a critic of zeros: the actor moves by the prior
    # alone, and no greedy walk ever comes closer to G than the first one (every distance is 64).
    # So the warm policy moves after episodes patience, 2 patience + 1, ... (0-based): a pool of 3
    # distinct policies, cycled. Episodes of 25 steps, the replay full at step 40: no update in
    # episode 0, 11 in episode 1 and 25 in each later one.
    t = tables_from_maps(generate_map("bottom", 11, n_holes=0)[None])
    pool, p0 = np.random.default_rng(6).integers(0, 4, (3, 64)), weights(11)
    p0[LAYOUT.v1 :] = 0.0
    n_episodes = 3 * patience + 4
    st = replace(
        F64,
        n_episodes=n_episodes,
        warm_start=0,
        prior_beta=0.8,
        prior_episodes=decay,
        prior_every=every,
        max_train_steps=25,
        resample_patience=patience,
    )
    p = p0.copy()
    out, ch = kernel_run(p, task_of(t, zero=True), st, pool[0], pool=pool)
    expected, g, n, row, moved_at, stale = p0.copy(), np.zeros_like(p0), 0, 0, 0, -1
    for episode in range(n_episodes):
        beta = 0.8 * (max(1 - (episode - moved_at) / decay, 0) if decay else 1)
        for _ in range((0, 11, 25)[min(episode, 2)] if beta > 0 else 0):
            if n % every == 0:
                prior.prior_gradient(expected, pool[row % 3], beta, g)
            n += 1
            expected -= st.lr * g
        stale += 1  # the first walk after a move sets the best; each later one is no closer
        if stale == patience:
            row, moved_at, stale, n = row + 1, episode + 1, -1, 0
    assert ch.prior.moves[0] == row == 3  # moved three times
    np.testing.assert_array_equal(out[6], pool[row % 3])  # the warm policy in use at the end
    np.testing.assert_allclose(p, expected, rtol=0, atol=1e-12)


def test_the_pool_is_used_only_with_a_patience_and_its_first_row_alone_is_the_plain_run():
    maps = np.stack([generate_map(e, 80 + i) for i, e in enumerate(["bottom", "right", "top", "left"])])
    pool = np.random.default_rng(8).integers(0, 4, (4, 3, 64))
    st = replace(SETTINGS["plain_sgd_sampled"], n_episodes=60, warm_start=0, prior_beta=0.3)
    plain = train_a2c(tables_from_maps(maps), np.arange(4) + 3, st, pool[:, 0])
    pooled = train_a2c(tables_from_maps(maps), np.arange(4) + 3, st, pool)  # patience 0: never moves
    moving = train_a2c(tables_from_maps(maps), np.arange(4) + 3, replace(st, resample_patience=2), pool)
    for name in ("episodes", "env_steps", "policy", "values", "kl_end"):
        np.testing.assert_array_equal(getattr(plain, name), getattr(pooled, name), err_msg=name)
    assert not pooled.moves.any() and moving.moves.sum() > 0
    # kl_end: the KL of the final weights toward the pool row in use when the run stopped (the chunk's
    # kernel updates the weights it is given in place, so they can be read afterwards)
    from helpers.learners.a2c.train import _discriminator_inputs, _train_chunk

    st2 = replace(st, resample_patience=2)
    params = pack(init_nets(np.arange(4) + 3, st.dtype))
    out = _train_chunk(
        (
            tables_from_maps(maps),
            params,
            nets.learner_keys(np.arange(4) + 3),
            pool,
            st2,
            _discriminator_inputs(None, st2, 4),
        )
    )
    moves, kl_end = out[10], out[11]
    np.testing.assert_array_equal(moves, moving.moves)
    for i in range(4):
        assert kl_end[i] == pytest.approx(prior.warm_kl(params[i], pool[i, moves[i] % 3]), rel=1e-12)
    with pytest.raises(ValueError, match=r"warm_policies has shape \(4, 64, 3\)"):
        train_a2c(tables_from_maps(maps), np.arange(4), st, pool.transpose(0, 2, 1))


# ----------------------------------------------------------------------------- notebook 09's analysis
def protocol_runs(arms, setting="s"):
    """A runs table: {arm: (channel, source, solved (maps, reps), warm_policy_solves (maps, reps) or None)};
    a solved run took 5 episodes, an unsolved one the cap (30)."""
    import pandas as pd

    rows = []
    for arm, (channel, source, solved, alone) in arms.items():
        solved = np.asarray(solved, bool)
        alone = np.zeros_like(solved) if alone is None else np.asarray(alone, bool)
        rows += [
            dict(
                setting=setting,
                map=m,
                arm=arm,
                channel=channel,
                source=source,
                rep=r,
                run_seed=10 * m + r,
                episodes=5 if solved[m, r] else 30,
                stopped_at=5 if solved[m, r] else 30,
                solved=solved[m, r],
                diverged=False,
                warm_policy_solves=alone[m, r],
                kl_end=float(m),
            )
            for m in range(solved.shape[0])
            for r in range(solved.shape[1])
        ]
    return pd.DataFrame(rows)


def test_channel_tests_take_the_arm_minus_standard_and_keep_declared_endpoints_in_their_family():
    from helpers.experiments.a2c.channels import channel_tests

    standard = [[0, 0], [1, 0], [0, 0], [0, 1], [0, 0]]
    runs = protocol_runs(
        {
            "standard": ("-", "-", standard, None),
            "prior: cvae": ("prior", "cvae", np.ones((5, 2)), None),
            "prior: random": ("prior", "random", standard, None),
        }
    )
    t = channel_tests(
        runs, 30, ["solved", "rmst"], {("s", "prior: cvae", "solved"), ("s", "prior: random", "solved")}, 200, 0
    ).set_index(["arm", "outcome"])
    r = t.loc[("prior: cvae", "solved rate")]
    assert (r.baseline, r["arm mean"], r["baseline mean"], r.maps, r["runs per map"]) == ("standard", 1.0, 0.2, 5, 2)
    assert r.estimate == pytest.approx(0.8) and r.low > 0 and r.verdict == "undetected"
    assert r.p == pytest.approx(2 / 32) and r["p floor"] == pytest.approx(2 / 32)
    assert r["Holm p"] == pytest.approx(2 * 2 / 32)  # Holm over the two primary tests (the other: p 1)
    assert t.loc[("prior: cvae", "restricted mean episodes-to-solve"), "estimate"] == pytest.approx(-20)  # 5 - 25
    same = t.loc[("prior: random", "solved rate")]  # declared: primary whatever its data
    assert (same.family, same.endpoint, same.verdict) == ("primary", "primary", "identical")
    undeclared = t.loc[("prior: random", "restricted mean episodes-to-solve")]  # no evidence: in no family
    assert (undeclared.family, undeclared.endpoint) == ("", "secondary") and np.isnan(undeclared["Holm p"])
    assert t.loc[("prior: cvae", "restricted mean episodes-to-solve"), "family"] == "secondary"


def test_the_decayed_prior_runs_with_its_own_chosen_weight_not_the_plain_priors():
    import pandas as pd

    from helpers.experiments.a2c.channels import channel_changes, chosen_channel_weights

    chosen = pd.DataFrame(
        [
            dict(setting="s", channel="prior", beta=1.0, decay_episodes=0, patience=0),
            dict(setting="s", channel="prior_decay", beta=3.0, decay_episodes=300, patience=0),
            dict(setting="s", channel="prior_resample", beta=0.3, decay_episodes=0, patience=10),
            dict(setting="t", channel="prior", beta=9.0, decay_episodes=0, patience=0),
            dict(setting="t", channel="prior_decay", beta=9.0, decay_episodes=100, patience=0),
            dict(setting="t", channel="prior_resample", beta=9.0, decay_episodes=0, patience=30),
        ]
    )
    w = chosen_channel_weights(chosen, "s", rho_bar=1.0, c_bar=1.0, distil_steps=5, distil_lr=0.3, prior_every=1)
    assert channel_changes("prior_decay", w) == dict(warm_start=0, prior_beta=3.0, prior_episodes=300, prior_every=1)
    assert channel_changes("prior", w)["prior_beta"] == 1.0
    assert channel_changes("prior_resample", w) == dict(
        warm_start=0, prior_beta=0.3, resample_patience=10, prior_every=1
    )


def test_kept_counts_only_the_runs_whose_warm_policy_solves_alone():
    from helpers.experiments.a2c.channels import kept

    runs = protocol_runs({"prior: cvae": ("prior", "cvae", [[1, 0, 0], [1, 1, 0]], [[1, 1, 0], [1, 0, 0]])})
    k = kept(runs).iloc[0]
    assert (k.runs, k.learner_solves) == (3, pytest.approx(2 / 3))  # alone: (0,0) solved, (0,1) not, (1,0) solved
    assert k.median_kl_at_stop == 0.0  # kl_end = map index: maps 0, 0, 1


def test_uptake_curves_keep_a_stopped_runs_last_kl():
    import pandas as pd

    from helpers.experiments.a2c.channels import uptake_curves

    runs = pd.DataFrame(dict(setting="s", channel="prior", source="cvae", arm="prior: cvae", stopped_at=[8, 12, 3]))
    kl = np.array([[1.0, 0.5, np.nan], [2.0, 1.0, 0.2], [4.0, np.nan, np.nan]])  # recorded before episodes 0, 5, 10
    c = uptake_curves(kl, runs, 5)
    np.testing.assert_allclose(c["mean KL"], [7 / 3, 5.5 / 3, 4.7 / 3])
    np.testing.assert_allclose(c["median KL"], [2.0, 1.0, 0.5])
    np.testing.assert_allclose(c.running, [1.0, 2 / 3, 1 / 3])


def test_solves_alone_follows_each_policy_on_its_own_map():
    from helpers.env.policies import reaches_goal
    from helpers.experiments.a2c.channels import solves_alone
    from helpers.experiments.conditional.data import optimal_policies

    maps = np.stack([generate_map("bottom", 50), generate_map("top", 51)])
    best = optimal_policies(maps, 0).astype(np.int64)
    assert not reaches_goal(best[::-1], tables_from_maps(maps), 40).any()  # each map's policy fails on the other
    policies = np.stack([np.stack([best[0], best[1]]), np.stack([best[1], best[1]])])  # (2 maps, 2 reps, 64)
    np.testing.assert_array_equal(solves_alone(policies, maps, 40), [[True, False], [True, True]])


def test_tests_on_map_sets_pair_only_the_maps_and_reps_both_arms_ran():
    import pandas as pd

    from helpers.experiments.a2c.channels import tests_on_map_sets

    rows = [
        dict(setting="s", arm="a", map=m, rep=r, episodes=5 + m, solved=True, diverged=False)
        for m in range(6)
        for r in range(3)
    ]  # arm a: 6 maps x 3 reps
    rows += [
        dict(setting="s", arm="b", map=m, rep=0, episodes=30, solved=m % 2 == 0, diverged=False) for m in range(4)
    ]  # arm b: the first 4 maps x 1 rep
    r = tests_on_map_sets(pd.DataFrame(rows), [("x", [1, 2, 3, 5], "a", "b")], ["solved"], 30, 200, 0, "f").iloc[0]
    assert (r["maps"], r["runs per map"], r["arm"], r["baseline"]) == (3, 1, "a", "b")  # maps 1, 2, 3; rep 0
    assert r["arm mean"] == 1.0 and r["baseline mean"] == pytest.approx(1 / 3) and r["estimate"] == pytest.approx(2 / 3)
    assert tests_on_map_sets(pd.DataFrame(rows), [("x", [5], "a", "b")], ["solved"], 30, 200, 0, "f").empty


def test_tests_on_map_sets_apply_holm_over_the_whole_table():
    from helpers.experiments.a2c.channels import tests_on_map_sets

    runs = protocol_runs(
        {"a": ("prior", "cvae", np.ones((11, 1)), None), "b": ("prior", "supervised", np.zeros((11, 1)), None)}
    )
    sets = [("five maps", np.arange(5), "a", "b"), ("six maps", np.arange(5, 11), "a", "b")]
    t = tests_on_map_sets(runs, sets, ["solved"], 30, 200, 0, family="f")
    assert t["maps of"].tolist() == ["five maps", "six maps"] and t.p.tolist() == pytest.approx([2 / 32, 2 / 64])
    assert t["Holm p"].tolist() == pytest.approx([2 / 32, 2 / 32])  # per set, Holm would leave 2/64
    assert list(tests_on_map_sets(runs, [("none", [0], "a", "b")], ["solved"], 30, 200, 0, family="f").columns) == list(
        t.columns
    )


def test_learning_tests_compare_each_arm_with_its_warm_policy_alone_and_rescues_on_the_same_seeds():
    from helpers.experiments.a2c.channels import KEPT_ALONE, RESCUED, WARM_ALONE, learning_tests

    alone = [[1, 0], [1, 0], [0, 0], [1, 1]]
    runs = protocol_runs(
        {
            "standard": ("-", "-", [[0, 1], [0, 0], [1, 0], [0, 0]], None),
            "prior: cvae": ("prior", "cvae", [[1, 1], [1, 0], [0, 1], [1, 1]], alone),
        }
    )
    t = learning_tests(runs, ["prior: cvae"], "standard", 200, 0).set_index("outcome")
    vs_alone = t.loc["solved rate"]
    assert (vs_alone.baseline, vs_alone["arm mean"], vs_alone["baseline mean"]) == (WARM_ALONE, 0.75, 0.5)
    assert vs_alone.estimate == pytest.approx(0.25) and vs_alone.endpoint == "exploratory"
    rescue = t.loc[RESCUED]  # runs (0,1), (1,1), (2,0), (2,1): maps 0, 1, 2
    assert (rescue.baseline, rescue.maps, rescue["runs per map"]) == ("standard", 3, 1)
    assert rescue["arm mean"] == pytest.approx(1.5 / 3) and rescue["baseline mean"] == pytest.approx(1.5 / 3)
    kept = t.loc[KEPT_ALONE]  # runs (0,0), (1,0), (3,0), (3,1): maps 0, 1, 3
    assert kept["arm mean"] == 1.0 and kept["baseline mean"] == 0.0 and kept.maps == 3
    even = protocol_runs(
        {
            "prior: cvae": (
                "prior",
                "cvae",
                np.arange(20).reshape(2, 10) % 10 < [[7], [9]],
                np.ones((2, 10)) * (np.arange(10) < 8),
            ),
            "standard": ("-", "-", np.zeros((2, 10)), None),
        }
    )
    assert learning_tests(even, ["prior: cvae"], "standard", 200, 0).estimate.iloc[0] == 0.0  # 0.7 - 0.8 + 0.9 - 0.8


def test_the_decay_reached_counts_the_runs_that_play_past_the_chosen_decay_length():
    import pandas as pd

    from helpers.experiments.a2c.channels import decay_reached

    runs = pd.DataFrame(
        dict(setting=["s"] * 3 + ["t"], arm="prior_decay: cvae", channel="prior_decay", stopped_at=[5, 300, 1000, 12])
    )
    chosen = pd.DataFrame(
        dict(setting=["s", "t", "s"], channel=["prior_decay", "prior_decay", "prior"], decay_episodes=[300, 10, 0])
    )
    d = decay_reached(runs, chosen).set_index("setting")
    assert d.loc["s", ["runs", "reached", "decay_episodes", "median_stop", "beta_left"]].tolist() == [3, 1, 300, 300, 0]
    assert d.loc["t", "reached"] == 1 and d.loc["t", "beta_left"] == 0  # stopped past its length: no beta left


@pytest.mark.parametrize(
    "verdicts, goal",
    [
        (["met", "met"], "met"),
        (["met", "not met"], "not met"),
        (["met", "undecided"], "undecided"),
        ([], "undecided"),
        (["not met", "undecided"], "not met"),
    ],
)
def test_a_goal_is_met_only_when_it_is_met_in_every_setting(verdicts, goal):
    from helpers.comparison import in_every

    assert in_every(verdicts) == goal


def test_the_speed_goal_needs_a_tenth_of_standards_episodes_below_its_holm_threshold():
    from helpers.experiments.a2c.channels import speed_goal

    row = {"arm mean": 20.0, "baseline mean": 900.0, "Holm p": 0.004, "high": -800.0}
    assert speed_goal(row) == "met"
    assert speed_goal({**row, "arm mean": 91.0}) == "not met" and speed_goal({**row, "Holm p": 0.02}) == "not met"


def test_best_cells_pick_the_highest_solved_rate_ties_to_the_fewer_episodes():
    import pandas as pd

    from helpers.experiments.a2c.channels import best_cells

    rows = [
        dict(setting="s", arm=a, family="primary", outcome=o, **{"arm mean": v})
        for a, solved, rmst in (("x", 0.9, 10.0), ("y", 0.99, 30.0), ("z", 0.99, 20.0))
        for o, v in (("solved rate", solved), ("restricted mean episodes-to-solve", rmst))
    ]
    solved, rmst = best_cells(pd.DataFrame(rows))["s"]
    assert solved.arm == rmst.arm == "z" and rmst["arm mean"] == 20.0


def test_generation_is_decided_by_the_sibling_control_once_it_has_run():
    import pandas as pd

    from helpers.experiments.a2c.channels import DECIDING, generation_goal

    declared = dict(
        setting="s",
        family="confirmation",
        outcome="solved rate",
        arm="prior: cvae",
        baseline="prior: supervised",
        verdict="higher",
        **{"maps of": DECIDING},
    )
    control = {**declared, "family": "selection controls", "baseline": "prior: sibling", "verdict": "undetected"}
    assert generation_goal(pd.DataFrame([declared]), "s") == "undecided"
    assert generation_goal(pd.DataFrame([declared, control]), "s") == "not met"
    assert generation_goal(pd.DataFrame([declared, {**control, "verdict": "higher"}]), "s") == "met"
    assert generation_goal(pd.DataFrame([{**declared, "verdict": "undetected"}]), "s") == "not met"


def test_solved_rates_are_claimed_in_points_and_episodes_as_they_are():
    from helpers.experiments.a2c.channels import RESCUED, units

    assert units("solved rate") == units(RESCUED) == dict(scale=100, unit=" points")
    assert units("restricted mean episodes-to-solve") == {}


def test_saved_tables_read_a_test_in_no_family_back_as_written(tmp_path):
    import pandas as pd

    from helpers.artifacts import OUTPUTS
    from helpers.experiments.a2c.channels import saved_tables

    for _, name in OUTPUTS["09_warm_start_channels.ipynb"]:
        pd.DataFrame({"family": ["", ""] if name == "09_resampling.csv" else ["", "primary"], "p": [1.0, 0.5]}).to_csv(
            tmp_path / name, index=False
        )
    t = saved_tables(tmp_path)
    assert t["tests"].family.tolist() == ["", "primary"] and t["resampling"].family.tolist() == ["", ""]
