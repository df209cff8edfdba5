"""The manual (MkDocs, ``docs/`` and ``mkdocs.yml``) builds without a warning, and every code
example in it and in the README runs with the output it shows.

Examples are fenced blocks:

* ``pycon``: a ``>>>`` session, checked with :mod:`doctest` (ELLIPSIS, NORMALIZE_WHITESPACE);
* ``console``: ``$ command`` lines run by bash in the page's temporary folder (``studies/`` and
  ``benchmarks/`` linked in, so ``python studies/...`` works as from the top), each followed by
  the output it must print (stdout and stderr together, blank lines and runs of blanks
  ignored; ``...`` in a line matches anything, a line of only ``...`` any lines); a command
  must exit 0, so an error example ends with ``; echo "exit status $?"``;
* ``toml``: parsed; a complete scenario (``[orbit]``, ``[maneuver]``, ``[measurements]``) is
  validated by the scenario parser;
* a block after ``<!-- file: NAME -->`` is written to NAME in the page's folder for the blocks
  after it (``<!-- file: NAME, invalid -->``: a scenario that is wrong on purpose, not validated);
* a block after ``<!-- skip: REASON -->`` is shown and not run (brahe truth or minutes of
  compute); ``python``, ``bash`` and ``sh`` blocks must be skipped that way, so no example is
  left unchecked by accident.

Blocks of one page run in order in one folder, so a page's examples may build on each other.
"""

from __future__ import annotations

import doctest
import os
import re
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = sorted([ROOT / "README.md", *(p for p in (ROOT / "docs").rglob("*.md") if "hooks" not in p.parts)])
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
FAST_S = 30.0
"""The longest a runnable example may take: anything slower is shown with ``<!-- skip: ... -->``."""

_FENCE = re.compile(r"^(?P<indent> *)```(?P<lang>[\w-]*)\s*$")
_DIRECTIVE = re.compile(r"^\s*<!--\s*(?P<what>skip|file):\s*(?P<arg>.+?)\s*-->\s*$")
MUST_SKIP = {"python", "py", "bash", "sh", "shell"}


@dataclass
class Block:
    page: Path
    line: int
    lang: str
    text: str
    skip: str | None = None
    file: str | None = None
    invalid: bool = False

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """The fenced blocks of a Markdown page with the directive on the line before each."""
    lines = page.read_text().splitlines()
    out, i = [], 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, lang, start = m.group("indent"), m.group("lang"), i
        j = i + 1
        while j < len(lines) and lines[j].rstrip() != indent + "```":
            j += 1
        body = "\n".join(x[len(indent):] if x.startswith(indent) else x for x in lines[i + 1:j]) + "\n"
        prev = next((lines[k] for k in range(start - 1, -1, -1) if lines[k].strip()), "")
        d = _DIRECTIVE.match(prev)
        b = Block(page, start + 1, lang, body)
        if d and d.group("what") == "skip":
            b.skip = d.group("arg")
        elif d:
            name, _, flag = d.group("arg").partition(",")
            b.file, b.invalid = name.strip(), flag.strip() == "invalid"
        out.append(b)
        i = j + 1
    return out


def _session(text: str) -> list[tuple[str, str]]:
    """``(command, expected output)`` pairs of a console block."""
    pairs: list[tuple[str, list[str]]] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("$ "):
            cmd = line[2:]
            while cmd.endswith("\\") and i + 1 < len(lines):
                i += 1
                cmd = cmd[:-1] + " " + lines[i].strip()
            pairs.append((cmd, []))
        elif pairs:
            pairs[-1][1].append(line)
        elif line.strip():
            raise AssertionError(f"console block: output before the first '$ ' command: {line!r}")
        i += 1
    return [(c, "\n".join(o).strip("\n") + "\n" if any(x.strip() for x in o) else "") for c, o in pairs]


def _env() -> dict:
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["PYTHONUNBUFFERED"] = "1"  # stdout and stderr in the order they were written
    env["COLUMNS"] = "100"
    env["NO_MKDOCS_2_WARNING"] = "1"
    return env


def _lines(text: str) -> list[str]:
    """Non-blank lines with runs of blanks collapsed (tables may be re-aligned)."""
    return [re.sub(r"\s+", " ", x).strip() for x in text.splitlines() if x.strip()]


def matches(want: str, got: str) -> bool:
    """The shown output against the printed one: ``...`` inside a line matches anything, a line
    that is only ``...`` any number of lines (none included)."""
    pattern, dots = "", False
    for line in _lines(want):
        if line == "...":
            pattern, dots = pattern + "...", True
            continue
        pattern += ("\n" if pattern and not dots else "") + line
        dots = False
    return doctest.OutputChecker().check_output(pattern + "\n", "\n".join(_lines(got)) + "\n", doctest.ELLIPSIS)


def run_console(b: Block, cwd: Path) -> list[str]:
    errors = []
    for cmd, want in _session(b.text):
        p = subprocess.run(["bash", "-c", cmd], cwd=cwd, env=_env(), stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, timeout=300)
        got = p.stdout
        if p.returncode != 0:
            errors.append(f"{b.where}: `{cmd}` exited {p.returncode}:\n{got}")
        elif want and not matches(want, got):
            errors.append(f"{b.where}: `{cmd}` printed\n{got}\nexpected\n{want}")
    return errors


def run_pycon(b: Block, cwd: Path, globs: dict) -> list[str]:
    test = doctest.DocTestParser().get_doctest(b.text, globs, b.where, str(b.page), b.line)
    report: list[str] = []
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    old = Path.cwd()
    os.chdir(cwd)
    try:
        runner.run(test, out=report.append, clear_globs=False)
    finally:
        os.chdir(old)
    return [f"{b.where}: doctest failed\n" + "".join(report)] if runner.failures else []


