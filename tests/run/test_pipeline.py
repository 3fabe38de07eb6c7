import ast
import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from functools import partial

import nbformat
import pandas as pd
import pytest
from jupyter_client.kernelspec import KernelSpecManager

from helpers import markdown
from helpers.artifacts import fingerprints
from helpers.paths import INTERACTIVE, PROFILE_DIRS, ROOT
from helpers.run import execute, params, pipeline, provenance, readme as report, stages
from tests.nbval_cpu import reference_dir

NOTEBOOKS = list(stages.NOTEBOOKS)


def read(notebook):
    return nbformat.read(str(ROOT / "notebooks" / notebook), as_version=4)


def parameter_names(notebook):
    nb = read(notebook)
    cells = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(cells) == 1, f"{notebook} needs exactly one cell tagged 'parameters'"
    assert nb.cells.index(cells[0]) == 0, f"{notebook}: the parameters cell comes first"
    tree = ast.parse(cells[0].source)
    return [t.id for node in tree.body if isinstance(node, ast.Assign) for t in node.targets]


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "helpers.run.pipeline", *args], cwd=ROOT, capture_output=True, text=True, timeout=120
    )


# ----------------------------------------------------------------------------- one source for every parameter


@pytest.mark.parametrize("notebook", NOTEBOOKS)
def test_paper_profile_injects_only_output_locations(notebook):
    injected = pipeline.parameters(notebook, "paper")
    assert set(injected) <= set(pipeline.OUTPUT_PARAMETERS), (
        f"paper injects {set(injected) - set(pipeline.OUTPUT_PARAMETERS)}"
    )
    assert injected == {
        k: PROFILE_DIRS["paper"][k] for k in pipeline.OUTPUT_PARAMETERS if k in parameter_names(notebook)
    }
    assert set(stages.NOTEBOOKS[notebook]) <= {"quick", "paper"} and not stages.NOTEBOOKS[notebook].get("paper")


@pytest.mark.parametrize("notebook", NOTEBOOKS)
def test_quick_profile_parameters_exist_and_make_the_run_smaller(notebook):
    names = parameter_names(notebook)
    own = stages.parameters_cell(ROOT / "notebooks" / notebook)
    for name, value in stages.NOTEBOOKS[notebook]["quick"].items():
        assert name in names, f"{notebook} has no parameter {name}"
        assert shrinks(value, own[name]), f"quick {name}={value} does not shrink {own[name]}"


def shrinks(quick, paper):
    """A quick value is a smaller whole number, or a list of whole numbers no longer and with a smaller largest;
    or it pins a whole number where the paper run leaves None (resolved at run time, e.g. a worker count);
    or fewer of the paper run's names (e.g. notebook 06's models), or fewer or as many [a, b] pairs with a smaller
    largest a and a smaller largest b (notebook 06's candidate sizes)."""
    if paper is None:
        return isinstance(quick, int)
    if isinstance(quick, list) and isinstance(paper, list) and all(isinstance(v, str) for v in quick + paper):
        return 0 < len(quick) < len(paper) and set(quick) <= set(paper)
    if (
        isinstance(quick, list)
        and isinstance(paper, list)
        and quick
        and all(isinstance(v, list) for v in quick + paper)
    ):
        return len(quick) <= len(paper) and all(max(q[i] for q in quick) < max(p[i] for p in paper) for i in (0, 1))
    if isinstance(quick, list) and isinstance(paper, list):
        return (
            0 < len(quick) <= len(paper) and all(isinstance(v, int) for v in quick + paper) and max(quick) < max(paper)
        )
    return isinstance(quick, int) and isinstance(paper, int) and quick < paper


@pytest.mark.parametrize("notebook", NOTEBOOKS)
def test_every_parameter_has_a_rule_and_the_defaults_pass(notebook):
    names = parameter_names(notebook)
    assert set(names) == set(params.RULES[notebook]), f"rules differ from the parameters cell of {notebook}"
    params.check(notebook, stages.parameters_cell(ROOT / "notebooks" / notebook))
    for profile in PROFILE_DIRS:
        params.check(notebook, pipeline.resolved_parameters(notebook, profile))


