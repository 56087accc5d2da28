"""Committed results are consistent with each other and with the README.

* README blocks between ``<!-- results: PATH -->`` and ``<!-- /results -->`` must be a
  contiguous run of lines of the committed file PATH (e.g. a table copied from
  ``results/table1/table.md`` or ``results/bench/uav/bench.md``); every PATH must exist,
  and so must every ``results/...`` path the README names.
* Every compare directory's ``table.md`` shows the numbers of its ``table.csv``, whose
  vmcdp rows are those of its ``summary.csv``; every ``bench.md`` / ``scaling.md`` shows
  the numbers of its CSVs. Numbers are parsed here (units, thousands separators,
  exponents) and compared to the precision they are printed with.
* Every results directory (a folder holding a CSV) has a ``manifest.json`` naming a
  commit of this repository's history, and all of them name the same commit.

Only committed results are read (``git ls-files results/``): a user's own runs under
``results/runs/`` (git-ignored) never make these tests fail.

Directories made before manifests existed, or at another commit, are listed by name
in ``PREDATES_MANIFESTS`` / ``OTHER_COMMIT``; a listed directory that has since been
regenerated fails the test until its entry is removed, so the lists can only shrink.
"""

from __future__ import annotations

import json
import re
import subprocess
import warnings
from pathlib import Path

import pandas as pd
import pytest

from vmcdp_cli.experiment.bench import BENCH_MD_COLUMNS, SCALING_MD_COLUMNS, SLOPES_MD_COLUMNS
from vmcdp_cli.experiment.startup_bench import STARTUP_MD_COLUMNS
from vmcdp_cli.experiment.compare import LABEL

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
README = ROOT / "README.md"

#: Results directories committed before ``vmcdp bench`` wrote a manifest (issue 14). Remove an
#: entry once the directory is regenerated: the test fails while a listed directory has a manifest.
PREDATES_MANIFESTS: set[str] = set()
#: Results directories whose manifest names another commit than the rest (issue 14: the Table 1
#: VI runs were made eight code commits before the ID runs). Same rule: the list can only shrink.
OTHER_COMMIT: set[str] = set()  # every committed result, the 41^6 VI run included, comes from one commit

BLOCK = re.compile(r"<!--\s*results:\s*(\S+)\s*-->\n(.*?)<!--\s*/results\s*-->", re.S)
UNIT_SCALE = {"s": 1.0, "ms": 1e-3, "µs": 1e-6, "us": 1e-6, "B": 1.0, "KiB": 2.0**10, "MiB": 2.0**20,
              "GiB": 2.0**30, "x": 1.0, "m": 1.0, "": 1.0}  # fmt: skip
NUMBER = re.compile(r"^\s*([-+]?[0-9][0-9,]*(?:\.[0-9]*)?(?:[eE][-+]?[0-9]+)?)\s*(µs|us|ms|s|m|B|KiB|MiB|GiB|x)?(?:\s|$)")

# table.md row label -> table.csv metric
ROW_METRICS = {
    "Average CPU time per step": "cpu_time_per_step",
    "Median CPU time per step": "cpu_time_per_step_median",
    "CPU time of the first step": "cpu_time_first_step",
    "Memory (tables, the paper's way)": "memory_table",
    "Memory (measured peak, tracemalloc)": "memory_peak",
    "Performance index": "performance_index",
    "Time ratio to ID-VMC-VI": "time_ratio_to_id-vmc-vi",
    "Memory ratio to ID-VMC-VI (tables)": "memory_ratio_to_id-vmc-vi",
    "Memory ratio to ID-VMC-VI (peak)": "peak_ratio_to_id-vmc-vi",
    "Arrival time": "arrival_time",
    "Steps with no feasible candidate": "infeasible_steps",
    "Executed steps violating a constraint": "violating_steps",
    "Reached the command": "reached",
    "Final error": "final_error",
    "Steps on the fallback": "fallback_steps",
}
CLEARANCE_ROW = "Minimum clearance to "  # + obstacle name -> min_clearance_<name>
TEXT_ROWS = {"Search space", "Status"}
# table.csv vmcdp metric -> summary.csv column
SUMMARY_COLUMNS = {
    "cpu_time_per_step": "plan_s_mean",
    "cpu_time_per_step_median": "plan_s_median",
    "cpu_time_first_step": "plan_s_first",
    "memory_table": "table_bytes",
    "memory_peak": "peak_bytes",
    "performance_index": "performance_index",
    "search_space_nodes": "search_space_nodes",
    "arrival_time": "arrival_time",
    "infeasible_steps": "infeasible_steps",
    "violating_steps": "violating_steps",
    "reached": "reached",
    "final_error": "final_error",
    "fallback_steps": "fallback_steps",
}
RATIOS = {
    "time_ratio_to_id-vmc-vi": "plan_s_mean",
    "memory_ratio_to_id-vmc-vi": "table_bytes",
    "peak_ratio_to_id-vmc-vi": "peak_bytes",
}