def check_toml(b: Block) -> list[str]:
    from oed.scenario import scenario_from_dict

    try:
        doc = tomllib.loads(b.text)
    except tomllib.TOMLDecodeError as exc:
        return [f"{b.where}: not TOML: {exc}"]
    if {"orbit", "maneuver", "measurements"} <= set(doc) and not b.invalid:
        try:
            scenario_from_dict(doc, source="manual.toml")
        except Exception as exc:  # noqa: BLE001 - reported as the example's failure
            return [f"{b.where}: not a valid scenario: {exc}"]
    return []


def _run_page(page: Path, tmp: Path) -> tuple[list[str], dict]:
    errors, globs, times = [], {"__name__": "__manual__"}, {}
    for folder in ("studies", "benchmarks"):  # `python studies/...` as from the repository's top
        if (ROOT / folder).is_dir() and not (tmp / folder).exists():
            (tmp / folder).symlink_to(ROOT / folder)
    for b in blocks(page):
        t0 = time.perf_counter()
        if b.skip:
            continue
        if b.file:
            (tmp / b.file).write_text(b.text)
        if b.lang in MUST_SKIP:
            errors.append(f"{b.where}: a ```{b.lang} block is never run: write it as ```pycon / ```console, "
                          "or mark it <!-- skip: REASON -->")
        elif b.lang == "console":
            errors += run_console(b, tmp)
        elif b.lang == "pycon":
            errors += run_pycon(b, tmp, globs)
        elif b.lang == "toml":
            errors += check_toml(b)
        elif not b.file and re.search(r"^(\$ |>>> )", b.text, re.M):
            errors.append(f"{b.where}: a ```{b.lang or 'plain'} block with commands: use ```console or ```pycon")
        times[b.where] = time.perf_counter() - t0
    slow = {w: t for w, t in times.items() if t > FAST_S}
    errors += [f"{w}: took {t:.1f} s, more than {FAST_S:g} s: mark it <!-- skip: ... -->" for w, t in slow.items()]
    return errors, times


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_examples_run_and_print_what_they_show(page, tmp_path):
    errors, _ = _run_page(page, tmp_path)
    assert not errors, "\n\n".join(errors)


def test_most_examples_run_and_every_skip_says_why():
    runnable = [b for p in PAGES for b in blocks(p) if b.lang in MUST_SKIP | {"console", "pycon"}]
    skipped = [b for b in runnable if b.skip]
    assert len(runnable) >= 20, f"only {len(runnable)} examples in the manual"
    assert len(skipped) < len(runnable) / 2, f"{len(skipped)} of {len(runnable)} examples are skipped"
    for b in skipped:
        assert len(b.skip) >= 10, f"{b.where}: say why the example is skipped"


def test_the_output_matcher():
    got = "\nTable 1   gap 0.09%, 0.7 s\ndrag   0.0873\nwrote out/x.json\n"
    assert matches("...\nTable 1 gap 0.09%, ... s\n...\n", got)
    assert matches("Table 1 gap ...\ndrag 0.0873\n...", got)
    assert not matches("Table 1 gap ...\ndrag 0.0874\n...", got)
    assert not matches("drag 0.0873\nTable 1 ...", got)  # order counts
    assert matches("...\nwrote out/x.json", got) and not matches("wrote out/x.json", got)


def test_the_runner_catches_a_wrong_output(tmp_path):
    """A console example whose shown output differs from the command's fails the page."""
    page = tmp_path / "page.md"
    page.write_text("```console\n$ echo 'thrust 25 um/s^2'\nthrust 24 um/s^2\n```\n\n"
                    "<!-- skip: shown only -->\n```console\n$ false\n```\n\n"
                    "```pycon\n>>> 1 + 1\n3\n\n```\n\n```bash\nls\n```\n")
    errors, _ = _run_page_at(page, tmp_path)
    assert len(errors) == 3 and "printed" in errors[0] and "doctest" in errors[1] and "never run" in errors[2]


def _run_page_at(page: Path, tmp: Path):
    global ROOT
    saved, ROOT = ROOT, page.parent
    try:
        return _run_page(page, tmp)
    finally:
        ROOT = saved


def test_the_site_builds_without_a_warning(tmp_path):
    """``mkdocs build --strict``: a broken link, a missing page, a docstring mkdocstrings cannot
    render or a page missing from the nav fails the build; any other warning fails the test."""
    site = tmp_path / "site"
    p = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)], cwd=ROOT,
                       env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=600)
    assert p.returncode == 0, p.stdout
    warnings = [line for line in p.stdout.splitlines() if "WARNING" in line]
    assert not warnings, "\n".join(warnings)
    page = (site / "reference" / "scenario" / "index.html").read_text()
    from oed.scenario.keys import KEYS

    missing = [f"{k.table}.{k.name}" for k in KEYS if f"<code>{k.name}</code>" not in page]
    assert not missing, f"the generated scenario reference lacks {missing}"
    api = (site / "reference" / "python-api" / "index.html").read_text()
    assert "load_scenario" in api and "read_measurements" in api


def test_readme_is_a_front_door():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    for page in [ROOT / "README.md", *PAGES]:
        body = page.read_text()
        assert not re.search(r"\b[Ii]ssues?\s*#?\d", body), f"{page.name}: an issue number"
        assert not re.search(r"(?<![\w/&])#\d+\b", body), f"{page.name}: a '#N' reference"
        assert not re.search(r"re-measured|session \d+", body, re.I), f"{page.name}: history belongs in CHANGELOG.md"
    for link in re.findall(r"\]\((docs/[^)#]+)", text):
        assert (ROOT / link).is_file(), f"README links to a missing {link}"
