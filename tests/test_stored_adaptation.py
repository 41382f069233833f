"""The teacher's adaptation stored once (`lab adapt`) and reused by `lab distill`: the same student to the last bit."""

from __future__ import annotations

import tempfile

import pytest
import torch

from lab.store import tracking
from lab.store.run_record import ADAPTATION_KIND, ADAPTATION_RUN_TAG, ADAPTATION_SECONDS, KIND_TAG, TEACHER_TAG
from lab.training.distill import ACTION_MSE, adapt, distill
from lab.training.stored_adaptation import adaptation_key, find_adaptation, load_adaptation
from trainers.errors import UserInputError
from trainers.student.dagger import DaggerConfig


def _cfg(adapt_envs: int) -> DaggerConfig:
    """A smoke distillation with a 1 + 1-iteration adaptation; ``adapt_envs`` makes the key this test's own (the
    smoke teacher's store is shared by every test of the process)."""
    return DaggerConfig(iterations=2, num_envs=4, steps=4, epochs=1, minibatches=2, com_reveal_s=1.0,
                        adapt_iterations=1, adapt_critic_iterations=1, adapt_envs=adapt_envs, average_iterations=0)


def _student(run_id: str) -> tuple[dict, list[float]]:
    c = tracking.client()
    with tempfile.TemporaryDirectory() as tmp:
        encoder = torch.load(c.download_artifacts(run_id, "student/encoder.pt", tmp), weights_only=True)
    return encoder, [m.value for m in sorted(c.get_metric_history(run_id, ACTION_MSE), key=lambda m: m.step)]


def _adaptations(teacher: str) -> list:
    c = tracking.client()
    exp = tracking.get_run(teacher).info.experiment_id
    return c.search_runs([exp], f"tags.`{KIND_TAG}` = '{ADAPTATION_KIND}' and tags.`{TEACHER_TAG}` = '{teacher}'")


def test_a_distillation_from_the_stored_adaptation_makes_the_student_one_that_adapts_itself_makes(smoke_teacher,
                                                                                                 monkeypatch):
    """The first distillation adapts the teacher and stores it (one adaptation run, its seconds > 0); the second,
    with the same settings and seed, loads it (adaptation seconds 0, the same run named) and ends with the same
    encoder, trunk and per-iteration action MSE to the last bit: the adapted actor and torch's generator after the
    adaptation are all the DAgger after it reads. Without the generator's state restored the student differs
    (checked by hand: its initial weights are the next draws after the adaptation's)."""
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    first = distill(run_id, _cfg(5), eval_steps=5, console=False)
    stored = [r for r in _adaptations(run_id) if r.data.params.get("adapt.adapt_envs") == "5"]
    assert len(stored) == 1 and stored[0].info.status == "FINISHED"
    took = stored[0].data.metrics[ADAPTATION_SECONDS]  # the run spans its adaptation (started when it began)
    assert took > 0 and stored[0].info.end_time - stored[0].info.start_time >= 1000 * took - 1
    second = distill(run_id, _cfg(5), eval_steps=5, console=False)
    assert len([r for r in _adaptations(run_id) if r.data.params.get("adapt.adapt_envs") == "5"]) == 1
    c = tracking.client()
    for sid in (first, second):
        assert c.get_run(sid).data.tags[ADAPTATION_RUN_TAG] == stored[0].info.run_id
    assert c.get_run(first).data.metrics[ADAPTATION_SECONDS] > 0 == c.get_run(second).data.metrics[ADAPTATION_SECONDS]
    (enc1, mse1), (enc2, mse2) = _student(first), _student(second)
    assert len(mse1) == 2 and mse1 == mse2
    for part in ("state_dict", "trunk_state_dict"):
        assert enc1[part].keys() == enc2[part].keys()
        for k in enc1[part]:
            assert torch.equal(enc1[part][k], enc2[part][k]), (part, k)
    adapted, rng = load_adaptation(stored[0].info.run_id)
    assert rng.dtype == torch.uint8
    for sid in (first, second):  # each student's student/adapted_teacher.pt is the stored actor
        with tempfile.TemporaryDirectory() as tmp:
            logged = torch.load(c.download_artifacts(sid, "student/adapted_teacher.pt", tmp), weights_only=True)
        assert logged.keys() == adapted.keys()
        for k, v in adapted["actor_state_dict"].items():
            assert torch.equal(logged["actor_state_dict"][k], v), k

