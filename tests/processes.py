"""What the tests that start servers (JupyterLab, a Ray cluster) share: a free loopback port, and stopping a child;
and what the studies' tests share: a study's script loaded as a module."""

import importlib.util
import socket
import subprocess
from pathlib import Path


def free_port(host="127.0.0.1"):
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def stop(process, seconds=30):
    """Terminate a child process, and kill it if it has not ended within `seconds`."""
    process.terminate()
    try:
        process.wait(timeout=seconds)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def load_study(name):
    """studies/<name>.py as its own module, as the script runs (not studies.<name>)."""
    spec = importlib.util.spec_from_file_location(name, Path(__file__).resolve().parents[1] / "studies" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
