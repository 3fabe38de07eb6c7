"""Named seed streams: each random stream that is derived from an experiment's seed, declared once.

:data:`STREAMS` maps a name to how its stream is made from the seed: ``("key", k)`` gives the entropy
list ``[seed, k]`` (or ``[*seed, k]`` when ``seed`` is a sequence, e.g. (optimiser seed, map)), to pass to
``np.random.default_rng`` or ``SeedSequence``; ``("add", k)`` gives the integer ``seed + k``. The values
are exactly those the code wrote as literal offsets before this table (``tests/leaves/test_seeds.py``), so no
result changed. A name says what the stream draws; its number says nothing and must never change.

Where each is used (a stream derived from another, e.g. the cVAE's warm policies of a confirmation,
``stream(stream(seed, "first confirmation"), "cVAE warm policies")``, adds up):

* ``[seed, 1]`` "A2C initial weights": :func:`helpers.learners.a2c.train.init_nets`, one learner per run seed;
* ``[seed, 1]`` "greedy tie-breaks": :func:`helpers.experiments.collection.learn`, ties of the learned Q;
* ``[seed, 1]`` "optimal-policy tie-breaks": :func:`helpers.experiments.conditional.data.collected_set`,
  the shortest-path targets of a training set;
* ``[seed, 5]`` "target maps": :func:`helpers.env.maps.target_maps` (goal edges and map seeds);
* ``[seed, 6]`` "run seeds": :func:`helpers.experiments.a2c.protocol.run_seeds`;
* ``[seed, 7]`` "real policies": :func:`helpers.experiments.a2c.protocol.real_policies`;
* ``[seed, 7]`` "conditional minibatches": :func:`helpers.generators.conditional_training.fit`;
* ``[seed, 8]`` "random policies": :func:`helpers.experiments.a2c.protocol.random_policies`;
* ``[seed, 9]`` "choice check maps", ``[seed, 10]`` "held-out check maps":
  :func:`helpers.experiments.a2c.protocol.check_maps`, the settings check's two map sets;
* ``[seed, 11]`` "oracle policies": :func:`helpers.experiments.a2c.channels.warm_sources`;
* ``[seed, map, 11]`` "CMA-ES draws" (``[seed, map, 11, restart]`` after a restart), ``[seed, map, 12]``
  "sampled episodes" and ``[seed, map, 13]`` "random search": :mod:`helpers.learners.latent_search`;
* ``seed + 1`` "cGAN warm policies", ``seed + 2`` "cVAE warm policies", ``seed + 3`` "supervised warm
  policy": :func:`helpers.experiments.in_use.warm_policies`;
* ``seed + 1`` "GAN samples" (a GAN seed's): :func:`helpers.experiments.reward.seeds.train_seed_generators`,
  and notebooks 02 and 03 (their samples, the reload check, 03's snapshot z), beside ``seed + 2``
  "resampling baseline" and ``seed + 3`` "independent baseline";
* notebook 06: ``seed + 11`` "validation samples", ``+ 12`` "validation bootstrap" (the trunk sizing and the
  validation choice), ``+ 21`` "held-out samples" (also the reload check), ``+ 22`` "baseline policies",
  ``+ 23`` "held-out bootstrap", ``+ 24`` "unconditional GAN samples", ``+ 25`` "oracle samples", ``+ 31``
  "training-set samples" (novelty), ``+ 41`` "paired comparisons", ``+ 51`` "confirmation samples", ``+ 52``
  "confirmation bootstrap"; and ``heldout_seed_base + 500_000`` "validation maps";
* notebook 10: 06's sample, bootstrap and comparison streams above, ``[seed, world, 1]`` "optimal-policy
  tie-breaks" of world i's training targets, and ``seed + 61`` "second supervised seed" (the same-build
  baseline trained again);
* notebook 11: ``[seed, 6]`` "run seeds" of its warm-start maps, ``seed + 1`` "weight sweep" (the run seeds and
  generator samples of its choice maps) and ``seed + 2`` "cVAE warm policies" (the generator's samples on its
  warm-start maps), 06's "paired comparisons" and "held-out bootstrap";
* notebooks 07 and 09: ``seed + 1`` "weight sweep" (its maps, run seeds and warm policies, the same in both);
  notebook 07: ``seed + 3`` "regulariser confirmation"; notebook 09: ``seed + 2`` "first confirmation",
  ``seed + 4`` "second confirmation", ``seed + 6`` "mirrored selection", ``seed + 30`` "resampling pools",
  ``seed + 31`` "sweep resampling pools".

Not streams of this table, since they count rather than name: the collection's ``seed + batch`` per
batch of candidates (:func:`helpers.experiments.collection.collect`), the reward goals' ``seed + calls``
per call of the sampler (:mod:`helpers.experiments.reward.goals`), notebook 06's ``collect_seed + n``
per training-set size n, notebook 10's map seeds ``seed * 10**10 + world * 10**9 + set * 10**8`` (sets 0-2;
sets 3 and 4 are notebook 11's), the map seeds ``seed_base + j * 10**5 + k`` and ``seed_base + j * 10**6 + k``
(edge j, k-th map; :func:`helpers.experiments.gan_eval.held_out_maps`,
:func:`helpers.experiments.conditional.data.fresh_maps`), and the spawned streams of
:func:`helpers.experiments.reward.protocol.seeds_for` and :func:`helpers.experiments.collection.task_seeds`,
which are named or indexed where they are made.
"""