def test_lab_adapt_makes_an_adaptation_once_per_key_and_distill_takes_it(smoke_teacher, monkeypatch):
    """adapt() stores an adaptation and returns (its run, True); again with the same key (run, False), the same run;
    another seed is another key, another run. A distillation of that key names the stored run and adapts nothing."""
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    made, new = adapt(run_id, _cfg(6), seed=0)
    assert new and find_adaptation(run_id, adaptation_key(_cfg(6), 0)) == made
    assert adapt(run_id, _cfg(6), seed=0) == (made, False)
    other, new_other = adapt(run_id, _cfg(6), seed=1)
    assert new_other and other != made
    from lab.store.runs import format_runs, list_runs

    rows = {r["run_id"]: r for r in list_runs()}
    assert rows[run_id]["adaptations"] >= 2  # `lab runs` counts the stored ones (other tests' keys too)
    listed = next(line for line in format_runs(list(rows.values())).splitlines() if line.startswith(run_id))
    assert listed.split()[-1] == str(rows[run_id]["adaptations"])
    none = {**rows[run_id], "adaptations": 0}
    assert format_runs([none]).splitlines()[-1].split()[-1] == "-"  # a teacher with none stored
    sid = distill(run_id, _cfg(6), eval_steps=5, console=False)
    run = tracking.client().get_run(sid)
    assert run.data.tags[ADAPTATION_RUN_TAG] == made and run.data.metrics[ADAPTATION_SECONDS] == 0


def test_an_adaptation_needs_adapt_iterations_and_a_student_run_is_no_adaptation(smoke_teacher, monkeypatch):
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    with pytest.raises(UserInputError, match="adapt_iterations=0: there is no adaptation to make"):
        adapt(run_id, DaggerConfig(com_reveal_s=0.0, adapt_iterations=0))
    with pytest.raises(UserInputError, match=f"run {run_id} is not an adaptation run"):
        load_adaptation(run_id)


def test_an_exported_adaptation_imports_linked_and_a_new_machine_distils_the_same_student_from_it(
        smoke_teacher, monkeypatch, tmp_path):
    """Teacher, adaptation and student exported, then imported into an empty store: the student's adaptation tag
    and the adaptation's teacher tag name the imported runs, the imported teacher's key finds the imported
    adaptation, and a distillation there loads it (adaptation seconds 0) and makes the exported student again, bit
    for bit."""
    from lab.results.export import export_results
    from lab.results.importer import import_results

    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    made, _ = adapt(run_id, _cfg(7))
    student = distill(run_id, _cfg(7), eval_steps=5, console=False)
    c = tracking.client()
    out = tmp_path / "results"
    export_results([c.get_run(r) for r in (run_id, made, student)], str(out), video=False)
    original, _ = _student(student)
    monkeypatch.setenv("IDH_DATA_DIR", str(tmp_path / "data"))
    ids = {source: store for source, store, _ in import_results(str(out))}
    c = tracking.client()
    assert c.get_run(ids[student]).data.tags[ADAPTATION_RUN_TAG] == ids[made]
    assert c.get_run(ids[made]).data.tags[TEACHER_TAG] == ids[run_id]
    assert find_adaptation(ids[run_id], adaptation_key(_cfg(7), 0)) == ids[made]
    again = distill(ids[run_id], _cfg(7), eval_steps=5, console=False)
    assert c.get_run(again).data.metrics[ADAPTATION_SECONDS] == 0
    remade, _ = _student(again)
    for part in ("state_dict", "trunk_state_dict"):
        for k in original[part]:
            assert torch.equal(original[part][k], remade[part][k]), (part, k)


