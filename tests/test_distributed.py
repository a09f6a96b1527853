"""`render --scheduler`: pixel batches on a Dask cluster give the one-process image bit for bit,
survive a worker that dies holding tasks, and fail in one line without a scheduler or workers.
Needs the `dask` extra (CI installs it)."""
from dataclasses import replace

import numpy as np
import pytest

from conftest import SCENES, exit_code, messages

distributed = pytest.importorskip("distributed", reason="needs Dask distributed: pip install '.[dask]'")

from wspd_cl.base.settings import RenderSettings
from wspd_cl.device.opencl import Device, select_device  # noqa: E402
from wspd_cl.pipeline.distributed import KILL_HOOK, connect, render_distributed  # noqa: E402
from wspd_cl.base.errors import UserError  # noqa: E402
from wspd_cl.images.files import read_image  # noqa: E402
from wspd_cl.methods import make_method  # noqa: E402
from wspd_cl.pipeline.render import render  # noqa: E402
from wspd_cl.scene.loader import load_scene  # noqa: E402

RES = (24, 20)
SETTINGS = RenderSettings(vpl_count=1500, max_bounces=2, clamp=0.01, seed=0, resolution=RES)


def _cluster(n_workers=2, **kw):
    import logging
    return distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                    dashboard_address=":0", silence_logs=logging.CRITICAL, **kw)


@pytest.fixture(scope="module")
def cluster():
    with _cluster() as c:
        yield c


@pytest.fixture(scope="module")
def client_device():
    return Device.open(select_device(None))


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENES / "cornell_box.toml")


def _same(a, b):
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.rays, b.rays)
    np.testing.assert_array_equal(a.clusters, b.clusters)


@pytest.mark.parametrize("method, batch, spp", [
    ("brute", None, 1), ("lightcuts", None, 1), ("wspd", None, 1), ("wspd-tiles", None, 1),
    ("brute", 7, 1), ("wspd", 1, 1), ("wspd-tiles", None, 4), ("lightcuts", 5, 4),
    ("slc", 9, 4)])