STREAMS = {
    "A2C initial weights": ("key", 1),
    "greedy tie-breaks": ("key", 1),
    "optimal-policy tie-breaks": ("key", 1),
    "target maps": ("key", 5),
    "run seeds": ("key", 6),
    "real policies": ("key", 7),
    "conditional minibatches": ("key", 7),
    "random policies": ("key", 8),
    "choice check maps": ("key", 9),
    "held-out check maps": ("key", 10),
    "oracle policies": ("key", 11),
    "CMA-ES draws": ("key", 11),
    "sampled episodes": ("key", 12),
    "random search": ("key", 13),
    "cGAN warm policies": ("add", 1),
    "cVAE warm policies": ("add", 2),
    "supervised warm policy": ("add", 3),
    "GAN samples": ("add", 1),
    "resampling baseline": ("add", 2),
    "independent baseline": ("add", 3),
    "validation samples": ("add", 11),
    "validation bootstrap": ("add", 12),
    "held-out samples": ("add", 21),
    "baseline policies": ("add", 22),
    "held-out bootstrap": ("add", 23),
    "unconditional GAN samples": ("add", 24),
    "oracle samples": ("add", 25),
    "training-set samples": ("add", 31),
    "paired comparisons": ("add", 41),
    "confirmation samples": ("add", 51),
    "confirmation bootstrap": ("add", 52),
    "validation maps": ("add", 500_000),
    "weight sweep": ("add", 1),
    "regulariser confirmation": ("add", 3),
    "first confirmation": ("add", 2),
    "second confirmation": ("add", 4),
    "mirrored selection": ("add", 6),
    "resampling pools": ("add", 30),
    "sweep resampling pools": ("add", 31),
    "second supervised seed": ("add", 61),
}


def stream(seed, name):
    """The seed of stream ``name`` of :data:`STREAMS` derived from ``seed`` (an integer, or for a keyed
    stream a sequence of integers): ``[seed, k]`` / ``[*seed, k]`` or ``seed + k``."""
    if name not in STREAMS:
        raise KeyError(
            f"no seed stream named {name!r}: add it to helpers.seeds.STREAMS (the names are {list(STREAMS)})"
        )
    form, k = STREAMS[name]
    if form == "add":
        return seed + k
    return [*seed, k] if isinstance(seed, (list, tuple)) else [seed, k]