@pytest.mark.parametrize("notebook", NOTEBOOKS)
def test_a_run_by_hand_reads_committed_inputs_and_writes_only_scratch(notebook):
    own = stages.parameters_cell(ROOT / "notebooks" / notebook)
    for key, value in INTERACTIVE.items():
        if key in own:
            assert own[key] == value, f"{notebook}: {key} defaults to {own[key]!r}, not {value!r}"
    assert any(k in own for k in pipeline.OUTPUT_PARAMETERS)
    first_markdown = next(c for c in read(notebook).cells if c.cell_type == "markdown")
    assert "Where it reads and writes" in first_markdown.source and "build/interactive/" in first_markdown.source


@pytest.mark.parametrize("notebook", NOTEBOOKS)
def test_notebook_validates_its_parameters_right_after_them(notebook):
    cell = read(notebook).cells[1]
    assert cell.cell_type == "code" and f'validate("{notebook}", globals())' in cell.source


@pytest.mark.parametrize("notebook", NOTEBOOKS)
def test_notebooks_use_the_project_kernel_and_store_no_outputs(notebook):
    nb = read(notebook)
    assert nb.metadata["kernelspec"]["name"] == execute.KERNEL_NAME
    for cell in nb.cells:
        assert not cell.get("outputs"), f"{notebook} stores outputs in notebooks/ (executed copies go elsewhere)"


def test_scratch_and_quick_profiles_never_write_the_committed_artifacts():
    for profile in ("quick", "scratch"):
        for key in ("input_dir", "data_dir", "results_dir", "notebook_dir", "readme"):
            assert PROFILE_DIRS[profile][key].startswith(f"build/{profile}/")


def test_kernel_runs_this_interpreter():
    name = execute.ensure_kernel()
    spec = KernelSpecManager().get_kernel_spec(name)
    assert spec.argv[0] == sys.executable


# ----------------------------------------------------------------------------- clear, early errors


def test_only_accepts_numbers_and_stems_in_pipeline_order():
    assert pipeline.select(["03", "01_data_collection"]) == ["01_data_collection.ipynb", "03_policy_gan.ipynb"]
    assert pipeline.select(None) == NOTEBOOKS


@pytest.mark.parametrize("only", [["02_reward_gam"], ["99"], []])
def test_bad_only_lists_the_valid_names(only):
    with pytest.raises(stages.PipelineError) as err:
        pipeline.select(only)
    assert all(nb in str(err.value) for nb in NOTEBOOKS)


@pytest.mark.slow  # a subprocess
def test_misspelled_only_on_the_command_line_fails_before_running(tmp_path):
    result = run_cli("--profile", "quick", "--only", "02_reward_gam")
    assert result.returncode == 2
    assert "no notebook '02_reward_gam' (did you mean 02_reward_gan" in result.stderr
    assert "valid names: 01_data_collection.ipynb" in result.stderr and "[quick]" not in result.stdout


@pytest.mark.slow  # a subprocess
def test_empty_only_on_the_command_line_lists_the_names():
    result = run_cli("--profile", "quick", "--only")
    assert result.returncode == 2 and "--only needs at least one notebook name; valid names:" in result.stderr


@pytest.mark.slow  # a subprocess
def test_unknown_parameter_is_an_error():
    result = run_cli("--profile", "scratch", "--only", "04", "-p", "n_episode", "5")
    assert result.returncode == 2
    assert "-p n_episode: no selected notebook has a parameter 'n_episode'" in result.stderr
    assert "n_episodes" in result.stderr  # the names it does have


@pytest.mark.slow  # a subprocess
def test_bad_parameter_value_is_refused_before_running():
    result = run_cli("--profile", "scratch", "--only", "04", "-p", "n_episodes", "-3")
    assert result.returncode == 2
    assert result.stderr.strip() == (
        "pipeline: error: n_episodes = -3 is not allowed in 04_reward_warm_start.ipynb: "
        "n_episodes must be a whole number >= 1"
    )


def test_paper_profile_refuses_changed_parameters():
    with pytest.raises(stages.PipelineError, match="not allowed with --profile paper"):
        pipeline.plan("paper", ["04"], {"n_episodes": 5})


def test_quick_profile_refuses_changed_parameters():
    # its outputs are what the figures check and nbval compare with the committed references
    with pytest.raises(stages.PipelineError, match="not allowed with --profile quick"):
        pipeline.plan("quick", ["04"], {"n_episodes": 5})


def test_parameter_overrides_reach_only_notebooks_that_have_them():
    stages = dict(pipeline.plan("scratch", None, {"seed": 7, "tasks_per_edge": 3}))
    assert stages["01_data_collection.ipynb"]["tasks_per_edge"] == 3
    assert "tasks_per_edge" not in stages["02_reward_gan.ipynb"]
    assert all(v["seed"] == 7 for v in stages.values())


