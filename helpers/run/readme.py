"""The README's results section, written from the saved result tables (never typed by hand).

    python -m helpers.run.readme --results-dir results --readme README.md

Tables 4.1-4.4 are rebuilt from ``results/reward_runs.csv`` and ``results/a2c_runs.csv``
by the experiment modules' own table functions, notebook 06's tables from
``results/06_conditional_*.csv``, and placed between the README's
``<!-- results:start -->`` and ``<!-- results:end -->`` markers, together with the time
each notebook of the paper profile took (``results/pipeline_timings.json``).
"""
import argparse
import json
import os
from functools import lru_cache, partial

from helpers.artifacts import ArtifactError, atomic_path, load_csv
from helpers.paths import relative, repo_path

START, END = "<!-- results:start -->", "<!-- results:end -->"
FINDINGS_START, FINDINGS_END = "<!-- findings:start -->", "<!-- findings:end -->"


def reward_gan_section(results_dir):
    from helpers.experiments.gan_findings import readme_reward_gan_section

    return readme_reward_gan_section(results_dir)


def reward_section(results_dir):
    from helpers.experiments.reward.findings import readme_section

    return readme_section(results_dir)


def own_parameters(notebook):
    """The values of ``notebook``'s parameters cell (those of its paper-scale run)."""
    from helpers.run.stages import NOTEBOOK_DIR, parameters_cell

    return parameters_cell(NOTEBOOK_DIR / notebook)


def bootstrap_parameters(notebook, n_boot=None, seed=None):
    """(n_boot, seed): the given values, else ``notebook``'s own (so intervals agree with the notebook's)."""
    own = own_parameters(notebook)
    return (own["n_boot"] if n_boot is None else n_boot), (own["seed"] if seed is None else seed)


a2c_parameters = partial(bootstrap_parameters, "05_a2c_warm_start.ipynb")


def a2c_comparisons(results_dir, n_boot, seed):
    """(notebook 05's runs, their map-level comparisons with Holm p) from ``results_dir``/a2c_runs.csv.
    Both the results section and the findings need them (about 40 s to compute), so they are
    computed once per version of the file."""
    path = results_dir / "a2c_runs.csv"
    version = (path.stat().st_mtime_ns, path.stat().st_size) if path.exists() else None
    return _a2c_comparisons(path, version, n_boot, seed)


@lru_cache(maxsize=2)
def _a2c_comparisons(path, version, n_boot, seed):
    from helpers.experiments.a2c.analysis import comparisons, with_holm

    runs = load_csv(path)
    return runs, with_holm(comparisons(runs, n_boot=n_boot, seed=seed))


def a2c_section(results_dir, n_boot=None, seed=None):
    """Tables 4.3, 4.4 and the fair view; ``n_boot``/``seed`` default to notebook 05's own
    parameters, so the confidence intervals agree with the notebook's."""
    n_boot, seed = a2c_parameters(n_boot, seed)
    from helpers.experiments.a2c.analysis import results_markdown

    return results_markdown(*a2c_comparisons(results_dir, n_boot, seed), n_boot, seed)


def conditional_section(results_dir):
    from helpers.experiments.conditional.protocol import results_markdown

    own = own_parameters("06_conditional_generators.ipynb")
    return [results_markdown(results_dir, own["n_heldout"], own["k_samples"])]


def generators_in_use_section(results_dir):
    from helpers.experiments.in_use import results_markdown

    return [results_markdown(results_dir)]


sweeps_parameters = partial(bootstrap_parameters, "08_sweeps.ipynb")


def sweeps_section(results_dir):
    from helpers.experiments.seed_sweeps import readme_section

    return readme_section(results_dir, *sweeps_parameters())


def timing_section(results_dir):
    path = results_dir / "pipeline_timings.json"
    if not path.exists():
        return []
    content = json.loads(path.read_text())
    timings = content.get("seconds", content)  # older files held only {notebook: seconds}
    cores = content.get("cpu_count") or os.cpu_count()
    rows = "\n".join(f"| {nb} | {sec:.0f} s |" for nb, sec in timings.items())
    total = sum(timings.values())
    return [f"### Wall time of each notebook (last run of this profile, {cores}-core machine)",
            "| notebook | wall time |\n|---|---|\n" + rows + f"\n| **total** | **{total / 60:.1f} min** |"]


