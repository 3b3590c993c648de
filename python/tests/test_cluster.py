"""`python -m eant`: the master's and the worker's command lines with a Python task, on
loopback. The champion is the in-process one, byte for byte, with one or two Python
workers; a worker whose task source differs is refused by name; a job whose evaluation
raised is failed explicitly, with the traceback, and run again."""

import os
import subprocess
import sys

import pytest

from conftest import HERE, run_eant

TASK = "testtasks:Line"


def in_process(tmp_path, seed="2"):
    out = tmp_path / "in-process"
    done = run_eant("run", "--task", TASK, "--seed", seed, "--in-process", "--out", str(out))
    assert done.returncode == 0, done.stderr
    return (out / "champion.json").read_bytes()


@pytest.mark.parametrize("count", [1, 2])
def test_python_workers_find_the_in_process_champion(tmp_path, masters, workers, count):
    expected = in_process(tmp_path)
    out = tmp_path / "cluster"
    master = masters(["--task", TASK, "--seed", "2", "--workers", "0", "--out", str(out)])
    address = master.address()
    if count == 1:
        workers(address, "--task", TASK)
    else:
        workers(address, "--task", TASK, "--processes", "2")
    assert master.finish() == 0, master.messages()
    assert (out / "champion.json").read_bytes() == expected
    registered = [e for e in master.seen if e["fields"].get("message") == "worker joined"]
    assert len(registered) == count


def test_a_success_test_solves_on_workers_as_in_process(tmp_path, masters, workers):
    task = "testtasks:BalancedNoVel"
    alone = tmp_path / "alone"
    done = run_eant("run", "--task", task, "--seed", "3", "--in-process", "--out", str(alone))
    assert done.returncode == 0, done.stderr
    out = tmp_path / "cluster"
    master = masters(["--task", task, "--seed", "3", "--workers", "0", "--out", str(out)])
    workers(master.address(), "--task", task, "--processes", "2")
    assert master.finish() == 0, master.messages()
    # The workers' tests pass the master's accounting, and solve where the run alone did.
    for name in ("solution.json", "champion.json"):
        assert (out / name).read_bytes() == (alone / name).read_bytes(), name
    assert '"solved":true' in (out / "generations.jsonl").read_text()


def test_a_worker_whose_task_source_differs_is_refused_by_name(tmp_path, masters):
    other = tmp_path / "other"
    other.mkdir()
    source = (HERE / "testtasks.py").read_text()
    (other / "testtasks.py").write_text(source.replace("y = slope * x on", "y = slope times x on"))
    out = tmp_path / "run"
    master = masters(["--task", TASK, "--workers", "0", "--out", str(out)])
    address = master.address()
    refused = run_eant("worker", "--master", address, "--task", TASK, "--connect-timeout", "10",
                       cwd=other, timeout=60)
    assert refused.returncode != 0
    assert "fingerprint mismatch" in refused.stderr
    assert "Line" in refused.stderr


def test_an_exception_on_a_worker_fails_its_job_and_the_run_goes_on(tmp_path, masters, workers):
    task = "testtasks:FailsOnceInWorkers"
    out = tmp_path / "cluster"
    master = masters(["--task", task, "--seed", "2", "--workers", "0", "--out", str(out)])
    env = dict(os.environ, EANT_TEST_FAIL_ONCE="1")
    worker = workers(master.address(), "--task", task, env=env)
    assert master.finish() == 0, master.messages()
    rejected = [e["fields"] for e in master.seen if e["fields"].get("message") == "result rejected"]
    assert len(rejected) == 1
    assert "RuntimeError: injected failure" in rejected[0]["reason"]
    assert "the worker failed the job" in rejected[0]["reason"]
    assert "RuntimeError: injected failure" in worker.log.read_text()
    # The job ran again, and the run is the one a worker that never failed gives.
    done = run_eant("run", "--task", task, "--seed", "2", "--in-process",
                    "--out", str(tmp_path / "in-process"))
    assert done.returncode == 0, done.stderr
    assert (out / "champion.json").read_bytes() == (tmp_path / "in-process" / "champion.json").read_bytes()


def test_a_task_module_that_cannot_be_imported_is_named_with_its_reason(tmp_path):
    done = run_eant("run", "--task", "no_such_module:Task", "--out", str(tmp_path / "r"))
    assert done.returncode == 2
    assert "cannot import the task module 'no_such_module': ModuleNotFoundError" in done.stderr
    broken = tmp_path / "broken_tasks.py"
    broken.write_text("import math\nraise RuntimeError('broken at import')\n")
    done = run_eant("worker", "--master", "http://127.0.0.1:1", "--task", "broken_tasks:X",
                    cwd=tmp_path)
    assert done.returncode == 2
    assert "RuntimeError: broken at import" in done.stderr
    done = run_eant("run", "--task", "testtasks:Nothing", "--out", str(tmp_path / "r"))
    assert "the module 'testtasks' has no 'Nothing'" in done.stderr


def test_eval_scores_a_champion_with_the_python_task(tmp_path):
    out = tmp_path / "run"
    done = run_eant("run", "--task", TASK, "--in-process", "--out", str(out))
    assert done.returncode == 0, done.stderr
    scored = run_eant("eval", str(out / "champion.json"), "--task", TASK, "--json")
    assert scored.returncode == 0, scored.stderr
    assert '"task":"Line"' in scored.stdout.replace(" ", "")
    assert "max_abs_error" in scored.stdout


def test_run_with_processes_starts_its_workers_and_ends_them(tmp_path):
    expected = in_process(tmp_path)
    out = tmp_path / "processes"
    done = run_eant("run", "--task", TASK, "--seed", "2", "--processes", "2", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert (out / "champion.json").read_bytes() == expected
    assert done.stderr.count("worker joined") == 2
    refused = run_eant("run", "--task", TASK, "--processes", "2", "--in-process",
                       "--out", str(tmp_path / "refused"))
    assert refused.returncode == 2
    assert "--processes chooses --in-process itself" in refused.stderr


def test_a_task_in_a_script_file_runs_on_worker_processes(tmp_path):
    script = tmp_path / "my_script.py"
    script.write_text(
        "import eant, testtasks\n"
        "class Scripted(testtasks.Line):\n"
        "    '''Line, from a script.'''\n"
        "if __name__ == '__main__':\n"
        "    r = eant.run(Scripted, out='run', seed=2, processes=2)\n"
        "    print('error', r.error)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(HERE))
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stderr.count("worker joined") == 2
    # The same run in process: the script's class is found again by its file.
    local = run_eant("run", "--task", f"{script}:Scripted", "--seed", "2", "--in-process",
                     "--out", str(tmp_path / "local"), env=env)
    assert local.returncode == 0, local.stderr
    assert (tmp_path / "run" / "champion.json").read_bytes() == (
        tmp_path / "local" / "champion.json").read_bytes()


def test_config_defaults_lists_a_python_tasks_settings_with_their_docs():
    done = run_eant("config", "--defaults", "--task", TASK)
    assert done.returncode == 0, done.stderr
    section = done.stdout.split("[Line]\n")[1]
    assert section.splitlines()[0] == "points = 9  # points fitted"
    assert "slope = 0.5" in section
    assert "seed" not in section
