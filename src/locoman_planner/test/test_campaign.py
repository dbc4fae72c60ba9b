"""Campaign files, their log and the summary table (execution/campaign.py): what is read is
checked with a sentence naming the key, the log resumes after the last completed task and
refuses another campaign's, and the summary's totals are the sum of its rows."""

import json
from pathlib import Path

import pytest
from project_paths import ROOT

from locoman_common.config import ConfigError
from locoman_planner.execution.campaign import (
    COMPLETED,
    FAILED,
    STOPPED,
    CampaignLog,
    CampaignLogError,
    TaskRecord,
    last_world,
    load_campaign,
    resume_point,
    summary_table,
)

GOOD = """
name: test_campaign
scene: mosar_demonstrator
defaults:
  validate: false
  time_scale: 2.0
  goal: {seed: 7, max_planning_time: 60}
tasks:
  - name: walk
    goal: {task: 1, target_support: servicer/s3}
  - name: place
    validate: true
    simulate: true
    goal: {task: 2, object_id: module_2, place_support: client/c2, seed: 3}
"""


def _write(tmp_path: Path, text: str, name: str = "campaign.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_defaults_apply_under_each_tasks_own_options(tmp_path):
    campaign = load_campaign(_write(tmp_path, GOOD))
    assert campaign.name == "test_campaign" and campaign.scene == "mosar_demonstrator"
    walk, place = campaign.tasks
    assert (walk.validate, walk.execute, walk.time_scale) == (False, True, 2.0)
    assert walk.goal == {"seed": 7, "max_planning_time": 60, "task": 1,
                         "target_support": "servicer/s3"}
    assert place.validate is True and place.goal["seed"] == 3  # the task's own wins
    assert (walk.simulate, place.simulate) == (False, True)


@pytest.mark.parametrize("change, words", [
    (("  - name: place\n", "  - name: walk\n"), "names two tasks"),
    (("    goal: {task: 1, ", "    goal: {start: {base_support: servicer/s1}, task: 1, "),
     "remove its start"),
    (("  time_scale: 2.0", "  time_scale: 0"), "time_scale: must be > 0"),
    (("  validate: false", "  validate: maybe"), "must be true or false"),
    (("name: test_campaign", "name: test_campaign\nspeed: 3"), "unknown key 'speed'"),
    (("tasks:\n", "tasks: []\nunused:\n"), "unknown key 'unused'"),
])
def test_a_bad_campaign_file_is_refused_naming_the_key(tmp_path, change, words):
    with pytest.raises(ConfigError, match=words):
        load_campaign(_write(tmp_path, GOOD.replace(*change)))


def test_a_campaign_without_tasks_is_refused(tmp_path):
    text = GOOD[:GOOD.index("tasks:")] + "tasks: []\n"
    with pytest.raises(ConfigError, match="has no task"):
        load_campaign(_write(tmp_path, text))


def test_the_shipped_campaigns_read(tmp_path):
    files = sorted((ROOT / "config" / "campaigns").glob("*.yaml"))
    assert len(files) >= 3
    for path in files:
        campaign = load_campaign(path)
        assert campaign.tasks and campaign.scene
        assert (ROOT / "config" / "scenes" / f"{campaign.scene}.yaml").is_file()


def _record(index, outcome=COMPLETED, **fields):
    return TaskRecord(index, f"task {index}", outcome, **fields)


def test_the_log_resumes_after_the_last_completed_task(tmp_path):
    campaign = load_campaign(_write(tmp_path, GOOD))
    log = CampaignLog(tmp_path / "log" / "c.jsonl")
    assert not log.exists()
    log.start(campaign, 0)
    log.append(_record(0, world={"revision": 1}))
    log.append(_record(1, STOPPED, world={"revision": 2}))
    records = log.read(campaign)
    assert [r.outcome for r in records] == [COMPLETED, STOPPED]
    assert resume_point(campaign, records) == 1
    # The world to check before going on: where the last motion left it, stopped or not.
    assert last_world(records) == {"revision": 2}
    log.start(campaign, 1)
    log.append(_record(1, world={"revision": 3}))
    records = log.read(campaign)
    assert resume_point(campaign, records) == 2 and last_world(records) == {"revision": 3}


def test_a_failed_task_is_run_again_and_a_later_record_does_not_skip_it(tmp_path):
    campaign = load_campaign(_write(tmp_path, GOOD))
    assert resume_point(campaign, [_record(0, FAILED), _record(1)]) == 0
    assert resume_point(campaign, [_record(0), _record(1, FAILED)]) == 1
    assert resume_point(campaign, [_record(0), _record(0, FAILED)]) == 0  # the latest counts


def test_a_log_cut_short_while_writing_loses_only_its_last_line(tmp_path):
    campaign = load_campaign(_write(tmp_path, GOOD))
    log = CampaignLog(tmp_path / "c.jsonl")
    log.start(campaign, 0)
    log.append(_record(0))
    with open(log.path, "a") as f:
        f.write('{"event": "task", "index": 1, "na')
    assert [r.index for r in log.read(campaign)] == [0]
    # A bad line that is not the last is not a crash's: the file is not a log.
    with open(log.path, "a") as f:
        f.write("\n" + json.dumps({"event": "task", **_record(1).__dict__}) + "\n")
    with pytest.raises(CampaignLogError, match="line 3 is not a log record"):
        log.read(campaign)


def test_another_campaigns_log_or_changed_tasks_are_refused(tmp_path):
    campaign = load_campaign(_write(tmp_path, GOOD))
    log = CampaignLog(tmp_path / "c.jsonl")
    log.start(campaign, 0)
    changed = load_campaign(_write(tmp_path, GOOD.replace("seed: 3", "seed: 4"), "b.yaml"))
    assert changed.digest != campaign.digest
    with pytest.raises(CampaignLogError, match="campaign file changed"):
        log.read(changed)
    other = tmp_path / "other.jsonl"
    other.write_text('{"plan": 1}\n')
    with pytest.raises(CampaignLogError, match="not a campaign log"):
        CampaignLog(other).read(campaign)


def test_the_summary_has_a_row_per_task_and_totals_of_the_completed(tmp_path):
    campaign = load_campaign(_write(tmp_path, GOOD))
    records = [_record(0, steps=3, planning_time=0.5, execution_time=2.0, motion_time=10.0,
                       max_torque_ratio=0.29, max_wrench_ratio=0.55, executed=True),
               _record(1, FAILED, error_code=14, message="a violation", steps=12,
                       planning_time=11.0, validation_time=4.0, validated=True,
                       motion_time=43.0, max_torque_ratio=0.51, max_wrench_ratio=0.92)]
    table = summary_table(campaign, records).splitlines()
    rows = {line.split()[0]: line for line in table[2:4]}
    assert "completed" in rows["1"] and "10.0" in rows["1"] and "0.290" in rows["1"]
    assert "failed: a violation" in rows["2"]
    total = next(line for line in table if line.split()[:1] == ["total"])
    # Totals count the completed task only: its steps, times and ratios.
    assert total.split()[1:] == ["1/2", "completed", "3", "0.5", "0.0", "2.0", "10.0", "0.290",
                                 "0.550"]
    assert "not run" in summary_table(campaign, records[:1]).splitlines()[3]
    # A ratio just within its limit is not rounded onto it, nor one just over it.
    records[0].max_wrench_ratio = 0.99981
    assert "0.9998" in summary_table(campaign, records[:1]).splitlines()[2]
    records[0].max_wrench_ratio = 1.0004
    assert "1.0004" in summary_table(campaign, records[:1]).splitlines()[2]


def test_progress_off_a_terminal_is_a_line_per_phase_and_one_per_task_ended(capsys):
    from locoman_planner.ros.campaign_progress import ProgressBars, record_line

    bars = ProgressBars(2)
    bars.live = False
    for phase, fraction in (("planning", 0.0), ("planning", 0.0), ("validation (1.0 s)", 0.0),
                            ("executing 1.0/4.0 s", 0.25), ("executing 2.0/4.0 s", 0.5)):
        bars.show(0, 0, "walk", phase, fraction)
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["task 1/2 walk: planning", "task 1/2 walk: validation (1.0 s)",
                     "task 1/2 walk: executing 1.0/4.0 s"]
    done = record_line(_record(0, steps=3, planning_time=0.5, validated=True,
                               validation_time=0.4, executed=True, motion_time=10.3,
                               execution_time=2.1), 2)
    assert done == ("task 1/2 task 0: completed (3 steps, planned in 0.5 s, validated in "
                    "0.4 s, 10.3 s of motion executed in 2.1 s)")
    failed = record_line(_record(1, FAILED, error_code=3, message="No object 'x'."), 2)
    assert failed == "task 2/2 task 1: failed: UNKNOWN_OBJECT: No object 'x'."
