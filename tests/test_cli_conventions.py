"""The command line behaves like its peers: config values checked as the options are, Choice options, -h, clean
metavars, full short help lines, results on stdout and messages on stderr, --json always one JSON document, no
progress line before an error, progress on long steps, -o wherever --out is."""

import json
import re
from pathlib import Path

import pytest
from run_fixture import FixtureSpec, build_run
from typer.testing import CliRunner

from pgv.cli.app import COMMANDS, app, load_command
from pgv.perceptibility.params import MASK_GROWTHS, RULES, TASKS

runner = CliRunner()
SMALL = FixtureSpec(frames_per_segment=5, width=160, height=120, n_blobs=300)
SAMPLE = Path(__file__).resolve().parents[1] / "sample_data" / "reef_approach.mp4"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return build_run(tmp_path_factory.mktemp("conventions") / "run", spec=SMALL)


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def stderr_lines(result):
    return [line for line in result.stderr.splitlines() if line.strip()]


# ----------------------------------------------------------------------------------------------- config files


@pytest.mark.parametrize(("command", "text", "named"), [
    ("analyze", "[analyse]\nfoas = 3\n", "unknown table [analyse]"),
    ("analyze", "fooas = 3\n", "unknown option(s) fooas"),
    ("analyze", "foas = 3.7\n", "foas = 3.7 must be an integer"),
    ("analyze", 'foas = "ten"\n', 'foas = "ten" must be an integer'),
    ("analyze", "[analyze]\nfoas = true\n", "foas = true must be an integer"),
    ("analyze", '[analyze]\nrule = "pape"\n', 'rule = "pape" must be one of paper, contribution, individual'),
    ("analyze", 'task = "spin"\n', 'task = "spin" must be one of rot2, yaw, full6'),
    ("analyze", "hfov = \"wide\"\n", 'hfov = "wide" must be a number'),
    ("analyze", "overlay = 1\n", "overlay = 1 must be true or false"),
    ("analyze", 'pitch_kp = "x"\n', 'pitch_kp = "x" must be a number'),
    ("analyze", "segments = 3\n", "segments = 3 must be a string"),
    ("batch", "[batch]\njobs = 1.5\n", "jobs = 1.5 must be an integer"),
    ("batch", '[batch]\npattern = ["*.mp4", 3]\n', 'pattern = ["*.mp4", 3] must be a string or a list of them'),
    ("batch", '[batch]\ngrowth = "fast"\n', 'growth = "fast" must be one of step, linear'),
])
def test_every_config_mistake_is_a_usage_error_naming_the_key_and_the_file(tmp_path, command, text, named):
    config = tmp_path / "pgv.toml"
    config.write_text(text, encoding="utf-8")
    target = ["-o", tmp_path / "out"] if command == "batch" else ["-o", tmp_path / "run"]
    result = invoke(command, SAMPLE if command == "analyze" else SAMPLE.parent, *target, "--config", config)
    assert result.exit_code == 2, result.output
    lines = stderr_lines(result)
    assert len(lines) == 1 and f"config file {config}" in lines[0] and named in lines[0], lines
    assert not (tmp_path / "run").exists() and not (tmp_path / "out").exists()


def test_good_config_values_are_taken(tmp_path):
    config = tmp_path / "pgv.toml"
    config.write_text('hfov = 100\n[analyze]\nfoas = 6\nrule = "paper"\noverlay = false\nend = 4\n', encoding="utf-8")
    result = invoke("analyze", SAMPLE, "-o", tmp_path / "run", "--config", config, "-q", "--json")
    assert result.exit_code == 0, result.output
    manifest = json.loads((tmp_path / "run" / "run.json").read_text())
    assert manifest["parameters"]["rule"] == "paper" and manifest["parameters"]["tracking"]["n_foas"] == 6
    assert manifest["parameters"]["hfov_deg"] == 100 and manifest["counts"]["frames_analyzed"] == 4


# ----------------------------------------------------------------------------------------------------- help


@pytest.mark.parametrize("command", list(COMMANDS))
def test_every_command_answers_dash_h_with_clean_metavars(command):
    result = invoke(command, "-h")
    assert result.exit_code == 0, result.output
    text = result.stdout
    assert text.startswith(f"Usage: pgv {command} [OPTIONS]")
    for ugly in ("<list[", "<str>", "<int>", "<float>", "<path>", "<bool>", "{", "}"):
        assert ugly not in text, (command, ugly)


def test_arguments_read_video_run_and_truth():
    assert invoke("analyze", "-h").stdout.splitlines()[0] == "Usage: pgv analyze [OPTIONS] VIDEO..."
    assert invoke("plot", "-h").stdout.splitlines()[0] == "Usage: pgv plot [OPTIONS] RUN..."
    assert invoke("evaluate", "-h").stdout.splitlines()[0] == "Usage: pgv evaluate [OPTIONS] RUN [TRUTH]"
    assert invoke("export", "-h").stdout.splitlines()[0] == "Usage: pgv export [OPTIONS] RUN..."
    assert "--foas INTEGER" in invoke("analyze", "-h").stdout
    assert "-o, --out PATH" in invoke("analyze", "-h").stdout


