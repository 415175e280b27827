"""The batch command (core.batch.tasks, core.batch.engine, core.cli.batch) on six short synthetic clips:
serial against a 2-process local Dask cluster (loopback), a broken clip, a worker killed
mid-clip, reruns, Ctrl-C, bad options, and the Blender outputs through the bpy module."""

import functools
import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import pytest

from benchmarks.batch_throughput import make_clips
from core.batch import tasks as batch
from core.batch.engine import open_engine, run_batch
from core.cli.main import main

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
N_CLIPS = 6
SIZE = (320, 180)
FOCAL_PX = 35.0 / 36.0 * SIZE[0]  # the renderer's camera: given, so the solve skips the estimate
OPTIONS = ["--focal-px", repr(FOCAL_PX), "--bvh"]
WAIT_S = 120  # bound on every wait: a hang fails the test instead of stalling the suite

import distributed


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
    folder = tmp_path_factory.mktemp("clips")
    make_clips(str(folder), N_CLIPS, n_frames=12, image_size=SIZE)
    return str(folder)


@pytest.fixture(scope="module")
def serial(clips, tmp_path_factory):
    """The serial run's output folder (every later run is compared with it)."""
    out = str(tmp_path_factory.mktemp("serial"))
    assert main(["batch", clips, "--out-dir", out] + OPTIONS) == 0
    return out


@pytest.fixture(scope="module")
def client():
    with open_engine(workers=2) as c:
        yield c


def _report(out):
    with open(os.path.join(out, "batch.json"), encoding="utf-8") as f:
        return json.load(f)


def _outputs(out):
    """{file name: bytes} of the clips' outputs in ``out`` (not batch.json)."""
    return {f: open(os.path.join(out, f), "rb").read() for f in sorted(os.listdir(out))
            if f != "batch.json" and not f.endswith(".manifest.json")}


def _no_leftovers(out):
    hidden = [f for f in os.listdir(out) if f.startswith((".partial-", ".tmp-"))]
    assert not hidden, hidden


def test_serial_run_writes_every_output(serial):
    names = [f"clip_{i:02d}" for i in range(N_CLIPS)]
    report = _report(serial)
    assert [r["clip"] for r in report["clips"]] == names
    assert all(r["status"] == "converted" and r["frames"] == 12 for r in report["clips"])
    assert sorted(_outputs(serial)) == sorted(f"{n}{end}" for n in names
                                              for end in (".bvh", ".skeleton.json", ".tracks.json"))
    _no_leftovers(serial)
    umask = os.umask(0o022)
    os.umask(umask)
    assert all(os.stat(os.path.join(serial, f)).st_mode & 0o777 == 0o666 & ~umask
               for f in _outputs(serial))  # the umask's mode, not a temporary file's 0600


def test_cluster_matches_serial_byte_for_byte(clips, serial, client, tmp_path, capsys):
    out = str(tmp_path / "cluster")
    address = client.scheduler.address
    assert main(["batch", clips, "--out-dir", out, "--scheduler", address] + OPTIONS) == 0
    assert _outputs(out) == _outputs(serial)
    report = _report(out)
    assert report["converted"] == N_CLIPS and report["engine"] == f"scheduler {address}"
    assert len({r["worker"] for r in report["clips"]}) == 2  # both processes took clips
    assert "clip_05" in capsys.readouterr().out  # the summary table


def test_broken_clip_fails_alone_exit_1(clips, serial, client, tmp_path, capsys):
    folder = str(tmp_path / "clips")
    shutil.copytree(clips, folder)
    with open(os.path.join(folder, "clip_03", "markers.json"), "w") as f:
        f.write("{not json")
    out = str(tmp_path / "out")
    assert main(["batch", folder, "--out-dir", out, "--scheduler",
                 client.scheduler.address] + OPTIONS) == 1
    report = _report(out)
    status = {r["clip"]: r for r in report["clips"]}
    assert report["converted"] == 5 and report["failed"] == 1
    assert status["clip_03"]["status"] == "failed"
    assert "markers.json" in status["clip_03"]["reason"]
    assert "\n" not in status["clip_03"]["reason"]
    assert not any(f.startswith("clip_03") for f in os.listdir(out))
    good = {f: b for f, b in _outputs(serial).items() if not f.startswith("clip_03")}
    assert _outputs(out) == good
    table = capsys.readouterr().out
    assert "clip_03" in table and "failed" in table and "markers.json" in table


def test_rerun_does_nothing_and_says_so(clips, serial, capsys):
    before = {f: os.stat(os.path.join(serial, f)).st_mtime_ns for f in os.listdir(serial)}
    assert main(["batch", clips, "--out-dir", serial] + OPTIONS) == 0
    assert "nothing to do" in capsys.readouterr().out
    assert {f: os.stat(os.path.join(serial, f)).st_mtime_ns for f in os.listdir(serial)} == before


