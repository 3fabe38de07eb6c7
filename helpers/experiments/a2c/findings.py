"""Notebook 05's findings as sentences, computed from the runs (never typed): every sentence names
the setting its numbers come from. (The README's A2C results section is
:func:`helpers.experiments.a2c.analysis.results_markdown`.)"""
from helpers.experiments.a2c import analysis as an

LABEL = {"gan": "GAN", "standard": "standard", "real": "real-policy", "random": "random-policy"}


def _p(p):
    return f"{p:.2g}" if p >= 1e-4 else f"{p:.1e}"


def plain_statement(runs):
    """The paper's view and the fair view of one setting's runs, as sentences."""
    name, n_ep, reps = runs.setting.iloc[0], int(runs.episodes.max()), runs.rep.nunique()
    rate, med = runs.groupby("arm").solved.mean(), runs.groupby("arm").episodes.median()
    frac, pair, best = an.paper_fraction_faster(runs), an.paper_best_vs_baseline(runs), an.per_map(runs, "min")
    arms = [a for a in an.ARMS if a in rate]
    lines = [
        f"[{name}] Solved within {n_ep} episodes: " + ", ".join(f"{a} {rate[a]:.0%}" for a in arms) + ".",
        f"[{name}] Median episodes-to-solve (censored runs count as the cap): "
        + ", ".join(f"{a} {med[a]:.0f}" for a in arms) + ".",
        f"[{name}] Paper's view: on average {frac.mean():.0%} of the GAN warm starts on a map beat the single "
        f"standard run; on the {len(pair)} of {len(frac)} maps where one did, the best of {reps} needed a median "
        f"of {pair['A2C with WS'].median():.0f} episodes against {pair['A2C'].median():.0f} for that one standard run."
        if len(pair) else f"[{name}] Paper's view: no GAN warm start beat the single standard run on any of {len(frac)} maps.",
        f"[{name}] Fair view, best of {reps} against best of {reps}: the GAN arm is lower on "
        f"{(best['gan'] < best['standard']).mean():.0%} of maps, higher on {(best['gan'] > best['standard']).mean():.0%}, "
        f"tied on {(best['gan'] == best['standard']).mean():.0%}.",
    ]
    return "\n".join(lines)


def _row(table, setting, arm, outcome):
    return table.loc[f"{setting}: {arm} vs {an.AGAINST}, {outcome}"]


def inference_statement(table):
    """Per setting and warm-start arm: the map-level differences from standard with their
    intervals and Holm p (``table``: :func:`helpers.experiments.a2c.analysis.with_holm` of the comparisons)."""
    lines = []
    for setting in table.setting.unique():
        for arm in table[table.setting == setting].arm.unique():
            rate = _row(table, setting, arm, an.OUTCOMES["solved"])
            rmst = _row(table, setting, arm, an.OUTCOMES["rmst"])
            surv = _row(table, setting, arm, an.SURVIVAL)
            lines.append(
                f"[{setting}] {LABEL[arm]} minus standard, over {rate.maps} maps: solved rate {rate.difference:+.3f} "
                f"(95% CI {rate['95% CI low']:+.3f} to {rate['95% CI high']:+.3f}; sign-flip p = {_p(rate.p)}, "
                f"Holm p = {_p(rate['Holm p'])}); restricted mean episodes-to-solve {rmst.difference:+.0f} "
                f"({rmst['95% CI low']:+.0f} to {rmst['95% CI high']:+.0f}; Holm p = {_p(rmst['Holm p'])}); "
                f"log-rank stratified by map z = {surv.difference:+.2f} (Holm p = {_p(surv['Holm p'])}).")
    return "\n".join(lines)


def divergence_statement(table):
    """Per setting and warm-start arm: divergence rates and the solved rate of the runs that did
    not diverge, against standard, with intervals and Holm p."""
    lines = []
    for setting in table.setting.unique():
        parts = []
        for arm in table[table.setting == setting].arm.unique():
            div = _row(table, setting, arm, an.OUTCOMES["diverged"])
            ok = _row(table, setting, arm, an.OUTCOMES["solved_not_diverged"])
            parts.append(f"{LABEL[arm]} {div['arm mean']:.0%} (difference {div.difference:+.2f}, "
                         f"{div['95% CI low']:+.2f} to {div['95% CI high']:+.2f}, Holm p = {_p(div['Holm p'])}; "
                         f"solved when not diverged {ok['arm mean']:.0%} against {ok['standard mean']:.0%}, "
                         f"Holm p = {_p(ok['Holm p'])})")
        std = table[(table.setting == setting) & (table.outcome == an.OUTCOMES["diverged"])]["standard mean"].iloc[0]
        lines.append(f"[{setting}] Runs that diverged: standard {std:.0%}; " + "; ".join(parts) + ".")
    return "\n".join(lines)


def overstatement_statement(runs, table, setting, arm="gan"):
    """What the old run-level p-values overstated, in one sentence (the old p is computed here
    only for this sentence)."""
    sub = runs[runs.setting == setting]
    rate = _row(table, setting, arm, an.OUTCOMES["solved"])
    n = int(sub.arm.isin([arm, an.AGAINST]).sum())
    return (f"[{setting}] The run-level Mann-Whitney test used before took the {n} runs of {LABEL[arm]} and "
            f"standard as independent and gave p = {_p(an.run_level_p(sub, arm))}; but per-map solved rates vary "
            f"{an.dispersion_ratio(sub):.1f} times as much as independent runs would, so the evidence is over "
            f"{sub['map'].nunique()} maps, not {n} runs: the map-level sign-flip test gives p = {_p(rate.p)} "
            f"(Holm p = {_p(rate['Holm p'])} over the family of this notebook).")