def test_values_on_the_command_line_are_python_literals():
    assert pipeline.parse_value("3") == 3 and pipeline.parse_value("1e-4") == 1e-4
    assert pipeline.parse_value('["dissertation"]') == ["dissertation"] and pipeline.parse_value("data") == "data"


def test_unfinished_cells_are_found():
    nb = nbformat.v4.new_notebook(
        cells=[
            nbformat.v4.new_code_cell("a = 1"),
            nbformat.v4.new_code_cell("b = 2"),
            nbformat.v4.new_markdown_cell("text"),
            nbformat.v4.new_code_cell(""),
        ]
    )
    for cell in nb.cells[:2]:
        cell.metadata["papermill"] = {"status": "completed"}
    nb.cells[0].execution_count = 1  # the second never ran, though papermill calls it completed
    assert execute.unfinished_cells(nb) == [1]


# ----------------------------------------------------------------------------- the README


def test_readme_sections_are_written_between_markers_only():
    text = f"intro\n{report.START}\nold\n{report.END}\noutro\n"
    new = report.replace_between_markers(text, "new body")
    assert new == f"intro\n{report.START}\nnew body\n{report.END}\noutro\n"
    with pytest.raises(stages.PipelineError, match="markers"):
        report.replace_between_markers("no markers", "x")


def test_readme_is_what_the_committed_results_give():
    readme = (ROOT / "README.md").read_text()
    assert readme == report.assembled(readme, ROOT / "results"), (
        "README.md is stale: run .venv/bin/python -m helpers.run.readme and commit it"
    )


def test_readme_links_each_stage_findings_and_tables(tmp_path):
    (tmp_path / "05_findings.md").write_text("<!-- provenance -->\n- a sentence\n")
    (tmp_path / "05_tables.md").write_text("<!-- provenance -->\n# tables\n")
    text = report.results_markdown(tmp_path)
    assert f"[05_findings.md]({tmp_path.name}/05_findings.md) | [05_tables.md]({tmp_path.name}/05_tables.md)" in text
    assert text.count("not produced yet") == 2 * (len(stages.NOTEBOOKS) - 1) + len(stages.NOTEBOOKS)


def front(tmp_path, template):
    (tmp_path / "t.md").write_text(template)
    pd.DataFrame(
        {
            "setting": ["a", "b"],
            "arm": ["gan", "gan"],
            "estimate": [0.012, -0.057],
            "low": [-0.012, -0.091],
            "high": [0.037, -0.023],
            "verdict": ["undetected", "lower"],
        }
    ).to_csv(tmp_path / "05_claims.csv", index=False)
    return report.front_markdown(tmp_path, tmp_path / "t.md")


def test_front_page_keys_are_filled_from_the_tables(tmp_path):
    assert (
        front(
            tmp_path,
            "gan {{05_claims | setting=b; arm=gan | ci | +.1fpts}} points, {{05_claims | setting=b | verdict | }}, "
            "±{{05_claims | setting=a | bound | .1fpts}}",
        )
        == "gan -5.7 [-9.1, -2.3] points, lower, ±3.7"
    )
    assert front(tmp_path, "| {{05_claims \\| setting=a \\| estimate \\| .3f}} |") == "| 0.012 |"  # inside a table


@pytest.mark.parametrize(
    "key, message",
    [
        ("05_claims | arm=gan | ci | .1f", "selects 2 rows"),
        ("05_claims | seed=1 | ci | .1f", "no column 'seed'"),
        ("05_claims | setting=a | p | .1f", "no column 'p'"),
        ("05_claims | setting=a", "is not 'table | filters | column | format'"),
    ],
)
def test_a_front_page_key_that_selects_no_single_value_is_a_one_line_error(tmp_path, key, message):
    with pytest.raises(stages.PipelineError, match=re.escape(message)):
        front(tmp_path, "{{" + key + "}}")


def test_a_changed_table_makes_the_front_page_stale(tmp_path):
    readme = f"x\n{report.FRONT_START}\n{report.FRONT_END}\n{report.START}\n{report.END}\n"
    front(tmp_path, "{{05_claims | setting=b | estimate | .3f}}")
    fresh = report.assembled(readme, tmp_path, tmp_path / "t.md")
    assert "-0.057" in fresh
    pd.read_csv(tmp_path / "05_claims.csv").assign(estimate=[0.012, -0.06]).to_csv(
        tmp_path / "05_claims.csv", index=False
    )
    assert report.assembled(fresh, tmp_path, tmp_path / "t.md") != fresh