def test_two_workers_give_the_one_process_image(cluster, client_device, scene, method, batch,
                                                spp):
    one = render(scene, client_device, make_method(method, seed=0), replace(SETTINGS, spp=spp))
    with distributed.Client(cluster) as client:
        two = render_distributed(scene, client, client_device, make_method(method, seed=0),
                                 replace(SETTINGS, spp=spp), vpls=one.vpls,
                                 batch=batch)
    _same(two, one)
    d = two.stats["distributed"]
    assert d["workers"] == 2 and d["tasks"] >= 2
    if batch is not None and method != "wspd-tiles":           # groups are gather points
        assert d["tasks"] == -(-RES[0] * RES[1] * spp // batch)
    assert sum(w["pixels"] for w in two.stats["devices"]) == RES[0] * RES[1] * spp
    assert sum(w["batches"] for w in two.stats["devices"]) == d["tasks"]
    assert d["bytes_to_each_worker"] > one.vpls.position.nbytes      # the VPLs travel once


@pytest.mark.parametrize("method, params", [("lightcuts", {"record_cuts": 6}),
                                            ("wspd-lit", {"record_cuts": 6}),
                                            ("wspd-tiles", {"record_pairs": 16})])
def test_a_distributed_render_returns_the_one_process_diagnostics(cluster, client_device, scene,
                                                                   method, params):
    """The methods' per-pixel and per-tile records come back from the workers, row for row the
    one-process ones (and the counts summed over the tasks, e.g. Lightcuts' truncated cuts)."""
    one = render(scene, client_device, make_method(method, seed=0, **params), SETTINGS)
    with distributed.Client(cluster) as client:
        two = render_distributed(scene, client, client_device, make_method(method, seed=0, **params),
                                 SETTINGS, vpls=one.vpls, batch=3)
    _same(two, one)
    assert two.stats["distributed"]["tasks"] > 2 and set(two.diagnostics) == set(one.diagnostics)
    assert len(one.diagnostics) >= 2
    for key, rows in one.diagnostics.items():
        np.testing.assert_array_equal(two.diagnostics[key], rows, err_msg=key)
    for key in ("cut_truncated_pixels", "pixel_tree_nodes", "tiles"):
        assert two.stats.get(key) == one.stats.get(key)


def test_a_worker_dying_on_its_first_task_changes_nothing(tmp_path, monkeypatch, client_device, scene):
    """The first worker to start a task exits (the test hook); the scheduler runs its task
    again elsewhere and the image is complete and identical."""
    marker = tmp_path / "died"
    monkeypatch.setenv(KILL_HOOK, str(marker))
    one = render(scene, client_device, make_method("lightcuts", seed=0), SETTINGS)
    with _cluster() as cluster, distributed.Client(cluster) as client:
        two = render_distributed(scene, client, client_device, make_method("lightcuts", seed=0),
                                 SETTINGS, vpls=one.vpls, batch=40)
    assert marker.exists()                                  # a worker did exit mid-render
    _same(two, one)


def test_a_lone_worker_dying_takes_the_job_with_it_and_it_is_sent_again(tmp_path, monkeypatch,
                                                                       client_device, scene):
    """With one worker, the one that dies holds the only copy of the scattered job: the tasks
    waiting on it are cancelled, and the render sends the job again to the restarted worker."""
    marker = tmp_path / "died"
    monkeypatch.setenv(KILL_HOOK, str(marker))
    one = render(scene, client_device, make_method("wspd-tiles", seed=0), SETTINGS)
    with _cluster(n_workers=1) as cluster, distributed.Client(cluster) as client:
        two = render_distributed(scene, client, client_device, make_method("wspd-tiles", seed=0),
                                 SETTINGS, vpls=one.vpls, batch=40)
    assert marker.exists()
    assert two.stats["distributed"]["job_sends"] == 2
    _same(two, one)


def test_losing_the_job_more_often_than_it_is_sent_is_a_clean_error(tmp_path, monkeypatch,
                                                                    client_device, scene):
    import wspd_cl.pipeline.distributed as dist
    monkeypatch.setenv(KILL_HOOK, str(tmp_path / "died"))
    monkeypatch.setattr(dist, "JOB_SENDS", 1)
    with _cluster(n_workers=1) as cluster, distributed.Client(cluster) as client:
        with pytest.raises(UserError, match="lost the render's shared data 1 time "):
            render_distributed(scene, client, client_device, make_method("brute", seed=0),
                               replace(SETTINGS, vpl_count=200), batch=40)


def test_cli_local_cluster_writes_the_one_process_image(tmp_path):
    args = [str(SCENES / "cornell_box.toml"), "--vpls", "800", "--resolution", "16x12", "-q",
            "--method", "wspd"]
    assert exit_code(["render", *args, "-o", str(tmp_path / "one.exr")]) == 0
    assert exit_code(["render", *args, "--scheduler", "local:2", "-o", str(tmp_path / "two.exr"),
                      "--stats", str(tmp_path / "s.json")]) == 0
    np.testing.assert_array_equal(read_image(tmp_path / "two.exr"), read_image(tmp_path / "one.exr"))
    import json
    stats = json.loads((tmp_path / "s.json").read_text())
    assert stats["distributed"]["workers"] == 2


def _one_line_error(capsys, tmp_path, args):
    out = tmp_path / "x.exr"
    code = exit_code(["render", str(SCENES / "cornell_box.toml"), "--vpls", "100",
                      "--resolution", "8x8", "-q", "-o", str(out), *args])
    err = capsys.readouterr().err
    assert code == 2 and len(messages(err)) == 1 and "Traceback" not in err, err
    assert not out.exists()
    return err


def test_no_scheduler_is_a_clean_error(tmp_path, capsys):
    err = _one_line_error(capsys, tmp_path, ["--scheduler", "tcp://127.0.0.1:9",
                                             "--scheduler-timeout", "2"])
    assert "cannot reach the scheduler" in err


def test_no_workers_is_a_clean_error_after_the_timeout(tmp_path, capsys):
    with distributed.LocalCluster(n_workers=0, dashboard_address=":0") as empty:
        err = _one_line_error(capsys, tmp_path, ["--scheduler", empty.scheduler_address,
                                                 "--scheduler-timeout", "2"])
    assert "no worker joined within 2 s" in err


def test_a_worker_without_its_device_names_itself(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("WSPD_CL_DEVICE", "nosuchdevice")     # inherited by the workers ...
    with _cluster() as cluster:
        monkeypatch.delenv("WSPD_CL_DEVICE")                  # ... not by the client
        err = _one_line_error(capsys, tmp_path, ["--scheduler", cluster.scheduler_address])
    assert "worker tcp://" in err and "nosuchdevice" in err


@pytest.mark.parametrize("spec, message", [("local:0", "needs N >= 1"), ("nowhere", "use tcp://")])
def test_bad_scheduler_specs(spec, message):
    with pytest.raises(UserError, match=message):
        with connect(spec, timeout=1):
            pass


def test_scheduler_options_are_checked(tmp_path, capsys):
    assert "--scheduler-timeout applies to --scheduler only" in _one_line_error(
        capsys, tmp_path, ["--scheduler-timeout", "3"])


def test_a_worker_uploads_the_shipped_packed_scene_without_packing_it(client_device, scene,
                                                                        monkeypatch):
    """What a worker receives holds the packed scene only (no Scene, BVH or G-buffer); its
    DeviceShading uploads it as it is and shades the one-process image."""
    import pickle

    from wspd_cl.pipeline.distributed import shipped
    from wspd_cl.pipeline.render import DeviceShading, assemble, prepare_render
    from wspd_cl.tracing.packed_scene import PackedScene
    method = make_method("wspd-tiles", seed=0)
    one = render(scene, client_device, method, SETTINGS)
    prep, _ = prepare_render(scene, [client_device], method, SETTINGS)
    job = pickle.loads(pickle.dumps(shipped(prep)))
    assert job.scene is None and job.bvh is None and job.gbuf is None
    monkeypatch.setattr(PackedScene, "pack", classmethod(lambda *a: pytest.fail("packed again")))
    worker = DeviceShading(Device(client_device.context), job)       # a device of its own
    _same(assemble(prep, [worker.shade(o, c) for o, c in job.batches()]), one)