def test_rerun_after_a_deleted_output_redoes_only_that_clip(clips, serial, tmp_path, capsys):
    out = str(tmp_path / "out")
    shutil.copytree(serial, out)  # copy2: the times stay, so the copies count as up to date
    os.unlink(os.path.join(out, "clip_02.bvh"))
    assert main(["batch", clips, "--out-dir", out] + OPTIONS) == 0
    rows = _report(out)["clips"]
    assert all(r["frames"] == 12 for r in rows)  # the skipped ones' from their manifests
    status = {r["clip"]: r["status"] for r in rows}
    assert status.pop("clip_02") == "converted"
    assert set(status.values()) == {"up to date"}
    assert _outputs(out) == _outputs(serial)
    assert "5 of 6 clips up to date" in capsys.readouterr().out


def test_changed_options_redo_every_clip(clips, serial, tmp_path):
    out = str(tmp_path / "out")
    shutil.copytree(serial, out)
    jobs = batch.plan_jobs(batch.find_clips(clips), out, bvh=True, focal_px=FOCAL_PX)
    assert all(batch.up_to_date(job) for job in jobs)
    other = batch.plan_jobs(batch.find_clips(clips), out, bvh=True, focal_px=FOCAL_PX,
                            height_m=1.6)
    assert not any(batch.up_to_date(job) for job in other)
    paper = batch.plan_jobs(batch.find_clips(clips), out, bvh=True, focal_px=FOCAL_PX,
                            detector="off")
    assert all(job["detector"] == "off" for job in paper)
    assert not any(batch.up_to_date(job) for job in paper)
    os.utime(jobs[0]["markers"])  # a markers file touched: only that clip is stale
    assert [batch.up_to_date(job) for job in jobs] == [False] + [True] * (N_CLIPS - 1)


@pytest.mark.parametrize("argv, says", [
    (["--workers", "0"], "--workers 0"),
    (["--in-place"], "--in-place needs --retarget"),
    (["--retarget", "/nonexistent/rig.blend:Armature"], "no such file"),
    (["--retarget", "rig.blend"], "FILE.blend:ARMATURE"),
    (["--blender", "blender"], "--blender is for"),
    (["--scheduler", "localhost"], "tcp://HOST:8786"),
    (["--focal-px", "900", "--focal-mm", "35"], "not both"),
])
def test_bad_options_exit_2_before_any_work(clips, tmp_path, capsys, argv, says):
    out = tmp_path / "out"
    assert main(["batch", clips, "--out-dir", str(out)] + argv) == 2
    err = capsys.readouterr().err
    assert says in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_bad_folders_exit_2(tmp_path, clips, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["batch", str(empty), "--out-dir", str(tmp_path / "o")]) == 2
    assert "no clips" in capsys.readouterr().err
    a_file = tmp_path / "file"
    a_file.write_text("x")
    assert main(["batch", clips, "--out-dir", str(a_file)]) == 2
    assert "is a file" in capsys.readouterr().err


def test_worker_without_blender_fails_each_clip_with_a_reason(clips, tmp_path):
    out = str(tmp_path / "out")
    assert main(["batch", clips, "--out-dir", out, "--blend", "--blender",
                 "/nonexistent/blender"] + OPTIONS) == 1
    report = _report(out)
    assert report["failed"] == N_CLIPS
    assert all(r["reason"].startswith("--blender /nonexistent/blender: no such program")
               for r in report["clips"])
    assert os.listdir(out) == ["batch.json"]


@pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="needs the bpy module")
def test_blender_outputs_through_the_bpy_module(clips, tmp_path):
    folder = str(tmp_path / "one")
    os.makedirs(folder)
    shutil.copytree(os.path.join(clips, "clip_00"), os.path.join(folder, "clip_00"))
    out = str(tmp_path / "out")
    assert main(["batch", folder, "--out-dir", out, "--blend"] + OPTIONS) == 0
    files = sorted(os.listdir(out))
    assert files == ["batch.json", "clip_00.blend", "clip_00.bvh", "clip_00.manifest.json",
                     "clip_00.skeleton.json", "clip_00.tracks.json"]
    with open(os.path.join(out, "clip_00.blend"), "rb") as f:
        head = f.read(7)
    assert head == b"BLENDER" or head[:4] == b"\x28\xb5\x2f\xfd"  # plain, or zstd-compressed
    with open(os.path.join(out, "clip_00.bvh"), encoding="utf-8") as f:
        assert f.readline().strip() == "HIERARCHY"