# ------------------------------------------------------------------ parsing
def parse_number(text: str) -> tuple[float, float]:
    """A printed number and its unit -> (value in base units, half of its last printed digit).

    ``"9.46 MiB"`` -> (9.46 * 2**20, 0.005 * 2**20); ``"3,026x"`` -> (3026, 0.5);
    ``"4.036e+06x"`` -> (4.036e6, 500); ``"1.151 (first 3 of 200 steps only)"`` -> (1.151, 5e-4).
    """
    m = NUMBER.match(text)
    if not m:
        raise ValueError(f"not a number: {text!r}")
    literal, unit = m.group(1).replace(",", ""), m.group(2) or ""
    mantissa, _, exponent = literal.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    half_digit = 0.5 * 10.0 ** (-decimals + (int(exponent) if exponent else 0))
    scale = UNIT_SCALE[unit]
    return float(literal) * scale, half_digit * scale


def markdown_rows(lines: list[str]) -> list[list[str]]:
    """Cells of every row of the first markdown table in ``lines`` (separator row dropped)."""
    rows, started = [], False
    for line in lines:
        if line.startswith("|"):
            started = True
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not all(re.fullmatch(r"-+", c) for c in cells):
                rows.append(cells)
        elif started:
            break
    return rows


def assert_printed(text: str, value: float, where: str) -> None:
    """The printed ``text`` is ``value`` rounded to the digits it shows (``yes`` / ``no``: 1 / 0)."""
    if text in ("yes", "no"):
        assert value == (1.0 if text == "yes" else 0.0), f"{where}: shows {text!r}, CSV has {value!r}"
        return
    shown, half = parse_number(text)
    assert abs(shown - value) <= half * (1 + 1e-9) + 1e-12 * abs(value), f"{where}: shows {text!r}, CSV has {value!r}"


def committed_files(root: Path = ROOT) -> list[Path] | None:
    """The files under ``root/results`` that git tracks (``git ls-files``); None outside a git checkout.

    Only committed results are checked: a user's own runs (``results/runs/``, git-ignored) or any
    other file not in git never reach these tests.
    """
    try:
        out = subprocess.run(["git", "ls-files", "-z", "--", "results/"], cwd=root, capture_output=True, timeout=30,
                             check=False)  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    return sorted(root / name for name in out.stdout.decode("utf-8", "surrogateescape").split("\0") if name)


def results_files(pattern: str, root: Path = ROOT) -> list[Path]:
    """Committed files under results/ whose name matches ``pattern`` (a glob such as ``*.csv``).

    In a git checkout, the tracked files; in a copy without git (an unpacked source archive), every
    file outside the git-ignored ``results/runs/``.
    """
    files = committed_files(root)
    if files is None:
        files = [p for p in (root / "results").rglob("*") if p.is_file() and "runs" not in p.relative_to(root / "results").parts[:1]]
    return sorted(p for p in files if p.match(pattern) and p.is_file())


def results_dirs() -> list[Path]:
    """Every committed folder under results/ that holds a CSV."""
    return sorted({p.parent for p in results_files("*.csv")})


def rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


# ------------------------------------------------------------------- README
def readme_blocks() -> list[tuple[str, list[str]]]:
    text = README.read_text(encoding="utf-8")
    return [(m.group(1), [ln.rstrip() for ln in m.group(2).splitlines() if ln.strip()]) for m in BLOCK.finditer(text)]


