"""Same seed, same numbers on every x86-64 CPU with AVX2: rest.py fixes numpy's, torch's and MKL's kernel choices
and torch's thread count before they are imported (code_paths.py), so a run whose process is told to pick other
kernels or more threads, as another CPU or another user's environment would, trains to the same eval.json."""

import ast
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest
import torch

import rest
import runs

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = ["--num-skills", "3", "--epochs-per-skill", "2", "--num-envs", "8", "--num-steps", "25", "--num-minibatches",
        "2", "--update-epochs", "2", "--model-steps", "5", "--eval-rollouts", "3", "--eval-repeats", "2",
        "--total-timesteps", "2400", "--seed", "17"]
# What another CPU or environment would choose: no SIMD in torch, MKL's AVX2 branch (Intel's; an AMD CPU runs
# MKL's own choice instead), no AVX2 in numpy, OpenBLAS's SSE3 kernels, and two threads.
OTHER_KERNELS = {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "AVX2", "NPY_DISABLE_CPU_FEATURES": "X86_V3",
                 "OPENBLAS_CORETYPE": "Prescott", "OMP_NUM_THREADS": "2", "MKL_NUM_THREADS": "2"}


def evaluation(tmp_path, name, algo, **environment):
    env = {key: value for key, value in os.environ.items()
           if key not in OTHER_KERNELS and key != "REST_NATIVE_CODE_PATHS"}
    ran = subprocess.run([sys.executable, os.path.join(ROOT, "rest.py"), "--algo", algo, *TINY, "--runs-dir",
                          str(tmp_path), "--run-name", name], capture_output=True, text=True, timeout=300,
                         env={**env, **environment})
    assert ran.returncode == 0, ran.stderr
    with open(tmp_path / name / "eval.json") as f:
        result = json.load(f)
    modules = rest.load_checkpoint(str(tmp_path / name), rest.Args, rest.PROGRESS)[1]["modules"]
    return result, modules


def same_weights(a, b):
    return len(a) == len(b) > 0 and all(x.keys() == y.keys() and all(torch.equal(x[k], y[k]) for k in x)
                                        for x, y in zip(a, b))


@pytest.mark.parametrize("algo", ["rest", "diayn"])
def test_other_kernel_choices_and_thread_counts_train_to_the_same_eval_json(tmp_path, algo):
    (plain, plain_weights), (other, other_weights) = (evaluation(tmp_path, "plain", algo),
                                                      evaluation(tmp_path, "other", algo, **OTHER_KERNELS))
    assert other == plain and same_weights(plain_weights, other_weights)  # every bit of every network
    assert plain["code_paths"]["fixed"] is True and plain["code_paths"]["torch_threads"] == 1
    assert plain["code_paths"]["torch_cpu_capability"] == "AVX2"


def test_the_opt_out_lets_the_kernels_chosen_change_the_numbers(tmp_path):
    """REST_NATIVE_CODE_PATHS=1 hands the choice back to the libraries: told to use other kernels, the same seed then
    trains to other numbers (what the fixed paths prevent), and eval.json says that its paths were not fixed."""
    plain, plain_weights = evaluation(tmp_path, "plain", "rest")
    native, native_weights = evaluation(tmp_path, "native", "rest", REST_NATIVE_CODE_PATHS="1", **OTHER_KERNELS)
    assert native["code_paths"]["fixed"] is False and native["code_paths"]["torch_cpu_capability"] == "DEFAULT"
    assert not same_weights(plain_weights, native_weights)


def test_mkl_and_openblas_run_the_branches_every_cpu_maker_shares_whatever_the_environment_asks():
    """MKL says which branch each call ran (MKL_VERBOSE) and OpenBLAS which kernels it loaded (OPENBLAS_VERBOSE): asked
    for others, a process that imports code_paths first runs MKL's COMPATIBLE branch, the one fixed branch MKL runs
    on Intel and AMD CPUs alike, and OpenBLAS's Haswell kernels, whatever the CPU."""
    program = ("import code_paths, numpy, torch; a = torch.ones(64, 64); print((a @ a).sum().item()); "
               "b = numpy.ones(100); print(b @ b)")
    env = {key: value for key, value in os.environ.items() if key != "REST_NATIVE_CODE_PATHS"}
    ran = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=120, cwd=ROOT,
                         env={**env, **OTHER_KERNELS, "MKL_VERBOSE": "1", "OPENBLAS_VERBOSE": "2"})
    assert ran.returncode == 0, ran.stderr
    output = ran.stdout + ran.stderr
    branches = set(re.findall(r"CNR:([A-Z0-9_]+)", output))
    assert branches == {"COMPATIBLE"}, output[-2000:]
    assert re.findall(r"Core: (\w+)", output) == ["Haswell"], output[-2000:]