def results_markdown(results_dir="results", n_boot=None, seed=None):
    results_dir = repo_path(results_dir)
    parts = ["_Written by `python -m helpers.run.readme` from the tables in `" + str(results_dir.name) + "/`._"]
    for section in (reward_gan_section, reward_section, partial(a2c_section, n_boot=n_boot, seed=seed),
                    conditional_section, generators_in_use_section, sweeps_section):
        name = getattr(section, "func", section).__name__
        try:
            parts += section(results_dir)
        except ArtifactError as err:
            parts.append(f"_{name.replace('_section', '')} results not produced yet: {err}_")
    parts += timing_section(results_dir)
    return "\n\n".join(parts)


def findings_markdown(results_dir="results", n_boot=None, seed=None):
    """The README's findings in brief, as bullets computed from the tables in ``results_dir`` (each
    experiment's own sentence functions), so that no finding outlives the numbers it quotes."""
    from helpers.experiments.a2c.findings import readme_findings
    from helpers.experiments.conditional.protocol import goals_sentence
    from helpers.experiments.gan_findings import trade_off_sentence
    from helpers.experiments.reward.findings import effects_sentences

    results_dir = repo_path(results_dir)
    bullets = []
    try:
        gan = load_csv(results_dir / "02_reward_gan_metrics.csv").set_index("metric")
        seeds = load_csv(results_dir / "02_reward_gan_seeds.csv")
        bullets.append("* **Reward GAN** (notebook 02). " + trade_off_sentence(gan, seeds))
    except ArtifactError as err:
        bullets.append(f"* **Reward GAN**: not produced yet ({err}).")
    try:
        effects = load_csv(results_dir / "04_reward_effects.csv")
        per_seed, pooled = effects[effects["level"] == "GAN seed"], effects[effects["level"] == "pooled"]
        bullets.append("* **Reward warm start** (notebook 04), prior Q minus scratch on the user's task:\n"
                       + "\n".join("  " + line for line in effects_sentences(per_seed, pooled)))
    except ArtifactError as err:
        bullets.append(f"* **Reward warm start**: not produced yet ({err}).")
    try:
        checks = load_csv(results_dir / "05_settings_check.csv")
        runs, table = a2c_comparisons(results_dir, *a2c_parameters(n_boot, seed))
        bullets.append("* **A2C warm start** (notebook 05):\n" + readme_findings(runs, table, checks))
    except ArtifactError as err:
        bullets.append(f"* **A2C warm start**: not produced yet ({err}).")
    try:
        goals = load_csv(results_dir / "06_conditional_goals.csv")
        bullets.append("* **Generators that know the task** (notebook 06), the issue's goals on held-out maps: "
                       + goals_sentence(goals))
    except ArtifactError as err:
        bullets.append(f"* **Generators that know the task**: not produced yet ({err}).")
    try:
        from helpers.experiments.seed_sweeps import readme_findings

        bullets.append("* **Across seeds** (notebook 08), both warm starts replicated at new seeds:\n"
                       + "\n".join(readme_findings(results_dir, *sweeps_parameters())))
    except ArtifactError as err:
        bullets.append(f"* **Across seeds**: not produced yet ({err}).")
    return "\n".join(["_Written by `python -m helpers.run.readme` from the tables in `" + results_dir.name + "/`._", ""]
                     + bullets)


def replace_between_markers(text, body, start=START, end=END):
    if start not in text or end not in text:
        raise ValueError(f"the README has no {start} ... {end} markers to write results between")
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{start}\n{body}\n{end}{tail}"


def write(readme="README.md", results_dir="results", n_boot=None, seed=None):
    readme = repo_path(readme)
    text = readme.read_text() if readme.exists() else f"{FINDINGS_START}\n{FINDINGS_END}\n{START}\n{END}\n"
    new = replace_between_markers(text, results_markdown(results_dir, n_boot, seed))
    new = replace_between_markers(new, findings_markdown(results_dir, n_boot, seed), FINDINGS_START, FINDINGS_END)
    with atomic_path(readme) as tmp:
        tmp.write_text(new)
    return readme


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results-dir", default="results")
    parser.add_argument("--readme", default="README.md")
    args = parser.parse_args(argv)
    print(f"report: rebuilding the results section of {args.readme} from {args.results_dir}/ "
          "(tables 4.1-4.4 from reward_runs.csv and a2c_runs.csv, wall times from pipeline_timings.json)", flush=True)
    print("report: wrote", relative(write(args.readme, args.results_dir)))


if __name__ == "__main__":
    main()