def test_interrupt_leaves_no_half_written_files(clips, tmp_path):
    out = str(tmp_path / "out")
    env = dict(os.environ, PYTHONPATH=REPO)
    proc = subprocess.Popen([sys.executable, "-m", "core", "batch", clips, "--out-dir", out,
                             "--workers", "2"] + OPTIONS, cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + WAIT_S
        while not (os.path.isdir(out) and any(f.startswith(".partial-") for f in os.listdir(out))):
            assert proc.poll() is None and time.monotonic() < deadline, "no clip started"
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)  # mid-clip: a task's staging folder exists
        _stdout, stderr = proc.communicate(timeout=WAIT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    _no_leftovers(out)
    for job in batch.plan_jobs(batch.find_clips(clips), out, bvh=True, focal_px=FOCAL_PX):
        has = [os.path.exists(os.path.join(out, f)) for f in batch.output_names(job)]
        if os.path.exists(batch.manifest_path(job)):  # a finished clip: whole
            assert all(has) and batch.up_to_date(job)


def gated_convert(*, gate_dir, gate_clip, **job):
    """convert_clip, but the first try of ``gate_clip`` writes its worker's pid to
    gate_dir/started and waits there (for gate_dir/release, at most WAIT_S), so the test can
    kill that worker mid-clip; every finished conversion appends its clip to gate_dir/done."""
    if job["name"] == gate_clip:
        started = os.path.join(gate_dir, "started")
        if not os.path.exists(started):
            with open(started + ".tmp", "w") as f:
                f.write(str(os.getpid()))
            os.replace(started + ".tmp", started)
            deadline = time.monotonic() + WAIT_S
            while (not os.path.exists(os.path.join(gate_dir, "release"))
                   and time.monotonic() < deadline):
                time.sleep(0.02)
    result = batch.convert_clip(**job)
    with open(os.path.join(gate_dir, "done"), "a") as f:
        f.write(job["name"] + "\n")
    return result


def test_worker_killed_mid_clip_every_clip_converted_once(clips, serial, client, tmp_path):
    gate = str(tmp_path / "gate")
    os.makedirs(gate)
    out = str(tmp_path / "out")
    jobs = batch.plan_jobs(batch.find_clips(clips)[:4], out, bvh=True, focal_px=FOCAL_PX)
    convert = functools.partial(gated_convert, gate_dir=gate, gate_clip="clip_01")
    results = {}
    runner = threading.Thread(target=lambda: results.update(
        done=run_batch(jobs, client=client, convert=convert)), daemon=True)
    runner.start()
    started = os.path.join(gate, "started")
    deadline = time.monotonic() + WAIT_S
    while not os.path.exists(started):
        assert time.monotonic() < deadline, "clip_01 never started"
        time.sleep(0.02)
    with open(started) as f:
        pid = int(f.read())
    workers = client.run(os.getpid)
    assert pid in workers.values()  # a worker process of this cluster, not the test itself
    os.kill(pid, signal.SIGKILL)
    with open(os.path.join(gate, "release"), "w"):
        pass
    runner.join(WAIT_S)
    assert not runner.is_alive(), "the batch did not finish after the worker died"
    assert [r["status"] for r in results["done"]] == ["converted"] * len(jobs)
    done = open(os.path.join(gate, "done")).read().split()
    assert sorted(done) == [job["name"] for job in jobs]  # each clip converted exactly once
    killed = next(r for r in results["done"] if r["clip"] == "clip_01")
    assert not killed["worker"].endswith(f":{pid}")
    assert _outputs(out) == {f: b for f, b in _outputs(serial).items()
                             if f.split(".")[0] in {job["name"] for job in jobs}}


def test_core_imports_dask_only_inside_the_batch_command():
    code = ("import sys, core.cli.main, core.batch.tasks, core.batch.engine, core.cli.batch\n"
            "core.cli.main.build_parser()\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True,
                         env=dict(os.environ, PYTHONPATH=REPO), check=True, timeout=WAIT_S)
    assert out.stdout.strip() == "[]"
    from scripts.build_extension import PACKAGES
    assert not any(p.lower().startswith(("dask", "distributed")) for p in PACKAGES)


def test_unreachable_scheduler_exits_2(clips, tmp_path, capsys, monkeypatch):
    import core.batch.engine
    monkeypatch.setattr(core.batch.engine, "CONNECT_TIMEOUT_S", 2)
    out = tmp_path / "out"
    assert main(["batch", clips, "--out-dir", str(out), "--scheduler", "tcp://127.0.0.1:9"]
                + OPTIONS) == 2
    err = capsys.readouterr().err
    assert "--scheduler tcp://127.0.0.1:9: cannot start or reach the cluster" in err
    assert os.listdir(out) == []


def test_worker_without_bpy_fails_the_blender_outputs(clips, tmp_path, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(batch.importlib.util, "find_spec",
                        lambda name, *a: None if name == "bpy" else real(name, *a))
    out = str(tmp_path / "out")
    assert main(["batch", clips, "--out-dir", out, "--fbx"] + OPTIONS) == 1
    reasons = {r["reason"] for r in _report(out)["clips"]}
    assert len(reasons) == 1 and "need the bpy module or --blender BINARY" in reasons.pop()