def test_readme_results_blocks_are_lines_of_the_committed_files():
    blocks = readme_blocks()
    if not blocks:
        warnings.warn("README.md has no <!-- results: PATH --> blocks: no README number is checked yet", stacklevel=1)
    for path, lines in blocks:
        target = ROOT / path
        assert target.is_file(), f"README block names {path}, which is not a committed file"
        assert lines, f"README block for {path} is empty"
        source = [ln.rstrip() for ln in target.read_text(encoding="utf-8").splitlines() if ln.strip()]
        starts = [i for i, ln in enumerate(source) if ln == lines[0]]
        assert any(source[i : i + len(lines)] == lines for i in starts), (
            f"README block for {path} is not a run of its lines; regenerate the block from the file"
        )


def test_results_paths_named_in_the_readme_exist():
    tokens = re.findall(r"results/[^\s`)\]\"']+", README.read_text(encoding="utf-8"))
    # a pattern such as results/runs/<config>-<time>/ names no committed path
    named = {t.rstrip(".,:;/") for t in tokens if "<" not in t}
    assert named, "README names no results path"
    missing = sorted(p for p in named if not (ROOT / p).exists())
    assert not missing, f"README names results that are not committed: {missing}"


# ---------------------------------------------------------- compare tables
def compare_dirs() -> list[Path]:
    return sorted(p.parent for p in results_files("table.md"))


def test_there_are_committed_compare_tables():
    assert compare_dirs(), "no results/*/table.md committed"


@pytest.mark.parametrize("folder", compare_dirs(), ids=rel)
def test_compare_table_md_shows_the_numbers_of_table_csv(folder):
    table = pd.read_csv(folder / "table.csv")
    rows = markdown_rows((folder / "table.md").read_text(encoding="utf-8").splitlines())
    header, body = rows[0], rows[1:]
    method_of = {label: m for m, label in LABEL.items()}
    columns = []
    for cell in header[1:]:
        # "LABEL (vmcdp)" / "LABEL (paper)"; a table without paper columns shows the bare label
        m = re.fullmatch(r"(.+) \((vmcdp|paper)\)", cell)
        label, source = (m.group(1), m.group(2)) if m else (cell, "vmcdp")
        assert label in method_of, f"{rel(folder)}/table.md: unknown column {cell!r}"
        columns.append((method_of[label], source))
    checked = 0
    for cells in body:
        label = cells[0]
        if label in TEXT_ROWS:
            continue
        if label.startswith(CLEARANCE_ROW):
            metric = "min_clearance_" + label[len(CLEARANCE_ROW) :]
        else:
            assert label in ROW_METRICS, f"{rel(folder)}/table.md: row {label!r} has no known metric; add it to ROW_METRICS"
            metric = ROW_METRICS[label]
        for (method, source), text in zip(columns, cells[1:]):
            sel = table[(table["method"] == method) & (table["metric"] == metric) & (table["source"] == source)]
            where = f"{rel(folder)}/table.md [{label}, {method} {source}]"
            if text == "—":  # no value, or a NaN one (a method that failed before it had one)
                assert sel.empty or sel["value"].isna().all(), f"{where}: shows no value, table.csv has {sel['value'].tolist()}"
                continue
            assert len(sel) == 1, f"{where}: table.csv has {len(sel)} rows"
            if text.startswith("nan"):  # printed before compare showed a NaN as "—" (results made at 60771e2)
                assert sel["value"].isna().all(), f"{where}: shows nan, table.csv has {sel['value'].tolist()}"
                continue
            assert_printed(text, float(sel["value"].iloc[0]), where)
            checked += 1
    assert checked >= 6


@pytest.mark.parametrize("folder", compare_dirs(), ids=rel)
def test_compare_table_csv_holds_the_numbers_of_summary_csv(folder):
    table = pd.read_csv(folder / "table.csv")
    summary = pd.read_csv(folder / "summary.csv")
    last = {m: summary[summary["method"] == m].iloc[-1] for m in summary["method"].unique()}
    ours = table[table["source"] == "vmcdp"]
    assert set(ours["method"]) == set(last)
    for _, r in ours.iterrows():
        if r["metric"] in SUMMARY_COLUMNS or r["metric"].startswith("min_clearance_"):
            expected = float(last[r["method"]][SUMMARY_COLUMNS.get(r["metric"], r["metric"])])
        else:
            assert r["metric"] in RATIOS, f"{rel(folder)}/table.csv: unknown metric {r['metric']!r}"
            col = RATIOS[r["metric"]]
            expected = float(last[r["method"]][col]) / float(last["id-vmc-vi"][col])
        assert float(r["value"]) == pytest.approx(expected, rel=1e-12, nan_ok=True), (rel(folder), r["method"], r["metric"])