def test_a_crafted_or_foreign_adaptation_file_is_refused_in_one_line(smoke_teacher, monkeypatch, tmp_path):
    """An adaptation run whose file holds a pickled object (not weights) is refused by the weights_only load; one
    whose file is a plain policy (no generator state) or no dict is named as no adaptation of this format; one
    without the file says so."""
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    c = tracking.client()
    exp = c.get_run(run_id).info.experiment_id
    for content, needle in ((tmp_path, "holds more than weights and numbers"),
                            ({"actor_state_dict": {}}, "is not a idh-adaptation/1 adaptation"),
                            ([1, 2], "is not a idh-adaptation/1 adaptation"), (None, "has no adaptation/adapted_teacher.pt")):
        crafted = c.create_run(exp, tags={KIND_TAG: ADAPTATION_KIND, TEACHER_TAG: run_id}).info.run_id
        path = tmp_path / "adapted_teacher.pt"
        if content is not None:  # None: a run without the file
            torch.save(content, path)  # tmp_path: a pickled PosixPath, a class weights_only refuses to build
            c.log_artifact(crafted, str(path), "adaptation")
        with pytest.raises(UserInputError, match=needle) as err:
            load_adaptation(crafted)
        assert "\n" not in str(err.value)


def test_lab_train_adapt_stores_the_new_teachers_adaptation_for_lab_distills_defaults(lab_main, monkeypatch):
    """`lab train --adapt` hands the run it just trained to adapt() with lab distill's default settings and seed 0,
    at the torch thread count the process had before the training (which leaves torch at the smoke profile's
    run.collect_threads, 1): the key's thread count is then a fresh `lab distill`'s. adapt() itself is stubbed: the
    defaults' 120 iterations of 768 robots are minutes. Without --adapt, no call."""
    import lab.training.distill as distill_module

    calls = []
    monkeypatch.setattr(distill_module, "adapt", lambda run, cfg, *a, **k: calls.append(
        (run, cfg, a, torch.get_num_threads())) or ("A1", True))
    before = torch.get_num_threads()
    torch.set_num_threads(2)  # not the profile's collect_threads, so that a training left unrestored shows
    try:
        code, out, err = lab_main("train", "--config", "baseline", "--profile", "smoke", "--adapt")
    finally:
        torch.set_num_threads(before)
    assert code == 0, err
    run_id = out.split("finished run ")[1].split()[0]
    assert len(calls) == 1 and calls[0][0] == run_id and calls[0][1] == DaggerConfig() and calls[0][2] == ()
    assert calls[0][3] == 2
    assert f"adaptation run A1 (lab distill --teacher {run_id} loads it)" in out
    code, out, _ = lab_main("train", "--config", "baseline", "--profile", "smoke")
    assert code == 0 and len(calls) == 1 and "adaptation run" not in out


def test_the_lab_adapt_command_makes_then_finds_the_adaptation(smoke_teacher, monkeypatch, capsys):
    """`lab adapt --teacher RUN --set ...` in-process: the first call makes and stores it (exit 0), the second
    prints the same run as already stored."""
    from lab.cli import main

    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    tiny = ["--set", "adapt_envs=8", "--set", "adapt_critic_iterations=1", "--set", "adapt_iterations=1"]
    assert main(["adapt", "--teacher", run_id, *tiny]) == 0
    first = capsys.readouterr().out
    assert "made and stored" in first
    made = first.split("adaptation run ")[1].split()[0]
    assert find_adaptation(run_id, adaptation_key(DaggerConfig(adapt_envs=8, adapt_critic_iterations=1,
                                                               adapt_iterations=1), 0)) == made
    assert main(["adapt", "--teacher", run_id, *tiny]) == 0
    assert f"adaptation run {made} of teacher {run_id}: already stored" in capsys.readouterr().out
