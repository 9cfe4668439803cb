"""`make notebooks` serves the classroom notebooks with JupyterLab: the server the project installs starts
headless on localhost, its REST API lists the three notebooks, and the JupyterLab page is served. The test starts and
stops the server itself, on a free loopback port with a token, and never opens a browser."""

import json
import os
import secrets
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

from processes import free_port, stop

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted(path.name for path in (ROOT / "notebooks").glob("*.ipynb"))


def get(url, token):
    request = urllib.request.Request(url, headers={"Authorization": f"token {token}"})
    with urllib.request.urlopen(request, timeout=10) as response:
        return response.status, response.read()


def test_jupyterlab_serves_the_three_notebooks_on_localhost(tmp_path):
    """The notebooks open in the JupyterLab that the project pins: GET /api/contents/notebooks lists every notebook,
    /lab is served, a request without the token is refused, and the server is stopped by the test."""
    port, token = free_port(), secrets.token_hex(16)
    isolated = {name: str(tmp_path / name)  # nothing of the test's server outlives it
                for name in ("JUPYTER_CONFIG_DIR", "JUPYTER_DATA_DIR", "JUPYTER_RUNTIME_DIR")}
    server = subprocess.Popen(
        [sys.executable, "-m", "jupyterlab", "--no-browser", "--allow-root", "--ServerApp.ip=127.0.0.1",
         f"--ServerApp.port={port}", "--ServerApp.port_retries=0", f"--IdentityProvider.token={token}",
         f"--ServerApp.root_dir={ROOT}"],
        env={**os.environ, **isolated, "HOME": str(tmp_path)}, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + 90
        while True:
            try:
                status, _ = get(f"{base}/api/status", token)
                if status == 200:
                    break
            except (urllib.error.URLError, ConnectionError):
                pass
            assert server.poll() is None, server.stdout.read().decode(errors="replace")[-3000:]
            assert time.time() < deadline, "the Jupyter server did not answer within 90 s"
            time.sleep(0.5)
        status, body = get(f"{base}/api/contents/notebooks", token)
        listed = sorted(item["name"] for item in json.loads(body)["content"] if item["type"] == "notebook")
        assert status == 200 and len(NOTEBOOKS) == 3 and listed == NOTEBOOKS
        status, page = get(f"{base}/lab", token)
        assert status == 200 and b"JupyterLab" in page
        try:
            urllib.request.urlopen(f"{base}/api/contents/notebooks", timeout=10)
            refused = False
        except urllib.error.HTTPError as error:
            refused = error.code in (401, 403)
        assert refused, "the server answered without its token"
    finally:
        stop(server)
    try:  # stopped: nothing listens on its port any more
        urllib.request.urlopen(f"{base}/api/status", timeout=5)
        still_listening = True
    except urllib.error.HTTPError:  # an answer, if only a refusal
        still_listening = True
    except (urllib.error.URLError, ConnectionError):
        still_listening = False
    assert not still_listening