# ------------------------------------------------------- bench and scaling
def _check_md_against_csv(md_rows: list[list[str]], csv: pd.DataFrame, columns, where: str) -> None:
    header, body = md_rows[0], md_rows[1:]
    assert header == [h for h, _, _ in columns], f"{where}: header {header}"
    assert len(body) == len(csv), f"{where}: {len(body)} rows, CSV has {len(csv)}"
    for cells, (_, row) in zip(body, csv.iterrows()):
        for text, (head, col, kind) in zip(cells, columns):
            if kind == "text":
                assert text == str(row[col]), f"{where} [{head}]"
            elif text == "—":
                assert pd.isna(row[col]), f"{where} [{row.iloc[0]}, {head}]: shows no value, the CSV has {row[col]}"
            else:
                assert_printed(text, float(row[col]), f"{where} [{row.iloc[0]}, {head}]")


def check_scaling_markdown(md: Path) -> None:
    """scaling.md: its first table shows scaling.csv, its second slopes.csv."""
    lines = md.read_text(encoding="utf-8").splitlines()
    first = markdown_rows(lines)
    _check_md_against_csv(first, pd.read_csv(md.parent / "scaling.csv"), SCALING_MD_COLUMNS, str(md))
    rest = lines[next(i for i, ln in enumerate(lines) if ln.startswith("|")) + len(first) + 1 :]
    _check_md_against_csv(markdown_rows(rest), pd.read_csv(md.parent / "slopes.csv"), SLOPES_MD_COLUMNS, str(md))


def test_bench_and_scaling_markdown_shows_the_numbers_of_their_csvs():
    checked = 0
    for md in results_files("bench.md"):
        rows = markdown_rows(md.read_text(encoding="utf-8").splitlines())
        _check_md_against_csv(rows, pd.read_csv(md.parent / "bench.csv"), BENCH_MD_COLUMNS, rel(md))
        checked += 1
    for md in results_files("scaling.md"):
        check_scaling_markdown(md)
        checked += 1
    for md in results_files("startup.md"):
        rows = markdown_rows(md.read_text(encoding="utf-8").splitlines())
        _check_md_against_csv(rows, pd.read_csv(md.parent / "startup.csv"), STARTUP_MD_COLUMNS, rel(md))
        checked += 1
    bench_dirs = {p.parent for p in results_files("bench.csv")} | {p.parent for p in results_files("scaling.csv")}
    without = sorted(rel(d) for d in bench_dirs if not any((d / n).exists() for n in ("bench.md", "scaling.md")))
    assert set(without) <= PREDATES_MANIFESTS, f"bench results without their markdown table: {without}"
    if checked == 0:
        warnings.warn("no committed bench.md / scaling.md yet (results predate them)", stacklevel=1)


# ---------------------------------------------------------------- manifests
def _manifest(folder: Path) -> dict | None:
    path = folder / "manifest.json"
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else None


def _failure_recorded_by_sweep(folder: Path) -> bool:
    """A sweep directory whose sweep.csv gives a reason for every failed row, or a failed cell of one."""
    sweep = folder if (folder / "sweep.csv").is_file() else folder.parent.parent
    if not (sweep / "sweep.csv").is_file():
        return False
    rows = pd.read_csv(sweep / "sweep.csv")
    failed = rows[rows["status"] != "complete"]
    if failed.empty or failed["reason"].isna().any():
        return False
    return sweep == folder or folder.name in set(failed["cell"])