def test_readme_front_page_is_short_and_shows_its_figures():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 250 and len(readme.split()) <= 3000
    assert max(map(len, readme.splitlines())) <= 300
    figures = re.findall(r"!\[[^]]*\]\(([^)]+\.png)\)", readme)
    assert len(figures) >= 3 and all((ROOT / f).exists() for f in figures), figures


def test_frame_markdown_flattens_two_level_columns():
    frame = pd.concat({"ours": pd.DataFrame({"a": [0.5]}), "theirs": pd.DataFrame({"a": [1.0]})}, axis=1)
    md = markdown.frame_markdown(frame)
    assert md.splitlines()[0] == "| | ours / a | theirs / a |"
    assert md.splitlines()[2] == "| 0 | 0.50 | 1.00 |"


def test_frame_markdown_prints_counts_as_integers():
    frame = pd.DataFrame({"a": [100.0, 0.25]}, index=["count", "mean"])
    assert markdown.frame_markdown(frame).splitlines()[2:] == ["| count | 100 |", "| mean | 0.25 |"]


def test_timings_carry_this_machines_core_count(tmp_path):
    dirs = dict(results_dir=str(tmp_path))
    pipeline.write_timings("quick", {"01_data_collection.ipynb": 7.0}, dirs)
    saved = json.loads((tmp_path / "pipeline_timings.json").read_text())
    assert saved == {"cpu_count": os.cpu_count(), "seconds": {"01_data_collection.ipynb": 7.0}}
    heading = report.results_markdown(tmp_path)
    assert f"{os.cpu_count()}-core machine" in heading
    (tmp_path / "pipeline_timings.json").write_text(json.dumps({"cpu_count": 64, "seconds": {"x": 1.0}}))
    assert "64-core machine" in report.results_markdown(tmp_path)


def test_missing_upstream_artifact_stops_the_run_before_it_starts(tmp_path):
    dirs = {**PROFILE_DIRS["scratch"], "input_dir": str(tmp_path), "data_dir": str(tmp_path)}
    with pytest.raises(stages.PipelineError, match="05_a2c_warm_start.ipynb: missing artifact .*tasks.npz: it is made"):
        pipeline.plan("scratch", ["05"], dirs=dirs)
    assert len(pipeline.plan("scratch", ["01", "03", "05"], dirs=dirs)) == 3  # made earlier in the same run


# a finished quick run of the stages notebook 07 reads (01, 03, 06), as stand-ins: no notebook runs
UPSTREAM_OF_07 = ("01_data_collection.ipynb", "03_policy_gan.ipynb", "06_conditional_generators.ipynb")
INPUTS_OF_07 = (
    "tasks.npz",
    "models/policy_generator.keras",
    "models/policy_discriminator.keras",
    "models/conditional/cgan_160.keras",
    "models/conditional/cgan_160_discriminator.keras",
    "models/conditional/in_use_160.csv",
    "models/conditional_data/tasks_160.npz",
)


