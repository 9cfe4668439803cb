"""Fix numpy's, torch's and MKL's code paths (code_paths.py) before any test module imports them: a run trained in
the test process then takes the same kernels as one in a `python rest.py` child process."""

import code_paths  # noqa: F401