def test_the_listing_has_every_command_s_full_line():
    listing = " ".join(invoke("--help").stdout.split())
    for name, (_, line) in COMMANDS.items():
        assert f"{name} {' '.join(line.split())}" in listing


@pytest.mark.parametrize(("command", "option", "values"), [
    ("analyze", "--rule", RULES), ("analyze", "--task", TASKS), ("analyze", "--growth", MASK_GROWTHS),
    ("batch", "--rule", RULES), ("batch", "--growth", MASK_GROWTHS), ("evaluate", "--task", TASKS),
    ("export", "--format", ("viame", "mot", "parquet")),
])
def test_choice_options_list_their_values_and_refuse_others_naming_the_option(tmp_path, command, option, values):
    help_text = invoke(command, "-h").stdout
    assert f"{option} [{'|'.join(values)}]" in help_text
    params = {p.name: p for p in load_command(command).params}
    param = next(p for p in params.values() if option in p.opts)
    assert [c.value for c in param.shell_complete(None, values[0][:2])] == [v for v in values if v.startswith(
        values[0][:2])]  # completion completes them
    args = {"analyze": [SAMPLE], "batch": [SAMPLE.parent, "-o", tmp_path], "evaluate": [tmp_path, tmp_path],
            "export": [tmp_path]}[command]
    result = invoke(command, *args, option, "nope")
    assert result.exit_code == 2
    (line,) = stderr_lines(result)
    assert line.startswith("pgv: usage error:") and f"'{option}'" in line and "'nope' is not one of" in line


@pytest.mark.parametrize("command", list(COMMANDS))
def test_dash_o_wherever_there_is_dash_dash_out(command):
    for param in load_command(command).params:
        if "--out" in getattr(param, "opts", []):
            assert "-o" in param.opts, command


def test_evaluate_horizon_is_a_proper_long_option_and_k_a_hidden_alias():
    text = invoke("evaluate", "-h").stdout
    assert "--horizon FRAMES" in text and "--k" not in text
    options = {o for p in load_command("evaluate").params for o in p.opts}
    assert {"--horizon", "--k"} <= options


# ------------------------------------------------------------------------------------------ stdout and stderr


def test_a_failing_video_gives_one_error_line_and_no_progress_line(tmp_path):
    result = invoke("analyze", tmp_path / "nope.mp4", "-o", tmp_path / "run")
    assert result.exit_code == 1 and result.stdout == ""
    assert stderr_lines(result) == [f"pgv: error: video not found: {tmp_path / 'nope.mp4'}"]


def test_json_is_always_one_document_even_when_the_command_fails(tmp_path, run_dir):
    cases = [
        (["analyze", tmp_path / "nope.mp4", "--json"], 1),               # the video fails
        (["analyze", SAMPLE, "--rule", "pape", "--json"], 2),           # a usage error
        (["plot", tmp_path / "nope", "--json"], 1),
        (["export", tmp_path / "nope", "-f", "mot", "--json"], 1),
        (["report", tmp_path / "nope", "--json"], 1),
        (["evaluate", run_dir, tmp_path / "no.truth.json", "--json"], 1),
        (["batch", "--json", "-o", tmp_path / "out"], 2),              # no archive given
    ]
    for args, code in cases:
        result = invoke(*args)
        assert result.exit_code == code, (args, result.output)
        document = json.loads(result.stdout)  # exactly one JSON document
        assert isinstance(document, dict), args
        text = json.dumps(document)
        assert "error" in text, args
        assert len(stderr_lines(result)) == 1 and stderr_lines(result)[0].startswith("pgv: ")


def test_analyze_json_for_a_failed_video_lists_it(tmp_path):
    result = invoke("analyze", tmp_path / "nope.mp4", "--json", "-o", tmp_path / "run")
    (entry,) = json.loads(result.stdout)["runs"]
    assert entry["status"] == "failed" and "video not found" in entry["error"]


def test_results_on_stdout_progress_and_summaries_on_stderr(run_dir, tmp_path):
    result = invoke("plot", run_dir, "--segments", "1")
    assert result.exit_code == 0 and result.stdout == ""
    assert re.search(r"^plot run  7/7 figures", result.stderr, re.M)  # progress on the long step
    assert f"{run_dir}: 7 figures" in result.stderr
    result = invoke("export", run_dir, "-f", "viame", "-o", tmp_path / "t.csv")
    assert result.exit_code == 0 and result.stdout == f"{tmp_path / 't.csv'}\n" and result.stderr == ""
    second = build_run(tmp_path / "second", spec=SMALL)
    result = invoke("export", run_dir, second, "-f", "parquet", "-o", tmp_path / "pq")
    assert result.exit_code == 0 and "export parquet  2/2 runs" in result.stderr
    assert len(result.stdout.splitlines()) == 6
    result = invoke("report", run_dir, "--no-figures", "-q")
    assert result.stdout == f"{run_dir / 'report.html'}\n" and result.stderr == ""
