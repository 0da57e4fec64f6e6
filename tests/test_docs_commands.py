"""Every shell command and Python block of README.md and docs/ runs as written, page by page
from a fresh folder, and what a page quotes of a command's output is what it prints.

A fenced ``bash`` or ``python`` block runs unless the comment above it says why not:
``<!-- docs-test: network ... -->`` (it needs an API key, an endpoint, a download or an
install) or ``<!-- docs-test: minutes ... -->`` (it takes minutes on 2 cores). Such blocks
are listed in :data:`NOT_RUN`, so that marking one more is a visible change; their acjax
commands are still parsed by acjax's own parser. Other comments above a block:
``files PATH ...`` copies those files of the repository into the folder first (``PATH=NAME``
saves one as NAME: a page that says "save this as NAME"), and ``prints "TEXT"`` (one or
more) requires TEXT in what the block's commands print. The blocks of a page share its
folder, in page order, as a reader who follows the page does. An ``acjax`` command runs in
this process (``acjax.cli.main``, the console script's own function), so that it pays no
interpreter start-up; any other command must be in a marked block."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from acjax.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
PAGES = ["README.md", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md"))]
RUNNABLE = ("bash", "python")
LANGUAGES = (*RUNNABLE, "text", "yaml")  #: a fence says which: an unlabelled one is an error
REASONS = ("network", "minutes")
MARKER_WORDS = (*REASONS, "files", "prints")
OPERATORS = set("();<>|&")  #: shell operators, which this runner does not interpret

#: The blocks that are not run, by page and first line, with the marker's reason
NOT_RUN = {
    ("README.md", 'pip install -e ".[test]"'): "network",
    ("README.md", "git clone https://github.com/ControlAgent/ControlAgent"): "network",
    ("docs/getting-started.md", "python -m venv .venv && . .venv/bin/activate"): "network",
    ("README.md", "acjax simulate --plant dc_motor --controller P --param Kp=12.75 --json  "
                  "# one Monte Carlo"): "minutes",
    ("docs/getting-started.md", "ACJAX_FUZZ_EXAMPLES=50 python -m pytest -q "
                                "tests/test_fuzz_workflow.py   # 50 more a plant"): "minutes",
    ("docs/getting-started.md", "DEEPSEEK_API_KEY=... acjax run --plant ball_beam "
                                "--model deepseek-v3"): "network",
    ("docs/models.md", "export DEEPSEEK_API_KEY=...              # read from the environment, "
                       "never logged"): "network",
    ("docs/models.md", "acjax run --plant ball_beam --controllers FSF --model my-model "
                       "--models-file my.yaml"): "network",
    ("docs/models.md", 'CMAKE_ARGS="-DLLAVA_BUILD=OFF -DCMAKE_PROJECT_llama.cpp_INCLUDE='
                       "'$PWD/orchestrator/llm/llama_cpp_no_common.cmake' -DGGML_NATIVE=OFF "
                       '-DGGML_AVX2=ON -DGGML_AVX512=OFF -DGGML_AMX_TILE=OFF -DGGML_AMX_INT8=OFF '
                       '-DGGML_AMX_BF16=OFF" \\'): "network",
    ("docs/studies.md", "acjax sweep --plant double_pendulum --controllers FSF \\"): "network",
    ("docs/studies.md", "git clone https://github.com/ControlAgent/ControlAgent"): "network",
    ("docs/studies.md", 'pip install -e ".[ray]"'): "network",
}  # fmt: skip

FENCE = re.compile(r"^(\s*)```(\w*)\s*$")
MARKER = re.compile(r"^\s*<!--\s*docs-test:\s*(.*?)\s*-->\s*$")


@dataclass
class Block:
    """A fenced block of a page: where it starts, its language, its text and the
    ``docs-test`` comments right above it."""

    page: str
    line: int
    lang: str
    text: str
    markers: list[str] = field(default_factory=list)

    @property
    def first_line(self) -> str:
        return self.text.splitlines()[0] if self.text else ""

    @property
    def reason(self) -> str | None:
        """Why it is not run (a :data:`REASONS` word), or None."""
        words = [m.split()[0] for m in self.markers if m.split()[0] in REASONS]
        return words[0] if words else None

    def files(self) -> list[str]:
        return [p for m in self.markers if m.startswith("files ") for p in m.split()[1:]]

    def quotes(self) -> list[str]:
        return [q for m in self.markers if m.startswith("prints ")
                for q in re.findall(r'"([^"]*)"', m)]  # fmt: skip

    def where(self) -> str:
        return f"{self.page}:{self.line}"


def blocks(page: str) -> list[Block]:
    """The page's fenced blocks with their markers (a snippet include alone is not a
    block: the file it includes is the page's, checked where it is tested). A marker that
    does not parse, names no known word, or is not right above a fence is an error, as is
    a fence without a language or one left open."""
    lines = (ROOT / page).read_text().splitlines()
    out, markers, i = [], [], 0
    while i < len(lines):
        where = f"{page}:{i + 1}"
        if m := MARKER.match(lines[i]):
            words = m.group(1).split()
            assert words and words[0] in MARKER_WORDS, f"{where}: unknown docs-test marker"
            assert words[0] != "prints" or '"' in m.group(1), f"{where}: prints what?"
            markers.append(m.group(1))
        elif lines[i].lstrip().startswith("<!--") and "docs-test" in lines[i]:
            raise AssertionError(f"{where}: a docs-test marker is one line <!-- docs-test: ... -->")
        elif f := FENCE.match(lines[i]):
            assert f.group(2) in LANGUAGES, f"{where}: a fence names its language {LANGUAGES}"
            indent, end = f.group(1), i + 1
            while end < len(lines) and not re.match(rf"^{indent}```\s*$", lines[end]):
                end += 1
            assert end < len(lines), f"{where}: the fence is never closed"
            text = "\n".join(x[len(indent):] for x in lines[i + 1 : end])
            if not all(x.strip().startswith("--8<--") for x in text.splitlines() if x.strip()):
                out.append(Block(page, i + 1, f.group(2), text, markers))
            markers, i = [], end
        elif lines[i].strip():
            assert not markers, f"{where}: the docs-test markers above are not above a fence"
        i += 1
    return out


def commands(text: str) -> list[list[str]]:
    """A shell block's commands as argument lists (continuation lines joined, comments
    dropped, shell operators split off)."""
    def split(line: str) -> list[str]:  # an unquoted operator is a word of its own
        lex = shlex.shlex(line, posix=True, punctuation_chars=True)
        lex.whitespace_split = True
        return list(lex)

    lines = re.sub(r"\\\n", " ", text).splitlines()
    return [words for words in map(split, lines) if words]


def _acjax_argv(words: list[str]) -> tuple[dict[str, str], list[str]] | None:
    """``(environment, argv)`` of an acjax command line (``VAR=value ... acjax ARGS``), or
    None for any other command or for shell syntax this runner does not speak."""
    env = {}
    while words and re.fullmatch(r"[A-Z_][A-Z0-9_]*=.*", words[0]):
        key, _, value = words.pop(0).partition("=")
        env[key] = value
    if not words or words[0] != "acjax" or any(set(w) <= OPERATORS for w in words):
        return None
    return env, words[1:]


def _run_acjax(env: dict[str, str], argv: list[str], folder: Path) -> int:
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    if getattr(build_parser().parse_args(argv), "cache_command", None) == "clear":
        # the suite's own compilation cache stays: the command clears a folder of its own
        saved.setdefault("ACJAX_CACHE_DIR", os.environ.get("ACJAX_CACHE_DIR"))
        os.environ["ACJAX_CACHE_DIR"] = str(folder / ".cache-to-clear")
    try:
        return main(argv)
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def all_blocks() -> list[Block]:
    return [b for page in PAGES for b in blocks(page) if b.lang in RUNNABLE]


def test_the_blocks_not_run_are_the_listed_ones_and_their_commands_parse():
    marked = {(b.page, b.first_line): b.reason for b in all_blocks() if b.reason}
    assert marked == NOT_RUN
    parser = build_parser()
    for block in all_blocks():
        if block.lang != "bash":
            continue
        for words in commands(block.text):
            parsed = _acjax_argv(list(words))
            if parsed is None:
                assert block.reason, f"{block.where()}: {shlex.join(words)} is no acjax " \
                                     "command: mark its block network or minutes"  # fmt: skip
                continue
            try:
                parser.parse_args(parsed[1])
            except SystemExit as exc:
                pytest.fail(f"{block.where()}: acjax rejects {shlex.join(words)} ({exc})")


@pytest.mark.parametrize("page", sorted({b.page for b in all_blocks() if not b.reason}))
def test_each_pages_blocks_run_as_written(page, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", list(sys.path))  # main() adds the folder to it
    modules = set(sys.modules)
    try:
        for block in blocks(page):
            if block.lang not in RUNNABLE or block.reason:
                continue
            for name in block.files():  # PATH, or PATH=NAME: saved as NAME
                source, _, target = name.partition("=")
                (tmp_path / (target or source)).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy(ROOT / source, tmp_path / (target or source))
            printed = []
            if block.lang == "python":
                exec(compile(block.text, block.where(), "exec"), {"__name__": "__main__"})
                out = capsys.readouterr()
                printed.append(out.out + out.err)
            else:
                for words in commands(block.text):
                    parsed = _acjax_argv(list(words))
                    assert parsed, f"{block.where()}: {shlex.join(words)} is no acjax command"
                    code = _run_acjax(*parsed, tmp_path)
                    out = capsys.readouterr()
                    printed.append(out.out + out.err)
                    assert code == 0, f"{block.where()}: {shlex.join(words)} exited {code}:\n" \
                                      f"{out.err[-2000:]}"  # fmt: skip
            text = "\n".join(printed)
            for quote in block.quotes():
                assert quote in text, \
                    f"{block.where()} quotes {quote!r}; it printed (the end):\n{text[-4000:]}"
    finally:
        for name in set(sys.modules) - modules:  # a page's own plant modules
            if getattr(sys.modules[name], "__file__", "") and \
                    str(tmp_path) in (sys.modules[name].__file__ or ""):  # fmt: skip
                del sys.modules[name]


def _bench_ladders():
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_ladders", ROOT / "bench/bench_ladders.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_readme_verdict_rows_the_suite_does_not_run_are_the_ladder_benchs_checks():
    """README's verdict table quotes four ladders; the quickstart runs ball_beam's, and
    ``bench/bench_ladders.py`` runs each row's command and fails where its verdict cell does
    not say what the run printed (minutes on 2 cores, so not here)."""
    bench = _bench_ladders()
    rows = bench.readme_rows((ROOT / "README.md").read_text())
    assert set(rows) == {(plant, " ".join(extra)) for plant, extra in bench.LADDERS.items()}
    three = {"I": "met", "II": "met", "III": "met"}
    verdicts = {"P": dict.fromkeys(three, "not met"), "PI": dict.fromkeys(three, "not met"),
                "PD": three, "FSF": {"I": "met", "II": "not converged", "III": "met"}}
    phrases = bench.verdict_phrases(verdicts)
    assert phrases == ["FSF: I met, II not converged, III met", "P and PI not met",
                       "PD meets I, II and III"]  # fmt: skip
    assert all(p in rows["dc_motor", ""] for p in phrases[1:])
    summary = {"limit": [0.89259, {"u_max": 24}], "gap": 4.2e-9, "name": "PD 7"}
    assert bench.unbacked_numbers("0.8926 within 24 V, gap 4e-9, I and II", summary) == []
    assert bench.unbacked_numbers("0.8927 within 12 V and PD7", summary) == ["0.8927", "12"]


def test_the_local_extras_build_flags_are_the_same_everywhere():
    """The llama-cpp-python build flags are written in three places a user or CI reads: the
    models page, ``serve-local``'s install hint and ``.ci/run``; they must say the same."""
    from orchestrator.llm.local import INSTALL_HINT

    flags = re.compile(r'CMAKE_ARGS="([^"]*)"')
    found = {
        "docs/models.md": flags.findall((ROOT / "docs/models.md").read_text()),
        "INSTALL_HINT": flags.findall(INSTALL_HINT),
        ".ci/run": flags.findall((ROOT / ".ci/run").read_text()),
    }
    assert all(len(f) == 1 for f in found.values()), found
    assert len({f[0] for f in found.values()}) == 1, found
    assert "-DLLAVA_BUILD=OFF" in found["INSTALL_HINT"][0]
    # the file the flags name for llama.cpp's build, from the checkout's root
    include = re.search(r"INCLUDE='\$PWD/([^']+)'", found["INSTALL_HINT"][0])
    assert include, found["INSTALL_HINT"]  # quoted: a checkout's path may hold spaces
    assert "LLAMA_BUILD_COMMON OFF" in (ROOT / include.group(1)).read_text()