def _failure_recorded_by_run(folder: Path) -> bool:
    """A run directory that records its methods' failures: the manifest names the error, and summary.csv
    has one row per method of the manifest, each with the status the manifest gives it (e.g. the Dubins
    benchmark, where ID-VI, ID-VMC-VI and NMPC fail; that outcome is the committed result)."""
    manifest = _manifest(folder) or {}
    if manifest.get("vmcdp_result") != "run" or not manifest.get("error") or not (folder / "summary.csv").is_file():
        return False
    rows = pd.read_csv(folder / "summary.csv")
    recorded = dict(zip(rows["method"].astype(str), rows["status"].astype(str)))
    return bool(recorded) and recorded == {str(m): str(st) for m, st in (manifest.get("method_status") or {}).items()}


def test_every_results_directory_has_a_manifest_naming_a_commit():
    folders = results_dirs()
    assert folders
    for folder in folders:
        manifest = _manifest(folder)
        if rel(folder) in PREDATES_MANIFESTS:
            assert manifest is None, f"{rel(folder)} now has a manifest: remove it from PREDATES_MANIFESTS"
            continue
        assert manifest is not None, f"{rel(folder)} has no manifest.json"
        commit = manifest.get("git_commit") or ""
        assert re.fullmatch(r"[0-9a-f]{40}", commit), f"{rel(folder)}/manifest.json names no commit"
        assert manifest.get("command_line"), f"{rel(folder)}/manifest.json has no command line"
        status = manifest.get("status")
        if status != "complete":
            # a sweep runs to its end whatever its cells do: a failed cell is a committed result of the
            # study (e.g. the isotropic step size that loses the loop), recorded with its reason; a run
            # whose methods fail is committed only with every method's status and the error on record
            recorded = _failure_recorded_by_sweep(folder) or _failure_recorded_by_run(folder)
            assert status == "failed" and recorded, f"{rel(folder)}: status {status!r}"
    for name in PREDATES_MANIFESTS:
        assert (ROOT / name).is_dir(), f"PREDATES_MANIFESTS names {name}, which is not committed"


def _in_history(commit: str) -> bool | None:
    try:
        out = subprocess.run(["git", "merge-base", "--is-ancestor", commit, "HEAD"], cwd=ROOT, capture_output=True,
                             timeout=10, check=False)  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return {0: True, 1: False}.get(out.returncode)


def test_all_results_come_from_one_commit_of_this_history():
    commits: dict[str, str] = {}
    for folder in results_dirs():
        manifest = _manifest(folder)
        if manifest is not None:
            commits[rel(folder)] = manifest["git_commit"]
    main = {c for f, c in commits.items() if f not in OTHER_COMMIT}
    assert len(main) == 1, f"results come from several commits: {sorted(set(commits.items()))}"
    (commit,) = main
    for name in OTHER_COMMIT:
        assert name in commits, f"OTHER_COMMIT names {name}, which has no manifest"
        assert commits[name] != commit, f"{name} is now at {commit[:12]}: remove it from OTHER_COMMIT"
    for c in set(commits.values()):
        known = _in_history(c)
        if known is None:
            pytest.skip("not a git checkout: cannot check that the commits are in this history")
        assert known, f"results name commit {c}, which is not an ancestor of HEAD"


def test_only_committed_results_are_checked(tmp_path):
    """A user's run under results/runs (git-ignored, another commit) is not among the checked files."""
    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True, timeout=30)

    git("init", "-q")
    (tmp_path / ".gitignore").write_text("results/runs/\n")
    (tmp_path / "results" / "table1").mkdir(parents=True)
    (tmp_path / "results" / "table1" / "summary.csv").write_text("method\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "results")
    (tmp_path / "results" / "runs" / "uav-1").mkdir(parents=True)
    (tmp_path / "results" / "runs" / "uav-1" / "summary.csv").write_text("method\n")  # the user's own run
    (tmp_path / "results" / "scratch").mkdir()
    (tmp_path / "results" / "scratch" / "summary.csv").write_text("method\n")  # untracked, not ignored
    assert results_files("*.csv", tmp_path) == [tmp_path / "results" / "table1" / "summary.csv"]
    (tmp_path / ".git").rename(tmp_path / "not-git")  # an unpacked source archive: everything but results/runs
    found = results_files("*.csv", tmp_path)
    assert tmp_path / "results" / "runs" / "uav-1" / "summary.csv" not in found and len(found) == 2
