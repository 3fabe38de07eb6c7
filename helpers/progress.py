"""Progress bars for steps that report nothing while they run.

:class:`Phases` wraps one tqdm bar over several phases of a call that only reports the
first: its total counts the first phase's units plus one unit per later phase, its label
names the phase in progress, and :meth:`Phases.finish` marks each later phase done::

    with tqdm(total=Phases.total(n_episodes, ["reward regression"]), ...) as bar:
        phases = Phases(bar, n_episodes, ["reward regression"])
        data = collect(..., progress=phases)   # the bar counts episodes, then says "reward regression"
        phases.finish()
"""


class Phases:
    """A tqdm-like bar for a call whose first ``first_units`` of work are counted through
    ``update`` and whose later ``phases`` (names) are not."""

    def __init__(self, bar, first_units, phases):
        self.bar, self.first_units, self.phases = bar, int(first_units), list(phases)
        self.counted, self.announced = 0, False

    @staticmethod
    def total(first_units, phases):
        return int(first_units) + len(phases)

    def update(self, k=1):
        room = self.first_units - self.counted  # extra units (a second batch) never eat the later phases
        self.counted += k
        self.bar.update(max(0, min(k, room)))
        if self.counted >= self.first_units and not self.announced and self.phases:
            self.announced = True
            self.bar.set_description(self.phases[0])

    def finish(self):
        """Mark every later phase done (call after the wrapped call returns)."""
        self.bar.update(self.bar.total - self.bar.n if self.bar.total else len(self.phases))
        self.bar.set_description("done")
