"""Every command of the ``bash`` blocks of the README and of each page of ``docs/`` runs and
exits 0, each page in a fresh folder of its own with a copy of ``examples/``, in the page's
order: as written when it takes well under a minute, else shortened with the command's own
documented options (:func:`plan` says which and why, and which are left out). A command
:func:`plan` does not know fails the test, so a new one is classified when it is added."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from uavform.cli.main import main

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: A short flight, for the commands that fly one scenario (`--set` is every run command's own).
SHORT = ["--set", "simulation.duration=2"]
#: Runs of a sweep's database the long sweeps fly (`uavform sweep --runs`).
SWEEP_RUNS = "4"
#: Options of a tool to shorten a script of `examples/` with (the script's own arguments).
SCRIPT_OPTIONS = {
    "examples/learn_residual.py": [
        "--generations",
        "1",
        "--population",
        "4",
        "--elite",
        "2",
        "--episodes",
        "2",
        "--test",
        "4",
    ],
    "examples/calibrate.py": ["--dt", "0.02", "--maxiter", "1", "--popsize", "1", "--refine", "0"],
}


def page_commands(page: Path) -> list[str]:
    """The shell commands of ``page``, in order: every line of its ``bash`` blocks, comments
    dropped, ``\\``-continued lines joined, ``&&`` chains split."""
    out = []
    for block in re.findall(r"```bash\n(.*?)```", page.read_text(encoding="utf-8"), re.S):
        for line in block.replace("\\\n", " ").splitlines():
            group: list[str] = []
            for word in [*shlex.split(line, comments=True), "&&"]:
                if word != "&&":
                    group.append(word)
                elif group:
                    out.append(" ".join(shlex.quote(w) for w in group))
                    group = []
    return out


def _replace(words: list[str], option: str, value: str) -> list[str]:
    """``words`` with ``option``'s value set to ``value`` (added when absent)."""
    if option not in words:
        return [*words, option, value]
    at = words.index(option) + 1
    return [*words[:at], value, *words[at + 1 :]]


def plan(command: str) -> list[str] | None:
    """The arguments to run ``command`` with (shortened with its own documented options where
    it would take long), or ``None`` to leave it out, the reason in the comment."""
    words = shlex.split(command)
    while words and re.fullmatch(r"[A-Z_]+=\S*", words[0]):
        words = words[1:]  # an environment setting (PYTHONPATH=src): the test's own is used
    head = " ".join(words[:2])
    if words[0] in ("pip", "pytest", "ruff", "mypy", "bash"):
        return None  # the install and the checks: what this test suite itself runs in CI
    if words[0] == "dask" or "--address" in words:
        return None  # a Dask cluster on other machines (its engine is tested on a local one)
    if "my_controller.py:MyController" in words:
        return None  # the docs' placeholder for the user's own file
    if words[0] == "python":
        if words[1] == "-m":  # the compile-ahead: what the tests' conftest itself runs
            return words
        return [*words, *SCRIPT_OPTIONS.get(words[1], [])]
    if head in ("uavform run", "uavform compare"):
        extra = SHORT if "swarm" not in words else ["--set", "simulation.duration=0.1"]
        if "formation.count=100000" in words:  # a 10^5-UAV swarm: the same path, 10^3 UAVs
            words = [w.replace("formation.count=100000", "formation.count=1000") for w in words]
        if "--runs" in words:  # a comparison over a sweep: its first two runs
            words = _replace(words, "--runs", "2")
        return [*words, *extra]
    if head == "uavform animate":
        return [*words, "--fps", "5"]
    if head == "uavform sweep":
        if "--controller" in words:
            return [*words, "--dry-run"]  # a numpy-path controller: about 10 s a run
        if "multirotor" in words[2]:
            return [*words, "--dry-run"]  # RotorPy's multirotor: about 21 s a run, 40 of them
        return _replace(words, "--runs", SWEEP_RUNS)
    if head in ("uavform sweep-report", "uavform show", "uavform scenarios", "uavform replay"):
        if "multirotor" in command:
            return None  # its sweep above is a dry run: no database
        return words
    if head == "uavform suite-report":
        return words
    if head == "uavform suite":
        if "--search" in words:
            return None  # the cross-entropy search flies about 200 runs per entrant
        return [*_replace(words, "--first", "1"), "--family", "traffic"]
    raise AssertionError(f"the command {command!r} is not classified in plan()")


def _folder(page: Path, base: Path) -> Path:
    """A fresh working folder for ``page`` with a copy of ``examples/`` and, for a page whose
    commands read ``runs/paper`` (animate, replay), a short paper run there (so that each of
    its commands also runs alone)."""
    here = base / page.stem
    here.mkdir()
    shutil.copytree(ROOT / "examples", here / "examples")
    if not any("runs/paper" in c for c in page_commands(page)):
        return here
    cwd = Path.cwd()
    os.chdir(here)
    try:
        assert main(["run", "paper", *SHORT, "--no-figures"]) == 0
    finally:
        os.chdir(cwd)
    return here


@pytest.fixture(scope="module")
def folders(tmp_path_factory: pytest.TempPathFactory) -> dict[Path, Path]:
    """Page → its working folder, made on the page's first command."""
    return {}


COMMANDS = [(page, command) for page in PAGES for command in page_commands(page)]


def test_the_pages_have_commands_and_each_is_classified() -> None:
    by_page = {page: [c for p, c in COMMANDS if p == page] for page in PAGES}
    assert len(by_page[ROOT / "README.md"]) > 15
    assert sum(bool(c) for c in by_page.values()) >= 10
    for _, command in COMMANDS:
        plan(command)


@pytest.mark.parametrize("page, command", COMMANDS, ids=[f"{p.stem}: {c}" for p, c in COMMANDS])
def test_a_documented_command_exits_0(
    page: Path,
    command: str,
    folders: dict[Path, Path],
    tmp_path_factory: pytest.TempPathFactory,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    args = plan(command)
    if args is None:
        pytest.skip("left out: see plan()")
    if "multirotor" in command:
        pytest.importorskip("rotorpy")
    if "--format" in args and "mp4" in args:
        pytest.importorskip("imageio_ffmpeg")
    if "learn_residual" in command:
        pytest.importorskip("gymnasium")
    if page not in folders:
        folders[page] = _folder(page, tmp_path_factory.mktemp("pages"))
    monkeypatch.chdir(folders[page])
    if args[0] == "uavform":
        assert main(args[1:]) == 0, command
    else:  # a Python script of examples/, or a module run with -m
        env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
        done = subprocess.run([sys.executable, *args[1:]], capture_output=True, text=True,
                              env=env)  # fmt: skip
        assert done.returncode == 0, done.stderr