def stand_in_artifact(path, content="weights"):
    """A file that passes the pipeline's input check: a zip holding config.json for .keras/.npz, else text."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix in (".keras", ".npz"):
        with zipfile.ZipFile(path, "w") as archive:
            archive.writestr("config.json", content)
    else:
        path.write_text(content)


def record_run(stage, notebook_dir, dirs):
    """The executed notebook a finished run of ``stage`` leaves in ``dirs["notebook_dir"]``: its cells, the
    parameters papermill injected and the fingerprints of what it wrote (as execute.run_stage records them)."""
    values = pipeline.resolved_parameters(stage, "quick", notebook_dir=notebook_dir, dirs=dirs)
    nb = nbformat.read(str(notebook_dir / stage), as_version=4)
    nb.metadata["papermill"] = {"parameters": pipeline.parameters(stage, "quick", notebook_dir=notebook_dir, dirs=dirs)}
    nb.metadata["pipeline"] = dict(status="completed", inputs={}, outputs=fingerprints(stage, values, "outputs"))
    nbformat.write(nb, str(ROOT / dirs["notebook_dir"] / stage))


@pytest.fixture
def quick_run(tmp_path):
    """(notebook folder, quick folders, plan under quick) after a finished quick run of 01, 03 and 06 in tmp_path."""
    source = tmp_path / "notebooks"
    shutil.copytree(ROOT / "notebooks", source)
    dirs = {**PROFILE_DIRS["quick"], **{k: str(tmp_path / k) for k in ("data_dir", "results_dir", "notebook_dir")}}
    dirs["input_dir"] = dirs["data_dir"]
    (tmp_path / "notebook_dir").mkdir()
    for name in INPUTS_OF_07:
        stand_in_artifact(tmp_path / "data_dir" / name)
    for stage in UPSTREAM_OF_07:
        record_run(stage, source, dirs)
    plan = partial(pipeline.plan, "quick", notebook_dir=source, dirs=dirs)
    assert [nb for nb, _ in plan(["07"])] == ["07_generators_in_use.ipynb"]  # each input as its stage's run wrote it
    return source, dirs, plan


def test_a_partial_quick_run_refuses_artifacts_of_an_upstream_notebook_that_changed(quick_run, capsys):
    source, dirs, plan = quick_run
    nb = nbformat.read(str(source / UPSTREAM_OF_07[2]), as_version=4)
    nb.cells[-1].source += "\nprint()"  # its last cell
    nbformat.write(nb, str(source / UPSTREAM_OF_07[2]))
    stale = (
        r"07_generators_in_use.ipynb: stale artifact \S+/cgan_160.keras: made by an earlier version of "
        r"\S+/06_conditional_generators.ipynb \(1 of its \d+ code cells differ\); rerun that stage first: "
        r".venv/bin/python -m helpers.run.pipeline --profile quick --from 06 \(or make refresh-references STAGE=06\)$"
    )
    with pytest.raises(stages.PipelineError, match=stale):
        plan(["07"])
    assert len(plan(pipeline.downstream("06"))) == 3  # --from 06: 06 runs first, then 07 and 09 read what it wrote
    with pytest.raises(SystemExit):
        pipeline.main(["--profile", "quick", "--only", "07"], notebook_dir=source, dirs=dirs)
    err = capsys.readouterr().err
    assert err.startswith("pipeline: error: 07_generators_in_use.ipynb: stale artifact") and err.count("\n") == 1, err


def test_a_partial_quick_run_refuses_an_artifact_its_stage_s_last_run_did_not_write(quick_run, tmp_path):
    source, dirs, plan = quick_run
    stand_in_artifact(tmp_path / "data_dir" / "models" / "policy_generator.keras", "other weights")
    with pytest.raises(
        stages.PipelineError,
        match=r"stale artifact \S+/policy_generator.keras: not the file "
        r"\S+/03_policy_gan.ipynb records writing",
    ):
        plan(["07"])
    record_run(UPSTREAM_OF_07[1], source, dirs)  # 03 ran again and wrote it
    plan(["07"])
    (tmp_path / "notebook_dir" / UPSTREAM_OF_07[1]).unlink()
    with pytest.raises(
        stages.PipelineError,
        match=r"stale artifact \S+/policy_generator.keras: no executed "
        r"\S+/03_policy_gan.ipynb records making it",
    ):
        plan(["07"])


def test_a_partial_quick_run_refuses_artifacts_made_with_other_quick_parameters(quick_run):
    _, _, plan = quick_run
    changed = {
        **stages.NOTEBOOKS,
        UPSTREAM_OF_07[2]: {"quick": {**stages.NOTEBOOKS[UPSTREAM_OF_07[2]]["quick"], "n_boot": 300}},
    }
    with pytest.raises(
        stages.PipelineError,
        match=r"stale artifact \S+/cgan_160.keras: made by \S+/06_conditional_"
        r"generators.ipynb with other parameters than --profile quick",
    ):
        plan(["07"], registry=changed)


def test_resume_skips_only_a_stage_whose_executed_copy_vouches_for_it_at_this_code(quick_run, tmp_path, monkeypatch):
    source, dirs, _ = quick_run
    stage, sha = UPSTREAM_OF_07[1], "a" * 40  # 03: reads tasks.npz, writes the policy GAN
    executed = ROOT / dirs["notebook_dir"] / stage
    nb = nbformat.read(str(executed), as_version=4)
    values = pipeline.resolved_parameters(stage, "quick", notebook_dir=source, dirs=dirs)
    nb.metadata["pipeline"].update(commit=sha, uncommitted=[], inputs=fingerprints(stage, values, "inputs"))
    nbformat.write(nb, str(executed))
    injected = pipeline.parameters(stage, "quick", notebook_dir=source, dirs=dirs)
    done = partial(pipeline.already_run, stage, injected, source, dirs)
    monkeypatch.setattr(pipeline, "commit", lambda: (sha, []))
    assert "of this code (aaaaaaa)" in done()
    assert pipeline.run("quick", [stage], notebook_dir=source, dirs=dirs, resume=True) == {}  # nothing ran
    assert pipeline.already_run(stage, {**injected, "seed": 7}, source, dirs) is None  # other parameters
    monkeypatch.setattr(pipeline, "commit", lambda: (sha, ["helpers/env/rewards.py"]))
    assert done() is None  # code beside the commit
    monkeypatch.setattr(pipeline, "commit", lambda: ("b" * 40, []))
    assert done() is None  # another commit, not known to have the same code
    monkeypatch.setattr(pipeline, "same_code", lambda a, b: {a, b} <= {sha, "b" * 40})
    assert done()  # another commit of the same code: only the record was committed since
    monkeypatch.setattr(pipeline, "commit", lambda: (sha, []))
    stand_in_artifact(tmp_path / "data_dir" / "tasks.npz", "other tasks")
    assert done() is None  # an input is not the file it read
    nb.metadata["pipeline"]["inputs"] = fingerprints(stage, values, "inputs")
    nbformat.write(nb, str(executed))
    assert done()
    stand_in_artifact(tmp_path / "data_dir" / "models" / "policy_generator.keras", "other weights")
    assert done() is None  # an output is not the file it wrote


def test_two_commits_have_the_same_code_when_only_the_record_differs(tmp_path, monkeypatch):
    def git(*args):
        return subprocess.run(
            ["git", "-c", "user.name=t", "-c", "user.email=t@t", *args],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()

    def committed(path, text):
        (tmp_path / path).parent.mkdir(exist_ok=True)
        (tmp_path / path).write_text(text)
        git("add", "-A")
        git("commit", "-qm", path)
        return git("rev-parse", "HEAD")

    git("init", "-q")
    first = committed("helpers/x.py", "code")
    record = committed("results/01_findings.md", "a finding")
    code = committed("helpers/x.py", "other code")
    monkeypatch.setattr(provenance, "ROOT", tmp_path)
    assert provenance.same_code(first, record) and provenance.same_code(record, record)
    assert not provenance.same_code(first, code) and not provenance.same_code(record, code)
    assert not provenance.same_code(first, "f" * 40) and not provenance.same_code(None, first)


def test_the_front_page_says_in_one_phrase_whether_all_stages_ran_from_one_code_on_one_machine(monkeypatch):
    monkeypatch.setattr(report, "same_code", lambda a, b: a[0] == b[0])  # commits "a…" share one code
    run = dict(commit="a" * 40, uncommitted=[], cpu="AMD EPYC", cores=2)
    record_committed = dict(run, commit="a" + "b" * 39)
    assert report.where_all_ran([run, record_committed]) == "all from the code of aaaaaaa on AMD EPYC, 2 cores"
    assert report.where_all_ran([run, dict(run, commit="c" * 40)]).startswith(
        "from 2 versions of the code on 1 machine,"
    )
    assert report.where_all_ran([run, dict(run, cpu="Intel Xeon")]).startswith(
        "from 1 version of the code on 2 machines"
    )
    assert report.where_all_ran([run, dict(run, uncommitted=["x.py"])]).endswith("not committed or not recorded")
    assert report.where_all_ran([run, {}]).endswith("not committed or not recorded")
    assert report.where_all_ran([{}, {}]) == "whose executed copies record no commit"


def test_a_run_records_its_commit_and_cpu_in_a_few_words():
    record = provenance.provenance()
    assert record["cores"] == os.cpu_count() and record["cpu"]
    assert provenance.describe(dict(commit="0123456789" * 4, uncommitted=[], cpu="AMD EPYC", cores=2)) == (
        "0123456 on AMD EPYC, 2 cores"
    )
    assert "+2 uncommitted files" in provenance.describe(dict(record, commit="f" * 40, uncommitted=["a", "b"]))
    assert provenance.describe({}) == "not recorded"


def test_every_module_is_on_the_map():
    """The README names every subpackage of helpers/, and each package's docstring names its modules
    and subpackages."""
    import importlib

    readme = (ROOT / "README.md").read_text()
    for init in sorted((ROOT / "helpers").rglob("__init__.py")):
        package = init.parent
        name = ".".join(package.relative_to(ROOT).parts)
        if package.parent == ROOT / "helpers":
            assert f"`{package.relative_to(ROOT).as_posix()}/`" in readme, f"README's layout lacks {name}"
        doc = importlib.import_module(name).__doc__ or ""
        children = [p.stem for p in package.glob("*.py") if p.name != "__init__.py"] + [
            p.name for p in package.iterdir() if (p / "__init__.py").exists()
        ]
        missing = [c for c in children if f"``{c}``" not in doc]
        assert not missing, f"the docstring of {name} does not name {missing}"


def test_readme_is_self_contained():
    readme = (ROOT / "README.md").read_text()
    assert "../shared" not in readme, "a clone of this repository alone has no ../shared/"
    assert "https://github.com/pjcv89/msc_dissertation" in readme and "Pablo de Jesús Campos Viana" in readme


@pytest.mark.parametrize("notebook", NOTEBOOKS)
def test_committed_results_were_made_from_the_committed_artifacts(notebook):
    from helpers.run.reshape import followed, ledger

    if not (ROOT / "results" / notebook).exists():
        pytest.skip(f"results/{notebook} not produced at paper scale yet (make reproduce); the README says so")
    meta = nbformat.read(str(ROOT / "results" / notebook), as_version=4).metadata.get("pipeline")
    if meta is None:
        pytest.skip(f"results/{notebook} predates the recorded artifact fingerprints; `make reproduce` records them")
    assert meta["status"] == "completed" and meta["outputs"], f"results/{notebook} records no outputs"
    reshaped = ledger()
    for path, recorded in {**meta["inputs"], **meta["outputs"]}.items():
        assert (ROOT / path).exists() and followed(recorded, path, reshaped), (
            f"{path} changed after results/{notebook} was made: rerun it with "
            f".venv/bin/python -m helpers.run.pipeline --profile paper --only {notebook} (and the stages after it)"
        )


def test_a_finished_stage_records_what_it_read_and_wrote():
    nb = nbformat.read(str(reference_dir() / "02_reward_gan.ipynb"), as_version=4)
    meta = nb.metadata["pipeline"]
    assert len(meta["commit"]) == 40 and meta["cpu"] and meta["cores"] >= 1 and meta["seconds"] > 0  # where it ran
    assert list(meta["inputs"]) == ["build/quick/data/tasks.npz"]
    assert sorted(meta["outputs"]) == [
        "build/quick/data/models/reward_gan_history.csv",
        "build/quick/data/models/reward_generator.keras",
        "build/quick/data/models/reward_generators.csv",
        "build/quick/results/02_reward_gan_metrics.csv",
        "build/quick/results/02_reward_gan_seeds.csv",
    ]


def test_from_runs_a_stage_and_every_stage_that_reads_its_artifacts():
    assert pipeline.downstream("05") == ["05_a2c_warm_start.ipynb"]
    assert pipeline.downstream("06") == [
        "06_conditional_generators.ipynb",
        "07_generators_in_use.ipynb",
        "09_warm_start_channels.ipynb",
    ]  # 07 and 09 read 06's generators
    assert pipeline.downstream("02") == ["02_reward_gan.ipynb", "04_reward_warm_start.ipynb", "08_sweeps.ipynb"]
    assert pipeline.downstream("01") == [
        nb for nb in stages.NOTEBOOKS if nb not in ("10_harder_world.ipynb", "11_harder_warm_starts.ipynb")
    ]  # 10 reads no file, and 11 reads only 10's
    assert pipeline.downstream("10") == ["10_harder_world.ipynb", "11_harder_warm_starts.ipynb"]
    with pytest.raises(stages.PipelineError, match="--from: no notebook '99'"):
        pipeline.downstream("99")


def test_a_notebook_without_exactly_one_tagged_cell_is_a_one_line_error(tmp_path):
    import nbformat

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1")])
    path = tmp_path / "09_none.ipynb"
    nbformat.write(nb, str(path))
    with pytest.raises(stages.PipelineError, match=r"needs exactly one cell tagged 'findings' \(has 0\)"):
        stages.tagged_source(path, "findings")
    with pytest.raises(stages.PipelineError, match=r"needs exactly one cell tagged 'parameters' \(has 0\)"):
        stages.parameters_cell(path)