def test_numpy_imported_before_code_paths_is_reported_as_not_fixed():
    """numpy picks its kernels (and OpenBLAS its core) when imported: a process that imports it before code_paths
    runs the CPU's own choice, so its eval.json must not say the paths were fixed, and settle() says why."""
    program = ("import numpy, code_paths; print(code_paths.in_use()['fixed']); code_paths.settle()")
    env = {key: value for key, value in os.environ.items() if key != "REST_NATIVE_CODE_PATHS"}
    ran = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=120, cwd=ROOT,
                         env=env)
    assert ran.returncode == 0 and ran.stdout.split() == ["False"], ran.stdout + ran.stderr
    assert "numpy was imported before code_paths" in ran.stderr
    first = subprocess.run([sys.executable, "-c", program.replace("numpy, code_paths", "code_paths, numpy")],
                           capture_output=True, text=True, timeout=120, cwd=ROOT, env=env)
    assert first.returncode == 0 and first.stdout.split() == ["True"] and "note" not in first.stderr, first.stderr


def test_the_normalisers_are_ieee_arithmetic_the_same_on_every_cpu():
    """The observation and reward normalisers multiply by torch.rsqrt (an IEEE square root, then an IEEE division):
    bit for bit numpy's float32 (x - mean) * (1 / sqrt(var + 1e-8)), each operation rounded once, which every CPU
    computes alike. torch.sqrt would not do: it is MKL's vector-math kernel, which starts from the CPU's rsqrtps."""
    generator = torch.Generator().manual_seed(3)
    norm = rest.RunningMeanStd((4096,))
    norm.update(torch.rand(64, 4096, generator=generator) * torch.logspace(-6, 6, 4096))
    x = torch.randn(32, 4096, generator=generator) * 100
    numpy_x, mean, var = x.numpy(), norm.mean.numpy(), norm.var.numpy()
    one = np.float32(1)
    expected = np.clip((numpy_x - mean) * (one / np.sqrt(var + np.float32(1e-8))), -10, 10)
    assert np.array_equal(norm.normalize(x).numpy(), expected)


APPROXIMATE = {"sqrt", "tan", "atan", "asin", "acos", "log2", "log10"}  # MKL vector math from rcpps/rsqrtps


def approximate_calls(source, name):
    """The calls in `source` of a function in APPROXIMATE that is not numpy's or math's, as name:line, and how many
    calls of those names there are in all."""
    calls = [node for node in ast.walk(ast.parse(source)) if isinstance(node, ast.Call)
             and isinstance(node.func, ast.Attribute) and node.func.attr in APPROXIMATE]
    return [f"{name}:{node.lineno}" for node in calls if not (isinstance(node.func.value, ast.Name)
                                                                and node.func.value.id in ("np", "numpy", "math"))], len(calls)


def test_the_training_code_calls_no_vector_math_that_starts_from_an_approximation():
    """rest.py and the code it trains with call none of the torch functions whose MKL vector-math kernels start from
    rcpps or rsqrtps (CPU-maker-dependent approximations): read off their syntax trees, any call of sqrt, tan, atan,
    asin, acos, log2 or log10 that is not numpy's or math's (IEEE or the C library's: the same on every CPU)."""
    assert approximate_calls("y = torch.sqrt(x) + x.tan() + np.sqrt(x)", "example") == (["example:1", "example:1"], 3)
    found, seen = [], 0
    for name in runs.TRAINING_CODE:
        with open(os.path.join(ROOT, name)) as f:
            bad, calls = approximate_calls(f.read(), name)
        found, seen = found + bad, seen + calls
    assert not found and seen > 0  # mazes.py's speed is np.sqrt


def test_the_same_states_in_another_memory_layout_give_the_same_actions():
    """A matrix product's sums depend on its operands' layout (MKL runs another kernel for a column-major one), so
    the normaliser hands the networks row-major states whatever their layout: rest.act on the same states, as a
    row-major array, a column-major one (the maze env's) and a strided view, gives the same actions bit for bit."""
    torch.manual_seed(0)
    args = rest.resolve_args(rest.Args(env_id="DoorMaze-v0", num_skills=3))
    envs, views, training = rest.setup(args, 2, torch.device("cpu"))
    envs.close()
    generator = torch.Generator().manual_seed(1)
    for skill in training.skills:
        skill.obs_rms.update(torch.rand(512, 4, generator=generator) * torch.tensor([1.0, 1.0, 0.01, 0.01]))
    rng, z = np.random.default_rng(2), torch.zeros(6, dtype=torch.long)  # one skill: its rows are not copied
    for _ in range(300):  # batches of 6, as acting in 6 envs: MKL's small-matrix kernels
        states = rng.random((6, 6), dtype=np.float32)
        layouts = [np.ascontiguousarray(states[:, :4]), np.asfortranarray(states[:, :4]), states[:, :4]]
        actions = [rest.act(args, training.skills, torch.as_tensor(x), z, torch.Generator().manual_seed(3))[3]
                   for x in layouts]
        assert all(np.array_equal(actions[0], other) for other in actions[1:])
