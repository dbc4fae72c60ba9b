"""`locoman export` and `locoman report` as an operator runs them on a plan file written as
`locoman plan --output` writes one: the bag reads back with the mcap reader and the ROS 2
decoder, the report and its figures are written; bad input ends with its exit code and
one line, and leaves no file."""

from __future__ import annotations

import subprocess

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from ros_harness import ROOT

from locoman_common.state import ContactState
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.model.scene import load_scene
from locoman_planner.ros.exit_codes import BAD_INPUT, NO_SERVER, PLANNED

LOCOMAN = str(ROOT / "install" / "locoman_planner" / "lib" / "locoman_planner" / "locoman")


def locoman(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([LOCOMAN, *args], capture_output=True, text=True, timeout=180,
                          cwd=ROOT)


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    """MIRROR's L6 (one walking step), planned offline and written as `locoman plan
    --output` writes it."""
    from locoman_planner.ros.conversions import graph_msg, plan_msg
    from locoman_planner.ros.fields import to_data
    from locoman_planner.ros.output_files import write_plan

    scene = load_scene(ROOT / "config" / "scenes" / "mirror_telescope.yaml")
    goal = TaskGoal(1, ContactState.initial(scene), target_support="backplane/pp1m1", seed=1,
                    include_graph=True)
    result = TaskPlanner(scene, TaskOptions()).plan(goal, Progress(60))
    assert result.ok, result.message
    data = to_data(plan_msg(scene, result.value.plan))
    path = tmp_path_factory.mktemp("plan") / "L6_plan.yaml"
    write_plan(data, str(path))
    write_plan(to_data(graph_msg(result.value.graph)), str(path.with_name("L6_graph.yaml")))
    return path, data


def test_export_writes_a_bag_that_reads_back(plan_file, tmp_path):
    path, data = plan_file
    out = tmp_path / "L6.mcap"
    run = locoman("export", str(path), "--mcap", str(out))
    assert run.returncode == PLANNED, run.stderr
    assert str(out) in run.stdout and "Traceback" not in run.stderr
    with open(out, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        states = [(m, d) for _, c, m, d in reader.iter_decoded_messages()
                  if c.topic == "/joint_states"]
    counts = {c.topic: summary.statistics.channel_message_counts[i]
              for i, c in summary.channels.items()}
    points = data["trajectory"]["points"]
    assert counts["/joint_states"] == counts["/tf"] == len(points)
    assert counts["/locoman/latch_events"] == len(data["latch_commands"])
    assert counts["/tf_static"] == counts["/robot_description"] == 1
    names = data["trajectory"]["joint_names"]
    for (message, state), point in zip(states, points):
        order = [list(state.name).index(n) for n in names]
        assert [state.position[i] for i in order] == point["positions"]
    assert states[-1][0].log_time == points[-1]["time_from_start"]["sec"] * 10 ** 9 \
        + points[-1]["time_from_start"]["nanosec"]


@pytest.mark.parametrize("target", ["no_such_dir/plan.mcap", "plan.bag"])
def test_export_to_a_bad_path_says_so_and_writes_nothing(plan_file, tmp_path, target):
    path, _ = plan_file
    run = locoman("export", str(path), "--mcap", str(tmp_path / target))
    assert run.returncode == BAD_INPUT
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "--mcap" in lines[0], run.stderr
    assert list(tmp_path.iterdir()) == []


def test_export_of_a_file_that_is_no_plan_says_so(tmp_path):
    bad = tmp_path / "not_a_plan.yaml"
    bad.write_text("robot: mosar_wm\n")
    run = locoman("export", str(bad), "--mcap", str(tmp_path / "out.mcap"))
    assert run.returncode == BAD_INPUT
    assert len(run.stderr.strip().splitlines()) == 1 and "Traceback" not in run.stderr
    assert not (tmp_path / "out.mcap").exists()


@pytest.mark.slow
def test_report_writes_the_html_and_the_figures(plan_file, tmp_path):
    path, _ = plan_file
    html, figures = tmp_path / "L6.html", tmp_path / "figures"
    run = locoman("report", str(path), "--graph", str(path.with_name("L6_graph.yaml")),
                  "--html", str(html), "--png-dir", str(figures))
    assert run.returncode == PLANNED, run.stderr
    assert f"wrote {html}" in run.stdout and "Traceback" not in run.stderr
    text = html.read_text()
    assert "window.locomanReport" in text and "backplane/pp1m1" in text
    assert sorted(p.name for p in figures.iterdir()) == [
        "graph.png", "joints_acceleration.png", "joints_torque.png", "joints_velocity.png",
        "si_load.png"]


@pytest.mark.parametrize("extra, phrase", [
    ((), "give --html"),
    (("--html", "report.txt"), "must end in .html or .htm"),
    (("--html", "no_such_dir/r.html"), "no directory"),
    (("--html", "r.html", "--graph", "{plan}"), "not a graph file"),
    (("--html", "r.html", "--scene", "config/scenes/mosar_demonstrator.yaml"), "mirror_mar"),
])
def test_report_of_bad_input_says_so_and_writes_nothing(plan_file, tmp_path, extra, phrase):
    path, _ = plan_file
    extra = [str(tmp_path / e) if e.endswith((".txt", ".html")) else e.format(plan=path)
             for e in extra]
    run = locoman("report", str(path), *extra)
    assert run.returncode == BAD_INPUT, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and phrase in lines[0], run.stderr
    assert list(tmp_path.iterdir()) == []


def test_report_of_a_malformed_plan_is_one_line(plan_file, tmp_path):
    import yaml

    _, data = plan_file
    broken = dict(data, steps=[dict(data["steps"][0], kind="transfer")])
    bad = tmp_path / "bad_plan.yaml"
    bad.write_text(yaml.safe_dump(broken))
    run = locoman("report", str(bad), "--html", str(tmp_path / "r.html"))
    assert run.returncode == BAD_INPUT and "Traceback" not in run.stderr
    assert "malformed" in run.stderr and not (tmp_path / "r.html").exists()


def test_report_validated_by_a_node_that_is_not_there_is_3(plan_file, tmp_path):
    path, _ = plan_file
    run = locoman("report", str(path), "--html", str(tmp_path / "r.html"), "--validate",
                  "--namespace", "/nobody_here", "--timeout", "1")
    assert run.returncode == NO_SERVER, run.stderr
    assert "/nobody_here/validate_plan" in run.stderr and not (tmp_path / "r.html").exists()


@pytest.mark.slow
def test_validate_runs_a_dispersion_study_and_the_report_shows_it(plan_file, tmp_path):
    path, _ = plan_file
    out = tmp_path / "L6_study.yaml"
    done = locoman("validate", str(path), "--dispersions", "3", "--seed", "4", "--workers",
                   "1", "--output", str(out))
    assert done.returncode in (PLANNED, 1), done.stderr
    assert "nominal plant: valid" in done.stdout and "valid: " in done.stdout
    assert "worst ratio" in done.stdout and f"wrote {out}" in done.stdout
    study = yaml.safe_load(out.read_text())["dispersions"]
    assert study["samples"] == 3 and study["seed"] == 4 and 0 <= study["valid"] <= 3
    assert (done.returncode == PLANNED) == (study["valid"] == 3)
    html = tmp_path / "L6.html"
    reported = locoman("report", str(out), "--html", str(html))
    assert reported.returncode == PLANNED, reported.stderr
    assert '"dispersions":{"samples":3,' in html.read_text()


@pytest.mark.parametrize("args, says", [
    (["--dispersions", "20000"], "--dispersions must be 0 to 10000"),
    (["--dispersions", "2", "--magnitude", "mass_sigma=-1"], "mass_sigma must be"),
    (["--dispersions", "2", "--magnitude", "mass=1"], "NAME one of"),
    (["--output", "x.yaml"], "give --dispersions N too"),
])
def test_validate_refuses_bad_input_before_any_work(plan_file, args, says):
    path, _ = plan_file
    done = locoman("validate", str(path), *args)
    assert done.returncode == BAD_INPUT and says in done.stderr


def test_validate_names_a_scheduler_that_does_not_answer(plan_file):
    path, _ = plan_file
    done = locoman("validate", str(path), "--dispersions", "2", "--scheduler",
                   "tcp://127.0.0.1:9", "--connect-timeout", "1")
    assert done.returncode == NO_SERVER and "tcp://127.0.0.1:9" in done.stderr


@pytest.fixture(scope="module")
def d1_file(d1, tmp_path_factory):
    """The paper's D1 (the session's plan) as a plan file of the nodes' scene."""
    from locoman_planner.ros.conversions import plan_msg
    from locoman_planner.ros.fields import to_data
    from locoman_planner.ros.output_files import write_plan

    scene = load_scene(ROOT / "config" / "scenes" / "mosar_demonstrator.yaml")
    path = tmp_path_factory.mktemp("d1") / "D1_plan.yaml"
    write_plan(to_data(plan_msg(scene, d1)), str(path))
    return path


@pytest.mark.ros
def test_validate_by_the_node_prints_its_verdict_and_margins(launched, d1_file):
    run = locoman("validate", str(d1_file), "--node", "--timeout", "60")
    assert run.returncode == PLANNED, run.stdout + run.stderr
    lines = run.stdout.splitlines()
    assert lines[0] == "validator node: valid"
    assert any(line.strip().startswith("torque") and "margin +" in line for line in lines)
    assert any(line.strip().startswith("clearance") for line in lines)


def test_validate_with_no_node_running_validates_offline(plan_file):
    path, _ = plan_file
    run = locoman("validate", str(path), "--namespace", "/nobody_validates", "--timeout", "1")
    assert run.returncode == PLANNED, run.stdout + run.stderr
    assert "no validator node on /nobody_validates/validate_plan; validating offline" in \
        run.stderr
    assert run.stdout.startswith("nominal plant: valid")


@pytest.mark.ros
@pytest.mark.parametrize("command", [["validate", "--node"], ["execute"]])
def test_a_plan_for_another_scene_or_no_plan_is_one_line_and_2(launched, plan_file, tmp_path,
                                                              command):
    other, _ = plan_file  # MIRROR's L6; the nodes run the MOSAR demonstrator
    run = locoman(*command, str(other), "--timeout", "60")
    assert run.returncode == BAD_INPUT, run.stdout + run.stderr
    (line,) = run.stderr.strip().splitlines()[-1:]
    assert "mirror_telescope" in line and "mosar_demonstrator" in line, line
    broken = tmp_path / "broken.yaml"
    broken.write_text("trajectory: [1, 2\n")
    run = locoman(*command, str(broken), "--timeout", "60")
    assert run.returncode == BAD_INPUT and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert str(broken) in run.stderr and "Traceback" not in run.stderr
