"""Spec and option mistakes: one line, exit 2, found before anything is computed; the
episode count is known before expansion (pe_mujoco.studies.sweep.spec,
pe_mujoco.studies.sweep.runner)."""

from __future__ import annotations

import time
import tracemalloc

import pytest

from pe_mujoco.cli.main import main
from pe_mujoco.studies.sweep import count_episodes, expand_params, iter_params, parse_spec

BASE = 'base = "pursuit-case2"\n'


def _sweep(tmp_path, text, *extra):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return main(["sweep", str(p), "--out", str(tmp_path / "o"), "--no-progress", *extra])


def _one_line(capsys, *words):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pe-mujoco: error:"), err
    for w in words:
        assert w in err[0], err[0]


@pytest.mark.parametrize(
    "text, word",
    [
        (BASE + "models = 3", "models"),
        ("set = 3\n" + BASE, "set = 3"),
        ("grid = [1, 2]\n" + BASE, "grid"),
        ('random = "x"\n' + BASE, "random"),
        (BASE + "[smoke]\nset = 3", "set = 3"),
        (BASE + "[random]\nn = 5", "no distributions"),
        (BASE + '[grid]\n"law.k" = [0.1, -1.0]', "k"),
    ],
)
def test_bad_spec_is_one_line_exit_2(tmp_path, capsys, text, word):
    extra = ["--smoke"] if "[smoke]" in text else []
    assert _sweep(tmp_path, text, *extra) == 2
    _one_line(capsys, word)
    assert not (tmp_path / "o" / "results.csv").exists()


@pytest.mark.parametrize(
    "extra, word",
    [
        (["--limit", "-1"], "--limit"),
        (["--workers", "-1"], "0 for all cores"),
        (["--address", "127.0.0.1:1"], "--backend ray"),
    ],
)
def test_bad_options_are_one_line_exit_2(tmp_path, capsys, extra, word):
    assert _sweep(tmp_path, BASE, *extra) == 2
    _one_line(capsys, word)


def test_bad_ray_address_is_refused_in_seconds(tmp_path, capsys):
    pytest.importorskip("ray")
    t0 = time.perf_counter()
    assert _sweep(tmp_path, BASE, "--backend", "ray", "--address", "127.0.0.1:1") == 2
    assert time.perf_counter() - t0 < 10
    _one_line(capsys, "no Ray cluster answers")


def test_an_address_where_something_else_answers_is_refused_in_seconds(tmp_path, capsys):
    """Issue 19: a port that accepts connections but is no Ray cluster (here a gRPC server
    without Ray's services, as a proxy or another service answers "unimplemented") is one
    line and exit 2 within seconds, before ray.init (which retries 20 s, 20 log lines) and
    before any work; so is a port that accepts and never speaks."""
    pytest.importorskip("ray")
    import socket
    from concurrent.futures import ThreadPoolExecutor

    import grpc

    server = grpc.server(ThreadPoolExecutor(max_workers=1))
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    try:
        t0 = time.perf_counter()
        rc = _sweep(tmp_path, BASE, "--backend", "ray", "--address", f"127.0.0.1:{port}")
        assert rc == 2 and time.perf_counter() - t0 < 10
        _one_line(capsys, "not a Ray cluster's GCS", "unimplemented", f"127.0.0.1:{port}")
    finally:
        server.stop(0)
    assert not (tmp_path / "o").exists()
    with socket.socket() as silent:  # the kernel accepts; nobody ever answers
        silent.bind(("127.0.0.1", 0))
        silent.listen(4)
        address = f"127.0.0.1:{silent.getsockname()[1]}"
        t0 = time.perf_counter()
        assert _sweep(tmp_path, BASE, "--backend", "ray", "--address", address) == 2
        assert time.perf_counter() - t0 < 15
        _one_line(capsys, "not a Ray cluster's GCS", address)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("address", ["127.0.0.1:99999", ":6379", "host"])
def test_a_malformed_address_is_one_line(tmp_path, capsys, address):
    pytest.importorskip("ray")
    assert _sweep(tmp_path, BASE, "--backend", "ray", "--address", address) == 2
    _one_line(capsys, "allowed HOST:PORT (port 1-65535)")


@pytest.mark.slow
def test_a_running_ray_clusters_address_passes_the_check():
    """The check accepts a real Ray GCS (a local one, with its token authentication)."""
    ray = pytest.importorskip("ray")
    from pe_mujoco.studies.sweep import backends

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        backends._check_address(ray.get_runtime_context().gcs_address)  # no error
    finally:
        ray.shutdown()


def test_limit_reports_what_is_left_for_later(tmp_path, capsys):
    text = BASE + '[set]\nt_final = 1.0\ncapture_radius = 0.1\n[grid]\n"law.k" = [0.1, 0.2, 0.3]'
    assert _sweep(tmp_path, text, "--workers", "1", "--limit", "1") == 0
    err = capsys.readouterr().err
    assert "0 already done, 1 run" in err and "2 left for later" in err
    assert _sweep(tmp_path, text, "--workers", "1") == 0
    assert "1 already done, 2 run" in capsys.readouterr().err


def test_huge_spec_refused_in_well_under_a_second(tmp_path, capsys):
    text = BASE + '[grid]\n"law.k" = [' + ", ".join(str(0.1 + i) for i in range(1000)) + "]\n"
    text += '"ic.rho0" = [' + ", ".join(str(1.0 + i) for i in range(100)) + "]\n"
    text += '[random]\nn = 100\n"ic.gamma0" = { uniform = [-3, 3] }\n'  # 10^7 episodes
    t0 = time.perf_counter()
    assert _sweep(tmp_path, text) == 2
    assert time.perf_counter() - t0 < 0.5
    _one_line(capsys, "10,000,000 episodes", "--max-episodes 10000000")


def test_count_is_exact_and_expansion_streams():
    spec = parse_spec({"base": "pursuit-case2", "models": ["kinematic", "mujoco"], "seeds": 3,
                       "grid": {"law.k": [0.1, 0.2]},
                       "random": {"n": 4, "ic.gamma0": {"uniform": [-3, 3]}}})  # fmt: skip
    assert count_episodes(spec) == len(expand_params(spec)) == 2 * 2 * 4 * 3
    big = parse_spec({"base": "pursuit-case2", "grid": {"law.k": list(range(1, 1001))},
                      "random": {"n": 10_000, "ic.gamma0": {"uniform": [-3, 3]}}})  # fmt: skip
    assert count_episodes(big) == 10_000_000
    tracemalloc.start()
    it = iter_params(big)
    for _ in range(50_000):
        next(it)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 5e6  # bytes: nothing held but the current sample


def test_eta_is_per_model_and_unknown_until_each_model_has_a_timing():
    from pe_mujoco.studies.sweep.runner import _Eta

    eta = _Eta()
    for _ in range(10):
        eta.add("kinematic", 20.0)
        eta.add("mujoco", 20.0)
    for _ in range(10):  # all cheap kinematic episodes done first
        eta.done("kinematic", 20.0, 0.01)
    assert eta.seconds(2) is None and eta.text(2) == "ETA ?"
    eta.done("mujoco", 20.0, 4.0)  # 0.2 wall s per simulated s
    assert eta.seconds(2) == pytest.approx(9 * 20.0 * 0.2 / 2)
    assert eta.text(2) == "ETA 0:18"