def _compared(ratio):
    """"longer", "shorter" or "not clearly different" for a ratio Estimate, by its interval."""
    return "longer" if ratio.low > 1 else "shorter" if ratio.high < 1 else "not clearly different"


def push_statement(runs, setting="dissertation"):
    """Why warm starts diverge more, measured: pushes on the actor during the warm-start episodes."""
    sub = runs[runs.setting == setting]
    table = an.push_table(sub).loc[setting]
    ratio = an.push_ratio(sub, "gan")
    warm, own = table.loc["gan", "warm-start action"], table.loc["standard", "actor's action"]
    return (f"[{setting}] During the warm-start episodes, a replayed warm-start action pushes the actor's logits "
            f"by a median {warm:.2g} per entry in GAN runs ({table.loc['real', 'warm-start action']:.2g} "
            f"real-policy, {table.loc['random', 'warm-start action']:.2g} random-policy), {warm / own:.2g} times the "
            f"median push of the actor's own action in standard runs ({own:.2g}). The actor's gradient per update "
            f"is {ratio.estimate:.2f} times as long in GAN runs as in standard runs (map-level geometric mean "
            f"ratio, 95% CI {ratio.low:.2f}-{ratio.high:.2f}: {_compared(ratio)}); mean gradient norm per update "
            f"{table.loc['gan', 'mean actor gradient norm']:.2g} in GAN runs against "
            f"{table.loc['standard', 'mean actor gradient norm']:.2g} in standard runs.")


def precision_statement(runs, single="dissertation", double="dissertation_float64"):
    """Divergence in float32 against float64 at the same settings."""
    if not {single, double} <= set(runs.setting):
        return ""
    rate = runs.groupby(["setting", "arm"]).diverged.mean()
    arms = [a for a in an.ARMS if a in set(runs.arm)]
    return (f"Divergence by precision: " + ", ".join(
        f"{LABEL[a]} {rate[single, a]:.0%} in float32 ({single}) and {rate[double, a]:.0%} in float64 ({double})"
        for a in arms) + ".")


def check_statement(check, heldout, shared, setting="plain_sgd_sampled"):
    """The settings check on the maps the working setting was chosen on, and on held-out maps."""
    c, h = check[check.setting == setting], heldout[heldout.setting == setting]
    return (f"[{setting}] Settings check: solved {c.solved.mean():.0%} of {len(c)} runs on the maps it was chosen on, "
            f"{h.solved.mean():.0%} of {len(h)} runs on held-out hole-free maps (disjoint from the choice maps and "
            f"the protocol's: {shared['choice']} and {shared['protocol']} shared); dissertation: "
            f"{check[check.setting == 'dissertation'].solved.mean():.0%} and "
            f"{heldout[heldout.setting == 'dissertation'].solved.mean():.0%}.")


def readme_findings(runs, table, checks):
    """The README's "A2C warm start" findings as markdown bullets, from the runs table, the
    comparisons with Holm p (:func:`helpers.experiments.a2c.analysis.with_holm`) and the settings checks
    (``results/05_settings_check.csv``); every number names its setting."""
    def rate(setting, arm):
        return runs[(runs.setting == setting) & (runs.arm == arm)].solved.mean()

    def div(setting, arm):
        return runs[(runs.setting == setting) & (runs.arm == arm)].diverged.mean()

    def row(setting, arm, outcome):
        return _row(table, setting, arm, an.OUTCOMES[outcome])

    settings, arms = list(table.setting.unique()), an.warm_arms(runs)
    n_maps, reps = runs["map"].nunique(), runs.rep.nunique()
    lines = [f"Notebook 05 runs {n_maps} target maps x {len(arms) + 1} arms x {reps} runs under each of "
             f"{len(settings)} named settings ({', '.join(f'`{s}`' for s in settings)}); every comparison is "
             f"over maps (paired per-map differences, map-bootstrap 95% CIs, sign-flip tests, log-rank "
             f"stratified by map) with Holm's correction over the {len(table)} tests of the notebook."]
    for s in settings:
        parts = []
        for a in arms:
            r = row(s, a, "solved")
            parts.append(f"{LABEL[a]} {rate(s, a):.0%} ({r.difference:+.3f}, CI {r['95% CI low']:+.3f} to "
                         f"{r['95% CI high']:+.3f}, Holm p = {_p(r['Holm p'])})")
        divs = ", ".join(f"{LABEL[a]} {div(s, a):.0%}" for a in ["standard"] + arms)
        ok = ", ".join(f"{LABEL[a]} {row(s, a, 'solved_not_diverged')['arm mean']:.0%}" for a in arms)
        lines.append(f"`{s}`: standard A2C solves {rate(s, 'standard'):.0%} of its runs within the cap; "
                     + "; ".join(parts) + f". Runs that diverge: {divs}. Solved among runs that did not "
                     f"diverge: standard {row(s, arms[0], 'solved_not_diverged')['standard mean']:.0%}, {ok}.")
    for s in settings[:2]:
        lines.append(overstatement_statement(runs, table, s))
    choice, held = checks[checks.maps == "choice"], checks[checks.maps == "held-out"]
    for s in ("dissertation", "plain_sgd_sampled"):
        c, h = choice[choice.setting == s], held[held.setting == s]
        if len(c) and len(h):
            lines.append(f"Settings check, `{s}`: {c.solved.mean():.0%} of {len(c)} hole-free maps solved within "
                         f"{int(checks.episodes.max())} episodes on the maps the working setting was chosen on, "
                         f"{h.solved.mean():.0%} of {len(h)} held-out hole-free maps (disjoint from those and "
                         f"from the protocol's maps).")
    return "\n".join(f"  - {line}" for line in lines)
