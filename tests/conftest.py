"""Shared set-up: the suite runs as the CLI does, float64 and one host device per core, with
its own persistent compilation cache (one for the session, shared by the subprocesses it
starts), so that no test reads or fills the user's."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile

import numpy as np
import pytest

import acjax

os.environ.setdefault("ACJAX_CACHE_DIR", tempfile.mkdtemp(prefix="acjax-test-cache-"))
acjax.configure()


@pytest.fixture
def compiled_controller(tmp_path):
    """A controller's C header (``acjax export --format c``) compiled with the system
    compiler and stepped: ``run(header, inputs [T, width], target)`` gives its commands [T].
    Skips, saying why, where the machine has no C compiler."""

    def run(header: str, inputs, target: float, width: int = 1) -> np.ndarray:
        compiler = shutil.which("cc") or shutil.which("gcc")
        if compiler is None:
            pytest.skip("no C compiler on this machine (cc or gcc)")
        (tmp_path / "acjax_ctrl.h").write_text(header)
        (tmp_path / "main.c").write_text(
            '#include <stdio.h>\n#include "acjax_ctrl.h"\n'
            f"int main(void) {{\n  acjax_ctrl c;\n  double m[{width}];\n  acjax_ctrl_init(&c);\n"
            f'  while (scanf("{"%lf " * width}", {", ".join(f"&m[{i}]" for i in range(width))})'
            f" == {width})\n"
            f'    printf("%.17g\\n", acjax_ctrl_step(&c, m, {target!r}));\n  return 0;\n}}\n'
        )
        subprocess.run([compiler, "-std=c99", "-O2", "-Wall", "-Werror", "-o", "ctrl", "main.c"],
                       cwd=tmp_path, check=True, capture_output=True)  # fmt: skip
        text = "\n".join(" ".join(map(repr, row)) for row in np.atleast_2d(inputs).tolist())
        out = subprocess.run([str(tmp_path / "ctrl")], input=text, capture_output=True,
                             text=True, check=True).stdout  # fmt: skip
        return np.array(out.split(), float)

    return run
